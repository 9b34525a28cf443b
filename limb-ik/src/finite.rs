//! Checked conversion of caller input into unit vectors and unit
//! quaternions, overflow- and underflow-safe.

use glam::{DQuat, DVec3};

use crate::LimbIkError;

/// `v` must be finite.
#[inline]
pub(crate) fn finite_vec(v: DVec3, what: &'static str) -> Result<DVec3, LimbIkError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(LimbIkError::NonFinite { what })
    }
}

/// The direction of `v` and its length, computed after scaling by the
/// largest component so that neither `1e-300` nor `1e300` components
/// under- or overflow. `None` for the zero vector (and non-finite input).
#[inline]
pub(crate) fn direction_and_length(v: DVec3) -> Option<(DVec3, f64)> {
    let n2 = v.length_squared();
    if (1e-200..=1e200).contains(&n2) {
        let len = n2.sqrt();
        return Some((v / len, len));
    }
    let m = v.abs().max_element();
    if m.is_nan() || m <= 0.0 || m.is_infinite() {
        return None;
    }
    let s = v / m;
    let len_s = s.length();
    Some((s / len_s, m * len_s))
}

/// The unit direction of a caller-given vector.
#[inline]
pub(crate) fn unit_vec(v: DVec3, what: &'static str) -> Result<DVec3, LimbIkError> {
    let v = finite_vec(v, what)?;
    direction_and_length(v)
        .map(|(d, _)| d)
        .ok_or(LimbIkError::ZeroDirection { what })
}

/// A caller-given quaternion, normalised (scale-safe).
#[inline]
pub(crate) fn unit_quat(q: DQuat, what: &'static str) -> Result<DQuat, LimbIkError> {
    let v = glam::DVec4::from(q);
    if !v.is_finite() {
        return Err(LimbIkError::NonFinite { what });
    }
    let n2 = v.length_squared();
    // Already unit to rounding (a product of a few unit quaternions):
    // kept bit for bit, so values passed along stay the caller's.
    if (n2 - 1.0).abs() <= 8.0 * f64::EPSILON {
        return Ok(q);
    }
    if (1e-200..=1e200).contains(&n2) {
        return Ok(DQuat::from_vec4(v / n2.sqrt()));
    }
    let m = v.abs().max_element();
    if m.is_nan() || m <= 0.0 {
        return Err(LimbIkError::ZeroQuaternion { what });
    }
    let s = v / m;
    Ok(DQuat::from_vec4(s / s.length()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use super::*;

    /// A quaternion unit to rounding (a product of unit quaternions) is
    /// kept bit for bit; others are normalised, zero and non-finite ones
    /// refused.
    #[test]
    fn unit_quat_keeps_unit_quaternions_and_normalises_others() {
        let mut q = DQuat::IDENTITY;
        for k in 0..50 {
            q *= DQuat::from_rotation_x(0.3 + 0.01 * f64::from(k))
                * DQuat::from_rotation_y(-0.7)
                * DQuat::from_rotation_z(1.1);
            let n2 = q.length_squared();
            let got = unit_quat(q, "q").unwrap();
            if (n2 - 1.0).abs() <= 8.0 * f64::EPSILON {
                assert_eq!(
                    got.to_array().map(f64::to_bits),
                    q.to_array().map(f64::to_bits)
                );
            } else {
                assert!((got.length() - 1.0).abs() < 4.0 * f64::EPSILON);
            }
        }
        for scale in [3.0, 1e-150, 1e150, 1.0 + 1e-9] {
            let got = unit_quat(q * scale, "q").unwrap();
            assert!((got.length() - 1.0).abs() < 4.0 * f64::EPSILON, "{scale}");
            assert!(got.dot(q).abs() > 1.0 - 1e-12);
        }
        assert!(unit_quat(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), "q").is_err());
        assert!(unit_quat(DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0), "q").is_err());
    }
}
