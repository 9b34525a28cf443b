//! The robot crate's error type.

use std::path::PathBuf;

/// What can go wrong loading a robot, mapping it or retargeting onto it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The robot description could not be read or parsed as URDF.
    #[error("{}: not a readable URDF robot description: {message}", path.display())]
    Urdf {
        /// The file (or `<string>`).
        path: PathBuf,
        /// What the reader said.
        message: String,
    },
    /// One element of the robot description is wrong.
    #[error("{}: {element}: {problem}", path.display())]
    Element {
        /// The file (or `<string>`).
        path: PathBuf,
        /// The element, e.g. `joint 'left_knee_joint'`.
        element: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The robot has no recognisable body part, or a map names one wrongly.
    #[error("robot map: {0}")]
    Map(String),
    /// An option is out of range.
    #[error("{what} is {value}, expected {expected}")]
    OutOfRange {
        /// The option.
        what: String,
        /// Its value.
        value: f64,
        /// The range it must be in.
        expected: String,
    },
    /// A robot motion file could not be read back.
    #[error("{}: {problem}", path.display())]
    MotionFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// An error of the human side (reading the clip, its contacts, its map).
    #[error(transparent)]
    Human(#[from] spacetime::Error),
    /// Writing or reading a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

impl Error {
    pub(crate) fn element(
        path: &std::path::Path,
        element: impl Into<String>,
        problem: impl Into<String>,
    ) -> Error {
        Error::Element {
            path: path.to_path_buf(),
            element: element.into(),
            problem: problem.into(),
        }
    }
}
