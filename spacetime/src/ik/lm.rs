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
