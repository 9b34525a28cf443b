//! The closed-form limb solve (paper Sec. 5.3): elbow by Eq. 7, then the
//! shoulder that brings the wrist onto the goal, the swivel about the
//! shoulder–wrist axis, and the wrist orientation.

use glam::{DMat3, DQuat, DVec3};

use crate::elbow::HingeCase;
use crate::finite::{direction_and_length, finite_vec, unit_quat};
use crate::{Limb, LimbIkError};

/// A goal for one limb, per solve. Plain data; validated by the solve
/// (non-finite values and zero quaternions are errors, quaternions need not
/// be normalised).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimbGoal {
    /// Shoulder joint position, world (fixed by the torso).
    pub shoulder_position_world: DVec3,
    /// World rotation of the shoulder's parent frame (the torso).
    pub parent_rotation_world: DQuat,
    /// Goal wrist position, world.
    pub wrist_position_world: DVec3,
    /// Goal wrist (hand) world rotation; `None` keeps the limb's wrist rest
    /// local rotation.
    pub wrist_rotation_world: Option<DQuat>,
}

impl LimbGoal {
    /// A position-only goal.
    #[must_use]
    pub fn new(
        shoulder_position_world: DVec3,
        parent_rotation_world: DQuat,
        wrist_position_world: DVec3,
    ) -> Self {
        Self {
            shoulder_position_world,
            parent_rotation_world,
            wrist_position_world,
            wrist_rotation_world: None,
        }
    }

    /// Adds a goal wrist world rotation.
    #[must_use]
    pub fn with_wrist_rotation_world(mut self, rotation_world: DQuat) -> Self {
        self.wrist_rotation_world = Some(rotation_world);
        self
    }
}

/// Options of [`Limb::solve`]. Chain setters on `SolveOptions::default()`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct SolveOptions {
    /// When both hinge solutions of Eq. 7 are inside the limits, take the
    /// one nearer this angle (radians). `None` (default): the middle of the
    /// limits.
    pub preferred_hinge_angle: Option<f64>,
    /// A residual up to `reach_tolerance · (l1 + l2)` counts as
    /// [`LimbStatus::Reached`]. Default `1e-9`.
    pub reach_tolerance: f64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            preferred_hinge_angle: None,
            reach_tolerance: 1e-9,
        }
    }
}

impl SolveOptions {
    /// Sets [`SolveOptions::preferred_hinge_angle`].
    #[must_use]
    pub fn preferred_hinge_angle(mut self, hinge_angle: f64) -> Self {
        self.preferred_hinge_angle = Some(hinge_angle);
        self
    }

    /// Sets [`SolveOptions::reach_tolerance`].
    #[must_use]
    pub fn reach_tolerance(mut self, tolerance: f64) -> Self {
        self.reach_tolerance = tolerance;
        self
    }
}

/// Whether the wrist reached its goal position. The orientation goal is
/// always met exactly (the wrist has no limits).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LimbStatus {
    /// The wrist is on the goal (residual within the tolerance).
    Reached,
    /// The goal is beyond the longest reach the hinge limits allow: the limb
    /// points at it, as straight as the limits allow.
    Stretched,
    /// The goal is nearer the shoulder than the hinge limits allow: the
    /// hinge is at its most folded allowed angle, pointing at the goal.
    Folded,
}

/// The answer of a solve: joint local rotations ready for a skeleton, the
/// hinge angle, world positions, and how far the wrist is from the goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimbSolution {
    /// Shoulder local rotation, upper frame → parent frame.
    pub shoulder_local: DQuat,
    /// Elbow local rotation, lower frame → upper frame: `R(a, β)·T`,
    /// including the kept rest rotation `T`.
    pub elbow_local: DQuat,
    /// Wrist local rotation, hand frame → lower frame: achieves the goal
    /// world rotation if given, else the limb's wrist rest rotation.
    pub wrist_local: DQuat,
    /// Hinge angle `β`, radians, within the hinge limits.
    pub hinge_angle: f64,
    /// Elbow position, world.
    pub elbow_position_world: DVec3,
    /// Wrist position, world.
    pub wrist_position_world: DVec3,
    /// Wrist (hand) world rotation achieved.
    pub wrist_rotation_world: DQuat,
    /// Distance from the wrist to the goal position, world units: the
    /// distance from the goal to the nearest point the limb can reach.
    pub residual: f64,
    /// Reached, stretched or folded.
    pub status: LimbStatus,
}

/// A goal validated and reduced to one limb's parent frame, with its hinge
/// angle: what [`Limb::solve`] computes before it uses the swivel angle.
/// Made by [`Limb::prepare_goal`]; solving several swivels of one goal
/// ([`Limb::solve_prepared`]) does that work once.
#[derive(Clone, Copy, Debug)]
pub struct PreparedLimbGoal {
    pub(crate) shoulder_position_world: DVec3,
    pub(crate) goal_rotation: Option<DQuat>,
    pub(crate) reach_tolerance: f64,
    pub(crate) prepared: PreparedGoal,
    pub(crate) frame: crate::swivel::FrameUpper,
    pub(crate) swivel_basis: (DVec3, DVec3),
    pub(crate) elbow_local: DQuat,
}

/// A validated goal reduced to the parent frame, with its hinge angle.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PreparedGoal {
    pub(crate) parent: DQuat,
    pub(crate) axis_parent: DVec3,
    pub(crate) distance: f64,
    pub(crate) hinge_angle: f64,
    pub(crate) case: HingeCase,
}

impl Limb {
    pub(crate) fn prepare(
        &self,
        goal: &LimbGoal,
        options: &SolveOptions,
    ) -> Result<PreparedGoal, LimbIkError> {
        let parent = unit_quat(goal.parent_rotation_world, "parent rotation")?;
        let shoulder = finite_vec(goal.shoulder_position_world, "shoulder position")?;
        let wrist = finite_vec(goal.wrist_position_world, "wrist goal position")?;
        let to_goal_world = finite_vec(wrist - shoulder, "wrist goal − shoulder")?;
        let to_goal_parent = finite_vec(parent.inverse() * to_goal_world, "wrist goal − shoulder")?;
        // Goal on the shoulder: no direction; use the rest direction.
        let (axis_parent, distance) =
            direction_and_length(to_goal_parent).unwrap_or((self.rest_direction_parent, 0.0));
        let preferred = options
            .preferred_hinge_angle
            .unwrap_or(self.limits.midpoint());
        if !preferred.is_finite() {
            return Err(LimbIkError::NonFinite {
                what: "preferred hinge angle",
            });
        }
        let (hinge_angle, case) = self.select_hinge(distance, preferred);
        Ok(PreparedGoal {
            parent,
            axis_parent,
            distance,
            hinge_angle,
            case,
        })
    }

    /// Solves the limb for a goal at swivel angle `swivel` (radians, see the
    /// crate docs for its reference direction). No allocation; every input
    /// and output is `Copy`.
    ///
    /// 1. Hinge angle `β` from Eq. 7 for the goal's shoulder–wrist distance
    ///    `L`; of its two solutions the one inside the limits (if both, the
    ///    one nearer [`SolveOptions::preferred_hinge_angle`]); if none,
    ///    the limit-respecting `β` whose distance is nearest `L`.
    /// 2. Shoulder: the rotation `Q = G·Fᵀ` taking the limb frame
    ///    `F = [x_u, b_u, x_u × b_u]` (upper frame) onto the goal frame
    ///    `G = [x̂, b̂, x̂ × b̂]`, `b̂ = cos θ·û + sin θ·v̂` (parent frame). It
    ///    points the shoulder→wrist axis at the goal and sets the swivel.
    /// 3. Wrist: `W = (P·Q·R_elbow)⁻¹ · goal_rotation_world`, or the rest
    ///    rotation.
    ///
    /// Out of reach or too near is not an error: see [`LimbStatus`] and
    /// [`LimbSolution::residual`]. A goal on the shoulder points the limb
    /// along its rest direction.
    ///
    /// # Errors
    ///
    /// [`LimbIkError::NonFinite`] or [`LimbIkError::ZeroQuaternion`] for
    /// malformed goals, options or swivel; never for unreachable goals.
    pub fn solve(
        &self,
        goal: &LimbGoal,
        swivel: f64,
        options: &SolveOptions,
    ) -> Result<LimbSolution, LimbIkError> {
        if !swivel.is_finite() {
            return Err(LimbIkError::NonFinite {
                what: "swivel angle",
            });
        }
        let prepared = self.prepare_goal(goal, options)?;
        self.solve_prepared(&prepared, swivel)
    }

    /// Validates `goal` and reduces it to the parent frame with its hinge
    /// angle (step 1 of [`Limb::solve`]), for solves at several swivel
    /// angles ([`Limb::solve_prepared`], [`Limb::swivel_toward_elbow_prepared`])
    /// that then do that work once. The result belongs to this limb.
    ///
    /// # Errors
    ///
    /// As [`Limb::solve`], for the goal and options.
    pub fn prepare_goal(
        &self,
        goal: &LimbGoal,
        options: &SolveOptions,
    ) -> Result<PreparedLimbGoal, LimbIkError> {
        let goal_rotation = match goal.wrist_rotation_world {
            Some(q) => Some(unit_quat(q, "wrist goal rotation")?),
            None => None,
        };
        let prepared = self.prepare(goal, options)?;
        // What the solve needs that does not depend on the swivel: the
        // limb frame at the hinge angle, the elbow rotation, the swivel's
        // reference directions.
        let beta = prepared.hinge_angle;
        // One sin_cos for both R(a, β) (half angle) and the wrist (full).
        let (sh, ch) = (0.5 * beta).sin_cos();
        let frame =
            self.frame_upper_at(self.wrist_upper_sin_cos(2.0 * sh * ch, (ch - sh) * (ch + sh)));
        let swivel_basis = self.swivel_basis_parent(prepared.axis_parent);
        Ok(PreparedLimbGoal {
            shoulder_position_world: goal.shoulder_position_world,
            goal_rotation,
            reach_tolerance: options.reach_tolerance,
            prepared,
            frame,
            swivel_basis,
            elbow_local: self.hinge_quat(sh, ch) * self.elbow_rest,
        })
    }

    /// [`Limb::solve`] for a goal prepared by this limb's
    /// [`Limb::prepare_goal`]: the same solution, bit for bit.
    ///
    /// # Errors
    ///
    /// [`LimbIkError::NonFinite`] for a non-finite swivel angle.
    pub fn solve_prepared(
        &self,
        goal: &PreparedLimbGoal,
        swivel: f64,
    ) -> Result<LimbSolution, LimbIkError> {
        if !swivel.is_finite() {
            return Err(LimbIkError::NonFinite {
                what: "swivel angle",
            });
        }
        let prepared = goal.prepared;
        let goal_rotation = goal.goal_rotation;
        let beta = prepared.hinge_angle;
        let frame = goal.frame;

        let x = prepared.axis_parent;
        let (u, v) = goal.swivel_basis;
        // (sin_cos(+0) is (+0, 1) exactly: the reference swivel skips it.)
        let (s, c) = if swivel.to_bits() == 0 {
            (0.0, 1.0)
        } else {
            swivel.sin_cos()
        };
        let bend_parent = c * u + s * v;
        let goal_frame = DMat3::from_cols(x, bend_parent, x.cross(bend_parent));
        let limb_frame = DMat3::from_cols(frame.axis, frame.bend, frame.axis.cross(frame.bend));
        let shoulder_local = DQuat::from_mat3(&(goal_frame * limb_frame.transpose())).normalize();

        let elbow_local = goal.elbow_local;
        let upper_world = prepared.parent * shoulder_local;
        let lower_world = upper_world * elbow_local;
        let wrist_local = match goal_rotation {
            Some(q) => (lower_world.inverse() * q).normalize(),
            None => self.wrist_rest,
        };
        let shoulder = goal.shoulder_position_world;
        let residual = (prepared.distance - frame.length).abs();
        let status = if residual <= goal.reach_tolerance * (self.l1 + self.l2) {
            LimbStatus::Reached
        } else {
            match prepared.case {
                HingeCase::Exact => LimbStatus::Reached,
                HingeCase::Stretched => LimbStatus::Stretched,
                HingeCase::Folded => LimbStatus::Folded,
            }
        };
        Ok(LimbSolution {
            shoulder_local,
            elbow_local,
            wrist_local,
            hinge_angle: beta,
            elbow_position_world: shoulder + upper_world * self.elbow_upper,
            wrist_position_world: shoulder + upper_world * frame.wrist,
            wrist_rotation_world: lower_world * wrist_local,
            residual,
            status,
        })
    }
}
