//! The library's errors as Python exceptions, and the guard that keeps
//! panics on the Rust side.
//!
//! - a malformed file, clip or argument ([`spacetime::Error`]'s parse,
//!   skeleton, motion and argument variants, a robot description or map)
//!   is a `ValueError`;
//! - a file that cannot be read or written ([`spacetime::Error::Io`]) is an
//!   `OSError`: `FileNotFoundError`, `PermissionError`, `FileExistsError`,
//!   `IsADirectoryError` or `NotADirectoryError` where the kind says so,
//!   with `errno` set when the system gave one;
//! - a broken invariant of the library ([`spacetime::Error::Internal`], a
//!   panic) is a `RuntimeError` whose message says it is a bug.
//!
//! The message is the command line's (`file:line:column: what` for a
//! file), so a script sees what `spacetime` prints after `error: `.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::exceptions::{
    PyFileExistsError, PyFileNotFoundError, PyIsADirectoryError, PyNotADirectoryError, PyOSError,
    PyPermissionError, PyRuntimeError, PyValueError,
};
use pyo3::prelude::*;

/// What went wrong on the Rust side, held as Rust values while the GIL is
/// released and turned into a Python exception ([`Failure::into_py_err`])
/// once it is held again.
#[derive(Debug)]
pub(crate) enum Failure {
    /// An error of the `spacetime` library.
    Library(spacetime::Error),
    /// An error of the robot crate.
    Robot(spacetime_robot::Error),
    /// A bad argument found by the bindings themselves.
    Value(String),
    /// A file error the bindings met themselves (reading an override
    /// file): the cause and the whole message.
    Io(std::io::Error, String),
    /// A panic of the library: a bug.
    Panic(String),
}

impl From<spacetime::Error> for Failure {
    fn from(e: spacetime::Error) -> Self {
        Failure::Library(e)
    }
}

impl From<spacetime_robot::Error> for Failure {
    fn from(e: spacetime_robot::Error) -> Self {
        match e {
            spacetime_robot::Error::Human(inner) => Failure::Library(inner),
            other => Failure::Robot(other),
        }
    }
}

impl Failure {
    /// A bad argument with `message`.
    pub(crate) fn value(message: impl Into<String>) -> Self {
        Failure::Value(message.into())
    }

    /// The Python exception of this failure's kind, with its message.
    pub(crate) fn into_py_err(self, py: Python<'_>) -> PyErr {
        match self {
            Failure::Library(e) => match &e {
                spacetime::Error::Io { source, .. } => os_error(py, source, e.to_string()),
                spacetime::Error::Internal(_) => PyRuntimeError::new_err(e.to_string()),
                _ => PyValueError::new_err(e.to_string()),
            },
            Failure::Robot(e) => match &e {
                spacetime_robot::Error::Io { source, .. } => os_error(py, source, e.to_string()),
                _ => PyValueError::new_err(e.to_string()),
            },
            Failure::Value(message) => PyValueError::new_err(message),
            Failure::Io(source, message) => os_error(py, &source, message),
            Failure::Panic(message) => PyRuntimeError::new_err(format!(
                "internal error (a bug; please report it): panicked: {}",
                spacetime::message::escape_controls(&message)
            )),
        }
    }
}

/// An `OSError` of the subclass `source`'s kind maps to, with `message`
/// (the whole of `str(e)`) and `errno` when the system gave one.
fn os_error(py: Python<'_>, source: &std::io::Error, message: String) -> PyErr {
    use std::io::ErrorKind;
    let err = match source.kind() {
        ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        ErrorKind::AlreadyExists => {
            PyFileExistsError::new_err(format!("{message} (pass overwrite=True to replace it)"))
        }
        ErrorKind::IsADirectory => PyIsADirectoryError::new_err(message),
        ErrorKind::NotADirectory => PyNotADirectoryError::new_err(message),
        _ => PyOSError::new_err(message),
    };
    if let Some(code) = source.raw_os_error() {
        // Best effort: an exception without `errno` is still the right
        // exception with the right message.
        let _ = err.value(py).setattr("errno", code);
    }
    err
}

/// Runs `f` with the GIL released (so that other Python threads run while
/// a clip is read, fitted or written) and any panic caught: a panic is a
/// bug of the library, raised as a `RuntimeError` that says so, never a
/// `pyo3_runtime.PanicException` (which `except Exception` does not
/// catch).
pub(crate) fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> Result<T, Failure> + Send,
    T: Send,
{
    py.detach(move || guarded(f))
        .map_err(|failure| failure.into_py_err(py))
}

/// Runs `f` with any panic caught as [`Failure::Panic`] (for the short
/// steps that keep the GIL).
pub(crate) fn guarded<T, F>(f: F) -> Result<T, Failure>
where
    F: FnOnce() -> Result<T, Failure>,
{
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let text = payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| (*s).to_owned()))
            .unwrap_or_else(|| "(no message)".to_owned());
        Err(Failure::Panic(text))
    })
}

/// `Result<T, Failure>` as a `PyResult<T>` (with the GIL held).
pub(crate) fn raise<T>(py: Python<'_>, r: Result<T, Failure>) -> PyResult<T> {
    r.map_err(|failure| failure.into_py_err(py))
}
