//! The numerical IK solver of Sec. 5.1 for any tree-structured figure:
//! Eq. 6 over displacement unknowns, minimised by nonlinear conjugate
//! gradients (the paper's choice) or Levenberg–Marquardt.

use nalgebra::{DMatrix, DVector};

use super::cg::{Cg, CgFunction, CgOptions};
use super::lm::{
    LowRank, LowRankScratch, Normal, SizedScratch, damped_descent, damped_descent_with,
    damped_solve_low_rank,
};
use super::objective::Objective;
use super::{IkProblem, IkSolution, IkStatus};
use crate::Error;

/// The minimiser behind [`NumericalSolver`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Backend {
    /// Polak–Ribière nonlinear conjugate gradients with restarts, a
    /// Jacobi (diagonal of `JᵀJ` plus rigidity) preconditioner and a
    /// strong-Wolfe line search (the paper's method, Sec. 5.1).
    ConjugateGradient,
    /// Levenberg–Marquardt on the sum of squares `g = ½·|r|²`: damped
    /// Gauss–Newton steps from the Cholesky factor of `JᵀJ + λ·diag`.
    #[default]
    LevenbergMarquardt,
}

/// Options of the numerical solver; defaults in parentheses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NumericalOptions {
    /// The minimiser (Levenberg–Marquardt: faster at equal accuracy, see
    /// the `ik` benchmark).
    pub backend: Backend,
    /// Iteration limit (CG 5000, LM 200 when left at 0).
    pub max_iterations: usize,
    /// Stop when the gradient's largest component is below this (1e-12).
    pub gradient_tolerance: f64,
    /// Stop when an iteration lowers `g` by less than this fraction of
    /// `g` (1e-10).
    pub relative_tolerance: f64,
    /// A constraint counts as met when its violation is below this
    /// fraction of the length scale (1e-5; radians for orientations).
    pub reached_tolerance: f64,
    /// Stop at the first iterate (the reference pose included) that meets
    /// every constraint and lies inside every joint limit (each limit value
    /// within `reached_tolerance` radians), instead of going on to lower
    /// the objective along
    /// the constraints (off). The answer then meets the goals near the
    /// reference but is not the nearest such pose: this is what the
    /// motion fitter needs (the hybrid solver's closed-form answer is of
    /// the same kind), and it saves most of the iterations, since
    /// Levenberg–Marquardt meets the constraints in two or three steps and
    /// then converges only linearly along them.
    pub stop_when_reached: bool,
}

impl Default for NumericalOptions {
    fn default() -> Self {
        Self {
            backend: Backend::default(),
            max_iterations: 0,
            gradient_tolerance: 1e-12,
            relative_tolerance: 1e-10,
            reached_tolerance: 1e-5,
            stop_when_reached: false,
        }
    }
}

impl NumericalOptions {
    /// Sets the backend.
    #[must_use]
    pub fn backend(mut self, backend: Backend) -> Self {
        self.backend = backend;
        self
    }

    /// Sets whether to stop at the first iterate that meets every
    /// constraint.
    #[must_use]
    pub fn stop_when_reached(mut self, on: bool) -> Self {
        self.stop_when_reached = on;
        self
    }

    /// Sets the iteration limit (0: the backend's default).
    #[must_use]
    pub fn max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }

    fn iteration_limit(&self) -> usize {
        match (self.max_iterations, self.backend) {
            (0, Backend::ConjugateGradient) => 5000,
            (0, Backend::LevenbergMarquardt) => 200,
            (n, _) => n,
        }
    }
}

/// The numerical IK solver (Sec. 5.1), with reusable scratch space: after
/// the first solve of each size it allocates nothing, also when the sizes
/// alternate.
#[derive(Clone, Debug, Default)]
pub struct NumericalSolver {
    options: NumericalOptions,
    obj: Objective,
    x: Vec<f64>,
    grad: Vec<f64>,
    x_trial: Vec<f64>,
    cg: Cg,
    h: DMatrix<f64>,
    m: DMatrix<f64>,
    rhs: DVector<f64>,
    /// Scratch of the low-rank (Woodbury) damped step.
    jac: Vec<f64>,
    jtj_diag: Vec<f64>,
    reg2: Vec<f64>,
    low_rank: LowRankScratch,
    /// The matrices above of the other sizes met so far.
    sized: SizedScratch,
}

impl NumericalSolver {
    /// A solver with the given options.
    #[must_use]
    pub fn new(options: NumericalOptions) -> Self {
        Self {
            options,
            ..Self::default()
        }
    }

    /// The number of unknowns of the last solve: three per active joint
    /// (an ancestor of a constraint) and for the root translation.
    #[must_use]
    pub fn unknowns(&self) -> usize {
        self.obj.n()
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &NumericalOptions {
        &self.options
    }

    /// Solves `problem`, writing the answer into `out`.
    ///
    /// Without constraints the answer is the reference pose, exactly.
    /// Unreachable or conflicting constraints give the least-penalty
    /// compromise with [`IkStatus::Compromise`] and its residuals.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) when the problem does not fit its
    /// skeleton (see [`IkProblem::validate`]).
    pub fn solve(&mut self, problem: &IkProblem<'_>, out: &mut IkSolution) -> Result<(), Error> {
        problem.validate()?;
        self.solve_validated(problem, out);
        Ok(())
    }

    /// [`NumericalSolver::solve`] for a problem already validated.
    pub(crate) fn solve_validated(&mut self, problem: &IkProblem<'_>, out: &mut IkSolution) {
        self.obj.prepare(problem);
        let n = self.obj.n();
        self.x.clear();
        self.x.resize(n, 0.0);
        // Each leaves the objective at the answer and returns Eq. 6 there.
        let (iterations, g) = if n == 0 {
            (0, self.obj.evaluate(problem, &self.x, false))
        } else {
            match self.options.backend {
                Backend::ConjugateGradient => self.run_cg(problem),
                Backend::LevenbergMarquardt => self.run_lm(problem),
            }
        };
        let limit = self.options.iteration_limit();
        out.pose.clone_from(&self.obj.pose);
        self.obj.violations(problem, &mut out.residuals);
        out.objective = g;
        out.iterations = iterations;
        let met = super::all_met(problem, &out.residuals, self.options.reached_tolerance);
        out.status = if iterations >= limit {
            IkStatus::NotConverged
        } else if met {
            IkStatus::Reached
        } else {
            IkStatus::Compromise
        };
    }

    /// Levenberg–Marquardt from `self.x`: the iterations and Eq. 6 at the
    /// answer, where the objective's pose and forward kinematics are left.
    fn run_lm(&mut self, problem: &IkProblem<'_>) -> (usize, f64) {
        let n = self.obj.n();
        let limit = self.options.iteration_limit();
        self.sized.shape_matrix(&mut self.h, n, n);
        self.sized.shape_matrix(&mut self.m, n, n);
        self.sized.shape_vector(&mut self.rhs, n);
        self.grad.resize(n, 0.0);
        self.x_trial.resize(n, 0.0);
        let mut g = self.obj.evaluate(problem, &self.x, true);
        let stop = self.options.stop_when_reached;
        let tol = self.options.reached_tolerance;
        if stop && self.obj.all_met(problem, tol) {
            return (0, g);
        }
        let mut lambda = 1e-3;
        let mut it = 0;
        while it < limit {
            it += 1;
            self.obj.gradient(&self.x, &mut self.grad);
            if self
                .grad
                .iter()
                .all(|v| v.abs() < self.options.gradient_tolerance)
            {
                return (it, g);
            }
            // Met joint limits' rows are 0: only the live rows count.
            let all = self.obj.rows();
            let rows = if self.obj.has_limit_rows() {
                self.obj.live_rows().count()
            } else {
                all
            };
            let accepted = if 2 * rows < n {
                // Few residual rows: the damped step by Woodbury, an
                // rows × rows system instead of n × n.
                self.jac.clear();
                if rows == all {
                    self.jac.extend_from_slice(&self.obj.jac[..all * n]);
                } else {
                    for i in self.obj.live_rows() {
                        self.jac
                            .extend_from_slice(&self.obj.jac[i * n..(i + 1) * n]);
                    }
                }
                self.jtj_diag.clear();
                self.jtj_diag.resize(n, 0.0);
                for row in self.jac.chunks_exact(n) {
                    for (d, j) in self.jtj_diag.iter_mut().zip(row) {
                        *d += j * j;
                    }
                }
                self.reg2.clear();
                self.reg2.extend(self.obj.reg.iter().map(|r| r * r));
                self.sized.shape_matrix(&mut self.low_rank.s, rows, rows);
                self.sized.shape_vector(&mut self.low_rank.w, rows);
                let sys = LowRank {
                    jac: &self.jac,
                    rows,
                    jtj_diag: &self.jtj_diag,
                    reg2: &self.reg2,
                    grad: &self.grad,
                };
                let (scratch, obj) = (&mut self.low_rank, &mut self.obj);
                damped_descent_with(
                    &self.x,
                    &mut self.x_trial,
                    g,
                    &mut lambda,
                    &mut self.rhs,
                    |l, rhs| damped_solve_low_rank(&sys, l, scratch, rhs),
                    |t| obj.evaluate(problem, t, false),
                )
            } else {
                self.build_normal_matrix(n);
                let (obj, x) = (&mut self.obj, &self.x);
                let normal = Normal {
                    h: &self.h,
                    grad: &self.grad,
                    scratch: &mut self.m,
                };
                damped_descent(
                    normal,
                    x,
                    &mut self.x_trial,
                    g,
                    &mut lambda,
                    &mut self.rhs,
                    |t| obj.evaluate(problem, t, false),
                )
            };
            let Some(a) = accepted else {
                // No descent left at machine precision.
                let g = self.obj.evaluate(problem, &self.x, false);
                return (it, g);
            };
            let size = self.x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            std::mem::swap(&mut self.x, &mut self.x_trial);
            // The objective is at the accepted point (its last evaluation):
            // stop there, or evaluate its Jacobian to go on.
            g = a.value;
            if stop && self.obj.all_met(problem, tol) {
                return (it, g);
            }
            if a.decrease <= self.options.relative_tolerance * g.max(1e-300)
                || a.step <= 1e-13 * size
            {
                return (it, g);
            }
            g = self.obj.evaluate(problem, &self.x, true);
        }
        (it, g)
    }

    /// `H = diag(reg²) + JᵀJ` at the current iterate.
    fn build_normal_matrix(&mut self, n: usize) {
        self.h.fill(0.0);
        let rows = self.obj.rows();
        for row in 0..rows {
            if self.obj.r[row] == 0.0
                && self.obj.jac[row * n..(row + 1) * n]
                    .iter()
                    .all(|v| *v == 0.0)
            {
                continue;
            }
            let jrow = &self.obj.jac[row * n..(row + 1) * n];
            for a in 0..n {
                let ja = jrow[a];
                if ja != 0.0 {
                    for (b, jb) in jrow.iter().enumerate().skip(a) {
                        self.h[(a, b)] += ja * jb;
                    }
                }
            }
        }
        for a in 0..n {
            self.h[(a, a)] += self.obj.reg[a] * self.obj.reg[a];
            for b in 0..a {
                self.h[(a, b)] = self.h[(b, a)];
            }
        }
    }

    fn run_cg(&mut self, problem: &IkProblem<'_>) -> (usize, f64) {
        let limit = self.options.iteration_limit();
        let mut f = ObjectiveCg {
            obj: &mut self.obj,
            problem,
        };
        let it = self.cg.minimize(
            &mut f,
            &mut self.x,
            &CgOptions {
                max_iterations: limit,
                gradient_tolerance: self.options.gradient_tolerance,
                relative_tolerance: self.options.relative_tolerance,
            },
        );
        // Leave the objective at the answer.
        let g = self.obj.evaluate(problem, &self.x, false);
        (it, g)
    }
}

/// Eq. 6 as a [`CgFunction`], with the Jacobi preconditioner
/// `P = diag(reg²) + diag(JᵀJ)` at the last evaluated point.
struct ObjectiveCg<'a, 'p> {
    obj: &'a mut Objective,
    problem: &'a IkProblem<'p>,
}

impl CgFunction for ObjectiveCg<'_, '_> {
    fn value_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64 {
        let g = self.obj.evaluate(self.problem, x, true);
        self.obj.gradient(x, grad);
        g
    }

    fn inverse_preconditioner(&mut self, out: &mut [f64]) {
        let n = self.obj.n();
        for (p, r) in out.iter_mut().zip(&self.obj.reg) {
            *p = r * r;
        }
        for row in 0..self.obj.rows() {
            let jrow = &self.obj.jac[row * n..(row + 1) * n];
            for (p, j) in out.iter_mut().zip(jrow) {
                *p += j * j;
            }
        }
        for p in out.iter_mut() {
            *p = if *p > 0.0 { 1.0 / *p } else { 1.0 };
        }
    }
}
