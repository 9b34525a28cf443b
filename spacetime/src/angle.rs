//! Angle wrapping, shared by the Euler-angle writer and the IK.

use std::f64::consts::{PI, TAU};

/// `x + 2πk` for the integer `k` that brings it nearest `reference`.
#[must_use]
pub(crate) fn unwrap_near(x: f64, reference: f64) -> f64 {
    x + TAU * ((reference - x) / TAU).round()
}

/// `x` wrapped into `(−π, π]` (`x` itself there).
#[must_use]
pub(crate) fn wrap_pi(x: f64) -> f64 {
    let y = unwrap_near(x, 0.0);
    if y <= -PI { y + TAU } else { y }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wrapped angles are in `(−π, π]`, a whole number of turns from the
    /// input, and inputs already there come back bit for bit.
    #[test]
    fn wrap_pi_lands_in_the_half_open_turn() {
        for k in -2000..=2000 {
            let x = f64::from(k) * 0.0137 - 3.0;
            let y = wrap_pi(x);
            assert!(y > -PI && y <= PI, "{x} -> {y}");
            let turns = (x - y) / TAU;
            assert!((turns - turns.round()).abs() < 1e-9, "{x} -> {y}");
            if x > -PI && x <= PI {
                assert_eq!(y.to_bits(), x.to_bits());
            }
        }
        assert_eq!(wrap_pi(-PI), PI);
        assert_eq!(wrap_pi(PI), PI);
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
    }
}
