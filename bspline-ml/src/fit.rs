//! Single-level local least-squares fit (Lee & Shin 1999, Eq. 2).

use crate::uniform::{Mode, combine};
use crate::{Domain, Error, Knots, UniformSpline, cubic_basis};

/// Reusable memory for [`UniformSpline::fit_with`] and
/// [`Multilevel::fit_with`](crate::Multilevel::fit_with).
///
/// Holds the Eq. 2 denominators, the per-point interval and basis weights
/// and the multilevel residuals. Reusing one scratch across fits makes the
/// per-point work allocation-free; buffers only grow.
#[derive(Debug, Clone, Default)]
pub struct FitScratch {
    pub(crate) den: Vec<f64>,
    pub(crate) spans: Vec<usize>,
    pub(crate) weights: Vec<[f64; 4]>,
    pub(crate) residual: Vec<f64>,
}

impl FitScratch {
    /// An empty scratch.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }
}

impl UniformSpline {
    /// Fits the knots to scattered data by Eq. 2 (allocates a scratch; see
    /// [`fit_with`](Self::fit_with)).
    ///
    /// # Errors
    ///
    /// As [`fit_with`](Self::fit_with).
    pub fn fit(knots: Knots, dim: usize, params: &[f64], values: &[f64]) -> Result<Self, Error> {
        Self::fit_with(knots, dim, params, values, &mut FitScratch::new())
    }

    /// Fits the knots to scattered data `(t_i, x_i)` by the local
    /// least-squares rule of Eq. 2 (Lee, Wolberg & Shin 1997):
    ///
    /// ```text
    /// b_j = Σ_{i∈P_j} ω_ij² β_ij / Σ_{i∈P_j} ω_ij²,   β_ij = ω_ij x_i / Σ_k B_k(u_i − ⌊u_i⌋)²
    /// ω_ij = B_{j+1−⌊u_i⌋}(u_i − ⌊u_i⌋),             P_j = { i : j − 2 ≤ u_i < j + 2 }
    /// ```
    ///
    /// with `u_i = (t_i − t0)/s`. A control point with an empty proximity set
    /// (or zero total weight) is **zero**, so the fit is local: a point at
    /// `t` enters only `b_{i−1} … b_{i+2}` (`i = ⌊u⌋`) and so changes the
    /// spline only on `u ∈ (i − 3, i + 4)`, within 4 spacings of `t`. Parameters may be
    /// non-integer and repeated; a point at the knot range's end belongs to
    /// the last interval. `params[i]` is in frames; row `i` of `values`
    /// (stride `dim`) is `x_i`. All components are fitted in one pass with
    /// the same weights; each component's result is bitwise the one a
    /// one-dimensional fit of that component gives.
    ///
    /// # Errors
    ///
    /// [`Error::ZeroDimension`], [`Error::LengthMismatch`],
    /// [`Error::NonFiniteParam`], [`Error::NonFiniteValue`],
    /// [`Error::ParamOutOfDomain`] (outside the knots' [`Domain`]).
    pub fn fit_with(
        knots: Knots,
        dim: usize,
        params: &[f64],
        values: &[f64],
        scratch: &mut FitScratch,
    ) -> Result<Self, Error> {
        validate(knots.domain(), dim, params, values)?;
        let mut control = Vec::new();
        fit_level(&knots, dim, params, values, &mut control, scratch);
        Ok(Self::from_parts(knots, dim, control))
    }

    /// Refits this spline (same knots and dimension) to new data, reusing its
    /// control-point buffer: with a warm `scratch`, no allocation at all.
    ///
    /// # Errors
    ///
    /// As [`fit_with`](Self::fit_with).
    pub fn refit_with(
        &mut self,
        params: &[f64],
        values: &[f64],
        scratch: &mut FitScratch,
    ) -> Result<(), Error> {
        let knots = *self.knots();
        let dim = self.dim();
        validate(knots.domain(), dim, params, values)?;
        fit_level(&knots, dim, params, values, self.control_mut(), scratch);
        Ok(())
    }
}

impl UniformSpline {
    /// Eq. 2 for the control points of index `controls` only: recomputes
    /// them from the data and leaves every other control point as it is.
    ///
    /// Each control point of Eq. 2 depends only on the points in its
    /// proximity set (parameters within two knot spacings), so after the
    /// data changed at some points only the four control points around
    /// each of them need recomputing. They come out bit for bit as
    /// [`fit_with`](Self::fit_with) on the same data computes them (the
    /// same sums in the same order).
    ///
    /// # Errors
    ///
    /// As [`fit_with`](Self::fit_with); also [`Error::LengthMismatch`]
    /// when `controls` reaches past the control points (with `expected`
    /// the control-point count).
    pub fn refit_controls_with(
        &mut self,
        params: &[f64],
        values: &[f64],
        controls: std::ops::Range<usize>,
        scratch: &mut FitScratch,
    ) -> Result<(), Error> {
        let knots = *self.knots();
        let dim = self.dim();
        let m = knots.control_count();
        // Only the points that reach `controls` are read (found by binary
        // search when the parameters ascend, as frames do) and checked.
        // Ascending (so no NaN) with finite ends inside the domain: every
        // parameter is finite and inside, and the points reaching
        // `controls` are one run.
        let fast = params.is_sorted()
            && params.len().checked_mul(dim) == Some(values.len())
            && params.first().is_none_or(|&t| knots.domain().contains(t))
            && params.last().is_none_or(|&t| knots.domain().contains(t));
        let (first, last) = if fast {
            let (lo, hi) = (controls.start, controls.end);
            let first = params.partition_point(|&t| knots.locate(t).0 + 4 <= lo);
            let last = params.partition_point(|&t| knots.locate(t).0 < hi);
            (first.min(last), last)
        } else {
            (0, params.len())
        };
        if fast {
            validate(
                knots.domain(),
                dim,
                &params[first..last],
                &values[first * dim..last * dim],
            )?;
        } else {
            validate(knots.domain(), dim, params, values)?;
        }
        if controls.end > m || controls.start > controls.end {
            return Err(Error::LengthMismatch {
                params: controls.end,
                dim: 1,
                expected: m,
                got: controls.end,
            });
        }
        let (lo, hi) = (controls.start, controls.end);
        let control = self.control_mut();
        control[lo * dim..hi * dim].fill(0.0);
        let den = &mut scratch.den;
        den.clear();
        den.resize(hi - lo, 0.0);
        for (&t, x) in params[first..last]
            .iter()
            .zip(values[first * dim..last * dim].chunks_exact(dim))
        {
            let (i, u) = knots.locate(t);
            if i + 4 <= lo || i >= hi {
                continue;
            }
            let w = cubic_basis(u);
            // As in `fit_located`, term for term.
            let sum_sq = w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3];
            for (k, &wk) in w.iter().enumerate() {
                let j = i + k;
                if j < lo || j >= hi {
                    continue;
                }
                let w2 = wk * wk;
                let coef = w2 * wk / sum_sq;
                den[j - lo] += w2;
                let row = &mut control[j * dim..(j + 1) * dim];
                for (b, &xc) in row.iter_mut().zip(x) {
                    *b += coef * xc;
                }
            }
        }
        for (row, &dj) in control[lo * dim..hi * dim]
            .chunks_exact_mut(dim)
            .zip(den.iter())
        {
            if dj > 0.0 {
                let inv = 1.0 / dj;
                for b in row {
                    *b *= inv;
                }
            }
        }
        Ok(())
    }
}

/// Checks the scattered data once at the boundary.
pub(crate) fn validate(
    domain: Domain,
    dim: usize,
    params: &[f64],
    values: &[f64],
) -> Result<(), Error> {
    if dim == 0 {
        return Err(Error::ZeroDimension);
    }
    let expected = params.len().checked_mul(dim);
    if expected != Some(values.len()) {
        return Err(Error::LengthMismatch {
            params: params.len(),
            dim,
            expected: expected.unwrap_or(usize::MAX),
            got: values.len(),
        });
    }
    for (index, &t) in params.iter().enumerate() {
        if !t.is_finite() {
            return Err(Error::NonFiniteParam { index, value: t });
        }
        if !domain.contains(t) {
            return Err(Error::ParamOutOfDomain {
                index,
                value: t,
                t0: domain.t0(),
                t1: domain.t1(),
            });
        }
    }
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFiniteValue {
            index: k / dim,
            component: k % dim,
            value: values[k],
        });
    }
    Ok(())
}

/// Locates every point on `knots` and stores its interval and basis weights
/// in the scratch.
pub(crate) fn locate_all(knots: &Knots, params: &[f64], scratch: &mut FitScratch) {
    scratch.spans.clear();
    scratch.weights.clear();
    for &t in params {
        let (i, u) = knots.locate(t);
        scratch.spans.push(i);
        scratch.weights.push(cubic_basis(u));
    }
}

/// Eq. 2 on validated data; `control` is resized to `(n + 3)·dim`.
pub(crate) fn fit_level(
    knots: &Knots,
    dim: usize,
    params: &[f64],
    values: &[f64],
    control: &mut Vec<f64>,
    scratch: &mut FitScratch,
) {
    locate_all(knots, params, scratch);
    fit_located(knots, dim, values, control, scratch);
}

/// Eq. 2 from the located points in `scratch.spans` / `scratch.weights`.
pub(crate) fn fit_located(
    knots: &Knots,
    dim: usize,
    values: &[f64],
    control: &mut Vec<f64>,
    scratch: &mut FitScratch,
) {
    let m = knots.control_count();
    control.clear();
    control.resize(m * dim, 0.0);
    let den = &mut scratch.den;
    den.clear();
    den.resize(m, 0.0);
    for ((&i, w), x) in scratch
        .spans
        .iter()
        .zip(&scratch.weights)
        .zip(values.chunks_exact(dim))
    {
        let sum_sq = w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3];
        for (k, &wk) in w.iter().enumerate() {
            let w2 = wk * wk;
            // ω² · β = ω² · ω x / Σ B² : one scalar per point and control point,
            // shared by every component.
            let coef = w2 * wk / sum_sq;
            den[i + k] += w2;
            let row = &mut control[(i + k) * dim..(i + k + 1) * dim];
            for (b, &xc) in row.iter_mut().zip(x) {
                *b += coef * xc;
            }
        }
    }
    for (row, &dj) in control.chunks_exact_mut(dim).zip(den.iter()) {
        if dj > 0.0 {
            let inv = 1.0 / dj;
            for b in row {
                *b *= inv;
            }
        } else {
            // Empty proximity set: zero (already), which keeps edits local.
        }
    }
}

/// `residual_i −= f(t_i)` for the located points.
pub(crate) fn subtract_located(
    control: &[f64],
    dim: usize,
    spans: &[usize],
    weights: &[[f64; 4]],
    residual: &mut [f64],
) {
    for ((&i, w), r) in spans
        .iter()
        .zip(weights)
        .zip(residual.chunks_exact_mut(dim))
    {
        combine(control, dim, i, w, r, Mode::Subtract);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KnotSpacing;

    fn knots(t0: f64, t1: f64, s: f64) -> Knots {
        Knots::new(Domain::new(t0, t1).unwrap(), KnotSpacing::new(s).unwrap()).unwrap()
    }

    /// Eq. 2 written out directly from the formulas, one control point at a time.
    fn eq2_reference(k: &Knots, params: &[f64], values: &[f64]) -> Vec<f64> {
        let m = k.control_count();
        (0..m)
            .map(|row| {
                let j = row as i64 - 1;
                let (mut num, mut den) = (0.0, 0.0);
                for (&t, &x) in params.iter().zip(values) {
                    let (i, u) = k.locate(t);
                    let w = cubic_basis(u);
                    let idx = j + 1 - i as i64;
                    if (0..4).contains(&idx) {
                        let omega = w[idx as usize];
                        let beta = omega * x / w.iter().map(|b| b * b).sum::<f64>();
                        num += omega * omega * beta;
                        den += omega * omega;
                    }
                }
                if den > 0.0 { num / den } else { 0.0 }
            })
            .collect()
    }

    #[test]
    fn matches_direct_eq2() {
        let k = knots(0.0, 20.0, 3.0);
        let params = [0.0, 0.5, 0.5, 3.2, 7.9, 8.0, 13.3, 19.99, 20.0];
        let values = [1.0, -2.0, 0.5, 3.0, 4.0, -1.0, 2.5, 0.25, 9.0];
        let s = UniformSpline::fit(k, 1, &params, &values).unwrap();
        let r = eq2_reference(&k, &params, &values);
        for (row, (a, b)) in s.control().iter().zip(&r).enumerate() {
            assert!(
                (a - b).abs() <= 1e-14 * b.abs().max(1.0),
                "row {row}: {a} vs {b}"
            );
        }
    }

    #[test]
    fn errors_name_the_point() {
        let k = knots(0.0, 10.0, 2.0);
        assert!(matches!(
            UniformSpline::fit(k, 1, &[1.0, f64::NAN], &[0.0, 0.0]),
            Err(Error::NonFiniteParam { index: 1, .. })
        ));
        assert!(matches!(
            UniformSpline::fit(k, 2, &[1.0, 2.0], &[0.0, 0.0, 0.0, f64::INFINITY]),
            Err(Error::NonFiniteValue {
                index: 1,
                component: 1,
                ..
            })
        ));
        assert!(matches!(
            UniformSpline::fit(k, 1, &[1.0, 10.5], &[0.0, 0.0]),
            Err(Error::ParamOutOfDomain {
                index: 1,
                value: 10.5,
                ..
            })
        ));
        assert!(matches!(
            UniformSpline::fit(k, 1, &[-0.1], &[0.0]),
            Err(Error::ParamOutOfDomain { index: 0, .. })
        ));
        assert!(matches!(
            UniformSpline::fit(k, 2, &[1.0], &[0.0]),
            Err(Error::LengthMismatch {
                params: 1,
                dim: 2,
                expected: 2,
                got: 1
            })
        ));
        assert!(matches!(
            UniformSpline::fit(k, 0, &[], &[]),
            Err(Error::ZeroDimension)
        ));
    }
}
