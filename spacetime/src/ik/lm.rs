//! The damped Gauss–Newton step shared by the Levenberg–Marquardt loops of
//! the numerical and hybrid solvers.

use nalgebra::{DMatrix, DVector};

/// Solves `(H + λ·diag(H))·δ = −g` into `rhs` by Cholesky, with the
/// diagonal floored at 1e-12 so unconstrained directions stay positive
/// definite. `m` is scratch of `H`'s size (kept allocated across calls
/// unless the factorisation fails). Returns false when `H + λ·diag(H)` is
/// not positive definite (the caller then raises λ).
pub(crate) fn damped_solve(
    h: &DMatrix<f64>,
    grad: &[f64],
    lambda: f64,
    m: &mut DMatrix<f64>,
    rhs: &mut DVector<f64>,
) -> bool {
    let n = h.nrows();
    if m.nrows() != n || m.ncols() != n {
        *m = DMatrix::zeros(n, n);
    }
    m.copy_from(h);
    for a in 0..n {
        m[(a, a)] = h[(a, a)].max(1e-12) * (1.0 + lambda);
        rhs[a] = -grad[a];
    }
    let mm = std::mem::replace(m, DMatrix::zeros(0, 0));
    match mm.cholesky() {
        Some(c) => {
            c.solve_mut(rhs);
            *m = c.unpack();
            true
        }
        None => {
            *m = DMatrix::zeros(n, n);
            false
        }
    }
}

/// A Levenberg–Marquardt step that lowered the objective.
pub(crate) struct Accepted {
    /// `g(x) − g(x + δ)`.
    pub(crate) decrease: f64,
    /// `max |δ|`.
    pub(crate) step: f64,
}

/// The damping loop of one Levenberg–Marquardt iteration from `x` (where
/// the objective is `g`, gradient `grad`, normal matrix `h`): raise λ
/// until the damped step lowers `eval`, leaving the accepted point in
/// `x_trial`, and lower λ for the next iteration. `None` when λ passes
/// 1e12 without a decrease (converged at machine precision).
#[allow(clippy::too_many_arguments)]
pub(crate) fn damped_descent(
    h: &DMatrix<f64>,
    grad: &[f64],
    x: &[f64],
    x_trial: &mut [f64],
    g: f64,
    lambda: &mut f64,
    m: &mut DMatrix<f64>,
    rhs: &mut DVector<f64>,
    mut eval: impl FnMut(&[f64]) -> f64,
) -> Option<Accepted> {
    loop {
        if damped_solve(h, grad, *lambda, m, rhs) {
            for ((t, xi), d) in x_trial.iter_mut().zip(x).zip(rhs.iter()) {
                *t = xi + d;
            }
            let gt = eval(x_trial);
            if gt.is_finite() && gt < g {
                *lambda = (*lambda * 0.3).max(1e-12);
                return Some(Accepted {
                    decrease: g - gt,
                    step: rhs.iter().fold(0.0f64, |a, v| a.max(v.abs())),
                });
            }
        }
        *lambda *= 10.0;
        if *lambda > 1e12 {
            return None;
        }
    }
}
