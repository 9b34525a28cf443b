//! The damped Gauss–Newton step shared by the Levenberg–Marquardt loops of
//! the numerical and hybrid solvers.

use nalgebra::{DMatrix, DVector};

/// Dense matrices and vectors of the sizes used so far, kept for reuse: a
/// solver whose problems alternate between sizes (one foot planted, then
/// two) allocates each size once instead of at every switch. At most
/// [`SizedScratch::MAX_SPARE`] spares of each kind are kept.
#[derive(Clone, Debug, Default)]
pub(crate) struct SizedScratch {
    matrices: Vec<DMatrix<f64>>,
    vectors: Vec<DVector<f64>>,
}

impl SizedScratch {
    /// The most spare matrices (and vectors) kept.
    pub(crate) const MAX_SPARE: usize = 16;

    /// Makes `m` `rows × cols` (contents unspecified): a spare of that
    /// shape if there is one, else zeros; the one it was becomes a spare.
    pub(crate) fn shape_matrix(&mut self, m: &mut DMatrix<f64>, rows: usize, cols: usize) {
        if m.shape() == (rows, cols) {
            return;
        }
        let fresh = match self.matrices.iter().position(|x| x.shape() == (rows, cols)) {
            Some(i) => self.matrices.swap_remove(i),
            None => DMatrix::zeros(rows, cols),
        };
        let old = std::mem::replace(m, fresh);
        keep(&mut self.matrices, old, |x| x.is_empty());
    }

    /// Makes `v` of length `len` (contents unspecified), as
    /// [`SizedScratch::shape_matrix`].
    pub(crate) fn shape_vector(&mut self, v: &mut DVector<f64>, len: usize) {
        if v.len() == len {
            return;
        }
        let fresh = match self.vectors.iter().position(|x| x.len() == len) {
            Some(i) => self.vectors.swap_remove(i),
            None => DVector::zeros(len),
        };
        let old = std::mem::replace(v, fresh);
        keep(&mut self.vectors, old, |x| x.is_empty());
    }
}

/// Keeps `old` among `spare` unless it holds nothing, dropping a spare
/// when there are [`SizedScratch::MAX_SPARE`].
fn keep<T>(spare: &mut Vec<T>, old: T, empty: impl Fn(&T) -> bool) {
    if empty(&old) {
        return;
    }
    if spare.capacity() == 0 {
        spare.reserve_exact(SizedScratch::MAX_SPARE);
    }
    if spare.len() >= SizedScratch::MAX_SPARE {
        spare.swap_remove(0);
    }
    spare.push(old);
}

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

/// The system of [`damped_solve_low_rank`]: `rows` residual rows of the
/// row-major Jacobian `jac` (`rows × n`), `jtj_diag = diag(JᵀJ)`, the
/// regularisation's `reg²` and the gradient `g`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LowRank<'a> {
    pub(crate) jac: &'a [f64],
    pub(crate) rows: usize,
    pub(crate) jtj_diag: &'a [f64],
    pub(crate) reg2: &'a [f64],
    pub(crate) grad: &'a [f64],
}

/// Scratch of [`damped_solve_low_rank`], kept across calls: the small
/// system `S` (`rows × rows`, shaped by the caller), `w` (`rows`), `Λ⁻¹`
/// and the rows of `JΛ⁻¹`.
#[derive(Clone, Debug)]
pub(crate) struct LowRankScratch {
    pub(crate) s: DMatrix<f64>,
    pub(crate) w: DVector<f64>,
    lam: Vec<f64>,
    scaled: Vec<f64>,
}

impl Default for LowRankScratch {
    fn default() -> Self {
        LowRankScratch {
            s: DMatrix::zeros(0, 0),
            w: DVector::zeros(0),
            lam: Vec::new(),
            scaled: Vec::new(),
        }
    }
}

/// The damped step of [`damped_solve`] for `H = JᵀJ + diag(reg²)` with
/// few residual rows (`m`, row-major `jac`, `m × n`) against many unknowns
/// (`n`), by the Woodbury identity: with `Λ = diag(M) − diag(JᵀJ)` (the
/// damped diagonal less the rows' share, `M` as in [`damped_solve`]),
///
/// `(JᵀJ + Λ)⁻¹ g = Λ⁻¹g − Λ⁻¹Jᵀ (I + J Λ⁻¹ Jᵀ)⁻¹ J Λ⁻¹ g`,
///
/// an `m × m` Cholesky instead of an `n × n` one ([`LowRank`] holds `J`,
/// `diag(JᵀJ)`, `reg²` and `g`). Returns false
/// when a `Λ` entry is not positive or the small system is not positive
/// definite (the caller then damps more).
pub(crate) fn damped_solve_low_rank(
    sys: &LowRank<'_>,
    lambda: f64,
    scratch: &mut LowRankScratch,
    rhs: &mut DVector<f64>,
) -> bool {
    let LowRank {
        jac,
        rows: m_rows,
        jtj_diag,
        reg2,
        grad,
    } = *sys;
    let LowRankScratch { s, w, lam, scaled } = scratch;
    let n = grad.len();
    // `lam` holds Λ⁻¹: one division per unknown, none in the m² products.
    lam.clear();
    for a in 0..n {
        let h = jtj_diag[a] + reg2[a];
        let l = h.max(1e-12) * (1.0 + lambda) - jtj_diag[a];
        if !(l > 0.0 && l.is_finite()) {
            return false;
        }
        lam.push(1.0 / l);
    }
    if s.nrows() != m_rows {
        *s = DMatrix::zeros(m_rows, m_rows);
        *w = DVector::zeros(m_rows);
    }
    // u = Λ⁻¹ g (kept in rhs), w = J u, S = I + J Λ⁻¹ Jᵀ.
    for a in 0..n {
        rhs[a] = grad[a] * lam[a];
    }
    // Rows of J Λ⁻¹, so each entry of S is one plain dot product.
    scaled.clear();
    scaled.extend(
        jac[..m_rows * n]
            .chunks_exact(n)
            .flat_map(|row| row.iter().zip(lam.iter()).map(|(j, l)| j * l)),
    );
    for i in 0..m_rows {
        let si = &scaled[i * n..(i + 1) * n];
        w[i] = dot(si, grad);
        for k in 0..=i {
            let mut v = dot(si, &jac[k * n..(k + 1) * n]);
            if i == k {
                v += 1.0;
            }
            s[(i, k)] = v;
            s[(k, i)] = v;
        }
    }
    let small = std::mem::replace(s, DMatrix::zeros(0, 0));
    let Some(c) = small.cholesky() else {
        *s = DMatrix::zeros(m_rows, m_rows);
        return false;
    };
    c.solve_mut(w);
    *s = c.unpack();
    // d = −(u − Λ⁻¹ Jᵀ z), z = w.
    // Jᵀz row by row into the (no longer needed) scaled rows' first n.
    if scaled.len() < n {
        scaled.resize(n, 0.0);
    }
    let jtz = &mut scaled[..n];
    jtz.fill(0.0);
    for (row, &z) in jac[..m_rows * n].chunks_exact(n).zip(w.iter()) {
        for (t, j) in jtz.iter_mut().zip(row) {
            *t += j * z;
        }
    }
    for a in 0..n {
        rhs[a] = -(rhs[a] - jtz[a] * lam[a]);
    }
    rhs.iter().all(|v| v.is_finite())
}

/// `Σ aᵢ·bᵢ` with four running sums (the additions of one sum would wait
/// on each other).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (a4, a1) = a.split_at(a.len() - a.len() % 4);
    let mut acc = [0.0; 4];
    for (x, y) in a4.chunks_exact(4).zip(b.chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in a1.iter().zip(&b[a4.len()..]) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// A Levenberg–Marquardt step that lowered the objective.
pub(crate) struct Accepted {
    /// `g(x) − g(x + δ)`.
    pub(crate) decrease: f64,
    /// `g(x + δ)` (the last `eval`, so an objective that keeps state is at
    /// the accepted point).
    pub(crate) value: f64,
    /// `max |δ|`.
    pub(crate) step: f64,
}

/// The damping loop of one Levenberg–Marquardt iteration from `x` (where
/// the objective is `g`, gradient `grad`, normal matrix `h`): raise λ
/// until the damped step lowers `eval`, leaving the accepted point in
/// `x_trial`, and lower λ for the next iteration. `None` when λ passes
/// 1e12 without a decrease (converged at machine precision).
/// [`damped_descent`] with the damped step given by `solve(λ, rhs)`
/// (true when it wrote the step into `rhs`).
pub(crate) fn damped_descent_with(
    x: &[f64],
    x_trial: &mut [f64],
    g: f64,
    lambda: &mut f64,
    rhs: &mut DVector<f64>,
    mut solve: impl FnMut(f64, &mut DVector<f64>) -> bool,
    mut eval: impl FnMut(&[f64]) -> f64,
) -> Option<Accepted> {
    loop {
        if solve(*lambda, rhs) {
            for ((t, xi), d) in x_trial.iter_mut().zip(x).zip(rhs.iter()) {
                *t = xi + d;
            }
            let gt = eval(x_trial);
            if gt.is_finite() && gt < g {
                *lambda = (*lambda * 0.3).max(1e-12);
                return Some(Accepted {
                    decrease: g - gt,
                    value: gt,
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

pub(crate) fn damped_descent(
    normal: Normal<'_>,
    x: &[f64],
    x_trial: &mut [f64],
    g: f64,
    lambda: &mut f64,
    rhs: &mut DVector<f64>,
    eval: impl FnMut(&[f64]) -> f64,
) -> Option<Accepted> {
    let Normal { h, grad, scratch } = normal;
    damped_descent_with(
        x,
        x_trial,
        g,
        lambda,
        rhs,
        |l, rhs| damped_solve(h, grad, l, scratch, rhs),
        eval,
    )
}

/// The normal equations of [`damped_descent`]: `H`, the gradient `g` and
/// scratch of `H`'s size for [`damped_solve`].
pub(crate) struct Normal<'a> {
    pub(crate) h: &'a DMatrix<f64>,
    pub(crate) grad: &'a [f64],
    pub(crate) scratch: &'a mut DMatrix<f64>,
}
