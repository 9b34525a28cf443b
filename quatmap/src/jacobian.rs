//! Jacobians of the exponential map, for analytic derivatives of
//! `q0·exp(v)` in IK (paper Sec. 5.1, Eq. 5).

use glam::{DMat3, DQuat, DVec3};

use crate::exp::robust_norm;

/// Below this angle (radians) the coefficient series are used.
const SERIES_ANGLE: f64 = 0.1;

/// The cross-product matrix `[v]×`, with `[v]× w = v × w`.
#[must_use]
#[inline]
pub fn skew(v: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, v.z, -v.y),
        DVec3::new(-v.z, 0.0, v.x),
        DVec3::new(v.y, -v.x, 0.0),
    )
}

/// The right Jacobian of SO(3) at the rotation vector `v`:
///
/// ```text
/// exp(v + δ) = exp(v) · exp(J_r(v)·δ) + O(|δ|²)
/// J_r(v) = I − (1 − cos θ)/θ² · [v]× + (θ − sin θ)/θ³ · [v]×²,   θ = |v|
/// ```
///
/// So a small change `δ` of the rotation vector turns the rotated frame
/// by `J_r(v)·δ` about axes of the *rotated* (local) frame. For
/// `θ < 0.1` both coefficients use their Taylor series
/// (`1/2 − θ²/24 + θ⁴/720 − θ⁶/40320` and
/// `1/6 − θ²/120 + θ⁴/5040 − θ⁶/362880`), so there is no cancellation
/// and `J_r(0) = I`.
#[must_use]
pub fn right_jacobian(v: DVec3) -> DMat3 {
    let theta = robust_norm(v);
    let t2 = theta * theta;
    let (a, b) = if theta < SERIES_ANGLE {
        (
            0.5 - t2 / 24.0 + t2 * t2 / 720.0 - t2 * t2 * t2 / 40320.0,
            1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362_880.0,
        )
    } else {
        let (s, c) = theta.sin_cos();
        ((1.0 - c) / t2, (theta - s) / (t2 * theta))
    };
    let k = skew(v);
    DMat3::IDENTITY - k * a + (k * k) * b
}

/// The inverse of [`right_jacobian`], defined for `|v| < 2π`:
///
/// ```text
/// J_r(v)⁻¹ = I + ½·[v]× + (1/θ² − 1/(2θ·tan(θ/2)))·[v]×²
/// ```
///
/// It maps a small local rotation `ω` to the change of rotation vector
/// that produces it: `log(exp(v)·exp(ω)) = v + J_r(v)⁻¹·ω + O(|ω|²)`.
/// For `θ < 0.1` the coefficient is the series
/// `1/12 + θ²/720 + θ⁴/30240 + θ⁶/1209600`; at `θ = π` it is exactly
/// `1/π²` (no `0/0`).
#[must_use]
pub fn right_jacobian_inverse(v: DVec3) -> DMat3 {
    let theta = robust_norm(v);
    let t2 = theta * theta;
    let c = if theta < SERIES_ANGLE {
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0 + t2 * t2 * t2 / 1_209_600.0
    } else {
        1.0 / t2 - 1.0 / (2.0 * theta * (0.5 * theta).tan())
    };
    let k = skew(v);
    DMat3::IDENTITY + k * 0.5 + (k * k) * c
}

/// The left Jacobian `J_l(v) = J_r(−v)`: `exp(v + δ) = exp(J_l(v)·δ)·exp(v)`
/// to first order (the change expressed in the parent frame).
#[must_use]
pub fn left_jacobian(v: DVec3) -> DMat3 {
    right_jacobian(-v)
}

/// The derivative of the rotated point `(q0·exp(v))·p` with respect to the
/// rotation vector `v`:
///
/// ```text
/// ∂/∂v [ R(q0·exp(v))·p ] = −R(q0·exp(v)) · [p]× · J_r(v)
/// ```
///
/// `p` is in the local frame of the rotated joint, the result's rows in the
/// frame `q0` maps into. This is the building block of an IK gradient over
/// displacement unknowns (Eq. 5).
#[must_use]
pub fn rotated_point_jacobian(q0: DQuat, v: DVec3, p: DVec3) -> DMat3 {
    let r = DMat3::from_quat(q0 * crate::exp(v));
    -(r * skew(p) * right_jacobian(v))
}
