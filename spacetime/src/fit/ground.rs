//! The fit's ground finish: the feet the levels leave below the ground
//! lifted onto it, smoothly.
//!
//! The levels meet the foot holds and ground inequalities only to the
//! fit's tolerance (a quarter of a percent of the height), and the
//! finest one misses a held toe most where its goal turns (toe-off on a
//! slope: 0.23 % under the terrain on the built-in walk). So after the
//! levels, each foot's *lift* is measured at every frame,
//!
//! `L(f) = max_P (g(x_P, z_P) + c_P·s(f) − y_P)⁺`
//!
//! over its points `P` (heel, ball, tip; `g` the ground, `c_P` the
//! point's clearance, `s(f)` the foot's scale), eased like the holds'
//! lifts (`L'(f) = max_g L(g)·(1 − smoothstep(|f − g|/(k + 1)))` over the
//! frames `g` within the holds' ease `k`), and at each frame with a lift
//! one IK solve (numerical, from the fitted pose) moves each lifted ankle
//! up by `L'` (its orientation kept) and keeps the other ankle where it
//! is. `L' ≥
//! L` puts every point on or above its ground, and the lift changes as
//! smoothly as the smooth step, so it brings back no one-frame pop.

use std::sync::Arc;

use glam::DVec3;
use quatmap::Pose;

use crate::Error;
use crate::feet::Ground;
use crate::fk::{WorldTransform, forward_kinematics_into};
use crate::ik::{BodyPoint, Constraint, IkProblem, IkSolution, NumericalOptions, NumericalSolver};

use super::IkBackend;
use super::frames::FitProblem;

/// What the ground finish lifts: the feet, their ground and the ease.
#[derive(Clone, Debug)]
pub(crate) struct GroundFinish {
    /// The feet (usually two).
    pub(crate) feet: Vec<FinishFoot>,
    /// The ground they stand on.
    pub(crate) ground: Ground,
    /// The holds' ease, frames.
    pub(crate) ease: usize,
}

/// One foot of the ground finish.
#[derive(Clone, Debug)]
pub(crate) struct FinishFoot {
    /// The ankle joint.
    pub(crate) ankle: usize,
    /// The foot's points with their clearances above the ground.
    pub(crate) points: Vec<(BodyPoint, f64)>,
    /// The clearances' scale at each frame (1 past its end).
    pub(crate) scale: Arc<[f64]>,
    /// The frames of the foot's capture glitches (a T-pose frame 0, a
    /// marker swap): not measured, as the holds leave them alone.
    pub(crate) glitch: Arc<[bool]>,
}

/// Feet less than this fraction of the height below the ground are left
/// alone (0.9 mm on a 1.7 m figure): the levels' ground inequalities leave
/// many frames a hair under, and lifting those cost more than the levels
/// themselves on the ladder clip (1 900 of its 4 500 frames were between
/// 0.03 and 0.1 % under).
const LIFT_TOLERANCE: f64 = 5e-4;

/// The ground finish of the module docs on `poses`. Returns the number of
/// frames it changed.
pub(super) fn lift_feet(
    p: &FitProblem<'_>,
    finish: &GroundFinish,
    poses: &mut [Pose],
) -> Result<usize, Error> {
    let n = poses.len();
    let nf = finish.feet.len();
    if n == 0 || nf == 0 {
        return Ok(0);
    }
    let tolerance = LIFT_TOLERANCE * p.height;
    let mut world: Vec<WorldTransform> = Vec::new();
    // Per foot and frame the lift.
    let mut lift = vec![vec![0.0; n]; nf];
    let mut any = false;
    for (f, pose) in poses.iter().enumerate() {
        forward_kinematics_into(p.skeleton, pose, p.motion.frame_translations(f), &mut world);
        for (foot, lift) in finish.feet.iter().zip(&mut lift) {
            if foot.glitch.get(f).copied().unwrap_or(false) {
                continue;
            }
            let s = foot.scale.get(f).copied().unwrap_or(1.0);
            let l = foot
                .points
                .iter()
                .map(|(pt, c)| {
                    let w = world[pt.joint];
                    let q = w.position_world + w.rotation_world * pt.offset_local;
                    finish.ground.height(q.x, q.z) + c * s - q.y
                })
                .fold(0.0, f64::max);
            if l > tolerance && l.is_finite() {
                lift[f] = l;
                any = true;
            }
        }
    }
    if !any {
        return Ok(0);
    }
    // Eased: each frame raised by the most any frame within the ease
    // needed, times one less the smooth step of the distance.
    let eased: Vec<Vec<f64>> = lift
        .iter()
        .map(|l| {
            let mut e = Vec::new();
            crate::feet::eased_envelope(l, finish.ease, &mut e);
            e
        })
        .collect();
    // The numerical solver whatever the fit's backend: near a straight
    // knee the closed-form limbs' swivel is ill-defined, and a lift of a
    // hundredth of a unit turned a hanging leg's knee round (a 2 % pop on
    // the ladder clip), where the nearest pose moves it smoothly.
    let mut solver = NumericalSolver::new(match p.ik {
        IkBackend::Numerical(o) => o,
        IkBackend::Hybrid(_) => NumericalOptions {
            // The first pose that meets the goals (a few steps from the
            // fitted one): the nearest one costs 8 times as much and moves
            // no foot point by a hundredth of a percent of the height.
            stop_when_reached: true,
            ..NumericalOptions::default()
        },
    });
    let mut solution = IkSolution::new();
    let mut constraints: Vec<Constraint> = Vec::with_capacity(2 * nf);
    let mut changed = 0;
    for f in 0..n {
        if eased.iter().all(|e| e[f] <= 0.0) {
            continue;
        }
        forward_kinematics_into(
            p.skeleton,
            &poses[f],
            p.motion.frame_translations(f),
            &mut world,
        );
        constraints.clear();
        for (foot, e) in finish.feet.iter().zip(&eased) {
            let (w, l) = (world[foot.ankle], e[f]);
            constraints.push(Constraint::position(
                BodyPoint::joint(foot.ankle),
                w.position_world + DVec3::Y * l,
            )?);
            constraints.push(Constraint::orientation(foot.ankle, w.rotation_world)?);
        }
        let problem = IkProblem {
            skeleton: p.skeleton,
            reference: &poses[f],
            translations: p.motion.frame_translations(f),
            constraints: &constraints,
            limits: p.limits,
            rigidity: p.rigidity,
            length_scale: p.height,
        };
        solver.solve(&problem, &mut solution)?;
        if solution.pose.is_finite() {
            poses[f].clone_from(&solution.pose);
            changed += 1;
        }
    }
    Ok(changed)
}
