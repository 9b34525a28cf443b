//! Human clips onto humanoid robots: `spacetime.Robot` (a URDF and its
//! body map), `spacetime.RobotMotion` (a joint trajectory as arrays) and
//! `spacetime.robot`, as `spacetime robot` computes them.

use std::sync::Arc;

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyString};
use spacetime_robot::output::{Format, to_csv, to_json, to_npz, write};
use spacetime_robot::quality::measure;
use spacetime_robot::retarget::per_frame;
use spacetime_robot::{RetargetOptions, RobotMap, RobotModel, retarget};

use crate::clip::Clip;
use crate::convert::{array, is_path, json_text, path_of, to_python, type_name};
use crate::error::{Failure, detached, raise};
use crate::overrides::optional_names;

/// A humanoid robot: its URDF (one-axis joints with position and velocity
/// limits, the feet from their collision shapes) and the body map
/// (pelvis, torso, head, legs, arms) found from the tree, or given.
///
/// ``Robot(urdf, map=None)``: ``urdf`` is the URDF file's path; ``map`` a
/// body map as :meth:`map` returns it (a dict, or a JSON file's path as
/// ``spacetime robot --print-map`` writes it), checked against the robot.
/// Read once, use for many clips: :func:`spacetime.robot` takes a
/// ``Robot`` as well as a path.
#[pyclass(module = "spacetime", name = "Robot", frozen)]
pub(crate) struct Robot {
    model: Arc<RobotModel>,
    map: RobotMap,
}

impl Robot {
    /// Reads `urdf` and the map `map` (or detects it), with the command
    /// line's messages.
    fn load(
        py: Python<'_>,
        urdf: &Bound<'_, PyAny>,
        map: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Robot> {
        let path = path_of(urdf, "urdf")?;
        let map = match map.filter(|m| !m.is_none()) {
            None => None,
            Some(m) if is_path(m) => {
                let p = path_of(m, "map")?;
                Some(match std::fs::read_to_string(&p) {
                    Ok(text) => (text, p.display().to_string()),
                    Err(e) => {
                        let message = format!("{}: {e}", p.display());
                        return raise(py, Err(Failure::Io(e, message)));
                    }
                })
            }
            Some(m) => Some((json_text(m, "map")?, "<map>".to_owned())),
        };
        detached(py, move || {
            let model = RobotModel::from_urdf_file(&path)?;
            let map = match map {
                Some((text, name)) => RobotMap::from_json(&text, &model)
                    .map_err(|e| Failure::value(format!("{name}: {e}")))?,
                None => RobotMap::detect(&model)
                    .map_err(|e| Failure::value(format!("{}: {e}", path.display())))?,
            };
            Ok(Robot {
                model: Arc::new(model),
                map,
            })
        })
    }
}

#[pymethods]
impl Robot {
    #[new]
    #[pyo3(signature = (urdf, map=None))]
    fn py_new(
        py: Python<'_>,
        urdf: &Bound<'_, PyAny>,
        map: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Robot::load(py, urdf, map)
    }

    /// The robot's name (the URDF's ``<robot name>``).
    #[getter]
    fn name(&self) -> String {
        self.model.name().to_owned()
    }

    /// The actuated joints' names, in the URDF's order (the columns of
    /// :attr:`RobotMotion.dof_pos`).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// The body map as a dict of link names (``pelvis``, ``torso``,
    /// ``head``, and ``upper``/``middle``/``lower`` of each leg and arm),
    /// as ``spacetime robot --print-map`` prints it.
    fn map<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v: serde_json::Value = serde_json::from_str(&self.map.to_json(&self.model))
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        to_python(py, &v)
    }

    fn __repr__(&self) -> String {
        format!(
            "<spacetime.Robot '{}': {} joints>",
            self.model.name(),
            self.model.joints().len()
        )
    }
}

/// A robot trajectory: per frame the base (root link) pose and the joint
/// positions, as ``spacetime robot`` writes them. The arrays are those of
/// its NPZ output: :attr:`root_pos` (metres), :attr:`root_rot` (unit
/// quaternions ``x, y, z, w``), :attr:`dof_pos` (radians or metres, the
/// URDF's joint order); Z is up.
#[pyclass(module = "spacetime", name = "RobotMotion", frozen)]
pub(crate) struct RobotMotion {
    model: Arc<RobotModel>,
    motion: spacetime_robot::RobotMotion,
}

#[pymethods]
impl RobotMotion {
    /// Frames per second.
    #[getter]
    fn fps(&self) -> f64 {
        self.motion.fps
    }

    /// The joints' names, the columns of :attr:`dof_pos`.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.motion.joint_names.clone()
    }

    /// The base position per frame, metres, shape ``(frames, 3)``.
    #[getter]
    fn root_pos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let data = self
            .motion
            .base
            .iter()
            .flat_map(|b| b.translation.to_array())
            .collect();
        array(py, (self.motion.len(), 3), data)
    }

    /// The base rotation per frame, unit quaternions ``(x, y, z, w)``,
    /// shape ``(frames, 4)``.
    #[getter]
    fn root_rot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let data = self
            .motion
            .base
            .iter()
            .flat_map(|b| b.rotation.to_array())
            .collect();
        array(py, (self.motion.len(), 4), data)
    }

    /// The joint positions per frame, shape ``(frames, joints)``.
    #[getter]
    fn dof_pos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let data = self.motion.q.iter().flatten().copied().collect();
        array(py, (self.motion.len(), self.motion.joint_names.len()), data)
    }

    fn __len__(&self) -> usize {
        self.motion.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<spacetime.RobotMotion '{}': {} frames at {} fps>",
            self.model.name(),
            self.motion.len(),
            self.motion.fps
        )
    }

    /// The CSV text ``spacetime robot -o OUT.csv`` writes.
    fn to_csv(&self) -> String {
        to_csv(&self.motion)
    }

    /// The JSON text ``spacetime robot -o OUT.json`` writes.
    fn to_json(&self) -> String {
        to_json(&self.motion)
    }

    /// The NPZ bytes ``spacetime robot -o OUT.npz`` writes
    /// (``numpy.load(io.BytesIO(b))`` reads them).
    fn to_npz<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = to_npz(&self.motion)
            .map_err(|e| pyo3::exceptions::PyOSError::new_err(format!("npz: {e}")))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// The robot's link frames as a clip (Y up, centimetres), as
    /// ``spacetime robot -o OUT.bvh`` writes them, for viewing.
    fn to_clip(&self, py: Python<'_>) -> PyResult<Clip> {
        let (model, motion) = (&*self.model, &self.motion);
        detached(py, || {
            Ok(Clip::new(spacetime_robot::output::to_bvh(model, motion)?))
        })
    }

    /// Writes the trajectory as ``spacetime robot -o`` does: CSV, JSON,
    /// NPZ or BVH by the path's extension (or ``format``), atomically;
    /// ``overwrite=False`` refuses to replace a file.
    #[pyo3(signature = (path, *, format=None, overwrite=true))]
    fn write(
        &self,
        py: Python<'_>,
        path: &Bound<'_, PyAny>,
        format: Option<&str>,
        overwrite: bool,
    ) -> PyResult<()> {
        let path = path_of(path, "write")?;
        let format = match format {
            Some(f) => {
                Format::from_path(std::path::Path::new(&format!("x.{f}"))).ok_or_else(|| {
                    pyo3::exceptions::PyValueError::new_err(format!(
                        "format={f:?}: expected csv, json, npz or bvh"
                    ))
                })?
            }
            None => Format::from_path(&path).ok_or_else(|| {
                pyo3::exceptions::PyValueError::new_err(format!(
                    "{}: the extension must be .csv, .json, .npz or .bvh (or give format=)",
                    path.display()
                ))
            })?,
        };
        let (model, motion) = (&*self.model, &self.motion);
        detached(py, || {
            write(model, motion, &path, format, overwrite).map_err(Failure::from)
        })
    }
}

/// Puts a human clip on a humanoid robot, as ``spacetime robot``: the
/// clip scaled to the robot (Y up to Z up, by the leg ratio), per-frame IK
/// goals with the foot contacts held, fitted coarse to fine by multilevel
/// B-spline displacement maps, then the URDF's position and velocity
/// limits.
///
/// ``urdf``: a :class:`Robot` or a URDF path (with ``map`` its body map,
/// as in :class:`Robot`). ``fps``: the output frame rate (the clip is
/// resampled; default the clip's); ``ground``: the ground's height in the
/// robot's world, metres; ``levels``: spline levels; ``per_frame=True``:
/// the per-frame baseline instead of the fit; ``humanoid``: a
/// humanoid-map override of the clip's rig.
///
/// Returns ``(motion, report)``: a :class:`RobotMotion` and ``frames``,
/// ``fps``, ``joints``, ``seconds``, ``fit`` (``None`` per frame) and
/// ``quality``, as ``--json``. The GIL is released during the fit.
#[pyfunction]
#[pyo3(signature = (clip, urdf, *, map=None, fps=None, ground=0.0, levels=4, per_frame=false, humanoid=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn robot<'py>(
    py: Python<'py>,
    clip: PyRef<'py, Clip>,
    urdf: &Bound<'py, PyAny>,
    map: Option<&Bound<'py, PyAny>>,
    fps: Option<f64>,
    ground: f64,
    levels: usize,
    per_frame: bool,
    humanoid: Option<&Bound<'py, PyAny>>,
) -> PyResult<(RobotMotion, Bound<'py, PyAny>)> {
    if !(1..=30).contains(&levels) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "levels={levels}: expected a number of levels from 1 to 30"
        )));
    }
    let loaded;
    let robot: &Robot = match urdf.cast::<Robot>() {
        Ok(r) => {
            if map.is_some_and(|m| !m.is_none()) {
                return Err(pyo3::exceptions::PyValueError::new_err(
                    "map= goes with a URDF path; a Robot has its map (Robot(urdf, map=...))",
                ));
            }
            r.get()
        }
        Err(_) if is_path(urdf) || urdf.is_instance_of::<PyString>() => {
            loaded = Robot::load(py, urdf, map)?;
            &loaded
        }
        Err(_) => {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "urdf: expected a Robot or a URDF path, got {}",
                type_name(urdf)
            )));
        }
    };
    let options = RetargetOptions {
        fps,
        ground,
        levels,
        humanoid: raise(py, optional_names(humanoid)?)?,
        ..RetargetOptions::default()
    };
    let input = &clip.inner;
    let (model, body) = (&*robot.model, &robot.map);
    let (motion, fit, quality, seconds) = detached(py, || {
        let start = std::time::Instant::now();
        let (motion, fit) = if per_frame {
            (per_frame_motion(input, model, body, &options)?, None)
        } else {
            let (m, r) = retarget(input, model, body, &options)?;
            (m, Some(r))
        };
        let seconds = start.elapsed().as_secs_f64();
        let quality = measure(input, model, body, &options, &motion)?;
        Ok((motion, fit, quality, seconds))
    })?;
    let value = serde_json::json!({
        "frames": motion.len(),
        "fps": motion.fps,
        "joints": motion.joint_names,
        "seconds": seconds,
        "fit": fit,
        "quality": quality,
    });
    Ok((
        RobotMotion {
            model: Arc::clone(&robot.model),
            motion,
        },
        to_python(py, &value)?,
    ))
}

/// The per-frame baseline (`--per-frame`).
fn per_frame_motion(
    clip: &spacetime::Clip,
    model: &RobotModel,
    map: &RobotMap,
    options: &RetargetOptions,
) -> Result<spacetime_robot::RobotMotion, Failure> {
    Ok(per_frame(clip, model, map, options)?)
}
