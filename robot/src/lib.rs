//! Human motion-capture clips onto humanoid robots described by URDF.
//!
//! The robot is a figure with one-axis joints ([`RobotModel`]); a
//! [`RobotMap`] says which links stand for the pelvis, legs, arms, torso
//! and head (found from the tree itself, or a JSON file); [`retarget()`]
//! scales the human clip to the robot, solves each frame for the robot's
//! base and joints ([`ik`]) and fits the per-frame answers coarse to fine
//! with multilevel B-spline displacement maps, as Lee & Shin's method does
//! for human figures, so the trajectory is smooth by construction and
//! inside the joints' position and velocity limits. [`output`] writes the
//! result as CSV, JSON or NPZ.

mod error;
pub mod ik;
pub mod map;
pub mod model;
pub mod output;
pub mod quality;
pub mod retarget;

pub use error::Error;
pub use map::RobotMap;
pub use model::{Frame, Joint, JointKind, Link, RobotModel};
pub use retarget::{RetargetOptions, RobotMotion, retarget};
