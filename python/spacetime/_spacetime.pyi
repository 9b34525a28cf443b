"""Type stubs of the native module ``spacetime._spacetime`` (import
``spacetime``; everything here is re-exported there)."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = Union[str, "os.PathLike[str]"]
#: ``None`` (every frame), the command line's list (``"0,10,-1,20..40"``),
#: a ``range`` or a sequence of ints (negative from the end).
Frames = Union[None, str, range, Sequence[int]]
#: A JSON override: a dict (or list) in the file's format, or its path.
Override = Union[PathLike, Mapping[str, Any]]
#: A report: the command's ``--json`` report without file names.
Report = Dict[str, Any]
F64Array = npt.NDArray[np.float64]

class SpacetimeWarning(UserWarning):
    """Input accepted but odd (what the command line prints as
    ``warning: …``); ``warnings.simplefilter("error", SpacetimeWarning)``
    makes these errors, as ``--strict`` does."""

class Clip:
    """A skeleton (joints depth-first: parent, OFFSET, channels, End Site)
    and its frames. Immutable; lengths in the file's units, Y up; seconds."""

    @property
    def names(self) -> List[str]:
        """The joints' names, in the file's (depth-first) order."""
    @property
    def parents(self) -> List[int]:
        """Each joint's parent index, ``-1`` for the root."""
    @property
    def offsets(self) -> F64Array:
        """The joints' OFFSETs, shape ``(joints, 3)``."""
    @property
    def end_sites(self) -> List[Optional[Tuple[float, float, float]]]:
        """Each joint's End Site offset in its frame, or ``None``."""
    @property
    def channels(self) -> List[List[str]]:
        """Each joint's channels as the file lists them."""
    @property
    def frame_time(self) -> float:
        """Seconds per frame."""
    @property
    def fps(self) -> float:
        """Frames per second."""
    @property
    def frame_count(self) -> int:
        """The number of frames (also ``len(clip)``)."""
    @property
    def joint_count(self) -> int:
        """The number of joints (End Sites are not joints)."""
    @property
    def duration(self) -> float:
        """The clip's length in seconds."""
    @property
    def warnings(self) -> List[str]:
        """What the BVH reader accepted but found odd."""
    def __len__(self) -> int: ...
    def __eq__(self, other: object) -> bool: ...
    def positions(self, frames: Frames = None, *, end_sites: bool = False) -> F64Array:
        """World positions, shape ``(frames, columns, 3)``, as
        ``spacetime positions --json``; ``end_sites=True`` adds a column
        after each joint with an End Site (see :meth:`position_names`)."""
    def position_names(self, *, end_sites: bool = False) -> List[str]:
        """The names of :meth:`positions`' columns (``<joint>_end`` for an
        End Site, ``<joint>_end~2``, … where a joint has that name)."""
    def rotations(self, frames: Frames = None, *, world: bool = False) -> F64Array:
        """Unit quaternions ``(x, y, z, w)``, shape ``(frames, joints, 4)``:
        local to the parent, or with ``world=True`` local to world."""
    def root_positions(self, frames: Frames = None) -> F64Array:
        """The root's position per frame, shape ``(frames, 3)``."""
    def height(self) -> float:
        """The character's height (the file's units)."""
    def contacts(self, *, humanoid: Optional[Override] = None) -> Optional[Dict[str, Any]]:
        """The foot contacts as ``spacetime info --json`` lists them
        (``None`` without two legs)."""
    def to_bvh(self) -> str:
        """The clip as BVH text (the command line's writer)."""
    def write_bvh(self, path: PathLike, *, overwrite: bool = True) -> None:
        """Writes a BVH file atomically."""
    def to_gltf(
        self, *, binary: bool = True, unit: Union[None, str, float] = None, mesh: bool = False
    ) -> bytes:
        """glTF 2.0 bytes (``.glb`` or ``.gltf``), as ``spacetime export``;
        ``unit``: ``"cm"``, ``"m"``, ``"in"``, ``"auto"`` or metres per unit."""
    def write_gltf(
        self,
        path: PathLike,
        *,
        unit: Union[None, str, float] = None,
        mesh: bool = False,
        overwrite: bool = True,
    ) -> None:
        """Writes ``.glb`` or ``.gltf`` (by the extension) atomically."""
    def slice(self, start: int, end: Optional[int] = None) -> Clip:
        """Frames ``start`` to ``end - 1`` (negative from the end)."""
    def resample(self, fps: float) -> Clip:
        """The clip resampled to ``fps``, as ``spacetime convert --fps``."""

class Robot:
    """A humanoid robot: a URDF and its body map (found, or given)."""

    def __init__(self, urdf: PathLike, map: Optional[Override] = None) -> None: ...
    @property
    def name(self) -> str:
        """The URDF's robot name."""
    @property
    def joint_names(self) -> List[str]:
        """The actuated joints, in the URDF's order."""
    def map(self) -> Dict[str, Any]:
        """The body map, as ``spacetime robot --print-map`` prints it."""

class RobotMotion:
    """A robot trajectory, Z up: the arrays of ``spacetime robot``'s NPZ."""

    @property
    def fps(self) -> float: ...
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def root_pos(self) -> F64Array:
        """Base position, metres, ``(frames, 3)``."""
    @property
    def root_rot(self) -> F64Array:
        """Base rotation, ``(x, y, z, w)``, ``(frames, 4)``."""
    @property
    def dof_pos(self) -> F64Array:
        """Joint positions, ``(frames, joints)``."""
    def __len__(self) -> int: ...
    def to_csv(self) -> str: ...
    def to_json(self) -> str: ...
    def to_npz(self) -> bytes: ...
    def to_clip(self) -> Clip:
        """The link frames as a clip (Y up, cm), as ``-o OUT.bvh``."""
    def write(
        self, path: PathLike, *, format: Optional[str] = None, overwrite: bool = True
    ) -> None:
        """CSV, JSON, NPZ or BVH by the extension (or ``format``)."""

def read_bvh(source: Union[PathLike, str, bytes]) -> Clip:
    """Reads a BVH clip from a path, BVH text or bytes (``ValueError`` with
    file, line and column; ``OSError`` for a file that cannot be read)."""

def example_walk(
    *, frames: Optional[int] = None, steps: Optional[int] = None, fps: float = 60.0, joints: int = 21
) -> Clip:
    """The built-in walk, as ``spacetime example`` writes it."""

def retarget(
    clip: Clip,
    *,
    scale: Union[None, str, Mapping[str, float]] = None,
    target: Union[None, Clip, PathLike] = None,
    mapping: Union[None, PathLike, Mapping[str, str]] = None,
    pin_hands: Union[None, str, Sequence[Union[str, Tuple[int, int], Tuple[str, int, int], range]]] = None,
    levels: int = 4,
    limits: bool = True,
    humanoid: Optional[Override] = None,
    target_humanoid: Optional[Override] = None,
) -> Tuple[Clip, Report]:
    """Retargets onto other proportions (``scale``) or another rig
    (``target``), as ``spacetime retarget``."""

def terrain(
    clip: Clip,
    *,
    seed: int = 1,
    amplitude: float = 0.15,
    spacing: Optional[float] = None,
    grid: Optional[PathLike] = None,
    cell: Optional[float] = None,
    height_scale: float = 1.0,
    height_offset: float = 0.0,
    origin: Optional[Tuple[float, float]] = None,
    doorways: Optional[Sequence[Union[str, Tuple[float, float, float, float, float]]]] = None,
    max_tilt: float = 20.0,
    levels: int = 4,
    coarsest_spacing: float = 16.0,
    limits: bool = True,
    humanoid: Optional[Override] = None,
    scene: bool = False,
) -> Tuple[Clip, Report]:
    """Walks the clip over rough terrain and under doorways, as
    ``spacetime terrain``."""

def morph(
    clip: Clip,
    keys: Union[str, Sequence[str], Mapping[str, Union[str, Sequence[Tuple[float, float]]]]],
    *,
    levels: int = 4,
    limits: bool = True,
    humanoid: Optional[Override] = None,
) -> Tuple[Clip, Report]:
    """Morphs the proportions over time, as ``spacetime morph``."""

def transition(
    a: Clip,
    b: Clip,
    *,
    at: Optional[int] = None,
    window: Optional[int] = None,
    b_start: Optional[int] = None,
    levels: int = 4,
    limits: bool = True,
    humanoid: Optional[Override] = None,
) -> Tuple[Clip, Report]:
    """A transition from ``a`` into ``b``, as ``spacetime transition``."""

def edit(
    clip: Clip,
    constraints: Union[PathLike, Mapping[str, Any], Sequence[Mapping[str, Any]]],
    *,
    levels: Optional[int] = None,
    coarsest_spacing: Optional[float] = None,
    feet: Optional[Mapping[str, Any]] = None,
    limits: bool = True,
    humanoid: Optional[Override] = None,
) -> Tuple[Clip, Report]:
    """Edits the clip to meet constraints (``docs/constraints.md``), as
    ``spacetime edit``."""

def robot(
    clip: Clip,
    urdf: Union[Robot, PathLike],
    *,
    map: Optional[Override] = None,
    fps: Optional[float] = None,
    ground: float = 0.0,
    levels: int = 4,
    per_frame: bool = False,
    humanoid: Optional[Override] = None,
) -> Tuple[RobotMotion, Report]:
    """Puts a human clip on a humanoid robot, as ``spacetime robot``."""

def _panic(message: str) -> None:
    """Panics on the Rust side (for the tests)."""
