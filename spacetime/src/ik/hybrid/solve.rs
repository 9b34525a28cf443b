//! The solver: closed-form limbs at the reference torso, else
//! Levenberg–Marquardt over the reduced unknowns.

use glam::DVec3;
use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, DVector, DVectorView, DVectorViewMut};
use quatmap::{exp, right_jacobian};

use crate::fk::WorldTransform;
use crate::ik::lm::{Normal, SizedScratch, damped_descent};
use crate::ik::{IkProblem, IkSolution, IkStatus, NumericalSolver};
use crate::{Error, HumanoidMap};

use super::NONE;
use super::model::Model;
use super::options::{HybridOptions, SpineMode};
use super::plan::copy_pose;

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
    /// axis, so [`JointLimitKind::Axis`](crate::ik::JointLimitKind::Axis)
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
    /// An argument error ([`Error::is_argument`]) when the problem does not fit its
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
        crate::ik::all_met(problem, &out.residuals, self.options.reached_tolerance)
    }

    /// [`HybridSolver::fill_violations`] right after [`Model::start`],
    /// from the limb solutions when the limbs meet every constraint.
    fn fill_start_violations(&self, problem: &IkProblem<'_>, out: &mut IkSolution) -> bool {
        if !self.model.limb_violations(problem, &mut out.residuals) {
            // `start` evaluated Eq. 6 there: its forward kinematics stands.
            self.model.obj.violations(problem, &mut out.residuals);
        }
        crate::ik::all_met(problem, &out.residuals, self.options.reached_tolerance)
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

// The tests reach into the solver (its model, unknowns and Jacobian).
#[cfg(test)]
#[path = "tests.rs"]
mod tests;
