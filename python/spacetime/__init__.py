"""Hierarchical motion editing of motion-capture clips (Lee & Shin,
SIGGRAPH 99), from Python.

Read a clip, edit it, write it::

    import spacetime

    clip = spacetime.read_bvh("walk.bvh")            # or BVH text, or bytes
    xyz = clip.positions()                            # (frames, joints, 3) float64
    tall, report = spacetime.retarget(clip, scale={"legs": 1.2})
    print(report["fit"]["levels"][-1]["max_error_percent"])
    tall.write_bvh("tall.bvh")

Every application (:func:`retarget`, :func:`terrain`, :func:`morph`,
:func:`transition`, :func:`edit`, :func:`robot`) returns the new clip (a
:class:`RobotMotion` for :func:`robot`) and its report as a dict; it calls
the same library functions with the same defaults as the ``spacetime``
command of the same name, so the clip writes the same BVH text as the
command's output file. Errors are ``ValueError`` (a malformed file, clip
or argument; a file's message names it with line and column) or
``OSError`` (a file that cannot be read or written), with the command's
message. The GIL is released while clips are read, fitted and written,
so threads run in parallel. Lengths are the clip's own units, Y up;
quaternions are ``(x, y, z, w)``.
"""

from ._spacetime import (
    Clip,
    Robot,
    RobotMotion,
    SpacetimeWarning,
    __version__,
    edit,
    example_walk,
    morph,
    read_bvh,
    retarget,
    robot,
    terrain,
    transition,
)

__all__ = [
    "Clip",
    "Robot",
    "RobotMotion",
    "SpacetimeWarning",
    "__version__",
    "edit",
    "example_walk",
    "morph",
    "read_bvh",
    "retarget",
    "robot",
    "terrain",
    "transition",
]
