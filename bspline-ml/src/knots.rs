//! Knot spacing, domain and the uniform knot grid.

use crate::Error;

/// A knot spacing in frames: finite and strictly positive.
///
/// Need not be an integer: a spacing of `s` frames gives the spline
/// parameter `u = (t − t0) / s` for a frame time `t`.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct KnotSpacing(f64);

impl KnotSpacing {
    /// Validates a spacing in frames.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidSpacing`] unless `frames` is finite and `> 0`.
    pub fn new(frames: f64) -> Result<Self, Error> {
        if frames.is_finite() && frames > 0.0 {
            Ok(Self(frames))
        } else {
            Err(Error::InvalidSpacing { value: frames })
        }
    }

    /// The spacing in frames.
    #[must_use]
    #[inline]
    pub fn frames(self) -> f64 {
        self.0
    }

    /// Half this spacing (the next finer level). `None` if it underflows to 0.
    #[must_use]
    pub fn halved(self) -> Option<Self> {
        Self::new(self.0 * 0.5).ok()
    }
}

/// A closed interval `[t0, t1]` of frame times with finite ends, `t0 ≤ t1`.
///
/// Fitted data must have parameters in the domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    t0: f64,
    t1: f64,
}

impl Domain {
    /// Validates a domain `[t0, t1]` in frames.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidDomain`] if an end is not finite or `t0 > t1`.
    pub fn new(t0: f64, t1: f64) -> Result<Self, Error> {
        if t0.is_finite() && t1.is_finite() && t0 <= t1 && (t1 - t0).is_finite() {
            Ok(Self { t0, t1 })
        } else {
            Err(Error::InvalidDomain { t0, t1 })
        }
    }

    /// The domain of frames `0 ..= frame_count − 1` (a single frame if
    /// `frame_count ≤ 1`).
    #[must_use]
    pub fn frames(frame_count: usize) -> Self {
        let t1 = frame_count.saturating_sub(1) as f64;
        Self { t0: 0.0, t1 }
    }

    /// Start, in frames.
    #[must_use]
    #[inline]
    pub fn t0(self) -> f64 {
        self.t0
    }

    /// End, in frames.
    #[must_use]
    #[inline]
    pub fn t1(self) -> f64 {
        self.t1
    }

    /// Length `t1 − t0`, in frames.
    #[must_use]
    #[inline]
    pub fn len(self) -> f64 {
        self.t1 - self.t0
    }

    /// Whether the domain is a single point.
    #[must_use]
    #[inline]
    pub fn is_empty(self) -> bool {
        self.t1 == self.t0
    }

    /// Whether `t` lies in `[t0, t1]`.
    #[must_use]
    #[inline]
    pub fn contains(self, t: f64) -> bool {
        self.t0 <= t && t <= self.t1
    }
}

/// A uniform knot grid over a [`Domain`].
///
/// Knots sit at `t0 + i·s` for `i = 0..=n` with `n = max(1, ⌈(t1 − t0)/s⌉)`
/// intervals, so the knot range `[t0, t0 + n·s]` covers the domain (its end
/// need not be a multiple of the spacing). There are `n + 3` control points
/// `b_{−1} … b_{n+1}`, stored at indices `0 ..= n + 2`.
///
/// [`Knots::refined`] halves the spacing and doubles `n`, keeping `t0`: every
/// knot of a grid is a knot of its refinement, which is what makes exact
/// B-spline subdivision (and merging multilevel hierarchies) possible.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knots {
    domain: Domain,
    spacing: KnotSpacing,
    intervals: usize,
}

impl Knots {
    /// The grid of spacing `spacing` covering `domain`.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidSpacing`] if the domain is so long relative to the
    /// spacing that the interval count does not fit in memory (`> 2^40`).
    pub fn new(domain: Domain, spacing: KnotSpacing) -> Result<Self, Error> {
        let n = (domain.len() / spacing.frames()).ceil();
        // `n` is finite: the domain length and the spacing are.
        if n > MAX_INTERVALS as f64 {
            return Err(Error::InvalidSpacing {
                value: spacing.frames(),
            });
        }
        // `n` is a non-negative integer-valued float below 2^40: exact.
        let intervals = (n as usize).max(1);
        Ok(Self {
            domain,
            spacing,
            intervals,
        })
    }

    /// The grid with half the spacing and twice the intervals, same `t0` and
    /// domain. `None` if the spacing underflows or the count overflows.
    #[must_use]
    pub fn refined(&self) -> Option<Self> {
        let spacing = self.spacing.halved()?;
        let intervals = self
            .intervals
            .checked_mul(2)
            .filter(|&n| n <= MAX_INTERVALS)?;
        Some(Self {
            domain: self.domain,
            spacing,
            intervals,
        })
    }

    /// The data domain.
    #[must_use]
    #[inline]
    pub fn domain(&self) -> Domain {
        self.domain
    }

    /// The knot spacing.
    #[must_use]
    #[inline]
    pub fn spacing(&self) -> KnotSpacing {
        self.spacing
    }

    /// Number of intervals `n`.
    #[must_use]
    #[inline]
    pub fn intervals(&self) -> usize {
        self.intervals
    }

    /// Number of control points, `n + 3`.
    #[must_use]
    #[inline]
    pub fn control_count(&self) -> usize {
        self.intervals + 3
    }

    /// End of the knot range, `t0 + n·s` (≥ the domain's end), in frames.
    #[must_use]
    pub fn knot_end(&self) -> f64 {
        self.domain.t0 + self.intervals as f64 * self.spacing.frames()
    }

    /// Spline parameter `u = (t − t0)/s` of frame time `t`.
    #[must_use]
    #[inline]
    pub fn param(&self, t: f64) -> f64 {
        (t - self.domain.t0) / self.spacing.frames()
    }

    /// Interval index `i ∈ [0, n − 1]` and local parameter `u − i ∈ [0, 1]`
    /// of frame time `t`, with `t` clamped to the knot range (the last
    /// interval is closed). `t` must not be NaN.
    #[must_use]
    #[inline]
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.intervals;
        let u = self.param(t).clamp(0.0, n as f64);
        // u ∈ [0, n] with n ≤ 2^40, so the cast is exact after floor.
        let i = (u.floor() as usize).min(n - 1);
        (i, u - i as f64)
    }
}

/// Largest accepted interval count: keeps `(n + 3)·dim` well inside memory
/// and makes every float ↔ integer conversion of an interval index exact.
pub(crate) const MAX_INTERVALS: usize = 1 << 40;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spacing_validation() {
        assert!(KnotSpacing::new(0.5).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = KnotSpacing::new(bad).unwrap_err();
            assert!(matches!(err, Error::InvalidSpacing { .. }), "{err}");
        }
    }

    #[test]
    fn domain_validation() {
        assert!(Domain::new(0.0, 0.0).is_ok());
        assert!(Domain::new(1.0, 0.0).is_err());
        assert!(Domain::new(f64::NAN, 1.0).is_err());
        assert!(Domain::new(0.0, f64::INFINITY).is_err());
        assert!(Domain::new(-f64::MAX, f64::MAX).is_err());
        assert_eq!(Domain::frames(10).t1(), 9.0);
    }

    #[test]
    fn interval_count_rounds_up() {
        let k = Knots::new(
            Domain::new(0.0, 10.0).unwrap(),
            KnotSpacing::new(3.0).unwrap(),
        )
        .unwrap();
        assert_eq!(k.intervals(), 4);
        assert_eq!(k.control_count(), 7);
        assert_eq!(k.knot_end(), 12.0);
        let k = Knots::new(
            Domain::new(5.0, 5.0).unwrap(),
            KnotSpacing::new(3.0).unwrap(),
        )
        .unwrap();
        assert_eq!(k.intervals(), 1);
        let k = Knots::new(
            Domain::new(0.0, 9.0).unwrap(),
            KnotSpacing::new(3.0).unwrap(),
        )
        .unwrap();
        assert_eq!(k.intervals(), 3);
        assert_eq!(k.locate(9.0), (2, 1.0));
        assert_eq!(k.locate(4.5), (1, 0.5));
    }

    #[test]
    fn refinement_nests() {
        let k = Knots::new(
            Domain::new(2.0, 12.5).unwrap(),
            KnotSpacing::new(3.0).unwrap(),
        )
        .unwrap();
        let f = k.refined().unwrap();
        assert_eq!(f.intervals(), 2 * k.intervals());
        assert_eq!(f.spacing().frames(), 1.5);
        assert_eq!(f.knot_end(), k.knot_end());
        assert_eq!(f.domain(), k.domain());
    }
}
