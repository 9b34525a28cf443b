//! The evaluation model: the map from the reduced unknowns (root, spine,
//! swivels) to the full displacement, and Eq. 6 through it.

use glam::{DQuat, DVec3};
use limb_ik::{LimbSolution, ReferencePose, SolveOptions};
use quatmap::{Pose, exp, log};

use crate::angle::wrap_pi;
use crate::fk::{WorldTransform, forward_kinematics_subset_into};
use crate::ik::objective::Objective;
use crate::ik::{ConstraintKind, IkProblem};
use crate::{HumanoidMap, LimbId};

use super::options::{HybridOptions, SpineMode};
use super::plan::{LimbPlan, build_one_sided, copy_pose, limb_goal, limb_rotations};
use super::{MAX_CHAIN, NONE};

/// Evaluation state: the map from reduced unknowns to the full
/// displacement, and Eq. 6.
#[derive(Clone, Debug, Default)]
pub(super) struct Model {
    pub(super) obj: Objective,
    /// Joint → active slot of `obj`, or NONE (index 1 + joint; 0 the root
    /// translation).
    pub(super) slot_of: Vec<usize>,
    /// Slots that are free 3-vectors of the reduced unknowns.
    pub(super) free: Vec<usize>,
    /// Slots that take the shared spine vector.
    pub(super) shared: Vec<usize>,
    pub(super) plans: Vec<LimbPlan>,
    /// The full displacement, in `obj`'s slot layout.
    pub(super) xfull: Vec<f64>,
    pub(super) world: Vec<WorldTransform>,
    /// Per joint: part of a closed-form limb chain.
    pub(super) in_chain: Vec<bool>,
    /// Per joint: needed by a constraint that is not solved in closed form.
    pub(super) needed: Vec<bool>,
    /// Per constraint: consumed by a closed-form limb.
    pub(super) consumed: Vec<bool>,
    /// Every constraint is consumed by a limb and every limit is on a
    /// limb's upper, middle or lower joint (or on a joint no constraint
    /// moves, which Eq. 6 leaves out): at the reference torso, Eq. 6
    /// and the violations follow from the limb solutions alone.
    pub(super) limbs_only: bool,
    /// Per plan, at [`Model::start`]'s answer: the position constraint's
    /// point and, for an orientation constraint, `log(target⁻¹·R)` of the
    /// lower joint's world rotation `R` (its violation is the length).
    pub(super) limb_ends: Vec<(DVec3, Option<DVec3>)>,
    /// The limbs the problem's structure allows (see [`Model::scan_limbs`]).
    pub(super) candidates: Vec<LimbCandidate>,
    /// The map `candidates` were found with.
    pub(super) scanned_map: Option<HumanoidMap>,
    /// `world` holds the reference pose's forward kinematics (set by
    /// [`Model::prepare`], cleared when [`Model::displace`] moves the
    /// torso).
    pub(super) world_is_reference: bool,
    /// The plans (a bit per candidate) and spine mode that `limbs_only`,
    /// `in_chain`, `needed`, `free` and `shared` were found for.
    pub(super) layout: Option<(u64, SpineMode)>,
}

/// One of [`Model::start`]'s swivel candidates for a limb: its part of
/// Eq. 6, swivel, joint rotations and displacements, and the position
/// constraint's point.
pub(super) struct StartCandidate {
    pub(super) cost: f64,
    pub(super) swivel: f64,
    pub(super) rots: [DQuat; 3],
    pub(super) disp: [DVec3; 3],
    pub(super) point: DVec3,
    /// The lower joint's world rotation as the limb solve composed it.
    pub(super) lower_world: DQuat,
}

/// A limb a problem's structure lets the closed form solve (the numbers
/// of [`LimbPlan`] come per problem).
#[derive(Clone, Copy, Debug)]
pub(super) struct LimbCandidate {
    /// Index in [`LimbId::ALL`].
    pub(super) li: usize,
    pub(super) upper: usize,
    pub(super) middle: usize,
    pub(super) lower: usize,
    pub(super) parent: usize,
    pub(super) chain: [usize; MAX_CHAIN],
    pub(super) len: usize,
    /// The position constraint on the lower joint.
    pub(super) pi: usize,
    /// The orientation constraint on the lower joint.
    pub(super) ori: Option<usize>,
    pub(super) below: bool,
}

impl Model {
    pub(super) fn n(&self) -> usize {
        3 * self.free.len() + if self.shared.is_empty() { 0 } else { 3 } + self.plans.len()
    }

    pub(super) fn shared_offset(&self) -> usize {
        3 * self.free.len()
    }

    pub(super) fn swivel_offset(&self) -> usize {
        self.shared_offset() + if self.shared.is_empty() { 0 } else { 3 }
    }

    /// Residual vector length: regularisation rows then constraint rows.
    pub(super) fn m(&self) -> usize {
        self.obj.n() + self.obj.rows()
    }

    /// Writes the pose for reduced unknowns `y`, evaluates Eq. 6 and fills
    /// `res` (when given). Returns `g` (∞ when a limb solve fails).
    pub(super) fn eval(
        &mut self,
        problem: &IkProblem<'_>,
        y: &[f64],
        res: Option<&mut [f64]>,
    ) -> f64 {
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
    pub(super) fn displace(&mut self, problem: &IkProblem<'_>, y: &[f64]) -> bool {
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
    pub(super) fn write_limb(&mut self, problem: &IkProblem<'_>, k: usize, rots: &[DQuat; 3]) {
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
    pub(super) fn write_limb_displaced(&mut self, k: usize, rots: &[DQuat; 3], disp: &[DVec3; 3]) {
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
    pub(super) fn limb_displacements(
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
    pub(super) fn limb_cost(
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
    pub(super) fn start(&mut self, problem: &IkProblem<'_>, y: &mut [f64]) -> f64 {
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
    pub(super) fn scan_limbs(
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
    pub(super) fn limb_violations(&self, problem: &IkProblem<'_>, out: &mut Vec<f64>) -> bool {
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
    pub(super) fn prepare(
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
        // Which candidates became plans (bit `ci`).
        let mut built = 0u64;
        for ci in 0..self.candidates.len() {
            let c = self.candidates[ci];
            let Some(plan) = self.plan_limb(problem, options, &c) else {
                continue;
            };
            self.consumed[c.pi] = true;
            if let Some(oi) = c.ori {
                self.consumed[oi] = true;
            }
            built |= 1 << ci;
            self.plans.push(plan);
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
        self.lay_out(problem, map, options);
        true
    }

    /// The closed-form plan of candidate `c` for `problem` at the
    /// reference torso (its limb built from the reference pose, the goal
    /// prepared, the swivels to start from); `None` when its constraint is
    /// not a position or the limb cannot be built.
    #[inline]
    fn plan_limb(
        &self,
        problem: &IkProblem<'_>,
        options: &HybridOptions,
        c: &LimbCandidate,
    ) -> Option<LimbPlan> {
        let cs = problem.constraints;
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
        } = *c;
        let ConstraintKind::Position {
            point,
            target_world,
        } = cs[pi].kind()
        else {
            return None;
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
        let limb = build_one_sided(&rp).ok()?;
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
        // elbow(β) = R(a, β − β_ref)·q_ref, so log(q_ref⁻¹·elbow(β)) is
        // (β − β_ref)·q_ref⁻¹a.
        let hinge_axis_middle =
            (problem.reference.rotations[middle].conjugate() * limb.hinge_axis_upper()).normalize();
        Some(LimbPlan {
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
        })
    }

    /// The layout of the reduced unknowns for the plans just made: whether
    /// the limbs alone meet everything (`limbs_only`), the closed-form
    /// chains, the joints a numerical constraint needs, and which slots are
    /// free 3-vectors or take the shared spine vector.
    fn lay_out(&mut self, problem: &IkProblem<'_>, map: &HumanoidMap, options: &HybridOptions) {
        let sk = problem.skeleton;
        let (nj, cs) = (sk.len(), problem.constraints);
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
    }
}
