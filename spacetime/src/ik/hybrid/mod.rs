//! The hybrid IK solver of Sec. 5.2: every limb whose wrist or ankle has a
//! position goal (and optionally an orientation goal) is replaced by its
//! swivel angle and solved in closed form by [`limb_ik`] inside each
//! evaluation of the objective; the root, the spine and the other joints
//! stay numerical unknowns.
//!
//! The objective is the numerical solver's Eq. 6, evaluated with the full
//! displacement of every joint (a closed-form limb joint's displacement is
//! `log(q_ref⁻¹·q)`), so objective values of the two solvers compare
//! directly. It is minimised over the reduced unknowns by
//! Levenberg–Marquardt; the residual Jacobian is the analytic one of Eq. 6
//! times `∂x/∂y`, the chain rule through the torso's kinematics and each
//! closed-form limb's response to its shoulder and swivel (differenced on
//! the limb solve alone).

mod model;
mod options;
mod plan;
mod solve;

pub use options::{HybridOptions, SpineMode, hinge_axes_from_motion};
pub use solve::HybridSolver;

pub(super) const NONE: usize = usize::MAX;
/// Longest upper → lower joint chain handled in closed form.
pub(super) const MAX_CHAIN: usize = 8;
