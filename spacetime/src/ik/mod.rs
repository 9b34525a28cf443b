//! Inverse kinematics for one frame (paper Sec. 5): constraints, joint
//! limits and rigidity; the numerical penalty-method solver for any tree
//! (Sec. 5.1).

pub(crate) mod cg;
mod constraint;
mod humanoid_limits;
mod hybrid;
mod limits;
mod lm;
mod numerical;
pub(crate) mod objective;
mod problem;
mod rigidity;

pub(crate) use constraint::normalize_quat;
pub use constraint::{
    BodyPoint, Constraint, ConstraintKind, DEFAULT_CONSTRAINT_WEIGHT, FlatGround, HeightField,
};
pub(crate) use humanoid_limits::clamp_twists;
pub use humanoid_limits::{
    HumanoidLimitOptions, LimitRange, LimitSummary, backward_bends, frames_over_limits,
    hinge_angles, humanoid_limits, limits_for, worst_limit_violation,
};
pub use hybrid::{HybridOptions, HybridSolver, SpineMode, hinge_axes_from_motion};
pub use limits::{JointLimit, JointLimitKind};
pub use numerical::{Backend, NumericalOptions, NumericalSolver};
pub use problem::{IkProblem, IkSolution, IkStatus};
pub(crate) use problem::{all_met, constraint_violation, met_scale};
pub use rigidity::Rigidity;

/// Test support: `g(x)` and its analytic gradient for `problem` at the
/// first `n` numbers of `x` (`n` the number of active unknowns). Not part
/// of the stable API.
#[doc(hidden)]
#[must_use]
pub fn debug_gradient(problem: &IkProblem<'_>, x: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
    let mut obj = objective::Objective::default();
    obj.prepare(problem);
    let n = obj.n();
    let x: Vec<f64> = x.iter().copied().cycle().take(n).collect();
    let g = obj.evaluate(problem, &x, true);
    let mut grad = vec![0.0; n];
    obj.gradient(&x, &mut grad);
    (g, grad, x)
}
