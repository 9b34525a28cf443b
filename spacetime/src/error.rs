//! The one error type of the `spacetime` crate.

use std::path::PathBuf;

use crate::message::{escape_controls, shown};

/// Everything that can go wrong with malformed input. Not reaching an IK
/// goal is not an error: solvers report residuals instead.
///
/// Displayed, an error never prints a control character: those of the
/// text it quotes (a joint name, a token, a file name) are escaped
/// (`\x1b`), see [`crate::message`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A skeleton that breaks an invariant of [`crate::Skeleton`].
    InvalidSkeleton {
        /// The joint's name (empty when the skeleton has none).
        joint: String,
        /// What is wrong.
        what: String,
    },
    /// A motion that does not fit its skeleton or holds bad values.
    InvalidMotion {
        /// The frame index.
        frame: usize,
        /// What is wrong.
        what: String,
    },
    /// A malformed BVH (or other text) file.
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
    /// A number outside the range it must lie in: an option, a size, a
    /// scale, a weight.
    OutOfRange {
        /// What the number is (`"character height"`, `"constraint ease"`).
        what: String,
        /// The value given.
        value: f64,
        /// The range it must lie in, in words (`"a positive number"`,
        /// `"a number in (0, 1]"`).
        expected: String,
    },
    /// A frame outside the clip.
    FrameOutOfRange {
        /// What names the frame (`"a constraint"`, `"render"`).
        what: String,
        /// The frame given.
        frame: usize,
        /// The clip's frame count.
        frames: usize,
    },
    /// A frame range that is empty or reaches outside the clip.
    FrameRangeOutOfRange {
        /// What names the range (`"frame range"`, `"hand pin of the left arm"`).
        what: String,
        /// Its first frame.
        start: usize,
        /// One past its last frame.
        end: usize,
        /// The clip's frame count.
        frames: usize,
    },
    /// A joint that the skeleton does not have, or that cannot play the
    /// role asked of it.
    Joint {
        /// The joint, by name (or index, for a joint given by index).
        joint: String,
        /// What is wrong, naming the joint.
        what: String,
    },
    /// A rig without a part that the operation needs (two legs, a head,
    /// an arm).
    MissingPart {
        /// The part (`"legs"`, `"head"`, `"left arm"`).
        part: String,
        /// What needs it, and what the rig lacks.
        what: String,
    },
    /// Inputs that do not fit together: two clips' skeletons, a source and
    /// a target rig, an original and its edit.
    Incompatible {
        /// The first mismatch found.
        what: String,
    },
    /// A malformed value in a file the user gave (a constraint file, a
    /// scene or report JSON) that parsed as JSON: the file and, inside
    /// `what`, the place (a field, a constraint's index and joint).
    InFile {
        /// The file name as given.
        file: String,
        /// Where in the file and what is wrong.
        what: String,
    },
    /// A malformed text argument: scale keys, a part list, a doorway, a
    /// view name, a joint mapping.
    Syntax {
        /// The text as given.
        text: String,
        /// What was expected, quoting the text.
        what: String,
    },
    /// Something asked for that does not exist (an editor pin).
    NotFound {
        /// What was asked for.
        what: String,
    },
    /// An image or animation that could not be encoded or decoded.
    Image {
        /// The encoder's or decoder's message.
        what: String,
    },
    /// An input that must not be empty and is: a clip without frames, a
    /// frame list, a curve without keys, a report without levels.
    Empty {
        /// What is empty, in words.
        what: String,
    },
    /// A value that must be finite and is not (NaN or infinite), or a
    /// degenerate one (a zero axis, a zero quaternion).
    NotFinite {
        /// What value, and where.
        what: String,
    },
    /// An image, plot or grid size outside what can be made.
    SizeOutOfRange {
        /// What the size is of (`"plot size"`, `"terrain grid"`).
        what: String,
        /// Width (columns).
        width: u64,
        /// Height (rows).
        height: u64,
        /// What it must be, in words (`"is outside 64..=8192 pixels per side"`).
        expected: String,
    },
    /// A broken invariant of the library itself (a bug, please report
    /// it), never caused by input.
    Internal(&'static str),
    /// A displacement spline could not be fitted (bad knot spacing or
    /// level count).
    Spline(#[from] bspline_ml::Error),
    /// A file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

impl std::fmt::Display for Error {
    /// The message, with every control character of the text it quotes
    /// escaped ([`crate::message::escape_controls`]) and the joint name of
    /// [`Error::InvalidSkeleton`] cut as [`crate::message::shown`] cuts.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = match self {
            Error::InvalidSkeleton { joint, what } => {
                format!("invalid skeleton at joint '{}': {what}", shown(joint))
            }
            Error::InvalidMotion { frame, what } => {
                format!("invalid motion at frame {frame}: {what}")
            }
            Error::Parse {
                file,
                line,
                column,
                what,
            } => format!("{file}:{line}:{column}: {what}"),
            Error::OutOfRange {
                what,
                value,
                expected,
            } => format!("invalid argument: {what} is {value}, expected {expected}"),
            Error::FrameOutOfRange {
                what,
                frame,
                frames,
            } => format!(
                "invalid argument: {what}: frame {frame} is outside the clip's frames 0..{frames}"
            ),
            Error::FrameRangeOutOfRange {
                what,
                start,
                end,
                frames,
            } => format!(
                "invalid argument: {what}: frames {start}..{end} are empty or outside the clip's frames 0..{frames}"
            ),
            Error::Joint { what, .. }
            | Error::MissingPart { what, .. }
            | Error::Incompatible { what }
            | Error::Syntax { what, .. }
            | Error::NotFound { what }
            | Error::Empty { what }
            | Error::NotFinite { what } => format!("invalid argument: {what}"),
            Error::InFile { file, what } => format!("invalid argument: {file}: {what}"),
            Error::Image { what } => format!("image: {what}"),
            Error::SizeOutOfRange {
                what,
                width,
                height,
                expected,
            } => format!("invalid argument: {what} {width}×{height} {expected}"),
            Error::Internal(what) => format!("internal error (a bug; please report it): {what}"),
            Error::Spline(e) => format!("spline fit: {e}"),
            Error::Io { path, source } => format!("{}: {source}", path.display()),
        };
        f.write_str(&escape_controls(&text))
    }
}

impl Error {
    /// [`Error::OutOfRange`].
    pub(crate) fn out_of_range(
        what: impl Into<String>,
        value: f64,
        expected: impl Into<String>,
    ) -> Error {
        Error::OutOfRange {
            what: what.into(),
            value,
            expected: expected.into(),
        }
    }

    /// [`Error::MissingPart`].
    pub(crate) fn missing_part(part: impl Into<String>, what: impl Into<String>) -> Error {
        Error::MissingPart {
            part: part.into(),
            what: what.into(),
        }
    }

    /// [`Error::Joint`].
    pub(crate) fn joint(joint: impl Into<String>, what: impl Into<String>) -> Error {
        Error::Joint {
            joint: joint.into(),
            what: what.into(),
        }
    }

    /// Whether the error is an invalid argument (a value, a frame, a
    /// joint, a part, a text or a file's field; the variants whose message
    /// starts `invalid argument: `), as opposed to a malformed skeleton,
    /// motion or BVH file, an I/O or image failure, a spline the fitter
    /// cannot use, or a bug.
    #[must_use]
    pub fn is_argument(&self) -> bool {
        matches!(
            self,
            Error::OutOfRange { .. }
                | Error::FrameOutOfRange { .. }
                | Error::FrameRangeOutOfRange { .. }
                | Error::Joint { .. }
                | Error::MissingPart { .. }
                | Error::Incompatible { .. }
                | Error::InFile { .. }
                | Error::Syntax { .. }
                | Error::NotFound { .. }
                | Error::Empty { .. }
                | Error::NotFinite { .. }
                | Error::SizeOutOfRange { .. }
        )
    }

    /// The message without its `invalid argument: ` prefix (for the
    /// editor's API, whose status code already says it).
    #[must_use]
    pub fn message(&self) -> String {
        let s = self.to_string();
        match s.strip_prefix("invalid argument: ") {
            Some(rest) => rest.to_string(),
            None => s,
        }
    }
}
