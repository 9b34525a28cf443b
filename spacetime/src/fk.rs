//! Forward kinematics: world positions and orientations of every joint.

use glam::{DQuat, DVec3};
use quatmap::Pose;

use crate::Skeleton;

/// One joint's world transform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTransform {
    /// The joint's position in world coordinates.
    pub position_world: DVec3,
    /// The joint's frame, local to world.
    pub rotation_world: DQuat,
}

impl Default for WorldTransform {
    fn default() -> Self {
        Self {
            position_world: DVec3::ZERO,
            rotation_world: DQuat::IDENTITY,
        }
    }
}

/// Forward kinematics of `pose` into `out` (one entry per joint, resized
/// as needed; no allocation once it has the right length).
///
/// Joint `i`'s world position is its parent's plus the parent's world
/// rotation applied to its local translation, and its world rotation is
/// the parent's times its local rotation:
///
/// ```text
/// x_i = x_parent + R_parent · t_i,    R_i = R_parent · q_i
/// ```
///
/// `t_i` is the joint's OFFSET, or for a joint listed in
/// [`Skeleton::translated_joints`] its per-frame translation from
/// `translations` (same order). The root's position is
/// `pose.root_position` and its rotation `pose.rotations[0]`.
///
/// # Panics
/// If `pose.len() != skeleton.len()` or `translations.len()` differs from
/// the number of translated joints.
pub fn forward_kinematics_into(
    skeleton: &Skeleton,
    pose: &Pose,
    translations: &[DVec3],
    out: &mut Vec<WorldTransform>,
) {
    assert_eq!(pose.len(), skeleton.len(), "pose and skeleton joint counts");
    assert_eq!(
        translations.len(),
        skeleton.translated_joints().len(),
        "translations of translated joints"
    );
    out.resize(skeleton.len(), WorldTransform::default());
    out[0] = WorldTransform {
        position_world: pose.root_position,
        rotation_world: pose.rotations[0],
    };
    let mut next_translated = 0;
    let translated = skeleton.translated_joints();
    for i in 1..skeleton.len() {
        let j = skeleton.joint(i);
        let local = if translated.get(next_translated) == Some(&i) {
            next_translated += 1;
            translations[next_translated - 1]
        } else {
            j.offset
        };
        let p = out[j.parent.unwrap_or(0)];
        out[i] = WorldTransform {
            position_world: p.position_world + p.rotation_world * local,
            rotation_world: p.rotation_world * pose.rotations[i],
        };
    }
}

/// Forward kinematics of `pose`, allocating the result. See
/// [`forward_kinematics_into`].
#[must_use]
pub fn forward_kinematics(
    skeleton: &Skeleton,
    pose: &Pose,
    translations: &[DVec3],
) -> Vec<WorldTransform> {
    let mut out = Vec::with_capacity(skeleton.len());
    forward_kinematics_into(skeleton, pose, translations, &mut out);
    out
}

/// The world position of joint `i`'s End Site, when it has one.
#[must_use]
pub fn end_site_world(skeleton: &Skeleton, world: &[WorldTransform], i: usize) -> Option<DVec3> {
    skeleton
        .joint(i)
        .end_site
        .map(|e| world[i].position_world + world[i].rotation_world * e)
}
