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
        out[i] = child(out[j.parent.unwrap_or(0)], local, pose.rotations[i]);
    }
}

/// Marks `joint` and its ancestors in `mark` (indexed by joint), stopping
/// at the first one already marked.
pub(crate) fn mark_chain(skeleton: &Skeleton, joint: usize, mark: &mut [bool]) {
    let mut k = Some(joint);
    while let Some(a) = k {
        if mark[a] {
            break;
        }
        mark[a] = true;
        k = skeleton.parent(a);
    }
}

/// The transform of a child at `local` (parent frame) with local rotation
/// `rotation` below `parent`.
#[inline]
fn child(parent: WorldTransform, local: DVec3, rotation: DQuat) -> WorldTransform {
    WorldTransform {
        position_world: parent.position_world + parent.rotation_world * local,
        rotation_world: parent.rotation_world * rotation,
    }
}

/// [`forward_kinematics_into`] for only `joints` (ascending, each joint's
/// parent listed before it): those entries of `out` are written, the
/// others keep whatever they held. For solvers that read only the
/// constrained joints and their ancestors.
pub(crate) fn forward_kinematics_subset_into(
    skeleton: &Skeleton,
    pose: &Pose,
    translations: &[DVec3],
    joints: &[usize],
    out: &mut Vec<WorldTransform>,
) {
    out.resize(skeleton.len(), WorldTransform::default());
    let translated = skeleton.translated_joints();
    let mut k = 0;
    for &i in joints {
        if i == 0 {
            out[0] = WorldTransform {
                position_world: pose.root_position,
                rotation_world: pose.rotations[0],
            };
            continue;
        }
        let j = skeleton.joint(i);
        while translated.get(k).is_some_and(|&t| t < i) {
            k += 1;
        }
        let local = if translated.get(k) == Some(&i) {
            translations[k]
        } else {
            j.offset
        };
        out[i] = child(out[j.parent.unwrap_or(0)], local, pose.rotations[i]);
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use super::*;
    use crate::{Channel, Joint};
    use glam::DQuat;

    /// A chain with a translated joint in the middle and a side branch.
    fn skeleton() -> Skeleton {
        let rot = vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
        let mut pos = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
        pos.extend(rot.clone());
        let joint = |name: &str, parent, x: f64, channels: &Vec<Channel>| Joint {
            name: name.into(),
            parent,
            offset: DVec3::new(x, 1.0, 0.5),
            channels: channels.clone(),
            end_site: None,
        };
        Skeleton::new(vec![
            joint("root", None, 0.0, &pos),
            joint("a", Some(0), 1.0, &rot),
            joint("side", Some(0), -1.0, &rot),
            joint("b", Some(1), 0.5, &pos),
            joint("side2", Some(2), -0.5, &rot),
            joint("c", Some(3), 0.25, &rot),
        ])
        .unwrap()
    }

    /// The subset computes exactly what full forward kinematics does on
    /// its joints, translated joints included, and leaves the others.
    #[test]
    fn subset_matches_full_forward_kinematics() {
        let sk = skeleton();
        assert_eq!(sk.translated_joints(), &[3]);
        let rotations = (0..sk.len())
            .map(|i| {
                DQuat::from_axis_angle(
                    DVec3::new(1.0, 2.0, 0.5 * i as f64).normalize(),
                    0.3 * i as f64,
                )
            })
            .collect();
        let pose = Pose::new(DVec3::new(0.1, 0.9, -0.2), rotations);
        let translations = [DVec3::new(0.7, -0.3, 0.2)];
        let mut full = Vec::new();
        forward_kinematics_into(&sk, &pose, &translations, &mut full);
        let sentinel = WorldTransform {
            position_world: DVec3::splat(7.0),
            rotation_world: DQuat::IDENTITY,
        };
        let mut sub = vec![sentinel; sk.len()];
        forward_kinematics_subset_into(&sk, &pose, &translations, &[0, 1, 3, 5], &mut sub);
        for j in [0, 1, 3, 5] {
            assert_eq!(sub[j], full[j], "joint {j}");
        }
        assert_eq!(sub[2], sentinel);
        assert_eq!(sub[4], sentinel);
        // A subset after the translated joint only.
        let mut sub = vec![sentinel; sk.len()];
        forward_kinematics_subset_into(&sk, &pose, &translations, &[0, 2, 4], &mut sub);
        for j in [0, 2, 4] {
            assert_eq!(sub[j], full[j], "joint {j}");
        }
    }
}
