//! The hybrid IK solver of Sec. 5.2: every limb whose wrist or ankle has a
//! position goal (and optionally an orientation goal) is replaced by its
//! swivel angle and solved in closed form by [`limb_ik`] inside each
//! evaluation of the objective; the root, the spine and the other joints
//! stay numerical unknowns.
//!
//! The objective is the numerical solver's Eq. 6, evaluated with the full
//! displacement of every joint (a closed-form limb joint's displacement is
//! `log(q_ref⁻¹·q)`), so objective values of the two solvers compare
//! directly. It is minimised over the reduced unknowns by
//! Levenberg–Marquardt; the residual Jacobian is the analytic one of Eq. 6
//! times `∂x/∂y`, the chain rule through the torso's kinematics and each
//! closed-form limb's response to its shoulder and swivel (differenced on
//! the limb solve alone).

use glam::{DQuat, DVec3};
use limb_ik::{LimbBuilder, LimbGoal, LimbSolution, PreparedLimbGoal, ReferencePose, SolveOptions};
use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, DVector, DVectorView, DVectorViewMut};
use quatmap::{Pose, exp, log, right_jacobian};

use super::lm::{Normal, SizedScratch, damped_descent};
use super::objective::Objective;
use super::{ConstraintKind, IkProblem, IkSolution, IkStatus, NumericalOptions, NumericalSolver};
use crate::angle::wrap_pi;
use crate::fk::{WorldTransform, forward_kinematics_subset_into};
use crate::{Error, HumanoidMap, LimbId, Motion, Skeleton};

const NONE: usize = usize::MAX;
/// Longest upper → lower joint chain handled in closed form.
const MAX_CHAIN: usize = 8;

/// How the hybrid solver treats the joints between the pelvis and the
/// limbs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SpineMode {
    /// Every ancestor joint of a constrained limb (spine, clavicles, hip
    /// joints) is its own 3-DOF unknown.
    #[default]
    Free,
    /// The spine is one 3-DOF unknown applied to every spine joint; the
    /// other ancestors of closed-form limbs (clavicles, hip joints) keep
    /// their reference rotations. With the root this gives at most
    /// 6 + 3 + 4 = 13 unknowns (the paper's figure). Joints that a
    /// numerical constraint depends on stay free.
    Shared,
}

/// Options of [`HybridSolver`]; defaults in parentheses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridOptions {
    /// How spine joints are parametrised ([`SpineMode::Free`]).
    pub spine: SpineMode,
    /// Levenberg–Marquardt iteration limit (100).
    pub max_iterations: usize,
    /// Stop when an iteration lowers `g` by less than this fraction of
    /// `g` (1e-10).
    pub relative_tolerance: f64,
    /// Stop when the gradient's largest component is below this (1e-12).
    pub gradient_tolerance: f64,
    /// A constraint counts as met when its violation is below this
    /// fraction of the length scale (1e-5; radians for orientations).
    pub reached_tolerance: f64,
    /// Answer without iterating when the closed-form limbs meet every
    /// constraint with the reference torso, inside every joint limit
    /// (true). When false the torso
    /// is always optimised too, which lowers the objective further.
    pub skip_iterations_when_reached: bool,
    /// Per limb (in [`LimbId::ALL`] order), a hinge axis in the upper
    /// segment's frame for a reference limb that is straight (`None`: the
    /// axis of the elbow's own rotation). Its sign says which way the limb
    /// bends: by a positive turn about it, so that the bend's plane normal
    /// `(E − S) × (W − E)` points along it, as
    /// [`hinge_axes_from_motion`] measures it. Without one, a straight
    /// reference limb whose middle joint has no rotation of its own
    /// (a knee at 0°) cannot be solved in closed form.
    pub fallback_hinge_axes: [Option<DVec3>; 4],
    /// Options of the numerical solver used when no limb can be solved
    /// in closed form.
    pub numerical: NumericalOptions,
    /// When the closed-form limbs cannot meet the goals with the reference
    /// torso, hand the whole problem to the numerical solver instead of
    /// iterating over the reduced unknowns (false). On the `ik` benchmark
    /// (`cargo bench -p spacetime --bench ik`: four limbs, 31 joints) the
    /// numerical solver takes about half the hybrid's time per frame at
    /// about the same iteration count, so the fitter and the editor
    /// prefer this.
    pub iterate_numerically: bool,
    /// Start each limb at the better (on Eq. 6) of its reference swivel and
    /// the swivel that puts the elbow nearest the reference elbow (on);
    /// off, at the reference swivel alone, one limb solve instead of two
    /// plus the elbow-nearest swivel. On the real terrain walk the fits
    /// with and without it agree to 1e-3 percentage points of error per
    /// level and 0.0017 rad per joint (the test
    /// `the_fit_needs_no_elbow_candidate_on_the_terrain_walk` in
    /// `tests/tests/ik_hybrid_real.rs` prints both), so the fitter's IK
    /// ([`crate::FitOptions::default_ik`]) turns it off.
    pub elbow_candidate: bool,
    /// Stop the iterations over the reduced unknowns at the first iterate
    /// that meets every constraint (off; see
    /// [`NumericalOptions::stop_when_reached`], which governs the
    /// numerical solves).
    pub stop_when_reached: bool,
}

impl Default for HybridOptions {
    fn default() -> Self {
        Self {
            spine: SpineMode::default(),
            max_iterations: 100,
            relative_tolerance: 1e-10,
            gradient_tolerance: 1e-12,
            reached_tolerance: 1e-5,
            skip_iterations_when_reached: true,
            fallback_hinge_axes: [None; 4],
            numerical: NumericalOptions::default(),
            iterate_numerically: false,
            elbow_candidate: true,
            stop_when_reached: false,
        }
    }
}

impl HybridOptions {
    /// Sets the spine mode.
    #[must_use]
    pub fn spine(mut self, spine: SpineMode) -> Self {
        self.spine = spine;
        self
    }

    /// Sets whether problems that need the torso to move go to the
    /// numerical solver.
    #[must_use]
    pub fn iterate_numerically(mut self, on: bool) -> Self {
        self.iterate_numerically = on;
        self
    }

    /// Sets whether to stop at the first iterate that meets every
    /// constraint, here and in the numerical solves.
    #[must_use]
    pub fn stop_when_reached(mut self, on: bool) -> Self {
        self.stop_when_reached = on;
        self.numerical.stop_when_reached = on;
        self
    }

    /// Sets whether limbs also start at the swivel nearest the reference
    /// elbow ([`HybridOptions::elbow_candidate`]).
    #[must_use]
    pub fn elbow_candidate(mut self, on: bool) -> Self {
        self.elbow_candidate = on;
        self
    }

    /// Sets whether a reachable problem is answered without iterating.
    #[must_use]
    pub fn skip_iterations_when_reached(mut self, skip: bool) -> Self {
        self.skip_iterations_when_reached = skip;
        self
    }

    /// Sets the hinge axes for straight reference limbs (see
    /// [`HybridOptions::fallback_hinge_axes`]).
    #[must_use]
    pub fn fallback_hinge_axes(mut self, axes: [Option<DVec3>; 4]) -> Self {
        self.fallback_hinge_axes = axes;
        self
    }

    /// Fills the fallback hinge axes not already set from `axes`.
    #[must_use]
    pub fn or_fallback_hinge_axes(mut self, axes: [Option<DVec3>; 4]) -> Self {
        for (a, m) in self.fallback_hinge_axes.iter_mut().zip(axes) {
            if a.is_none() {
                *a = m;
            }
        }
        self
    }

    /// Fills the fallback hinge axes not already set with those that
    /// `motion` shows ([`hinge_axes_from_motion`]).
    #[must_use]
    pub fn with_hinge_axes_of(
        self,
        skeleton: &Skeleton,
        motion: &Motion,
        map: &HumanoidMap,
    ) -> Self {
        if self.fallback_hinge_axes.iter().all(Option::is_some) {
            return self;
        }
        self.or_fallback_hinge_axes(hinge_axes_from_motion(skeleton, motion, map))
    }
}

/// A limb counts as bent, for [`hinge_axes_from_motion`], when the sine of
/// the angle between its bones exceeds this (about 6°).
const BENT_SINE: f64 = 0.1;

/// Per limb of `map` (in [`LimbId::ALL`] order), the hinge axis that the
/// limb's bends in `motion` show, in the upper segment's frame: the mean
/// of the unit bend-plane normals `n = (E − S) × (W − E)` (the axis
/// [`LimbBuilder::from_reference_pose`] takes for a bent limb, here
/// turned into the upper joint's frame, `R_upper⁻¹·n/|n|`) over the frames
/// where the limb is bent (the sine of the angle between its bones above
/// 0.1), normalised. A hinge bends one way, so these normals agree; the
/// mean is `None` when no frame bends the limb or the normals disagree
/// (their mean shorter than 0.5), and for limbs the map lacks.
///
/// A knee or elbow at exactly 0° gives the limb solver no axis of its own;
/// this is the one to use there ([`HybridOptions::fallback_hinge_axes`]).
#[must_use]
pub fn hinge_axes_from_motion(
    skeleton: &Skeleton,
    motion: &Motion,
    map: &HumanoidMap,
) -> [Option<DVec3>; 4] {
    let nj = skeleton.len();
    let translated = skeleton.translated_joints();
    // Each limb's joints from its middle joint down to its lower one (the
    // upper joint is `middle`'s parent): the bend is measured in the
    // upper joint's frame, so only these joints' local transforms matter.
    let paths: [Option<Vec<usize>>; 4] = LimbId::ALL.map(|id| {
        let l = map.limb(id)?;
        let (upper, middle, lower) = (l.upper(), l.middle(), l.lower());
        if upper >= nj || middle >= nj || lower >= nj || skeleton.parent(middle) != Some(upper) {
            return None;
        }
        let mut path = vec![lower];
        let mut j = skeleton.parent(lower)?;
        while j != upper {
            path.push(j);
            j = skeleton.parent(j)?;
        }
        path.reverse();
        // The chain upper → lower runs through the middle joint.
        (path[0] == middle).then_some(path)
    });
    let mut sums = [DVec3::ZERO; 4];
    let mut counts = [0usize; 4];
    for f in 0..motion.len() {
        let (pose, tr) = (motion.pose(f), motion.frame_translations(f));
        if pose.len() != nj || tr.len() != translated.len() {
            return [None; 4];
        }
        let local = |j: usize| match translated.binary_search(&j) {
            Ok(k) => tr[k],
            Err(_) => skeleton.joint(j).offset,
        };
        for (k, path) in paths.iter().enumerate() {
            let Some(path) = path else { continue };
            // Forward kinematics in the upper joint's frame.
            let u = local(path[0]);
            let (mut p, mut r) = (u, pose.rotations[path[0]]);
            for &j in &path[1..] {
                p += r * local(j);
                r *= pose.rotations[j];
            }
            let l = p - u;
            let n = u.cross(l);
            let (ul, ll, nl) = (u.length(), l.length(), n.length());
            if nl > BENT_SINE * ul * ll && nl.is_finite() {
                sums[k] += n / nl;
                counts[k] += 1;
            }
        }
    }
    std::array::from_fn(|k| {
        let mean = sums[k] / counts[k].max(1) as f64;
        (counts[k] > 0 && mean.length() > 0.5).then(|| mean.normalize())
    })
}

/// One closed-form limb of the current solve.
#[derive(Clone, Copy, Debug)]
struct LimbPlan {
    limb: limb_ik::Limb,
    options: SolveOptions,
    upper: usize,
    middle: usize,
    lower: usize,
    /// The upper joint's parent.
    parent: usize,
    /// Joints from `upper` down to `lower`'s parent, top-down.
    chain: [usize; MAX_CHAIN],
    chain_len: usize,
    /// The position constraint (index in the problem) the limb meets.
    position: usize,
    /// The orientation constraint on the lower joint it meets, if any.
    orientation: Option<usize>,
    /// Some constraint below `lower` is left to the numerical solve.
    below: bool,
    /// Wrist (lower joint) goal position, world.
    wrist_target: DVec3,
    /// Wrist goal orientation, world.
    wrist_rotation: Option<DQuat>,
    /// The reference pose's own swivel.
    swivel0: f64,
    /// The swivel that puts the elbow nearest the reference elbow.
    swivel_toward: f64,
    /// The goal at the reference torso, prepared (`None` when invalid).
    start_goal: Option<PreparedLimbGoal>,
    /// The hinge axis in the middle joint's own frame: every solution's
    /// middle-joint displacement lies on it.
    hinge_axis_middle: DVec3,
}

/// The limb of a reference pose, its hinge limited to the reference's
/// side of straight ([`LimbBuilder::build_one_sided`]: elbows and knees
/// bend one way, so a solve never picks the mirrored bend; a straight
/// reference bends the positive way, the convention of
/// `HybridOptions::fallback_hinge_axes`).
fn build_one_sided(rp: &ReferencePose) -> Result<limb_ik::Limb, limb_ik::LimbIkError> {
    LimbBuilder::from_reference_pose(rp)?.build_one_sided()
}

/// The goal of a limb whose upper joint is at `s_world` below a parent at
/// world rotation `r_parent`: the wrist at `wrist_target`, turned to
/// `wrist_rotation` when given.
fn limb_goal(
    s_world: DVec3,
    r_parent: DQuat,
    wrist_target: DVec3,
    wrist_rotation: Option<DQuat>,
) -> LimbGoal {
    let goal = LimbGoal::new(s_world, r_parent, wrist_target);
    match wrist_rotation {
        Some(q) => goal.with_wrist_rotation_world(q),
        None => goal,
    }
}

/// Copies `src` into `dst` without reallocating.
fn copy_pose(dst: &mut Pose, src: &Pose) {
    dst.root_position = src.root_position;
    dst.rotations.clear();
    dst.rotations.extend_from_slice(&src.rotations);
}

/// The local rotations of a plan's upper, middle and lower joints for the
/// limb solution `sol`: the lower joint turned to its goal orientation
/// (if any) given the rotations of the chain (`rotations` for the chain's
/// joints other than upper and middle).
fn limb_rotations(
    plan: &LimbPlan,
    sol: &LimbSolution,
    parent_world: DQuat,
    rotations: &[DQuat],
) -> [DQuat; 3] {
    let lower = match plan.wrist_rotation {
        // The chain is the limb's own two joints: the limb solve composed
        // the same rotations in the same order (from this parent rotation,
        // renormalised only when it is off unit by more than rounding).
        Some(_) if plan.chain_len == 2 => sol.wrist_local,
        Some(q) => {
            let mut rw = parent_world;
            for &j in &plan.chain[..plan.chain_len] {
                rw *= if j == plan.upper {
                    sol.shoulder_local
                } else if j == plan.middle {
                    sol.elbow_local
                } else {
                    rotations[j]
                };
            }
            (rw.conjugate() * q).normalize()
        }
        None => rotations[plan.lower],
    };
    [sol.shoulder_local, sol.elbow_local, lower]
}

/// Evaluation state: the map from reduced unknowns to the full
/// displacement, and Eq. 6.
#[derive(Clone, Debug, Default)]
struct Model {
    obj: Objective,
    /// Joint → active slot of `obj`, or NONE (index 1 + joint; 0 the root
    /// translation).
    slot_of: Vec<usize>,
    /// Slots that are free 3-vectors of the reduced unknowns.
    free: Vec<usize>,
    /// Slots that take the shared spine vector.
    shared: Vec<usize>,
    plans: Vec<LimbPlan>,
    /// The full displacement, in `obj`'s slot layout.
    xfull: Vec<f64>,
    world: Vec<WorldTransform>,
    /// Per joint: part of a closed-form limb chain.
    in_chain: Vec<bool>,
    /// Per joint: needed by a constraint that is not solved in closed form.
    needed: Vec<bool>,
    /// Per constraint: consumed by a closed-form limb.
    consumed: Vec<bool>,
    /// Every constraint is consumed by a limb and every limit is on a
    /// limb's upper, middle or lower joint (or on a joint no constraint
    /// moves, which Eq. 6 leaves out): at the reference torso, Eq. 6
    /// and the violations follow from the limb solutions alone.
    limbs_only: bool,
    /// Per plan, at [`Model::start`]'s answer: the position constraint's
    /// point and, for an orientation constraint, `log(target⁻¹·R)` of the
    /// lower joint's world rotation `R` (its violation is the length).
    limb_ends: Vec<(DVec3, Option<DVec3>)>,
    /// The limbs the problem's structure allows (see [`Model::scan_limbs`]).
    candidates: Vec<LimbCandidate>,
    /// The map `candidates` were found with.
    scanned_map: Option<HumanoidMap>,
    /// `world` holds the reference pose's forward kinematics (set by
    /// [`Model::prepare`], cleared when [`Model::displace`] moves the
    /// torso).
    world_is_reference: bool,
    /// The plans (a bit per candidate) and spine mode that `limbs_only`,
    /// `in_chain`, `needed`, `free` and `shared` were found for.
    layout: Option<(u64, SpineMode)>,
}

/// One of [`Model::start`]'s swivel candidates for a limb: its part of
/// Eq. 6, swivel, joint rotations and displacements, and the position
/// constraint's point.
struct StartCandidate {
    cost: f64,
    swivel: f64,
    rots: [DQuat; 3],
    disp: [DVec3; 3],
    point: DVec3,
    /// The lower joint's world rotation as the limb solve composed it.
    lower_world: DQuat,
}

/// A limb a problem's structure lets the closed form solve (the numbers
/// of [`LimbPlan`] come per problem).
#[derive(Clone, Copy, Debug)]
struct LimbCandidate {
    /// Index in [`LimbId::ALL`].
    li: usize,
    upper: usize,
    middle: usize,
    lower: usize,
    parent: usize,
    chain: [usize; MAX_CHAIN],
    len: usize,
    /// The position constraint on the lower joint.
    pi: usize,
    /// The orientation constraint on the lower joint.
    ori: Option<usize>,
    below: bool,
}

impl Model {
    fn n(&self) -> usize {
        3 * self.free.len() + if self.shared.is_empty() { 0 } else { 3 } + self.plans.len()
    }

    fn shared_offset(&self) -> usize {
        3 * self.free.len()
    }

    fn swivel_offset(&self) -> usize {
        self.shared_offset() + if self.shared.is_empty() { 0 } else { 3 }
    }

    /// Residual vector length: regularisation rows then constraint rows.
    fn m(&self) -> usize {
        self.obj.n() + self.obj.rows()
    }

    /// Writes the pose for reduced unknowns `y`, evaluates Eq. 6 and fills
    /// `res` (when given). Returns `g` (∞ when a limb solve fails).
    fn eval(&mut self, problem: &IkProblem<'_>, y: &[f64], res: Option<&mut [f64]>) -> f64 {
        if !self.displace(problem, y) {
            return f64::INFINITY;
        }
        let g = self.obj.evaluate_posed(problem, &self.xfull, false);
        if let Some(res) = res {
            let n = self.obj.n();
            for ((r, a), x) in res[..n].iter_mut().zip(&self.obj.reg).zip(&self.xfull) {
                *r = a * x;
            }
            res[n..].copy_from_slice(&self.obj.r);
        }
        g
    }

    /// Writes the full displacement `self.xfull` (and the pose) for reduced
    /// unknowns `y`, solving the limbs in closed form. False when a limb
    /// solve fails.
    fn displace(&mut self, problem: &IkProblem<'_>, y: &[f64]) -> bool {
        self.world_is_reference = false;
        let r = problem.reference;
        copy_pose(&mut self.obj.pose, r);
        self.xfull.iter_mut().for_each(|v| *v = 0.0);
        let slots = &self.obj.slots;
        let pose = &mut self.obj.pose;
        let set = |pose: &mut Pose, xfull: &mut [f64], s: usize, v: DVec3| {
            let d = slots[s];
            if d == 0 {
                pose.root_position = r.root_position + v;
            } else if v != DVec3::ZERO {
                pose.rotations[d - 1] = (r.rotations[d - 1] * exp(v)).normalize();
            }
            xfull[3 * s..3 * s + 3].copy_from_slice(&v.to_array());
        };
        for (i, &s) in self.free.iter().enumerate() {
            let v = DVec3::new(y[3 * i], y[3 * i + 1], y[3 * i + 2]);
            set(pose, &mut self.xfull, s, v);
        }
        if !self.shared.is_empty() {
            let o = 3 * self.free.len();
            let v = DVec3::new(y[o], y[o + 1], y[o + 2]);
            for &s in &self.shared {
                set(pose, &mut self.xfull, s, v);
            }
        }
        if !self.plans.is_empty() {
            forward_kinematics_subset_into(
                problem.skeleton,
                &self.obj.pose,
                problem.translations,
                self.obj.fk_joints(),
                &mut self.world,
            );
            let so = self.swivel_offset();
            for k in 0..self.plans.len() {
                let plan = &self.plans[k];
                let goal = limb_goal(
                    self.world[plan.upper].position_world,
                    self.world[plan.parent].rotation_world,
                    plan.wrist_target,
                    plan.wrist_rotation,
                );
                let Ok(sol) = plan.limb.solve(&goal, y[so + k], &plan.options) else {
                    return false;
                };
                let rots = limb_rotations(
                    plan,
                    &sol,
                    self.world[plan.parent].rotation_world,
                    &self.obj.pose.rotations,
                );
                self.write_limb(problem, k, &rots);
            }
        }
        true
    }

    /// Writes limb `k`'s joint rotations into the pose and their
    /// displacements into `self.xfull`.
    fn write_limb(&mut self, problem: &IkProblem<'_>, k: usize, rots: &[DQuat; 3]) {
        let plan = &self.plans[k];
        let r = problem.reference;
        let joints = [plan.upper, plan.middle, plan.lower];
        let disp = std::array::from_fn(|i| {
            if self.slot_of[1 + joints[i]] == NONE || rots[i] == r.rotations[joints[i]] {
                DVec3::ZERO
            } else {
                log(r.rotations[joints[i]].conjugate() * rots[i])
            }
        });
        self.write_limb_displaced(k, rots, &disp);
    }

    /// [`Model::write_limb`] with the displacements `log(q_ref⁻¹·q)` of
    /// the joints that have slots already computed (by
    /// [`Model::limb_cost`]).
    fn write_limb_displaced(&mut self, k: usize, rots: &[DQuat; 3], disp: &[DVec3; 3]) {
        let plan = &self.plans[k];
        for ((j, &q), v) in [plan.upper, plan.middle, plan.lower]
            .into_iter()
            .zip(rots)
            .zip(disp)
        {
            self.obj.pose.rotations[j] = q;
            let s = self.slot_of[1 + j];
            if s != NONE {
                self.xfull[3 * s..3 * s + 3].copy_from_slice(&v.to_array());
            }
        }
    }

    /// The displacements `log(q_ref⁻¹·q)` of limb `k`'s upper, middle and
    /// lower joints solved in closed form for the upper joint at world
    /// position `s_world`, its parent at world rotation `r_parent` and
    /// swivel `theta` (`None` when the limb solve fails).
    fn limb_displacements(
        &self,
        problem: &IkProblem<'_>,
        k: usize,
        s_world: DVec3,
        r_parent: DQuat,
        theta: f64,
    ) -> Option<[DVec3; 3]> {
        let plan = &self.plans[k];
        let goal = limb_goal(s_world, r_parent, plan.wrist_target, plan.wrist_rotation);
        let sol = plan.limb.solve(&goal, theta, &plan.options).ok()?;
        let r = problem.reference;
        // The chain's other joints keep their reference rotations.
        let rots = limb_rotations(plan, &sol, r_parent, &r.rotations);
        let joints = [plan.upper, plan.middle, plan.lower];
        Some(std::array::from_fn(|i| {
            log(r.rotations[joints[i]].conjugate() * rots[i])
        }))
    }

    /// The part of Eq. 6 that limb `k` changes at a fixed torso: its
    /// joints' regularisation and limits and its position constraint (its
    /// orientation constraint is met exactly by any solution). Constraints
    /// below the limb are not included (see [`LimbPlan::below`]). Also
    /// returns the joints' displacements `log(q_ref⁻¹·q)` (zero for joints
    /// without a slot), for [`Model::write_limb_displaced`].
    fn limb_cost(
        &self,
        problem: &IkProblem<'_>,
        k: usize,
        rots: &[DQuat; 3],
        sol: &LimbSolution,
    ) -> (f64, [DVec3; 3], DVec3) {
        let plan = &self.plans[k];
        let r = problem.reference;
        let mut cost = 0.0;
        let mut disp = [DVec3::ZERO; 3];
        let mut vals = [(0.0, DVec3::ZERO); 2];
        for (i, (j, &q)) in [plan.upper, plan.middle, plan.lower]
            .into_iter()
            .zip(rots)
            .enumerate()
        {
            let s = self.slot_of[1 + j];
            if s == NONE {
                continue;
            }
            let a = self.obj.reg[3 * s];
            // As `Pose::ominus_into` takes it (an unchanged joint is 0). The
            // middle joint turns about its hinge: elbow(β) = R(a, β − β_ref)·
            // q_ref, so log(q_ref⁻¹·elbow(β)) is (β − β_ref)·q_ref⁻¹a, the
            // angle wrapped into [−π, π] as log takes it.
            let v = if q == r.rotations[j] {
                DVec3::ZERO
            } else if i == 1 {
                wrap_pi(sol.hinge_angle - plan.limb.reference_hinge_angle())
                    * plan.hinge_axis_middle
            } else {
                log(r.rotations[j].conjugate() * q)
            };
            disp[i] = v;
            cost += 0.5 * a * a * v.length_squared();
            for l in problem.limits.iter().filter(|l| l.joint() == j) {
                if let Some(across) = l.displacement_rows() {
                    cost += l.weight() * across.iter().map(|b| b.dot(v).powi(2)).sum::<f64>();
                    continue;
                }
                let count = l.evaluate(q, &mut vals);
                for &(c, _) in &vals[..count] {
                    if c < 0.0 {
                        cost += l.weight() * c * c;
                    }
                }
            }
        }
        let c = &problem.constraints[plan.position];
        let mut p = sol.wrist_position_world;
        if let ConstraintKind::Position {
            point,
            target_world,
        } = c.kind()
        {
            p += plan
                .wrist_rotation
                .map_or(DVec3::ZERO, |q| q * point.offset_local);
            cost += c.weight() * ((p - *target_world) / problem.length_scale).length_squared();
        }
        (cost, disp, p)
    }

    /// Starts every limb at the reference torso (where limbs are
    /// independent) at the better of its reference swivel and the swivel
    /// nearest the reference elbow, writing the swivels into `y` (whose
    /// torso unknowns are 0), the pose into `self.obj.pose` and returning
    /// Eq. 6 there (∞ when a limb cannot be solved). Uses the reference
    /// forward kinematics left in `self.world` by [`Model::prepare`].
    fn start(&mut self, problem: &IkProblem<'_>, y: &mut [f64]) -> f64 {
        let so = self.swivel_offset();
        // `self.obj.pose` is the reference (as `Objective::prepare` left it,
        // right before): only the limbs' joints are written below.
        self.xfull.iter_mut().for_each(|v| *v = 0.0);
        let mut compare_fully = false;
        // Eq. 6 when `limbs_only`: the limbs' costs and orientation terms
        // (everything else is at the reference, displacement 0).
        let mut g_limbs = 0.0;
        self.limb_ends.clear();
        self.limb_ends.resize(self.plans.len(), (DVec3::ZERO, None));
        for k in 0..self.plans.len() {
            // Borrowed, not copied (a plan holds its limb and goal).
            let plan = &self.plans[k];
            y[so + k] = plan.swivel0;
            let parent_world = self.world[plan.parent].rotation_world;
            let Some(goal) = plan.start_goal.as_ref() else {
                return f64::INFINITY;
            };
            let two = plan.swivel_toward != plan.swivel0;
            let mut best: Option<StartCandidate> = None;
            for swivel in
                [plan.swivel0, plan.swivel_toward]
                    .into_iter()
                    .take(if two { 2 } else { 1 })
            {
                let Ok(sol) = plan.limb.solve_prepared(goal, swivel) else {
                    continue;
                };
                let rots = limb_rotations(plan, &sol, parent_world, &problem.reference.rotations);
                let (cost, disp, point) = self.limb_cost(problem, k, &rots, &sol);
                if best.as_ref().is_none_or(|b| cost < b.cost) {
                    best = Some(StartCandidate {
                        cost,
                        swivel,
                        rots,
                        disp,
                        point,
                        lower_world: sol.wrist_rotation_world,
                    });
                }
            }
            let Some(StartCandidate {
                cost,
                swivel,
                rots,
                disp,
                point: p,
                lower_world: lower_world_of_solve,
            }) = best
            else {
                return f64::INFINITY;
            };
            y[so + k] = swivel;
            let below = two && plan.below;
            self.write_limb_displaced(k, &rots, &disp);
            let plan = &self.plans[k];
            if self.limbs_only {
                // The lower joint's world rotation, as forward kinematics
                // composes it.
                let lower_world = plan.wrist_rotation.map(|_| {
                    if plan.chain_len == 2 {
                        // As the limb solve composed it, in this order.
                        return lower_world_of_solve;
                    }
                    let mut rw = parent_world;
                    for &j in &plan.chain[..plan.chain_len] {
                        rw *= self.obj.pose.rotations[j];
                    }
                    rw * rots[2]
                });
                g_limbs += cost;
                let mut turn = None;
                if let (Some(oi), Some(r)) = (plan.orientation, lower_world) {
                    let c = &problem.constraints[oi];
                    if let ConstraintKind::Orientation { target_world, .. } = c.kind() {
                        let v = log(target_world.conjugate() * r);
                        g_limbs += c.weight() * v.length_squared();
                        turn = Some(v);
                    }
                }
                self.limb_ends[k] = (p, turn);
            }
            compare_fully |= below;
        }
        if !compare_fully {
            if self.limbs_only {
                return g_limbs;
            }
            return self.obj.evaluate_posed(problem, &self.xfull, false);
        }
        // Constraints below a limb depend on its swivel too: compare those
        // limbs' candidates on the whole objective.
        let mut g = self.eval(problem, y, None);
        for k in 0..self.plans.len() {
            let plan = &self.plans[k];
            if !plan.below || plan.swivel_toward == plan.swivel0 {
                continue;
            }
            let (swivel0, swivel_toward) = (plan.swivel0, plan.swivel_toward);
            let keep = y[so + k];
            y[so + k] = if keep == swivel0 {
                swivel_toward
            } else {
                swivel0
            };
            let gb = self.eval(problem, y, None);
            if gb < g {
                g = gb;
            } else {
                y[so + k] = keep;
            }
        }
        self.eval(problem, y, None)
    }

    /// The limbs `problem` can solve in closed form, found from its
    /// structure alone: kept from the last problem while
    /// [`IkProblem::structure_key`] (`structure_changed` false) and the
    /// map stay the same.
    /// Returns whether it scanned (else the candidates are the last
    /// problem's).
    fn scan_limbs(
        &mut self,
        problem: &IkProblem<'_>,
        map: &HumanoidMap,
        structure_changed: bool,
    ) -> bool {
        if !structure_changed && self.scanned_map.as_ref() == Some(map) {
            return false;
        }
        // The same map (a new structure): keep it, a clone allocates.
        if self.scanned_map.as_ref() != Some(map) {
            self.scanned_map = Some(map.clone());
        }
        let sk = problem.skeleton;
        let nj = sk.len();
        let cs = problem.constraints;
        self.candidates.clear();
        for (li, id) in LimbId::ALL.into_iter().enumerate() {
            let Some(limb) = map.limb(id) else { continue };
            let (upper, middle, lower) = (limb.upper(), limb.middle(), limb.lower());
            if upper >= nj || middle >= nj || lower >= nj {
                continue;
            }
            let Some(parent) = sk.parent(upper) else {
                continue;
            };
            if sk.parent(middle) != Some(upper) {
                continue;
            }
            // The constraints on the limb or below it.
            let mut pos = None;
            let mut ori = None;
            let mut ok = true;
            let mut below = false;
            for (i, c) in cs.iter().enumerate() {
                let j = c.joint();
                if !sk.is_ancestor_or_self(upper, j) {
                    continue;
                }
                match c.kind() {
                    ConstraintKind::Position { .. } if j == lower && pos.is_none() => {
                        pos = Some(i);
                    }
                    ConstraintKind::Orientation { .. } if j == lower && ori.is_none() => {
                        ori = Some(i);
                    }
                    _ if j != lower && sk.is_ancestor_or_self(lower, j) => below = true,
                    _ => ok = false,
                }
            }
            let Some(pi) = pos else { continue };
            let ConstraintKind::Position { point, .. } = cs[pi].kind() else {
                continue;
            };
            // Without a goal orientation the wrist target is the point
            // itself, so it must be the joint; constraints below the limb
            // need the lower joint's rotation fixed.
            if !ok
                || (below && ori.is_none())
                || (ori.is_none() && point.offset_local != DVec3::ZERO)
            {
                continue;
            }
            // The chain upper → parent(lower).
            let mut chain = [0usize; MAX_CHAIN];
            let mut len = 0;
            let mut j = sk.parent(lower);
            let mut fits = true;
            while let Some(a) = j {
                if len == MAX_CHAIN {
                    fits = false;
                    break;
                }
                chain[len] = a;
                len += 1;
                if a == upper {
                    break;
                }
                j = sk.parent(a);
            }
            if !fits || len == 0 || chain[len - 1] != upper {
                continue;
            }
            chain[..len].reverse();
            self.candidates.push(LimbCandidate {
                li,
                upper,
                middle,
                lower,
                parent,
                chain,
                len,
                pi,
                ori,
                below,
            });
        }
        true
    }

    /// The violations at [`Model::start`]'s answer when `limbs_only`
    /// (every constraint is a limb's): from the limb solutions, without
    /// another forward kinematics pass. False (and `out` untouched) when
    /// not `limbs_only`.
    fn limb_violations(&self, problem: &IkProblem<'_>, out: &mut Vec<f64>) -> bool {
        if !self.limbs_only {
            return false;
        }
        out.clear();
        out.resize(problem.constraints.len(), 0.0);
        for (plan, &(p, turn)) in self.plans.iter().zip(&self.limb_ends) {
            if let ConstraintKind::Position { target_world, .. } =
                problem.constraints[plan.position].kind()
            {
                out[plan.position] = (p - *target_world).length();
            }
            if let (Some(oi), Some(v)) = (plan.orientation, turn) {
                out[oi] = v.length();
            }
        }
        true
    }

    /// Sets up the reduced unknowns. Returns false when no limb can be
    /// solved in closed form (the caller then solves numerically).
    fn prepare(
        &mut self,
        problem: &IkProblem<'_>,
        map: &HumanoidMap,
        options: &HybridOptions,
    ) -> bool {
        let sk = problem.skeleton;
        let nj = sk.len();
        let structure_changed = self.obj.prepare(problem);
        if structure_changed || self.slot_of.len() != nj + 1 {
            self.slot_of.clear();
            self.slot_of.resize(nj + 1, NONE);
            for (s, &d) in self.obj.slots.iter().enumerate() {
                self.slot_of[d] = s;
            }
        }
        self.plans.clear();
        self.consumed.clear();
        self.consumed.resize(problem.constraints.len(), false);
        forward_kinematics_subset_into(
            sk,
            problem.reference,
            problem.translations,
            self.obj.fk_joints(),
            &mut self.world,
        );
        self.world_is_reference = true;
        if self.scan_limbs(problem, map, structure_changed) || structure_changed {
            self.layout = None;
        }
        let cs = problem.constraints;
        // Which candidates became plans (bit `ci`).
        let mut built = 0u64;
        for ci in 0..self.candidates.len() {
            let LimbCandidate {
                li,
                upper,
                middle,
                lower,
                parent,
                chain,
                len,
                pi,
                ori,
                below,
            } = self.candidates[ci];
            let ConstraintKind::Position {
                point,
                target_world,
            } = cs[pi].kind()
            else {
                continue;
            };
            let wrist_rotation = match ori.map(|i| cs[i].kind()) {
                Some(ConstraintKind::Orientation { target_world, .. }) => Some(*target_world),
                _ => None,
            };
            let wrist_target = match wrist_rotation {
                Some(q) => *target_world - q * point.offset_local,
                None => *target_world,
            };
            let w = &self.world;
            let rp = ReferencePose {
                parent_rotation_world: w[parent].rotation_world,
                shoulder_position_world: w[upper].position_world,
                elbow_position_world: w[middle].position_world,
                wrist_position_world: w[lower].position_world,
                shoulder_local: problem.reference.rotations[upper],
                elbow_local: problem.reference.rotations[middle],
                wrist_local: problem.reference.rotations[lower],
                fallback_hinge_axis_upper: options.fallback_hinge_axes[li],
            };
            let Ok(limb) = build_one_sided(&rp) else {
                continue;
            };
            let preferred = limb
                .hinge_limits()
                .wrap_inside(limb.reference_hinge_angle())
                .unwrap_or(limb.reference_hinge_angle());
            let opts = SolveOptions::default().preferred_hinge_angle(preferred);
            let goal = limb_goal(
                w[upper].position_world,
                w[parent].rotation_world,
                wrist_target,
                wrist_rotation,
            );
            // A limb built from the reference pose takes the reference bend
            // as its pole: the reference's own swivel is 0 by construction
            // (`LimbBuilder::from_reference_pose`; `Limb::swivel_of` gives
            // 0 to rounding).
            let swivel0 = 0.0;
            // Prepared once for the swivel toward the reference elbow and
            // both of [`Model::start`]'s solves at the reference torso.
            let start_goal = limb.prepare_goal(&goal, &opts).ok();
            let swivel_toward = start_goal
                .filter(|_| options.elbow_candidate)
                .and_then(|g| {
                    limb.swivel_toward_elbow_prepared(&g, w[middle].position_world)
                        .ok()
                })
                .unwrap_or(swivel0);
            self.consumed[pi] = true;
            if let Some(oi) = ori {
                self.consumed[oi] = true;
            }
            // elbow(β) = R(a, β − β_ref)·q_ref, so log(q_ref⁻¹·elbow(β)) is
            // (β − β_ref)·q_ref⁻¹a.
            let hinge_axis_middle = (problem.reference.rotations[middle].conjugate()
                * limb.hinge_axis_upper())
            .normalize();
            built |= 1 << ci;
            self.plans.push(LimbPlan {
                hinge_axis_middle,
                limb,
                options: opts,
                position: pi,
                orientation: ori,
                below,
                upper,
                middle,
                lower,
                parent,
                chain,
                chain_len: len,
                wrist_target,
                wrist_rotation,
                swivel0,
                swivel_toward,
                start_goal,
            });
        }
        if self.plans.is_empty() {
            return false;
        }
        self.xfull.clear();
        self.xfull.resize(self.obj.n(), 0.0);
        // What follows depends only on the structure, the map, which
        // candidates became plans and the spine mode: kept from the last
        // problem while those are the same.
        let layout = (built, options.spine);
        if self.layout == Some(layout) {
            return true;
        }
        self.layout = Some(layout);
        // A limit on a joint without a slot (no constraint moves it) is
        // not in Eq. 6 at all.
        self.limbs_only = self.consumed.iter().all(|&c| c)
            && problem.limits.iter().all(|l| {
                self.slot_of[1 + l.joint()] == NONE
                    || self
                        .plans
                        .iter()
                        .any(|p| [p.upper, p.middle, p.lower].contains(&l.joint()))
            });
        self.in_chain.clear();
        self.in_chain.resize(nj, false);
        for p in &self.plans {
            for &j in &p.chain[..p.chain_len] {
                self.in_chain[j] = true;
            }
            self.in_chain[p.lower] = true;
        }
        // Joints a numerical constraint depends on.
        self.needed.clear();
        self.needed.resize(nj, false);
        for (c, &used) in cs.iter().zip(&self.consumed) {
            if used {
                continue;
            }
            let mut k = Some(c.joint());
            while let Some(a) = k {
                self.needed[a] = true;
                k = sk.parent(a);
            }
        }
        self.free.clear();
        self.shared.clear();
        for (s, &d) in self.obj.slots.iter().enumerate() {
            if d == 0 {
                self.free.push(s);
                continue;
            }
            let j = d - 1;
            if self.in_chain[j] {
                continue;
            }
            match options.spine {
                SpineMode::Free => self.free.push(s),
                SpineMode::Shared => {
                    if j == 0 || self.needed[j] {
                        self.free.push(s);
                    } else if map.spine().contains(&j) {
                        self.shared.push(s);
                    }
                }
            }
        }
        true
    }
}

/// The hybrid IK solver (Sec. 5.2): closed-form limbs inside a numerical
/// solve over the root, the spine and the swivel angles. Reusable scratch
/// space: after the first solve of a given size it allocates nothing.
///
/// Falls back to [`NumericalSolver`] (with
/// [`HybridOptions::numerical`]) when no limb can be solved in closed
/// form — no constraints, a rig whose humanoid map lacks the limb, or
/// limbs with constraints other than a wrist/ankle position and
/// orientation.
#[derive(Clone, Debug, Default)]
pub struct HybridSolver {
    options: HybridOptions,
    numerical: NumericalSolver,
    model: Model,
    y: Vec<f64>,
    y_trial: Vec<f64>,
    x_start: Vec<f64>,
    res: Vec<f64>,
    /// Column-major m × n Jacobian of the residuals.
    jac: Vec<f64>,
    /// Column-major Jacobian of the full displacement over the unknowns.
    dx: Vec<f64>,
    grad: Vec<f64>,
    h: DMatrix<f64>,
    m: DMatrix<f64>,
    rhs: DVector<f64>,
    /// The matrices above of the other sizes met so far.
    sized: SizedScratch,
    /// The last solve was answered by the closed-form limbs alone.
    closed_form_answer: bool,
    /// Such an answer leaves `out.pose` as it was (the caller takes
    /// [`HybridSolver::closed_form_displacement`] instead).
    closed_form_without_pose: bool,
}

impl HybridSolver {
    /// A solver with the given options.
    #[must_use]
    pub fn new(options: HybridOptions) -> Self {
        Self {
            options,
            numerical: NumericalSolver::new(options.numerical),
            ..Self::default()
        }
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &HybridOptions {
        &self.options
    }

    /// The number of unknowns of the last solve: the reduced ones (torso
    /// and swivels) when limbs were solved in closed form, else those of
    /// the numerical fallback.
    #[must_use]
    pub fn unknowns(&self) -> usize {
        if self.model.plans.is_empty() {
            self.numerical.unknowns()
        } else {
            self.model.n()
        }
    }

    /// The closed-form limbs of the last solve: each one's middle joint
    /// (elbow, knee) and its hinge axis in that joint's own frame. The
    /// middle joint's displacement from the reference always lies on this
    /// axis, so [`JointLimitKind::Axis`](super::JointLimitKind::Axis)
    /// limits with these axes give the numerical solver the same figure.
    pub fn hinge_axes(&self) -> impl Iterator<Item = (usize, DVec3)> + '_ {
        self.model
            .plans
            .iter()
            .map(|p| (p.middle, p.hinge_axis_middle))
    }

    /// The number of limbs solved in closed form by the last solve.
    #[must_use]
    pub fn closed_form_limbs(&self) -> usize {
        self.model.plans.len()
    }

    /// Solves `problem` for the humanoid `map` of its skeleton, writing
    /// the answer into `out` (filled as [`NumericalSolver::solve`] does;
    /// `iterations` is 0 when the closed-form limbs alone meet the goals).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the problem does not fit its
    /// skeleton (see [`IkProblem::validate`]).
    pub fn solve(
        &mut self,
        problem: &IkProblem<'_>,
        map: &HumanoidMap,
        out: &mut IkSolution,
    ) -> Result<(), Error> {
        problem.validate()?;
        self.solve_validated(problem, map, out);
        Ok(())
    }

    /// Closed-form answers leave `out.pose` untouched (stale) when `on`:
    /// for a caller that only takes [`HybridSolver::closed_form_displacement`].
    pub(crate) fn closed_form_without_pose(&mut self, on: bool) {
        self.closed_form_without_pose = on;
    }

    /// When the last solve was answered by the closed-form limbs alone,
    /// writes its displacement from the reference, flat as
    /// [`quatmap::Displacement::write_flat`] lays it out (`row` holds
    /// `3·(joints + 1)` numbers), and returns true: the same numbers as
    /// `out.pose ⊖ reference`, without computing the logs again.
    pub(crate) fn closed_form_displacement(&self, row: &mut [f64]) -> bool {
        if !self.closed_form_answer {
            return false;
        }
        row.fill(0.0);
        for (s, &d) in self.model.obj.slots.iter().enumerate() {
            row[3 * d..3 * d + 3].copy_from_slice(&self.model.xfull[3 * s..3 * s + 3]);
        }
        true
    }

    /// After a solve: the world transforms of the reference pose at its
    /// constrained joints and their ancestors (the others are stale), when
    /// the solve left them (it did unless it moved the torso itself); the
    /// same numbers [`crate::fk::forward_kinematics_subset_into`] gives
    /// there.
    pub(crate) fn reference_world(&self) -> Option<&[WorldTransform]> {
        self.model
            .world_is_reference
            .then_some(self.model.world.as_slice())
    }

    /// [`HybridSolver::solve`] for a problem already validated.
    pub(crate) fn solve_validated(
        &mut self,
        problem: &IkProblem<'_>,
        map: &HumanoidMap,
        out: &mut IkSolution,
    ) {
        self.closed_form_answer = false;
        if !self.model.prepare(problem, map, &self.options) {
            self.numerical.solve_validated(problem, out);
            return;
        }
        let n = self.model.n();
        let m = self.model.m();
        self.y.clear();
        self.y.resize(n, 0.0);
        self.res.resize(m, 0.0);
        let g0 = self.model.start(problem, &mut self.y);
        let limit = self.options.max_iterations.max(1);
        if self.options.skip_iterations_when_reached
            && g0.is_finite()
            && self.fill_start_violations(problem, out)
            && self
                .model
                .obj
                .limits_met(problem, self.options.reached_tolerance)
        {
            // The closed-form limbs meet every goal with the reference
            // torso, within every joint limit: answer without iterating.
            if !self.closed_form_without_pose {
                copy_pose(&mut out.pose, &self.model.obj.pose);
            }
            out.objective = g0;
            out.iterations = 0;
            out.status = IkStatus::Reached;
            self.closed_form_answer = true;
            return;
        }
        if self.options.iterate_numerically {
            self.numerical.solve_validated(problem, out);
            return;
        }
        let iterations = if self.options.spine == SpineMode::Free && !map.spine().is_empty() {
            // Warm start: the shared-spine solve (fewer unknowns, a
            // smoother path), then every ancestor joint free from there.
            let mut shared = self.options;
            shared.spine = SpineMode::Shared;
            let swivels = self.y.len() - self.model.plans.len();
            self.y_trial.clear();
            self.y_trial.extend_from_slice(&self.y[swivels..]);
            self.model.prepare(problem, map, &shared);
            let (n, so) = (self.model.n(), self.model.swivel_offset());
            self.y.clear();
            self.y.resize(n, 0.0);
            self.y[so..].copy_from_slice(&self.y_trial);
            let mut iterations = self.run_lm(problem, limit);
            self.model.eval(problem, &self.y, None);
            let reached = self.options.stop_when_reached
                && self
                    .model
                    .obj
                    .all_met(problem, self.options.reached_tolerance);
            self.x_start.clone_from(&self.model.xfull);
            self.model.prepare(problem, map, &self.options);
            let (n, so) = (self.model.n(), self.model.swivel_offset());
            let swivels = self.y.len() - self.model.plans.len();
            self.y_trial.clear();
            self.y_trial.extend_from_slice(&self.y[swivels..]);
            self.y.clear();
            self.y.resize(n, 0.0);
            for (i, &slot) in self.model.free.iter().enumerate() {
                self.y[3 * i..3 * i + 3].copy_from_slice(&self.x_start[3 * slot..3 * slot + 3]);
            }
            self.y[so..].copy_from_slice(&self.y_trial);
            self.res.resize(self.model.m(), 0.0);
            // Whatever the warm start left of the limit (none, or the
            // goals met when that is enough: its answer, the same pose in
            // the free unknowns, stands).
            if iterations < limit && !reached {
                iterations += self.run_lm(problem, limit - iterations);
            }
            iterations
        } else {
            self.run_lm(problem, limit)
        };
        let g = self.model.eval(problem, &self.y, None);
        copy_pose(&mut out.pose, &self.model.obj.pose);
        let met = self.fill_violations(problem, out);
        out.objective = g;
        out.iterations = iterations;
        out.status = if iterations >= limit {
            IkStatus::NotConverged
        } else if met {
            IkStatus::Reached
        } else {
            IkStatus::Compromise
        };
    }

    /// Writes the constraint violations at the model's current pose into
    /// `out.residuals`; returns whether all are met.
    fn fill_violations(&self, problem: &IkProblem<'_>, out: &mut IkSolution) -> bool {
        self.model.obj.violations(problem, &mut out.residuals);
        super::all_met(problem, &out.residuals, self.options.reached_tolerance)
    }

    /// [`HybridSolver::fill_violations`] right after [`Model::start`],
    /// from the limb solutions when the limbs meet every constraint.
    fn fill_start_violations(&self, problem: &IkProblem<'_>, out: &mut IkSolution) -> bool {
        if !self.model.limb_violations(problem, &mut out.residuals) {
            // `start` evaluated Eq. 6 there: its forward kinematics stands.
            self.model.obj.violations(problem, &mut out.residuals);
        }
        super::all_met(problem, &out.residuals, self.options.reached_tolerance)
    }

    /// Jacobian of the residuals at `self.y`: the analytic Jacobian of
    /// Eq. 6 over the full displacement times the Jacobian `∂x/∂y` of the
    /// full displacement over the reduced unknowns.
    ///
    /// `∂x/∂y` is the identity on the free (and shared) torso unknowns plus
    /// the closed-form limbs' response. Limb `k`'s joint displacements are
    /// a function `x_k = F_k(S, R_p, θ)` of its upper joint's world position
    /// `S`, its parent's world rotation `R_p` and its swivel `θ`; `F_k` is
    /// differenced (central, one limb solve per side and input: 14 per
    /// limb), and the torso's effect on `S` and `R_p` is the kinematic
    /// chain's: a change `δ` of joint `j`'s rotation vector `v_j` turns the
    /// world by `ω = R_j·J_r(v_j)·δ`, so `dR_p = ω` and `dS = ω × (S − X_j)`
    /// when `j` is an ancestor of the parent; the root translation moves
    /// `S` alone. So each iteration costs one forward kinematics and a few
    /// limb solves instead of a full evaluation per unknown and side.
    fn jacobian(&mut self, problem: &IkProblem<'_>) {
        let n = self.y.len();
        let nf = self.model.obj.n();
        let rows = self.model.obj.rows();
        let m = nf + rows;
        self.jac.resize(m * n, 0.0);
        self.dx.clear();
        self.dx.resize(nf * n, 0.0);
        // The pose, forward kinematics and full displacement at `y`.
        self.model.displace(problem, &self.y);
        let model = &self.model;
        let sk = problem.skeleton;
        for (i, &s) in model.free.iter().enumerate() {
            for a in 0..3 {
                self.dx[(3 * i + a) * nf + 3 * s + a] = 1.0;
            }
        }
        let so = model.shared_offset();
        if !model.shared.is_empty() {
            for &s in &model.shared {
                for a in 0..3 {
                    self.dx[(so + a) * nf + 3 * s + a] = 1.0;
                }
            }
        }
        let swo = model.swivel_offset();
        let length = problem.length_scale;
        for (k, plan) in model.plans.iter().enumerate() {
            let s_world = model.world[plan.upper].position_world;
            let r_parent = model.world[plan.parent].rotation_world;
            let theta = self.y[swo + k];
            // ∂x_k/∂u for u = (S, ω, θ): 7 columns of 3 joints' 3-vectors.
            let mut g = [[DVec3::ZERO; 3]; 7];
            for (c, col) in g.iter_mut().enumerate() {
                let h = if c < 3 { 1e-6 * length } else { 1e-6 };
                let at = |sign: f64| {
                    let mut e = DVec3::ZERO;
                    let (mut sp, mut rp, mut th) = (s_world, r_parent, theta);
                    match c {
                        0..3 => {
                            e[c] = sign * h;
                            sp += e;
                        }
                        3..6 => {
                            e[c - 3] = sign * h;
                            rp = (exp(e) * rp).normalize();
                        }
                        _ => th += sign * h,
                    }
                    model.limb_displacements(problem, k, sp, rp, th)
                };
                if let (Some(p), Some(q)) = (at(1.0), at(-1.0)) {
                    for ((o, a), b) in col.iter_mut().zip(p).zip(q) {
                        *o = (a - b) / (2.0 * h);
                    }
                }
            }
            let joints = [plan.upper, plan.middle, plan.lower];
            let slots = joints.map(|j| model.slot_of[1 + j]);
            let add = |dx: &mut [f64], col: usize, d_s: DVec3, w: DVec3, d_theta: f64| {
                for (r, &slot) in slots.iter().enumerate() {
                    if slot == NONE {
                        continue;
                    }
                    let mut v = g[6][r] * d_theta;
                    for a in 0..3 {
                        v += g[a][r] * d_s[a] + g[3 + a][r] * w[a];
                    }
                    let o = col * nf + 3 * slot;
                    dx[o] += v.x;
                    dx[o + 1] += v.y;
                    dx[o + 2] += v.z;
                }
            };
            add(&mut self.dx, swo + k, DVec3::ZERO, DVec3::ZERO, 1.0);
            // The torso unknowns that move this limb's shoulder.
            let torso = model
                .free
                .iter()
                .enumerate()
                .map(|(i, &s)| (3 * i, s))
                .chain(model.shared.iter().map(|&s| (so, s)));
            for (col0, s) in torso {
                let d = model.obj.slots[s];
                if d == 0 {
                    for a in 0..3 {
                        add(&mut self.dx, col0 + a, DVec3::AXES[a], DVec3::ZERO, 0.0);
                    }
                    continue;
                }
                let j = d - 1;
                if !sk.is_ancestor_or_self(j, plan.parent) {
                    continue;
                }
                let v = DVec3::new(
                    model.xfull[3 * s],
                    model.xfull[3 * s + 1],
                    model.xfull[3 * s + 2],
                );
                let frame =
                    glam::DMat3::from_quat(model.world[j].rotation_world) * right_jacobian(v);
                let lever = s_world - model.world[j].position_world;
                for a in 0..3 {
                    let w = frame.col(a);
                    add(&mut self.dx, col0 + a, w.cross(lever), w, 0.0);
                }
            }
        }
        self.model
            .obj
            .evaluate_posed(problem, &self.model.xfull, true);
        let obj = &self.model.obj;
        for i in 0..n {
            let dcol = &self.dx[i * nf..(i + 1) * nf];
            let col = &mut self.jac[i * m..(i + 1) * m];
            for ((c, a), d) in col[..nf].iter_mut().zip(&obj.reg).zip(dcol) {
                *c = a * d;
            }
        }
        // The constraint rows: (rows × nf, row-major: an nf × rows
        // column-major view, transposed) times dx (nf × n, column-major).
        let jc = DMatrixView::from_slice(&obj.jac[..rows * nf], nf, rows);
        let dx = DMatrixView::from_slice(&self.dx, nf, n);
        let mut jac = DMatrixViewMut::from_slice(&mut self.jac, m, n);
        jac.rows_mut(nf, rows).gemm_tr(1.0, &jc, &dx, 0.0);
    }

    fn run_lm(&mut self, problem: &IkProblem<'_>, limit: usize) -> usize {
        let n = self.y.len();
        let m = self.res.len();
        self.sized.shape_matrix(&mut self.h, n, n);
        self.sized.shape_matrix(&mut self.m, n, n);
        self.sized.shape_vector(&mut self.rhs, n);
        self.grad.resize(n, 0.0);
        self.y_trial.resize(n, 0.0);
        let mut g = self.model.eval(problem, &self.y, Some(&mut self.res));
        if !g.is_finite() {
            return 1;
        }
        let mut lambda = 1e-3;
        let mut it = 0;
        while it < limit {
            it += 1;
            self.jacobian(problem);
            // H = JᵀJ and ∇g = Jᵀr (J column-major, m × n).
            let jac = DMatrixView::from_slice(&self.jac, m, n);
            self.h.gemm_tr(1.0, &jac, &jac, 0.0);
            let res = DVectorView::from_slice(&self.res, m);
            let mut grad = DVectorViewMut::from_slice(&mut self.grad, n);
            grad.gemv_tr(1.0, &jac, &res, 0.0);
            if self
                .grad
                .iter()
                .all(|v| v.abs() < self.options.gradient_tolerance)
            {
                return it;
            }
            let (model, y) = (&mut self.model, &self.y);
            let normal = Normal {
                h: &self.h,
                grad: &self.grad,
                scratch: &mut self.m,
            };
            let accepted = damped_descent(
                normal,
                y,
                &mut self.y_trial,
                g,
                &mut lambda,
                &mut self.rhs,
                |t| model.eval(problem, t, None),
            );
            let Some(a) = accepted else {
                return it;
            };
            let size = self.y.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            std::mem::swap(&mut self.y, &mut self.y_trial);
            g = self.model.eval(problem, &self.y, Some(&mut self.res));
            if self.options.stop_when_reached
                && self
                    .model
                    .obj
                    .all_met(problem, self.options.reached_tolerance)
            {
                return it;
            }
            if a.decrease <= self.options.relative_tolerance * g.max(1e-300)
                || a.step <= 1e-13 * size
            {
                return it;
            }
        }
        it
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use super::*;
    use crate::ik::{BodyPoint, Constraint, Rigidity};
    use crate::{character_height, example_walk, forward_kinematics};
    use quatmap::Displacement;

    /// The problem of `constraints` from `reference`, without joint limits.
    fn problem<'a>(
        skeleton: &'a Skeleton,
        reference: &'a Pose,
        translations: &'a [DVec3],
        constraints: &'a [Constraint],
        rigidity: &'a Rigidity,
        length_scale: f64,
    ) -> IkProblem<'a> {
        IkProblem {
            skeleton,
            reference,
            translations,
            constraints,
            limits: &[],
            rigidity,
            length_scale,
        }
    }

    /// A closed-form answer hands over its displacement (the fitter's
    /// IK row): that is the answer's pose ⊖ the reference, the knee's taken
    /// about its hinge axis, to rounding, for feet with and without goal
    /// orientations and hands, over many frames.
    #[test]
    fn closed_form_displacements_are_the_answer_minus_the_reference() {
        let clip = example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let h = character_height(sk, Some(m));
        let rig = Rigidity::for_skeleton(sk);
        let mut solver = HybridSolver::new(
            HybridOptions::default()
                .iterate_numerically(true)
                .stop_when_reached(true),
        );
        let mut out = IkSolution::new();
        let (mut d, mut row) = (Displacement::default(), vec![0.0; 3 * (sk.len() + 1)]);
        let mut checked = 0;
        for f in (0..m.len()).step_by(3) {
            let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
            let mut cs = Vec::new();
            for (i, id) in LimbId::ALL.into_iter().enumerate() {
                let limb = map.limb(id).unwrap();
                let (j, s) = (limb.lower(), w[limb.upper()].position_world);
                let t = (f * 3 + i) as f64;
                // Moved about and 4 % toward the upper joint: in reach.
                let shift = 0.02 * h * DVec3::new(t.sin(), (1.7 * t).cos(), (0.3 * t).sin());
                let target = s + 0.96 * (w[j].position_world + shift - s);
                cs.push(Constraint::position(BodyPoint::joint(j), target).unwrap());
                if i % 2 == f % 2 {
                    let q = DQuat::from_rotation_y(0.2 * t.cos()) * w[j].rotation_world;
                    cs.push(Constraint::orientation(j, q).unwrap());
                }
            }
            let p = problem(sk, m.pose(f), m.frame_translations(f), &cs, &rig, h);
            solver.solve(&p, &map, &mut out).unwrap();
            if !solver.closed_form_displacement(&mut row) {
                continue;
            }
            out.pose.ominus_into(m.pose(f), &mut d);
            let mut flat = vec![0.0; row.len()];
            d.write_flat(&mut flat);
            for (c, (a, b)) in row.iter().zip(&flat).enumerate() {
                assert!((a - b).abs() < 1e-12, "frame {f}, column {c}: {a} vs {b}");
            }
            checked += 1;
        }
        assert!(checked > 50, "{checked} closed-form frames");
    }

    /// The elbow-nearest start candidate never raises Eq. 6 at a
    /// closed-form answer (the start takes the better of two swivels, one
    /// of them the reference's, which is all it takes with the candidate
    /// off), over feet and hands moved about within reach.
    #[test]
    fn the_elbow_candidate_never_raises_the_objective() {
        let clip = example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let h = character_height(sk, Some(m));
        let rig = Rigidity::for_skeleton(sk);
        let ends: Vec<usize> = LimbId::ALL
            .iter()
            .map(|&id| map.limb(id).unwrap().lower())
            .collect();
        let base = HybridOptions::default();
        let mut on = HybridSolver::new(base);
        let mut off = HybridSolver::new(base.elbow_candidate(false));
        let (mut a, mut b) = (IkSolution::new(), IkSolution::new());
        let (mut both_closed, mut better) = (0, 0);
        for (f, turn) in (0..m.len())
            .step_by(7)
            .flat_map(|f| [(f, false), (f, true)])
        {
            let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
            // Ends moved 3 % of the height along a frame-dependent
            // direction, then 5 % toward their limb's upper joint (in
            // reach); or swung 0.6 rad about the upper joint.
            let cs: Vec<Constraint> = ends
                .iter()
                .zip(LimbId::ALL)
                .enumerate()
                .map(|(i, (&j, id))| {
                    let t = (f * 7 + i * 3) as f64;
                    let d = DVec3::new(t.sin(), (1.3 * t).cos(), (0.7 * t).sin()).normalize();
                    let s = w[map.limb(id).unwrap().upper()].position_world;
                    let target = if turn {
                        s + DQuat::from_axis_angle(d, 0.6) * (w[j].position_world - s)
                    } else {
                        s + 0.95 * (w[j].position_world + 0.03 * h * d - s)
                    };
                    Constraint::position(BodyPoint::joint(j), target).unwrap()
                })
                .collect();
            let p = problem(sk, m.pose(f), m.frame_translations(f), &cs, &rig, h);
            on.solve(&p, &map, &mut a).unwrap();
            off.solve(&p, &map, &mut b).unwrap();
            if a.iterations > 0 || b.iterations > 0 {
                continue;
            }
            both_closed += 1;
            assert!(
                a.objective <= b.objective * (1.0 + 1e-12),
                "frame {f}: with the candidate {} > without {}",
                a.objective,
                b.objective
            );
            if a.objective < b.objective * (1.0 - 1e-9) {
                better += 1;
            }
        }
        assert!(both_closed > 10, "{both_closed} closed-form answers");
        // On this walk the candidate rarely or never helps; the real
        // terrain walk's fits with and without it are compared in
        // `tests/tests/ik_hybrid_real.rs`.
        eprintln!("the elbow candidate lowered Eq. 6 in {better} of {both_closed} answers");
    }

    /// The example walk's knees bend about one axis each (its legs are
    /// generated with hinge knees): measured to rounding. Knees that never
    /// bend give no axis, nor do knees bent as often one way as the
    /// mirrored way (their normals cancel), nor a motion of the wrong
    /// skeleton.
    #[test]
    fn hinge_axes_come_from_bent_frames_that_agree() {
        let clip = example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let axes = hinge_axes_from_motion(sk, m, &map);
        for id in [LimbId::LeftLeg, LimbId::RightLeg] {
            let limb = map.limb(id).unwrap();
            let a = axes[id.index()].unwrap();
            // Every bent frame's plane normal, in the thigh's frame, is the axis.
            let mut bent = 0;
            for f in 0..m.len() {
                let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
                let u = w[limb.middle()].position_world - w[limb.upper()].position_world;
                let l = w[limb.lower()].position_world - w[limb.middle()].position_world;
                let n = u.cross(l);
                if n.length() > BENT_SINE * u.length() * l.length() {
                    bent += 1;
                    let nu = (w[limb.upper()].rotation_world.inverse() * n).normalize();
                    assert!(
                        nu.dot(a) > 1.0 - 1e-9,
                        "{} frame {f}: {nu} vs {a}",
                        id.name()
                    );
                }
            }
            assert!(bent > m.len() / 4, "{}: {bent} bent frames", id.name());
        }
        // Straight knees only: no axis for the legs.
        let rest = m.pose(0).clone();
        let mut straight = rest.clone();
        let knees = [LimbId::LeftLeg, LimbId::RightLeg].map(|id| map.limb(id).unwrap().middle());
        for &k in &knees {
            straight.rotations[k] = DQuat::IDENTITY;
        }
        let still = m.with_poses(sk, vec![straight; m.len()]).unwrap();
        let none = hinge_axes_from_motion(sk, &still, &map);
        assert!(
            none[LimbId::LeftLeg.index()].is_none() && none[LimbId::RightLeg.index()].is_none()
        );
        // Half the frames bent forward, half the mirrored way.
        let poses: Vec<Pose> = (0..m.len())
            .map(|f| {
                let mut p = m.pose(f).clone();
                if f % 2 == 1 {
                    for &k in &knees {
                        p.rotations[k] = p.rotations[k].conjugate();
                    }
                }
                p
            })
            .collect();
        let mixed = m.with_poses(sk, poses).unwrap();
        let mixed_axes = hinge_axes_from_motion(sk, &mixed, &map);
        assert!(
            mixed_axes[LimbId::LeftLeg.index()].is_none(),
            "{:?}",
            mixed_axes[LimbId::LeftLeg.index()]
        );
        // A map from a bigger skeleton than the motion's: nothing.
        let other = crate::Skeleton::new(sk.joints()[..1].to_vec()).unwrap();
        assert_eq!(hinge_axes_from_motion(&other, m, &map), [None; 4]);
    }

    /// One solver reused over problems whose structure changes (feet
    /// planted and lifted, a hand added, offset points, a knee limit, a
    /// rescaled skeleton with the same joints) answers every one exactly
    /// as a fresh solver does: the kept set-up never leaks from one
    /// structure, or one skeleton's numbers, into the next.
    #[test]
    fn a_reused_solver_answers_as_a_fresh_one() {
        let clip = example_walk();
        let (sk0, m) = (&clip.skeleton, &clip.motion);
        let big = sk0.scaled(1.3);
        let map = HumanoidMap::detect(sk0);
        let h = character_height(sk0, Some(m));
        let rig = Rigidity::for_skeleton(sk0);
        let foot = |id| map.limb(id).unwrap().lower();
        let (lf, rf) = (foot(LimbId::LeftLeg), foot(LimbId::RightLeg));
        let hand = map.limb(LimbId::LeftArm).unwrap().lower();
        let knee = map.limb(LimbId::LeftLeg).unwrap().middle();
        let limits = [crate::ik::JointLimit::new(
            knee,
            crate::ik::JointLimitKind::Hinge {
                axis_local: DVec3::X,
                min: -2.5,
                max: 0.0,
            },
        )
        .unwrap()];
        type Case<'a> = (
            &'a crate::Skeleton,
            usize,
            Vec<(usize, bool, bool, f64)>,
            bool,
        );
        // (skeleton, frame, [(joint, orientation too, offset point, shift)], knee limit)
        let cases: Vec<Case> = vec![
            (
                sk0,
                10,
                vec![(lf, true, false, 0.02), (rf, true, false, -0.01)],
                false,
            ),
            (
                sk0,
                11,
                vec![(lf, true, false, 0.03), (rf, true, false, 0.0)],
                false,
            ),
            (sk0, 12, vec![(lf, true, false, 0.02)], false),
            (
                sk0,
                13,
                vec![(lf, true, true, 0.02), (hand, false, false, 0.05)],
                false,
            ),
            (sk0, 14, vec![(rf, false, false, -0.2)], false),
            (
                sk0,
                15,
                vec![(lf, true, false, 0.02), (rf, true, false, 0.01)],
                true,
            ),
            (
                &big,
                16,
                vec![(lf, true, false, 0.02), (rf, true, false, 0.01)],
                false,
            ),
            (
                sk0,
                17,
                vec![(lf, true, false, 0.02), (rf, true, false, 0.01)],
                false,
            ),
        ];
        let mut reused = HybridSolver::new(HybridOptions::default());
        let mut reused_iterating = HybridSolver::new(
            HybridOptions::default()
                .iterate_numerically(true)
                .stop_when_reached(true),
        );
        let mut reused_numerical = NumericalSolver::default();
        let (mut a, mut b) = (IkSolution::new(), IkSolution::new());
        let same = |a: &IkSolution, b: &IkSolution, what: &str| {
            assert_eq!(a.pose, b.pose, "{what}: poses differ");
            assert_eq!(a.residuals, b.residuals, "{what}: residuals differ");
            assert_eq!(a.objective.to_bits(), b.objective.to_bits(), "{what}");
            assert_eq!((a.iterations, a.status), (b.iterations, b.status), "{what}");
        };
        for (k, (sk, f, goals, limited)) in cases.iter().enumerate() {
            let reference = m.pose(*f).clone();
            let w = forward_kinematics(sk, &reference, &[]);
            let mut cs = Vec::new();
            for &(j, ori, offset, shift) in goals {
                let off = if offset {
                    DVec3::new(0.0, 0.0, 0.05 * h)
                } else {
                    DVec3::ZERO
                };
                let point = BodyPoint::at(j, off);
                let p = w[j].position_world + w[j].rotation_world * off;
                let target = p + DVec3::new(0.3 * shift, shift, -0.5 * shift) * h;
                cs.push(Constraint::position(point, target).unwrap());
                if ori {
                    let q = DQuat::from_rotation_y(2.0 * shift) * w[j].rotation_world;
                    cs.push(Constraint::orientation(j, q).unwrap());
                }
            }
            let p = IkProblem {
                skeleton: sk,
                reference: &reference,
                translations: &[],
                constraints: &cs,
                limits: if *limited { &limits } else { &[] },
                rigidity: &rig,
                length_scale: h,
            };
            for (solver, options) in [
                (&mut reused, HybridOptions::default()),
                (
                    &mut reused_iterating,
                    HybridOptions::default()
                        .iterate_numerically(true)
                        .stop_when_reached(true),
                ),
            ] {
                solver.solve(&p, &map, &mut a).unwrap();
                HybridSolver::new(options).solve(&p, &map, &mut b).unwrap();
                same(&a, &b, &format!("hybrid, case {k}"));
            }
            reused_numerical.solve(&p, &mut a).unwrap();
            NumericalSolver::default().solve(&p, &mut b).unwrap();
            same(&a, &b, &format!("numerical, case {k}"));
        }
        // The same constraints, one frame with the left knee exactly
        // straight (no hinge axis: that leg is not closed-form, the set of
        // closed-form limbs changes while the structure does not), then
        // bent again, then straight again.
        let lknee = map.limb(LimbId::LeftLeg).unwrap().middle();
        for (k, straight) in [false, true, false, true].into_iter().enumerate() {
            let mut reference = m.pose(40).clone();
            if straight {
                reference.rotations[lknee] = DQuat::IDENTITY;
            }
            let w = forward_kinematics(sk0, &reference, &[]);
            let mut cs = Vec::new();
            for (j, shift) in [(lf, 0.02), (rf, -0.01)] {
                let target = w[j].position_world + DVec3::new(0.0, shift, 0.0) * h;
                cs.push(Constraint::position(BodyPoint::joint(j), target).unwrap());
                cs.push(Constraint::orientation(j, w[j].rotation_world).unwrap());
            }
            let p = problem(sk0, &reference, &[], &cs, &rig, h);
            reused.solve(&p, &map, &mut a).unwrap();
            assert_eq!(reused.closed_form_limbs(), if straight { 1 } else { 2 });
            HybridSolver::new(HybridOptions::default())
                .solve(&p, &map, &mut b)
                .unwrap();
            same(&a, &b, &format!("hybrid, knee case {k}"));
        }
    }

    /// The residual Jacobian over the reduced unknowns (closed-form limb
    /// response by the chain rule) equals central differences of the
    /// residual vector itself, in both spine modes, away from the start.
    #[test]
    fn reduced_jacobian_matches_central_differences() {
        let clip = example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let h = character_height(sk, Some(m));
        let rig = Rigidity::for_skeleton(sk);
        let reference = m.pose(37).clone();
        let w = forward_kinematics(sk, &reference, &[]);
        let mut cs = Vec::new();
        for (k, id) in LimbId::ALL.into_iter().enumerate() {
            let j = map.limb(id).unwrap().lower();
            let shift = DVec3::new(0.02, -0.03 + 0.01 * k as f64, 0.015) * h;
            cs.push(
                Constraint::position(BodyPoint::joint(j), w[j].position_world + shift).unwrap(),
            );
            if matches!(id, LimbId::LeftLeg | LimbId::RightLeg) {
                let q = DQuat::from_rotation_y(0.1) * w[j].rotation_world;
                cs.push(Constraint::orientation(j, q).unwrap());
            }
        }
        let p = problem(sk, &reference, &[], &cs, &rig, h);
        for spine in [SpineMode::Free, SpineMode::Shared] {
            let options = HybridOptions::default().spine(spine);
            let mut s = HybridSolver::new(options);
            assert!(s.model.prepare(&p, &map, &options));
            let (n, m_rows) = (s.model.n(), s.model.m());
            assert!(n > s.model.plans.len(), "{spine:?}: no torso unknowns");
            s.y = vec![0.0; n];
            s.model.start(&p, &mut s.y);
            // Away from the start: every unknown moved a little.
            for (i, v) in s.y.iter_mut().enumerate() {
                *v += 0.01 * ((i as f64) * 0.7).sin();
            }
            s.jacobian(&p);
            let analytic = s.jac.clone();
            let (mut rp, mut rm) = (vec![0.0; m_rows], vec![0.0; m_rows]);
            let mut worst = 0.0f64;
            for i in 0..n {
                let step = 1e-6;
                let yi = s.y[i];
                s.y[i] = yi + step;
                assert!(s.model.eval(&p, &s.y, Some(&mut rp)).is_finite());
                s.y[i] = yi - step;
                assert!(s.model.eval(&p, &s.y, Some(&mut rm)).is_finite());
                s.y[i] = yi;
                for r in 0..m_rows {
                    let fd = (rp[r] - rm[r]) / (2.0 * step);
                    let a = analytic[i * m_rows + r];
                    worst = worst.max((fd - a).abs() / (1.0 + fd.abs()));
                }
            }
            assert!(
                worst < 1e-5,
                "{spine:?}: worst relative Jacobian error {worst}"
            );
        }
    }
}
