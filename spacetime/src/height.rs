//! The character's height: the yardstick the paper expresses errors in
//! ("maximum constraint violation as a percentage of the character's
//! height", Table 1) and that contact thresholds scale with.

use glam::DVec3;
use quatmap::Pose;
use serde::Serialize;

use crate::{HumanoidMap, LimbId, Motion, Skeleton, end_site_world, forward_kinematics};

/// Where a [`Height`] was measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HeightSource {
    /// The vertical extent of the rest pose (the rest pose is standing).
    RestPose,
    /// The vertical extent of the motion's first frame (the rest pose is
    /// not standing, the first frame is).
    FirstFrame,
    /// Neither pose stands: the length of the path from the head's tip
    /// through the pelvis to the ankle along the bones (the straightened
    /// figure, without the foot's drop to the sole).
    BoneLengths,
    /// No humanoid found and no standing pose: the largest extent of the
    /// rest pose along any axis.
    LargestExtent,
    /// A degenerate rig without any length (a single joint without End
    /// Site, or every offset zero): 1 length unit.
    Unit,
}

impl HeightSource {
    /// Where the height came from, in words (for reports): `"the rest
    /// pose"`, `"the first frame"`, `"the bone lengths"`, `"the largest
    /// extent"`, `"one unit (no lengths)"`.
    #[must_use]
    pub fn in_words(self) -> &'static str {
        match self {
            HeightSource::RestPose => "the rest pose",
            HeightSource::FirstFrame => "the first frame",
            HeightSource::BoneLengths => "the bone lengths",
            HeightSource::LargestExtent => "the largest extent",
            HeightSource::Unit => "one unit (no lengths)",
        }
    }
}

/// A measured character height, in the clip's length units, with where it
/// came from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Height {
    /// The height, always finite and > 0.
    pub value: f64,
    /// How it was measured.
    pub source: HeightSource,
}

/// A pose counts as standing when its vertical (Y) extent is at least this
/// fraction of its larger horizontal extent. A T-pose passes (arm span ≈
/// height, ratio ≈ 1); a rest pose with the body lying along X does not.
const STANDING_RATIO: f64 = 0.75;

/// …and at least this fraction of the straightened figure's length (head
/// tip → pelvis → ankle along the bones). Rest T-poses of the shared rigs
/// reach 0.96–0.97 (the foot below the ankle makes up for spine
/// curvature); a running frame with bent knees reaches 0.87.
const STRAIGHT_RATIO: f64 = 0.92;

/// The character's height in the clip's length units, always > 0.
///
/// It is the **vertical (Y) extent of every joint and End Site** in the
/// rest pose when the rest pose stands, else in the motion's first frame
/// when that stands; see [`measure_height`] for the test and the fall-backs.
/// The extent includes End Sites, so it reaches from the lowest foot point
/// to the head's End Site. It is the skeleton's extent, not the actor's
/// stature: where the head End Site stops short of the top of the skull (the
/// cgspeed CMU rigs, the Daz rig whose head ends at the eyes) it is less.
#[must_use]
pub fn character_height(skeleton: &Skeleton, motion: Option<&Motion>) -> f64 {
    measure_height(skeleton, motion).value
}

/// The character's height and where it was measured.
///
/// Only the pelvis and its descendants count (a dummy root above the
/// pelvis, such as Bandai's `joint_Root` left at the origin, does not).
/// A pose *stands* when (1) its Y extent is at least 0.75 of its larger
/// horizontal (X or Z) extent, and, where the [`HumanoidMap`] finds the
/// head and the legs, (2) the head is above the pelvis and the pelvis
/// above the ankles, each by a tenth of the Y extent, and (3) the Y extent
/// is at least 0.92 of the straightened figure's length, head tip →
/// pelvis → ankle along the bones (not crouched or mid-stride with bent
/// knees). T-poses and A-poses stand.
///
/// In order: the rest pose (root at its OFFSET, identity rotations, the
/// OFFSETs of translated joints) if it stands
/// ([`HeightSource::RestPose`]); else frame 0 of `motion` if given and
/// standing ([`HeightSource::FirstFrame`]); else, for a humanoid with a
/// head and a leg, the bone-length path from the head's tip through the
/// pelvis to the ankle ([`HeightSource::BoneLengths`]); else
/// the rest pose's largest extent along any axis
/// ([`HeightSource::LargestExtent`]); else 1 ([`HeightSource::Unit`]).
#[must_use]
pub fn measure_height(skeleton: &Skeleton, motion: Option<&Motion>) -> Height {
    let map = HumanoidMap::detect(skeleton);
    let rest = rest_pose_points(skeleton, map.pelvis());
    let straightened = bone_length_height(skeleton, &map, &rest);
    if let Some(h) = standing_height(&map, &rest, straightened) {
        return Height {
            value: h,
            source: HeightSource::RestPose,
        };
    }
    if let Some(m) = motion {
        let pts = pose_points(skeleton, map.pelvis(), m.pose(0), m.frame_translations(0));
        if let Some(h) = standing_height(&map, &pts, straightened) {
            return Height {
                value: h,
                source: HeightSource::FirstFrame,
            };
        }
    }
    if let Some(h) = straightened {
        return Height {
            value: h,
            source: HeightSource::BoneLengths,
        };
    }
    let ext = extent(&rest.all).max_element();
    if ext.is_finite() && ext > 0.0 {
        return Height {
            value: ext,
            source: HeightSource::LargestExtent,
        };
    }
    Height {
        value: 1.0,
        source: HeightSource::Unit,
    }
}

/// World positions of one pose: joints (by index) and all points (joints
/// then End Sites).
struct Points {
    joints: Vec<DVec3>,
    /// End Site position per joint, where the joint has one.
    end_sites: Vec<Option<DVec3>>,
    all: Vec<DVec3>,
}

/// `body` is the pelvis: only it and its descendants count in `all` (a
/// dummy root above the pelvis, like Bandai's `joint_Root` that stays at
/// the origin while the figure walks away, is not part of the body).
fn pose_points(skeleton: &Skeleton, body: usize, pose: &Pose, translations: &[DVec3]) -> Points {
    let world = forward_kinematics(skeleton, pose, translations);
    let joints: Vec<DVec3> = world.iter().map(|w| w.position_world).collect();
    let end_sites: Vec<Option<DVec3>> = (0..skeleton.len())
        .map(|i| end_site_world(skeleton, &world, i))
        .collect();
    let in_body = |i: &usize| skeleton.is_ancestor_or_self(body, *i);
    let mut all: Vec<DVec3> = (0..skeleton.len())
        .filter(in_body)
        .map(|i| joints[i])
        .collect();
    all.extend(
        (0..skeleton.len())
            .filter(in_body)
            .filter_map(|i| end_sites[i]),
    );
    Points {
        joints,
        end_sites,
        all,
    }
}

fn rest_pose_points(skeleton: &Skeleton, body: usize) -> Points {
    let (pose, translations) = skeleton.rest_pose();
    pose_points(skeleton, body, &pose, &translations)
}

fn extent(points: &[DVec3]) -> DVec3 {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    if points.is_empty() {
        DVec3::ZERO
    } else {
        hi - lo
    }
}

/// The Y extent when the pose stands (see [`measure_height`]).
fn standing_height(map: &HumanoidMap, p: &Points, straightened: Option<f64>) -> Option<f64> {
    let ext = extent(&p.all);
    let vertical = ext.y;
    if !(vertical.is_finite() && vertical > 0.0) || vertical < STANDING_RATIO * ext.x.max(ext.z) {
        return None;
    }
    let ankles: Vec<DVec3> = [LimbId::LeftLeg, LimbId::RightLeg]
        .into_iter()
        .filter_map(|id| map.limb(id))
        .map(|l| p.joints[l.lower()])
        .collect();
    if let (Some(head), false) = (map.head(), ankles.is_empty()) {
        let margin = 0.1 * vertical;
        let pelvis = p.joints[map.pelvis()].y;
        let ankle = ankles.iter().map(|a| a.y).fold(f64::NEG_INFINITY, f64::max);
        if p.joints[head].y < pelvis + margin || pelvis < ankle + margin {
            return None;
        }
    }
    if straightened.is_some_and(|s| vertical < STRAIGHT_RATIO * s) {
        return None;
    }
    Some(vertical)
}

/// Head tip → pelvis → ankle, summed along the bones (the foot below the
/// ankle is left out: its drop to the sole is unknown without a standing
/// pose, and its length is horizontal).
fn bone_length_height(skeleton: &Skeleton, map: &HumanoidMap, rest: &Points) -> Option<f64> {
    let head = map.head()?;
    let pelvis = map.pelvis();
    if !skeleton.is_ancestor_or_self(pelvis, head) {
        return None;
    }
    // Along the tree from a descendant up to an ancestor.
    let path = |from: usize, to: usize| {
        let mut len = 0.0;
        let mut cur = from;
        while cur != to {
            let Some(p) = skeleton.parent(cur) else {
                break;
            };
            len += rest.joints[cur].distance(rest.joints[p]);
            cur = p;
        }
        len
    };
    let head_tip = rest.end_sites[head].map_or(0.0, |e| e.distance(rest.joints[head]));
    let upper = path(head, pelvis) + head_tip;
    let lower = [LimbId::LeftLeg, LimbId::RightLeg]
        .into_iter()
        .filter_map(|id| map.limb(id))
        .map(|l| path(l.lower(), pelvis))
        .fold(0.0, f64::max);
    let h = upper + lower;
    (lower > 0.0 && h.is_finite() && h > 0.0).then_some(h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Channel, Joint};
    use glam::DQuat;

    fn joint(name: &str, parent: Option<usize>, offset: [f64; 3], end: Option<[f64; 3]>) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset: DVec3::from(offset),
            channels: if parent.is_none() {
                vec![
                    Channel::Xposition,
                    Channel::Yposition,
                    Channel::Zposition,
                    Channel::Zrotation,
                    Channel::Xrotation,
                    Channel::Yrotation,
                ]
            } else {
                vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]
            },
            end_site: end.map(DVec3::from),
        }
    }

    /// A stick figure, 28 units from foot tip to head tip when standing,
    /// built along `down` (legs) and `up` (spine) so the rest pose can lie
    /// along X.
    fn figure(up: DVec3, down: DVec3, side: DVec3) -> Skeleton {
        let a = |v: DVec3| v.to_array();
        Skeleton::new(vec![
            joint("Hips", None, [0.0; 3], None),
            joint("LeftUpLeg", Some(0), a(side + down), None),
            joint("LeftLeg", Some(1), a(down * 8.0), None),
            joint("LeftFoot", Some(2), a(down * 8.0), Some(a(down))),
            joint("RightUpLeg", Some(0), a(down - side), None),
            joint("RightLeg", Some(4), a(down * 8.0), None),
            joint("RightFoot", Some(5), a(down * 8.0), Some(a(down))),
            joint("Spine", Some(0), a(up * 4.0), None),
            joint("Head", Some(7), a(up * 4.0), Some(a(up * 2.0))),
        ])
        .unwrap()
    }

    #[test]
    fn standing_rest_pose() {
        let s = figure(DVec3::Y, -DVec3::Y, DVec3::X);
        let h = measure_height(&s, None);
        assert_eq!(h.source, HeightSource::RestPose);
        assert!((h.value - 28.0).abs() < 1e-12, "{}", h.value);
    }

    #[test]
    fn lying_rest_pose_uses_first_frame_or_bones() {
        // Body along +X in the rest pose (as the Bandai rig): not standing.
        let s = figure(DVec3::X, -DVec3::X, DVec3::Z);
        let h = measure_height(&s, None);
        assert_eq!(h.source, HeightSource::BoneLengths);
        // Head tip 2 + 4 + 4, pelvis to ankle √2 + 8 + 8 along the bones.
        let expected = 10.0 + 2f64.sqrt() + 16.0;
        assert!(
            (h.value - expected).abs() < 1e-9,
            "{} vs {expected}",
            h.value
        );
        // A first frame that rotates the figure upright (+X to +Y).
        let mut pose = Pose::identity(s.len());
        pose.rotations[0] = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let m = Motion::new(&s, 1.0 / 30.0, vec![pose], Vec::new()).unwrap();
        let h = measure_height(&s, Some(&m));
        assert_eq!(h.source, HeightSource::FirstFrame);
        assert!((h.value - 28.0).abs() < 1e-9, "{}", h.value);
    }

    #[test]
    fn degenerate_rigs_are_positive() {
        let one = Skeleton::new(vec![joint("only", None, [1.0, 2.0, 3.0], None)]).unwrap();
        assert_eq!(measure_height(&one, None).source, HeightSource::Unit);
        assert_eq!(character_height(&one, None), 1.0);
        let stick = Skeleton::new(vec![
            joint("a", None, [0.0; 3], None),
            joint("b", Some(0), [5.0, 0.0, 0.0], Some([1.0, 0.0, 0.0])),
        ])
        .unwrap();
        let h = measure_height(&stick, None);
        assert_eq!(h.source, HeightSource::LargestExtent);
        assert!((h.value - 6.0).abs() < 1e-12);
    }
}
