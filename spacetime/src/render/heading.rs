//! The horizontal direction the named views are set from: where the clip
//! travels, or where the figure faces when it stays in place.

use glam::DVec3;

use crate::fk::forward_kinematics_into;
use crate::{Clip, HumanoidMap, LimbId, TravelJoint, character_height};

/// The root travels less than this fraction of the character height
/// along its path's principal direction: the figure's facing is used.
const HARDLY_TRAVELS: f64 = 0.5;

/// At most this many frames are sampled.
const SAMPLES: usize = 2000;

/// Where a [`Heading`] came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadingSource {
    /// The principal direction of the root's horizontal path, pointing
    /// from its first frame towards its last.
    Travel,
    /// The figure's mean facing (the root hardly travels).
    Facing,
    /// Neither could be found (a still rig without legs or arms): world
    /// +X.
    Default,
}

/// A unit horizontal direction, world (Y up, `y` = 0), and its source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heading {
    /// The direction, world, unit length, horizontal.
    pub direction_world: DVec3,
    /// How it was found.
    pub source: HeadingSource,
}

/// The heading of `clip`, by this rule:
///
/// 1. The **travel**: the horizontal (XZ) positions of the joint that
///    carries the travel ([`TravelJoint`]) over the clip (at most 2000
///    frames sampled evenly), their principal direction (the eigenvector
///    of the largest eigenvalue of their 2×2 covariance), signed to point
///    from the first frame's position towards the last's (a clip that
///    returns to its start: along the facing). Used when the positions
///    span at least half the character height along it.
/// 2. Else the **facing**: the mean over the sampled frames of the
///    figure's left-to-right hip and shoulder vectors (from the humanoid
///    map), turned a quarter about Y to point where the figure faces
///    (`(left − right) × Y`).
/// 3. Else world +X.
///
/// The side view looks across this direction, the front view along it
/// ([`crate::render::View`]).
#[must_use]
pub fn travel_heading(clip: &Clip) -> Heading {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m)).max(1e-12);
    let carrier = TravelJoint::detect(sk, m, h).joint();
    let map = HumanoidMap::detect(sk);
    let sides: Vec<(usize, usize)> = [
        (LimbId::LeftLeg, LimbId::RightLeg),
        (LimbId::LeftArm, LimbId::RightArm),
    ]
    .into_iter()
    .filter_map(|(l, r)| Some((map.limb(l)?.upper(), map.limb(r)?.upper())))
    .collect();
    let stride = m.len().div_ceil(SAMPLES).max(1);
    let mut world = Vec::new();
    let mut path = Vec::new();
    let mut lateral = DVec3::ZERO;
    for f in (0..m.len()).step_by(stride) {
        forward_kinematics_into(sk, m.pose(f), m.frame_translations(f), &mut world);
        let Some(root) = world.get(carrier) else {
            continue;
        };
        if root.position_world.is_finite() {
            path.push(root.position_world.with_y(0.0));
        }
        for &(l, r) in &sides {
            if let (Some(l), Some(r)) = (world.get(l), world.get(r)) {
                let d = (l.position_world - r.position_world).with_y(0.0);
                if d.is_finite() {
                    lateral += d;
                }
            }
        }
    }
    let facing = lateral.cross(DVec3::Y).normalize_or_zero();
    if let Some(dir) = principal_direction(&path, HARDLY_TRAVELS * h) {
        let along = match (path.first(), path.last()) {
            (Some(a), Some(b)) => (*b - *a).dot(dir),
            _ => 0.0,
        };
        let sign = if along.abs() > 1e-6 * h {
            along.signum()
        } else if facing.dot(dir) < 0.0 {
            -1.0
        } else {
            1.0
        };
        return Heading {
            direction_world: sign * dir,
            source: HeadingSource::Travel,
        };
    }
    if facing != DVec3::ZERO {
        return Heading {
            direction_world: facing,
            source: HeadingSource::Facing,
        };
    }
    Heading {
        direction_world: DVec3::X,
        source: HeadingSource::Default,
    }
}

/// The unit principal direction (XZ, `y` = 0) of `points`, if they span
/// at least `min_extent` along it.
fn principal_direction(points: &[DVec3], min_extent: f64) -> Option<DVec3> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().copied().sum::<DVec3>() / n;
    let (mut xx, mut xz, mut zz) = (0.0, 0.0, 0.0);
    for p in points {
        let d = *p - mean;
        xx += d.x * d.x;
        xz += d.x * d.z;
        zz += d.z * d.z;
    }
    // The eigenvector of [[xx, xz], [xz, zz]] with the larger eigenvalue
    // is at angle ½·atan2(2·xz, xx − zz) from +X.
    let angle = 0.5 * (2.0 * xz).atan2(xx - zz);
    let dir = DVec3::new(angle.cos(), 0.0, angle.sin());
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let t = p.dot(dir);
            (lo.min(t), hi.max(t))
        });
    (dir.is_finite() && hi - lo >= min_extent).then_some(dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::example_walk;

    #[test]
    fn the_example_walk_heads_along_its_travel() {
        // The built-in walk goes along +Z.
        let hd = travel_heading(&example_walk());
        assert_eq!(hd.source, HeadingSource::Travel);
        let d = hd.direction_world;
        assert!(d.dot(DVec3::Z) > 0.999, "{d}");
    }

    #[test]
    fn principal_direction_of_a_diagonal_line() {
        let pts: Vec<DVec3> = (0..10)
            .map(|i| DVec3::new(f64::from(i), 0.0, -f64::from(i) + 0.01 * f64::from(i % 2)))
            .collect();
        let d = principal_direction(&pts, 1.0).unwrap_or_default();
        let e = DVec3::new(1.0, 0.0, -1.0).normalize();
        assert!(d.dot(e).abs() > 0.9999, "{d}");
        assert!(principal_direction(&pts, 100.0).is_none());
    }

    #[test]
    fn a_figure_marking_time_heads_where_it_faces() {
        // The example walk with its root held at frame 0's position: it
        // no longer travels, and it faces +Z.
        let walk = example_walk();
        let p0 = walk.motion.pose(0).root_position;
        let poses = walk
            .motion
            .poses()
            .iter()
            .map(|p| {
                let mut p = p.clone();
                p.root_position = DVec3::new(p0.x, p.root_position.y, p0.z);
                p
            })
            .collect();
        let Ok(motion) = walk.motion.with_poses(&walk.skeleton, poses) else {
            panic!("poses of the same skeleton");
        };
        let still = Clip {
            skeleton: walk.skeleton,
            motion,
        };
        let hd = travel_heading(&still);
        assert_eq!(hd.source, HeadingSource::Facing);
        assert!(hd.direction_world.dot(DVec3::Z) > 0.99, "{hd:?}");
    }
}
