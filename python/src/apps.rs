//! The applications of the paper's Sec. 6 (`retarget`, `terrain`,
//! `morph`, `transition`, `edit`), each a function returning the new clip
//! and its report.
//!
//! Each builds the library's options exactly as the command of the same
//! name does (`cli/src/commands/<name>.rs`) from the same arguments, with
//! the same defaults, so the clip it returns writes the same BVH text as
//! the command's output file. The report is the command's `--json` report
//! without the file names, with the whole fit report under `"fit"`.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use serde_json::json;
use spacetime::LimbId;
use spacetime::apps::edit::{EditSpec, edit_clip};
use spacetime::apps::morph::{MorphOptions, morph as morph_clip, parse_scale_keys};
use spacetime::apps::retarget::{
    JointMapping, PartScales, RetargetOptions, RetargetTarget, retarget as retarget_clip,
};
use spacetime::apps::terrain::{
    Doorway, GridOptions, TerrainEditInfo, TerrainEditOptions, TerrainSource, terrain_edit,
};
use spacetime::apps::transition::{TransitionOptions, transition as transition_clips};

use crate::clip::{Clip, read_clip};
use crate::convert::{is_path, json_source, json_text, path_of, to_python, type_name};
use crate::error::{Failure, detached, raise};
use crate::frames::range_of;
use crate::overrides::{optional_map, optional_names};
use crate::warn::warn_all;

/// A new clip and its report, as the applications return them.
type Edited<'py> = (Clip, Bound<'py, PyAny>);

/// `f`'s result and its wall time, seconds (the report's `seconds`: the
/// library call alone, without the bindings' conversions).
fn timed<T>(f: impl FnOnce() -> Result<T, Failure>) -> Result<(T, f64), Failure> {
    let start = std::time::Instant::now();
    let r = f()?;
    Ok((r, start.elapsed().as_secs_f64()))
}

/// `levels` as the command line's `--levels` accepts it: 1 to 30.
fn check_levels(levels: usize) -> PyResult<()> {
    if (1..=30).contains(&levels) {
        Ok(())
    } else {
        Err(pyo3::exceptions::PyValueError::new_err(format!(
            "levels={levels}: expected a number of levels from 1 to 30"
        )))
    }
}

/// A `{part: value}` dict or the command line's `PART=VALUE,…` text as
/// that text (a float is written so that it parses back to itself).
fn spec_of(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(s.to_cow()?.into_owned());
    }
    let Ok(d) = obj.cast::<PyDict>() else {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{what}: expected a dict such as {{\"legs\": 1.2}} or text such as \"legs=1.2\", got {}",
            type_name(obj)
        )));
    };
    let mut items = Vec::with_capacity(d.len());
    for (k, v) in d.iter() {
        let k: String = k.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!("{what}: a part name is not a str"))
        })?;
        let v: f64 = v.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!(
                "{what}: the value of {k:?} is not a number"
            ))
        })?;
        items.push(format!("{k}={v}"));
    }
    Ok(items.join(","))
}

/// Retargets ``clip`` onto a character with other proportions (paper
/// Sec. 6), as ``spacetime retarget``.
///
/// Give exactly one of ``scale`` (per-part factors of the clip's own
/// skeleton: ``{"legs": 1.2, "arms": 0.9}`` or ``"legs=1.2,arms=0.9"``;
/// parts ``all``, ``legs``, ``arms``, ``spine``, ``head``) and ``target``
/// (a :class:`Clip` or BVH path whose skeleton is the target character).
/// ``mapping``: source joint name → target joint name (a dict, or a JSON
/// file's path) ahead of the humanoid map and equal names. ``pin_hands``:
/// frame ranges over which the hands keep the source's world positions,
/// each ``"A..B"``, ``"left:A..B"``, ``"right:A..B"``, ``(start, end)``
/// or ``("left", start, end)`` (end exclusive, negative from the end).
/// ``levels``: fitting levels (1–30); ``limits=False``: no joint limits
/// (``--no-limits``); ``humanoid`` / ``target_humanoid``: humanoid-map
/// overrides of the source and target rigs (dict or file path).
///
/// Returns ``(clip, report)``: the report holds ``height``,
/// ``source_height``, ``leg_ratio``, ``contacts``, ``pinned_frames``,
/// ``constraints``, ``initial_max_error_percent``, ``levels``,
/// ``matched``, ``unmatched_target`` (as ``--json``), ``fit`` and
/// ``seconds`` (the library call's wall time). The GIL is released during
/// the fit.
#[pyfunction]
#[pyo3(signature = (clip, *, scale=None, target=None, mapping=None, pin_hands=None, levels=4, limits=true, humanoid=None, target_humanoid=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn retarget<'py>(
    py: Python<'py>,
    clip: PyRef<'py, Clip>,
    scale: Option<&Bound<'py, PyAny>>,
    target: Option<&Bound<'py, PyAny>>,
    mapping: Option<&Bound<'py, PyAny>>,
    pin_hands: Option<&Bound<'py, PyAny>>,
    levels: usize,
    limits: bool,
    humanoid: Option<&Bound<'py, PyAny>>,
    target_humanoid: Option<&Bound<'py, PyAny>>,
) -> PyResult<Edited<'py>> {
    check_levels(levels)?;
    let scale = scale.filter(|s| !s.is_none());
    let target = target.filter(|t| !t.is_none());
    let target = match (target, scale) {
        (Some(_), Some(_)) => {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "give target= or scale=, not both",
            ));
        }
        (None, None) => {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "give target=CLIP (or a BVH path) or scale={\"legs\": 1.2, ...}",
            ));
        }
        (Some(t), None) => {
            let skeleton = match t.cast::<Clip>() {
                Ok(c) => c.get().inner.skeleton.clone(),
                Err(_) => read_clip(py, path_of(t, "target")?)?.inner.skeleton,
            };
            RetargetTarget::Skeleton(skeleton)
        }
        (None, Some(s)) => {
            let spec = spec_of(s, "scale")?;
            RetargetTarget::Scale(raise(py, PartScales::parse(&spec).map_err(Failure::from))?)
        }
    };
    let mapping = match mapping.filter(|m| !m.is_none()) {
        None => None,
        Some(m) if is_path(m) => {
            let (text, name) = raise(py, json_source(m, "mapping")?)?;
            Some(raise(
                py,
                JointMapping::from_json_str(&text)
                    .map_err(|e| Failure::value(format!("{name}: {e}"))),
            )?)
        }
        Some(m) => {
            let d = m.cast::<PyDict>().map_err(|_| {
                pyo3::exceptions::PyTypeError::new_err(format!(
                    "mapping: expected a dict of joint names or a JSON file's path, got {}",
                    type_name(m)
                ))
            })?;
            let pairs: Vec<(String, String)> = d
                .iter()
                .map(|(k, v)| Ok((k.extract::<String>()?, v.extract::<String>()?)))
                .collect::<PyResult<_>>()
                .map_err(|_: PyErr| {
                    pyo3::exceptions::PyTypeError::new_err(
                        "mapping: every source and target joint name must be a str",
                    )
                })?;
            Some(raise(py, JointMapping::new(pairs).map_err(Failure::from))?)
        }
    };
    let frames = clip.inner.motion.len();
    let mut pins = Vec::new();
    if let Some(p) = pin_hands.filter(|p| !p.is_none()) {
        let items: Vec<Bound<'py, PyAny>> = if p.is_instance_of::<PyString>() {
            vec![p.clone()]
        } else {
            p.try_iter()?.collect::<PyResult<_>>()?
        };
        for item in &items {
            pins.extend(pin_of(item, frames)?);
        }
    }
    let humanoid = raise(py, optional_names(humanoid)?)?;
    let target_humanoid = raise(py, optional_names(target_humanoid)?)?;
    // As `retarget_one` of the command.
    let defaults = RetargetOptions::default();
    let fit = defaults.fit.clone().levels(levels);
    let mut options = defaults.fit(fit);
    if !limits {
        options = options.limits(None);
    }
    if let Some(m) = mapping {
        options = options.mapping(m);
    }
    if let Some(n) = humanoid {
        options = options.humanoid(n);
    }
    if let Some(n) = target_humanoid {
        options = options.target_humanoid(n);
    }
    for (arm, range) in pins {
        options = options.pin_hand(arm, range);
    }
    let source = &clip.inner;
    let ((out, r), seconds) = detached(py, || {
        timed(|| retarget_clip(source, &target, &options).map_err(Failure::from))
    })?;
    let mut value = r.to_json();
    if let Some(o) = value.as_object_mut() {
        o.insert("fit".into(), json!(r.fit));
        o.insert("seconds".into(), json!(seconds));
    }
    Ok((Clip::new(out), to_python(py, &value)?))
}

/// One `pin_hands` item: the arms it pins and its frames.
fn pin_of(
    item: &Bound<'_, PyAny>,
    frames: usize,
) -> PyResult<Vec<(LimbId, std::ops::Range<usize>)>> {
    let bad = |m: String| pyo3::exceptions::PyValueError::new_err(format!("pin_hands: {m}"));
    let side = |s: &str| match s {
        "left" => Ok(vec![LimbId::LeftArm]),
        "right" => Ok(vec![LimbId::RightArm]),
        other => Err(bad(format!("'{other}' is not left or right"))),
    };
    let both = vec![LimbId::LeftArm, LimbId::RightArm];
    let (arms, range) = if let Ok(s) = item.cast::<PyString>() {
        let s = s.to_cow()?;
        match s.split_once(':') {
            Some((arm, r)) => (side(arm)?, range_of(&PyString::new(item.py(), r), frames)),
            None => (both, range_of(item, frames)),
        }
    } else if let Ok((arm, a, b)) = item.extract::<(String, i64, i64)>() {
        (
            side(&arm)?,
            range_of(&(a, b).into_pyobject(item.py())?.into_any(), frames),
        )
    } else {
        (both, range_of(item, frames))
    };
    let range = range.map_err(bad)?;
    Ok(arms.into_iter().map(|a| (a, range.clone())).collect())
}

/// A `u64` seed from any integer the command line's `--seed` takes: a
/// `u64`, or a negative `i64` as its 64-bit two's complement, so every
/// integer in `i64::MIN..=u64::MAX` names its own terrain.
fn seed_of(seed: i128) -> PyResult<u64> {
    if let Ok(v) = u64::try_from(seed) {
        return Ok(v);
    }
    match i64::try_from(seed) {
        Ok(v) => Ok(v as u64),
        Err(_) => Err(pyo3::exceptions::PyValueError::new_err(format!(
            "seed={seed}: expected an integer that fits in 64 bits"
        ))),
    }
}

/// One doorway: `(x0, z0, x1, z1, height)` or the command line's
/// `"x0,z0,x1,z1,height"`.
fn doorway_of(obj: &Bound<'_, PyAny>) -> PyResult<Result<Doorway, Failure>> {
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(s.to_cow()?.parse::<Doorway>().map_err(Failure::from));
    }
    let (x0, z0, x1, z1, h): (f64, f64, f64, f64, f64) = obj.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "doorways: expected (x0, z0, x1, z1, height) or \"x0,z0,x1,z1,height\", got {}",
            type_name(obj)
        ))
    })?;
    Ok(Doorway::new(x0, z0, x1, z1, h).map_err(Failure::from))
}

/// Walks ``clip`` over rough terrain and under doorways (paper Sec. 6), as
/// ``spacetime terrain``.
///
/// The terrain is random (``seed``: any integer; ``amplitude``: control
/// heights within ± this fraction of the character height; ``spacing``:
/// control-point spacing in world units, default 80 % of the height) or a
/// grid file (``grid``: CSV or binary PGM, with ``cell`` its cell size,
/// ``height_scale``, ``height_offset`` and ``origin`` ``(x, z)`` of its
/// first sample, default centred under the walk). ``doorways``: each
/// ``(x0, z0, x1, z1, height)`` in world units, which the head and chest
/// pass below. ``max_tilt``: the largest tilt of a planted foot, degrees.
/// ``levels`` (at most; the fit stops at a level whose max error is at
/// most 0.25 % of the height) and ``coarsest_spacing`` (frames per knot):
/// the fit; ``limits=False``: no joint limits; ``humanoid``: a
/// humanoid-map override. ``scene=True`` adds the terrain and doorways
/// (``--scene``'s JSON) to the report as ``scene``.
///
/// Returns ``(clip, report)``: ``height``, ``ground``, ``contacts`` (per
/// contact its ``foot``, ``frames``, ``lift`` and ``tilt_degrees``),
/// ``doorway_frames`` and ``fit``, as ``--json``, and ``seconds`` (the
/// library call's wall time). A terrain steeper than
/// half the character's height is a :class:`SpacetimeWarning`. The GIL is
/// released during the fit.
#[pyfunction]
#[pyo3(signature = (clip, *, seed=1, amplitude=0.15, spacing=None, grid=None, cell=None, height_scale=1.0, height_offset=0.0, origin=None, doorways=None, max_tilt=20.0, levels=4, coarsest_spacing=16.0, limits=true, humanoid=None, scene=false))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn terrain<'py>(
    py: Python<'py>,
    clip: PyRef<'py, Clip>,
    seed: i128,
    amplitude: f64,
    spacing: Option<f64>,
    grid: Option<&Bound<'py, PyAny>>,
    cell: Option<f64>,
    height_scale: f64,
    height_offset: f64,
    origin: Option<(f64, f64)>,
    doorways: Option<&Bound<'py, PyAny>>,
    max_tilt: f64,
    levels: usize,
    coarsest_spacing: f64,
    limits: bool,
    humanoid: Option<&Bound<'py, PyAny>>,
    scene: bool,
) -> PyResult<Edited<'py>> {
    check_levels(levels)?;
    let seed = seed_of(seed)?;
    let mut warnings = Vec::new();
    let value_error = |m: &str| pyo3::exceptions::PyValueError::new_err(m.to_owned());
    let source = match grid.filter(|g| !g.is_none()) {
        Some(g) => {
            let path = path_of(g, "grid")?;
            let Some(cell) = cell else {
                return Err(value_error("grid= needs cell=, the grid's cell size"));
            };
            let mut o = GridOptions::new(cell)
                .scale(height_scale)
                .offset(height_offset);
            if let Some((x, z)) = origin {
                o = o.origin(x, z);
            }
            let terrain = detached(py, || {
                spacetime::Terrain::read_grid_file(&path, &o).map_err(Failure::from)
            })?;
            TerrainSource::Given {
                terrain,
                centre: origin.is_none(),
            }
        }
        None => {
            if !(amplitude.is_finite() && amplitude >= 0.0) {
                return Err(value_error(&format!(
                    "amplitude={amplitude} must be a non-negative number"
                )));
            }
            if let Some(s) = spacing
                && !(s.is_finite() && s > 0.0)
            {
                return Err(value_error(&format!(
                    "spacing={s} must be a positive length"
                )));
            }
            if amplitude > 0.5 {
                warnings.push(format!(
                    "amplitude={amplitude}: control heights up to ±{:.0} % of the character's height; a terrain that steep is more climbing than walking",
                    100.0 * amplitude
                ));
            }
            TerrainSource::Random {
                amplitude,
                spacing,
                seed,
            }
        }
    };
    let mut doors = Vec::new();
    if let Some(d) = doorways.filter(|d| !d.is_none()) {
        for item in d.try_iter()? {
            doors.push(raise(py, doorway_of(&item?)?)?);
        }
    }
    let mut options = TerrainEditOptions {
        terrain: source,
        doorways: doors,
        max_tilt_degrees: max_tilt,
        ..TerrainEditOptions::default()
    };
    if !limits {
        options.limits = None;
    }
    options.fit = options
        .fit
        .levels(levels)
        .coarsest_spacing(coarsest_spacing);
    if let Some(map) = raise(py, optional_map(humanoid, &clip.inner.skeleton)?)? {
        options.fit = options.fit.humanoid(map);
    }
    let input = &clip.inner;
    let ((out, r, info), seconds) = detached(py, || {
        timed(|| terrain_edit(input, &options).map_err(Failure::from))
    })?;
    warnings.extend(steepness(&info));
    warn_all(py, &warnings)?;
    let mut value = info.to_json();
    if let Some(o) = value.as_object_mut() {
        o.insert("fit".into(), json!(r));
        o.insert("seconds".into(), json!(seconds));
    }
    if scene && let Some(obj) = value.as_object_mut() {
        let s = serde_json::to_value(&info.scene).map_err(|e| {
            pyo3::exceptions::PyRuntimeError::new_err(format!(
                "internal error (a bug; please report it): the scene did not serialise: {e}"
            ))
        })?;
        obj.insert("scene".into(), s);
    }
    Ok((Clip::new(out), to_python(py, &value)?))
}

/// The command's warning where the planted feet's heights span more than
/// half the character's height.
fn steepness(info: &TerrainEditInfo) -> Option<String> {
    info.steepness_percent().map(|span| {
        format!(
            "the planted feet's heights span {span:.0} % of the character's height; a terrain that steep is more climbing than walking (lower amplitude)"
        )
    })
}

/// The scale-key specs of `keys` in the command line's `PART=F:S,…` form.
fn key_specs(keys: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(s) = keys.cast::<PyString>() {
        return Ok(vec![s.to_cow()?.into_owned()]);
    }
    if let Ok(d) = keys.cast::<PyDict>() {
        let mut specs = Vec::with_capacity(d.len());
        for (part, curve) in d.iter() {
            let part: String = part.extract().map_err(|_| {
                pyo3::exceptions::PyTypeError::new_err("keys: a part name is not a str")
            })?;
            let text = if let Ok(s) = curve.cast::<PyString>() {
                s.to_cow()?.into_owned()
            } else {
                let pairs: Vec<(f64, f64)> = curve.extract().map_err(|_| {
                    pyo3::exceptions::PyTypeError::new_err(format!(
                        "keys[{part:?}]: expected [(frame, scale), ...] or \"F:S,F:S\", got {}",
                        type_name(&curve)
                    ))
                })?;
                pairs
                    .iter()
                    .map(|(f, s)| format!("{f}:{s}"))
                    .collect::<Vec<_>>()
                    .join(",")
            };
            specs.push(format!("{part}={text}"));
        }
        return Ok(specs);
    }
    keys.extract::<Vec<String>>().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "keys: expected {{\"legs\": [(0, 1.0), (100, 1.5)]}}, \"legs=0:1.0,100:1.5\" or a list of such texts, got {}",
            type_name(keys)
        ))
    })
}

/// Morphs the character's proportions over time (paper Sec. 6, Figure
/// 5(d)), keeping the stride and the planted feet, as ``spacetime morph``.
///
/// ``keys``: per body part (``legs``, ``arms``, ``spine``, ``head``,
/// ``all``) its scale keys, ``{"legs": [(0, 1.0), (100, 1.5), (200,
/// 0.8)]}`` or the command line's ``"legs=0:1.0,100:1.5,200:0.8"`` (or a
/// list of those); frames are the clip's. ``levels``, ``limits`` and
/// ``humanoid`` as in :func:`retarget`.
///
/// Returns ``(clip, report)`` with the fit report under ``fit`` and the
/// library call's wall time under ``seconds``; the clip's scaled joints have position channels (a BVH skeleton is fixed).
/// The GIL is released during the fit.
#[pyfunction]
#[pyo3(signature = (clip, keys, *, levels=4, limits=true, humanoid=None))]
pub(crate) fn morph<'py>(
    py: Python<'py>,
    clip: PyRef<'py, Clip>,
    keys: &Bound<'py, PyAny>,
    levels: usize,
    limits: bool,
    humanoid: Option<&Bound<'py, PyAny>>,
) -> PyResult<Edited<'py>> {
    check_levels(levels)?;
    let mut options = MorphOptions::default();
    for spec in key_specs(keys)? {
        let (part, curve) = raise(py, parse_scale_keys(&spec).map_err(Failure::from))?;
        options = options.curve(part, curve);
    }
    options.fit = options.fit.levels(levels);
    if !limits {
        options = options.limits(None);
    }
    if let Some(map) = raise(py, optional_map(humanoid, &clip.inner.skeleton)?)? {
        options.fit = options.fit.humanoid(map);
    }
    let input = &clip.inner;
    let ((out, r), seconds) = detached(py, || {
        timed(|| morph_clip(input, &options).map_err(Failure::from))
    })?;
    let value = json!({ "fit": r, "seconds": seconds });
    Ok((Clip::new(out), to_python(py, &value)?))
}

/// A transition from clip ``a`` into clip ``b`` (paper Sec. 6, Figure
/// 5(e)): time-warped, aligned, blended over a window, the foot contacts
/// enforced, as ``spacetime transition``.
///
/// ``at``: A's frame where the window starts (default: around A's last
/// usable left-foot contact start); ``window``: its length in frames
/// (default one second); ``b_start``: B's frame to line up with the window
/// start (default: B's first usable left-foot contact). ``levels``,
/// ``limits`` and ``humanoid`` (of A's rig) as in :func:`retarget`.
///
/// Returns ``(clip, report)``: ``transition`` (the window, keys, heading,
/// translation and held contacts chosen), ``fit`` and ``seconds``. The GIL
/// is released during the fit.
#[pyfunction]
#[pyo3(signature = (a, b, *, at=None, window=None, b_start=None, levels=4, limits=true, humanoid=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn transition<'py>(
    py: Python<'py>,
    a: PyRef<'py, Clip>,
    b: PyRef<'py, Clip>,
    at: Option<usize>,
    window: Option<usize>,
    b_start: Option<usize>,
    levels: usize,
    limits: bool,
    humanoid: Option<&Bound<'py, PyAny>>,
) -> PyResult<Edited<'py>> {
    check_levels(levels)?;
    let mut options = TransitionOptions::default();
    options.at = at;
    options.window = window;
    options.b_start = b_start;
    options.fit = options.fit.levels(levels);
    if !limits {
        options.limits = None;
    }
    if let Some(map) = raise(py, optional_map(humanoid, &a.inner.skeleton)?)? {
        options.fit = options.fit.humanoid(map);
    }
    let (ca, cb) = (&a.inner, &b.inner);
    let ((out, r, info), seconds) = detached(py, || {
        timed(|| transition_clips(ca, cb, &options).map_err(Failure::from))
    })?;
    let value = json!({ "transition": info, "fit": r, "seconds": seconds });
    Ok((Clip::new(out), to_python(py, &value)?))
}

/// Edits ``clip`` to meet constraints (direct manipulation, paper Sec. 4
/// and 6), as ``spacetime edit --constraints FILE.json``; the format is
/// ``docs/constraints.md``.
///
/// ``constraints``: the constraints (a list of dicts such as ``{"frames":
/// [40, 60], "joint": "LeftHand", "position": [10, 120, 30]}``), a whole
/// constraint file as a dict (``{"constraints": [...], "levels": 6}``),
/// or a constraint file's path (errors then name it, with line and column
/// for malformed JSON). ``levels``, ``coarsest_spacing`` and ``feet`` set
/// the file's fields of those names where the constraints are a list or a
/// dict (a field given both in the dict and as a keyword is an error).
/// ``limits`` and ``humanoid`` as in :func:`retarget`.
///
/// Returns ``(clip, report)`` with the fit report (``--json``'s) under
/// ``fit`` and the library call's wall time under ``seconds``. The GIL is
/// released during the fit.
#[pyfunction]
#[pyo3(signature = (clip, constraints, *, levels=None, coarsest_spacing=None, feet=None, limits=true, humanoid=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn edit<'py>(
    py: Python<'py>,
    clip: PyRef<'py, Clip>,
    constraints: &Bound<'py, PyAny>,
    levels: Option<usize>,
    coarsest_spacing: Option<f64>,
    feet: Option<&Bound<'py, PyAny>>,
    limits: bool,
    humanoid: Option<&Bound<'py, PyAny>>,
) -> PyResult<Edited<'py>> {
    let extra = levels.is_some() || coarsest_spacing.is_some() || feet.is_some();
    let (text, name) = if is_path(constraints) {
        if extra {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "levels=, coarsest_spacing= and feet= go with constraints given as a list or dict; a constraint file sets them itself",
            ));
        }
        raise(py, json_source(constraints, "constraints")?)?
    } else {
        let file = if let Ok(d) = constraints.cast::<PyDict>() {
            d.copy()?
        } else if constraints.is_instance_of::<PyList>() || constraints.hasattr("__iter__")? {
            let d = PyDict::new(py);
            d.set_item(
                "constraints",
                PyList::new(py, constraints.try_iter()?.collect::<PyResult<Vec<_>>>()?)?,
            )?;
            d
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "constraints: expected a list of constraints, a constraint file as a dict or its path, got {}",
                type_name(constraints)
            )));
        };
        let fields: [(&str, Option<Bound<'py, PyAny>>); 3] = [
            (
                "levels",
                levels
                    .map(|l| l.into_pyobject(py))
                    .transpose()?
                    .map(|v| v.into_any()),
            ),
            (
                "coarsest_spacing",
                coarsest_spacing
                    .map(|s| s.into_pyobject(py))
                    .transpose()?
                    .map(|v| v.into_any()),
            ),
            ("feet", feet.cloned()),
        ];
        for (key, v) in fields {
            if let Some(v) = v {
                if file.contains(key)? {
                    return Err(pyo3::exceptions::PyValueError::new_err(format!(
                        "{key} is given both in the constraint dict and as {key}="
                    )));
                }
                file.set_item(key, v)?;
            }
        }
        (json_text(&file, "constraints")?, "<constraints>".to_owned())
    };
    let input = &clip.inner;
    let mut spec = raise(
        py,
        EditSpec::from_json_str(&text, &name, &input.skeleton, input.motion.len())
            .map_err(Failure::from),
    )?;
    if !limits {
        spec.limits = None;
    }
    if let Some(map) = raise(py, optional_map(humanoid, &input.skeleton)?)? {
        spec.fit = spec.fit.humanoid(map);
    }
    let ((out, r), seconds) = detached(py, || {
        timed(|| edit_clip(input, &spec).map_err(Failure::from))
    })?;
    let value = json!({ "fit": r, "seconds": seconds });
    Ok((Clip::new(out), to_python(py, &value)?))
}
