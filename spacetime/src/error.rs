//! The one error type of the `spacetime` crate.

use std::path::PathBuf;

/// Everything that can go wrong with malformed input. Not reaching an IK
/// goal is not an error: solvers report residuals instead.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A skeleton that breaks an invariant of [`crate::Skeleton`].
    #[error("invalid skeleton at joint '{joint}': {what}")]
    InvalidSkeleton {
        /// The joint's name (empty when the skeleton has none).
        joint: String,
        /// What is wrong.
        what: String,
    },
    /// A motion that does not fit its skeleton or holds bad values.
    #[error("invalid motion at frame {frame}: {what}")]
    InvalidMotion {
        /// The frame index.
        frame: usize,
        /// What is wrong.
        what: String,
    },
    /// A malformed BVH (or other text) file.
    #[error("{file}:{line}:{column}: {what}")]
    Parse {
        /// The file name as given (or `<input>` for in-memory text).
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was expected and what was found.
        what: String,
    },
    /// An invalid argument (frame range, fps, option value).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A displacement spline could not be fitted (bad knot spacing or
    /// level count).
    #[error("spline fit: {0}")]
    Spline(#[from] bspline_ml::Error),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}
