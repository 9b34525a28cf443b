//! The joint that carries a clip's travel, and keeping an edit's travel on
//! it.
//!
//! Most rigs carry the global translation and heading on the root's
//! position and rotation channels. Some keep the root still and carry the
//! travel on a child: the Bandai rig's `joint_Root` is zero in every frame
//! and its child `Hips` has six channels that hold the walk
//! ([`Skeleton::translated_joints`], [`Motion::frame_translations`]).
//!
//! The fitter displaces only the root's position and every joint's
//! rotation (Eq. 5; a translated joint's translation is not a degree of
//! freedom), so an edit of such a clip comes out with its displacement on
//! the still root. [`TravelJoint::carry`] writes the same motion back with
//! the joints above the travel joint at their still values and the
//! difference in the travel joint's own channels: every joint's world
//! transform is the edit's (to rounding), only the channels that hold it
//! differ.
//!
//! [`travel_links`] names the parent links that are travel rather than
//! bones (a renderer leaves them out).

use glam::{DQuat, DVec3};

use crate::{Error, Motion, Skeleton, WorldTransform, forward_kinematics_into};

/// Relative tolerance of "does not move": positions within this fraction
/// of the character height, rotations within this many radians.
const STILL: f64 = 1e-9;

/// The joint that carries a clip's travel (its global translation and
/// heading) and the still values of the joints above it.
///
/// # Rule
///
/// The travel joint is the **root**, unless the root stands still (its
/// position and rotation constant over the clip, within 1e-9 of the
/// height and 1e-9 rad) and some joint below it moves by its own position
/// channels. Then it is the shallowest (ties: the first in joint order)
/// joint that
///
/// * has all three position channels and three rotation channels (so its
///   channels can hold any displacement),
/// * has a per-frame translation that moves (more than 1e-9 of the height
///   from its frame-0 value), and
/// * hangs from the root through a chain of still joints (each with
///   constant channels) each of which has that one child only, so that
///   holding the chain still moves nothing but the travel joint's
///   subtree.
///
/// Where no joint qualifies the root carries the travel, as on every rig
/// whose root moves. The chain's still values are taken from the clip's
/// first frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TravelJoint {
    joint: usize,
    /// The joints above `joint`, root first, with their still local
    /// translation (the root: its position) and rotation.
    chain: Vec<(usize, DVec3, DQuat)>,
}

impl TravelJoint {
    /// The root carries the travel: [`TravelJoint::carry`] changes
    /// nothing.
    #[must_use]
    pub fn root() -> TravelJoint {
        TravelJoint {
            joint: 0,
            chain: Vec::new(),
        }
    }

    /// The travel joint of `motion` by the rule of the type's docs;
    /// `height` is the character height the tolerances scale with.
    #[must_use]
    pub fn detect(skeleton: &Skeleton, motion: &Motion, height: f64) -> TravelJoint {
        let tol = still_tolerance(height);
        if motion.len() < 2 || skeleton.len() < 2 {
            return TravelJoint::root();
        }
        let n = skeleton.len();
        let translated = skeleton.translated_joints();
        // Per joint: whether its own channels are constant over the clip.
        let mut still = vec![true; n];
        let p0 = motion.pose(0);
        let t0 = motion.frame_translations(0);
        for f in 1..motion.len() {
            let p = motion.pose(f);
            if p.root_position.distance(p0.root_position) > tol {
                still[0] = false;
            }
            for (j, s) in still.iter_mut().enumerate() {
                if *s && rotation_angle(p0.rotations[j], p.rotations[j]) > STILL {
                    *s = false;
                }
            }
            for (k, (a, b)) in t0.iter().zip(motion.frame_translations(f)).enumerate() {
                if a.distance(*b) > tol {
                    still[translated[k]] = false;
                }
            }
        }
        if !still[0] {
            return TravelJoint::root();
        }
        let depth = |mut j: usize| {
            let mut d = 0;
            while let Some(p) = skeleton.parent(j) {
                d += 1;
                j = p;
            }
            d
        };
        let moving_translation = |j: usize| {
            translated.iter().position(|&t| t == j).is_some_and(|k| {
                (1..motion.len()).any(|f| motion.frame_translations(f)[k].distance(t0[k]) > tol)
            })
        };
        let best = translated
            .iter()
            .copied()
            .filter(|&j| {
                has_full_channels(skeleton, j)
                    && moving_translation(j)
                    && chain_above(skeleton, j).is_some_and(|c| c.iter().all(|&a| still[a]))
            })
            .min_by_key(|&j| (depth(j), j));
        let Some(joint) = best else {
            return TravelJoint::root();
        };
        let chain = chain_above(skeleton, joint)
            .unwrap_or_default()
            .into_iter()
            .map(|a| {
                let t = if a == 0 {
                    p0.root_position
                } else {
                    translated
                        .iter()
                        .position(|&t| t == a)
                        .map_or(skeleton.joint(a).offset, |k| t0[k])
                };
                (a, t, p0.rotations[a])
            })
            .collect();
        TravelJoint { joint, chain }
    }

    /// `joint` of `skeleton` as the travel joint, the joints above it held
    /// at rest (the root at its OFFSET, identity rotations, the OFFSETs of
    /// translated joints): for a rig known only by its hierarchy (a
    /// retarget target). `None` when `joint` is out of range or could not
    /// carry the travel by the rule of the type's docs (channels, a chain
    /// of single children); the root always can (no chain).
    #[must_use]
    pub fn at_rest(skeleton: &Skeleton, joint: usize) -> Option<TravelJoint> {
        if joint >= skeleton.len() {
            return None;
        }
        if joint == 0 {
            return Some(TravelJoint::root());
        }
        if !has_full_channels(skeleton, joint) {
            return None;
        }
        let chain = chain_above(skeleton, joint)?
            .into_iter()
            .map(|a| (a, skeleton.joint(a).offset, DQuat::IDENTITY))
            .collect();
        Some(TravelJoint { joint, chain })
    }

    /// The travel joint's index.
    #[must_use]
    pub fn joint(&self) -> usize {
        self.joint
    }

    /// Whether the root carries the travel.
    #[must_use]
    pub fn is_root(&self) -> bool {
        self.chain.is_empty()
    }

    /// `motion` with the joints above the travel joint back at their still
    /// values and the travel joint's translation and rotation rewritten so
    /// that its world transform, and so every joint's, is `motion`'s:
    /// `t = R_p⁻¹·(x − x_p)`, `q = R_p⁻¹·R` with `x`, `R` the travel
    /// joint's world position and rotation in `motion` and `x_p`, `R_p` its
    /// parent's with the chain held still. The root's travel is the
    /// identity (a clone).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when `skeleton` lacks the joint or it
    /// cannot carry the travel in this skeleton (see
    /// [`TravelJoint::at_rest`]); [`Error::InvalidMotion`] for a motion
    /// that does not fit `skeleton`.
    pub fn carry(&self, skeleton: &Skeleton, motion: &Motion) -> Result<Motion, Error> {
        if self.is_root() {
            return Ok(motion.clone());
        }
        let bad = || {
            Error::joint(
                self.joint.to_string(),
                format!(
                    "travel joint {} cannot carry the travel in this skeleton ({} joints)",
                    self.joint,
                    skeleton.len()
                ),
            )
        };
        if self.joint >= skeleton.len()
            || !has_full_channels(skeleton, self.joint)
            || chain_above(skeleton, self.joint)
                .is_none_or(|c| !c.iter().copied().eq(self.chain.iter().map(|e| e.0)))
        {
            return Err(bad());
        }
        let translated = skeleton.translated_joints();
        let slot = |j: usize| translated.iter().position(|&t| t == j);
        let carrier_slot = slot(self.joint).ok_or_else(bad)?;
        let parent = skeleton.parent(self.joint).ok_or_else(bad)?;
        let n = motion.len();
        let mut poses = Vec::with_capacity(n);
        let mut translations = Vec::with_capacity(n * translated.len());
        let (mut edited, mut held): (Vec<WorldTransform>, Vec<WorldTransform>) =
            (Vec::new(), Vec::new());
        for f in 0..n {
            let (pose0, tr0) = (motion.pose(f), motion.frame_translations(f));
            if pose0.len() != skeleton.len() || tr0.len() != translated.len() {
                return Err(Error::InvalidMotion {
                    frame: f,
                    what: "the motion does not fit the skeleton".into(),
                });
            }
            forward_kinematics_into(skeleton, pose0, tr0, &mut edited);
            let mut pose = pose0.clone();
            let mut tr = tr0.to_vec();
            for &(a, t, q) in &self.chain {
                if a == 0 {
                    pose.root_position = t;
                } else if let Some(k) = slot(a) {
                    tr[k] = t;
                }
                pose.rotations[a] = q;
            }
            forward_kinematics_into(skeleton, &pose, &tr, &mut held);
            let (p, c) = (held[parent], edited[self.joint]);
            let inv = p.rotation_world.inverse();
            tr[carrier_slot] = inv * (c.position_world - p.position_world);
            pose.rotations[self.joint] = (inv * c.rotation_world).normalize();
            poses.push(pose);
            translations.extend(tr);
        }
        Motion::new(skeleton, motion.frame_time(), poses, translations)
    }
}

/// Per joint, whether the segment from its parent is travel rather than a
/// bone: the parent's world position is constant over the clip (within
/// 1e-9 of `height`) while the joint's own position channels move it (its
/// per-frame translation varies by more than that). Bandai's `joint_Root`
/// → `Hips` is such a link; a joint that moves only because its parent
/// turns is on a bone and is not. The root's entry is `false`.
#[must_use]
pub fn travel_links(skeleton: &Skeleton, motion: &Motion, height: f64) -> Vec<bool> {
    let tol = still_tolerance(height);
    let n = skeleton.len();
    let mut out = vec![false; n];
    if motion.len() < 2 {
        return out;
    }
    let translated = skeleton.translated_joints();
    let t0 = motion.frame_translations(0);
    let mut moving = vec![false; n];
    for f in 1..motion.len() {
        for (k, (a, b)) in t0.iter().zip(motion.frame_translations(f)).enumerate() {
            moving[translated[k]] |= a.distance(*b) > tol;
        }
    }
    if !moving.iter().any(|&m| m) {
        return out;
    }
    // Which joints' world positions stay at frame 0's.
    let mut world = Vec::new();
    forward_kinematics_into(skeleton, motion.pose(0), t0, &mut world);
    let first: Vec<DVec3> = world.iter().map(|w| w.position_world).collect();
    let mut still = vec![true; n];
    for f in 1..motion.len() {
        forward_kinematics_into(
            skeleton,
            motion.pose(f),
            motion.frame_translations(f),
            &mut world,
        );
        for ((s, w), p) in still.iter_mut().zip(&world).zip(&first) {
            *s &= w.position_world.distance(*p) <= tol;
        }
    }
    for (j, o) in out.iter_mut().enumerate().skip(1) {
        *o = moving[j] && skeleton.parent(j).is_some_and(|p| still[p]);
    }
    out
}

fn still_tolerance(height: f64) -> f64 {
    if height.is_finite() && height > 0.0 {
        STILL * height
    } else {
        0.0
    }
}

/// The angle between two unit quaternions, radians (sign-blind, accurate
/// for small angles).
fn rotation_angle(a: DQuat, b: DQuat) -> f64 {
    let d = a.conjugate() * b;
    2.0 * DVec3::new(d.x, d.y, d.z).length().atan2(d.w.abs())
}

/// Whether joint `j` has all three position and three rotation channels.
fn has_full_channels(skeleton: &Skeleton, j: usize) -> bool {
    let ch = &skeleton.joint(j).channels;
    ch.iter().filter(|c| c.is_rotation()).count() == 3
        && ch.iter().filter(|c| !c.is_rotation()).count() == 3
}

/// The ancestors of `j`, root first, when each has exactly one child (the
/// next on the way to `j`); `None` otherwise or for the root.
fn chain_above(skeleton: &Skeleton, j: usize) -> Option<Vec<usize>> {
    let mut chain = Vec::new();
    let mut k = skeleton.parent(j)?;
    loop {
        if skeleton.children(k).len() != 1 {
            return None;
        }
        chain.push(k);
        match skeleton.parent(k) {
            Some(p) => k = p,
            None => break,
        }
    }
    chain.reverse();
    Some(chain)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use super::*;
    use crate::{Channel, Joint, forward_kinematics};
    use quatmap::Pose;

    /// `root (still) > hips (6 channels, travels) > a > b`, plus a rotating
    /// child `c` of `a`.
    fn rig() -> Skeleton {
        let rot = vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
        let mut six = vec![Channel::Xposition, Channel::Yposition, Channel::Zposition];
        six.extend(rot.clone());
        let joint = |name: &str, parent, offset: [f64; 3], channels: &Vec<Channel>| Joint {
            name: name.into(),
            parent,
            offset: DVec3::from_array(offset),
            channels: channels.clone(),
            end_site: None,
        };
        Skeleton::new(vec![
            joint("root", None, [0.0, 0.0, 0.0], &six),
            joint("hips", Some(0), [0.0, 1.0, 0.0], &six),
            joint("a", Some(1), [0.0, 0.5, 0.0], &rot),
            joint("b", Some(2), [0.3, 0.0, 0.0], &rot),
            joint("c", Some(2), [-0.3, 0.0, 0.0], &six),
        ])
        .unwrap()
    }

    fn walk(sk: &Skeleton, frames: usize) -> Motion {
        let mut poses = Vec::new();
        let mut translations = Vec::new();
        for f in 0..frames {
            let t = f as f64 * 0.1;
            let mut p = Pose::identity(sk.len());
            p.rotations[1] = DQuat::from_rotation_y(0.3 * t);
            p.rotations[2] = DQuat::from_rotation_x(0.2 * t.sin());
            p.rotations[3] = DQuat::from_rotation_z(0.1 * t);
            poses.push(p);
            translations.push(DVec3::new(0.5 * t, 1.0 + 0.05 * t.sin(), 0.1 * t));
            translations.push(DVec3::new(-0.3, 0.0, 0.0));
        }
        Motion::new(sk, 1.0 / 30.0, poses, translations).unwrap()
    }

    #[test]
    fn detects_the_moving_child_of_a_still_root() {
        let sk = rig();
        let m = walk(&sk, 40);
        let t = TravelJoint::detect(&sk, &m, 2.0);
        assert_eq!(t.joint(), 1);
        assert!(!t.is_root());
        // A root that moves carries the travel.
        let poses = m
            .poses()
            .iter()
            .enumerate()
            .map(|(f, p)| Pose::new(DVec3::new(0.01 * f as f64, 0.0, 0.0), p.rotations.clone()))
            .collect();
        let moved = m.with_poses(&sk, poses).unwrap();
        assert!(TravelJoint::detect(&sk, &moved, 2.0).is_root());
        // A single frame has no travel.
        assert!(TravelJoint::detect(&sk, &m.slice(0..1).unwrap(), 2.0).is_root());
    }

    #[test]
    fn carry_moves_the_root_displacement_onto_the_travel_joint() {
        let sk = rig();
        let m = walk(&sk, 40);
        let travel = TravelJoint::detect(&sk, &m, 2.0);
        // An "edit": the root moved and turned, as the fitter would.
        let poses: Vec<Pose> = m
            .poses()
            .iter()
            .enumerate()
            .map(|(f, p)| {
                let mut p = p.clone();
                p.root_position = DVec3::new(0.2, 0.1 * f as f64, -0.3);
                p.rotations[0] = DQuat::from_rotation_y(0.05 * f as f64);
                p
            })
            .collect();
        let edited = m.with_poses(&sk, poses).unwrap();
        let out = travel.carry(&sk, &edited).unwrap();
        for f in 0..m.len() {
            let (a, b) = (
                forward_kinematics(&sk, edited.pose(f), edited.frame_translations(f)),
                forward_kinematics(&sk, out.pose(f), out.frame_translations(f)),
            );
            for (x, y) in a.iter().zip(&b).skip(1) {
                assert!(x.position_world.distance(y.position_world) < 1e-12);
                assert!(x.rotation_world.angle_between(y.rotation_world) < 1e-7);
            }
            assert_eq!(out.pose(f).root_position, DVec3::ZERO);
            assert_eq!(out.pose(f).rotations[0], DQuat::IDENTITY);
            // Below the travel joint nothing changed.
            assert_eq!(
                out.frame_translations(f)[1],
                edited.frame_translations(f)[1]
            );
            assert_eq!(out.pose(f).rotations[3], edited.pose(f).rotations[3]);
        }
        // The root carries: nothing to do.
        assert_eq!(TravelJoint::root().carry(&sk, &edited).unwrap(), edited);
    }

    #[test]
    fn at_rest_needs_channels_and_a_single_chain() {
        let sk = rig();
        assert_eq!(TravelJoint::at_rest(&sk, 1).unwrap().joint(), 1);
        assert!(TravelJoint::at_rest(&sk, 0).unwrap().is_root());
        // `a` has no position channels; `c` hangs below `a`, which has
        // two children.
        assert!(TravelJoint::at_rest(&sk, 2).is_none());
        assert!(TravelJoint::at_rest(&sk, 4).is_none());
        assert!(TravelJoint::at_rest(&sk, 99).is_none());
    }

    #[test]
    fn only_the_link_from_the_still_root_is_travel() {
        let sk = rig();
        let m = walk(&sk, 40);
        assert_eq!(
            travel_links(&sk, &m, 2.0),
            [false, true, false, false, false]
        );
        assert_eq!(travel_links(&sk, &m.slice(0..1).unwrap(), 2.0), [false; 5]);
    }
}
