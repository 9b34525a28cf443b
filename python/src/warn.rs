//! `spacetime.SpacetimeWarning`: what the command line prints as
//! `warning: …` (and `--strict` makes an error) is a Python warning.

use std::ffi::CString;

use pyo3::prelude::*;

pyo3::create_exception!(
    spacetime,
    SpacetimeWarning,
    pyo3::exceptions::PyUserWarning,
    "Input that spacetime accepted but found odd (more BVH data lines than `Frames:` declares, a terrain steeper than half the character's height, ...): what the command line prints as `warning: ...`. `warnings.simplefilter(\"error\", spacetime.SpacetimeWarning)` makes these errors, as `--strict` does."
);

/// Issues each of `messages` as a [`SpacetimeWarning`]; a filter that
/// turns warnings into errors raises the first.
pub(crate) fn warn_all(py: Python<'_>, messages: &[String]) -> PyResult<()> {
    let category = py.get_type::<SpacetimeWarning>();
    for m in messages {
        // A message never holds a NUL (the library escapes control
        // characters); should one slip through, it is shown escaped.
        let text = CString::new(m.replace('\0', "\\x00")).unwrap_or_default();
        PyErr::warn(py, &category, &text, 1)?;
    }
    Ok(())
}
