#![doc = include_str!("../README.md")]

mod exp;
mod hemisphere;
mod jacobian;
mod pose;
#[cfg(any(test, feature = "proptest"))]
pub mod strategies;

pub use exp::{exp, log};
pub use hemisphere::{make_hemisphere_continuous, nearest_sign};
pub use jacobian::{
    left_jacobian, right_jacobian, right_jacobian_inverse, rotated_point_jacobian, skew,
};
pub use pose::{Displacement, Pose, pose_distance};
