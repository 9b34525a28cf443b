//! Preconditioned nonlinear conjugate gradients (Polak–Ribière+) with a
//! strong-Wolfe line search (Nocedal & Wright, Alg. 3.5–3.6), the
//! minimiser of Sec. 5.1, shared by the IK solver and the global
//! spacetime baseline.

/// A smooth function to minimise.
pub(crate) trait CgFunction {
    /// `f(x)`, writing `∇f(x)` into `grad`.
    fn value_gradient(&mut self, x: &[f64], grad: &mut [f64]) -> f64;
    /// The inverse diagonal preconditioner at the last evaluated point
    /// (all ones for none).
    fn inverse_preconditioner(&mut self, out: &mut [f64]);
    /// Asked after each accepted iteration (`iteration` from 1) at the new
    /// `x`: true stops the minimiser there. Never, by default.
    fn should_stop(&mut self, _x: &[f64], _iteration: usize) -> bool {
        false
    }
}

/// Stopping rules.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CgOptions {
    pub(crate) max_iterations: usize,
    /// Stop when every gradient component is below this.
    pub(crate) gradient_tolerance: f64,
    /// Stop after two iterations in a row that lower `f` by less than this
    /// fraction of `f`.
    pub(crate) relative_tolerance: f64,
}

/// Reusable scratch of the minimiser.
#[derive(Clone, Debug, Default)]
pub(crate) struct Cg {
    grad: Vec<f64>,
    grad_trial: Vec<f64>,
    x_trial: Vec<f64>,
    dir: Vec<f64>,
    precond: Vec<f64>,
}

impl Cg {
    /// Minimises `f` from `x` (updated in place); returns the iterations.
    pub(crate) fn minimize(
        &mut self,
        f: &mut impl CgFunction,
        x: &mut Vec<f64>,
        o: &CgOptions,
    ) -> usize {
        let n = x.len();
        for v in [
            &mut self.grad,
            &mut self.grad_trial,
            &mut self.x_trial,
            &mut self.dir,
            &mut self.precond,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        if n == 0 {
            return 0;
        }
        let mut g = f.value_gradient(x, &mut self.grad);
        f.inverse_preconditioner(&mut self.precond);
        for i in 0..n {
            self.dir[i] = -self.precond[i] * self.grad[i];
        }
        let mut alpha_prev = 1.0;
        let mut small_steps = 0;
        let mut it = 0;
        while it < o.max_iterations {
            it += 1;
            if self.grad.iter().all(|v| v.abs() < o.gradient_tolerance) {
                return it;
            }
            let mut slope = dot(&self.grad, &self.dir);
            if slope >= 0.0 {
                // Not a descent direction: restart along −P⁻¹∇f.
                for i in 0..n {
                    self.dir[i] = -self.precond[i] * self.grad[i];
                }
                slope = dot(&self.grad, &self.dir);
            }
            let Some((alpha, g_new)) = self.line_search(f, x, g, slope, alpha_prev) else {
                // No decrease along the direction: converged at machine
                // precision.
                return it;
            };
            std::mem::swap(x, &mut self.x_trial);
            let dec = g - g_new;
            g = g_new;
            alpha_prev = alpha;
            // β = max(0, g₁ᵀP⁻¹(g₁ − g₀) / g₀ᵀP⁻¹g₀), restarting every n.
            let mut g0g0 = 0.0;
            let mut num = 0.0;
            for i in 0..n {
                g0g0 += self.grad[i] * self.precond[i] * self.grad[i];
                num += self.grad_trial[i] * self.precond[i] * (self.grad_trial[i] - self.grad[i]);
            }
            let restart = it % n == 0;
            let beta = if restart || g0g0 == 0.0 {
                0.0
            } else {
                (num / g0g0).max(0.0)
            };
            std::mem::swap(&mut self.grad, &mut self.grad_trial);
            if beta == 0.0 {
                // A restart refreshes the preconditioner (f was last
                // evaluated at the accepted point).
                f.inverse_preconditioner(&mut self.precond);
            }
            for i in 0..n {
                self.dir[i] = -self.precond[i] * self.grad[i] + beta * self.dir[i];
            }
            if f.should_stop(x, it) {
                return it;
            }
            if dec <= o.relative_tolerance * g.abs().max(1e-300) {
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

    /// On success `x_trial`/`grad_trial` hold the accepted point and the
    /// result is `(α, f(x + α·d))`; the last evaluation of `f` is there.
    fn line_search(
        &mut self,
        f: &mut impl CgFunction,
        x: &[f64],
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
            let (ga, sa) = self.eval_along(f, x, a);
            if !ga.is_finite() || ga > g0 + C1 * a * slope0 || (i > 0 && ga >= g_prev) {
                return self.zoom(f, x, g0, slope0, [a_prev, g_prev, s_prev], [a, ga, sa]);
            }
            if sa.abs() <= -C2 * slope0 {
                return Some((a, ga));
            }
            if sa >= 0.0 {
                return self.zoom(f, x, g0, slope0, [a, ga, sa], [a_prev, g_prev, s_prev]);
            }
            a_prev = a;
            g_prev = ga;
            s_prev = sa;
            a *= 2.0;
        }
        None
    }

    /// Zoom between `lo` and `hi`, each `[α, f, slope]`.
    fn zoom(
        &mut self,
        f: &mut impl CgFunction,
        x: &[f64],
        g0: f64,
        slope0: f64,
        mut lo: [f64; 3],
        mut hi: [f64; 3],
    ) -> Option<(f64, f64)> {
        const C1: f64 = 1e-4;
        const C2: f64 = 0.1;
        for _ in 0..40 {
            let a = cubic_min(lo, hi);
            let (ga, sa) = self.eval_along(f, x, a);
            if !ga.is_finite() || ga > g0 + C1 * a * slope0 || ga >= lo[1] {
                hi = [a, ga, sa];
            } else {
                if sa.abs() <= -C2 * slope0 {
                    return Some((a, ga));
                }
                if sa * (hi[0] - lo[0]) >= 0.0 {
                    hi = lo;
                }
                lo = [a, ga, sa];
            }
            if (hi[0] - lo[0]).abs() < 1e-16 * lo[0].abs().max(1e-300) {
                break;
            }
        }
        if lo[1] < g0 && lo[0] > 0.0 {
            let (ga, _) = self.eval_along(f, x, lo[0]);
            Some((lo[0], ga))
        } else {
            None
        }
    }

    fn eval_along(&mut self, f: &mut impl CgFunction, x: &[f64], a: f64) -> (f64, f64) {
        for ((t, xi), di) in self.x_trial.iter_mut().zip(x).zip(&self.dir) {
            *t = xi + a * di;
        }
        let g = f.value_gradient(&self.x_trial, &mut self.grad_trial);
        (g, dot(&self.grad_trial, &self.dir))
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The minimiser of the cubic through `[a, fa, sa]` and `[b, fb, sb]`,
/// kept in the middle 80 % of the interval (bisection when the cubic has no
/// usable minimum).
fn cubic_min([a, fa, sa]: [f64; 3], [b, fb, sb]: [f64; 3]) -> f64 {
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
