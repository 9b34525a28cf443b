//! Hinge (elbow / knee) angle limits.

use std::f64::consts::{PI, TAU};

use crate::LimbIkError;

/// The range `[min, max]` (radians) a hinge angle `β` may take.
///
/// Angles are periodic: a candidate angle `x` is inside the limits when some
/// `x + 2πk` lies in `[min, max]`. Solutions report that representative, so a
/// solved hinge angle always satisfies `min <= β <= max`. A span of `2π`
/// (see [`HingeLimits::unlimited`]) means no limit; its representatives lie
/// in `[min, min + 2π)`.
///
/// The zero angle is the limb's rest geometry (see
/// [`LimbBuilder`](crate::LimbBuilder)), positive angles turn right-handedly
/// about the hinge axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HingeLimits {
    min: f64,
    max: f64,
}

impl Default for HingeLimits {
    /// [`HingeLimits::unlimited`].
    fn default() -> Self {
        Self::unlimited()
    }
}

impl HingeLimits {
    /// Limits `[min, max]` in radians.
    ///
    /// # Errors
    ///
    /// [`LimbIkError::NonFinite`] for NaN or infinite bounds,
    /// [`LimbIkError::InvalidLimits`] if `min > max` or `max - min > 2π`.
    pub fn new(min: f64, max: f64) -> Result<Self, LimbIkError> {
        if !min.is_finite() || !max.is_finite() {
            return Err(LimbIkError::NonFinite {
                what: "hinge limit",
            });
        }
        if min > max || max - min > TAU {
            return Err(LimbIkError::InvalidLimits { min, max });
        }
        Ok(Self { min, max })
    }

    /// No limit: the full turn `[-π, π]`.
    #[must_use]
    pub const fn unlimited() -> Self {
        Self { min: -PI, max: PI }
    }

    /// Lower limit, radians.
    #[must_use]
    pub const fn min(&self) -> f64 {
        self.min
    }

    /// Upper limit, radians.
    #[must_use]
    pub const fn max(&self) -> f64 {
        self.max
    }

    /// Whether the limits span a full turn (no limit).
    #[must_use]
    pub fn is_unlimited(&self) -> bool {
        self.max - self.min >= TAU
    }

    /// The midpoint `(min + max) / 2`, the default hinge preference.
    #[must_use]
    pub fn midpoint(&self) -> f64 {
        0.5 * (self.min + self.max)
    }

    /// The representative of `angle + 2πk` inside the limits, if any.
    #[must_use]
    pub fn wrap_inside(&self, angle: f64) -> Option<f64> {
        let x = self.min + (angle - self.min).rem_euclid(TAU);
        if self.is_unlimited() || x <= self.max {
            Some(x.min(self.min + TAU).max(self.min))
        } else {
            None
        }
    }

    /// `angle` moved onto the limits: its representative inside them, or
    /// else the nearer limit (nearer going either way around the circle).
    #[must_use]
    pub fn clamp(&self, angle: f64) -> f64 {
        let x = self.min + (angle - self.min).rem_euclid(TAU);
        if self.is_unlimited() || x <= self.max {
            x
        } else if x - self.max <= self.min + TAU - x {
            self.max
        } else {
            self.min
        }
    }
}

/// `x` wrapped into `(-π, π]`.
pub(crate) fn wrap_pi(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(TAU) - PI;
    if y <= -PI { y + TAU } else { y }
}
