//! Eq. 6 over displacement unknowns, with its analytic Jacobian.
//!
//! The unknowns are the displacement `x = (v0, v1, …, vn)` from the
//! reference pose (Eq. 5: `p = p0 + v0`, `qᵢ = q0ᵢ·exp(vᵢ)`), restricted to
//! the *active* parameters: the root translation and the rotations of the
//! joints that some constraint depends on (the constrained joints and their
//! ancestors). The others have zero gradient and stay at 0.
//!
//! The objective is kept as a sum of squares `g = ½·|r|²`:
//! `r_reg = √αᵢ·xᵢ` (the root translation divided by the length scale)
//! and `r_c = √(2ωᵢ)·cᵢ` for equalities, `√(2ωᵢ)·min(cᵢ, 0)` for
//! inequalities. Derivatives of a world point `p` attached below joint `k`
//! with respect to `vₖ`: a change `δ` turns joint `k`'s world frame by
//! `ω = Rₖ·J_r(vₖ)·δ` (world), moving `p` by `ω × (p − Xₖ)`.

use glam::{DMat3, DVec3};
use quatmap::{Pose, exp, log, right_jacobian, right_jacobian_inverse, skew};

use super::{ConstraintKind, IkProblem, constraint_violation, met_scale};
use crate::fk::{WorldTransform, forward_kinematics_subset_into};

const NONE: usize = usize::MAX;

/// Reusable scratch for evaluating Eq. 6 and its Jacobian.
#[derive(Clone, Debug, Default)]
pub(crate) struct Objective {
    /// Displacement index (0 = root translation, 1 + i = joint i) of each
    /// active slot.
    pub(crate) slots: Vec<usize>,
    /// Active slot of each displacement index, or NONE.
    slot_of: Vec<usize>,
    pub(crate) pose: Pose,
    /// The joints whose world transforms are read: the constrained
    /// joints and their ancestors, ascending. Forward kinematics computes
    /// only these; the other entries of `world` are stale.
    fk_joints: Vec<usize>,
    fk_mark: Vec<bool>,
    world: Vec<WorldTransform>,
    /// Per joint: local right Jacobian J_r(vᵢ).
    jr: Vec<DMat3>,
    /// Per joint: world-frame map δ ↦ ω, Rᵢ·J_r(vᵢ).
    frames: Vec<DMat3>,
    /// Constraint residuals r_c (after √(2ω)).
    pub(crate) r: Vec<f64>,
    /// Row-major Jacobian of r_c: rows × n.
    pub(crate) jac: Vec<f64>,
    /// The first joint-limit row (the constraints' rows come first).
    limit_rows_from: usize,
    /// Regularisation: per unknown, √α (its residual is `reg·x`).
    pub(crate) reg: Vec<f64>,
    /// The rigidity weights and length scale `reg` was computed from (for
    /// the slots of `key`).
    reg_weights: Vec<f64>,
    reg_scale: f64,
    /// [`IkProblem::structure_key`] of the problem the slots, forward
    /// kinematics joints and rows were set up for (empty: none yet).
    key: Vec<usize>,
}

/// A body point at its world position `p`, on `joint`; `include_self`
/// when it is off the joint's origin (so the joint's own rotation moves
/// it).
#[derive(Clone, Copy, Debug)]
struct AtPoint {
    joint: usize,
    include_self: bool,
    p: DVec3,
}

impl Objective {
    /// Drops the regularisation (every `reg` 0) until the next
    /// [`Objective::prepare`], which computes it again.
    #[cfg(feature = "bench")] // only the global baseline uses it
    pub(crate) fn zero_regularisation(&mut self) {
        self.reg.iter_mut().for_each(|r| *r = 0.0);
        self.reg_weights.clear();
    }

    /// Number of unknowns.
    pub(crate) fn n(&self) -> usize {
        3 * self.slots.len()
    }

    /// Number of constraint residual rows.
    pub(crate) fn rows(&self) -> usize {
        self.r.len()
    }

    /// The rows of the last evaluation that can be non-zero: every
    /// constraint row and the violated joint-limit rows (a met limit's row
    /// is 0 in the residual and the Jacobian, so it adds nothing to a
    /// step).
    pub(crate) fn live_rows(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.r.len()).filter(|&i| i < self.limit_rows_from || self.r[i] != 0.0)
    }

    /// Whether the problem set up has joint-limit rows.
    pub(crate) fn has_limit_rows(&self) -> bool {
        self.limit_rows_from < self.r.len()
    }

    /// Sets up the active parameters for `problem` (no allocation once the
    /// buffers have grown to size). The structural part is kept from the
    /// last problem when their [`IkProblem::structure_key`]s agree; returns
    /// whether it was redone.
    pub(crate) fn prepare(&mut self, problem: &IkProblem<'_>) -> bool {
        let changed = self.key.is_empty() || !problem.has_structure_key(&self.key);
        if changed {
            self.prepare_structure(problem);
            problem.structure_key(&mut self.key);
        }
        let weights = problem.rigidity.weights();
        if changed
            || self.reg_scale.to_bits() != problem.length_scale.to_bits()
            || self.reg_weights.as_slice() != weights
        {
            self.reg.clear();
            for &d in &self.slots {
                let a = weights[d].sqrt();
                let a = if d == 0 { a / problem.length_scale } else { a };
                self.reg.extend([a, a, a]);
            }
            self.reg_weights.clear();
            self.reg_weights.extend_from_slice(weights);
            self.reg_scale = problem.length_scale;
        }
        self.pose.clone_from(problem.reference);
        changed
    }

    /// The part of [`Objective::prepare`] that depends only on the
    /// problem's [`IkProblem::structure_key`].
    fn prepare_structure(&mut self, problem: &IkProblem<'_>) {
        let sk = problem.skeleton;
        let nj = sk.len();
        self.slot_of.clear();
        self.slot_of.resize(nj + 1, NONE);
        let mut any_point = false;
        for c in problem.constraints {
            let (j, moves_with_own_rotation) = match c.kind() {
                ConstraintKind::Orientation { joint, .. } => (*joint, true),
                ConstraintKind::Position { point, .. }
                | ConstraintKind::AbovePlane { point, .. }
                | ConstraintKind::AboveSurface { point, .. }
                | ConstraintKind::BelowHeight { point, .. } => {
                    any_point = true;
                    (point.joint, point.offset_local != DVec3::ZERO)
                }
            };
            if moves_with_own_rotation {
                self.slot_of[1 + j] = 0;
            }
            let mut k = sk.parent(j);
            while let Some(a) = k {
                self.slot_of[1 + a] = 0;
                k = sk.parent(a);
            }
        }
        if any_point {
            self.slot_of[0] = 0;
        }
        // The joints forward kinematics needs, ascending.
        self.fk_mark.clear();
        self.fk_mark.resize(nj, false);
        for c in problem.constraints {
            crate::fk::mark_chain(sk, c.joint(), &mut self.fk_mark);
        }
        self.fk_joints.clear();
        self.fk_joints.extend((0..nj).filter(|&j| self.fk_mark[j]));
        self.slots.clear();
        for d in 0..=nj {
            if self.slot_of[d] != NONE {
                self.slot_of[d] = self.slots.len();
                self.slots.push(d);
            }
        }
        // Sized only: `jr`, `frames` and `jac` are written by
        // `evaluate_posed` with the Jacobian before anything reads them.
        self.jr.resize(nj, DMat3::IDENTITY);
        self.frames.resize(nj, DMat3::IDENTITY);
        self.limit_rows_from = problem
            .constraints
            .iter()
            .map(|c| c.residual_len())
            .sum::<usize>();
        let rows: usize = self.limit_rows_from
            + problem
                .limits
                .iter()
                .filter(|l| self.slot_of[1 + l.joint()] != NONE)
                .map(super::JointLimit::rows)
                .sum::<usize>();
        self.r.clear();
        self.r.resize(rows, 0.0);
        self.jac.resize(rows * self.n(), 0.0);
    }

    /// Writes `m0 ⊕ x` into `self.pose` (joints with `vᵢ = 0` keep their
    /// reference rotation bit for bit) and runs forward kinematics.
    #[cfg(feature = "bench")] // only the global baseline uses it
    pub(crate) fn set_pose(&mut self, problem: &IkProblem<'_>, x: &[f64]) {
        self.write_pose(problem, x);
        self.forward_kinematics(problem);
    }

    /// Writes `m0 ⊕ x` into `self.pose` without forward kinematics.
    fn write_pose(&mut self, problem: &IkProblem<'_>, x: &[f64]) {
        let r = problem.reference;
        for (s, &d) in self.slots.iter().enumerate() {
            let v = DVec3::new(x[3 * s], x[3 * s + 1], x[3 * s + 2]);
            if d == 0 {
                self.pose.root_position = r.root_position + v;
            } else if v == DVec3::ZERO {
                self.pose.rotations[d - 1] = r.rotations[d - 1];
            } else {
                self.pose.rotations[d - 1] = (r.rotations[d - 1] * exp(v)).normalize();
            }
        }
    }

    /// Forward kinematics of `self.pose` (the joints of
    /// [`Objective::fk_joints`]).
    fn forward_kinematics(&mut self, problem: &IkProblem<'_>) {
        forward_kinematics_subset_into(
            problem.skeleton,
            &self.pose,
            problem.translations,
            &self.fk_joints,
            &mut self.world,
        );
    }

    /// The constrained joints and their ancestors, ascending: the joints
    /// whose world transforms the objective reads.
    pub(crate) fn fk_joints(&self) -> &[usize] {
        &self.fk_joints
    }

    /// Evaluates `g(x)` and, when `jacobian`, the constraint Jacobian.
    /// Returns `g`.
    pub(crate) fn evaluate(&mut self, problem: &IkProblem<'_>, x: &[f64], jacobian: bool) -> f64 {
        self.write_pose(problem, x);
        self.evaluate_posed(problem, x, jacobian)
    }

    /// [`Objective::evaluate`] for a caller that has already written the
    /// pose `m0 ⊕ x` into `self.pose` (e.g. from closed-form joint
    /// rotations): runs forward kinematics and evaluates `g(x)`.
    pub(crate) fn evaluate_posed(
        &mut self,
        problem: &IkProblem<'_>,
        x: &[f64],
        jacobian: bool,
    ) -> f64 {
        self.forward_kinematics(problem);
        if jacobian {
            for (s, &d) in self.slots.iter().enumerate() {
                if d > 0 {
                    let v = DVec3::new(x[3 * s], x[3 * s + 1], x[3 * s + 2]);
                    let jr = right_jacobian(v);
                    self.jr[d - 1] = jr;
                    self.frames[d - 1] = DMat3::from_quat(self.world[d - 1].rotation_world) * jr;
                }
            }
            self.jac.iter_mut().for_each(|v| *v = 0.0);
        }
        let mut g = 0.0;
        for (i, xi) in x.iter().enumerate() {
            let r = self.reg[i] * xi;
            g += 0.5 * r * r;
        }
        let row = self.constraint_rows(problem, jacobian);
        let row = self.limit_rows(problem, x, row, jacobian);
        debug_assert_eq!(row, self.r.len());
        g + 0.5 * self.r.iter().map(|r| r * r).sum::<f64>()
    }

    /// The constraints' rows of `r` (and of the Jacobian) from row 0;
    /// returns the next row.
    #[inline]
    fn constraint_rows(&mut self, problem: &IkProblem<'_>, jacobian: bool) -> usize {
        let h = problem.length_scale;
        let sk = problem.skeleton;
        let mut row = 0;
        for c in problem.constraints {
            let sw = (2.0 * c.weight()).sqrt() * c.ease();
            match c.kind() {
                ConstraintKind::Position {
                    point,
                    target_world,
                } => {
                    let at = self.at_point(point.joint, point.offset_local);
                    let e = (at.p - *target_world) / h;
                    for (k, ek) in e.to_array().into_iter().enumerate() {
                        self.r[row + k] = sw * ek;
                    }
                    if jacobian {
                        self.point_rows(sk, at, row, 3, |m| m * (sw / h));
                    }
                    row += 3;
                }
                ConstraintKind::Orientation {
                    joint,
                    target_world,
                } => {
                    let rj = self.world[*joint].rotation_world;
                    let e = log(target_world.conjugate() * rj);
                    for (k, ek) in e.to_array().into_iter().enumerate() {
                        self.r[row + k] = sw * ek;
                    }
                    if jacobian {
                        // de = J_r⁻¹(e)·R_jᵀ·ω_world.
                        let pre = right_jacobian_inverse(e) * DMat3::from_quat(rj.conjugate()) * sw;
                        let mut k = Some(*joint);
                        while let Some(a) = k {
                            let s = self.slot_of[1 + a];
                            if s != NONE {
                                let b = pre * self.frames[a];
                                self.put_block(row, 3, s, b);
                            }
                            k = sk.parent(a);
                        }
                    }
                    row += 3;
                }
                ConstraintKind::AbovePlane {
                    point,
                    normal,
                    distance,
                } => {
                    let at = self.at_point(point.joint, point.offset_local);
                    let cval = (normal.dot(at.p) - distance) / h;
                    self.inequality_row(sk, at, row, (cval, *normal / h), sw, jacobian);
                    row += 1;
                }
                ConstraintKind::AboveSurface { point, surface } => {
                    let at = self.at_point(point.joint, point.offset_local);
                    let cval = (at.p.y - surface.height(at.p.x, at.p.z)) / h;
                    let (gx, gz) = surface.gradient(at.p.x, at.p.z);
                    self.inequality_row(
                        sk,
                        at,
                        row,
                        (cval, DVec3::new(-gx, 1.0, -gz) / h),
                        sw,
                        jacobian,
                    );
                    row += 1;
                }
                ConstraintKind::BelowHeight { point, max_height } => {
                    let at = self.at_point(point.joint, point.offset_local);
                    let cval = (max_height - at.p.y) / h;
                    self.inequality_row(
                        sk,
                        at,
                        row,
                        (cval, DVec3::new(0.0, -1.0, 0.0) / h),
                        sw,
                        jacobian,
                    );
                    row += 1;
                }
            }
        }
        row
    }

    /// The joint limits' rows of `r` (and of the Jacobian) from `row`;
    /// returns the next row.
    #[inline]
    fn limit_rows(
        &mut self,
        problem: &IkProblem<'_>,
        x: &[f64],
        mut row: usize,
        jacobian: bool,
    ) -> usize {
        let n = self.n();
        let mut vals = [(0.0, DVec3::ZERO); 2];
        for l in problem.limits {
            let s = self.slot_of[1 + l.joint()];
            if s == NONE {
                continue;
            }
            let sw = (2.0 * l.weight()).sqrt();
            if let Some(across) = l.displacement_rows() {
                let v = DVec3::new(x[3 * s], x[3 * s + 1], x[3 * s + 2]);
                for b in across {
                    self.r[row] = sw * b.dot(v);
                    if jacobian {
                        for (k, bk) in b.to_array().into_iter().enumerate() {
                            self.jac[row * n + 3 * s + k] = sw * bk;
                        }
                    }
                    row += 1;
                }
                continue;
            }
            let count = l.evaluate(self.pose.rotations[l.joint()], &mut vals);
            for &(cval, g_omega) in &vals[..count] {
                if cval < 0.0 {
                    self.r[row] = sw * cval;
                    if jacobian {
                        // dc/dδ = g_ωᵀ·J_r(v).
                        let gd = self.jr[l.joint()].transpose() * g_omega * sw;
                        for (k, gk) in gd.to_array().into_iter().enumerate() {
                            self.jac[row * n + 3 * s + k] = gk;
                        }
                    }
                } else {
                    self.r[row] = 0.0;
                }
                row += 1;
            }
        }
        row
    }

    fn point_world(&self, joint: usize, offset_local: DVec3) -> DVec3 {
        let w = self.world[joint];
        w.position_world + w.rotation_world * offset_local
    }

    /// A point of `joint` at `offset_local` in its frame, where the
    /// current world transforms put it.
    fn at_point(&self, joint: usize, offset_local: DVec3) -> AtPoint {
        AtPoint {
            joint,
            include_self: offset_local != DVec3::ZERO,
            p: self.point_world(joint, offset_local),
        }
    }

    /// The residual row of an inequality `c ≥ 0` at the point `at`, with
    /// `(c, ∂c/∂p)` its value and gradient: `sw·c` where violated (with
    /// its Jacobian row), else 0.
    fn inequality_row(
        &mut self,
        sk: &crate::Skeleton,
        at: AtPoint,
        row: usize,
        (cval, dc_dp): (f64, DVec3),
        sw: f64,
        jacobian: bool,
    ) {
        if cval < 0.0 {
            self.r[row] = sw * cval;
            if jacobian {
                let grad_row = DMat3::from_cols(dc_dp, DVec3::ZERO, DVec3::ZERO).transpose() * sw;
                self.point_rows(sk, at, row, 1, |m| grad_row * m);
            }
        } else {
            self.r[row] = 0.0;
        }
    }

    /// Fills `nrows` Jacobian rows for the world point `at.p` attached to
    /// `at.joint` (its own rotation moves it when `at.include_self`): for each active ancestor `k`, `map(−[p − Xₖ]×·Fₖ)`, and for
    /// the root translation `map(I)`.
    fn point_rows(
        &mut self,
        sk: &crate::Skeleton,
        at: AtPoint,
        row: usize,
        nrows: usize,
        map: impl Fn(DMat3) -> DMat3,
    ) {
        let AtPoint {
            joint,
            include_self,
            p,
        } = at;
        let mut k = if include_self {
            Some(joint)
        } else {
            sk.parent(joint)
        };
        while let Some(a) = k {
            let s = self.slot_of[1 + a];
            if s != NONE {
                let lever = p - self.world[a].position_world;
                let b = map(-(skew(lever) * self.frames[a]));
                self.put_block(row, nrows, s, b);
            }
            k = sk.parent(a);
        }
        let s = self.slot_of[0];
        if s != NONE {
            self.put_block(row, nrows, s, map(DMat3::IDENTITY));
        }
    }

    /// Writes the first `nrows` rows of the 3×3 block `b` at (row, slot).
    fn put_block(&mut self, row: usize, nrows: usize, slot: usize, b: DMat3) {
        let n = self.n();
        for rr in 0..nrows {
            let base = (row + rr) * n + 3 * slot;
            let rv = b.row(rr);
            self.jac[base] += rv.x;
            self.jac[base + 1] += rv.y;
            self.jac[base + 2] += rv.z;
        }
    }

    /// `grad = diag(reg²)·x + Jᵀ·r` (after `evaluate(.., true)`).
    pub(crate) fn gradient(&self, x: &[f64], grad: &mut [f64]) {
        let n = self.n();
        for i in 0..n {
            grad[i] = self.reg[i] * self.reg[i] * x[i];
        }
        for (row, &r) in self.r.iter().enumerate() {
            if r != 0.0 {
                let jrow = &self.jac[row * n..(row + 1) * n];
                for (g, j) in grad.iter_mut().zip(jrow) {
                    *g += j * r;
                }
            }
        }
    }

    /// Each constraint's violation at the current pose.
    pub(crate) fn violations(&self, problem: &IkProblem<'_>, out: &mut Vec<f64>) {
        out.clear();
        let world = &self.world;
        for c in problem.constraints {
            out.push(constraint_violation(
                c,
                |j, off| world[j].position_world + world[j].rotation_world * off,
                |j| world[j].rotation_world,
            ));
        }
    }

    /// Whether every constraint is met at the current pose: its violation
    /// at most `tol` times the length scale (radians for orientations),
    /// and every joint limit holds ([`Objective::limits_met`]).
    pub(crate) fn all_met(&self, problem: &IkProblem<'_>, tol: f64) -> bool {
        let world = &self.world;
        problem.constraints.iter().all(|c| {
            let v = constraint_violation(
                c,
                |j, off| world[j].position_world + world[j].rotation_world * off,
                |j| world[j].rotation_world,
            );
            v <= tol * met_scale(c, problem)
        }) && self.limits_met(problem, tol)
    }

    /// Whether every joint limit on a joint of this objective holds at
    /// the current pose, each value within `tol` (radians; cosine units
    /// for a swing). A limit on a joint without a slot is not in Eq. 6
    /// and counts as held; so do [`JointLimitKind::Axis`] limits, which
    /// the penalty keeps on the displacement.
    ///
    /// [`JointLimitKind::Axis`]: super::JointLimitKind::Axis
    #[inline]
    pub(crate) fn limits_met(&self, problem: &IkProblem<'_>, tol: f64) -> bool {
        let mut vals = [(0.0, DVec3::ZERO); 2];
        problem.limits.iter().all(|l| {
            if self.slot_of[1 + l.joint()] == NONE {
                return true;
            }
            let count = l.evaluate(self.pose.rotations[l.joint()], &mut vals);
            vals[..count].iter().all(|&(c, _)| c >= -tol)
        })
    }
}
