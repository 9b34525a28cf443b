//! Multilevel B-spline approximation (Lee & Shin 1999, Sec. 3.2 and 4.4).

use std::ops::Range;

use crate::fit::{FitScratch, fit_located, locate_all, subtract_located, validate};
use crate::{Domain, Error, KnotSpacing, Knots, UniformSpline};

/// How the size of one point's residual row is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum ResidualNorm {
    /// The largest absolute component, `max_c |r_c|` (the default).
    #[default]
    MaxAbsComponent,
    /// The Euclidean norm of the row, `sqrt(Σ_c r_c²)`.
    Euclidean,
}

impl ResidualNorm {
    /// The norm of one residual row.
    #[must_use]
    pub fn of(self, row: &[f64]) -> f64 {
        match self {
            Self::MaxAbsComponent => row.iter().fold(0.0, |m: f64, r| m.max(r.abs())),
            Self::Euclidean => row.iter().map(|r| r * r).sum::<f64>().sqrt(),
        }
    }

    /// The largest row norm over rows of width `dim` (`0` for no rows).
    #[must_use]
    pub fn max_over_rows(self, rows: &[f64], dim: usize) -> f64 {
        if dim == 0 {
            return 0.0;
        }
        rows.chunks_exact(dim)
            .fold(0.0, |m: f64, r| m.max(self.of(r)))
    }
}

/// Options of a multilevel fit; build with chained setters from
/// [`Default`].
///
/// ```
/// use bspline_ml::MultilevelOptions;
/// let opts = MultilevelOptions::default().levels(4).coarsest_spacing(16.0).tolerance(1e-3);
/// assert_eq!(opts.get_levels(), 4);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MultilevelOptions {
    levels: usize,
    coarsest_spacing: f64,
    tolerance: f64,
    norm: ResidualNorm,
}

impl Default for MultilevelOptions {
    /// The paper's Table 1: 4 levels from 16 frames per knot down to 2,
    /// tolerance 0 (always fit every level), max-abs-component residuals.
    fn default() -> Self {
        Self {
            levels: 4,
            coarsest_spacing: 16.0,
            tolerance: 0.0,
            norm: ResidualNorm::MaxAbsComponent,
        }
    }
}

impl MultilevelOptions {
    /// Largest number of levels accepted.
    pub const MAX_LEVELS: usize = 40;

    /// The maximum number of levels (validated at fit: `1 ..= MAX_LEVELS`).
    #[must_use]
    pub fn levels(mut self, levels: usize) -> Self {
        self.levels = levels;
        self
    }

    /// The knot spacing of level 0, in frames (validated at fit as a
    /// [`KnotSpacing`]). Level `k` has spacing `coarsest / 2^k`.
    #[must_use]
    pub fn coarsest_spacing(mut self, frames: f64) -> Self {
        self.coarsest_spacing = frames;
        self
    }

    /// Stop adding levels once the max residual is `≤ tolerance` (validated
    /// at fit: `≥ 0`).
    #[must_use]
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// How a point's residual row is measured for the tolerance.
    #[must_use]
    pub fn residual_norm(mut self, norm: ResidualNorm) -> Self {
        self.norm = norm;
        self
    }

    /// The maximum number of levels.
    #[must_use]
    pub fn get_levels(&self) -> usize {
        self.levels
    }

    /// The coarsest spacing, in frames.
    #[must_use]
    pub fn get_coarsest_spacing(&self) -> f64 {
        self.coarsest_spacing
    }

    /// The tolerance.
    #[must_use]
    pub fn get_tolerance(&self) -> f64 {
        self.tolerance
    }

    /// The residual norm.
    #[must_use]
    pub fn get_residual_norm(&self) -> ResidualNorm {
        self.norm
    }
}

/// A multilevel B-spline approximation: the sum `f = f_0 + f_1 + …` of
/// uniform cubic B-splines, level `k` with spacing `s_0 / 2^k` and
/// `2^k · n_0` intervals over the same `t0`, each fitted by Eq. 2 to the
/// residuals `x_i − Σ_{l<k} f_l(t_i)` of the previous levels.
///
/// Every level's knots contain the previous level's, so the sum is exactly
/// one spline at the finest spacing ([`to_spline`](Self::to_spline)).
/// This sum is right for scalar and vector data; motion levels compose with
/// `⊕` instead, so a motion fitter uses the single levels
/// ([`levels`](Self::levels), or [`UniformSpline::fit_with`] directly).
#[derive(Debug, Clone, PartialEq)]
pub struct Multilevel {
    coarsest: Knots,
    dim: usize,
    levels: Vec<UniformSpline>,
    residuals: Vec<f64>,
    norm: ResidualNorm,
}

impl Multilevel {
    /// Fits with a fresh scratch; see [`fit_with`](Self::fit_with).
    ///
    /// # Errors
    ///
    /// As [`fit_with`](Self::fit_with).
    pub fn fit(
        domain: Domain,
        dim: usize,
        params: &[f64],
        values: &[f64],
        options: &MultilevelOptions,
    ) -> Result<Self, Error> {
        Self::fit_with(domain, dim, params, values, options, &mut FitScratch::new())
    }

    /// Fits levels coarse to fine to scattered data (`params[i]` in frames,
    /// row `i` of `values` with stride `dim`), halving the spacing each
    /// level. Before each level the max residual (under the options' norm)
    /// is compared with the tolerance: fitting stops when it is `≤
    /// tolerance` or after `levels` levels. With no data (or data already
    /// within tolerance) there are no levels and the result is zero.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidSpacing`], [`Error::InvalidLevels`] (also when the
    /// finest grid cannot be represented), [`Error::InvalidTolerance`], and
    /// the data errors of [`UniformSpline::fit_with`].
    pub fn fit_with(
        domain: Domain,
        dim: usize,
        params: &[f64],
        values: &[f64],
        options: &MultilevelOptions,
        scratch: &mut FitScratch,
    ) -> Result<Self, Error> {
        let spacing = KnotSpacing::new(options.coarsest_spacing)?;
        let coarsest = Knots::new(domain, spacing)?;
        let max = MultilevelOptions::MAX_LEVELS;
        let bad_levels = Error::InvalidLevels {
            value: options.levels,
            max,
        };
        if options.levels == 0 || options.levels > max {
            return Err(bad_levels);
        }
        let mut grid = coarsest;
        for _ in 1..options.levels {
            grid = grid.refined().ok_or_else(|| bad_levels.clone())?;
        }
        if options.tolerance.is_nan() || options.tolerance < 0.0 {
            return Err(Error::InvalidTolerance {
                value: options.tolerance,
            });
        }
        validate(domain, dim, params, values)?;

        let norm = options.norm;
        let mut residual = std::mem::take(&mut scratch.residual);
        residual.clear();
        residual.extend_from_slice(values);
        let mut max_residual = norm.max_over_rows(&residual, dim);
        let mut residuals = vec![max_residual];
        let mut levels = Vec::with_capacity(options.levels);
        let mut knots = coarsest;
        for level in 0..options.levels {
            if max_residual <= options.tolerance {
                break;
            }
            if level > 0 {
                // Checked above: every level up to `levels − 1` refines.
                knots = knots.refined().ok_or_else(|| bad_levels.clone())?;
            }
            locate_all(&knots, params, scratch);
            let mut control = Vec::new();
            fit_located(&knots, dim, &residual, &mut control, scratch);
            subtract_located(
                &control,
                dim,
                &scratch.spans,
                &scratch.weights,
                &mut residual,
            );
            max_residual = norm.max_over_rows(&residual, dim);
            residuals.push(max_residual);
            levels.push(UniformSpline::from_parts(knots, dim, control));
        }
        scratch.residual = residual;
        Ok(Self {
            coarsest,
            dim,
            levels,
            residuals,
            norm,
        })
    }

    /// The fitted levels, coarsest first.
    #[must_use]
    pub fn levels(&self) -> &[UniformSpline] {
        &self.levels
    }

    /// Consumes the hierarchy, returning its levels, coarsest first.
    #[must_use]
    pub fn into_levels(self) -> Vec<UniformSpline> {
        self.levels
    }

    /// The knot grid of level 0.
    #[must_use]
    pub fn coarsest_knots(&self) -> &Knots {
        &self.coarsest
    }

    /// The value dimension.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The max residual over the data after all fitted levels, under
    /// [`residual_norm`](Self::residual_norm).
    #[must_use]
    pub fn max_residual(&self) -> f64 {
        self.residuals.last().copied().unwrap_or(0.0)
    }

    /// Max residual before any level (the data's own max norm), then after
    /// each level: `levels().len() + 1` entries.
    #[must_use]
    pub fn residual_history(&self) -> &[f64] {
        &self.residuals
    }

    /// The norm used for the residuals.
    #[must_use]
    pub fn residual_norm(&self) -> ResidualNorm {
        self.norm
    }

    /// Writes `Σ_k f_k(t)` into `out`.
    ///
    /// # Panics
    ///
    /// If `out.len() != self.dim()`.
    pub fn eval_into(&self, t: f64, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.dim,
            "output length must equal the dimension"
        );
        out.fill(0.0);
        for level in &self.levels {
            level.add_eval_into(t, out);
        }
    }

    /// `Σ_k f_k(t)` as a new vector.
    #[must_use]
    pub fn eval(&self, t: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.dim];
        self.eval_into(t, &mut out);
        out
    }

    /// Writes `Σ_k f_k(frame)` for every integer frame of `frames` into
    /// `out` (row `frame − frames.start`). Summing the levels costs one
    /// evaluation per level; for many evaluations merge them first with
    /// [`to_spline`](Self::to_spline).
    ///
    /// # Panics
    ///
    /// If `out.len() != frames.len() · self.dim()`.
    pub fn eval_frames_into(&self, frames: Range<usize>, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            frames.len() * self.dim,
            "output length must be frames × dimension"
        );
        out.fill(0.0);
        for level in &self.levels {
            level.add_eval_frames_into(frames.clone(), out);
        }
    }
}
