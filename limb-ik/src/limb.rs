//! The limb: rest geometry of a shoulder (ball) – elbow (hinge) – wrist
//! (ball) chain, validated and compiled once.

use std::f64::consts::PI;

use glam::{DQuat, DVec3};

use crate::finite::{direction_and_length, finite_vec, unit_quat, unit_vec};
use crate::limits::wrap_pi;
use crate::{HingeLimits, LimbIkError};

/// Shortest accepted bone length (world units).
pub const MIN_SEGMENT_LENGTH: f64 = 1e-9;
/// Longest accepted bone length (world units).
pub const MAX_SEGMENT_LENGTH: f64 = 1e9;
/// Smallest accepted `r1 / l1` and `r2 / l2`: the hinge axis must pass
/// the shoulder and the wrist at a distance.
pub const MIN_AXIS_DISTANCE_RATIO: f64 = 1e-6;
/// Smallest accepted sine of the angle between pole and fallback pole.
pub const MIN_POLE_SINE: f64 = 1e-3;

/// A validated limb, ready to solve. Built by [`LimbBuilder`] (or
/// [`Limb::new`] for the plain case); `Copy`, no heap.
///
/// # Frames
///
/// * **parent** frame: the frame of the shoulder's parent joint (torso,
///   pelvis), given per solve as a world rotation.
/// * **upper** frame: the upper segment's frame, the child frame of the
///   shoulder joint. The shoulder sits at its origin; the shoulder's local
///   rotation maps upper-frame vectors into the parent frame.
/// * **lower** frame: the lower segment's frame, the child frame of the
///   elbow joint, its origin at the elbow. The elbow's local rotation maps
///   lower-frame vectors into the upper frame.
///
/// # Geometry
///
/// In the upper frame the elbow sits at `e` (`l1 = |e|`) and the hinge axis
/// is the line through `e` with unit direction `a`. In the lower frame the
/// wrist sits at `w` (`l2 = |w|`). The elbow's local rotation is
///
/// ```text
/// R_elbow(β) = R(a, β) · T
/// ```
///
/// with `β` the hinge angle and `T` the fixed *elbow rest rotation*
/// (identity for a true hinge; the kept twist/carrying rotation for a
/// captured ball-jointed elbow, see [`LimbBuilder::from_reference_pose`]).
/// So in the upper frame the wrist is at `e + R(a, β)·T·w`.
///
/// `r1` is the distance from the hinge axis to the shoulder, `r2` from the
/// axis to the wrist; neither needs to equal the bone length (axes that do
/// not meet the bones at right angles are exact).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limb {
    pub(crate) elbow_upper: DVec3,
    pub(crate) axis_upper: DVec3,
    pub(crate) wrist_lower: DVec3,
    pub(crate) elbow_rest: DQuat,
    pub(crate) wrist_rest: DQuat,
    pub(crate) limits: HingeLimits,
    pub(crate) pole_parent: DVec3,
    pub(crate) fallback_pole_parent: DVec3,
    pub(crate) reference_hinge_angle: f64,
    /// `l1`, `l2`.
    pub(crate) l1: f64,
    pub(crate) l2: f64,
    /// Signed axial coordinates (along `a`, from the elbow) of the shoulder
    /// (`h1 = −e·a`) and of the wrist (`h2 = (T·w)·a`).
    pub(crate) h1: f64,
    pub(crate) h2: f64,
    pub(crate) r1: f64,
    pub(crate) r2: f64,
    /// Signed angle about `a` from the shoulder's to the wrist's projection
    /// at `β = 0`.
    pub(crate) psi0: f64,
    /// `l1² + l2² − 2·h1·h2`.
    pub(crate) k0: f64,
    /// `(T·w)` split along `a`: axial part, perpendicular part, and the
    /// perpendicular part turned by 90° about `a`.
    pub(crate) wrist_axial_upper: DVec3,
    pub(crate) wrist_perp_upper: DVec3,
    pub(crate) wrist_perp_turned_upper: DVec3,
    /// `σ = ±1`, orientation of the bend direction (see `swivel.rs`).
    pub(crate) bend_sign: f64,
    pub(crate) reach_min: f64,
    pub(crate) reach_max: f64,
    pub(crate) hinge_at_reach_min: f64,
    pub(crate) hinge_at_reach_max: f64,
    /// Shoulder–wrist direction used when the goal is on the shoulder.
    pub(crate) rest_direction_parent: DVec3,
}

/// Builds a [`Limb`] from its rest geometry (see [`Limb`] for frames and
/// symbols). Setters chain; [`LimbBuilder::build`] validates everything at
/// once.
///
/// Defaults: elbow rest rotation `T` and wrist rest rotation identity, hinge
/// limits [`HingeLimits::unlimited`], the pole the limb's own bend direction
/// in its reference pose (so that pose has swivel angle 0), the fallback
/// pole the hinge axis there, projected across the shoulder–wrist axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimbBuilder {
    elbow_upper: DVec3,
    hinge_axis_upper: DVec3,
    wrist_lower: DVec3,
    elbow_rest_local: DQuat,
    wrist_rest_local: DQuat,
    hinge_limits: HingeLimits,
    poles_parent: Option<(DVec3, DVec3)>,
    reference_shoulder_local: DQuat,
    reference_hinge_angle: f64,
    /// `(sin β_ref, cos β_ref)`.
    reference_hinge_sin_cos: (f64, f64),
    /// Every field is as [`LimbBuilder::from_reference_pose`] checked it
    /// (finite vectors, unit axis and rotations): the build need not check
    /// them again. Cleared by the setters that replace one.
    checked: bool,
}

/// A reference pose of a captured (mocap) limb whose elbow is a ball joint:
/// three joint positions and the rig's own rotations, for
/// [`LimbBuilder::from_reference_pose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferencePose {
    /// World rotation of the shoulder's parent frame.
    pub parent_rotation_world: DQuat,
    /// Shoulder joint position, world.
    pub shoulder_position_world: DVec3,
    /// Elbow joint position, world.
    pub elbow_position_world: DVec3,
    /// Wrist joint position, world.
    pub wrist_position_world: DVec3,
    /// The rig's shoulder local rotation (upper frame → parent frame).
    pub shoulder_local: DQuat,
    /// The rig's elbow local rotation (lower frame → upper frame), any
    /// rotation: twist is kept.
    pub elbow_local: DQuat,
    /// The rig's wrist local rotation (hand frame → lower frame); kept when a
    /// solve has no goal orientation.
    pub wrist_local: DQuat,
    /// Hinge axis, upper frame, for a straight reference limb (no plane).
    /// If `None` there, the axis is taken from the elbow rotation's own axis.
    pub fallback_hinge_axis_upper: Option<DVec3>,
}

impl Limb {
    /// A true-hinge limb with default options:
    /// `LimbBuilder::new(elbow_upper, hinge_axis_upper, wrist_lower).build()`.
    ///
    /// # Errors
    ///
    /// As [`LimbBuilder::build`].
    pub fn new(
        elbow_upper: DVec3,
        hinge_axis_upper: DVec3,
        wrist_lower: DVec3,
    ) -> Result<Self, LimbIkError> {
        LimbBuilder::new(elbow_upper, hinge_axis_upper, wrist_lower).build()
    }

    /// Upper segment length `l1 = |e|`.
    #[must_use]
    pub fn upper_length(&self) -> f64 {
        self.l1
    }

    /// Lower segment length `l2 = |w|`.
    #[must_use]
    pub fn lower_length(&self) -> f64 {
        self.l2
    }

    /// `r1`: distance from the hinge axis line to the shoulder.
    #[must_use]
    pub fn shoulder_axis_distance(&self) -> f64 {
        self.r1
    }

    /// `r2`: distance from the hinge axis line to the wrist.
    #[must_use]
    pub fn wrist_axis_distance(&self) -> f64 {
        self.r2
    }

    /// Elbow position `e`, upper frame.
    #[must_use]
    pub fn elbow_upper(&self) -> DVec3 {
        self.elbow_upper
    }

    /// Unit hinge axis `a`, upper frame.
    #[must_use]
    pub fn hinge_axis_upper(&self) -> DVec3 {
        self.axis_upper
    }

    /// Wrist position `w`, lower frame.
    #[must_use]
    pub fn wrist_lower(&self) -> DVec3 {
        self.wrist_lower
    }

    /// Elbow rest rotation `T` in `R_elbow(β) = R(a, β)·T`.
    #[must_use]
    pub fn elbow_rest_local(&self) -> DQuat {
        self.elbow_rest
    }

    /// Wrist local rotation kept by solves without a goal orientation.
    #[must_use]
    pub fn wrist_rest_local(&self) -> DQuat {
        self.wrist_rest
    }

    /// The hinge limits.
    #[must_use]
    pub fn hinge_limits(&self) -> HingeLimits {
        self.limits
    }

    /// Unit pole, parent frame: the reference direction of swivel angles.
    #[must_use]
    pub fn pole_parent(&self) -> DVec3 {
        self.pole_parent
    }

    /// Unit fallback pole, parent frame.
    #[must_use]
    pub fn fallback_pole_parent(&self) -> DVec3 {
        self.fallback_pole_parent
    }

    /// Hinge angle of the reference pose (0 for [`LimbBuilder::new`]).
    #[must_use]
    pub fn reference_hinge_angle(&self) -> f64 {
        self.reference_hinge_angle
    }

    /// `(min, max)` shoulder–wrist distance reachable within the hinge
    /// limits.
    #[must_use]
    pub fn reach(&self) -> (f64, f64) {
        (self.reach_min, self.reach_max)
    }
}

impl LimbBuilder {
    /// Rest geometry: elbow position `e` and hinge axis direction `a` (any
    /// length) in the upper frame, wrist position `w` in the lower frame.
    #[must_use]
    pub fn new(elbow_upper: DVec3, hinge_axis_upper: DVec3, wrist_lower: DVec3) -> Self {
        Self {
            elbow_upper,
            hinge_axis_upper,
            wrist_lower,
            elbow_rest_local: DQuat::IDENTITY,
            wrist_rest_local: DQuat::IDENTITY,
            hinge_limits: HingeLimits::unlimited(),
            poles_parent: None,
            reference_shoulder_local: DQuat::IDENTITY,
            reference_hinge_angle: 0.0,
            reference_hinge_sin_cos: (0.0, 1.0),
            checked: false,
        }
    }

    /// A limb from a captured reference pose whose elbow is a ball joint.
    ///
    /// * `l1`, `l2`, `e`, `w` come from the joint positions, expressed in the
    ///   upper and lower frames of the rig's rotations.
    /// * The hinge axis is the normal of the shoulder–elbow–wrist plane,
    ///   `a ∝ (E − S) × (W − E)` (so flexing the reference pose further is a
    ///   positive hinge angle). For a straight reference limb it is
    ///   `fallback_hinge_axis_upper`, or else the rotation axis of the rig's
    ///   elbow rotation; either is projected across the upper bone.
    /// * The rig's elbow rotation is split as `R_elbow = R(a, β_ref) · T`
    ///   with `R(a, β_ref)` its twist about `a` (swing–twist decomposition,
    ///   `β_ref = 2·atan2(q_xyz·a, q_w)`) and `T = R(a, −β_ref)·R_elbow` the
    ///   remainder, which solves keep. The solver changes only `β`, so an
    ///   edited captured arm keeps its twist and carrying angle.
    /// * The wrist rest rotation is the rig's wrist rotation; the default
    ///   pole is the reference bend direction, so the reference pose has
    ///   swivel angle 0 and hinge angle [`Limb::reference_hinge_angle`].
    ///
    /// # Errors
    ///
    /// [`LimbIkError::NonFinite`], [`LimbIkError::ZeroQuaternion`] for bad
    /// input, [`LimbIkError::StraightReferenceLimb`] if no axis can be found;
    /// bone-length errors surface from [`LimbBuilder::build`].
    pub fn from_reference_pose(pose: &ReferencePose) -> Result<Self, LimbIkError> {
        let parent = unit_quat(pose.parent_rotation_world, "parent rotation")?;
        let shoulder_local = unit_quat(pose.shoulder_local, "shoulder local rotation")?;
        let elbow_local = unit_quat(pose.elbow_local, "elbow local rotation")?;
        let wrist_local = unit_quat(pose.wrist_local, "wrist local rotation")?;
        let s = finite_vec(pose.shoulder_position_world, "shoulder position")?;
        let e = finite_vec(pose.elbow_position_world, "elbow position")?;
        let w = finite_vec(pose.wrist_position_world, "wrist position")?;
        let upper_bone_world = finite_vec(e - s, "elbow − shoulder")?;
        let lower_bone_world = finite_vec(w - e, "wrist − elbow")?;
        // Both bones in the upper frame: the elbow offset, the lower bone
        // (turned back by the elbow rotation, the wrist offset) and their
        // plane's normal, from the bones' directions (no overflow).
        let to_upper = (parent * shoulder_local).inverse();
        let elbow_upper = to_upper * upper_bone_world;
        let lower_bone_upper = to_upper * lower_bone_world;
        let wrist_lower = elbow_local.inverse() * lower_bone_upper;

        let bone_dir_upper = direction_and_length(elbow_upper).map(|(d, _)| d);
        let across = |v: DVec3| -> Option<DVec3> {
            let v = direction_and_length(v)?.0;
            let p = match bone_dir_upper {
                Some(d) => v - v.dot(d) * d,
                None => v,
            };
            let (dir, len) = direction_and_length(p)?;
            (len > 1e-6).then_some(dir)
        };
        let normal = match (bone_dir_upper, direction_and_length(lower_bone_upper)) {
            (Some(u), Some((l, _))) => u.cross(l),
            _ => DVec3::ZERO,
        };
        let sine = normal.length();
        let axis_upper = if sine > 1e-6 {
            Some(normal / sine)
        } else {
            None
        };
        let axis_upper = match axis_upper {
            Some(a) => a,
            None => {
                let from_caller = match pose.fallback_hinge_axis_upper {
                    Some(f) => across(finite_vec(f, "fallback hinge axis")?),
                    None => None,
                };
                let from_elbow = || across(elbow_local.xyz());
                from_caller
                    .or_else(from_elbow)
                    .ok_or(LimbIkError::StraightReferenceLimb)?
            }
        };

        // β_ref = 2·atan2(s, c) (wrapped to (−π, π]), s = q_xyz·a, c = q_w:
        // its half angle's sine and cosine are (s, c)/|(s, c)|, negated where
        // the wrap turned the half angle by π, and give R(a, −β_ref) and
        // sin β_ref, cos β_ref without evaluating them again.
        let (s, c) = (elbow_local.xyz().dot(axis_upper), elbow_local.w);
        let beta_ref = wrap_pi(2.0 * s.atan2(c));
        let r = (s * s + c * c).sqrt();
        let (sin_half, cos_half) = if r > 1e-150 {
            let sign = if c < 0.0 || (c == 0.0 && s < 0.0) {
                -1.0
            } else {
                1.0
            };
            (sign * s / r, sign * c / r)
        } else {
            (0.5 * beta_ref).sin_cos()
        };
        let turn_back = axis_upper * -sin_half;
        let elbow_rest = (DQuat::from_xyzw(turn_back.x, turn_back.y, turn_back.z, cos_half)
            * elbow_local)
            .normalize();
        let reference_hinge_sin_cos = (
            2.0 * sin_half * cos_half,
            (cos_half - sin_half) * (cos_half + sin_half),
        );
        Ok(Self {
            elbow_upper,
            hinge_axis_upper: axis_upper,
            wrist_lower,
            elbow_rest_local: elbow_rest,
            wrist_rest_local: wrist_local,
            hinge_limits: HingeLimits::unlimited(),
            poles_parent: None,
            reference_shoulder_local: shoulder_local,
            reference_hinge_angle: beta_ref,
            reference_hinge_sin_cos,
            checked: true,
        })
    }

    /// The reference hinge angle `β_ref` (radians): the twist of the
    /// reference elbow rotation about the hinge axis (0 for
    /// [`LimbBuilder::new`]).
    #[must_use]
    pub fn reference_hinge_angle(&self) -> f64 {
        self.reference_hinge_angle
    }

    /// Hinge limits (default unlimited).
    #[must_use]
    pub fn hinge_limits(mut self, limits: HingeLimits) -> Self {
        self.hinge_limits = limits;
        self
    }

    /// Elbow rest rotation `T` in `R_elbow(β) = R(a, β)·T` (default
    /// identity).
    #[must_use]
    pub fn elbow_rest_local(mut self, rest: DQuat) -> Self {
        self.elbow_rest_local = rest;
        self.checked = false;
        self
    }

    /// Wrist local rotation kept by solves without a goal orientation
    /// (default identity).
    #[must_use]
    pub fn wrist_rest_local(mut self, rest: DQuat) -> Self {
        self.wrist_rest_local = rest;
        self.checked = false;
        self
    }

    /// The swivel reference: `pole` (parent frame), and `fallback` (parent
    /// frame) used when the shoulder–wrist axis points along the pole. Need
    /// not be unit; must not be parallel.
    #[must_use]
    pub fn poles_parent(mut self, pole: DVec3, fallback: DVec3) -> Self {
        self.poles_parent = Some((pole, fallback));
        self
    }

    /// Validates and compiles the limb.
    ///
    /// # Errors
    ///
    /// * [`LimbIkError::NonFinite`] for NaN/infinite vectors.
    /// * [`LimbIkError::SegmentLength`] if `|e|` or `|w|` is outside
    ///   [[`MIN_SEGMENT_LENGTH`], [`MAX_SEGMENT_LENGTH`]].
    /// * [`LimbIkError::ZeroDirection`] for a zero hinge axis or pole.
    /// * [`LimbIkError::HingeAxisThroughJoint`] if `r1 < 1e-6·l1` or
    ///   `r2 < 1e-6·l2` ([`MIN_AXIS_DISTANCE_RATIO`]).
    /// * [`LimbIkError::ZeroQuaternion`] for a zero rest rotation.
    /// * [`LimbIkError::ParallelPoles`] if `|pole × fallback| <`
    ///   [`MIN_POLE_SINE`] (unit vectors).
    pub fn build(&self) -> Result<Limb, LimbIkError> {
        self.build_limited(|_| Ok((self.hinge_limits, None)))
    }

    /// [`LimbBuilder::build`] with the hinge limited to the reference's
    /// side of straight, in place of the builder's limits: `[β_s, β_s + π]`
    /// when the reference hinge angle lies on that side of the straight
    /// angle `β_s = π − ψ0` (or within 1e-6 rad of it: a straight
    /// reference bends the positive way), else `[β_s − π, β_s]`. Elbows and
    /// knees bend one way; so limited, a solve never picks the mirrored
    /// bend (the same elbow point at swivel `θ + π`).
    ///
    /// # Errors
    ///
    /// As [`LimbBuilder::build`].
    pub fn build_one_sided(&self) -> Result<Limb, LimbIkError> {
        self.build_limited(|psi0| {
            let straight = wrap_pi(PI - psi0);
            Ok(if wrap_pi(self.reference_hinge_angle - straight) >= -1e-6 {
                (HingeLimits::new(straight, straight + PI)?, Some(true))
            } else {
                (HingeLimits::new(straight - PI, straight)?, Some(false))
            })
        })
    }

    /// The build, with the hinge limits of `limits(ψ0)`, which also says
    /// whether they are one-sided with the straight angle at their min
    /// (`Some(true)`) or max (`Some(false)`).
    fn build_limited(
        &self,
        limits: impl FnOnce(f64) -> Result<(HingeLimits, Option<bool>), LimbIkError>,
    ) -> Result<Limb, LimbIkError> {
        let (e, w, a, elbow_rest, wrist_rest, reference_shoulder_local) = if self.checked {
            (
                self.elbow_upper,
                self.wrist_lower,
                self.hinge_axis_upper,
                self.elbow_rest_local,
                self.wrist_rest_local,
                self.reference_shoulder_local,
            )
        } else {
            if !self.reference_hinge_angle.is_finite() {
                return Err(LimbIkError::NonFinite {
                    what: "reference hinge angle",
                });
            }
            (
                finite_vec(self.elbow_upper, "elbow position (upper frame)")?,
                finite_vec(self.wrist_lower, "wrist position (lower frame)")?,
                unit_vec(self.hinge_axis_upper, "hinge axis")?,
                unit_quat(self.elbow_rest_local, "elbow rest rotation")?,
                unit_quat(self.wrist_rest_local, "wrist rest rotation")?,
                unit_quat(self.reference_shoulder_local, "reference shoulder rotation")?,
            )
        };
        let l1 = check_length(e, "upper")?;
        let l2 = check_length(w, "lower")?;

        let shoulder_from_elbow = -e;
        let h1 = shoulder_from_elbow.dot(a);
        let s_perp = shoulder_from_elbow - h1 * a;
        let r1 = s_perp.length();
        let w_eff = elbow_rest * w;
        let h2 = w_eff.dot(a);
        let w_perp = w_eff - h2 * a;
        let r2 = w_perp.length();
        if r1 < MIN_AXIS_DISTANCE_RATIO * l1 {
            return Err(LimbIkError::HingeAxisThroughJoint {
                joint: "shoulder",
                distance: r1,
                length: l1,
            });
        }
        if r2 < MIN_AXIS_DISTANCE_RATIO * l2 {
            return Err(LimbIkError::HingeAxisThroughJoint {
                joint: "wrist",
                distance: r2,
                length: l2,
            });
        }
        let psi0 = a.dot(s_perp.cross(w_perp)).atan2(s_perp.dot(w_perp));
        let k0 = l1 * l1 + l2 * l2 - 2.0 * h1 * h2;

        let mut limb = Limb {
            elbow_upper: e,
            axis_upper: a,
            wrist_lower: w,
            elbow_rest,
            wrist_rest,
            limits: HingeLimits::unlimited(),
            pole_parent: DVec3::X,
            fallback_pole_parent: DVec3::Y,
            reference_hinge_angle: self.reference_hinge_angle,
            l1,
            l2,
            h1,
            h2,
            r1,
            r2,
            psi0,
            k0,
            wrist_axial_upper: h2 * a,
            wrist_perp_upper: w_perp,
            wrist_perp_turned_upper: a.cross(w_perp),
            bend_sign: 1.0,
            reach_min: 0.0,
            reach_max: 0.0,
            hinge_at_reach_min: 0.0,
            hinge_at_reach_max: 0.0,
            rest_direction_parent: DVec3::X,
        };
        let (hinge_limits, straight_at_min) = limits(psi0)?;
        limb.limits = hinge_limits;
        match straight_at_min {
            Some(at_min) => limb.compile_reach_one_sided(at_min),
            None => limb.compile_reach(),
        }
        // The limb frame at the reference hinge angle, computed once for
        // the bend sign and the rest frame.
        let (sin_ref, cos_ref) = self.reference_hinge_sin_cos;
        let wrist_ref = limb.wrist_upper_sin_cos(sin_ref, cos_ref);
        let (x_ref, len_ref, m_ref) = limb.axis_and_unsigned_bend(wrist_ref);
        limb.bend_sign = limb.bend_sign_from(x_ref, m_ref);

        let rest_frame = limb.frame_upper_from(wrist_ref, x_ref, len_ref, m_ref);
        limb.rest_direction_parent = reference_shoulder_local * rest_frame.axis;
        let (pole, fallback) = match self.poles_parent {
            Some((p, f)) => (unit_vec(p, "pole")?, unit_vec(f, "fallback pole")?),
            None => (
                reference_shoulder_local * rest_frame.bend,
                reference_shoulder_local * rest_frame.axis.cross(rest_frame.bend),
            ),
        };
        let sine = pole.cross(fallback).length();
        if sine < MIN_POLE_SINE {
            return Err(LimbIkError::ParallelPoles {
                sine,
                min: MIN_POLE_SINE,
            });
        }
        limb.pole_parent = pole;
        limb.fallback_pole_parent = fallback;
        Ok(limb)
    }
}

impl Limb {
    /// Shoulder–wrist distance range over the hinge limits and where it is
    /// attained: limit ends, or the straightest (`ψ0 + β = π`) / most folded
    /// (`ψ0 + β = 0`) angle if inside the limits.
    fn compile_reach(&mut self) {
        let lo = self.limits.min();
        let hi = if self.limits.is_unlimited() {
            lo
        } else {
            self.limits.max()
        };
        // (angle, distance): at the straightest and most folded angles
        // `cos(ψ0 + β)` is ∓1 (to far below rounding: the angle is π or 0
        // plus whole turns, give or take an ulp, where cos is flat).
        let d_lo = self.distance_for_hinge_angle(lo);
        let d_hi = if hi == lo {
            d_lo
        } else {
            self.distance_for_hinge_angle(hi)
        };
        let mut candidates = [(lo, d_lo), (hi, d_hi), (lo, d_lo), (lo, d_lo)];
        if let Some(b) = self.limits.wrap_inside(PI - self.psi0) {
            candidates[2] = (b, self.distance_for_cos(-1.0));
        }
        if let Some(b) = self.limits.wrap_inside(-self.psi0) {
            candidates[3] = (b, self.distance_for_cos(1.0));
        }
        let (mut min_l, mut max_l) = (f64::INFINITY, f64::NEG_INFINITY);
        for (b, l) in candidates {
            if l < min_l {
                min_l = l;
                self.hinge_at_reach_min = b;
            }
            if l > max_l {
                max_l = l;
                self.hinge_at_reach_max = b;
            }
        }
        self.reach_min = min_l;
        self.reach_max = max_l;
    }

    /// [`Limb::compile_reach`] for limits half a turn wide with the
    /// straight angle (`ψ0 + β = π`) at their min (`at_min`) or max: the
    /// farthest reach there, the nearest at the other end, which folds the
    /// limb (`ψ0 + β = 0`). The same numbers: `cos(ψ0 + β)` at the ends is
    /// ∓1 to far below rounding (the ends are a few ulps from π − ψ0 and
    /// its half-turn), and ties keep the ends.
    fn compile_reach_one_sided(&mut self, at_min: bool) {
        let (lo, hi) = (self.limits.min(), self.limits.max());
        let (straight, folded) = if at_min { (lo, hi) } else { (hi, lo) };
        self.reach_max = self.distance_for_cos(-1.0);
        self.hinge_at_reach_max = straight;
        self.reach_min = self.distance_for_cos(1.0);
        self.hinge_at_reach_min = folded;
    }
}

fn check_length(v: DVec3, segment: &'static str) -> Result<f64, LimbIkError> {
    let length = direction_and_length(v).map_or(0.0, |(_, l)| l);
    if (MIN_SEGMENT_LENGTH..=MAX_SEGMENT_LENGTH).contains(&length) {
        Ok(length)
    } else {
        Err(LimbIkError::SegmentLength {
            segment,
            length,
            min: MIN_SEGMENT_LENGTH,
            max: MAX_SEGMENT_LENGTH,
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use super::*;

    /// The one-sided reach is bit for bit what the general
    /// `compile_reach` finds for the same limits, on either side.
    #[test]
    fn one_sided_reach_is_the_general_reach() {
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut checked, mut straight_at_max) = (0, 0);
        for i in 0..2000 {
            let n: Vec<f64> = (0..25).map(|_| next()).collect();
            let v = |i: usize| DVec3::new(n[i], n[i + 1], n[i + 2]);
            let q = |i: usize| DQuat::from_xyzw(n[i], n[i + 1], n[i + 2], n[i + 3]).normalize();
            // Every fourth reference straight: its axis is the fallback.
            let (s, d1) = (v(0), v(3));
            let d2 = if i % 4 == 0 { 0.7 * d1 } else { v(6) };
            let r = ReferencePose {
                parent_rotation_world: q(9),
                shoulder_position_world: s,
                elbow_position_world: s + d1,
                wrist_position_world: s + d1 + d2,
                shoulder_local: q(13),
                elbow_local: q(17),
                wrist_local: q(21),
                fallback_hinge_axis_upper: Some(v(22)),
            };
            // And every fourth a builder with β_ref = 0 and its own rest
            // rotation, which may lie on either side of straight.
            let b = if i % 4 == 1 {
                Ok(LimbBuilder::new(d1, v(6), v(9)).elbow_rest_local(q(13)))
            } else {
                LimbBuilder::from_reference_pose(&r)
            };
            let Ok(b) = b else {
                continue;
            };
            let Ok(limb) = b.build_one_sided() else {
                continue;
            };
            let mut general = limb;
            general.compile_reach();
            let bits = |l: &Limb| {
                [
                    l.reach_min,
                    l.reach_max,
                    l.hinge_at_reach_min,
                    l.hinge_at_reach_max,
                ]
                .map(f64::to_bits)
            };
            assert_eq!(bits(&limb), bits(&general), "{r:?}");
            checked += 1;
            straight_at_max += usize::from(limb.hinge_at_reach_max == limb.limits.max());
        }
        assert!(checked > 1500, "{checked}");
        assert!(
            straight_at_max > 50,
            "{straight_at_max} limbs with straight at the max"
        );
    }
}
