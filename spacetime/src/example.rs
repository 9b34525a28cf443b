//! The built-in example: a humanoid figure with CMU-like proportions and a
//! procedurally generated straight walk, for the README demo, benchmarks
//! and tests on machines without the shared clips.

use std::f64::consts::TAU;

use glam::{DMat3, DQuat, DVec3};
use quatmap::Pose;

use crate::{Channel, Clip, Error, Joint, Motion, Skeleton};

/// Options of [`example_walk_with`]. Defaults: 8 steps of 65 cm, 0.55 s
/// per step, 60 frames per second, no extra joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExampleWalkOptions {
    /// The number of steps (one step is half a gait cycle). Default 8.
    pub steps: usize,
    /// Frames per second. Default 60.
    pub fps: f64,
    /// Step length in centimetres. Default 65.
    pub step_length: f64,
    /// Duration of one step in seconds. Default 0.55.
    pub step_time: f64,
    /// Joints added to the 21 of the figure, for tests and benchmarks on
    /// big rigs: five three-segment fingers per hand, a tail of 20
    /// segments, then a head-top joint and eight-segment hair strands, in that
    /// order until the count is reached (see [`example_walk_with`]). At
    /// most [`ExampleWalkOptions::MAX_EXTRA_JOINTS`]. Default 0.
    pub extra_joints: usize,
}

impl Default for ExampleWalkOptions {
    fn default() -> Self {
        Self {
            steps: 8,
            fps: 60.0,
            step_length: 65.0,
            step_time: 0.55,
            extra_joints: 0,
        }
    }
}

impl ExampleWalkOptions {
    /// The largest [`ExampleWalkOptions::steps`].
    pub const MAX_STEPS: usize = 10_000;

    /// The largest [`ExampleWalkOptions::extra_joints`].
    pub const MAX_EXTRA_JOINTS: usize = 10_000;

    /// Sets [`ExampleWalkOptions::steps`].
    #[must_use]
    pub fn steps(mut self, v: usize) -> Self {
        self.steps = v;
        self
    }

    /// Sets [`ExampleWalkOptions::fps`].
    #[must_use]
    pub fn fps(mut self, v: f64) -> Self {
        self.fps = v;
        self
    }

    /// Sets [`ExampleWalkOptions::step_length`].
    #[must_use]
    pub fn step_length(mut self, v: f64) -> Self {
        self.step_length = v;
        self
    }

    /// Sets [`ExampleWalkOptions::step_time`].
    #[must_use]
    pub fn step_time(mut self, v: f64) -> Self {
        self.step_time = v;
        self
    }

    /// Sets [`ExampleWalkOptions::extra_joints`].
    #[must_use]
    pub fn extra_joints(mut self, v: usize) -> Self {
        self.extra_joints = v;
        self
    }
}

/// The example figure in its rest T-pose (see [`example_walk_with`]).
///
/// # Panics
/// Never: the built-in joint table is valid (tested).
#[must_use]
pub fn example_skeleton() -> Skeleton {
    Skeleton::new(example_joints()).expect("the built-in example joint table is a valid skeleton")
}

/// The default example walk: [`example_walk_with`] with
/// [`ExampleWalkOptions::default`] (8 steps, 265 frames at 60 fps, 5.2 m).
///
/// # Panics
/// Never: the default options are valid (tested).
#[must_use]
pub fn example_walk() -> Clip {
    example_walk_with(&ExampleWalkOptions::default())
        .expect("the default example walk options are valid")
}

/// The example walk with `options`: a figure and a straight walk
/// generated in closed form.
///
/// # The figure
///
/// Lengths in **centimetres**, Y up, facing +Z (the figure's left is +X),
/// 21 joints named in the CMU MotionBuilder convention (`Hips`,
/// `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `LeftToeBase`, `Spine`, `Spine1`,
/// `Neck`, `Head`, `LeftShoulder` (clavicle), `LeftArm`, `LeftForeArm`,
/// `LeftHand`, and the `Right…` mirror), End Sites at the head, hands and
/// toes. The rest pose is a T-pose standing on y = 0 with the hips at 99 cm;
/// the figure is 173 cm tall, thigh and shin 43 cm, ankle 7 cm above the
/// sole.
///
/// # The walk
///
/// A steady gait (default 8 steps of 65 cm, 0.55 s each: 5.2 m in 4.4 s,
/// 265 frames at 60 fps) along +Z, generated in closed form:
///
/// * **Feet** follow footprints: heel strike with the toes 10° up rolling
///   about the heel, foot flat, heel rise rolling 35° about the ball of the
///   foot (the toes stay flat), then a swing on a smooth arc 10 cm high. The
///   stance foot's contact point is fixed, so it does not slide, and the
///   sole is at y = 0 while flat. Each phase eases in and out (quintic
///   smoothstep), so every trajectory is C¹.
/// * **Pelvis** moves forward at constant speed with lateral sway (±2 cm
///   toward the stance foot), rotation (±5° about Y with the swinging leg),
///   obliquity (±3°, the swing side drops) and a 4° forward tilt. Its
///   height is a smooth minimum of 96 cm and the greatest height at which
///   both legs still reach their ankle targets, which gives the vertical
///   bob (lowest at double support).
/// * **Legs** are solved analytically from hip, ankle target and foot
///   orientation (two-bone IK with the knee pointing forward), which yields
///   hip flexion/extension and knee flexion in swing.
/// * **Torso** counter-rotates (the chest turns opposite to the pelvis),
///   the head stays facing forward, **arms** hang 10° from the body and
///   swing ±15° opposite to the legs with the elbows bent 10°–30°.
///
/// # Extra joints
///
/// With [`ExampleWalkOptions::extra_joints`] > 0 the figure grows
/// secondary chains that move but carry no weight: first five fingers of
/// three segments on each hand (`LeftHandThumb1` … `LeftHandPinky3`, the
/// MotionBuilder names; the hands lose their End Sites to them), then a
/// tail of 20 segments behind the hips (`Tail1` …), then a `HeadTop`
/// joint where the head's End Site was and hair strands of eight
/// segments hanging from the back of the head (`Hair01_1` …),
/// until the count is reached (the last chain may be cut short). Every
/// chain ends in an End Site, curls or sways a few degrees on a sine
/// with its own phase, and stays above the floor and below the top of
/// the head, so the height, the humanoid map and the foot contacts are
/// those of the plain figure. The joints are in depth-first order (a
/// hand's fingers follow the hand), so joint indices past the hips' first
/// children differ from the plain figure's: look joints up by name.
///
/// Deterministic: the same options give the same clip, bit for bit.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) when `steps` is 0 or above
/// [`ExampleWalkOptions::MAX_STEPS`] (10 000), or `fps`,
/// `step_length` or `step_time` is not a positive finite number, or the
/// step is too long for the legs (more than 100 cm) or too quick (under
/// 0.2 s), or `extra_joints` is above
/// [`ExampleWalkOptions::MAX_EXTRA_JOINTS`].
pub fn example_walk_with(options: &ExampleWalkOptions) -> Result<Clip, Error> {
    let o = options;
    let positive = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(Error::out_of_range(
                format!("example walk: {name}"),
                v,
                "a positive number",
            ))
        }
    };
    positive("fps", o.fps)?;
    positive("step_length", o.step_length)?;
    positive("step_time", o.step_time)?;
    if o.steps == 0 || o.steps > ExampleWalkOptions::MAX_STEPS {
        return Err(Error::out_of_range(
            "example walk: steps",
            o.steps as f64,
            format!("a count in 1..={}", ExampleWalkOptions::MAX_STEPS),
        ));
    }
    if o.step_length > 100.0 {
        return Err(Error::out_of_range(
            "example walk: step_length (cm)",
            o.step_length,
            "at most 100 (the figure's stride)",
        ));
    }
    if o.step_time < 0.2 {
        return Err(Error::out_of_range(
            "example walk: step_time (s)",
            o.step_time,
            "at least 0.2",
        ));
    }
    if o.extra_joints > ExampleWalkOptions::MAX_EXTRA_JOINTS {
        return Err(Error::out_of_range(
            "example walk: extra_joints",
            o.extra_joints as f64,
            format!("at most {}", ExampleWalkOptions::MAX_EXTRA_JOINTS),
        ));
    }
    let skeleton = example_skeleton();
    let gait = Gait::new(o);
    if o.extra_joints == 0 {
        let motion = gait.motion(&skeleton)?;
        return Ok(Clip { skeleton, motion });
    }
    let extras = extra_chains(o.extra_joints);
    let mut joints = example_joints();
    for e in &extras {
        joints[e.parent].end_site = None;
        joints.push(Joint {
            name: e.name.clone(),
            parent: Some(e.parent),
            offset: e.offset,
            channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
            end_site: None,
        });
    }
    let n = joints.len();
    // Chain tips get End Sites.
    let mut has_child = vec![false; n];
    for j in &joints[1..] {
        if let Some(p) = j.parent {
            has_child[p] = true;
        }
    }
    for (e, k) in extras.iter().zip(ix::COUNT..) {
        if !has_child[k] {
            joints[k].end_site = Some(e.tip);
        }
    }
    let order = depth_first_order(&joints);
    let mut new_index = vec![0; n];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new;
    }
    let joints: Vec<Joint> = order
        .iter()
        .map(|&old| {
            let mut j = joints[old].clone();
            j.parent = j.parent.map(|p| new_index[p]);
            j
        })
        .collect();
    let skeleton = Skeleton::new(joints)?;
    let poses = (0..gait.frames)
        .map(|f| {
            let t = f as f64 / gait.fps;
            let base = gait.pose(t);
            let rotations = order
                .iter()
                .map(|&old| match old.checked_sub(ix::COUNT) {
                    None => base.rotations[old],
                    Some(e) => extras[e].rotation(t, gait.cycle),
                })
                .collect();
            Pose::new(base.root_position, rotations)
        })
        .collect();
    let motion = Motion::new(&skeleton, 1.0 / gait.fps, poses, Vec::new())?;
    Ok(Clip { skeleton, motion })
}

// ---------------------------------------------------------------------
// Extra joints.

/// One joint of a secondary chain.
struct Extra {
    name: String,
    /// Index in the joint list being built (base joints first).
    parent: usize,
    offset: DVec3,
    /// Its End Site, when it ends up a leaf.
    tip: DVec3,
    /// The local axis it swings about.
    axis: DVec3,
    /// Swing amplitude, radians.
    amplitude: f64,
    /// Phase of the swing, radians.
    phase: f64,
}

impl Extra {
    fn rotation(&self, t: f64, cycle: f64) -> DQuat {
        DQuat::from_axis_angle(
            self.axis,
            self.amplitude * (TAU * t / cycle + self.phase).sin(),
        )
    }
}

/// One secondary chain: `segments` joints below `parent`, the first at
/// `first` from it, each further one at `step` from the previous.
struct ChainSpec<'a> {
    names: &'a dyn Fn(usize) -> String,
    parent: usize,
    first: DVec3,
    step: DVec3,
    segments: usize,
    axis: DVec3,
    amplitude: f64,
    phase: f64,
}

/// Appends `c` to `out`, stopping at `n` joints; false when full.
fn push_chain(out: &mut Vec<Extra>, n: usize, c: &ChainSpec<'_>) -> bool {
    let mut parent = c.parent;
    for s in 0..c.segments {
        if out.len() == n {
            return false;
        }
        out.push(Extra {
            name: (c.names)(s + 1),
            parent,
            offset: if s == 0 { c.first } else { c.step },
            tip: c.step,
            axis: c.axis,
            amplitude: c.amplitude,
            phase: c.phase + 0.4 * s as f64,
        });
        parent = ix::COUNT + out.len() - 1;
    }
    out.len() < n
}

/// The first `n` joints of the secondary chains (fingers, tail, hair),
/// parents before children; parent indices count the 21 base joints
/// first.
fn extra_chains(n: usize) -> Vec<Extra> {
    let mut out: Vec<Extra> = Vec::with_capacity(n);
    // Fingers: the hands point along ±X (the T-pose), palms down.
    for (side, s, hand) in [("Left", 1.0, ix::L_HAND), ("Right", -1.0, ix::R_HAND)] {
        for (k, finger) in ["Thumb", "Index", "Middle", "Ring", "Pinky"]
            .into_iter()
            .enumerate()
        {
            let (first, step) = if k == 0 {
                (
                    DVec3::new(s * 3.0, -1.0, 3.0),
                    DVec3::new(s * 1.5, 0.0, 2.0),
                )
            } else {
                let z = 3.0 - 1.5 * k as f64;
                (DVec3::new(s * 9.0, 0.0, z), DVec3::new(s * 3.0, 0.0, 0.0))
            };
            let names = |i: usize| format!("{side}Hand{finger}{i}");
            let spec = ChainSpec {
                names: &names,
                parent: hand,
                first,
                step,
                segments: 3,
                axis: DVec3::Z,
                amplitude: deg(12.0),
                phase: k as f64,
            };
            if !push_chain(&mut out, n, &spec) {
                return out;
            }
        }
    }
    // A tail behind the hips, level with them.
    let names = |i: usize| format!("Tail{i}");
    let tail = ChainSpec {
        names: &names,
        parent: ix::HIPS,
        first: DVec3::new(0.0, -4.0, -10.0),
        step: DVec3::new(0.0, 0.2, -4.0),
        segments: 20,
        axis: DVec3::Y,
        amplitude: deg(6.0),
        phase: 0.0,
    };
    if !push_chain(&mut out, n, &tail) {
        return out;
    }
    // The head's End Site becomes a joint, so the hair does not lower the
    // top of the head.
    out.push(Extra {
        name: "HeadTop".into(),
        parent: ix::HEAD,
        offset: DVec3::new(0.0, 20.0, 0.0),
        tip: DVec3::new(0.0, 2.0, 0.0),
        axis: DVec3::X,
        amplitude: 0.0,
        phase: 0.0,
    });
    if out.len() == n {
        return out;
    }
    // Hair strands from the back of the head, hanging down behind it.
    for k in 1.. {
        let a = 0.35 * f64::from(k);
        let names = |i: usize| format!("Hair{k:02}_{i}");
        let strand = ChainSpec {
            names: &names,
            parent: ix::HEAD,
            first: DVec3::new(6.0 * a.sin(), 14.0, -8.0 + 2.0 * a.cos()),
            step: DVec3::new(0.0, -2.5, -0.5),
            segments: 8,
            axis: DVec3::X,
            amplitude: deg(4.0),
            phase: a,
        };
        if !push_chain(&mut out, n, &strand) {
            break;
        }
    }
    out
}

/// The joints' indices in depth-first order (children in index order).
fn depth_first_order(joints: &[Joint]) -> Vec<usize> {
    let mut children = vec![Vec::new(); joints.len()];
    for (i, j) in joints.iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }
    let mut order = Vec::with_capacity(joints.len());
    let mut stack = vec![0];
    while let Some(i) = stack.pop() {
        order.push(i);
        stack.extend(children[i].iter().rev());
    }
    order
}

// ---------------------------------------------------------------------
// The figure.

const THIGH: f64 = 43.0;
const SHIN: f64 = 43.0;
/// The hip joint in the pelvis frame (left; the right one mirrors X).
const HIP_OFFSET: DVec3 = DVec3::new(9.0, -6.0, 0.0);
/// The ball of the foot (toe joint) in the foot frame.
const TOE_OFFSET: DVec3 = DVec3::new(0.0, -5.0, 12.0);
/// The heel's contact point in the foot frame (not a joint).
const HEEL_POINT: DVec3 = DVec3::new(0.0, -7.0, -5.0);
const ANKLE_HEIGHT: f64 = 7.0;

/// Joint indices.
mod ix {
    pub(super) const HIPS: usize = 0;
    pub(super) const L_UPLEG: usize = 1;
    pub(super) const R_UPLEG: usize = 5;
    pub(super) const SPINE: usize = 9;
    pub(super) const SPINE1: usize = 10;
    pub(super) const NECK: usize = 11;
    pub(super) const HEAD: usize = 12;
    pub(super) const L_ARM: usize = 14;
    pub(super) const L_FOREARM: usize = 15;
    pub(super) const L_HAND: usize = 16;
    pub(super) const R_ARM: usize = 18;
    pub(super) const R_FOREARM: usize = 19;
    pub(super) const R_HAND: usize = 20;
    pub(super) const COUNT: usize = 21;
}

fn example_joints() -> Vec<Joint> {
    let rot = || vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
    let j = |name: &str, parent: usize, offset: [f64; 3], end: Option<[f64; 3]>| Joint {
        name: name.into(),
        parent: Some(parent),
        offset: DVec3::from(offset),
        channels: rot(),
        end_site: end.map(DVec3::from),
    };
    let mut joints = vec![Joint {
        name: "Hips".into(),
        parent: None,
        offset: DVec3::ZERO,
        channels: vec![
            Channel::Xposition,
            Channel::Yposition,
            Channel::Zposition,
            Channel::Zrotation,
            Channel::Xrotation,
            Channel::Yrotation,
        ],
        end_site: None,
    }];
    for (side, s) in [("Left", 1.0), ("Right", -1.0)] {
        let base = joints.len();
        joints.push(j(
            &format!("{side}UpLeg"),
            0,
            [s * HIP_OFFSET.x, HIP_OFFSET.y, 0.0],
            None,
        ));
        joints.push(j(&format!("{side}Leg"), base, [0.0, -THIGH, 0.0], None));
        joints.push(j(&format!("{side}Foot"), base + 1, [0.0, -SHIN, 0.0], None));
        joints.push(j(
            &format!("{side}ToeBase"),
            base + 2,
            TOE_OFFSET.to_array(),
            Some([0.0, -2.0, 6.0]),
        ));
    }
    joints.push(j("Spine", 0, [0.0, 9.0, 0.0], None));
    joints.push(j("Spine1", ix::SPINE, [0.0, 15.0, 0.0], None));
    joints.push(j("Neck", ix::SPINE1, [0.0, 19.0, 0.0], None));
    joints.push(j("Head", ix::NECK, [0.0, 9.0, 0.0], Some([0.0, 22.0, 0.0])));
    for (side, s) in [("Left", 1.0), ("Right", -1.0)] {
        let base = joints.len();
        joints.push(j(
            &format!("{side}Shoulder"),
            ix::SPINE1,
            [s * 2.0, 17.0, 0.0],
            None,
        ));
        joints.push(j(&format!("{side}Arm"), base, [s * 16.0, 0.0, 0.0], None));
        joints.push(j(
            &format!("{side}ForeArm"),
            base + 1,
            [s * 28.0, 0.0, 0.0],
            None,
        ));
        joints.push(j(
            &format!("{side}Hand"),
            base + 2,
            [s * 26.0, 0.0, 0.0],
            Some([s * 17.0, 0.0, 0.0]),
        ));
    }
    debug_assert_eq!(joints.len(), ix::COUNT);
    joints
}

// ---------------------------------------------------------------------
// The gait.

/// Fraction of the gait cycle a foot is on the ground.
const DUTY: f64 = 0.6;
/// Stance phases (fractions of the stance): heel strike ends, heel rise
/// starts.
const HEEL_STRIKE_END: f64 = 0.1;
const HEEL_RISE_START: f64 = 0.55;
const HEEL_STRIKE_PITCH: f64 = 10.0 * std::f64::consts::PI / 180.0;
const TOE_OFF_PITCH: f64 = 35.0 * std::f64::consts::PI / 180.0;
const SWING_LIFT: f64 = 10.0;
const FOOT_HALF_WIDTH: f64 = 9.5;
const TOE_OUT: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Legs reach at most this fraction of thigh + shin (knee never locks).
const REACH: f64 = 0.995;
const PELVIS_NOMINAL: f64 = 96.0;
/// Softness of the smooth minimum of pelvis heights, cm.
const SOFTNESS: f64 = 1.5;

fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// Quintic smoothstep on [0, 1]: zero first and second derivatives at
/// both ends.
fn ease(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (u * (u * 6.0 - 15.0) + 10.0)
}

/// The smooth minimum `−k·ln Σ exp(−x/k)`, never above the true minimum.
fn smooth_min(values: &[f64], k: f64) -> f64 {
    let m = values.iter().copied().fold(f64::INFINITY, f64::min);
    let s: f64 = values.iter().map(|v| (-(v - m) / k).exp()).sum();
    m - k * s.ln()
}

#[derive(Clone, Copy)]
struct FootState {
    /// Ankle position, world, cm.
    ankle: DVec3,
    /// Foot orientation, local to world.
    rotation: DQuat,
    /// Toe joint rotation about its X axis, radians.
    toe_angle: f64,
}

struct Gait {
    cycle: f64,
    speed: f64,
    /// The ankle's lead over the pelvis at heel strike, cm.
    lead: f64,
    frames: usize,
    fps: f64,
}

impl Gait {
    fn new(o: &ExampleWalkOptions) -> Self {
        let cycle = 2.0 * o.step_time;
        let speed = o.step_length / o.step_time;
        let frames = ((o.steps as f64 * o.step_time * o.fps).round() as usize).max(1) + 1;
        let mut g = Self {
            cycle,
            speed,
            lead: 0.0,
            frames,
            fps: o.fps,
        };
        g.lead = g.best_lead();
        g
    }

    /// The heel-strike lead that lets the pelvis stay highest: the largest
    /// minimum over one cycle of the reachable pelvis height.
    fn best_lead(&mut self) -> f64 {
        let travel = self.speed * self.cycle * DUTY;
        let mut best = (f64::NEG_INFINITY, 0.5 * travel);
        for i in 0..=40 {
            self.lead = travel * (0.2 + 0.4 * i as f64 / 40.0);
            let worst = (0..100)
                .map(|k| {
                    let t = self.cycle * k as f64 / 100.0;
                    let (caps, _) = self.pelvis_caps(t);
                    caps[0].min(caps[1])
                })
                .fold(f64::INFINITY, f64::min);
            if worst > best.0 {
                best = (worst, self.lead);
            }
        }
        best.1
    }

    /// Left-foot gait phase in [0, 1) and the cycle count at time `t`.
    fn phase(&self, t: f64, right: bool) -> (f64, f64) {
        let tau = t / self.cycle - if right { 0.5 } else { 0.0 };
        let k = tau.floor();
        (tau - k, k)
    }

    fn yaw(right: bool) -> DQuat {
        DQuat::from_rotation_y(if right { -TOE_OUT } else { TOE_OUT })
    }

    /// The flat-foot ankle position of footprint `k` of a foot.
    fn footprint(&self, k: f64, right: bool) -> DVec3 {
        let t_strike = (k + if right { 0.5 } else { 0.0 }) * self.cycle;
        DVec3::new(
            if right {
                -FOOT_HALF_WIDTH
            } else {
                FOOT_HALF_WIDTH
            },
            ANKLE_HEIGHT,
            self.speed * t_strike + self.lead,
        )
    }

    fn heel_strike_state(&self, k: f64, right: bool, pitch_up: f64) -> FootState {
        let yaw = Self::yaw(right);
        let a = self.footprint(k, right);
        let heel = a + yaw * HEEL_POINT;
        let rotation = yaw * DQuat::from_rotation_x(-pitch_up);
        FootState {
            ankle: heel - rotation * HEEL_POINT,
            rotation,
            toe_angle: 0.0,
        }
    }

    fn heel_rise_state(&self, k: f64, right: bool, pitch_down: f64) -> FootState {
        let yaw = Self::yaw(right);
        let a = self.footprint(k, right);
        let toe = a + yaw * TOE_OFFSET;
        let rotation = yaw * DQuat::from_rotation_x(pitch_down);
        FootState {
            ankle: toe - rotation * TOE_OFFSET,
            rotation,
            toe_angle: -pitch_down,
        }
    }

    fn foot(&self, t: f64, right: bool) -> FootState {
        let (phi, k) = self.phase(t, right);
        if phi < DUTY {
            let s = phi / DUTY;
            if s < HEEL_STRIKE_END {
                let p = HEEL_STRIKE_PITCH * (1.0 - ease(s / HEEL_STRIKE_END));
                self.heel_strike_state(k, right, p)
            } else if s < HEEL_RISE_START {
                FootState {
                    ankle: self.footprint(k, right),
                    rotation: Self::yaw(right),
                    toe_angle: 0.0,
                }
            } else {
                let b = TOE_OFF_PITCH * ease((s - HEEL_RISE_START) / (1.0 - HEEL_RISE_START));
                self.heel_rise_state(k, right, b)
            }
        } else {
            let u = (phi - DUTY) / (1.0 - DUTY);
            let e = ease(u);
            let from = self.heel_rise_state(k, right, TOE_OFF_PITCH);
            let to = self.heel_strike_state(k + 1.0, right, HEEL_STRIKE_PITCH);
            let lift = SWING_LIFT * 64.0 * (u * (1.0 - u)).powi(3);
            let pitch = TOE_OFF_PITCH + (-HEEL_STRIKE_PITCH - TOE_OFF_PITCH) * e;
            FootState {
                ankle: from.ankle.lerp(to.ankle, e) + DVec3::Y * lift,
                rotation: Self::yaw(right) * DQuat::from_rotation_x(pitch),
                toe_angle: -TOE_OFF_PITCH * (1.0 - ease(u / 0.5)),
            }
        }
    }

    /// Pelvis horizontal position and orientation at `t`.
    fn pelvis_xz_rotation(&self, t: f64) -> (DVec3, DQuat) {
        let (phi, _) = self.phase(t, false);
        let sway = 2.0 * (TAU * (phi - 0.3)).cos();
        let yaw = -deg(5.0) * (TAU * phi).cos();
        let roll = deg(3.0) * (TAU * (phi - 0.3)).cos();
        let rotation = DQuat::from_rotation_y(yaw)
            * DQuat::from_rotation_z(roll)
            * DQuat::from_rotation_x(deg(4.0));
        (DVec3::new(sway, 0.0, self.speed * t), rotation)
    }

    /// The highest pelvis height each leg allows at `t` (left, right), and
    /// the pelvis position without height and rotation.
    fn pelvis_caps(&self, t: f64) -> ([f64; 2], (DVec3, DQuat)) {
        let (p, r) = self.pelvis_xz_rotation(t);
        let reach = REACH * (THIGH + SHIN);
        let caps = [false, true].map(|right| {
            let hip = r * mirrored(HIP_OFFSET, right);
            let a = self.foot(t, right).ankle;
            let dh = (p + hip - a).with_y(0.0).length();
            let dv = (reach * reach - dh * dh).max(0.0).sqrt();
            a.y + dv - hip.y
        });
        (caps, (p, r))
    }

    fn pose(&self, t: f64) -> Pose {
        let (caps, (p, r)) = self.pelvis_caps(t);
        let y = smooth_min(&[PELVIS_NOMINAL, caps[0], caps[1]], SOFTNESS);
        let pelvis = p.with_y(y);
        let mut q = vec![DQuat::IDENTITY; ix::COUNT];
        q[ix::HIPS] = r;
        let forward = r * DVec3::Z;
        for right in [false, true] {
            let hip = pelvis + r * mirrored(HIP_OFFSET, right);
            let f = self.foot(t, right);
            let (thigh, shin) = two_bone(hip, f.ankle, forward);
            let base = if right { ix::R_UPLEG } else { ix::L_UPLEG };
            q[base] = (r.inverse() * thigh).normalize();
            q[base + 1] = (thigh.inverse() * shin).normalize();
            q[base + 2] = (shin.inverse() * f.rotation).normalize();
            q[base + 3] = DQuat::from_rotation_x(f.toe_angle);
        }
        let (phi, _) = self.phase(t, false);
        let yaw = -deg(5.0) * (TAU * phi).cos();
        let roll = deg(3.0) * (TAU * (phi - 0.3)).cos();
        q[ix::SPINE] = DQuat::from_rotation_y(-0.8 * yaw)
            * DQuat::from_rotation_z(-0.5 * roll)
            * DQuat::from_rotation_x(deg(-2.0));
        q[ix::SPINE1] = DQuat::from_rotation_y(-0.8 * yaw) * DQuat::from_rotation_z(-0.5 * roll);
        q[ix::NECK] = DQuat::from_rotation_y(0.3 * yaw) * DQuat::from_rotation_x(deg(-1.0));
        q[ix::HEAD] = DQuat::from_rotation_y(0.3 * yaw);
        let swing = deg(15.0) * (TAU * phi).cos();
        for (arm, forearm, a, s) in [
            (ix::L_ARM, ix::L_FOREARM, -swing, 1.0),
            (ix::R_ARM, ix::R_FOREARM, swing, -1.0),
        ] {
            q[arm] = DQuat::from_rotation_x(-a) * DQuat::from_rotation_z(-s * deg(80.0));
            let elbow = deg(20.0) + deg(10.0) * (a / deg(15.0));
            q[forearm] = DQuat::from_rotation_y(-s * elbow);
        }
        Pose::new(pelvis, q)
    }

    fn motion(&self, skeleton: &Skeleton) -> Result<Motion, Error> {
        let poses = (0..self.frames)
            .map(|f| self.pose(f as f64 / self.fps))
            .collect();
        Motion::new(skeleton, 1.0 / self.fps, poses, Vec::new())
    }
}

fn mirrored(v: DVec3, right: bool) -> DVec3 {
    if right { DVec3::new(-v.x, v.y, v.z) } else { v }
}

/// Two-bone IK: world rotations of the thigh and shin frames so the knee
/// points along `forward` and the ankle lands on `ankle` (as near as the
/// leg reaches). Bone axes are local −Y, the knee hinge local X.
fn two_bone(hip: DVec3, ankle: DVec3, forward: DVec3) -> (DQuat, DQuat) {
    let to = ankle - hip;
    let d = to
        .length()
        .clamp((THIGH - SHIN).abs() + 1e-6, REACH * (THIGH + SHIN));
    let u = to.normalize_or(DVec3::NEG_Y);
    let w = (forward - forward.dot(u) * u).normalize_or(DVec3::Z);
    let cos_a = ((THIGH * THIGH + d * d - SHIN * SHIN) / (2.0 * THIGH * d)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).sqrt();
    let knee = hip + THIGH * (cos_a * u + sin_a * w);
    let ankle = hip + d * u;
    let frame = |y: DVec3, w: DVec3, x: Option<DVec3>| {
        let x = x.unwrap_or_else(|| y.cross(w - w.dot(y) * y).normalize_or(DVec3::X));
        let z = x.cross(y);
        (DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize(), x)
    };
    let (thigh, hinge) = frame((hip - knee) / THIGH, w, None);
    let (shin, _) = frame((knee - ankle).normalize_or(DVec3::Y), w, Some(hinge));
    (thigh, shin)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        ContactOptions, HumanoidMap, LimbId, detect_contacts, end_site_world, forward_kinematics,
        measure_height,
    };

    #[test]
    fn figure_is_a_complete_humanoid_of_plausible_height() {
        let clip = example_walk();
        let s = &clip.skeleton;
        let map = HumanoidMap::detect(s);
        assert!(map.missing().is_empty(), "{:?}", map.missing());
        let h = measure_height(s, Some(&clip.motion));
        assert_eq!(h.source, crate::HeightSource::RestPose);
        assert!((h.value - 173.0).abs() < 1e-9, "height {}", h.value);
        assert_eq!(clip.motion.len(), 265);
    }

    #[test]
    fn legs_reach_their_targets_and_feet_touch_the_ground() {
        let clip = example_walk();
        let (s, m) = (&clip.skeleton, &clip.motion);
        let gait = Gait::new(&ExampleWalkOptions::default());
        let mut lowest = f64::INFINITY;
        for f in 0..m.len() {
            let w = forward_kinematics(s, m.pose(f), &[]);
            for (right, ankle, toe) in [(false, 3, 4), (true, 7, 8)] {
                let target = gait.foot(f as f64 / 60.0, right).ankle;
                let got = w[ankle].position_world;
                assert!(
                    got.distance(target) < 1e-6,
                    "frame {f}: ankle {got} vs target {target}"
                );
                let tip = end_site_world(s, &w, toe).unwrap();
                lowest = lowest.min(tip.y);
            }
        }
        assert!(lowest.abs() < 1e-6, "lowest toe tip {lowest}");
        let dist = m.pose(m.len() - 1).root_position.z - m.pose(0).root_position.z;
        assert!((dist - 520.0).abs() < 1.0, "walked {dist} cm");
    }

    #[test]
    fn feet_alternate_and_do_not_slide() {
        let clip = example_walk();
        let (s, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(s);
        let c = detect_contacts(s, m, &map, &ContactOptions::default()).unwrap();
        assert!(c.alternation_faults().is_empty(), "{c:?}");
        assert!(c.left.foot.len() >= 4 && c.right.foot.len() >= 4, "{c:?}");
        let h = c.height;
        let world: Vec<_> = (0..m.len())
            .map(|f| forward_kinematics(s, m.pose(f), &[]))
            .collect();
        for id in [LimbId::LeftLeg, LimbId::RightLeg] {
            let leg = map.limb(id).unwrap();
            let toe = leg.end().unwrap();
            let fc = c.foot(if id.is_left() {
                crate::Foot::Left
            } else {
                crate::Foot::Right
            });
            for r in &fc.foot {
                // The toe joint (ball of the foot) is the point that stays
                // put through heel strike, flat foot and heel rise.
                let p0 = world[r.start][toe].position_world;
                let slide = r
                    .clone()
                    .map(|f| (world[f][toe].position_world - p0).with_y(0.0).length())
                    .fold(0.0, f64::max);
                assert!(
                    slide < 0.01 * h,
                    "{} contact {r:?}: the toe slides {slide} cm (> 1 % of {h})",
                    id.name()
                );
            }
        }
    }

    #[test]
    fn motion_is_smooth() {
        let clip = example_walk();
        let (s, m) = (&clip.skeleton, &clip.motion);
        let dt = m.frame_time();
        let pos: Vec<Vec<DVec3>> = (0..m.len())
            .map(|f| {
                forward_kinematics(s, m.pose(f), &[])
                    .iter()
                    .map(|w| w.position_world)
                    .collect()
            })
            .collect();
        let mut max_acc: f64 = 0.0;
        let mut max_turn: f64 = 0.0;
        for f in 1..m.len() - 1 {
            for ((next, here), prev) in pos[f + 1].iter().zip(&pos[f]).zip(&pos[f - 1]) {
                let a = (*next - 2.0 * *here + *prev) / (dt * dt);
                max_acc = max_acc.max(a.length());
            }
            for j in 0..s.len() {
                let turn = m.pose(f).rotations[j].angle_between(m.pose(f + 1).rotations[j]) / dt;
                max_turn = max_turn.max(turn);
            }
        }
        eprintln!(
            "max acceleration {max_acc:.0} cm/s², max joint turn {:.0}°/s",
            max_turn.to_degrees()
        );
        // A swinging foot accelerates at up to a few g; knees in swing turn
        // at up to about 450°/s in people.
        assert!(max_acc < 8000.0, "max acceleration {max_acc} cm/s²");
        assert!(max_turn < deg(700.0), "max joint turn {max_turn} rad/s");
    }

    #[test]
    fn options_are_validated_and_deterministic() {
        assert!(example_walk_with(&ExampleWalkOptions::default().steps(0)).is_err());
        assert!(example_walk_with(&ExampleWalkOptions::default().fps(f64::NAN)).is_err());
        assert!(example_walk_with(&ExampleWalkOptions::default().step_length(150.0)).is_err());
        let a = example_walk_with(&ExampleWalkOptions::default().steps(3).fps(30.0)).unwrap();
        let b = example_walk_with(&ExampleWalkOptions::default().steps(3).fps(30.0)).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.motion.len(), 51);
        assert_eq!(
            example_walk(),
            example_walk_with(&ExampleWalkOptions::default()).unwrap()
        );
    }

    #[test]
    fn extra_joints_grow_the_rig_without_changing_the_walk() {
        let plain = example_walk();
        let o = ExampleWalkOptions::default();
        for extra in [1, 15, 30, 31, 50, 51, 52, 60, 279] {
            let clip = example_walk_with(&o.extra_joints(extra)).unwrap();
            let s = &clip.skeleton;
            assert_eq!(s.len(), ix::COUNT + extra);
            // Depth first: every joint's subtree follows it contiguously,
            // so the BVH writer keeps the order.
            for i in 1..s.len() {
                let p = s.parent(i).unwrap();
                assert!(
                    (p + 1..i).all(|k| s.is_ancestor_or_self(p, k)),
                    "{extra}: joint {i} is not depth-first"
                );
            }
            // Every leaf ends in an End Site.
            for i in 0..s.len() {
                if s.children(i).is_empty() {
                    assert!(s.joint(i).end_site.is_some(), "{}", s.joint(i).name);
                }
            }
            // The figure's own joints move exactly as in the plain walk.
            for (k, j) in plain.skeleton.joints().iter().enumerate() {
                let i = s.find(&j.name).unwrap();
                assert_eq!(s.joint(i).offset, j.offset, "{}", j.name);
                for f in [0, 100, plain.motion.len() - 1] {
                    assert_eq!(
                        clip.motion.pose(f).rotations[i],
                        plain.motion.pose(f).rotations[k]
                    );
                }
            }
            let h = measure_height(s, Some(&clip.motion));
            assert!(
                (h.value - 173.0).abs() < 1e-9,
                "{extra}: height {}",
                h.value
            );
            let map = HumanoidMap::detect(s);
            assert!(map.missing().is_empty(), "{extra}: {:?}", map.missing());
            for id in LimbId::ALL {
                let l = map.limb(id).unwrap();
                let name = |i: usize| s.joint(i).name.clone();
                let want = HumanoidMap::detect(&plain.skeleton);
                let w = want.limb(id).unwrap();
                let pname = |i: usize| plain.skeleton.joint(i).name.clone();
                assert_eq!(
                    [name(l.upper()), name(l.middle()), name(l.lower())],
                    [pname(w.upper()), pname(w.middle()), pname(w.lower())]
                );
            }
            let c = detect_contacts(s, &clip.motion, &map, &ContactOptions::default()).unwrap();
            let want = detect_contacts(
                &plain.skeleton,
                &plain.motion,
                &HumanoidMap::detect(&plain.skeleton),
                &ContactOptions::default(),
            )
            .unwrap();
            assert_eq!(c.left.foot, want.left.foot, "{extra}");
            assert_eq!(c.right.foot, want.right.foot, "{extra}");
        }
        let big = example_walk_with(&o.extra_joints(279)).unwrap();
        for name in [
            "LeftHandPinky3",
            "Tail20",
            "HeadTop",
            "Hair01_8",
            "Hair28_8",
        ] {
            assert!(big.skeleton.find(name).is_some(), "{name}");
        }
        assert!(
            example_walk_with(&o.extra_joints(ExampleWalkOptions::MAX_EXTRA_JOINTS + 1)).is_err()
        );
    }
}
