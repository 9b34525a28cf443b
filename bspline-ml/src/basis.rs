//! The uniform cubic B-spline basis (Lee & Shin 1999, Sec. 3.2).

/// The four uniform cubic B-spline basis functions at `u ∈ [0, 1]`:
///
/// ```text
/// B0(u) = (1 − u)³ / 6
/// B1(u) = (3u³ − 6u² + 4) / 6
/// B2(u) = (−3u³ + 3u² + 3u + 1) / 6
/// B3(u) = u³ / 6
/// ```
///
/// `B_k(u)` weights control point `b_{⌊t⌋ + k − 1}`. The weights are
/// non-negative on `[0, 1]` and sum to one (partition of unity).
/// `u = 1` is accepted and gives the same weights as `u = 0` shifted by one
/// control point, so the last interval is closed.
#[must_use]
#[inline]
pub fn cubic_basis(u: f64) -> [f64; 4] {
    let u2 = u * u;
    let u3 = u2 * u;
    let v = 1.0 - u;
    const SIXTH: f64 = 1.0 / 6.0;
    [
        v * v * v * SIXTH,
        (3.0 * u3 - 6.0 * u2 + 4.0) * SIXTH,
        (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) * SIXTH,
        u3 * SIXTH,
    ]
}

/// The derivatives `dB_k/du` of the four basis functions at `u ∈ [0, 1]`
/// (per unit of the spline's own parameter; divide by the knot spacing
/// for a derivative per frame):
///
/// ```text
/// B0' = −(1 − u)²/2          B1' = (9u² − 12u)/6
/// B2' = (−9u² + 6u + 3)/6    B3' = u²/2
/// ```
#[must_use]
#[inline]
pub fn cubic_basis_derivative(u: f64) -> [f64; 4] {
    let u2 = u * u;
    let v = 1.0 - u;
    [
        -0.5 * v * v,
        (9.0 * u2 - 12.0 * u) / 6.0,
        (-9.0 * u2 + 6.0 * u + 3.0) / 6.0,
        0.5 * u2,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn derivative_matches_central_differences() {
        for i in 1..100 {
            let u = f64::from(i) / 100.0;
            let h = 1e-6;
            let (a, b) = (cubic_basis(u + h), cubic_basis(u - h));
            let d = cubic_basis_derivative(u);
            for k in 0..4 {
                let fd = (a[k] - b[k]) / (2.0 * h);
                assert!((fd - d[k]).abs() < 1e-8, "u {u} k {k}: fd {fd} vs {}", d[k]);
            }
            assert!(
                d.iter().sum::<f64>().abs() < 1e-14,
                "derivatives of a partition of unity sum to 0"
            );
        }
    }

    #[test]
    fn closed_form_values() {
        let w = cubic_basis(0.0);
        assert_eq!(w, [1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0, 0.0]);
        let w = cubic_basis(0.5);
        let expected = [1.0 / 48.0, 23.0 / 48.0, 23.0 / 48.0, 1.0 / 48.0];
        for (a, b) in w.iter().zip(expected) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
    }

    #[test]
    fn end_of_interval_matches_next_start() {
        let end = cubic_basis(1.0);
        let start = cubic_basis(0.0);
        assert_eq!(end[0], 0.0);
        for k in 0..3 {
            assert!((end[k + 1] - start[k]).abs() < 1e-15);
        }
    }

    proptest! {
        #[test]
        fn partition_of_unity(u in 0.0f64..=1.0) {
            let w = cubic_basis(u);
            let sum: f64 = w.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-15, "sum {sum}");
            prop_assert!(w.iter().all(|&x| x >= 0.0));
        }
    }

    #[test]
    fn first_derivative_continuous_across_knots() {
        let h = 1e-7;
        for k in 0..3 {
            let d_end = (cubic_basis(1.0)[k + 1] - cubic_basis(1.0 - h)[k + 1]) / h;
            let d_start = (cubic_basis(h)[k] - cubic_basis(0.0)[k]) / h;
            assert!(
                (d_end - d_start).abs() < 1e-5,
                "k {k}: {d_end} vs {d_start}"
            );
        }
    }
}
