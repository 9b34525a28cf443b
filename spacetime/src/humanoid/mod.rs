//! The humanoid map: which joints of a skeleton are the pelvis, spine,
//! neck, head and the four limbs, found from joint names of the common
//! conventions and checked against the tree structure.

mod detect;
mod map;
mod names;

pub(crate) use map::rest_positions;
pub use map::{HumanoidMap, Limb, LimbId, PartRule};
pub use names::HumanoidNames;

#[cfg(test)]
mod tests;
