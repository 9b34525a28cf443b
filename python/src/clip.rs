//! `spacetime.Clip`: a skeleton and its motion, read from BVH, with the
//! joints' positions and rotations as NumPy arrays.

use std::path::PathBuf;

use numpy::{PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyString};
use spacetime::{
    ContactOptions, ExampleWalkOptions, HumanoidMap, LimbId, detect_contacts_with_height,
    end_site_world, forward_kinematics_into, measure_height,
};

use crate::convert::{array, is_path, path_of, to_python, type_name};
use crate::error::{Failure, detached, raise};
use crate::frames::frames_of;
use crate::overrides::humanoid_map;
use crate::warn::warn_all;

/// A motion clip: a skeleton (joints in depth-first order, each with its
/// parent, OFFSET, channels and End Site) and its frames. Immutable: the
/// editing functions return new clips.
///
/// Units are the file's own (lengths) and seconds (``frame_time``); BVH is
/// Y-up. Read one with :func:`spacetime.read_bvh`, make the built-in walk
/// with :func:`spacetime.example_walk`.
#[pyclass(module = "spacetime", name = "Clip", frozen, eq)]
#[derive(Clone, PartialEq)]
pub(crate) struct Clip {
    pub(crate) inner: spacetime::Clip,
    /// The reader's warnings (empty for a clip that was not read).
    warnings: Vec<String>,
}

impl Clip {
    /// A clip that was made, not read (no reader warnings).
    pub(crate) fn new(inner: spacetime::Clip) -> Self {
        Clip {
            inner,
            warnings: Vec::new(),
        }
    }

    /// A clip read from BVH, with the reader's warnings.
    fn read(read: spacetime::BvhRead) -> Self {
        Clip {
            inner: read.clip,
            warnings: read.warnings.iter().map(ToString::to_string).collect(),
        }
    }
}

/// Reads a BVH clip and warns (:class:`spacetime.SpacetimeWarning`) of
/// what the reader accepted but found odd.
pub(crate) fn read_clip(py: Python<'_>, path: PathBuf) -> PyResult<Clip> {
    let clip = detached(py, move || {
        spacetime::read_bvh_file(&path)
            .map(Clip::read)
            .map_err(Failure::from)
    })?;
    warn_all(py, &clip.warnings)?;
    Ok(clip)
}

/// Whether a `str` argument is BVH text rather than a path: it holds a
/// line break, or starts (after a byte-order mark and white space) with
/// the `HIERARCHY` keyword.
fn is_bvh_text(s: &str) -> bool {
    let head = s.trim_start_matches('\u{feff}').trim_start();
    s.contains('\n')
        || head
            .get(..9)
            .is_some_and(|h| h.eq_ignore_ascii_case("HIERARCHY"))
}

/// Reads a BVH clip from a file or from text.
///
/// ``source`` is a path (``str`` or ``os.PathLike``), BVH text (a ``str``
/// holding a line break, or starting with ``HIERARCHY``) or ``bytes`` of a
/// BVH file. The reader is the command line's: errors are ``ValueError``
/// with the file (``<input>`` for text), line and column, as
/// ``file:line:column: what``; a file that cannot be opened is an
/// ``OSError`` (``FileNotFoundError``, ``PermissionError``, …). What the
/// reader accepts but finds odd (more data lines than ``Frames:``
/// declares, a 6-number OFFSET) is a :class:`spacetime.SpacetimeWarning`
/// (``warnings.simplefilter("error", spacetime.SpacetimeWarning)`` makes
/// it an error, as ``--strict`` does) and stays in :attr:`Clip.warnings`.
/// The GIL is released while the file is read.
#[pyfunction]
pub(crate) fn read_bvh(py: Python<'_>, source: &Bound<'_, PyAny>) -> PyResult<Clip> {
    if let Ok(b) = source.cast::<PyBytes>() {
        let bytes: Vec<u8> = b.as_bytes().to_vec();
        let clip = detached(py, move || {
            spacetime::read_bvh(&bytes[..], "<input>")
                .map(Clip::read)
                .map_err(Failure::from)
        })?;
        warn_all(py, &clip.warnings)?;
        return Ok(clip);
    }
    if let Ok(s) = source.cast::<PyString>() {
        let text = s.to_cow()?;
        if is_bvh_text(&text) {
            let text = text.into_owned();
            let clip = detached(py, move || {
                spacetime::read_bvh_str(&text)
                    .map(Clip::read)
                    .map_err(Failure::from)
            })?;
            warn_all(py, &clip.warnings)?;
            return Ok(clip);
        }
    }
    if !is_path(source) {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "read_bvh: expected a path, BVH text or bytes, got {}",
            type_name(source)
        )));
    }
    read_clip(py, path_of(source, "read_bvh")?)
}

/// The built-in example: a walk that the library generates (no data
/// needed), the figure of 21 joints, as ``spacetime example`` writes it.
///
/// ``frames``: exactly this many frames (default: 8 steps, 265 frames at
/// 60 fps); ``steps``: this many steps instead (the Table 1 benchmark's
/// walk is ``steps=14``); ``fps``: frames per second; ``joints``: grow the
/// figure to this many joints with fingers, a tail and hair strands (at
/// least 21).
#[pyfunction]
#[pyo3(signature = (*, frames=None, steps=None, fps=60.0, joints=21))]
pub(crate) fn example_walk(
    py: Python<'_>,
    frames: Option<usize>,
    steps: Option<usize>,
    fps: f64,
    joints: usize,
) -> PyResult<Clip> {
    const BASE_JOINTS: usize = 21;
    let bad = |m: String| Err(Failure::value(m));
    let r = (|| {
        if joints < BASE_JOINTS {
            return bad(format!(
                "joints={joints}: the figure has {BASE_JOINTS} joints; give at least that"
            ));
        }
        let max_joints = BASE_JOINTS + ExampleWalkOptions::MAX_EXTRA_JOINTS;
        if joints > max_joints {
            return bad(format!("joints={joints}: at most {max_joints}"));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return bad(format!("fps={fps} is not a positive number"));
        }
        let mut options = ExampleWalkOptions::default()
            .fps(fps)
            .extra_joints(joints - BASE_JOINTS);
        match (frames, steps) {
            (Some(_), Some(_)) => return bad("give frames= or steps=, not both".into()),
            (None, Some(s)) => options = options.steps(s),
            (Some(0), None) => return bad("frames must be at least 1".into()),
            (Some(n), None) => {
                // As `spacetime example --frames`: enough steps, then cut.
                let per_step = options.step_time * fps;
                let s = ((n.saturating_sub(1) as f64 / per_step).ceil() as usize).max(1);
                if s > ExampleWalkOptions::MAX_STEPS {
                    return bad(format!(
                        "frames={n}: at most {} frames at {fps} fps",
                        (ExampleWalkOptions::MAX_STEPS as f64 * per_step).round() + 1.0
                    ));
                }
                options = options.steps(s);
            }
            (None, None) => {}
        }
        Ok(options)
    })();
    let options = raise(py, r)?;
    detached(py, move || {
        let clip = spacetime::example_walk_with(&options)?;
        match frames {
            Some(n) if n < clip.motion.len() => Ok(spacetime::Clip {
                motion: clip.motion.slice(0..n)?,
                skeleton: clip.skeleton,
            }),
            Some(n) if n > clip.motion.len() => Err(Failure::value(format!(
                "frames={n}: at most {} frames at {fps} fps",
                clip.motion.len()
            ))),
            _ => Ok(clip),
        }
    })
    .map(Clip::new)
}

#[pymethods]
impl Clip {
    /// The joints' names, in the file's (depth-first) order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner
            .skeleton
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect()
    }

    /// Each joint's parent index, ``-1`` for the root.
    #[getter]
    fn parents(&self) -> Vec<i64> {
        self.inner
            .skeleton
            .joints()
            .iter()
            .map(|j| j.parent.map_or(-1, |p| p as i64))
            .collect()
    }

    /// The joints' OFFSETs (rest translations from the parent, the file's
    /// units), shape ``(joints, 3)``.
    #[getter]
    fn offsets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let sk = &self.inner.skeleton;
        let data = sk
            .joints()
            .iter()
            .flat_map(|j| j.offset.to_array())
            .collect();
        array(py, (sk.len(), 3), data)
    }

    /// Each joint's End Site offset ``(x, y, z)`` in its frame, or ``None``.
    #[getter]
    fn end_sites(&self) -> Vec<Option<(f64, f64, f64)>> {
        self.inner
            .skeleton
            .joints()
            .iter()
            .map(|j| j.end_site.map(|e| (e.x, e.y, e.z)))
            .collect()
    }

    /// Each joint's channels as the file lists them (``"Xposition"``,
    /// ``"Zrotation"``, …).
    #[getter]
    fn channels(&self) -> Vec<Vec<&'static str>> {
        self.inner
            .skeleton
            .joints()
            .iter()
            .map(|j| j.channels.iter().map(|c| c.name()).collect())
            .collect()
    }

    /// Seconds per frame.
    #[getter]
    fn frame_time(&self) -> f64 {
        self.inner.motion.frame_time()
    }

    /// Frames per second.
    #[getter]
    fn fps(&self) -> f64 {
        self.inner.motion.fps()
    }

    /// The number of frames (also ``len(clip)``).
    #[getter]
    fn frame_count(&self) -> usize {
        self.inner.motion.len()
    }

    /// The number of joints (End Sites are not joints).
    #[getter]
    fn joint_count(&self) -> usize {
        self.inner.skeleton.len()
    }

    /// The clip's length in seconds.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.motion.duration()
    }

    /// What the BVH reader accepted but found odd, one message each (empty
    /// for a clip that was made, not read).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    fn __len__(&self) -> usize {
        self.inner.motion.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<spacetime.Clip: {} joints, {} frames at {} fps>",
            self.inner.skeleton.len(),
            self.inner.motion.len(),
            self.inner.motion.fps()
        )
    }

    /// The world positions of the joints (the file's units, Y up), a
    /// float64 array of shape ``(frames, columns, 3)``.
    ///
    /// ``frames``: ``None`` (all), the command line's list
    /// (``"0,10,-1,20..40"``), a ``range`` or a sequence of ints (negative
    /// from the end). ``end_sites=True`` adds a column after each joint
    /// with an End Site, as ``spacetime positions`` does;
    /// :meth:`position_names` names the columns. The numbers are those of
    /// ``spacetime positions --json`` (the same forward kinematics). The
    /// GIL is released while they are computed; the array owns the memory
    /// the computation wrote (no copy).
    #[pyo3(signature = (frames=None, *, end_sites=false))]
    fn positions<'py>(
        &self,
        py: Python<'py>,
        frames: Option<&Bound<'py, PyAny>>,
        end_sites: bool,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let frames = frames_of(frames, self.inner.motion.len())?;
        let columns = self.inner.skeleton.point_names(end_sites);
        let (sk, motion) = (&self.inner.skeleton, &self.inner.motion);
        let n = frames.len();
        let c = columns.len();
        let data = detached(py, || {
            let mut data = Vec::with_capacity(n * c * 3);
            let mut world = Vec::new();
            for &f in &frames {
                forward_kinematics_into(
                    sk,
                    motion.pose(f),
                    motion.frame_translations(f),
                    &mut world,
                );
                for (_, i, end) in &columns {
                    let p = if *end {
                        end_site_world(sk, &world, *i).unwrap_or(world[*i].position_world)
                    } else {
                        world[*i].position_world
                    };
                    data.extend_from_slice(&p.to_array());
                }
            }
            Ok(data)
        })?;
        array(py, (n, c, 3), data)
    }

    /// The names of :meth:`positions`' columns: the joints' names, and with
    /// ``end_sites=True`` each End Site after its joint as ``<joint>_end``
    /// (``<joint>_end~2``, … where a joint already has that name), as
    /// ``spacetime positions`` names them.
    #[pyo3(signature = (*, end_sites=false))]
    fn position_names(&self, end_sites: bool) -> Vec<String> {
        self.inner
            .skeleton
            .point_names(end_sites)
            .into_iter()
            .map(|c| c.0)
            .collect()
    }

    /// The joints' rotations as unit quaternions ``(x, y, z, w)``, a
    /// float64 array of shape ``(frames, joints, 4)``: each local to its
    /// parent (the root's to the world), or with ``world=True`` each
    /// joint's frame local to world. ``frames`` as in :meth:`positions`.
    #[pyo3(signature = (frames=None, *, world=false))]
    fn rotations<'py>(
        &self,
        py: Python<'py>,
        frames: Option<&Bound<'py, PyAny>>,
        world: bool,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let frames = frames_of(frames, self.inner.motion.len())?;
        let (sk, motion) = (&self.inner.skeleton, &self.inner.motion);
        let (n, j) = (frames.len(), sk.len());
        let data = detached(py, || {
            let mut data = Vec::with_capacity(n * j * 4);
            let mut transforms = Vec::new();
            for &f in &frames {
                if world {
                    forward_kinematics_into(
                        sk,
                        motion.pose(f),
                        motion.frame_translations(f),
                        &mut transforms,
                    );
                    for t in &transforms {
                        data.extend_from_slice(&t.rotation_world.to_array());
                    }
                } else {
                    for q in &motion.pose(f).rotations {
                        data.extend_from_slice(&q.to_array());
                    }
                }
            }
            Ok(data)
        })?;
        array(py, (n, j, 4), data)
    }

    /// The root's position (its position channels; the OFFSET where it has
    /// none), a float64 array of shape ``(frames, 3)``. ``frames`` as in
    /// :meth:`positions`.
    #[pyo3(signature = (frames=None))]
    fn root_positions<'py>(
        &self,
        py: Python<'py>,
        frames: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let frames = frames_of(frames, self.inner.motion.len())?;
        let motion = &self.inner.motion;
        let data = frames
            .iter()
            .flat_map(|&f| motion.pose(f).root_position.to_array())
            .collect();
        array(py, (frames.len(), 3), data)
    }

    /// The character's height (the file's units): the standing vertical
    /// extent the editing functions measure their errors against.
    fn height(&self) -> f64 {
        measure_height(&self.inner.skeleton, Some(&self.inner.motion)).value
    }

    /// The foot contacts, as ``spacetime info --json`` lists them: a dict
    /// with ``left`` and ``right`` (per foot ``foot``, ``heel`` and ``toe``
    /// intervals ``[start, end]``, end exclusive, and ``points``: heel, ball
    /// and tip, each with its ``joint``, ``offset``, ``ground``,
    /// ``clearance`` and ``intervals``), ``ground_heel``, ``ground_toe``
    /// and ``floor``; ``None`` for a rig without two legs.
    ///
    /// ``humanoid``: a humanoid-map override (a dict in the format of
    /// ``spacetime info --print-humanoid``, or the path of such a file) for
    /// rigs whose joint names detection misses.
    #[pyo3(signature = (*, humanoid=None))]
    fn contacts<'py>(
        &self,
        py: Python<'py>,
        humanoid: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let sk = &self.inner.skeleton;
        let motion = &self.inner.motion;
        let map = match humanoid.filter(|h| !h.is_none()) {
            Some(h) => raise(py, humanoid_map(h, sk)?)?,
            None => HumanoidMap::detect(sk),
        };
        let value = detached(py, || {
            if map.limb(LimbId::LeftLeg).is_none() || map.limb(LimbId::RightLeg).is_none() {
                return Ok(serde_json::Value::Null);
            }
            let height = measure_height(sk, Some(motion));
            let c = detect_contacts_with_height(
                sk,
                motion,
                &map,
                height.value,
                &ContactOptions::default(),
            )?;
            Ok(c.to_json(sk))
        })?;
        to_python(py, &value)
    }

    /// The clip as BVH text, from the writer ``spacetime`` writes files
    /// with (each joint's Euler angles in its own channel order,
    /// continuous). A clip the reader would refuse is refused
    /// (``ValueError`` naming the joint, frame and value).
    fn to_bvh(&self, py: Python<'_>) -> PyResult<String> {
        let clip = &self.inner;
        detached(py, || {
            let mut bytes = Vec::new();
            spacetime::write_bvh(&mut bytes, clip)?;
            String::from_utf8(bytes)
                .map_err(|e| Failure::value(format!("the BVH text is not UTF-8: {e}")))
        })
    }

    /// Writes the clip as a BVH file, atomically (a temporary file renamed
    /// into place, removed on failure), with the command line's writer.
    /// ``overwrite=False`` refuses to replace an existing file
    /// (``FileExistsError``).
    #[pyo3(signature = (path, *, overwrite=true))]
    fn write_bvh(&self, py: Python<'_>, path: &Bound<'_, PyAny>, overwrite: bool) -> PyResult<()> {
        let path = path_of(path, "write_bvh")?;
        let clip = &self.inner;
        detached(py, || {
            spacetime::write_bvh_file_atomic(&path, clip, overwrite).map_err(Failure::from)
        })
    }

    /// The clip as glTF 2.0 bytes (``binary=True``: a ``.glb``; else the
    /// ``.gltf`` JSON with the buffer embedded), as ``spacetime export``
    /// makes them. ``unit``: the clip's unit, ``"cm"``, ``"m"``, ``"in"``,
    /// ``"auto"`` (from the character's height) or metres per unit as a
    /// number; ``mesh=True`` adds a skinned body, a capsule per bone.
    #[pyo3(signature = (*, binary=true, unit=None, mesh=false))]
    fn to_gltf<'py>(
        &self,
        py: Python<'py>,
        binary: bool,
        unit: Option<&Bound<'py, PyAny>>,
        mesh: bool,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let unit = unit_of(unit)?;
        let clip = &self.inner;
        let container = if binary {
            spacetime::gltf::Container::Glb
        } else {
            spacetime::gltf::Container::Gltf
        };
        let bytes = detached(py, || gltf_bytes(clip, container, unit, mesh))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Writes the clip as glTF 2.0 (``.glb`` or ``.gltf`` by the path's
    /// extension), atomically, as ``spacetime export`` does; ``unit`` and
    /// ``mesh`` as in :meth:`to_gltf`.
    #[pyo3(signature = (path, *, unit=None, mesh=false, overwrite=true))]
    fn write_gltf(
        &self,
        py: Python<'_>,
        path: &Bound<'_, PyAny>,
        unit: Option<&Bound<'_, PyAny>>,
        mesh: bool,
        overwrite: bool,
    ) -> PyResult<()> {
        let path = path_of(path, "write_gltf")?;
        let unit = unit_of(unit)?;
        let Some(container) = spacetime::gltf::Container::from_path(&path) else {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "{}: the output must be a .glb or a .gltf file",
                path.display()
            )));
        };
        let clip = &self.inner;
        detached(py, || {
            let bytes = gltf_bytes(clip, container, unit, mesh)?;
            spacetime::write_file_atomic(&path, &bytes, overwrite).map_err(Failure::from)
        })
    }

    /// Frames ``start`` to ``end - 1`` as a new clip (negative from the
    /// end, as Python slices; ``end=None``: to the last frame).
    #[pyo3(signature = (start, end=None))]
    fn slice(&self, py: Python<'_>, start: i64, end: Option<i64>) -> PyResult<Clip> {
        let len = self.inner.motion.len();
        let bad = |m: String| pyo3::exceptions::PyValueError::new_err(format!("slice: {m}"));
        let a = spacetime::frames::frame_index(start, len, true).map_err(|e| bad(e.to_string()))?;
        let b = match end {
            Some(e) => {
                spacetime::frames::frame_index(e, len, false).map_err(|e| bad(e.to_string()))?
            }
            None => len,
        };
        if a >= b {
            return Err(bad(format!("frames {a}..{b} are empty")));
        }
        let clip = &self.inner;
        detached(py, || {
            Ok(Clip::new(spacetime::Clip {
                skeleton: clip.skeleton.clone(),
                motion: clip.motion.slice(a..b)?,
            }))
        })
    }

    /// The clip resampled to ``fps`` frames per second (rotations by
    /// slerp, positions linearly), as ``spacetime convert --fps``.
    fn resample(&self, py: Python<'_>, fps: f64) -> PyResult<Clip> {
        let clip = &self.inner;
        detached(py, || Ok(Clip::new(clip.resample(fps)?)))
    }
}

/// The `unit` argument of the glTF methods as metres per unit
/// (`None`: guessed from the height).
fn unit_of(unit: Option<&Bound<'_, PyAny>>) -> PyResult<Option<f64>> {
    let Some(u) = unit.filter(|u| !u.is_none()) else {
        return Ok(None);
    };
    if let Ok(s) = u.cast::<PyString>() {
        return match &*s.to_cow()? {
            "cm" => Ok(Some(0.01)),
            "m" => Ok(Some(1.0)),
            "in" => Ok(Some(0.0254)),
            "auto" => Ok(None),
            other => Err(pyo3::exceptions::PyValueError::new_err(format!(
                "unit {other:?}: expected \"cm\", \"m\", \"in\", \"auto\" or metres per unit"
            ))),
        };
    }
    u.extract::<f64>().map(Some).map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "unit: expected a str or a number, got {}",
            type_name(u)
        ))
    })
}

/// `clip` in `container`, the unit guessed from the height when not given
/// (as `spacetime export --unit auto`).
fn gltf_bytes(
    clip: &spacetime::Clip,
    container: spacetime::gltf::Container,
    unit: Option<f64>,
    mesh: bool,
) -> Result<Vec<u8>, Failure> {
    let unit = unit.unwrap_or_else(|| {
        spacetime::gltf::guess_metres_per_unit(spacetime::character_height(
            &clip.skeleton,
            Some(&clip.motion),
        ))
    });
    let options = spacetime::gltf::GltfOptions {
        metres_per_unit: Some(unit),
        mesh,
    };
    Ok(container.encode(clip, &options)?)
}
