//! The default joint limits of a humanoid, measured from a clip: knees and
//! elbows one-sided hinges, hips, shoulders, spine and neck swing cones
//! with a twist range, each the clip's own range widened by a margin.
//!
//! Every limit contains every pose of the clip it was measured on
//! ([`humanoid_limits`]), so the limits never make the input infeasible;
//! they keep an edit from leaving the figure's range by more than the
//! margin, and never let a knee or elbow bend backwards past straight
//! (beyond what the clip itself does).

use glam::{DQuat, DVec3};
use serde::Serialize;

use super::limits::twist;
use super::{JointLimit, JointLimitKind, hinge_axes_from_motion};
use crate::angle::wrap_pi;
use crate::humanoid::rest_positions;
use crate::{Error, HumanoidMap, LimbId, Motion, Skeleton, forward_kinematics};

/// Options of [`humanoid_limits`]; defaults in parentheses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HumanoidLimitOptions {
    /// How far each range is widened past the clip's own, radians (15°).
    /// A clip shows only part of a joint's range: the margin lets an edit
    /// bend a knee or turn a hip somewhat further than the capture did,
    /// and stops it well before an anatomically absurd pose. With 15° the
    /// terrain, retargeting and morphing edits of the shared clips reach a
    /// limit in a few frames at most, apart from knees held at straight,
    /// and Table 1's errors do not change (`tests/joint_limits_real.rs`).
    pub margin: f64,
    /// How far a knee or elbow may bend backwards past straight, radians
    /// (1°): the hinge's lower bound is `−straight_tolerance` unless the
    /// clip itself goes further (then the clip's own least bend, without
    /// a margin).
    pub straight_tolerance: f64,
    /// Limit the lowest neck joint too (a cone about the neck bone, on).
    pub neck: bool,
    /// The penalty weight of every limit (the constraints' default,
    /// [`DEFAULT_CONSTRAINT_WEIGHT`](super::DEFAULT_CONSTRAINT_WEIGHT)).
    pub weight: f64,
}

impl Default for HumanoidLimitOptions {
    fn default() -> Self {
        Self {
            margin: 15f64.to_radians(),
            straight_tolerance: 1f64.to_radians(),
            neck: true,
            weight: super::DEFAULT_CONSTRAINT_WEIGHT,
        }
    }
}

impl HumanoidLimitOptions {
    /// Sets the margin, radians.
    #[must_use]
    pub fn margin(mut self, radians: f64) -> Self {
        self.margin = radians;
        self
    }

    /// Sets the straight tolerance, radians.
    #[must_use]
    pub fn straight_tolerance(mut self, radians: f64) -> Self {
        self.straight_tolerance = radians;
        self
    }

    /// Limits the neck or not.
    #[must_use]
    pub fn neck(mut self, on: bool) -> Self {
        self.neck = on;
        self
    }

    fn validate(&self) -> Result<(), Error> {
        let pi = std::f64::consts::PI;
        if !(self.margin.is_finite() && (0.0..=pi).contains(&self.margin)) {
            return Err(Error::out_of_range(
                "joint limit margin (radians)",
                self.margin,
                "a number in [0, pi]",
            ));
        }
        if !(self.straight_tolerance.is_finite()
            && (0.0..=pi / 2.0).contains(&self.straight_tolerance))
        {
            return Err(Error::out_of_range(
                "straight tolerance (radians)",
                self.straight_tolerance,
                "a number in [0, pi/2]",
            ));
        }
        if !(self.weight.is_finite() && self.weight > 0.0) {
            return Err(Error::out_of_range(
                "joint limit weight",
                self.weight,
                "a positive number",
            ));
        }
        Ok(())
    }
}

/// Added to every measured bound so that rounding never puts an input
/// frame a hair outside its own range (radians).
const SLACK: f64 = 1e-9;

/// The default humanoid joint limits of `skeleton`, measured on `motion`
/// with the parts `map` finds:
///
/// - **knees and elbows** (a limb's middle joint): a one-sided hinge
///   about the limb's hinge axis as the clip's bends show it
///   ([`hinge_axes_from_motion`], in the upper joint's frame, which is
///   also the axis of the middle joint's own rotation), written as a
///   [`Cone`](JointLimitKind::Cone) about that axis. Its twist (the bend)
///   runs from the clip's least bend less the margin, but never more
///   than [`straight_tolerance`](HumanoidLimitOptions::straight_tolerance)
///   past straight (`τ_s`, where the two bones line up; unless the clip
///   itself goes further: then the clip's own least bend), to the clip's
///   largest bend plus the margin (capped at π). Its swing bounds how far
///   the joint turns off its axis: the clip's own wobble plus the margin
///   (without it, the numerical IK may swing a knee sideways until it
///   looks bent backwards, its twist still in range). A limb the clip
///   never bends has no axis and no limit on its middle joint.
/// - **hips and shoulders** (a limb's upper joint), every **spine** joint
///   and (with [`neck`](HumanoidLimitOptions::neck)) the lowest **neck**
///   joint: a [`Cone`](JointLimitKind::Cone) about the bone to the next
///   joint (knee, elbow, next spine joint, neck or head; its rest-pose
///   direction in the joint's frame): the largest swing the clip shows
///   plus the margin (capped at π) and the clip's twist range about the
///   bone widened by the margin (within `[−π, π]`).
///
/// The pelvis and the joints above it (the figure's heading) and the
/// collar and hip-offset joints between the torso and the limbs are not
/// limited. Every frame of `motion` satisfies every limit returned.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for options out of range (a negative or
/// non-finite margin, a tolerance above π/2, a non-positive weight), a
/// motion without frames, or a motion whose poses do not fit `skeleton`.
pub fn humanoid_limits(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
    options: &HumanoidLimitOptions,
) -> Result<Vec<JointLimit>, Error> {
    options.validate()?;
    let nj = skeleton.len();
    if motion.is_empty() {
        return Err(Error::Empty {
            what: "joint limits need a motion with frames to measure".into(),
        });
    }
    if motion.pose(0).len() != nj {
        return Err(Error::Incompatible {
            what: format!(
                "joint limits: the motion's poses have {} rotations, the skeleton has {nj} joints",
                motion.pose(0).len()
            ),
        });
    }
    let rest = rest_positions(skeleton);
    let axes = hinge_axes_from_motion(skeleton, motion, map);
    let mut out = Vec::new();
    for (j, toward) in ball_joints(skeleton, map, options) {
        if j >= nj || out.iter().any(|l: &JointLimit| l.joint() == j) {
            continue;
        }
        if let Some(limit) = ball_limit(skeleton, motion, &rest, j, &toward, options)? {
            out.push(limit);
        }
    }
    for (k, id) in LimbId::ALL.into_iter().enumerate() {
        let (Some(l), Some(axis)) = (map.limb(id), axes[k]) else {
            continue;
        };
        if let Some(limit) = hinge_limit(skeleton, motion, &rest, l, axis, options)? {
            out.push(limit);
        }
    }
    out.sort_by_key(JointLimit::joint);
    Ok(out)
}

/// The ball joints to limit, each with the joints its bone runs towards:
/// the spine above the pelvis, the neck (with [`HumanoidLimitOptions::neck`])
/// and the limbs' upper joints.
fn ball_joints(
    skeleton: &Skeleton,
    map: &HumanoidMap,
    options: &HumanoidLimitOptions,
) -> Vec<(usize, Vec<usize>)> {
    let mut balls: Vec<(usize, Vec<usize>)> = Vec::new();
    let spine = map.spine();
    for (i, &s) in spine.iter().enumerate() {
        if skeleton.is_ancestor_or_self(s, map.pelvis()) {
            continue;
        }
        let toward: Vec<usize> = spine[i + 1..]
            .iter()
            .copied()
            .chain(map.neck())
            .chain(map.head())
            .chain(map.chest())
            .collect();
        balls.push((s, toward));
    }
    if options.neck
        && let (Some(neck), Some(head)) = (map.neck(), map.head())
        && !skeleton.is_ancestor_or_self(neck, map.pelvis())
    {
        balls.push((neck, vec![head]));
    }
    for id in LimbId::ALL {
        if let Some(l) = map.limb(id) {
            balls.push((l.upper(), vec![l.middle(), l.lower()]));
        }
    }
    balls
}

/// The cone-and-twist limit of ball joint `j` about its bone (towards
/// `toward`): the clip's largest swing and its twist range, widened by the
/// margin; `None` for a joint without a bone direction.
fn ball_limit(
    skeleton: &Skeleton,
    motion: &Motion,
    rest: &[DVec3],
    j: usize,
    toward: &[usize],
    options: &HumanoidLimitOptions,
) -> Result<Option<JointLimit>, Error> {
    let rotations = |j: usize| (0..motion.len()).map(move |f| motion.pose(f).rotations[j]);
    let Some(axis) = bone_axis(skeleton, rest, j, toward) else {
        return Ok(None);
    };
    let (mut min_dot, mut t_lo, mut t_hi) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for q in rotations(j) {
        min_dot = min_dot.min(axis.dot(q * axis).clamp(-1.0, 1.0));
        let t = twist(q, axis).0;
        t_lo = t_lo.min(t);
        t_hi = t_hi.max(t);
    }
    let pi = std::f64::consts::PI;
    let kind = JointLimitKind::Cone {
        axis_local: axis,
        max_swing: (min_dot.acos() + options.margin + SLACK).min(pi),
        twist_min: (t_lo - options.margin - SLACK).max(-pi),
        twist_max: (t_hi + options.margin + SLACK).min(pi),
    };
    Ok(Some(JointLimit::new(j, kind)?.with_weight(options.weight)?))
}

/// The one-sided hinge of limb `l`'s middle joint (a knee, an elbow) about
/// `axis`: the clip's bends from straight widened by the margin, never
/// past straight by more than the tolerance, and its wobble off the axis
/// bounded; `None` where the middle joint is not the upper's child.
fn hinge_limit(
    skeleton: &Skeleton,
    motion: &Motion,
    rest: &[DVec3],
    l: &crate::Limb,
    axis: DVec3,
    options: &HumanoidLimitOptions,
) -> Result<Option<JointLimit>, Error> {
    let rotations = |j: usize| (0..motion.len()).map(move |f| motion.pose(f).rotations[j]);
    let (upper, middle, lower) = (l.upper(), l.middle(), l.lower());
    if skeleton.parent(middle) != Some(upper) {
        return Ok(None);
    }
    // Straight: the twist about the axis at which the lower bone
    // (rest direction middle → lower, in the middle joint's frame)
    // lines up with the upper one (upper → middle, in the upper's).
    let u = rest[middle] - rest[upper];
    let w = rest[lower] - rest[middle];
    let (up, wp) = (u - axis * axis.dot(u), w - axis * axis.dot(w));
    let straight = if up.length() > 0.0 && wp.length() > 0.0 {
        axis.dot(wp.cross(up)).atan2(wp.dot(up))
    } else {
        0.0
    };
    // The clip's bends, measured from straight.
    let (mut d_lo, mut d_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut raw_lo, mut raw_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut min_dot = 1.0f64;
    for q in rotations(middle) {
        min_dot = min_dot.min(axis.dot(q * axis).clamp(-1.0, 1.0));
        let t = twist(q, axis).0;
        raw_lo = raw_lo.min(t);
        raw_hi = raw_hi.max(t);
        let d = wrap_pi(t - straight);
        d_lo = d_lo.min(d);
        d_hi = d_hi.max(d);
    }
    let pi = std::f64::consts::PI;
    let tol = options.straight_tolerance;
    let lo = if d_lo >= -tol {
        (d_lo - options.margin).max(-tol)
    } else {
        d_lo
    };
    let hi = (d_hi + options.margin).min(pi);
    // Back in raw twist (the limit compares the twist itself, in
    // (−π, π]): within [−π, π], and never narrower than the clip.
    let min = (straight + lo - SLACK)
        .max(-pi)
        .min(raw_lo - SLACK)
        .max(-pi);
    let max = (straight + hi + SLACK).min(pi).max(raw_hi + SLACK).min(pi);
    // The hinge, with the joint's turn off its axis bounded too: the
    // twist about the axis is the bend, the swing of the axis is the
    // wobble a mocap knee shows (and the numerical IK would otherwise
    // be free to add: a knee swung sideways far enough looks bent
    // backwards however straight its twist).
    let kind = JointLimitKind::Cone {
        axis_local: axis,
        max_swing: (min_dot.acos() + options.margin + SLACK).min(pi),
        twist_min: min,
        twist_max: max,
    };
    Ok(Some(
        JointLimit::new(middle, kind)?.with_weight(options.weight)?,
    ))
}

/// [`humanoid_limits`] when `options` is given, else no limits: the
/// applications' `limits` option.
///
/// # Errors
/// As [`humanoid_limits`].
pub fn limits_for(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
    options: Option<&HumanoidLimitOptions>,
) -> Result<Vec<JointLimit>, Error> {
    match options {
        Some(o) => humanoid_limits(skeleton, motion, map, o),
        None => Ok(Vec::new()),
    }
}

/// The unit direction, in joint `j`'s own frame, of its bone: toward the
/// first joint of `toward` that lies below `j` at a distance in the rest
/// pose (whose rotations are all the identity, so a rest-pose world
/// vector is also the joint's local one).
fn bone_axis(skeleton: &Skeleton, rest: &[DVec3], j: usize, toward: &[usize]) -> Option<DVec3> {
    let eps = 1e-9 * rest.iter().map(|p| p.length()).fold(1.0, f64::max);
    toward
        .iter()
        .filter(|&&t| t < rest.len() && t != j && skeleton.is_ancestor_or_self(j, t))
        .map(|&t| rest[t] - rest[j])
        .find(|d| d.length() > eps)
        .map(DVec3::normalize)
}

/// Per frame of `motion`, each limb's signed bend angle (radians, in
/// [`LimbId::ALL`] order): the angle between the upper bone (upper →
/// middle joint) and the lower one (middle → lower joint), positive when
/// the bend-plane normal `(E − S) × (W − E)` points along the limb's
/// hinge axis in `axes` (in the upper joint's frame, as
/// [`hinge_axes_from_motion`] measures them), negative when the limb is
/// bent the other way, past straight: a knee or elbow bent backwards.
/// `None` for a limb the map lacks, without an axis, whose middle joint
/// is not the upper's child, or whose bones have no length.
#[must_use]
pub fn hinge_angles(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
    axes: &[Option<DVec3>; 4],
) -> Vec<[Option<f64>; 4]> {
    let nj = skeleton.len();
    let limbs: [Option<(usize, usize, usize, DVec3)>; 4] = std::array::from_fn(|k| {
        let l = map.limb(LimbId::ALL[k])?;
        let (u, m, w) = (l.upper(), l.middle(), l.lower());
        (u < nj && m < nj && w < nj && skeleton.parent(m) == Some(u)).then_some((u, m, w, axes[k]?))
    });
    (0..motion.len())
        .map(|f| {
            let world = forward_kinematics(skeleton, motion.pose(f), motion.frame_translations(f));
            limbs.map(|l| {
                let (u, m, w, axis) = l?;
                let r = world[u].rotation_world.conjugate();
                let a = r * (world[m].position_world - world[u].position_world);
                let b = r * (world[w].position_world - world[m].position_world);
                let (la, lb) = (a.length(), b.length());
                if !(la > 0.0 && lb > 0.0) {
                    return None;
                }
                let (a, b) = (a / la, b / lb);
                Some(axis.dot(a.cross(b)).atan2(a.dot(b)))
            })
        })
        .collect()
}

/// The frames where a knee or elbow of `motion` is bent backwards by more
/// than `tolerance` radians ([`hinge_angles`] below `−tolerance`): per
/// case the frame, the limb and its bend angle (radians, negative).
#[must_use]
pub fn backward_bends(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
    axes: &[Option<DVec3>; 4],
    tolerance: f64,
) -> Vec<(usize, LimbId, f64)> {
    let mut out = Vec::new();
    for (f, angles) in hinge_angles(skeleton, motion, map, axes)
        .into_iter()
        .enumerate()
    {
        for (k, a) in angles.into_iter().enumerate() {
            if let Some(a) = a
                && a < -tolerance
            {
                out.push((f, LimbId::ALL[k], a));
            }
        }
    }
    out
}

/// A joint limit for people: the joint's name, which part of the
/// humanoid it is, the kind, the axis and the ranges in degrees
/// (`spacetime info` prints these).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LimitSummary {
    /// The limited joint's name.
    pub joint: String,
    /// The limited joint's index.
    pub joint_index: usize,
    /// The part of the humanoid map the joint is: `"knee"`, `"elbow"`,
    /// `"hip"`, `"shoulder"`, `"spine"` or `"neck"` (`None` for another
    /// joint or without a map).
    pub part: Option<&'static str>,
    /// The limit's axis in the joint's frame (hinge axis or bone).
    pub axis: [f64; 3],
    /// The ranges.
    #[serde(flatten)]
    pub range: LimitRange,
}

/// The ranges of a [`LimitSummary`], degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LimitRange {
    /// A hinge: the twist about the axis from `min` to `max`.
    Hinge {
        /// The lower bound, degrees.
        min_degrees: f64,
        /// The upper bound, degrees.
        max_degrees: f64,
    },
    /// A swing cone about the axis and a twist range about it (on a knee
    /// or elbow: the bend is the twist, the swing its turn off the axis).
    Cone {
        /// The largest swing, degrees.
        max_swing_degrees: f64,
        /// The lower twist bound, degrees.
        twist_min_degrees: f64,
        /// The upper twist bound, degrees.
        twist_max_degrees: f64,
    },
    /// Turning about the axis only.
    Axis,
}

impl LimitSummary {
    /// The summary of `limit` on `skeleton`, its part named from `map`
    /// when given.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when the limit names a joint the
    /// skeleton does not have.
    pub fn new(
        skeleton: &Skeleton,
        map: Option<&HumanoidMap>,
        limit: &JointLimit,
    ) -> Result<Self, Error> {
        let j = limit.joint();
        if j >= skeleton.len() {
            return Err(Error::joint(
                j.to_string(),
                format!(
                    "joint limit on joint {j}, but the skeleton has {} joints",
                    skeleton.len()
                ),
            ));
        }
        let d = f64::to_degrees;
        let (axis, range) = match *limit.kind() {
            JointLimitKind::Hinge {
                axis_local,
                min,
                max,
            } => (
                axis_local,
                LimitRange::Hinge {
                    min_degrees: d(min),
                    max_degrees: d(max),
                },
            ),
            JointLimitKind::Cone {
                axis_local,
                max_swing,
                twist_min,
                twist_max,
            } => (
                axis_local,
                LimitRange::Cone {
                    max_swing_degrees: d(max_swing),
                    twist_min_degrees: d(twist_min),
                    twist_max_degrees: d(twist_max),
                },
            ),
            JointLimitKind::Axis { axis_local } => (axis_local, LimitRange::Axis),
        };
        Ok(Self {
            joint: skeleton.joint(j).name.clone(),
            joint_index: j,
            part: map.and_then(|m| part_of(m, j)),
            axis: axis.to_array(),
            range,
        })
    }
}

/// The humanoid part joint `j` is in `map`, for [`LimitSummary::part`].
fn part_of(map: &HumanoidMap, j: usize) -> Option<&'static str> {
    for id in LimbId::ALL {
        if let Some(l) = map.limb(id) {
            if l.middle() == j {
                return Some(if id.is_leg() { "knee" } else { "elbow" });
            }
            if l.upper() == j {
                return Some(if id.is_leg() { "hip" } else { "shoulder" });
            }
        }
    }
    if map.spine().contains(&j) {
        return Some("spine");
    }
    (map.neck() == Some(j)).then_some("neck")
}

impl std::fmt::Display for LimitSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [x, y, z] = self.axis;
        match self.part {
            Some(p) => write!(f, "{} ({p}): ", self.joint)?,
            None => write!(f, "{}: ", self.joint)?,
        }
        let hinge = matches!(self.part, Some("knee" | "elbow"));
        match self.range {
            LimitRange::Hinge {
                min_degrees,
                max_degrees,
            } => write!(
                f,
                "hinge, turn {min_degrees:.1}..{max_degrees:.1} deg from the rest pose about ({x:.3}, {y:.3}, {z:.3})"
            ),
            LimitRange::Cone {
                max_swing_degrees,
                twist_min_degrees,
                twist_max_degrees,
            } if hinge => write!(
                f,
                "hinge, turn {twist_min_degrees:.1}..{twist_max_degrees:.1} deg from the rest pose about ({x:.3}, {y:.3}, {z:.3}), off the axis <= {max_swing_degrees:.1} deg"
            ),
            LimitRange::Cone {
                max_swing_degrees,
                twist_min_degrees,
                twist_max_degrees,
            } => write!(
                f,
                "cone, swing <= {max_swing_degrees:.1} deg from ({x:.3}, {y:.3}, {z:.3}), twist {twist_min_degrees:.1}..{twist_max_degrees:.1} deg about it"
            ),
            LimitRange::Axis => write!(f, "turns only about ({x:.3}, {y:.3}, {z:.3})"),
        }
    }
}

/// The largest violation of any of `limits` by any frame of `motion`
/// ([`JointLimit::violation`], radians), with its frame and limit index;
/// `None` when every frame meets every limit.
#[must_use]
pub fn worst_limit_violation(
    motion: &Motion,
    limits: &[JointLimit],
) -> Option<(usize, usize, f64)> {
    let mut worst: Option<(usize, usize, f64)> = None;
    for f in 0..motion.len() {
        let pose = motion.pose(f);
        for (i, l) in limits.iter().enumerate() {
            let Some(&q) = pose.rotations.get(l.joint()) else {
                continue;
            };
            let v = l.violation(q);
            if v > 0.0 && worst.is_none_or(|w| v > w.2) {
                worst = Some((f, i, v));
            }
        }
    }
    worst
}

/// Per frame of `motion`, whether some limit is violated by more than
/// `tolerance` radians; the number of such frames.
#[must_use]
pub fn frames_over_limits(motion: &Motion, limits: &[JointLimit], tolerance: f64) -> usize {
    (0..motion.len())
        .filter(|&f| {
            let pose = motion.pose(f);
            limits.iter().any(|l| {
                pose.rotations
                    .get(l.joint())
                    .is_some_and(|&q: &DQuat| l.violation(q) > tolerance)
            })
        })
        .count()
}

/// Turns every joint of `poses` whose twist lies outside the range of
/// its [`Hinge`](JointLimitKind::Hinge) or [`Cone`](JointLimitKind::Cone)
/// limit back into it about the limit's axis ([`JointLimit::clamped`],
/// which leaves a cone's swing as it is); swings are left to the IK's
/// penalties. The fitter does this to its output: the IK keeps knees and
/// elbows inside their limits at the constrained frames, but between
/// them the displacement map can carry a bend past straight into a frame
/// whose own knee is straight.
pub(crate) fn clamp_twists(poses: &mut [quatmap::Pose], limits: &[JointLimit]) {
    for l in limits
        .iter()
        .filter(|l| !matches!(l.kind(), JointLimitKind::Axis { .. }))
    {
        for pose in poses.iter_mut() {
            if let Some(q) = pose.rotations.get_mut(l.joint()) {
                *q = l.clamped(*q);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_example_walk_meets_its_own_limits_and_knees_are_hinges() {
        let clip = crate::example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let limits = humanoid_limits(sk, m, &map, &HumanoidLimitOptions::default()).unwrap();
        assert_eq!(worst_limit_violation(m, &limits), None);
        let leg = map.limb(LimbId::LeftLeg).unwrap();
        let knee = limits.iter().find(|l| l.joint() == leg.middle()).unwrap();
        let JointLimitKind::Cone {
            twist_min: min,
            twist_max: max,
            max_swing,
            ..
        } = *knee.kind()
        else {
            panic!("the knee is not a hinge: {knee:?}");
        };
        // One-sided: straight (the example's knees bend from a straight
        // rest) less the tolerance, to the clip's bend plus the margin; the
        // example's knees turn about their axis only.
        assert!(min >= -1.5f64.to_radians() && max > 0.5, "{min} {max}");
        assert!((max_swing - 15f64.to_radians()).abs() < 1e-6, "{max_swing}");
        let hip = limits.iter().find(|l| l.joint() == leg.upper()).unwrap();
        assert!(matches!(hip.kind(), JointLimitKind::Cone { .. }));
        // The knees of the walk bend one way: none backwards.
        let axes = hinge_axes_from_motion(sk, m, &map);
        assert!(backward_bends(sk, m, &map, &axes, 1e-6).is_empty());
    }

    #[test]
    fn bad_options_are_named() {
        let clip = crate::example_walk();
        let map = HumanoidMap::detect(&clip.skeleton);
        let o = HumanoidLimitOptions::default().margin(-1.0);
        let e = humanoid_limits(&clip.skeleton, &clip.motion, &map, &o).unwrap_err();
        assert!(e.to_string().contains("margin"), "{e}");
        let o = HumanoidLimitOptions::default().straight_tolerance(f64::NAN);
        let e = humanoid_limits(&clip.skeleton, &clip.motion, &map, &o).unwrap_err();
        assert!(e.to_string().contains("straight tolerance"), "{e}");
    }

    #[test]
    fn a_knee_bent_backwards_is_found() {
        let clip = crate::example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let axes = hinge_axes_from_motion(sk, m, &map);
        let leg = map.limb(LimbId::LeftLeg).unwrap();
        let axis = axes[LimbId::LeftLeg.index()].unwrap();
        let mut poses = m.poses().to_vec();
        // Frame 3: the left knee turned 30° the other way from straight.
        poses[3].rotations[leg.middle()] = DQuat::from_axis_angle(axis, -0.5);
        let bent = m.with_poses(sk, poses).unwrap();
        let found = backward_bends(sk, &bent, &map, &axes, 1f64.to_radians());
        assert!(
            found
                .iter()
                .any(|&(f, id, a)| f == 3 && id == LimbId::LeftLeg && a < -0.4),
            "{found:?}"
        );
        // The limits measured on the walk reject that knee.
        let limits = humanoid_limits(sk, m, &map, &HumanoidLimitOptions::default()).unwrap();
        let knee = limits.iter().find(|l| l.joint() == leg.middle()).unwrap();
        assert!(knee.violation(bent.pose(3).rotations[leg.middle()]) > 0.4);
    }
}
