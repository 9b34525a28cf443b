//! The exponential and logarithm maps between rotation vectors and unit
//! quaternions (paper Sec. 3.1, Eq. 1).

use glam::{DQuat, DVec3};

/// Below this `θ/2` (θ < 11.5°) [`exp`] sums the sine's and cosine's
/// series instead of calling `sin_cos`.
const EXP_SERIES_HALF: f64 = 0.1;

/// Below this `tan(θ/2)` (θ < 11.4°, the size of most displacements)
/// [`log`] sums the arctangent's series instead of calling `atan2`.
const LOG_SERIES_TAN: f64 = 0.1;

/// The Euclidean norm of `v`, without overflow or underflow for any finite
/// input (a plain `sqrt(x² + y² + z²)` overflows to infinity near `1e155`).
#[must_use]
pub(crate) fn robust_norm(v: DVec3) -> f64 {
    // The plain norm when its square is a normal number: no overflow and
    // no underflow to lose digits (every component's square is then at
    // most the sum, so none overflowed, and a lost tiny square is below
    // the sum's rounding).
    let l2 = v.length_squared();
    if (1e-290..1e290).contains(&l2) {
        return l2.sqrt();
    }
    let m = v.abs().max_element();
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    if (1e-150..=1e150).contains(&m) {
        v.length()
    } else {
        m * (v / m).length()
    }
}

/// The exponential map: the unit quaternion of the rotation about `v/|v|` by
/// the angle `|v|` (radians).
///
/// ```text
/// exp(v) = ( sin(|v|/2) · v/|v| ,  cos(|v|/2) )      (vector part, scalar part)
/// ```
///
/// This is `glam::DQuat::from_scaled_axis` made exact near zero: for
/// `|v| < 0.2` the factors `sin(|v|/2)/|v|` and `cos(|v|/2)` are evaluated
/// by their Taylor series (six terms each, `1/2 − |v|²/48 + |v|⁴/3840 − …`
/// and `1 − |v|²/8 + |v|⁴/384 − …`), so `exp` is smooth (and never divides
/// by zero) at the identity, and the small rotations of displacement maps
/// need no `sin_cos`. Every finite `v` gives a unit quaternion; the
/// result is never NaN for finite input, however large `|v|` is.
///
/// ```
/// use glam::DVec3;
/// let q = quatmap::exp(DVec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
/// let x = q * DVec3::X;
/// assert!((x - DVec3::Y).length() < 1e-15);
/// ```
#[must_use]
#[inline]
pub fn exp(v: DVec3) -> DQuat {
    // Scale by the largest component so that neither |v| nor |v|/2
    // overflows or underflows for any finite v.
    let m = v.abs().max_element();
    if m == 0.0 {
        return DQuat::IDENTITY;
    }
    let u = v / m;
    let n = u.length(); // in [1, √3]
    let half = (0.5 * m) * n; // θ/2, finite for every finite v
    if half < EXP_SERIES_HALF {
        // sin(h)/h = Σₖ (−1)ᵏ h²ᵏ/(2k+1)!, cos(h) = Σₖ (−1)ᵏ h²ᵏ/(2k)!,
        // k = 0..5: the first terms left out, h¹²/13! and h¹²/12! (< 2.1e-21
        // at h = 0.1), are far below the rounding of the sums.
        const SIN: [f64; 6] = [
            1.0,
            1.0 / 6.0,
            1.0 / 120.0,
            1.0 / 5040.0,
            1.0 / 362_880.0,
            1.0 / 39_916_800.0,
        ];
        const COS: [f64; 6] = [
            1.0,
            1.0 / 2.0,
            1.0 / 24.0,
            1.0 / 720.0,
            1.0 / 40_320.0,
            1.0 / 3_628_800.0,
        ];
        let h2 = half * half;
        let series = |c: &[f64; 6]| c[..5].iter().rev().fold(c[5], |t, &ck| ck - h2 * t);
        // exp(v) = (sin(h)/h · v/2, cos(h)).
        let xyz = v * (0.5 * series(&SIN));
        DQuat::from_xyzw(xyz.x, xyz.y, xyz.z, series(&COS))
    } else {
        let axis = u / n;
        let (s, c) = half.sin_cos();
        let xyz = axis * s;
        DQuat::from_xyzw(xyz.x, xyz.y, xyz.z, c)
    }
}

/// The logarithm map, inverse of [`exp`]: the rotation vector `v` with
/// `|v| ≤ π` such that `exp(v) = ±q`.
///
/// ```text
/// q' = q if w ≥ 0, else −q           (pick the hemisphere w ≥ 0)
/// log(q) = 2·atan2(|xyz'|, w') · xyz'/|xyz'|
/// ```
///
/// `atan2` keeps the angle accurate at both ends: near the identity
/// (`|xyz| → 0`: for `r = s/w = tan(θ/2) < 0.1`, `2·atan2(s, w)/s` is
/// evaluated as `(2/w)·Σₖ (−1)ᵏ r²ᵏ/(2k+1)`, nine terms) and near a half turn (`w → 0`, where the angle
/// tends to `π` continuously and the direction stays that of `xyz`). At
/// exactly `w = 0` the two rotation vectors `±π·axis` are the same rotation;
/// the one along `+xyz` is returned.
///
/// `q` should be a unit quaternion; a non-unit `q` is treated as
/// `q / |q|` (its vector-to-scalar ratio is what matters), and the zero
/// quaternion gives the zero vector. Never NaN for finite input.
///
/// ```
/// use glam::DVec3;
/// let v = DVec3::new(0.3, -1.2, 0.5);
/// assert!((quatmap::log(quatmap::exp(v)) - v).length() < 1e-14);
/// ```
#[must_use]
#[inline]
pub fn log(q: DQuat) -> DVec3 {
    let (xyz, w) = if q.w < 0.0 {
        (-DVec3::new(q.x, q.y, q.z), -q.w)
    } else {
        (DVec3::new(q.x, q.y, q.z), q.w)
    };
    let s2 = xyz.length_squared();
    // tan²(θ/2) = s²/w² below 0.1² (w > 0.995 there): the series, which
    // needs neither |xyz| nor atan2. Tiny or huge s² (underflow, non-unit
    // input) take the general branch with its careful norm.
    if s2 >= 1e-290 && s2 < (LOG_SERIES_TAN * LOG_SERIES_TAN) * (w * w) {
        // 2·atan2(s, w)/s = (2/w)·atan(r)/r, r = s/w, with the alternating
        // series atan(r)/r = Σₖ (−1)ᵏ r²ᵏ/(2k+1), k = 0..8: the first term
        // left out, r¹⁸/19 < 6e-20, is far below the rounding of the sum.
        const INV_ODD: [f64; 9] = [
            1.0,
            1.0 / 3.0,
            1.0 / 5.0,
            1.0 / 7.0,
            1.0 / 9.0,
            1.0 / 11.0,
            1.0 / 13.0,
            1.0 / 15.0,
            1.0 / 17.0,
        ];
        let inv_w = 1.0 / w;
        let r2 = s2 * (inv_w * inv_w);
        let t = INV_ODD[..8]
            .iter()
            .rev()
            .fold(INV_ODD[8], |t, &c| c - r2 * t);
        return xyz * ((2.0 * inv_w) * t);
    }
    let s = robust_norm(xyz);
    if s == 0.0 {
        return DVec3::ZERO;
    }
    let theta = 2.0 * s.atan2(w);
    let axis = xyz / s;
    let axis = if axis.is_finite() {
        axis
    } else {
        let m = xyz.abs().max_element();
        (xyz / m).normalize()
    };
    axis * theta
}
