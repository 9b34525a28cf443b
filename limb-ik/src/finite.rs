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
