//! A human clip onto the robot, the paper's way.
//!
//! # Method
//!
//! 1. **Axes and scale.** Human world positions (BVH: Y up, any unit) go
//!    to the robot's world (Z up, metres) by `c(x, y, z) = (z, x, y)` (the
//!    clip's +Z, its usual facing, becomes the robot's +X) and the leg
//!    ratio `s = L_robot / L_human` (hip–knee plus knee–ankle lengths):
//!    `P(p) = s·c(p − o) + (0, 0, ground)`, with `o` the pelvis's place at
//!    frame 0 on the clip's floor. Hands and elbows are placed from the
//!    scaled shoulder by the arm ratio, `P(sh) + s_arm·c(p − sh)`; the
//!    ankle's height above the floor changes by the difference of the two
//!    figures' ankle heights (the robot's sole from its foot's collision
//!    shapes).
//! 2. **Goals per frame.** The hips (the legs' upper links) and knees at
//!    the scaled human ones, the pelvis turned as the human hips (left to
//!    right, level), the torso as the human shoulders over the hips, the
//!    wrists and elbows at the placed hands and elbows, and each foot at
//!    the scaled ankle, turned to the human foot's heading and its pitch
//!    relative to the human's own flat foot. The heading is that of the
//!    foot's lateral axis (found in the ankle joint's frame from the frames
//!    the foot is flat), which stays level as the foot pitches; the pitch
//!    is heel to ball about it. Taken from the heel-to-ball direction
//!    alone, the heading turned half a turn whenever a toe-off pointed the
//!    toe down past the vertical, and the robot's leg followed it round to
//!    its hip yaw limit (±2.76 rad on five of the thirteen walks).
//! 3. **Feet held.** Through each foot contact of the human clip (the foot
//!    model of [`spacetime::detect_contacts`]) the robot's foot has one
//!    anchor: the scaled ankle's place and the foot's heading at the
//!    contact's stillest frame, flat on the ground. Where the human heel
//!    is planted the robot's heel (its rearmost contact points) is held
//!    there, where the ball is its toe (the frontmost), and while both are
//!    the foot is held flat; the holds ease in and out over
//!    [`RetargetOptions::ease_seconds`] with the smooth step.
//! 4. **Per-frame answers, fitted coarse to fine.** Level `k` solves every
//!    frame's goals ([`crate::ik`]) starting from, and nearest to, the
//!    motion `M_k` so far; the displacements `D(f) = A(f) ⊖ M_k(f)` (base
//!    translation, base rotation `log(R_A·R_Mᵀ)`, joint differences: the
//!    joint space is Euclidean) are fitted by one uniform cubic B-spline
//!    with knot spacing halving each level ([`bspline_ml`], Eq. 2) and
//!    composed, `M_{k+1} = M_k ⊕ D̃`, so the trajectory is smooth by
//!    construction. `M_0` is the robot in its zero configuration carried
//!    by the pelvis goal. Levels with knots closer than
//!    [`RetargetOptions::legs_only_seconds`] fit the base and the legs
//!    alone: the arms and waist keep the coarser levels' smoothness.
//! 5. **The legs' finish.** Each frame's leg joints are solved once more
//!    for the foot holds, the ground and (at half its weight) the
//!    contact's turn of the foot, from the fitted motion and
//!    pulled towards it with the weight
//!    [`RetargetOptions::finish_joint_prior`] per joint (0.5, against 10⁻³
//!    in the levels' solves); the corrections are fitted with knots
//!    [`RetargetOptions::finish_seconds`] apart, and where a foot is held
//!    the exact correction is blended in by how far it is held. Where a
//!    fully held foot is then still more than 5 mm off its anchors for a
//!    quarter of a second or longer (the leg cannot reach them at the base
//!    the levels gave: on `cmu_max_131_01` the performer kneels, and the
//!    G1's ankle, its pitch and roll at their limits, cannot keep the
//!    foot flat under so low a shank), the base is moved as a solve of
//!    the base and both legs for the anchors would move it (on the kneel
//!    up to 8 cm, nearly all of it horizontal: the pelvis over the front
//!    foot, the back shank steeper), that move fitted by a spline 0.2 s
//!    apart, zero from a knot spacing beyond the frames that need it, and
//!    each leg solved again for its anchors at the moved base: the held
//!    heel was 2–2.5 cm off its anchor through the kneel, 0.3 cm now, and
//!    a held point 2.65 cm at worst, 0.89 now. The walks' feet are off
//!    that far only at toe-offs, for at most 0.1 s, and are left to the
//!    legs (moving the body for them raised `cmu_mb_02_01_walk`'s slide
//!    from 0.79 to 1.08 cm). Where a point of a foot is still under the
//!    ground after that, the leg is
//!    lifted onto it by the least change (its held points kept where they
//!    are at the hold's weight), and where the leg alone cannot (its
//!    ankle at a limit), the base is raised: by how far a solve of the
//!    base and both legs (both feet's floors, their held points kept
//!    where they are but not under the floor) would raise it, eased over
//!    the holds' ease like the human fit's ground finish, each leg then
//!    solved again for its floor and held points. Soles went 0.76 cm
//!    under on `cmu_max_131_01`'s kneel and 0.46 cm at C05's toe-offs,
//!    0.28 and 0.15 now; raised frame by frame as solved, the base jumped
//!    up to 1.8 cm in one frame. A frame whose
//!    exact answer still puts a sole point under the ground is solved
//!    again without the foot's turn, the holds and the floor alone
//!    placing the foot: the turn (the human foot's pitch) had given way
//!    to the floor penalty only part of the way and rolled the sole in
//!    (0.77 cm on C20 at toe-off, 1.12 cm on `cmu_mb_02_01_walk`; 0.43
//!    and 0.17 now), and the held point slid as the leg took up the roll
//!    (`cmu_max_131_01` 1.62 → 0.50 cm). The
//!    stronger pull keeps the per-frame corrections continuous: a leg
//!    that may meet its holds several ways (a toe held, the heel let go)
//!    otherwise jumped between them from one frame to the next (a knee
//!    by 0.33 rad in one frame at 120 fps), which the velocity limits then
//!    cut into a lag of the held foot (7.3 cm of slide on a 30 fps walk
//!    resampled to 120 fps; 1.1 cm now).
//! 6. **Limits.** Every joint is clamped into its position limits, then
//!    its per-frame change limited to `velocity · Δt` by a forward and a
//!    backward pass (which keeps it inside the position limits), so no
//!    output frame exceeds a URDF limit. Where that pass cut a joint at a
//!    frame and a foot point is under the ground there (a knee flexing
//!    faster than its limit leaves the foot low: 1.12 cm under on
//!    `cmu_max_131_01` at 50 fps), the leg is lifted onto the floor again
//!    with its joints kept inside their limits and within their velocity
//!    limits of the frames before and after (0.31 cm now).
//!
//! [`per_frame`] is the baseline the robotics tools use: the same goals
//! solved frame after frame, each from the last answer, without the fit.

use std::ops::Range;

use bspline_ml::{Domain, FitScratch, KnotSpacing, Knots, UniformSpline};
use glam::{DQuat, DVec3};
use spacetime::{
    Clip, ContactOptions, Foot, FootPointKind, HumanoidMap, LimbId, WorldTransform, hold_weight,
};

use crate::Error;
use crate::ik::{Goal, IkOptions, RobotPose, Solver};
use crate::map::RobotMap;
use crate::model::{Frame, RobotModel};

/// Options of [`retarget`].
#[derive(Clone, Debug, PartialEq)]
pub struct RetargetOptions {
    /// Output frame rate (the human clip is resampled to it); `None`: the
    /// clip's own.
    pub fps: Option<f64>,
    /// The ground's height in the robot's world, metres (0).
    pub ground: f64,
    /// Spline levels (4).
    pub levels: usize,
    /// Knot spacing of the coarsest level, seconds (0.5); it halves each
    /// level.
    pub coarsest_seconds: f64,
    /// How long a foot hold eases in and out, seconds (0.1).
    pub ease_seconds: f64,
    /// How much lower the hips go than the scaled human's, as a share of
    /// the robot's leg length (0.08): slack for the legs to reach. At 0.03
    /// a G1 ankle at its limit at toe-off lifted the held toe 1.0–1.3 cm
    /// off its anchor on six walks and the held legs kept more of the
    /// capture's frame-to-frame wiggle (jitter 0.53 of per-frame IK's on a
    /// 120 fps walk); at 0.10 the knees bend so far that two runs' soles
    /// dip 0.53 cm (the shared walks, 0.03–0.10).
    pub crouch: f64,
    /// Knot spacing of the legs' finish, seconds (1/15: two frames at
    /// 30 fps, eight at 120).
    pub finish_seconds: f64,
    /// The weight of each leg joint's pull to the fitted motion in the
    /// legs' finish (0.5; the solver's own [`IkOptions::joint_prior`] in
    /// the levels).
    pub finish_joint_prior: f64,
    /// The per-frame solver (its iteration cap applies to the first
    /// level and the per-frame baseline).
    pub ik: IkOptions,
    /// The iteration cap of the later levels and the finish, which start
    /// from a motion already near the goals (4).
    pub later_iterations: usize,
    /// Levels whose knots are closer than this (seconds, 0.1) fit the base
    /// and the legs alone; the arms and waist keep the coarser levels'
    /// smoothness. 0: every level fits every joint.
    pub legs_only_seconds: f64,
    /// Humanoid-map overrides for the human clip (`--humanoid`), for rigs
    /// whose joint names detection misses; `None`: detected.
    pub humanoid: Option<spacetime::HumanoidNames>,
    /// Where a fully held foot stays more than 5 mm off its anchors for
    /// this long or longer (seconds, 0.25), the finish moves the base so
    /// that the leg reaches them (step 5 of the module docs: the feet
    /// before the pelvis's tracking, as a robot stands on its feet);
    /// `None`: the base stays where the levels put it.
    pub reach_seconds: Option<f64>,
}

impl Default for RetargetOptions {
    fn default() -> Self {
        Self {
            fps: None,
            ground: 0.0,
            levels: 4,
            coarsest_seconds: 0.5,
            ease_seconds: 0.1,
            crouch: 0.08,
            finish_seconds: 1.0 / 15.0,
            finish_joint_prior: 0.5,
            ik: IkOptions::default(),
            later_iterations: 4,
            legs_only_seconds: 0.1,
            humanoid: None,
            reach_seconds: Some(REACH_MIN_SECONDS),
        }
    }
}

impl RetargetOptions {
    fn validate(&self) -> Result<(), Error> {
        let check = |what: &str, v: f64, ok: bool, expected: &str| {
            if ok {
                Ok(())
            } else {
                Err(Error::OutOfRange {
                    what: what.into(),
                    value: v,
                    expected: expected.into(),
                })
            }
        };
        if let Some(fps) = self.fps {
            check(
                "fps",
                fps,
                fps.is_finite() && fps > 0.0 && fps <= 1000.0,
                "in (0, 1000]",
            )?;
        }
        check(
            "ground",
            self.ground,
            self.ground.is_finite() && self.ground.abs() < 1e3,
            "a height within ±1000 m",
        )?;
        check(
            "levels",
            self.levels as f64,
            (1..=12).contains(&self.levels),
            "1 to 12",
        )?;
        check(
            "coarsest knot spacing (s)",
            self.coarsest_seconds,
            self.coarsest_seconds.is_finite()
                && self.coarsest_seconds > 0.0
                && self.coarsest_seconds <= 60.0,
            "in (0, 60]",
        )?;
        check(
            "ease (s)",
            self.ease_seconds,
            self.ease_seconds.is_finite() && (0.0..=10.0).contains(&self.ease_seconds),
            "in [0, 10]",
        )?;
        if let Some(r) = self.reach_seconds {
            check(
                "reach duration (s)",
                r,
                r.is_finite() && (0.0..=60.0).contains(&r),
                "in [0, 60]",
            )?;
        }
        check(
            "finish knot spacing (s)",
            self.finish_seconds,
            self.finish_seconds.is_finite()
                && self.finish_seconds > 0.0
                && self.finish_seconds <= 60.0,
            "in (0, 60]",
        )?;
        check(
            "legs-only knot spacing (s)",
            self.legs_only_seconds,
            self.legs_only_seconds.is_finite() && (0.0..=60.0).contains(&self.legs_only_seconds),
            "in [0, 60]",
        )?;
        check(
            "finish joint prior",
            self.finish_joint_prior,
            self.finish_joint_prior.is_finite() && (0.0..=1e6).contains(&self.finish_joint_prior),
            "in [0, 1e6]",
        )
    }
}

/// A robot trajectory: per frame the base (root link) frame and the joint
/// positions in the URDF's order.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotMotion {
    /// Frames per second.
    pub fps: f64,
    /// The actuated joints' names, URDF order.
    pub joint_names: Vec<String>,
    /// The base frame per frame.
    pub base: Vec<Frame>,
    /// Joint positions per frame (`frames × joints`).
    pub q: Vec<Vec<f64>>,
}

impl RobotMotion {
    /// The number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.base.len()
    }

    /// Whether there are no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.base.is_empty()
    }
}

/// What a retarget did.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RetargetReport {
    /// The leg scale `s` (robot metres per human unit).
    pub leg_scale: f64,
    /// The arm scale.
    pub arm_scale: f64,
    /// Frames.
    pub frames: usize,
    /// Foot contacts of the human clip (left, right).
    pub contacts: [usize; 2],
    /// The point of the clip (its units, Y up) that became the robot
    /// world's origin on the ground: the pelvis at frame 0, on the floor.
    pub origin: [f64; 3],
    /// The ground height of the robot's world, metres.
    pub ground: f64,
    /// Per level: knot spacing (frames) and the largest foot-goal error
    /// over held frames after it, cm; the last entry is after the legs'
    /// finish (its knot spacing).
    pub levels: Vec<(f64, f64)>,
    /// Joint frames the velocity pass changed.
    pub velocity_limited: usize,
}

impl RetargetReport {
    /// Where the robot's world lies in the clip's: the placement that
    /// draws a robot trajectory ([`crate::output::to_bvh_placed`]) over the
    /// human clip it came from, in the clip's units and axes.
    #[must_use]
    pub fn placement_in_clip(&self) -> crate::output::Placement {
        let rotation = crate::output::Placement::VIEW.rotation;
        let scale = 1.0 / self.leg_scale;
        let o = DVec3::from_array(self.origin);
        crate::output::Placement {
            scale,
            rotation,
            offset: o - scale * (rotation * DVec3::new(0.0, 0.0, self.ground)),
        }
    }
}

/// The scaled human motion and the goals it gives.
pub(crate) struct Problem {
    pub(crate) fps: f64,
    /// Per frame its goals.
    pub(crate) goals: Vec<Vec<Goal>>,
    /// Per frame, whether a foot is held in full (for the report).
    pub(crate) held: Vec<bool>,
    /// Per frame and foot, how far the foot is held (the contact's ease
    /// times its strongest point's weight), in [0, 1].
    pub(crate) hold: Vec<[f64; 2]>,
    /// Per frame the initial base (pelvis goal).
    pub(crate) base0: Vec<Frame>,
    pub(crate) leg_scale: f64,
    pub(crate) arm_scale: f64,
    pub(crate) contacts: [usize; 2],
    /// The human clip's foot contacts ([`contact_options`]).
    pub(crate) human_contacts: spacetime::Contacts,
    pub(crate) origin: DVec3,
    /// The holds' ease, frames.
    pub(crate) ease: usize,
    /// [`RetargetOptions::reach_seconds`].
    pub(crate) reach_seconds: Option<f64>,
}

/// The body frame with `left` as its Y axis and `up` as near its Z axis
/// as `left` allows (X forward = Y × Z).
fn body_frame(left: DVec3, up: DVec3) -> DQuat {
    let y = left.normalize_or(DVec3::Y);
    let x = y.cross(up).normalize_or(DVec3::X);
    let z = x.cross(y);
    DQuat::from_mat3(&glam::DMat3::from_cols(x, y, z)).normalize()
}

/// Y up to Z up: the clip's +Z (forward) becomes +X.
fn c(p: DVec3) -> DVec3 {
    DVec3::new(p.z, p.x, p.y)
}

/// The weight of a foot point at frame `f` of contact `c`, from its
/// intervals `iv` within the contact: 1 inside an interval, eased in over
/// the `k` frames before it and out over the `k` after it (so the toe is
/// brought down before the human ball lands and the heel let go after the
/// human heel lifts: the point is fully held while the human's is
/// planted), 0 farther.
fn inner_weight(iv: &[Range<usize>], c: &Range<usize>, f: usize, k: usize) -> f64 {
    iv.iter()
        .map(|r| r.start.max(c.start)..r.end.min(c.end))
        .map(|r| hold_weight(&r, f, k))
        .fold(0.0, f64::max)
}

/// The weight of a fully held foot point's goal.
pub(crate) const HOLD_WEIGHT: f64 = w::HOLD;

/// Weights of the goals (metres and radians).
mod w {
    pub(super) const HIP: f64 = 30.0;
    pub(super) const KNEE: f64 = 2.0;
    pub(super) const ANKLE: f64 = 30.0;
    pub(super) const FOOT_TURN: f64 = 3.0;
    pub(super) const HOLD: f64 = 300.0;
    pub(super) const HOLD_TURN: f64 = 30.0;
    pub(super) const PELVIS_TURN: f64 = 10.0;
    pub(super) const TORSO_TURN: f64 = 5.0;
    pub(super) const WRIST: f64 = 5.0;
    pub(super) const ELBOW: f64 = 1.0;
}

/// The robot's foot: its ankle link, heel and toe points (link frame),
/// the ankle's height above the sole and the rest rotation of the foot
/// relative to its heading frame.
#[derive(Clone, Debug)]
pub(crate) struct RobotFoot {
    pub(crate) link: usize,
    pub(crate) heel: DVec3,
    pub(crate) toe: DVec3,
    pub(crate) ankle_height: f64,
    /// Every contact point of the foot (link frame).
    pub(crate) points: Vec<DVec3>,
    /// `R_link = R_z(heading)·offset` for a flat foot.
    offset: DQuat,
}

pub(crate) fn robot_foot(model: &RobotModel, map: &RobotMap, k: usize) -> RobotFoot {
    let link = map.legs[k].lower;
    let rest = model.forward(&Frame::IDENTITY, &model.neutral());
    let rl = rest[link];
    // Contact points of the foot link and its descendants, in its frame.
    let mut pts: Vec<DVec3> = Vec::new();
    for (i, l) in model.links().iter().enumerate() {
        if model.is_ancestor_or_self(link, i) {
            let to_foot = |p: DVec3| rl.rotation.conjugate() * (rest[i].apply(p) - rl.translation);
            pts.extend(l.contact_points.iter().map(|&p| to_foot(p)));
        }
    }
    if pts.is_empty() {
        pts.push(DVec3::ZERO);
    }
    // Forward: the pelvis's +X at rest (the robot's facing), in the foot's frame.
    let fwd = rl.rotation.conjugate() * (rest[map.pelvis].rotation * DVec3::X);
    let along = |p: &DVec3| p.dot(fwd);
    let lo = pts.iter().map(along).fold(f64::INFINITY, f64::min);
    let hi = pts.iter().map(along).fold(f64::NEG_INFINITY, f64::max);
    let mean = |sel: &dyn Fn(f64) -> bool| {
        let v: Vec<DVec3> = pts.iter().copied().filter(|p| sel(along(p))).collect();
        v.iter().copied().sum::<DVec3>() / v.len().max(1) as f64
    };
    let heel = mean(&|a| a <= lo + 0.01);
    let toe = mean(&|a| a >= hi - 0.01);
    let sole = pts
        .iter()
        .map(|p| (rl.rotation * *p).z)
        .fold(f64::INFINITY, f64::min);
    let world_fwd = rest[map.pelvis].rotation * DVec3::X;
    let heading = world_fwd.y.atan2(world_fwd.x);
    RobotFoot {
        link,
        heel,
        toe,
        ankle_height: -sole,
        points: pts.clone(),
        offset: (DQuat::from_rotation_z(heading).conjugate() * rl.rotation).normalize(),
    }
}

/// The human side: per frame the world transforms of the clip.
struct Human<'a> {
    clip: &'a Clip,
    map: HumanoidMap,
    worlds: Vec<Vec<WorldTransform>>,
}

impl Human<'_> {
    fn at(&self, f: usize, j: usize) -> DVec3 {
        self.worlds[f][j].position_world
    }
}

fn limb(map: &HumanoidMap, id: LimbId) -> Result<spacetime::Limb, Error> {
    map.limb(id)
        .cloned()
        .ok_or_else(|| Error::Map(format!("the clip has no recognisable {}", id.name())))
}

fn limb_length(sk: &spacetime::Skeleton, l: &spacetime::Limb) -> f64 {
    sk.joint(l.middle()).offset.length() + sk.joint(l.lower()).offset.length()
}

/// The human clip's humanoid map: detected, with the options' overrides.
pub(crate) fn human_map(
    sk: &spacetime::Skeleton,
    options: &RetargetOptions,
) -> Result<HumanoidMap, Error> {
    Ok(match &options.humanoid {
        Some(names) => HumanoidMap::detect_with(sk, names)?,
        None => HumanoidMap::detect(sk),
    })
}

/// Builds the goals of every frame (steps 1–3).
pub(crate) fn problem(
    clip: &Clip,
    model: &RobotModel,
    map: &RobotMap,
    options: &RetargetOptions,
) -> Result<Problem, Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let hmap = human_map(sk, options)?;
    let legs = [
        limb(&hmap, LimbId::LeftLeg)?,
        limb(&hmap, LimbId::RightLeg)?,
    ];
    let arms = [
        limb(&hmap, LimbId::LeftArm)?,
        limb(&hmap, LimbId::RightArm)?,
    ];
    let n = m.len();
    let worlds: Vec<Vec<WorldTransform>> = (0..n)
        .map(|f| spacetime::forward_kinematics(sk, m.pose(f), m.frame_translations(f)))
        .collect();
    let human = Human {
        clip,
        map: hmap,
        worlds,
    };
    let h = spacetime::character_height(sk, Some(m));
    let contacts =
        spacetime::detect_contacts_with_height(sk, m, &human.map, h, &contact_options())?;
    let rest = model.forward(&Frame::IDENTITY, &model.neutral());
    let rpos = |l: usize| rest[l].translation;
    let rlen = |l: &crate::map::Limb| {
        rpos(l.upper).distance(rpos(l.middle)) + rpos(l.middle).distance(rpos(l.lower))
    };
    let leg_scale = 0.5 * (rlen(&map.legs[0]) + rlen(&map.legs[1]))
        / (0.5 * (limb_length(sk, &legs[0]) + limb_length(sk, &legs[1])));
    let arm_scale = 0.5 * (rlen(&map.arms[0]) + rlen(&map.arms[1]))
        / (0.5 * (limb_length(sk, &arms[0]) + limb_length(sk, &arms[1])));
    if !(leg_scale.is_finite() && leg_scale > 0.0 && arm_scale.is_finite() && arm_scale > 0.0) {
        return Err(Error::Map(
            "the clip's or the robot's legs or arms have no length".into(),
        ));
    }
    let floor = contacts.floor;
    let p0 = human.at(0, human.map.pelvis());
    let origin = DVec3::new(p0.x, floor, p0.z);
    let ground = options.ground;
    let place = |p: DVec3| leg_scale * c(p - origin) + DVec3::new(0.0, 0.0, ground);
    // The hips a little lower than the scaled human's (a share of the leg
    // length): a leg stretched straight at heel strike, as human legs are,
    // has no reach left for the robot's other proportions, nor an ankle at
    // its limit at toe-off.
    let crouch = DVec3::new(
        0.0,
        0.0,
        options.crouch * 0.5 * (rlen(&map.legs[0]) + rlen(&map.legs[1])),
    );
    let feet = [robot_foot(model, map, 0), robot_foot(model, map, 1)];
    let feet = &feet;
    // Body-frame offsets of the robot at rest.
    let mid = |a: DVec3, b: DVec3| 0.5 * (a + b);
    let pelvis_rest = body_frame(rpos(map.legs[0].upper) - rpos(map.legs[1].upper), DVec3::Z);
    let pelvis_off = pelvis_rest.conjugate() * rest[map.pelvis].rotation;
    let torso_rest = body_frame(
        rpos(map.arms[0].upper) - rpos(map.arms[1].upper),
        mid(rpos(map.arms[0].upper), rpos(map.arms[1].upper))
            - mid(rpos(map.legs[0].upper), rpos(map.legs[1].upper)),
    );
    let torso_off = torso_rest.conjugate() * rest[map.torso].rotation;
    let fps = m.fps();
    let ease = (options.ease_seconds * fps).round().max(0.0) as usize;
    let mut goals: Vec<Vec<Goal>> = vec![Vec::with_capacity(16); n];
    let mut held = vec![false; n];
    let mut hold = vec![[0.0; 2]; n];
    let mut base0 = Vec::with_capacity(n);
    // The human foot's direction, heel to ball (robot axes), per frame and
    // foot.
    let foot_dir = |f: usize, k: usize| -> Option<DVec3> {
        let fc = contacts.foot(Foot::BOTH[k]);
        let front = toe_kind(fc);
        let ball = fc.points.iter().find(|p| p.kind == front)?;
        let w = &human.worlds[f][ball.point.joint];
        let b = w.position_world + w.rotation_world * ball.point.offset_local;
        Some(c(b - human.at(f, fc.heel_joint)))
    };
    // Each foot's lateral axis in the frame of its ankle joint, from the
    // frames the foot is flat (level, square to the foot's direction
    // there): it stays level as the foot pitches, so the heading it gives
    // holds when the toe points down past the vertical at a toe-off, where
    // the direction's own heading turns half a turn (and the robot's leg
    // twisted round at its hip yaw limit to follow it).
    let mut lateral = [None; 2];
    let mut flat_frames: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
    for k in 0..2 {
        let fc = contacts.foot(Foot::BOTH[k]);
        let planted = |kind: FootPointKind, f: usize| {
            fc.points.iter().any(|p| p.kind == kind && p.is_planted(f))
        };
        flat_frames[k] = (0..n)
            .filter(|&f| planted(FootPointKind::Heel, f) && planted(toe_kind(fc), f))
            .collect();
        // A foot never flat (a run on its balls): the frames any of its
        // points is planted, the lateral axis level and square to the
        // foot's direction there too while the foot does not roll.
        let planted_any: Vec<usize>;
        let frames = if flat_frames[k].is_empty() {
            planted_any = (0..n)
                .filter(|&f| fc.points.iter().any(|p| p.is_planted(f)))
                .collect();
            &planted_any
        } else {
            &flat_frames[k]
        };
        let sum: DVec3 = frames
            .iter()
            .filter_map(|&f| {
                let l = DVec3::Z.cross(foot_dir(f, k)?).try_normalize()?;
                // Robot axes back to the clip's, then into the ankle's frame.
                let clip = DVec3::new(l.y, l.z, l.x);
                Some(human.worlds[f][fc.heel_joint].rotation_world.conjugate() * clip)
            })
            .sum();
        lateral[k] = sum.try_normalize();
    }
    // The foot's heading (yaw of its level forward direction) and pitch
    // (of heel to ball, about the lateral axis: past ±90° as the toe turns
    // under), robot axes.
    let heading_pitch = |f: usize, k: usize| -> (f64, f64) {
        let d = foot_dir(f, k).unwrap_or(DVec3::X);
        let fc = contacts.foot(Foot::BOTH[k]);
        let forward = lateral[k]
            .and_then(|l| {
                let l = c(human.worlds[f][fc.heel_joint].rotation_world * l);
                DVec3::new(l.x, l.y, 0.0).try_normalize()
            })
            .map(|l| l.cross(DVec3::Z))
            .or_else(|| DVec3::new(d.x, d.y, 0.0).try_normalize())
            .unwrap_or(DVec3::X);
        (forward.y.atan2(forward.x), d.z.atan2(d.dot(forward)))
    };
    let mut pitch0 = [0.0; 2];
    let mut ankle_lift = [0.0; 2];
    for k in 0..2 {
        let fc = contacts.foot(Foot::BOTH[k]);
        let mut flat: Vec<f64> = flat_frames[k]
            .iter()
            .map(|&f| heading_pitch(f, k).1)
            .collect();
        flat.sort_by(f64::total_cmp);
        pitch0[k] = flat.get(flat.len() / 2).copied().unwrap_or(0.0);
        let heel_clear = fc
            .points
            .iter()
            .find(|p| p.kind == FootPointKind::Heel)
            .map_or(0.0, |p| p.ground - floor);
        ankle_lift[k] = feet[k].ankle_height - leg_scale * heel_clear;
    }
    let foot_turn = |f: usize, k: usize, heading: Option<f64>| -> DQuat {
        let (yaw, pitch) = heading_pitch(f, k);
        let yaw = heading.unwrap_or(yaw);
        let pitch = pitch - pitch0[k];
        (DQuat::from_rotation_z(yaw) * DQuat::from_rotation_y(-pitch) * feet[k].offset).normalize()
    };
    for (f, g) in goals.iter_mut().enumerate() {
        let hip = [
            place(human.at(f, legs[0].upper())) - crouch,
            place(human.at(f, legs[1].upper())) - crouch,
        ];
        for k in 0..2 {
            g.push(Goal::on(map.legs[k].upper, DVec3::ZERO).at(hip[k], w::HIP));
            g.push(
                Goal::on(map.legs[k].middle, DVec3::ZERO)
                    .at(place(human.at(f, legs[k].middle())), w::KNEE),
            );
        }
        let pelvis_turn = (body_frame(
            c(human.at(f, legs[0].upper()) - human.at(f, legs[1].upper())),
            DVec3::Z,
        ) * pelvis_off)
            .normalize();
        g.push(Goal::on(map.pelvis, DVec3::ZERO).turned(pelvis_turn, w::PELVIS_TURN));
        let sh = [human.at(f, arms[0].upper()), human.at(f, arms[1].upper())];
        let hips_mid = mid(human.at(f, legs[0].upper()), human.at(f, legs[1].upper()));
        let torso_turn = body_frame(c(sh[0] - sh[1]), c(mid(sh[0], sh[1]) - hips_mid)) * torso_off;
        g.push(Goal::on(map.torso, DVec3::ZERO).turned(torso_turn.normalize(), w::TORSO_TURN));
        for k in 0..2 {
            let s = place(sh[k]);
            let arm = |j: usize| s + arm_scale * c(human.at(f, j) - sh[k]);
            g.push(Goal::on(map.arms[k].lower, DVec3::ZERO).at(arm(arms[k].lower()), w::WRIST));
            g.push(Goal::on(map.arms[k].middle, DVec3::ZERO).at(arm(arms[k].middle()), w::ELBOW));
        }
        // The initial base: the pelvis where the hips put it.
        let hips_mid_r = mid(hip[0], hip[1]);
        let rest_mid = mid(rpos(map.legs[0].upper), rpos(map.legs[1].upper));
        base0.push(Frame {
            translation: hips_mid_r
                - pelvis_turn
                    * (rest[map.pelvis].rotation.conjugate() * (rest_mid - rpos(map.pelvis))),
            rotation: pelvis_turn,
        });
    }
    // Feet: free goals, and holds through the contacts.
    let mut counts = [0; 2];
    for k in 0..2 {
        let fc = contacts.foot(Foot::BOTH[k]);
        counts[k] = fc.foot.len();
        let foot = &feet[k];
        let ankle_free =
            |f: usize| place(human.at(f, fc.heel_joint)) + DVec3::new(0.0, 0.0, ankle_lift[k]);
        let intervals = |kind: FootPointKind| -> Vec<Range<usize>> {
            fc.points
                .iter()
                .filter(|p| p.kind == kind)
                .flat_map(|p| p.intervals.iter().cloned())
                .collect()
        };
        let (heel_iv, ball_iv) = (intervals(FootPointKind::Heel), intervals(toe_kind(fc)));
        // Each frame's foot contact (the nearest within the ease) and the
        // anchors of the contacts.
        let near = spacetime::nearest_interval(&fc.foot, n, ease);
        let mut anchors: Vec<(DVec3, f64)> = Vec::with_capacity(fc.foot.len());
        for r in &fc.foot {
            let r: Range<usize> = r.start.min(n)..r.end.min(n).max(r.start.min(n));
            if r.is_empty() {
                anchors.push((DVec3::ZERO, 0.0));
                continue;
            }
            let speed = |f: usize| {
                let (a, b) = (f.saturating_sub(1).max(r.start), (f + 1).min(r.end - 1));
                (ankle_free(b) - ankle_free(a)).truncate().length()
            };
            let a = r
                .clone()
                .min_by(|&x, &y| speed(x).total_cmp(&speed(y)))
                .unwrap_or(r.start);
            let p = ankle_free(a);
            anchors.push((
                DVec3::new(p.x, p.y, ground + foot.ankle_height),
                heading_pitch(a, k).0,
            ));
        }
        for f in 0..n {
            let g = &mut goals[f];
            // Every contact point stays on or above the ground.
            for &u in &foot.points {
                g.push(Goal::on(foot.link, u).above(ground, w::HOLD));
            }
            let Some(ci) = near[f] else {
                g.push(
                    Goal::on(foot.link, DVec3::ZERO)
                        .at(ankle_free(f), w::ANKLE)
                        .turned(foot_turn(f, k, None), w::FOOT_TURN),
                );
                continue;
            };
            let c = &fc.foot[ci];
            let s = hold_weight(c, f, ease);
            held[f] |= s >= 1.0;
            if s < 1.0 {
                g.push(
                    Goal::on(foot.link, DVec3::ZERO)
                        .at(ankle_free(f), w::ANKLE * (1.0 - s))
                        .turned(foot_turn(f, k, None), w::FOOT_TURN * (1.0 - s)),
                );
            }
            // Each point's weight at the nearest frame of the contact, eased
            // around its own intervals ([`inner_weight`]) so the holds hand
            // over without a step; a contact where only the tip is planted
            // holds the toe.
            let at = f.clamp(c.start, c.end.saturating_sub(1).max(c.start));
            let (wh, wb) = (
                inner_weight(&heel_iv, c, at, ease),
                inner_weight(&ball_iv, c, at, ease),
            );
            let wb = if wh == 0.0 && wb == 0.0 { 1.0 } else { wb };
            let (anchor, yaw) = anchors[ci];
            let flat = (DQuat::from_rotation_z(yaw) * foot.offset).normalize();
            let point = |u: DVec3| anchor + flat * u;
            if wh > 0.0 {
                g.push(
                    Goal::on(foot.link, foot.heel)
                        .at(point(foot.heel), w::HOLD * s * wh)
                        .held(),
                );
            }
            if wb > 0.0 {
                g.push(
                    Goal::on(foot.link, foot.toe)
                        .at(point(foot.toe), w::HOLD * s * wb)
                        .held(),
                );
            }
            hold[f][k] = s * wh.max(wb);
            let wf = wh.min(wb);
            if wf > 0.0 {
                g.push(
                    Goal::on(foot.link, DVec3::ZERO)
                        .turned(flat, w::HOLD_TURN * s * wf)
                        .held(),
                );
            }
            if wf < 1.0 {
                g.push(
                    Goal::on(foot.link, DVec3::ZERO)
                        .turned(foot_turn(at, k, Some(yaw)), w::FOOT_TURN * s * (1.0 - wf)),
                );
            }
        }
    }
    let _ = human.clip;
    Ok(Problem {
        fps,
        goals,
        held,
        hold,
        base0,
        leg_scale,
        arm_scale,
        contacts: counts,
        human_contacts: contacts,
        origin,
        ease,
        reach_seconds: options.reach_seconds,
    })
}

/// The options the robot detects the human clip's foot contacts with:
/// the defaults, but a heel near its ground stays planted however far its
/// foot stands on its toes ([`ContactOptions::toe_stand_degrees`] off).
/// The robot's sole is rigid and has no toe to stand on: a human toe
/// stand (the kneel of `cmu_max_131_01`) is held as a flat foot, the
/// support a robot can stand on. (Held on its front edge instead, the
/// G1's sole slid 1.55 cm and went 0.99 cm under the floor there, its
/// ankle at its limit.)
pub(crate) fn contact_options() -> ContactOptions {
    ContactOptions::default().toe_stand_degrees(180.0)
}

/// The human foot point the robot's toe follows: the ball (toe joint), or
/// the tip (the foot's End Site) on a rig without toe joints (DAZ).
pub(crate) fn toe_kind(fc: &spacetime::FootContacts) -> FootPointKind {
    if fc.points.iter().any(|p| p.kind == FootPointKind::Ball) {
        FootPointKind::Ball
    } else {
        FootPointKind::Tip
    }
}

/// The zero configuration with each knee and elbow bent a little the way
/// its limits let it bend most: a straight knee at its limit is a local
/// minimum of every reach nearer than the leg's length.
fn ready_pose(model: &RobotModel, map: &RobotMap) -> Vec<f64> {
    let mut q = model.neutral();
    for l in map.legs.iter().chain(&map.arms) {
        if let Some(j) = model.links()[l.middle].joint {
            let joint = &model.joints()[j];
            let bend = if joint.upper >= -joint.lower {
                0.3
            } else {
                -0.3
            };
            q[j] = (q[j] + bend).clamp(joint.lower, joint.upper);
        }
    }
    q
}

/// [`leg_unknowns`] and the base's six.
fn base_and_leg_unknowns(model: &RobotModel, map: &RobotMap) -> Vec<bool> {
    let mut free = leg_unknowns(model, map);
    free[..6].fill(true);
    free
}

/// The unknowns of the legs' joints (the joints between the pelvis and
/// each foot), for [`Solver::solve_some`].
fn leg_unknowns(model: &RobotModel, map: &RobotMap) -> Vec<bool> {
    let mut free = vec![false; 6 + model.joints().len()];
    let above_pelvis = model.joints_to(map.pelvis);
    for l in &map.legs {
        for j in model.joints_to(l.lower) {
            if !above_pelvis.contains(&j) {
                free[6 + j] = true;
            }
        }
    }
    free
}

/// Per leg, its unknowns of [`leg_unknowns`].
fn each_leg_unknowns(model: &RobotModel, map: &RobotMap) -> [Vec<bool>; 2] {
    let all = leg_unknowns(model, map);
    let mut out = [vec![false; all.len()], vec![false; all.len()]];
    for (leg, mine) in map.legs.iter().zip(&mut out) {
        for j in model.joints_to(leg.lower) {
            mine[6 + j] = all[6 + j];
        }
    }
    out
}

/// The links the feet's ground checks read: the feet and their
/// ancestors (for [`RobotModel::forward_some_into`]).
fn foot_links(model: &RobotModel, map: &RobotMap) -> Vec<bool> {
    (0..model.links().len())
        .map(|l| {
            map.legs
                .iter()
                .any(|leg| model.is_ancestor_or_self(l, leg.lower))
        })
        .collect()
}

pub(crate) fn resampled(
    clip: &Clip,
    fps: Option<f64>,
) -> Result<std::borrow::Cow<'_, Clip>, Error> {
    Ok(match fps {
        Some(fps) if (fps - clip.motion.fps()).abs() > 1e-9 => {
            std::borrow::Cow::Owned(clip.resample(fps)?)
        }
        _ => std::borrow::Cow::Borrowed(clip),
    })
}

/// The largest error of the held foot goals over `poses`, cm.
fn held_error(model: &RobotModel, problem: &Problem, poses: &[RobotPose]) -> f64 {
    let mut worst: f64 = 0.0;
    let mut frames = Vec::new();
    for (f, pose) in poses.iter().enumerate() {
        if !problem.held[f] {
            continue;
        }
        model.forward_into(&pose.base, &pose.q, &mut frames);
        for g in &problem.goals[f] {
            if let Some((p, w)) = g.position
                && g.hold
                && w >= w::HOLD
            {
                worst = worst.max(100.0 * frames[g.link].apply(g.offset).distance(p));
            }
        }
    }
    worst
}

/// Limits: clamp into the position limits, then the per-frame change to
/// `velocity/fps` (forward, then backward). Returns the joint-frames the
/// velocity pass changed; `cut`, when given, is set per frame to whether
/// it changed a joint there.
fn apply_limits(
    model: &RobotModel,
    poses: &mut [RobotPose],
    fps: f64,
    mut cut: Option<&mut Vec<bool>>,
) -> usize {
    for p in poses.iter_mut() {
        model.clamp(&mut p.q);
    }
    if let Some(c) = cut.as_deref_mut() {
        c.clear();
        c.resize(poses.len(), false);
    }
    let mut changed = 0;
    for (j, joint) in model.joints().iter().enumerate() {
        // A hair inside the limit, so rounding never puts it over.
        let m = joint.velocity / fps * (1.0 - 1e-12);
        if !m.is_finite() {
            continue;
        }
        for f in 1..poses.len() {
            let prev = poses[f - 1].q[j];
            let x = &mut poses[f].q[j];
            let y = x.clamp(prev - m, prev + m);
            if y != *x {
                changed += 1;
                *x = y;
                if let Some(c) = cut.as_deref_mut() {
                    c[f] = true;
                }
            }
        }
        for f in (0..poses.len().saturating_sub(1)).rev() {
            let next = poses[f + 1].q[j];
            let x = &mut poses[f].q[j];
            let y = x.clamp(next - m, next + m);
            if y != *x {
                changed += 1;
                *x = y;
                if let Some(c) = cut.as_deref_mut() {
                    c[f] = true;
                }
            }
        }
    }
    changed
}

fn into_motion(model: &RobotModel, fps: f64, poses: Vec<RobotPose>) -> RobotMotion {
    let (base, q) = poses.into_iter().map(|p| (p.base, p.q)).unzip();
    RobotMotion {
        fps,
        joint_names: model.joints().iter().map(|j| j.name.clone()).collect(),
        base,
        q,
    }
}

/// The share of a contact's foot-turn goal's weight the legs' finish
/// keeps (module docs, step 5).
const FINISH_TURN_SHARE: f64 = 0.5;

/// How far below the ground a foot point may be before the legs' finish
/// solves again or lifts the leg, metres (0.1 mm).
const BELOW_TOLERANCE: f64 = 1e-4;

/// Held points farther than this from their anchors after the legs'
/// finish start to be pulled there by a move of the base, metres.
const REACH_FROM: f64 = 0.005;
/// ... and are pulled all the way from this far, metres.
const REACH_TO: f64 = 0.010;

/// The share of the way to its anchors the finish pulls a held foot
/// whose points are `off` metres from them: a smooth step from
/// [`REACH_FROM`] to [`REACH_TO`].
fn reach_share(off: f64) -> f64 {
    let t = ((off - REACH_FROM) / (REACH_TO - REACH_FROM)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// By default ([`RetargetOptions::reach_seconds`]) a held foot is pulled
/// to its anchors by a move of the base only where it is off them this
/// long, seconds. The shared walks' feet are off for
/// at most 0.10 s (a toe-off, the ankle at its limit: the legs' to take
/// up; moving the whole body for it raised `cmu_mb_02_01_walk`'s slide
/// from 0.79 to 1.08 cm); the kneel of `cmu_max_131_01` for 0.56 s.
const REACH_MIN_SECONDS: f64 = 0.25;

/// The knot spacing of the base's reach move, seconds.
const REACH_SPACING_SECONDS: f64 = 0.2;

/// The knot spacing of the base's reach move, frames.
fn reach_spacing(problem: &Problem) -> f64 {
    (REACH_SPACING_SECONDS * problem.fps).max(1.0)
}

/// The fit's solver and memory.
struct Fit {
    solver: Solver,
    dim: usize,
    answer: RobotPose,
    params: Vec<f64>,
    values: Vec<f64>,
    eval: Vec<f64>,
    scratch: FitScratch,
    foot_goals: Vec<Goal>,
    /// The legs' finish: world frames of one pose and a trial pose.
    frames: Vec<Frame>,
    trial: RobotPose,
    /// The unknowns the current level fits (`None`: all).
    only: Option<Vec<bool>>,
    /// The finish's base lift per frame, as solved and eased (`eased`
    /// also holds the reach move's spline, six values per frame).
    lift: Vec<f64>,
    eased: Vec<f64>,
    /// Per frame and foot, the share of the way the finish pulls a held
    /// foot the leg could not bring to its anchors ([`reach_share`]).
    pull: Vec<[f64; 2]>,
    /// Per joint, the bounds of a solve after the velocity pass.
    bounds: Vec<(f64, f64)>,
}

impl Fit {
    fn new(model: &RobotModel, options: &RetargetOptions, n: usize) -> Fit {
        let dim = 6 + model.joints().len();
        Fit {
            solver: Solver::new(model, options.ik),
            dim,
            answer: RobotPose {
                base: Frame::IDENTITY,
                q: model.neutral(),
            },
            params: Vec::with_capacity(n),
            values: Vec::with_capacity(n * dim),
            eval: vec![0.0; n * dim],
            scratch: FitScratch::new(),
            foot_goals: Vec::new(),
            frames: Vec::new(),
            trial: RobotPose {
                base: Frame::IDENTITY,
                q: model.neutral(),
            },
            only: None,
            lift: Vec::with_capacity(n),
            eased: Vec::with_capacity(n),
            pull: Vec::with_capacity(n),
            bounds: Vec::with_capacity(model.joints().len()),
        }
    }

    /// Fits `self.values` at `self.params` with knot `spacing` over frames
    /// `0..n` (Eq. 2) and evaluates the spline at every frame into
    /// `self.eval`.
    fn fit_values(&mut self, n: usize, spacing: f64) -> Result<(), Error> {
        let spacing = KnotSpacing::new(spacing).map_err(spline_error)?;
        let knots = Knots::new(Domain::frames(n), spacing).map_err(spline_error)?;
        let spline = UniformSpline::fit_with(
            knots,
            self.dim,
            &self.params,
            &self.values,
            &mut self.scratch,
        )
        .map_err(spline_error)?;
        spline.eval_frames_into(0..n, &mut self.eval);
        Ok(())
    }

    /// The displacement `A(f) ⊖ M(f)` of the answer into `row`.
    fn displacement(answer: &RobotPose, m: &RobotPose, row: &mut [f64]) {
        let dt = answer.base.translation - m.base.translation;
        let dr = quatmap::log(answer.base.rotation * m.base.rotation.conjugate());
        row[..3].copy_from_slice(&dt.to_array());
        row[3..6].copy_from_slice(&dr.to_array());
        for (x, (a, b)) in row[6..].iter_mut().zip(answer.q.iter().zip(&m.q)) {
            *x = a - b;
        }
    }

    /// One level (step 4): answers at every `step`-th frame, their
    /// displacements fitted with knot `spacing` and composed onto `motion`.
    fn level(
        &mut self,
        model: &RobotModel,
        problem: &Problem,
        motion: &mut [RobotPose],
        spacing: f64,
        step: usize,
    ) -> Result<(), Error> {
        let (n, dim) = (motion.len(), self.dim);
        self.params.clear();
        self.values.clear();
        let mut frames: Vec<usize> = (0..n).step_by(step).collect();
        if frames.last() != Some(&(n - 1)) {
            frames.push(n - 1);
        }
        for &f in &frames {
            self.answer.base = motion[f].base;
            self.answer.q.clone_from(&motion[f].q);
            match &self.only {
                Some(free) => self.solver.solve_some(
                    model,
                    &mut self.answer,
                    &motion[f],
                    &problem.goals[f],
                    free,
                ),
                None => self
                    .solver
                    .solve(model, &mut self.answer, &motion[f], &problem.goals[f]),
            };
            self.params.push(f as f64);
            let k = self.values.len();
            self.values.resize(k + dim, 0.0);
            // (`solve_some` keeps the other unknowns at `motion[f]`'s, so
            // their displacements are zero.)
            Self::displacement(&self.answer, &motion[f], &mut self.values[k..]);
        }
        self.fit_values(n, spacing)?;
        for (f, pose) in motion.iter_mut().enumerate() {
            let d = &self.eval[f * dim..(f + 1) * dim];
            pose.base.translation += DVec3::new(d[0], d[1], d[2]);
            pose.base.rotation =
                (quatmap::exp(DVec3::new(d[3], d[4], d[5])) * pose.base.rotation).normalize();
            for (q, x) in pose.q.iter_mut().zip(&d[6..]) {
                *q += x;
            }
            model.clamp(&mut pose.q);
        }
        Ok(())
    }

    /// Solves the leg ending in foot `link` (its unknowns `free`) of
    /// `pose` for the foot's floors and its held points kept where
    /// `self.frames` has them, or pulled the share `toward` of the way to
    /// their anchors ([`lift_goals`], not raised above the floor).
    fn lift_leg(
        &mut self,
        model: &RobotModel,
        goals: &[Goal],
        link: usize,
        (hold, toward): (f64, f64),
        free: &[bool],
        pose: &mut RobotPose,
    ) {
        self.solve_feet(model, goals, &[(link, (hold, toward))], false, pose, free);
        pose.q.clone_from(&self.trial.q);
    }

    /// Solves `pose`'s unknowns `free` into `self.trial` for the floors
    /// and held points of the feet `feet` (`(link, (hold, toward))` each,
    /// [`lift_goals`] with `above`) among `goals`.
    fn solve_feet(
        &mut self,
        model: &RobotModel,
        goals: &[Goal],
        feet: &[(usize, (f64, f64))],
        above: bool,
        pose: &RobotPose,
        free: &[bool],
    ) {
        self.foot_goals.clear();
        for &(link, hold) in feet {
            lift_goals(goals, link, hold, &self.frames, above, &mut self.foot_goals);
        }
        self.trial.base = pose.base;
        self.trial.q.clone_from(&pose.q);
        self.solver
            .solve_some(model, &mut self.trial, pose, &self.foot_goals, free);
    }

    /// Solves the base and both legs of `pose` (unknowns `free`) into
    /// `self.trial` for both feet's floors and held points, the points
    /// kept where `self.frames` has them but not under the floor, each
    /// foot's pulled the share `pull[k]` of the way to its anchors
    /// ([`lift_goals`]), at frame `f` of `problem`.
    fn solve_base_and_legs(
        &mut self,
        model: &RobotModel,
        map: &RobotMap,
        (problem, f): (&Problem, usize),
        pull: [f64; 2],
        pose: &RobotPose,
        free: &[bool],
    ) {
        let feet = [0, 1].map(|k| (map.legs[k].lower, (problem.hold[f][k], pull[k])));
        self.solve_feet(model, &problem.goals[f], &feet, true, pose, free);
    }

    /// The legs' finish (step 5 of the module docs; the solver's joint
    /// prior set to [`RetargetOptions::finish_joint_prior`]).
    fn finish(
        &mut self,
        model: &RobotModel,
        map: &RobotMap,
        problem: &Problem,
        motion: &mut [RobotPose],
        spacing: f64,
    ) -> Result<(), Error> {
        let (n, dim) = (motion.len(), self.dim);
        let free = leg_unknowns(model, map);
        // Forward kinematics of the feet and their ancestors only: the
        // ground checks read the feet alone.
        let feet = foot_links(model, map);
        self.params.clear();
        self.values.clear();
        self.values.resize(n * dim, 0.0);
        for (f, (m, goals)) in motion.iter().zip(&problem.goals).enumerate() {
            // The holds and the ground only: a swing foot keeps the fit's
            // smooth path (the human ankle's own noise is not brought back).
            // And the contact's turn of the foot (the human foot's pitch at
            // the anchor's heading) at a share of its weight: a foot held at
            // one point is otherwise free to roll about it, and the held
            // point slides as the leg takes up the roll.
            self.foot_goals.clear();
            self.foot_goals.extend(
                goals
                    .iter()
                    .filter(|g| map.legs.iter().any(|l| l.lower == g.link))
                    .filter_map(|g| {
                        if g.floor.is_some() || g.hold {
                            Some(*g)
                        } else if g.position.is_none() {
                            let mut g = *g;
                            g.rotation = g.rotation.map(|(r, w)| (r, FINISH_TURN_SHARE * w));
                            Some(g)
                        } else {
                            None
                        }
                    }),
            );
            self.answer.base = m.base;
            self.answer.q.clone_from(&m.q);
            self.solver
                .solve_some(model, &mut self.answer, m, &self.foot_goals, &free);
            // Where the answer puts a sole point under the ground, the
            // foot's turn gave way to the floor only part of the way (the
            // human foot's pitch at toe-off or heel strike rolls the
            // robot's sole into the ground): solved again without the turn,
            // the holds and the floor alone place the foot.
            model.forward_some_into(&self.answer.base, &self.answer.q, &feet, &mut self.frames);
            if self.foot_goals.iter().any(|g| under_floor(&self.frames, g)) {
                for g in &mut self.foot_goals {
                    if g.position.is_none() && g.floor.is_none() {
                        g.rotation = None;
                    }
                }
                self.answer.base = m.base;
                self.answer.q.clone_from(&m.q);
                self.solver
                    .solve_some(model, &mut self.answer, m, &self.foot_goals, &free);
            }
            self.params.push(f as f64);
            Self::displacement(&self.answer, m, &mut self.values[f * dim..(f + 1) * dim]);
            self.values[f * dim..f * dim + 6].fill(0.0);
        }
        self.fit_values(n, spacing)?;
        // The fitted correction, and where a foot is held the exact one,
        // blended by how far it is held (the holds ease in and out).
        let leg_of: Vec<Option<usize>> = (0..model.joints().len())
            .map(|j| {
                (0..2).find(|&k| free[6 + j] && model.joints_to(map.legs[k].lower).contains(&j))
            })
            .collect();
        // The fitted correction, the exact one blended in by how far each
        // foot is held; then the base moved where a held foot's leg cannot
        // reach its anchors ([`Fit::reach`]); then where a point of a foot
        // is still under the ground, that leg is lifted onto it by the
        // least change (the floor, and the held points kept where they are
        // at the hold's weight), and where the leg alone cannot, the base
        // and both legs are.
        // Taking the exact correction there instead (the holds' pull at
        // full strength where their ease had let go) put a step into the
        // leg at every toe-off: jitter of 0.55x per-frame IK's on a walk.
        let free_base = base_and_leg_unknowns(model, map);
        let leg_free = each_leg_unknowns(model, map);
        self.lift.clear();
        self.lift.resize(n, 0.0);
        for (f, pose) in motion.iter_mut().enumerate() {
            let rows = (
                &self.eval[f * dim + 6..(f + 1) * dim],
                &self.values[f * dim + 6..(f + 1) * dim],
            );
            blend(&mut pose.q, rows, &leg_of, |k| problem.hold[f][k]);
            model.clamp(&mut pose.q);
        }
        self.reach(model, map, problem, motion, (&feet, &leg_free, &free_base))?;
        for (f, pose) in motion.iter_mut().enumerate() {
            model.forward_some_into(&pose.base, &pose.q, &feet, &mut self.frames);
            let goals = &problem.goals[f];
            for (k, free) in leg_free.iter().enumerate() {
                let link = map.legs[k].lower;
                if !foot_under_floor(goals, link, &self.frames) {
                    continue;
                }
                self.lift_leg(model, goals, link, (problem.hold[f][k], 0.0), free, pose);
                model.forward_some_into(&pose.base, &pose.q, &feet, &mut self.frames);
            }
            // A sole the legs alone cannot lift onto the floor (the held
            // points pin it, the ankle at its limit: a kneeling shank, a
            // toe-off): how far the base would rise, solved with both legs
            // for both feet's floors and held points (kept where they are,
            // but not under the floor).
            if !goals.iter().any(|g| under_floor(&self.frames, g)) {
                continue;
            }
            self.solve_base_and_legs(model, map, (problem, f), [0.0; 2], pose, &free_base);
            self.lift[f] = (self.trial.base.translation.z - pose.base.translation.z).max(0.0);
        }
        // The base raised by those lifts, eased over the holds' ease as the
        // human fit's ground finish eases its own (`max_g L(g)·(1 −
        // smoothstep(|f − g|/(k + 1)))`), and each leg solved again for its
        // floor and held points at the raised base: applied frame by frame
        // as solved, the base jumped up to 1.8 cm in one frame
        // (`cmu_max_131_01`'s kneel).
        spacetime::eased_envelope(&self.lift, problem.ease, &mut self.eased);
        for (f, pose) in motion.iter_mut().enumerate() {
            let up = self.eased[f];
            if up <= 0.0 {
                continue;
            }
            let goals = &problem.goals[f];
            model.forward_some_into(&pose.base, &pose.q, &feet, &mut self.frames);
            pose.base.translation.z += up;
            for (k, free) in leg_free.iter().enumerate() {
                // The held points where they were before the raise (kept
                // above the floor too, C20's held foot went 1.06–1.13 cm
                // off its anchor).
                let link = map.legs[k].lower;
                self.lift_leg(model, goals, link, (problem.hold[f][k], 0.0), free, pose);
            }
        }
        Ok(())
    }

    /// Where the velocity pass ([`apply_limits`]) cut a joint at a frame
    /// (`cut`) and a point of a foot is under the ground there (a knee that flexed faster than its limit, cut to
    /// it, left the foot low: 0.85 cm under on `cmu_max_131_01` at 60 fps,
    /// 1.12 at 50), that leg is lifted onto the floor again by the least
    /// change, its held points kept where they are, each joint kept
    /// inside its position limits and within its velocity limit of the
    /// frames before (already lifted) and after: so no limit is broken
    /// again.
    fn velocity_dips(
        &mut self,
        model: &RobotModel,
        map: &RobotMap,
        problem: &Problem,
        motion: &mut [RobotPose],
        cut: &[bool],
    ) {
        let n = motion.len();
        let feet = foot_links(model, map);
        let leg_free = each_leg_unknowns(model, map);
        for f in (0..n).filter(|&f| cut.get(f) == Some(&true)) {
            model.forward_some_into(&motion[f].base, &motion[f].q, &feet, &mut self.frames);
            let goals = &problem.goals[f];
            for (k, free) in leg_free.iter().enumerate() {
                let link = map.legs[k].lower;
                if !foot_under_floor(goals, link, &self.frames) {
                    continue;
                }
                self.bounds.clear();
                for (j, joint) in model.joints().iter().enumerate() {
                    let m = joint.velocity / problem.fps * (1.0 - 1e-12);
                    let (mut lo, mut hi) = (joint.lower, joint.upper);
                    for g in [f.checked_sub(1), (f + 1 < n).then_some(f + 1)]
                        .into_iter()
                        .flatten()
                    {
                        let x = motion[g].q[j];
                        (lo, hi) = (lo.max(x - m), hi.min(x + m));
                    }
                    // (The frame's own value is inside the box: the velocity
                    // pass put it there.)
                    let x = motion[f].q[j];
                    self.bounds.push((lo.min(x), hi.max(x)));
                }
                self.solver.set_bounds(&self.bounds);
                self.lift_leg(
                    model,
                    goals,
                    link,
                    (problem.hold[f][k], 0.0),
                    free,
                    &mut motion[f],
                );
                self.solver.set_bounds(&[]);
                model.forward_some_into(&motion[f].base, &motion[f].q, &feet, &mut self.frames);
            }
        }
    }

    /// Where a fully held foot is still off its anchors for a while (the
    /// leg cannot reach them at the base the levels gave: its ankle at a
    /// limit under a kneeling shank), the base is moved as a solve of the
    /// base and both legs for the anchors would move it, that move (its
    /// translation and the log of its rotation) fitted by a uniform cubic
    /// B-spline [`REACH_SPACING_SECONDS`] apart over the whole clip, zero
    /// from a knot spacing beyond the frames that need it, and each leg
    /// solved again for its anchors at the moved base (step 5 of the
    /// module docs).
    fn reach(
        &mut self,
        model: &RobotModel,
        map: &RobotMap,
        problem: &Problem,
        motion: &mut [RobotPose],
        (feet, leg_free, free_base): (&[bool], &[Vec<bool>; 2], &[bool]),
    ) -> Result<(), Error> {
        const D: usize = 6;
        let Some(reach_seconds) = problem.reach_seconds else {
            return Ok(());
        };
        let n = motion.len();
        self.pull.clear();
        for (f, pose) in motion.iter().enumerate() {
            model.forward_some_into(&pose.base, &pose.q, feet, &mut self.frames);
            let share = |k: usize| {
                let held = problem.hold[f][k] >= 1.0;
                let off = held_off(&problem.goals[f], map.legs[k].lower, &self.frames);
                if held { reach_share(off) } else { 0.0 }
            };
            self.pull.push([share(0), share(1)]);
        }
        let min_run = ((reach_seconds * problem.fps).ceil() as usize).max(1);
        drop_short_runs(&mut self.pull, min_run);
        let pulled = |p: &[f64; 2]| *p != [0.0; 2];
        if !self.pull.iter().any(pulled) {
            return Ok(());
        }
        // The move's samples: the solved move where a foot is pulled, zero
        // farther than a knot spacing from every such frame (none between,
        // so the move eases in and out past the frames that need it).
        let spacing = reach_spacing(problem);
        let gap = spacing.ceil() as usize;
        let mut near = vec![false; n];
        for (f, p) in self.pull.iter().enumerate() {
            if pulled(p) {
                near[f.saturating_sub(gap)..(f + gap + 1).min(n)].fill(true);
            }
        }
        self.params.clear();
        self.values.clear();
        for (f, pose) in motion.iter().enumerate() {
            if !pulled(&self.pull[f]) {
                if !near[f] {
                    self.params.push(f as f64);
                    self.values.extend([0.0; D]);
                }
                continue;
            }
            model.forward_some_into(&pose.base, &pose.q, feet, &mut self.frames);
            let pull = self.pull[f];
            self.solve_base_and_legs(model, map, (problem, f), pull, pose, free_base);
            let dt = self.trial.base.translation - pose.base.translation;
            let dr = quatmap::log(self.trial.base.rotation * pose.base.rotation.conjugate());
            self.params.push(f as f64);
            self.values.extend(dt.to_array());
            self.values.extend(dr.to_array());
        }
        let knots = Knots::new(
            Domain::frames(n),
            KnotSpacing::new(spacing).map_err(spline_error)?,
        )
        .map_err(spline_error)?;
        let spline =
            UniformSpline::fit_with(knots, D, &self.params, &self.values, &mut self.scratch)
                .map_err(spline_error)?;
        self.eased.clear();
        self.eased.resize(n * D, 0.0);
        spline.eval_frames_into(0..n, &mut self.eased);
        for (f, pose) in motion.iter_mut().enumerate() {
            let d = &self.eased[f * D..(f + 1) * D];
            if d.iter().all(|x| x.abs() < 1e-12) {
                continue;
            }
            // The held points pulled from where they are before the move.
            model.forward_some_into(&pose.base, &pose.q, feet, &mut self.frames);
            pose.base.translation += DVec3::new(d[0], d[1], d[2]);
            pose.base.rotation =
                (quatmap::exp(DVec3::new(d[3], d[4], d[5])) * pose.base.rotation).normalize();
            for (k, free) in leg_free.iter().enumerate() {
                let hold = (problem.hold[f][k], self.pull[f][k]);
                self.lift_leg(
                    model,
                    &problem.goals[f],
                    map.legs[k].lower,
                    hold,
                    free,
                    pose,
                );
            }
        }
        Ok(())
    }
}

/// How far the points of foot `link` held at full weight are from their
/// anchors at the world frames `frames`, metres (the farthest; 0 when
/// none is).
fn held_off(goals: &[Goal], link: usize, frames: &[Frame]) -> f64 {
    goals
        .iter()
        .filter(|g| g.link == link && g.hold)
        .filter_map(|g| g.position.map(|(p, w)| (g.offset, p, w)))
        .filter(|&(_, _, w)| w >= HOLD_WEIGHT)
        .map(|(u, p, _)| frames[link].apply(u).distance(p))
        .fold(0.0, f64::max)
}

/// Clears the runs of frames with a nonzero pull shorter than `min_run`.
fn drop_short_runs(pull: &mut [[f64; 2]], min_run: usize) {
    let mut f = 0;
    while f < pull.len() {
        let start = f;
        while f < pull.len() && pull[f] != [0.0; 2] {
            f += 1;
        }
        if f - start < min_run {
            pull[start..f].fill([0.0; 2]);
        }
        f += 1;
    }
}

/// The goals that lift foot `link` onto the floor by the least change,
/// appended to `out`: its floors, and its held points kept where
/// `frames` has them, or moved the share `toward` of the way to their
/// anchors (times each point's own share of the full hold weight, so a
/// point whose hold eases in or out is pulled less), at weight `HOLD`
/// times the foot's hold `hold`; with `above`, not under the floor
/// either.
fn lift_goals(
    goals: &[Goal],
    link: usize,
    (hold, toward): (f64, f64),
    frames: &[Frame],
    above: bool,
    out: &mut Vec<Goal>,
) {
    let mine = || goals.iter().filter(|g| g.link == link);
    let floor = mine()
        .filter_map(|g| g.floor.map(|(z, _)| z))
        .fold(f64::NEG_INFINITY, f64::max);
    for g in mine() {
        if g.floor.is_some() {
            out.push(*g);
        } else if let (true, Some((goal, w)), true) = (g.hold, g.position, hold > 0.0) {
            let mut here = frames[g.link].apply(g.offset);
            // A point whose hold eases in or out is pulled by its share.
            here += toward * (w / HOLD_WEIGHT).min(1.0) * (goal - here);
            if above {
                here.z = here.z.max(floor);
            }
            out.push(Goal::on(g.link, g.offset).at(here, w::HOLD * hold));
        }
    }
}

/// Whether a goal of foot `link` has a floor its point is under
/// ([`under_floor`]) at the world frames `frames`.
fn foot_under_floor(goals: &[Goal], link: usize, frames: &[Frame]) -> bool {
    goals
        .iter()
        .any(|g| g.link == link && under_floor(frames, g))
}

/// Whether goal `g` has a floor and its point is under it, by more than
/// [`BELOW_TOLERANCE`], at the world frames `frames`.
fn under_floor(frames: &[Frame], g: &Goal) -> bool {
    g.floor
        .is_some_and(|(z, _)| frames[g.link].apply(g.offset).z < z - BELOW_TOLERANCE)
}

/// Adds the legs' finish correction to joint positions `q`: per joint
/// `j` the fitted correction `smooth[j]`, moved towards the exact one
/// `exact[j]` by `weight(k)` for the leg `k` the joint belongs to
/// (`leg_of`; the other joints take the fitted one, zero since only leg
/// joints are solved).
fn blend(
    q: &mut [f64],
    (smooth, exact): (&[f64], &[f64]),
    leg_of: &[Option<usize>],
    weight: impl Fn(usize) -> f64,
) {
    for (j, q) in q.iter_mut().enumerate() {
        let lambda = leg_of[j].map_or(0.0, &weight);
        *q += smooth[j] + lambda * (exact[j] - smooth[j]);
    }
}

/// Retargets `clip` onto the robot (see the module docs).
///
/// # Errors
/// Bad options ([`Error::OutOfRange`]), a clip without legs or arms the
/// humanoid map finds ([`Error::Map`]), or a failing contact detection or
/// resampling ([`Error::Human`]).
pub fn retarget(
    clip: &Clip,
    model: &RobotModel,
    map: &RobotMap,
    options: &RetargetOptions,
) -> Result<(RobotMotion, RetargetReport), Error> {
    options.validate()?;
    let clip = resampled(clip, options.fps)?;
    let problem = problem(&clip, model, map, options)?;
    let n = problem.goals.len();
    let mut motion: Vec<RobotPose> = problem
        .base0
        .iter()
        .map(|b| RobotPose {
            base: *b,
            q: ready_pose(model, map),
        })
        .collect();
    let mut fit = Fit::new(model, options, n);
    let mut levels = Vec::new();
    let mut spacing = (options.coarsest_seconds * problem.fps).max(1.0);
    for level in 0..options.levels {
        if level == 1 {
            fit.solver.set_max_iterations(options.later_iterations);
        }
        // Coarse levels sample every `step`-th frame: two samples per knot
        // interval (eight per control point) are plenty for a spline that
        // coarse.
        let step = ((spacing / 2.0).floor() as usize).max(1);
        // Knots finer than `legs_only_seconds` apart fit the base and the
        // legs alone: the arms and the waist keep the coarser levels'
        // smoothness (at 30 fps the finest level brought back the per-frame
        // answers' wrist jitter), the legs' holds need the fine knots.
        fit.only = (spacing / problem.fps < options.legs_only_seconds)
            .then(|| base_and_leg_unknowns(model, map));
        fit.level(model, &problem, &mut motion, spacing, step)?;
        levels.push((spacing, held_error(model, &problem, &motion)));
        if spacing <= 1.0 {
            break;
        }
        spacing = (spacing / 2.0).max(1.0);
    }
    // The finish's knots are a time (two frames at 30 fps): at 120 fps two
    // frames brought back the human ankle's frame-to-frame noise, whose
    // speed the velocity pass then cut, lagging a swing foot into the
    // ground.
    let finish_spacing = (options.finish_seconds * problem.fps).max(1.0);
    fit.solver.set_joint_prior(options.finish_joint_prior);
    fit.finish(model, map, &problem, &mut motion, finish_spacing)?;
    levels.push((finish_spacing, held_error(model, &problem, &motion)));
    let mut cut = Vec::new();
    let velocity_limited = apply_limits(model, &mut motion, problem.fps, Some(&mut cut));
    if velocity_limited > 0 {
        fit.velocity_dips(model, map, &problem, &mut motion, &cut);
    }
    let report = RetargetReport {
        leg_scale: problem.leg_scale,
        arm_scale: problem.arm_scale,
        frames: n,
        contacts: problem.contacts,
        origin: problem.origin.to_array(),
        ground: options.ground,
        levels,
        velocity_limited,
    };
    Ok((into_motion(model, problem.fps, motion), report))
}

/// Where the robot's world lies in `clip`'s (as
/// [`RetargetReport::placement_in_clip`], for a trajectory made from
/// `clip` with `options`, fitted or per frame).
///
/// # Errors
/// As [`retarget`].
pub fn placement_in_clip(
    clip: &Clip,
    model: &RobotModel,
    map: &RobotMap,
    options: &RetargetOptions,
) -> Result<crate::output::Placement, Error> {
    options.validate()?;
    let clip = resampled(clip, options.fps)?;
    let problem = problem(&clip, model, map, options)?;
    Ok(RetargetReport {
        leg_scale: problem.leg_scale,
        arm_scale: problem.arm_scale,
        frames: problem.goals.len(),
        contacts: problem.contacts,
        origin: problem.origin.to_array(),
        ground: options.ground,
        levels: Vec::new(),
        velocity_limited: 0,
    }
    .placement_in_clip())
}

/// The per-frame baseline: the same goals solved frame after frame, each
/// from (and nearest) the previous answer, without the fit; the same
/// limits pass.
///
/// # Errors
/// As [`retarget`].
pub fn per_frame(
    clip: &Clip,
    model: &RobotModel,
    map: &RobotMap,
    options: &RetargetOptions,
) -> Result<RobotMotion, Error> {
    options.validate()?;
    let clip = resampled(clip, options.fps)?;
    let problem = problem(&clip, model, map, options)?;
    let mut solver = Solver::new(model, options.ik);
    let mut poses: Vec<RobotPose> = Vec::with_capacity(problem.goals.len());
    let mut pose = RobotPose {
        base: problem.base0.first().copied().unwrap_or(Frame::IDENTITY),
        q: ready_pose(model, map),
    };
    for goals in &problem.goals {
        let reference = pose.clone();
        solver.solve(model, &mut pose, &reference, goals);
        poses.push(pose.clone());
    }
    apply_limits(model, &mut poses, problem.fps, None);
    Ok(into_motion(model, problem.fps, poses))
}

fn spline_error(e: bspline_ml::Error) -> Error {
    Error::Map(format!("displacement fit: {e}"))
}
