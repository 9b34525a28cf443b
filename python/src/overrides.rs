//! Override files of the command line given from Python: a humanoid map
//! (`--humanoid`), a joint mapping (`retarget --map`), a robot body map
//! (`robot --map`), each as a path or as a Python value.

use pyo3::prelude::*;
use spacetime::{HumanoidMap, HumanoidNames, Skeleton};

use crate::convert::json_source;
use crate::error::Failure;

/// The humanoid-map override `obj` (a dict in the `--humanoid` format, or
/// the path of such a file); errors name the file and, for malformed JSON,
/// its line and column, as `--humanoid` does.
pub(crate) fn humanoid_names(obj: &Bound<'_, PyAny>) -> PyResult<Result<HumanoidNames, Failure>> {
    Ok(json_source(obj, "humanoid")?.and_then(|(text, name)| names_of(&text, &name)))
}

fn names_of(text: &str, name: &str) -> Result<HumanoidNames, Failure> {
    HumanoidNames::from_json_str(text).map_err(|e| {
        Failure::value(match e {
            spacetime::Error::Parse {
                line, column, what, ..
            } => format!("{name}:{line}:{column}: {what}"),
            other => format!("{name}: {other}"),
        })
    })
}

/// The humanoid map of `skeleton` with the override `obj`'s parts.
pub(crate) fn humanoid_map(
    obj: &Bound<'_, PyAny>,
    skeleton: &Skeleton,
) -> PyResult<Result<HumanoidMap, Failure>> {
    Ok(json_source(obj, "humanoid")?.and_then(|(text, name)| {
        let names = names_of(&text, &name)?;
        HumanoidMap::detect_with(skeleton, &names)
            .map_err(|e| Failure::value(format!("{name}: {e}")))
    }))
}

/// An optional humanoid override's names (`None` stays `None`).
pub(crate) fn optional_names(
    obj: Option<&Bound<'_, PyAny>>,
) -> PyResult<Result<Option<HumanoidNames>, Failure>> {
    match obj.filter(|o| !o.is_none()) {
        Some(o) => Ok(humanoid_names(o)?.map(Some)),
        None => Ok(Ok(None)),
    }
}

/// An optional humanoid override as the map of `skeleton`.
pub(crate) fn optional_map(
    obj: Option<&Bound<'_, PyAny>>,
    skeleton: &Skeleton,
) -> PyResult<Result<Option<HumanoidMap>, Failure>> {
    match obj.filter(|o| !o.is_none()) {
        Some(o) => Ok(humanoid_map(o, skeleton)?.map(Some)),
        None => Ok(Ok(None)),
    }
}
