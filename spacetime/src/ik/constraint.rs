//! Kinematic constraints of one frame (paper Sec. 4.2, 5.1).

use std::sync::Arc;

use glam::{DQuat, DVec3};

use crate::Error;

/// A ground surface `y = h(x, z)` that a point may be kept on or above.
///
/// Law: `gradient` is the derivative of `height` (`(∂h/∂x, ∂h/∂z)`), so
/// IK gradients through the surface are exact.
pub trait HeightField: Send + Sync + std::fmt::Debug {
    /// The surface height at `(x, z)`, world units.
    fn height(&self, x: f64, z: f64) -> f64;
    /// `(∂h/∂x, ∂h/∂z)` at `(x, z)`.
    fn gradient(&self, x: f64, z: f64) -> (f64, f64);
}

/// The flat ground `y = height`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatGround {
    /// Its height, world units.
    pub height: f64,
}

impl HeightField for FlatGround {
    fn height(&self, _x: f64, _z: f64) -> f64 {
        self.height
    }
    fn gradient(&self, _x: f64, _z: f64) -> (f64, f64) {
        (0.0, 0.0)
    }
}

/// A point of the figure: a joint, or a point fixed in a joint's frame
/// (a heel, a toe tip, a hand's palm).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BodyPoint {
    /// The joint index.
    pub joint: usize,
    /// The point in the joint's local frame (zero: the joint itself).
    pub offset_local: DVec3,
}

impl BodyPoint {
    /// The joint itself.
    #[must_use]
    pub fn joint(joint: usize) -> Self {
        Self {
            joint,
            offset_local: DVec3::ZERO,
        }
    }

    /// A point fixed in the joint's frame.
    #[must_use]
    pub fn at(joint: usize, offset_local: DVec3) -> Self {
        Self {
            joint,
            offset_local,
        }
    }
}

/// What a [`Constraint`] asks of the pose.
#[derive(Clone, Debug)]
pub enum ConstraintKind {
    /// Equality: the point is at `target_world`.
    Position {
        /// The constrained point.
        point: BodyPoint,
        /// Its goal, world coordinates.
        target_world: DVec3,
    },
    /// Equality: the joint's world orientation is `target_world`.
    Orientation {
        /// The joint.
        joint: usize,
        /// Its goal frame, local to world.
        target_world: DQuat,
    },
    /// Inequality: `n · p ≥ d` — the point on or above the plane with unit
    /// normal `normal` at signed distance `distance` from the origin.
    AbovePlane {
        /// The point.
        point: BodyPoint,
        /// The plane's unit normal (world).
        normal: DVec3,
        /// `d` in `n · p ≥ d`, world units.
        distance: f64,
    },
    /// Inequality: `p.y ≥ h(p.x, p.z)` — on or above a height field
    /// (a foot on terrain).
    AboveSurface {
        /// The point.
        point: BodyPoint,
        /// The surface.
        surface: Arc<dyn HeightField>,
    },
    /// Inequality: `p.y ≤ max_height` — below a height (a head under a
    /// doorway).
    BelowHeight {
        /// The point.
        point: BodyPoint,
        /// The ceiling, world units.
        max_height: f64,
    },
}

impl ConstraintKind {
    /// The constraint in words for messages: its kind, the joint by index
    /// (the constraint does not know the skeleton's names) and its target,
    /// e.g. `the position constraint on joint 9 (target 1e13, 0, 0)`.
    #[must_use]
    pub fn describe(&self) -> String {
        let v = |v: DVec3| format!("{}, {}, {}", v.x, v.y, v.z);
        let on = |p: &BodyPoint| {
            if p.offset_local == DVec3::ZERO {
                format!("joint {}", p.joint)
            } else {
                format!("the point ({}) of joint {}", v(p.offset_local), p.joint)
            }
        };
        match self {
            ConstraintKind::Position {
                point,
                target_world,
            } => format!(
                "the position constraint on {} (target {})",
                on(point),
                v(*target_world)
            ),
            ConstraintKind::Orientation {
                joint,
                target_world,
            } => format!(
                "the orientation constraint on joint {joint} (target quaternion x, y, z, w = {}, {}, {}, {})",
                target_world.x, target_world.y, target_world.z, target_world.w
            ),
            ConstraintKind::AbovePlane {
                point,
                normal,
                distance,
            } => format!(
                "the above-plane constraint on {} (normal {}, distance {distance})",
                on(point),
                v(*normal)
            ),
            ConstraintKind::AboveSurface { point, .. } => {
                format!("the above-surface constraint on {}", on(point))
            }
            ConstraintKind::BelowHeight { point, max_height } => format!(
                "the below-height constraint on {} (height {max_height})",
                on(point)
            ),
        }
    }
}

/// `q / |q|` for a finite non-zero `q`, also when `|q|²` overflows (the
/// components are scaled down first; plain normalisation gives zero).
pub(crate) fn normalize_quat(q: DQuat) -> DQuat {
    if q.length().is_finite() {
        q.normalize()
    } else {
        let s = q.x.abs().max(q.y.abs()).max(q.z.abs()).max(q.w.abs());
        (q / s).normalize()
    }
}

/// One weighted constraint: its kind and the weight `ω_i` of its penalty
/// in Eq. 6.
#[derive(Clone, Debug)]
pub struct Constraint {
    kind: ConstraintKind,
    weight: f64,
    contact: bool,
    ease: f64,
}

/// The default penalty weight `ω`. Residuals are measured in units of the
/// character's height (radians for orientations), and the default
/// rigidity is about 1, so the penalty leaves a violation of about
/// `|x|/ω ≈ 1e-7` of the height.
pub const DEFAULT_CONSTRAINT_WEIGHT: f64 = 1e6;

/// The largest magnitude of a constraint's coordinates (target, offset,
/// plane distance after normalising the normal, height), world units: the
/// BVH reader's bound on a clip's values. Larger ones are certainly
/// wrong, and their squares in Eq. 6 overflow (from about 1e150).
const MAX_COORDINATE: f64 = 1e12;

/// The largest penalty weight: 10⁶ times the default, which already meets
/// goals to about 1e-7 of the height (`√(2ω)` overflows near 1e308).
const MAX_WEIGHT: f64 = 1e12;

impl Constraint {
    /// A constraint with the default weight.
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for a non-finite target, a zero plane
    /// normal or orientation, a coordinate (target, offset, plane distance,
    /// height) beyond ±10¹², or a joint index that the caller will find out
    /// of range (checked by the solvers against their skeleton).
    pub fn new(kind: ConstraintKind) -> Result<Self, Error> {
        Self::with_weight(kind, DEFAULT_CONSTRAINT_WEIGHT)
    }

    /// A constraint with weight `0 < ω ≤ 10¹²`.
    ///
    /// # Errors
    /// As [`Constraint::new`], and for a weight that is not positive and
    /// at most 10¹².
    pub fn with_weight(kind: ConstraintKind, weight: f64) -> Result<Self, Error> {
        if !(weight.is_finite() && weight > 0.0 && weight <= MAX_WEIGHT) {
            return Err(Error::out_of_range(
                "constraint weight",
                weight,
                format!("a positive number up to {MAX_WEIGHT:e}"),
            ));
        }
        let finite_point = |p: &BodyPoint| p.offset_local.is_finite();
        let ok = match &kind {
            ConstraintKind::Position {
                point,
                target_world,
            } => finite_point(point) && target_world.is_finite(),
            ConstraintKind::Orientation { target_world, .. } => {
                target_world.is_finite() && target_world.length() > 1e-9
            }
            ConstraintKind::AbovePlane {
                point,
                normal,
                distance,
            } => {
                finite_point(point)
                    && normal.is_finite()
                    && normal.length() > 1e-12
                    && distance.is_finite()
            }
            ConstraintKind::AboveSurface { point, .. } => finite_point(point),
            ConstraintKind::BelowHeight { point, max_height } => {
                finite_point(point) && max_height.is_finite()
            }
        };
        if !ok {
            return Err(Error::NotFinite {
                what: format!("{} has a non-finite or degenerate target", kind.describe()),
            });
        }
        let kind = match kind {
            ConstraintKind::AbovePlane {
                point,
                mut normal,
                mut distance,
            } => {
                if !normal.length().is_finite() {
                    // |n|² overflows (components near 1e154 and up):
                    // scale first, or `n / |n|` would be the zero vector.
                    let s = normal.abs().max_element();
                    normal /= s;
                    distance /= s;
                }
                let n = normal.length();
                ConstraintKind::AbovePlane {
                    point,
                    normal: normal / n,
                    distance: distance / n,
                }
            }
            ConstraintKind::Orientation {
                joint,
                target_world,
            } => ConstraintKind::Orientation {
                joint,
                target_world: normalize_quat(target_world),
            },
            k => k,
        };
        let near = |v: DVec3| v.abs().max_element() <= MAX_COORDINATE;
        let in_range = match &kind {
            ConstraintKind::Position {
                point,
                target_world,
            } => near(point.offset_local) && near(*target_world),
            ConstraintKind::Orientation { .. } => true,
            ConstraintKind::AbovePlane {
                point, distance, ..
            } => near(point.offset_local) && distance.abs() <= MAX_COORDINATE,
            ConstraintKind::AboveSurface { point, .. } => near(point.offset_local),
            ConstraintKind::BelowHeight { point, max_height } => {
                near(point.offset_local) && max_height.abs() <= MAX_COORDINATE
            }
        };
        if !in_range {
            return Err(Error::NotFinite {
                what: format!(
                    "{} has a coordinate beyond ±{MAX_COORDINATE:e}",
                    kind.describe()
                ),
            });
        }
        Ok(Self {
            kind,
            weight,
            contact: false,
            ease: 1.0,
        })
    }

    /// A position constraint on a point, with the default weight.
    ///
    /// # Errors
    /// When the target is not finite.
    pub fn position(point: BodyPoint, target_world: DVec3) -> Result<Self, Error> {
        Self::new(ConstraintKind::Position {
            point,
            target_world,
        })
    }

    /// An orientation constraint on a joint, with the default weight.
    ///
    /// # Errors
    /// When the target is not finite or is the zero quaternion.
    pub fn orientation(joint: usize, target_world: DQuat) -> Result<Self, Error> {
        Self::new(ConstraintKind::Orientation {
            joint,
            target_world,
        })
    }

    /// The same constraint marked as a ground contact (a planted foot)
    /// or not. The fitter's initial guess (Sec. 4.5) shifts the root by
    /// the average shift of the contact constraints only, so a dragged
    /// hand does not move the whole body.
    #[must_use]
    pub fn as_contact(mut self, contact: bool) -> Self {
        self.contact = contact;
        self
    }

    /// Whether this is a ground-contact constraint.
    #[must_use]
    pub fn is_contact(&self) -> bool {
        self.contact
    }

    /// The same constraint eased in or out by `ease ∈ (0, 1]` (1, the
    /// default, is the constraint in full).
    ///
    /// An eased equality asks the pose to move the fraction `ease` of the
    /// way from its reference towards the goal: the fitter hands the IK at
    /// each level the goal [`Constraint::eased_from`] the point's (or
    /// joint's) place in that level's reference pose `m_{k−1}(t_j)`. An
    /// eased goal guides, it is not a requirement: the fit's error reports
    /// (and the error `fit_motion_global` stops at) leave it out.
    /// Ramping `ease` over the frames where a hold begins or ends (a foot
    /// landing, lifting) lets each level's displacement rise and fall
    /// smoothly instead of stepping between a constrained frame and the
    /// next unconstrained one. Given a constraint directly, the numerical
    /// objective (Eq. 6) weighs its penalty by `ease²` (so the single
    /// global optimisation of `fit_motion_global` minimises the same
    /// eased errors) and closed-form limbs meet it in full. Inequalities
    /// are never moved (`ease` only scales their penalty and error).
    ///
    /// # Errors
    /// An argument error ([`Error::is_argument`]) for `ease` outside `(0, 1]` or not
    /// finite.
    pub fn with_ease(mut self, ease: f64) -> Result<Self, Error> {
        if !(ease.is_finite() && ease > 0.0 && ease <= 1.0) {
            return Err(Error::out_of_range(
                "constraint ease",
                ease,
                "a number in (0, 1]",
            ));
        }
        self.ease = ease;
        Ok(self)
    }

    /// Its ease, in `(0, 1]` (see [`Constraint::with_ease`]).
    #[must_use]
    pub fn ease(&self) -> f64 {
        self.ease
    }

    /// The goal that eases this constraint from where the pose has its
    /// point (`point_world`, the constrained body point's world position)
    /// and joint (`rotation_world`, the joint's world rotation), as a
    /// constraint in full (ease 1):
    ///
    /// * position: `p + s·(target − p)`;
    /// * orientation: `slerp(R, target, s)` (the shorter way);
    /// * inequalities: themselves.
    #[must_use]
    pub fn eased_from(&self, point_world: DVec3, rotation_world: DQuat) -> Constraint {
        let s = self.ease;
        let kind = match &self.kind {
            ConstraintKind::Position {
                point,
                target_world,
            } => ConstraintKind::Position {
                point: *point,
                target_world: point_world + s * (*target_world - point_world),
            },
            ConstraintKind::Orientation {
                joint,
                target_world,
            } => {
                let t = if rotation_world.dot(*target_world) < 0.0 {
                    -*target_world
                } else {
                    *target_world
                };
                ConstraintKind::Orientation {
                    joint: *joint,
                    target_world: normalize_quat(rotation_world.slerp(t, s)),
                }
            }
            k => k.clone(),
        };
        Constraint {
            kind,
            weight: self.weight,
            contact: self.contact,
            ease: 1.0,
        }
    }

    /// What the constraint asks.
    #[must_use]
    pub fn kind(&self) -> &ConstraintKind {
        &self.kind
    }

    /// Its penalty weight `ω`.
    #[must_use]
    pub fn weight(&self) -> f64 {
        self.weight
    }

    /// The joint it acts on.
    #[must_use]
    pub fn joint(&self) -> usize {
        match &self.kind {
            ConstraintKind::Position { point, .. }
            | ConstraintKind::AbovePlane { point, .. }
            | ConstraintKind::AboveSurface { point, .. }
            | ConstraintKind::BelowHeight { point, .. } => point.joint,
            ConstraintKind::Orientation { joint, .. } => *joint,
        }
    }

    /// Whether it is an equality (position, orientation) rather than an
    /// inequality.
    #[must_use]
    pub fn is_equality(&self) -> bool {
        matches!(
            self.kind,
            ConstraintKind::Position { .. } | ConstraintKind::Orientation { .. }
        )
    }

    /// The number of residual components (3 for position and orientation,
    /// 1 for the inequalities).
    #[must_use]
    pub fn residual_len(&self) -> usize {
        if self.is_equality() { 3 } else { 1 }
    }
}
