//! The elbow (knee) hinge: Eq. 7 of the paper, generalised to axial offsets
//! of either sign, and the choice between its two solutions.
//!
//! Project the shoulder `S`, elbow `E` and wrist `W` onto the plane
//! perpendicular to the hinge axis (Appendix of the paper). With `a` the
//! unit axis, write the shoulder and the wrist relative to the elbow as
//! axial plus perpendicular parts,
//!
//! ```text
//! S − E = h1·a + s⊥,   |s⊥| = r1,   h1² + r1² = l1²
//! W − E = h2·a + w⊥,   |w⊥| = r2,   h2² + r2² = l2²
//! ```
//!
//! (`h1`, `h2` signed). The hinge turns `w⊥` about `a` and leaves `h2`
//! alone. With `φ` the angle between `s⊥` and `w⊥`,
//!
//! ```text
//! L² = |W − S|² = (h2 − h1)² + r1² + r2² − 2·r1·r2·cos φ
//!    = l1² + l2² − 2·h1·h2 − 2·r1·r2·cos φ
//! cos φ = (l1² + l2² − 2·h1·h2 − L²) / (2·r1·r2)                  (Eq. 7)
//! ```
//!
//! The paper writes `+2·√(l1²−r1²)·√(l2²−r2²)` for `−2·h1·h2`, i.e. it
//! assumes the shoulder and the wrist lie on opposite sides of the plane
//! through the elbow perpendicular to the axis (`h1·h2 ≤ 0`); the signed form
//! above is exact for both cases. For a hinge perpendicular to both bones
//! (`h1 = h2 = 0`) it is the law of cosines.
//!
//! The signed angle from `s⊥` to `w⊥` about `a` is `ψ0 + β`, with `ψ0` its
//! value at hinge angle `β = 0`. So Eq. 7 has the two solutions
//! `β = ±acos(cos φ) − ψ0 (mod 2π)`: the limb bent one way or the other.

use std::f64::consts::PI;

use glam::{DQuat, DVec3};

use crate::finite::unit_quat;
use crate::limits::wrap_pi;
use crate::{Limb, LimbIkError};

/// How the hinge angle was chosen for a goal distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum HingeCase {
    /// Eq. 7 has a solution inside the limits.
    Exact,
    /// The goal is farther than the limits allow: longest reach.
    Stretched,
    /// The goal is nearer than the limits allow: shortest reach.
    Folded,
}

impl Limb {
    /// Shoulder–wrist distance `L(β) = √(l1² + l2² − 2·h1·h2 − 2·r1·r2·cos(ψ0 + β))`
    /// at hinge angle `β` (radians, limits ignored).
    #[must_use]
    pub fn distance_for_hinge_angle(&self, hinge_angle: f64) -> f64 {
        self.distance_for_cos((self.psi0 + hinge_angle).cos())
    }

    /// The shoulder–wrist distance where `cos(ψ0 + β)` is `c`.
    pub(crate) fn distance_for_cos(&self, c: f64) -> f64 {
        let l2 = self.k0 - 2.0 * self.r1 * self.r2 * c;
        l2.max(0.0).sqrt()
    }

    /// Eq. 7: the two hinge angles (radians, in `(−π, π]`, limits ignored)
    /// at which the shoulder–wrist distance is `distance`, or `None` if no
    /// hinge angle gives it (`|cos φ| > 1`). The first is `acos(cos φ) − ψ0`,
    /// the second `−acos(cos φ) − ψ0`.
    #[must_use]
    pub fn hinge_angles_for_distance(&self, distance: f64) -> Option<[f64; 2]> {
        let c = self.cos_phi(distance);
        (-1.0..=1.0).contains(&c).then(|| {
            let phi = c.acos();
            [wrap_pi(phi - self.psi0), wrap_pi(-phi - self.psi0)]
        })
    }

    /// The elbow's local rotation (lower frame → upper frame) at hinge angle
    /// `β`: `R(a, β)·T`.
    #[must_use]
    pub fn elbow_local(&self, hinge_angle: f64) -> DQuat {
        let (s, c) = (0.5 * hinge_angle).sin_cos();
        self.hinge_quat(s, c) * self.elbow_rest
    }

    /// `R(a, β)` from `sin(β/2)`, `cos(β/2)`.
    pub(crate) fn hinge_quat(&self, sin_half: f64, cos_half: f64) -> DQuat {
        let v = self.axis_upper * sin_half;
        DQuat::from_xyzw(v.x, v.y, v.z, cos_half)
    }

    /// The hinge angle of an elbow local rotation `R`: the twist about `a` of
    /// `R·T⁻¹`, `β = 2·atan2((R·T⁻¹)_xyz·a, (R·T⁻¹)_w)`. Exact for
    /// `R = elbow_local(β)`; for other rotations the swing part is dropped.
    /// Returns the representative inside the hinge limits if there is one,
    /// else the angle in `(−π, π]`.
    ///
    /// # Errors
    ///
    /// [`LimbIkError::NonFinite`] or [`LimbIkError::ZeroQuaternion`].
    pub fn hinge_angle_of(&self, elbow_local: DQuat) -> Result<f64, LimbIkError> {
        let q = unit_quat(elbow_local, "elbow local rotation")? * self.elbow_rest.inverse();
        let beta = 2.0 * q.xyz().dot(self.axis_upper).atan2(q.w);
        Ok(self.limits.wrap_inside(beta).unwrap_or(wrap_pi(beta)))
    }

    /// Wrist position, upper frame, at hinge angle `β`:
    /// `e + h2·a + cos β·w⊥ + sin β·(a × w⊥)` (Rodrigues).
    pub(crate) fn wrist_upper(&self, hinge_angle: f64) -> DVec3 {
        let (s, c) = hinge_angle.sin_cos();
        self.wrist_upper_sin_cos(s, c)
    }

    /// [`Limb::wrist_upper`] from `sin β`, `cos β`.
    pub(crate) fn wrist_upper_sin_cos(&self, s: f64, c: f64) -> DVec3 {
        self.elbow_upper
            + self.wrist_axial_upper
            + c * self.wrist_perp_upper
            + s * self.wrist_perp_turned_upper
    }

    /// `cos φ` of Eq. 7 for shoulder–wrist distance `distance`.
    fn cos_phi(&self, distance: f64) -> f64 {
        (self.k0 - distance * distance) / (2.0 * self.r1 * self.r2)
    }

    /// The hinge angle for a goal shoulder–wrist distance: a solution of
    /// Eq. 7 inside the limits (the one nearer `preferred` if both are), or
    /// else the limit-respecting angle whose distance is nearest the goal's.
    pub(crate) fn select_hinge(&self, distance: f64, preferred: f64) -> (f64, HingeCase) {
        let c = self.cos_phi(distance);
        if (-1.0..=1.0).contains(&c) {
            let phi = c.acos();
            let first = self.limits.wrap_inside(phi - self.psi0);
            let second = self.limits.wrap_inside(-phi - self.psi0);
            let chosen = match (first, second) {
                (Some(x), Some(y)) => {
                    if wrap_pi(x - preferred).abs() <= wrap_pi(y - preferred).abs() {
                        Some(x)
                    } else {
                        Some(y)
                    }
                }
                (Some(x), None) | (None, Some(x)) => Some(x),
                (None, None) => None,
            };
            if let Some(beta) = chosen {
                return (beta, HingeCase::Exact);
            }
        }
        // No solution inside the limits: the reachable distances over the
        // limits form the interval [reach_min, reach_max] and the goal lies
        // outside it, so the nearest reachable point is at one of its ends.
        let to_max = (distance - self.reach_max).abs();
        let to_min = (distance - self.reach_min).abs();
        if distance >= self.reach_max || to_max <= to_min {
            (self.hinge_at_reach_max, HingeCase::Stretched)
        } else {
            (self.hinge_at_reach_min, HingeCase::Folded)
        }
    }

    /// `σ` for the bend direction: `+1` if at `β` (else at the middle of the
    /// limits) the elbow lies on the side of `b = (n × x)`, `−1` if opposite;
    /// `(x, m)` is `unsigned_bend_upper(β)`.
    pub(crate) fn bend_sign_from(&self, x: DVec3, m: Option<DVec3>) -> f64 {
        if let Some(sign) = self.side_sign(x, m) {
            return sign;
        }
        for beta in [self.limits.midpoint(), PI / 2.0 - self.psi0] {
            let (x, m) = self.unsigned_bend_upper(beta);
            if let Some(sign) = self.side_sign(x, m) {
                return sign;
            }
        }
        1.0
    }

    /// The side of the elbow off the shoulder→wrist axis `x` along `m`,
    /// when clear of it.
    fn side_sign(&self, x: DVec3, m: Option<DVec3>) -> Option<f64> {
        let e = self.elbow_upper;
        let e_perp = e - e.dot(x) * x;
        let side = e_perp.dot(m?);
        (side.abs() > 1e-9 * self.l1).then(|| side.signum())
    }
}
