//! Hierarchical motion editing of motion-capture clips (Lee & Shin,
//! SIGGRAPH 99): skeletons, motions, BVH files, forward kinematics.

mod error;
mod fk;
mod motion;
mod skeleton;

pub use error::Error;
pub use fk::{WorldTransform, end_site_world, forward_kinematics, forward_kinematics_into};
pub use motion::{Clip, Motion};
pub use skeleton::{Channel, Joint, Skeleton};
pub use quatmap::{Displacement, Pose};
