//! The swivel angle `θ`: where the limb sits on its "elbow circle" about the
//! shoulder–wrist axis (paper Sec. 5.2, Fig. 3 and 4(d)).
//!
//! # Definition
//!
//! Let `x̂` be the unit shoulder→wrist axis. In the **parent** frame, the
//! reference direction on the elbow circle is the pole projected across the
//! axis,
//!
//! ```text
//! û = normalize(pole − (pole·x̂)·x̂),   v̂ = x̂ × û,
//! ```
//!
//! which depends continuously on `x̂`, except where `x̂` is (within
//! `|pole⊥| < 1e-6`) parallel to the pole: there the fallback pole takes
//! the pole's place (this switch is the one unavoidable discontinuity).
//!
//! In the **upper** frame, at hinge angle `β`, the limb's *bend direction*
//! is
//!
//! ```text
//! x_u = normalize(wrist_u(β)),  n_u = normalize(a − (a·x_u)·x_u),
//! b_u = σ · (n_u × x_u),
//! ```
//!
//! perpendicular to the shoulder–wrist axis and to the hinge axis' part
//! across it; `σ = ±1` is fixed per limb so that `b_u` points to the
//! elbow's side in the reference pose (or, for a straight reference, at the
//! middle of the limits). When the hinge axis is perpendicular to both
//! bones, `b_u` is exactly the direction from the shoulder–wrist axis to the
//! elbow for every bend on that side; for offset axes it differs from it by
//! a small `β`-dependent angle. Unlike the elbow's own direction, `b_u`
//! stays defined and continuous through a straight limb. (Fallback if the
//! hinge axis is along the shoulder–wrist axis: `b_u` is the elbow's
//! direction from it.)
//!
//! A shoulder local rotation `Q` has swivel angle `θ` when `Q` maps `x_u`
//! to `x̂` and `b_u` to `cos θ·û + sin θ·v̂`: `θ = 0` puts the bend
//! direction toward the pole, positive `θ` turns the limb right-handedly
//! about the shoulder→wrist axis. Hence for a fixed goal
//! `Q(θ) = R(x̂, θ)·Q(0)`: sweeping `θ` moves the elbow on a circle about the
//! shoulder–wrist axis.

use glam::{DQuat, DVec3};

use crate::finite::{direction_and_length, unit_quat};
use crate::limits::wrap_pi;
use crate::{Limb, LimbGoal, LimbIkError, PreparedLimbGoal, SolveOptions};

/// The limb's own frame in the upper frame at one hinge angle.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FrameUpper {
    /// Wrist position, upper frame.
    pub(crate) wrist: DVec3,
    /// `|wrist|`.
    pub(crate) length: f64,
    /// `x_u`, unit shoulder→wrist axis.
    pub(crate) axis: DVec3,
    /// `b_u`, unit bend direction, perpendicular to `axis`.
    pub(crate) bend: DVec3,
}

impl Limb {
    /// `x_u` and the unsigned `n_u × x_u` (`None` when the hinge axis is
    /// along the shoulder–wrist axis) for a wrist position (upper frame).
    #[inline]
    pub(crate) fn axis_and_unsigned_bend(&self, wrist: DVec3) -> (DVec3, f64, Option<DVec3>) {
        let (axis, length) = match direction_and_length(wrist) {
            Some((d, l)) if l > 1e-12 * (self.l1 + self.l2) => (d, l),
            // Wrist on the shoulder: any axis is consistent; take the hinge
            // axis (then the fallback bend below is the elbow's direction).
            _ => (self.axis_upper, wrist.length()),
        };
        let a = self.axis_upper;
        let n = a - a.dot(axis) * axis;
        let n_len = n.length();
        let m = (n_len > 1e-9).then(|| (n / n_len).cross(axis));
        (axis, length, m)
    }

    /// `(x_u, n_u × x_u)` at hinge angle `β`.
    pub(crate) fn unsigned_bend_upper(&self, hinge_angle: f64) -> (DVec3, Option<DVec3>) {
        let (x, _, m) = self.axis_and_unsigned_bend(self.wrist_upper(hinge_angle));
        (x, m)
    }

    /// The limb frame (`x_u`, `b_u`) at hinge angle `β`.
    pub(crate) fn frame_upper(&self, hinge_angle: f64) -> FrameUpper {
        self.frame_upper_at(self.wrist_upper(hinge_angle))
    }

    /// The limb frame for a wrist position (upper frame).
    #[inline]
    pub(crate) fn frame_upper_at(&self, wrist: DVec3) -> FrameUpper {
        let (axis, length, m) = self.axis_and_unsigned_bend(wrist);
        self.frame_upper_from(wrist, axis, length, m)
    }

    /// [`Limb::frame_upper_at`] from what
    /// [`Limb::axis_and_unsigned_bend`] gave for `wrist`.
    #[inline]
    pub(crate) fn frame_upper_from(
        &self,
        wrist: DVec3,
        axis: DVec3,
        length: f64,
        m: Option<DVec3>,
    ) -> FrameUpper {
        let bend = match m {
            Some(m) => self.bend_sign * m,
            None => {
                // Hinge axis along x_u: the elbow is r1 > 0 off the axis.
                let e = self.elbow_upper;
                let e_perp = e - e.dot(axis) * axis;
                direction_and_length(e_perp)
                    .map_or_else(|| axis.any_orthonormal_vector(), |(d, _)| d)
            }
        };
        FrameUpper {
            wrist,
            length,
            axis,
            bend,
        }
    }

    /// `(û, v̂)` for a unit shoulder→wrist axis `x̂`, parent frame.
    #[inline]
    pub(crate) fn swivel_basis_parent(&self, axis_parent: DVec3) -> (DVec3, DVec3) {
        let x = axis_parent;
        let p = self.pole_parent - self.pole_parent.dot(x) * x;
        let p_len = p.length();
        let u = if p_len > 1e-6 {
            p / p_len
        } else {
            let f = self.fallback_pole_parent - self.fallback_pole_parent.dot(x) * x;
            direction_and_length(f).map_or_else(|| x.any_orthonormal_vector(), |(d, _)| d)
        };
        (u, x.cross(u))
    }

    /// The swivel angle `θ` (radians, `(−π, π]`) of a limb pose given by its
    /// shoulder local rotation (upper → parent frame) and hinge angle, so a
    /// solver can start from the current pose. Solving for that pose's own
    /// wrist position at this `θ` (and its hinge angle as the preference)
    /// returns the pose.
    ///
    /// # Errors
    ///
    /// [`LimbIkError::NonFinite`], [`LimbIkError::ZeroQuaternion`].
    pub fn swivel_of(&self, shoulder_local: DQuat, hinge_angle: f64) -> Result<f64, LimbIkError> {
        let q = unit_quat(shoulder_local, "shoulder local rotation")?;
        if !hinge_angle.is_finite() {
            return Err(LimbIkError::NonFinite {
                what: "hinge angle",
            });
        }
        let frame = self.frame_upper(hinge_angle);
        let axis_parent = q * frame.axis;
        let (u, v) = self.swivel_basis_parent(axis_parent);
        let bend_parent = q * frame.bend;
        Ok(wrap_pi(bend_parent.dot(v).atan2(bend_parent.dot(u))))
    }

    /// The closed-form swivel angle that, for this goal, puts the elbow
    /// nearest `elbow_target_world` (for instance the elbow of the reference
    /// motion). The solve's elbow lies on a circle about the shoulder–wrist
    /// axis; the nearest point of a circle to a point is the one in the
    /// direction of the point's projection onto the circle's plane:
    ///
    /// ```text
    /// θ* = atan2(t⊥·v̂, t⊥·û) − atan2(e·(x_u × b_u), e·b_u)
    /// ```
    ///
    /// with `t⊥` the target's part across the axis (parent frame) and the
    /// second term the elbow's angle from `b_u` in the limb frame. If the
    /// target is on the axis, or the elbow is (a straight limb), every `θ`
    /// is equally near and the formula's `atan2(0, 0) = 0` convention
    /// decides; the answer is always finite.
    ///
    /// # Errors
    ///
    /// As [`Limb::solve`], plus [`LimbIkError::NonFinite`] for the target.
    pub fn swivel_toward_elbow(
        &self,
        goal: &LimbGoal,
        elbow_target_world: DVec3,
        options: &SolveOptions,
    ) -> Result<f64, LimbIkError> {
        let prepared = self.prepare_goal(goal, options)?;
        self.swivel_toward_elbow_prepared(&prepared, elbow_target_world)
    }

    /// [`Limb::swivel_toward_elbow`] for a goal prepared by this limb's
    /// [`Limb::prepare_goal`]: the same angle, bit for bit.
    ///
    /// # Errors
    ///
    /// [`LimbIkError::NonFinite`] for the target.
    pub fn swivel_toward_elbow_prepared(
        &self,
        goal: &PreparedLimbGoal,
        elbow_target_world: DVec3,
    ) -> Result<f64, LimbIkError> {
        let prepared = goal.prepared;
        let target_parent = prepared.parent.inverse()
            * crate::finite::finite_vec(
                elbow_target_world - goal.shoulder_position_world,
                "elbow target",
            )?;
        // The solve's own limb frame and swivel basis for this goal.
        let (u, v) = goal.swivel_basis;
        let t = match direction_and_length(target_parent) {
            Some((d, _)) => d,
            None => u,
        };
        let frame = goal.frame;
        let e = self.elbow_upper;
        let elbow_angle = e.dot(frame.axis.cross(frame.bend)).atan2(e.dot(frame.bend));
        Ok(wrap_pi(t.dot(v).atan2(t.dot(u)) - elbow_angle))
    }
}
