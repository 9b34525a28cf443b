//! BVH files: a streaming reader and a writer.
//!
//! # Conventions
//!
//! These follow Blender, bvhio and pybvh (checked against them on the
//! shared clips with `shared/tools/bvh_fk.py`):
//!
//! * **Units.** Angles in the file are degrees; lengths are the file's own
//!   units, unscaled, and the axes are kept as written (BVH is Y-up by
//!   custom; nothing is swapped).
//! * **Rotation order.** Each joint's rotation channels compose in the
//!   order its `CHANNELS` line lists them, as intrinsic rotations with
//!   column vectors: `Zrotation Xrotation Yrotation` means
//!   `R = R_z(z) · R_x(x) · R_y(y)`. Any of the six Tait–Bryan orders, and a
//!   different one on every joint, is allowed; so are joints with one or two
//!   rotation channels (the missing ones are zero) or none (identity).
//! * **Hierarchy.** A child's world position is its parent's plus the
//!   parent's world rotation applied to the child's OFFSET:
//!   `x_child = x_parent + R_parent · OFFSET_child`, and
//!   `R_child = R_parent · R_local`.
//! * **Root position.** The root's position channels give its absolute
//!   world position: a non-zero root OFFSET is *not* added to them (ACCAD
//!   files have root OFFSETs close to the first frame's position; adding
//!   them would double the translation). A component without a channel
//!   keeps the OFFSET's value, so a root without position channels stands
//!   at its OFFSET in every frame ([`quatmap::Pose::root_position`]).
//! * **Position channels on other joints** replace that joint's OFFSET (as
//!   Blender and bvhio do), component by component: they become the
//!   joint's per-frame local translation ([`crate::Skeleton::translated_joints`],
//!   [`crate::Motion::translations`]), and components without a channel keep
//!   the OFFSET's value.
//! * **Rotations** are stored as unit quaternions ([`quatmap::Pose`]:
//!   `rotations[0]` the root orientation, `rotations[i]` joint `i`'s
//!   rotation relative to its parent).
//!
//! # Reading
//!
//! [`read_bvh`] streams: it holds one line of text at a time in a reused
//! buffer (never the whole file), tokenises on any ASCII whitespace (tabs,
//! runs of spaces, trailing whitespace, CRLF line ends, a missing final
//! newline, a UTF-8 byte-order mark), and parses numbers with or without a
//! leading zero, a decimal point or an exponent (`.0083333`, `5`,
//! `1.2e-05`). Keywords are matched case-insensitively and a joint name is
//! the rest of its line (it may not end in `{`, which would read back as
//! the joint's opening brace). Every error names the line and column and what
//! was expected. A file with fewer data lines than `Frames:` declares is an
//! error (a truncated file is not a shorter clip); extra data lines after
//! the declared frames are ignored with a [`Warning`], and so are three
//! more numbers on an OFFSET line (some tools write the joint's rest
//! rotation there, and their readers take the first three). Values must be
//! finite and at most 10¹² in magnitude ([`MAX_BVH_VALUE`]), and the frame
//! time at least 10⁻¹² s ([`MIN_BVH_FRAME_TIME`]). The caps of `limits.rs`
//! stop a corrupt or hostile file early, each with its line and column: a
//! line of at most [`MAX_BVH_LINE_BYTES`] (never held beyond that),
//! nesting at most [`MAX_BVH_DEPTH`] deep, at most [`MAX_BVH_JOINTS`]
//! joints, at most [`MAX_BVH_FRAME_VALUES`] values (checked at `Frames:`).
//!
//! # Writing
//!
//! [`write_bvh`] writes a clip back with every joint's angles in its own
//! channel order, as continuous curves (unwrapped across ±180°, robust at
//! gimbal lock), streaming, with at most 16 tabs of indentation. It
//! refuses, before writing anything, a clip whose file the reader would
//! refuse. [`write_bvh_file_atomic`] writes through a temporary file and a
//! rename, so an output file is never half-written.

mod euler;
mod lexer;
mod limits;
mod read;
mod write;

pub use limits::{
    MAX_BVH_DEPTH, MAX_BVH_FRAME_VALUES, MAX_BVH_JOINTS, MAX_BVH_LINE_BYTES, MAX_BVH_VALUE,
    MIN_BVH_FRAME_TIME,
};
pub(crate) use limits::{is_frame_time, too_many_values, values_per_frame};
pub use read::{BvhRead, read_bvh, read_bvh_file, read_bvh_str};
pub use write::{is_same_file, write_bvh, write_bvh_file_atomic};

/// Something suspicious in a BVH file that did not stop the read (for
/// example data lines beyond the declared frame count).
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub struct Warning {
    /// The file name as given to the reader.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was found and what the reader did about it.
    pub what: String,
}

impl std::fmt::Display for Warning {
    /// The warning with its control characters escaped, as
    /// [`crate::Error`]'s.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = format!(
            "{}:{}:{}: warning: {}",
            self.file, self.line, self.column, self.what
        );
        f.write_str(&crate::message::escape_controls(&text))
    }
}
