//! Joint limits as inequality penalties (Eq. 6) on a joint's local
//! rotation.

use glam::{DQuat, DVec3};

use crate::Error;

/// A range of motion for one joint, on its local rotation `q` (relative
/// to the parent).
///
/// The *twist* of `q` about a unit axis `a` (in the joint's frame) is the
/// angle of the twist factor of the swing–twist decomposition,
/// `τ(q) = 2·atan2(a · q.xyz, q.w)` (in `(−π, π]` for `w ≥ 0`); the
/// *swing* is the angle between `a` and `q·a`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointLimitKind {
    /// A hinge range: `min ≤ τ(q) ≤ max` about `axis_local` (radians).
    /// For elbows and knees.
    Hinge {
        /// The hinge axis in the joint's local frame (unit).
        axis_local: DVec3,
        /// The lower limit, radians.
        min: f64,
        /// The upper limit, radians.
        max: f64,
    },
    /// A ball joint's swing cone about `axis_local` (the bone direction):
    /// `swing(q) ≤ max_swing`, plus the twist range `twist_min ≤ τ(q) ≤
    /// twist_max` about the same axis.
    Cone {
        /// The cone axis in the joint's local frame (unit).
        axis_local: DVec3,
        /// The largest swing, radians, in `[0, π]`.
        max_swing: f64,
        /// The lower twist limit, radians.
        twist_min: f64,
        /// The upper twist limit, radians.
        twist_max: f64,
    },
    /// The joint turns only about `axis_local` (its own frame) relative to
    /// the IK's reference pose: the displacement `v` (`q = q_ref·exp(v)`)
    /// is held on the axis by two equality penalties on its components
    /// across it, `b·v = c·v = 0` (`a, b, c` orthonormal). This makes a ball
    /// joint a hinge for the numerical solver, as a closed-form limb's
    /// middle joint is in the hybrid one (see
    /// [`HybridSolver::hinge_axes`](super::HybridSolver::hinge_axes)).
    Axis {
        /// The axis in the joint's local frame (unit).
        axis_local: DVec3,
    },
}

/// A validated joint limit on one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    joint: usize,
    kind: JointLimitKind,
    weight: f64,
    /// Numbers of `kind` for the quick test of whether a rotation is
    /// inside (see [`Bounds`]).
    bounds: Bounds,
}

/// Precomputed from a limit's kind: `tan(min/2)` and `tan(max/2)` of its
/// twist range (for `w > 0` the twist `τ = 2·atan2(s, w)` is at least
/// `min` exactly when `s ≥ w·tan(min/2)`, so no `atan2` is needed to
/// see that a rotation is inside) and `cos(max_swing)` of a cone.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bounds {
    tan_lo: f64,
    tan_hi: f64,
    cos_swing: f64,
}

impl Bounds {
    fn of(kind: &JointLimitKind) -> Bounds {
        let (lo, hi, swing) = match *kind {
            JointLimitKind::Hinge { min, max, .. } => (min, max, std::f64::consts::PI),
            JointLimitKind::Cone {
                max_swing,
                twist_min,
                twist_max,
                ..
            } => (twist_min, twist_max, max_swing),
            JointLimitKind::Axis { .. } => (0.0, 0.0, 0.0),
        };
        Bounds {
            tan_lo: (0.5 * lo).tan(),
            tan_hi: (0.5 * hi).tan(),
            cos_swing: swing.cos(),
        }
    }

    /// Whether the twist of `q` about unit `a` is surely inside the range
    /// (false also where only the exact test can tell).
    fn twist_inside(&self, q: DQuat, a: DVec3) -> bool {
        let (s, w) = if q.w < 0.0 {
            (-a.dot(DVec3::new(q.x, q.y, q.z)), -q.w)
        } else {
            (a.dot(DVec3::new(q.x, q.y, q.z)), q.w)
        };
        w > 0.0 && s >= w * self.tan_lo && s <= w * self.tan_hi
    }
}

impl JointLimit {
    /// A limit on `joint`, with the default constraint weight.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for a zero or non-finite axis, a range
    /// with `min > max`, or bounds that are not finite or lie outside
    /// `[−π, π]` (the twist angle's range: a bound beyond it is either
    /// never reached or never met, and most likely degrees given for
    /// radians).
    pub fn new(joint: usize, kind: JointLimitKind) -> Result<Self, Error> {
        let bad = |what: &str| {
            Err(Error::joint(
                joint.to_string(),
                format!("joint limit on joint {joint}: {what}"),
            ))
        };
        let pi = std::f64::consts::PI;
        let in_turn = |a: f64, b: f64| (-pi..=pi).contains(&a) && (-pi..=pi).contains(&b);
        let kind = match kind {
            JointLimitKind::Hinge {
                axis_local,
                min,
                max,
            } => {
                if !(axis_local.is_finite() && axis_local.length() > 1e-12) {
                    return bad("hinge axis is zero or not finite");
                }
                if !(min.is_finite() && max.is_finite() && min <= max) {
                    return bad("hinge range must be finite with min <= max");
                }
                if !in_turn(min, max) {
                    return bad(&format!(
                        "hinge range {min}..{max} must lie in [-pi, pi] radians (degrees given?)"
                    ));
                }
                JointLimitKind::Hinge {
                    axis_local: axis_local.normalize(),
                    min,
                    max,
                }
            }
            JointLimitKind::Axis { axis_local } => {
                if !(axis_local.is_finite() && axis_local.length() > 1e-12) {
                    return bad("axis is zero or not finite");
                }
                JointLimitKind::Axis {
                    axis_local: axis_local.normalize(),
                }
            }
            JointLimitKind::Cone {
                axis_local,
                max_swing,
                twist_min,
                twist_max,
            } => {
                if !(axis_local.is_finite() && axis_local.length() > 1e-12) {
                    return bad("cone axis is zero or not finite");
                }
                if !(max_swing.is_finite() && (0.0..=std::f64::consts::PI).contains(&max_swing)) {
                    return bad("max swing must be in [0, pi]");
                }
                if !(twist_min.is_finite() && twist_max.is_finite() && twist_min <= twist_max) {
                    return bad("twist range must be finite with min <= max");
                }
                if !in_turn(twist_min, twist_max) {
                    return bad(&format!(
                        "twist range {twist_min}..{twist_max} must lie in [-pi, pi] radians (degrees given?)"
                    ));
                }
                JointLimitKind::Cone {
                    axis_local: axis_local.normalize(),
                    max_swing,
                    twist_min,
                    twist_max,
                }
            }
        };
        Ok(Self {
            joint,
            kind,
            weight: super::DEFAULT_CONSTRAINT_WEIGHT,
            bounds: Bounds::of(&kind),
        })
    }

    /// The same limit with penalty weight `weight`.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) unless `weight` is positive and finite.
    pub fn with_weight(mut self, weight: f64) -> Result<Self, Error> {
        if !(weight.is_finite() && weight > 0.0) {
            return Err(Error::out_of_range(
                "limit weight",
                weight,
                "a positive number",
            ));
        }
        self.weight = weight;
        Ok(self)
    }

    /// The limited joint.
    #[must_use]
    pub fn joint(&self) -> usize {
        self.joint
    }

    /// The limit.
    #[must_use]
    pub fn kind(&self) -> &JointLimitKind {
        &self.kind
    }

    /// The penalty weight.
    #[must_use]
    pub fn weight(&self) -> f64 {
        self.weight
    }

    /// How far the local rotation `q` is outside this limit, radians: 0
    /// inside it, else the largest excess of the twist past its range or
    /// (for a cone) of the swing past its largest. Always 0 for
    /// [`JointLimitKind::Axis`], which constrains a displacement from the
    /// IK's reference pose rather than the rotation itself.
    #[must_use]
    pub fn violation(&self, q: DQuat) -> f64 {
        let outside = |t: f64, min: f64, max: f64| (min - t).max(t - max).max(0.0);
        match self.kind {
            JointLimitKind::Axis { .. } => 0.0,
            JointLimitKind::Hinge { axis_local, .. } if self.bounds.twist_inside(q, axis_local) => {
                0.0
            }
            JointLimitKind::Hinge {
                axis_local,
                min,
                max,
            } => outside(twist(q, axis_local).0, min, max),
            JointLimitKind::Cone {
                axis_local,
                max_swing,
                twist_min,
                twist_max,
            } => {
                let swing = axis_local.dot(q * axis_local).clamp(-1.0, 1.0).acos();
                let t = if self.bounds.twist_inside(q, axis_local) {
                    0.5 * (twist_min + twist_max)
                } else {
                    twist(q, axis_local).0
                };
                (swing - max_swing)
                    .max(outside(t, twist_min, twist_max))
                    .max(0.0)
            }
        }
    }

    /// `q` turned about the limit's axis just far enough that its twist
    /// lies in the range of a [`Hinge`](JointLimitKind::Hinge) or a
    /// [`Cone`](JointLimitKind::Cone): `R(a, φ)·q` with `φ` the twist's
    /// distance to the nearer bound. A turn about `a` on the left adds its
    /// angle to the twist about `a` and keeps the swing (the angle between
    /// `a` and `q·a`); on a limb it is the hinge turning about its axis in
    /// the upper segment's frame. `q` itself when the twist is inside, and
    /// for [`JointLimitKind::Axis`].
    #[must_use]
    pub fn clamped(&self, q: DQuat) -> DQuat {
        let (axis, min, max) = match self.kind {
            JointLimitKind::Hinge {
                axis_local,
                min,
                max,
            } => (axis_local, min, max),
            JointLimitKind::Cone {
                axis_local,
                twist_min,
                twist_max,
                ..
            } => (axis_local, twist_min, twist_max),
            JointLimitKind::Axis { .. } => return q,
        };
        if self.bounds.twist_inside(q, axis) {
            return q;
        }
        let t = twist(q, axis).0;
        if (min..=max).contains(&t) {
            return q;
        }
        (DQuat::from_axis_angle(axis, t.clamp(min, max) - t) * q).normalize()
    }

    /// The constraint values `c ≥ 0` of this limit for the local rotation
    /// `q` (one for a hinge, two for a cone: swing, then twist), each with
    /// its gradient with respect to a local rotation `ω` applied on the
    /// right (`q·exp(ω)`). A value below zero is a violation, in radians
    /// (swing: in `cos` units); a met value's gradient may be left zero,
    /// and a twist well inside its range is reported as 0 without being
    /// computed (callers use only the violated values). None for [`JointLimitKind::Axis`], which
    /// acts on the displacement ([`JointLimit::displacement_rows`]).
    pub(crate) fn evaluate(&self, q: DQuat, out: &mut [(f64, DVec3); 2]) -> usize {
        match self.kind {
            JointLimitKind::Axis { .. } => 0,
            JointLimitKind::Hinge {
                axis_local,
                min,
                max,
            } => {
                out[0] = self.twist_value(q, axis_local, min, max);
                1
            }
            JointLimitKind::Cone {
                axis_local,
                twist_min,
                twist_max,
                ..
            } => {
                // c = cos(swing) − cos(max_swing) = a·(q a) − cos(max_swing).
                // d(a·R a) for R → R·exp(ω): a·R(ω × a) = ω·(a × Rᵀa).
                let c = axis_local.dot(q * axis_local) - self.bounds.cos_swing;
                out[0] = if c < 0.0 {
                    (c, axis_local.cross(q.conjugate() * axis_local))
                } else {
                    (c, DVec3::ZERO)
                };
                out[1] = self.twist_value(q, axis_local, twist_min, twist_max);
                2
            }
        }
    }
}

impl JointLimit {
    /// The twist row of [`JointLimit::evaluate`]: `(0, 0)` where the quick
    /// test finds the twist inside, else the active side's value and
    /// gradient.
    fn twist_value(&self, q: DQuat, axis: DVec3, min: f64, max: f64) -> (f64, DVec3) {
        if self.bounds.twist_inside(q, axis) {
            return (0.0, DVec3::ZERO);
        }
        let (t, g) = twist(q, axis);
        range_value(t, g, min, max)
    }

    /// The number of residual rows of this limit in Eq. 6.
    pub(crate) fn rows(&self) -> usize {
        match self.kind {
            JointLimitKind::Hinge { .. } => 1,
            JointLimitKind::Cone { .. } | JointLimitKind::Axis { .. } => 2,
        }
    }

    /// For [`JointLimitKind::Axis`], the two directions `b`, `c` across the
    /// axis: the equality residuals are `b·v` and `c·v` of the joint's
    /// displacement `v` (their gradients `b` and `c`). None for the
    /// inequality kinds.
    pub(crate) fn displacement_rows(&self) -> Option<[DVec3; 2]> {
        match self.kind {
            JointLimitKind::Axis { axis_local } => {
                let (b, c) = axis_local.any_orthonormal_pair();
                Some([b, c])
            }
            _ => None,
        }
    }
}

/// The twist angle `τ = 2·atan2(a·v, w)` of `q = (v, w)` about unit `a`,
/// and its gradient with respect to a right-applied local rotation `ω`:
/// with `dq = ½·q·(ω, 0)`, `dτ = ω · (w·(w·a + a × v) + s·v) / (s² + w²)`,
/// `s = a·v`.
pub(crate) fn twist(q: DQuat, a: DVec3) -> (f64, DVec3) {
    let q = if q.w < 0.0 { -q } else { q };
    let v = DVec3::new(q.x, q.y, q.z);
    let w = q.w;
    let s = a.dot(v);
    let den = s * s + w * w;
    let t = 2.0 * s.atan2(w);
    if den < 1e-300 {
        // Half turn about an axis perpendicular to `a`: twist undefined.
        return (0.0, DVec3::ZERO);
    }
    let g = (w * (a * w + a.cross(v)) + v * s) / den;
    (t, g)
}

/// The active side of `min ≤ t ≤ max` as one value `c ≥ 0` with gradient.
fn range_value(t: f64, g: DVec3, min: f64, max: f64) -> (f64, DVec3) {
    let lo = t - min;
    let hi = max - t;
    if lo < hi { (lo, g) } else { (hi, -g) }
}
