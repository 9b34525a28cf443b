#![doc = include_str!("../README.md")]

mod apps;
mod clip;
mod convert;
mod error;
mod frames;
mod overrides;
mod robot;
mod warn;

use pyo3::prelude::*;

/// The native part of the `spacetime` package (import `spacetime`, not
/// this module): hierarchical motion editing of motion-capture clips
/// after Lee & Shin, SIGGRAPH 99.
#[pymodule(name = "_spacetime")]
mod module {
    #[pymodule_export]
    use crate::apps::{edit, morph, retarget, terrain, transition};
    #[pymodule_export]
    use crate::clip::{Clip, example_walk, read_bvh};
    #[pymodule_export]
    use crate::robot::{Robot, RobotMotion, robot};
    #[pymodule_export]
    use crate::warn::SpacetimeWarning;

    use pyo3::prelude::*;

    /// Panics with `message` on the Rust side, for the tests that check a
    /// panic becomes a `RuntimeError` (never a `PanicException`).
    #[pyfunction]
    fn _panic(py: Python<'_>, message: String) -> PyResult<()> {
        crate::error::detached(py, move || -> Result<(), crate::error::Failure> {
            panic!("{message}")
        })
    }

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))
    }
}
