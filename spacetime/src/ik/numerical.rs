//! The numerical IK solver of Sec. 5.1 for any tree-structured figure:
//! Eq. 6 over displacement unknowns, minimised by nonlinear conjugate
//! gradients (the paper's choice) or Levenberg–Marquardt.

use nalgebra::{DMatrix, DVector};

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
}

impl Default for NumericalOptions {
    fn default() -> Self {
        Self {
            backend: Backend::default(),
            max_iterations: 0,
            gradient_tolerance: 1e-12,
            relative_tolerance: 1e-10,
            reached_tolerance: 1e-5,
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
/// the first solve of a given size it allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct NumericalSolver {
    options: NumericalOptions,
    obj: Objective,
    x: Vec<f64>,
    x_trial: Vec<f64>,
    grad: Vec<f64>,
    grad_trial: Vec<f64>,
    dir: Vec<f64>,
    precond: Vec<f64>,
    h: DMatrix<f64>,
    m: DMatrix<f64>,
    rhs: DVector<f64>,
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
    /// [`Error::InvalidArgument`] when the problem does not fit its
    /// skeleton (see [`IkProblem::validate`]).
    pub fn solve(&mut self, problem: &IkProblem<'_>, out: &mut IkSolution) -> Result<(), Error> {
        problem.validate()?;
        self.obj.prepare(problem);
        let n = self.obj.n();
        self.x.clear();
        self.x.resize(n, 0.0);
        let iterations = if n == 0 {
            self.obj.evaluate(problem, &self.x, false);
            0
        } else {
            match self.options.backend {
                Backend::ConjugateGradient => self.run_cg(problem),
                Backend::LevenbergMarquardt => self.run_lm(problem),
            }
        };
        let limit = self.options.iteration_limit();
        let g = self.obj.evaluate(problem, &self.x, false);
        out.pose.clone_from(&self.obj.pose);
        self.obj.violations(problem, &mut out.residuals);
        out.objective = g;
        out.iterations = iterations;
        let tol = self.options.reached_tolerance;
        let met = problem
            .constraints
            .iter()
            .zip(&out.residuals)
            .all(|(c, &r)| {
                let scale = match c.kind() {
                    super::ConstraintKind::Orientation { .. } => 1.0,
                    _ => problem.length_scale,
                };
                r <= tol * scale
            });
        out.status = if iterations >= limit {
            IkStatus::NotConverged
        } else if met {
            IkStatus::Reached
        } else {
            IkStatus::Compromise
        };
        Ok(())
    }

    fn run_lm(&mut self, problem: &IkProblem<'_>) -> usize {
        let n = self.obj.n();
        let limit = self.options.iteration_limit();
        if self.h.nrows() != n {
            self.h = DMatrix::zeros(n, n);
            self.m = DMatrix::zeros(n, n);
            self.rhs = DVector::zeros(n);
        }
        self.grad.resize(n, 0.0);
        self.x_trial.resize(n, 0.0);
        let mut g = self.obj.evaluate(problem, &self.x, true);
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
                return it;
            }
            self.build_normal_matrix(n);
            // Raise λ until the step lowers g.
            loop {
                self.m.copy_from(&self.h);
                for a in 0..n {
                    self.m[(a, a)] *= 1.0 + lambda;
                    self.rhs[a] = -self.grad[a];
                }
                let m = std::mem::replace(&mut self.m, DMatrix::zeros(0, 0));
                let ok = match m.cholesky() {
                    Some(c) => {
                        c.solve_mut(&mut self.rhs);
                        self.m = c.unpack();
                        true
                    }
                    None => {
                        self.m = DMatrix::zeros(n, n);
                        false
                    }
                };
                if ok {
                    for a in 0..n {
                        self.x_trial[a] = self.x[a] + self.rhs[a];
                    }
                    let gt = self.obj.evaluate(problem, &self.x_trial, false);
                    if gt.is_finite() && gt < g {
                        let dec = g - gt;
                        let step = self.rhs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                        let size = self.x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                        std::mem::swap(&mut self.x, &mut self.x_trial);
                        g = self.obj.evaluate(problem, &self.x, true);
                        lambda = (lambda * 0.3).max(1e-12);
                        if dec <= self.options.relative_tolerance * g.max(1e-300)
                            || step <= 1e-13 * size
                        {
                            return it;
                        }
                        break;
                    }
                }
                lambda *= 10.0;
                if lambda > 1e12 {
                    // No descent left at machine precision.
                    self.obj.evaluate(problem, &self.x, true);
                    return it;
                }
            }
        }
        it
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
                    for b in a..n {
                        self.h[(a, b)] += ja * jrow[b];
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

    /// The Jacobi preconditioner `P = diag(reg²) + diag(JᵀJ)` at the
    /// current Jacobian, stored as `1/P`.
    fn update_preconditioner(&mut self) {
        let n = self.obj.n();
        self.precond.clear();
        self.precond
            .extend(self.obj.reg.iter().map(|r| r * r));
        for row in 0..self.obj.rows() {
            let jrow = &self.obj.jac[row * n..(row + 1) * n];
            for (p, j) in self.precond.iter_mut().zip(jrow) {
                *p += j * j;
            }
        }
        for p in &mut self.precond {
            *p = if *p > 0.0 { 1.0 / *p } else { 1.0 };
        }
    }

    fn run_cg(&mut self, problem: &IkProblem<'_>) -> usize {
        let n = self.obj.n();
        let limit = self.options.iteration_limit();
        self.grad.resize(n, 0.0);
        self.grad_trial.resize(n, 0.0);
        self.dir.resize(n, 0.0);
        self.x_trial.resize(n, 0.0);
        let mut g = self.obj.evaluate(problem, &self.x, true);
        self.obj.gradient(&self.x, &mut self.grad);
        self.update_preconditioner();
        for i in 0..n {
            self.dir[i] = -self.precond[i] * self.grad[i];
        }
        let mut alpha_prev = 1.0;
        let mut small_steps = 0;
        let mut it = 0;
        while it < limit {
            it += 1;
            if self.grad.iter().all(|v| v.abs() < self.options.gradient_tolerance) {
                return it;
            }
            let mut slope = dot(&self.grad, &self.dir);
            if slope >= 0.0 {
                // Not a descent direction: restart along −P⁻¹∇g.
                for i in 0..n {
                    self.dir[i] = -self.precond[i] * self.grad[i];
                }
                slope = dot(&self.grad, &self.dir);
            }
            let Some((alpha, g_new)) = self.line_search(problem, g, slope, alpha_prev) else {
                // No decrease along the direction: converged at machine
                // precision.
                self.obj.evaluate(problem, &self.x, true);
                return it;
            };
            // x_trial and grad_trial hold the accepted point.
            std::mem::swap(&mut self.x, &mut self.x_trial);
            let dec = g - g_new;
            g = g_new;
            alpha_prev = alpha;
            // Preconditioned Polak–Ribière+ with the old preconditioner
            // for both terms: β = max(0, g₁ᵀP⁻¹(g₁ − g₀) / g₀ᵀP⁻¹g₀).
            let mut g0g0 = 0.0;
            let mut num = 0.0;
            for i in 0..n {
                g0g0 += self.grad[i] * self.precond[i] * self.grad[i];
                num += self.grad_trial[i] * self.precond[i] * (self.grad_trial[i] - self.grad[i]);
            }
            let restart = it % n.max(1) == 0;
            let beta = if restart || g0g0 == 0.0 {
                0.0
            } else {
                (num / g0g0).max(0.0)
            };
            std::mem::swap(&mut self.grad, &mut self.grad_trial);
            if beta == 0.0 {
                // A restart may refresh the preconditioner.
                self.update_preconditioner();
            }
            for i in 0..n {
                self.dir[i] = -self.precond[i] * self.grad[i] + beta * self.dir[i];
            }
            if dec <= self.options.relative_tolerance * g.max(1e-300) {
                small_steps += 1;
                if small_steps >= 2 {
                    return it;
                }
            } else {
                small_steps = 0;
            }
        }
        it
    }

    /// Strong-Wolfe line search along `self.dir` from `self.x` (Nocedal &
    /// Wright, Alg. 3.5–3.6, with cubic interpolation). On success
    /// `x_trial`/`grad_trial` hold the new point and the result is
    /// `(α, g(x + α·d))`.
    fn line_search(
        &mut self,
        problem: &IkProblem<'_>,
        g0: f64,
        slope0: f64,
        alpha_guess: f64,
    ) -> Option<(f64, f64)> {
        const C1: f64 = 1e-4;
        const C2: f64 = 0.1;
        let mut a_prev = 0.0;
        let mut g_prev = g0;
        let mut s_prev = slope0;
        let mut a = alpha_guess.clamp(1e-12, 1e6);
        for i in 0..30 {
            let (ga, sa) = self.eval_along(problem, a);
            if !ga.is_finite() || ga > g0 + C1 * a * slope0 || (i > 0 && ga >= g_prev) {
                return self.zoom(problem, g0, slope0, a_prev, g_prev, s_prev, a, ga, sa);
            }
            if sa.abs() <= -C2 * slope0 {
                return Some((a, ga));
            }
            if sa >= 0.0 {
                return self.zoom(problem, g0, slope0, a, ga, sa, a_prev, g_prev, s_prev);
            }
            a_prev = a;
            g_prev = ga;
            s_prev = sa;
            a *= 2.0;
        }
        None
    }

    #[allow(clippy::too_many_arguments)]
    fn zoom(
        &mut self,
        problem: &IkProblem<'_>,
        g0: f64,
        slope0: f64,
        mut lo: f64,
        mut g_lo: f64,
        mut s_lo: f64,
        mut hi: f64,
        mut g_hi: f64,
        mut s_hi: f64,
    ) -> Option<(f64, f64)> {
        const C1: f64 = 1e-4;
        const C2: f64 = 0.1;
        for _ in 0..40 {
            let a = cubic_min(lo, g_lo, s_lo, hi, g_hi, s_hi);
            let (ga, sa) = self.eval_along(problem, a);
            if !ga.is_finite() || ga > g0 + C1 * a * slope0 || ga >= g_lo {
                hi = a;
                g_hi = ga;
                s_hi = sa;
            } else {
                if sa.abs() <= -C2 * slope0 {
                    return Some((a, ga));
                }
                if sa * (hi - lo) >= 0.0 {
                    hi = lo;
                    g_hi = g_lo;
                    s_hi = s_lo;
                }
                lo = a;
                g_lo = ga;
                s_lo = sa;
            }
            if (hi - lo).abs() < 1e-16 * lo.abs().max(1e-300) {
                break;
            }
        }
        if g_lo < g0 {
            let (ga, _) = self.eval_along(problem, lo);
            Some((lo, ga))
        } else {
            None
        }
    }

    /// `g` and its slope along `dir` at `x + a·dir`; leaves the point and
    /// gradient in `x_trial`, `grad_trial`.
    fn eval_along(&mut self, problem: &IkProblem<'_>, a: f64) -> (f64, f64) {
        for i in 0..self.x.len() {
            self.x_trial[i] = self.x[i] + a * self.dir[i];
        }
        let g = self.obj.evaluate(problem, &self.x_trial, true);
        self.obj.gradient(&self.x_trial, &mut self.grad_trial);
        (g, dot(&self.grad_trial, &self.dir))
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The minimiser of the cubic through `(a, fa, sa)` and `(b, fb, sb)`,
/// safeguarded into the middle 80 % of the interval (bisection when the
/// cubic has no minimum there).
fn cubic_min(a: f64, fa: f64, sa: f64, b: f64, fb: f64, sb: f64) -> f64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let d1 = sa + sb - 3.0 * (fa - fb) / (a - b);
    let disc = d1 * d1 - sa * sb;
    let mut t = 0.5 * (a + b);
    if disc >= 0.0 && fb.is_finite() && sb.is_finite() {
        let d2 = (b - a).signum() * disc.sqrt();
        let den = sb - sa + 2.0 * d2;
        if den != 0.0 {
            let c = b - (b - a) * (sb + d2 - d1) / den;
            if c.is_finite() {
                t = c;
            }
        }
    }
    let margin = 0.1 * (hi - lo);
    t.clamp(lo + margin, hi - margin)
}
