//! One closed-form limb of a solve: its plan, goal and joint rotations.

use glam::{DQuat, DVec3};
use limb_ik::{LimbBuilder, LimbGoal, LimbSolution, PreparedLimbGoal, ReferencePose, SolveOptions};
use quatmap::Pose;

use super::MAX_CHAIN;

/// One closed-form limb of the current solve.
#[derive(Clone, Copy, Debug)]
pub(super) struct LimbPlan {
    pub(super) limb: limb_ik::Limb,
    pub(super) options: SolveOptions,
    pub(super) upper: usize,
    pub(super) middle: usize,
    pub(super) lower: usize,
    /// The upper joint's parent.
    pub(super) parent: usize,
    /// Joints from `upper` down to `lower`'s parent, top-down.
    pub(super) chain: [usize; MAX_CHAIN],
    pub(super) chain_len: usize,
    /// The position constraint (index in the problem) the limb meets.
    pub(super) position: usize,
    /// The orientation constraint on the lower joint it meets, if any.
    pub(super) orientation: Option<usize>,
    /// Some constraint below `lower` is left to the numerical solve.
    pub(super) below: bool,
    /// Wrist (lower joint) goal position, world.
    pub(super) wrist_target: DVec3,
    /// Wrist goal orientation, world.
    pub(super) wrist_rotation: Option<DQuat>,
    /// The reference pose's own swivel.
    pub(super) swivel0: f64,
    /// The swivel that puts the elbow nearest the reference elbow.
    pub(super) swivel_toward: f64,
    /// The goal at the reference torso, prepared (`None` when invalid).
    pub(super) start_goal: Option<PreparedLimbGoal>,
    /// The hinge axis in the middle joint's own frame: every solution's
    /// middle-joint displacement lies on it.
    pub(super) hinge_axis_middle: DVec3,
}

/// The limb of a reference pose, its hinge limited to the reference's
/// side of straight ([`LimbBuilder::build_one_sided`]: elbows and knees
/// bend one way, so a solve never picks the mirrored bend; a straight
/// reference bends the positive way, the convention of
/// `HybridOptions::fallback_hinge_axes`).
pub(super) fn build_one_sided(rp: &ReferencePose) -> Result<limb_ik::Limb, limb_ik::LimbIkError> {
    LimbBuilder::from_reference_pose(rp)?.build_one_sided()
}

/// The goal of a limb whose upper joint is at `s_world` below a parent at
/// world rotation `r_parent`: the wrist at `wrist_target`, turned to
/// `wrist_rotation` when given.
pub(super) fn limb_goal(
    s_world: DVec3,
    r_parent: DQuat,
    wrist_target: DVec3,
    wrist_rotation: Option<DQuat>,
) -> LimbGoal {
    let goal = LimbGoal::new(s_world, r_parent, wrist_target);
    match wrist_rotation {
        Some(q) => goal.with_wrist_rotation_world(q),
        None => goal,
    }
}

/// Copies `src` into `dst` without reallocating.
pub(super) fn copy_pose(dst: &mut Pose, src: &Pose) {
    dst.root_position = src.root_position;
    dst.rotations.clear();
    dst.rotations.extend_from_slice(&src.rotations);
}

/// The local rotations of a plan's upper, middle and lower joints for the
/// limb solution `sol`: the lower joint turned to its goal orientation
/// (if any) given the rotations of the chain (`rotations` for the chain's
/// joints other than upper and middle).
pub(super) fn limb_rotations(
    plan: &LimbPlan,
    sol: &LimbSolution,
    parent_world: DQuat,
    rotations: &[DQuat],
) -> [DQuat; 3] {
    let lower = match plan.wrist_rotation {
        // The chain is the limb's own two joints: the limb solve composed
        // the same rotations in the same order (from this parent rotation,
        // renormalised only when it is off unit by more than rounding).
        Some(_) if plan.chain_len == 2 => sol.wrist_local,
        Some(q) => {
            let mut rw = parent_world;
            for &j in &plan.chain[..plan.chain_len] {
                rw *= if j == plan.upper {
                    sol.shoulder_local
                } else if j == plan.middle {
                    sol.elbow_local
                } else {
                    rotations[j]
                };
            }
            (rw.conjugate() * q).normalize()
        }
        None => rotations[plan.lower],
    };
    [sol.shoulder_local, sol.elbow_local, lower]
}
