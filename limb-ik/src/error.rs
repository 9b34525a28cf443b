//! The crate's one error type: malformed input only.

use thiserror::Error;

/// Malformed input to a constructor or a solve.
///
/// Not reaching a goal is never an error: it is reported by
/// [`LimbStatus`](crate::LimbStatus) and the residual of a
/// [`LimbSolution`](crate::LimbSolution).
#[derive(Clone, Copy, Debug, PartialEq, Error)]
#[non_exhaustive]
pub enum LimbIkError {
    /// An input value is NaN or infinite (or a difference of inputs
    /// overflows).
    #[error("{what} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
    },
    /// A bone is too short or too long to be solved reliably.
    #[error(
        "{segment} segment length {length} is outside [{min}, {max}] (limb-ik rejects zero-ish and astronomically long bones)"
    )]
    SegmentLength {
        /// `"upper"` or `"lower"`.
        segment: &'static str,
        /// The length given.
        length: f64,
        /// Shortest accepted length.
        min: f64,
        /// Longest accepted length.
        max: f64,
    },
    /// A direction (hinge axis, pole) was given as the zero vector.
    #[error("{what} is the zero vector")]
    ZeroDirection {
        /// Which input.
        what: &'static str,
    },
    /// The hinge axis (nearly) passes through the shoulder or the wrist, so
    /// the hinge cannot change the shoulder–wrist distance (`r1` or `r2` of
    /// Eq. 7 is zero).
    #[error(
        "the hinge axis passes within {distance} of the {joint} (segment length {length}); Eq. 7 needs r1, r2 > 0"
    )]
    HingeAxisThroughJoint {
        /// `"shoulder"` or `"wrist"`.
        joint: &'static str,
        /// Distance `r1` or `r2` from the axis to that joint.
        distance: f64,
        /// The adjacent segment's length.
        length: f64,
    },
    /// A quaternion was (nearly) zero, so it names no rotation.
    #[error("{what} is a zero quaternion")]
    ZeroQuaternion {
        /// Which input.
        what: &'static str,
    },
    /// Hinge limits with `min > max` or a span over a full turn.
    #[error("hinge limits [{min}, {max}] rad: need min <= max and max - min <= 2π")]
    InvalidLimits {
        /// Lower limit, radians.
        min: f64,
        /// Upper limit, radians.
        max: f64,
    },
    /// The pole and the fallback pole are (nearly) parallel, so the fallback
    /// cannot stand in when the shoulder–wrist axis points at the pole.
    #[error("pole and fallback pole are parallel (|pole × fallback| = {sine} < {min})")]
    ParallelPoles {
        /// Sine of the angle between them.
        sine: f64,
        /// Smallest accepted sine.
        min: f64,
    },
    /// The reference pose is a straight limb and no hinge axis could be
    /// derived: give `fallback_hinge_axis_upper` in the
    /// [`ReferencePose`](crate::ReferencePose).
    #[error(
        "the reference limb is straight and neither the fallback axis nor the elbow rotation gives a hinge axis across the bone"
    )]
    StraightReferenceLimb,
}
