#![doc = include_str!("../README.md")]

mod elbow;
mod error;
mod finite;
mod limb;
mod limits;
mod solve;
mod swivel;

pub use error::LimbIkError;
pub use limb::{
    Limb, LimbBuilder, MAX_SEGMENT_LENGTH, MIN_AXIS_DISTANCE_RATIO, MIN_POLE_SINE,
    MIN_SEGMENT_LENGTH, ReferencePose,
};
pub use limits::HingeLimits;
pub use solve::{LimbGoal, LimbSolution, LimbStatus, PreparedLimbGoal, SolveOptions};
