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
        let x = self.min + rem_tau(angle - self.min);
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
        let x = self.min + rem_tau(angle - self.min);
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
    let y = rem_tau(x + PI) - PI;
    if y <= -PI { y + TAU } else { y }
}

/// `x.rem_euclid(2π)`, without the division for `x` already in `[0, 2π)`
/// (where it is `x` exactly): most angles here are.
#[inline]
fn rem_tau(x: f64) -> f64 {
    if (0.0..TAU).contains(&x) {
        x
    } else {
        x.rem_euclid(TAU)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shortcut is `rem_euclid(2π)` bit for bit, inside `[0, 2π)` and
    /// out, at the ends and for signed zeros.
    #[test]
    fn rem_tau_is_rem_euclid() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut values = vec![
            0.0,
            -0.0,
            TAU,
            -TAU,
            PI,
            -PI,
            TAU - 1e-15,
            1e-300,
            -1e-300,
            7.0 * TAU,
        ];
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            values.push(((x >> 11) as f64 / (1u64 << 53) as f64 - 0.3) * 30.0);
        }
        for v in values {
            assert_eq!(rem_tau(v).to_bits(), v.rem_euclid(TAU).to_bits(), "{v}");
        }
    }
}
