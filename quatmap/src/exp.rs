//! The exponential and logarithm maps between rotation vectors and unit
//! quaternions (paper Sec. 3.1, Eq. 1).

use glam::{DQuat, DVec3};

/// Below this angle (radians) the series branches are used.
const SMALL_ANGLE: f64 = 1e-4;

/// The Euclidean norm of `v`, without overflow or underflow for any finite
/// input (a plain `sqrt(x² + y² + z²)` overflows to infinity near `1e155`).
#[must_use]
pub(crate) fn robust_norm(v: DVec3) -> f64 {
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
/// `|v| < 1e-4` the factor `sin(|v|/2)/|v|` is evaluated by its Taylor series
/// `1/2 − |v|²/48 + |v|⁴/3840`, so `exp` is smooth (and never divides by
/// zero) at the identity. Every finite `v` gives a unit quaternion; the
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
    if half < 0.5 * SMALL_ANGLE {
        let theta = 2.0 * half;
        let t2 = theta * theta;
        let k = 0.5 - t2 / 48.0 + t2 * t2 / 3840.0;
        let w = 1.0 - t2 / 8.0 + t2 * t2 / 384.0;
        let xyz = v * k;
        DQuat::from_xyzw(xyz.x, xyz.y, xyz.z, w)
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
/// (`|xyz| → 0`, where `2·atan2(s, w)/s` is evaluated as
/// `(2/w)·(1 − s²/(3w²))`) and near a half turn (`w → 0`, where the angle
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
    let s = robust_norm(xyz);
    if s == 0.0 {
        return DVec3::ZERO;
    }
    let r = s / w; // tan(θ/2); +inf when w == 0
    if r < SMALL_ANGLE {
        // 2·atan(r)/s = (2/w)·atan(r)/r, atan(r)/r = 1 − r²/3 + r⁴/5.
        let r2 = r * r;
        xyz * ((2.0 / w) * (1.0 - r2 / 3.0 + r2 * r2 / 5.0))
    } else {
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
}
