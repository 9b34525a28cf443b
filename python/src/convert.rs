//! Values between Rust and Python: reports (JSON values) as dicts and
//! lists, flat `f64` buffers as NumPy arrays, paths and JSON arguments.

use std::path::PathBuf;

use numpy::PyArray;
use numpy::ndarray::{Array, Dimension, IntoDimension};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use crate::error::Failure;

/// A JSON value as the Python object `json.loads` would make of its text:
/// `None`, `bool`, `int`, `float`, `str`, `list`, `dict` (keys in the
/// value's order). A float that serde_json would print as `null` (NaN,
/// an infinity) is `None` as well, as in the command line's `--json`.
pub(crate) fn to_python<'py>(
    py: Python<'py>,
    value: &serde_json::Value,
) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                match n.as_f64() {
                    Some(x) if x.is_finite() => x.into_pyobject(py)?.into_any(),
                    _ => py.None().into_bound(py),
                }
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(to_python(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, to_python(py, v)?)?;
            }
            dict.into_any()
        }
    })
}

/// A float64 NumPy array of `shape` that takes over `data` (row-major)
/// without copying it.
pub(crate) fn array<'py, D>(
    py: Python<'py>,
    shape: impl IntoDimension<Dim = D>,
    data: Vec<f64>,
) -> PyResult<Bound<'py, PyArray<f64, D>>>
where
    D: Dimension,
{
    let a = Array::from_shape_vec(shape, data).map_err(|e| {
        pyo3::exceptions::PyRuntimeError::new_err(format!(
            "internal error (a bug; please report it): array shape: {e}"
        ))
    })?;
    Ok(PyArray::from_owned_array(py, a))
}

/// A file argument: a `str` or an `os.PathLike` (`pathlib.Path`).
pub(crate) fn path_of(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<PathBuf> {
    obj.extract::<PathBuf>().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "{what}: expected a path (str or os.PathLike), got {}",
            type_name(obj)
        ))
    })
}

/// The type name of `obj`, for messages.
pub(crate) fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map_or_else(|_| "an object".to_owned(), |n| n.to_string())
}

/// Whether `obj` names a file: a `str`, `bytes` path or `os.PathLike`.
pub(crate) fn is_path(obj: &Bound<'_, PyAny>) -> bool {
    obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__").unwrap_or(false)
}

/// A JSON argument given as a Python value (a dict, a list, …): its text
/// as `json.dumps` writes it (`allow_nan=False`, so NaN and infinities
/// are refused here, as JSON has no such numbers).
pub(crate) fn json_text(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    let py = obj.py();
    let kwargs = PyDict::new(py);
    kwargs.set_item("allow_nan", false)?;
    py.import("json")?
        .call_method("dumps", (obj,), Some(&kwargs))
        .and_then(|t| t.extract::<String>())
        .map_err(|e| {
            pyo3::exceptions::PyValueError::new_err(format!("{what}: not a JSON value: {e}"))
        })
}

/// A JSON override given as a file path or a Python value: its text and
/// the name errors give it (the path, or `<what>`). A file that cannot be
/// read is an `OSError` naming it, as on the command line.
pub(crate) fn json_source(
    obj: &Bound<'_, PyAny>,
    what: &str,
) -> PyResult<Result<(String, String), Failure>> {
    if is_path(obj) {
        let path = path_of(obj, what)?;
        Ok(match std::fs::read_to_string(&path) {
            Ok(text) => Ok((text, path.display().to_string())),
            Err(e) => {
                let message = format!("{}: {e}", path.display());
                Err(Failure::Io(e, message))
            }
        })
    } else {
        Ok(Ok((json_text(obj, what)?, format!("<{what}>"))))
    }
}
