//! The initial guess (Sec. 4.5): the root moved towards the contacts'
//! targets before level 1.

use bspline_ml::{Domain, Multilevel, MultilevelOptions};
use glam::DVec3;
use quatmap::Pose;

use crate::Error;
use crate::fk::forward_kinematics_subset_into;
use crate::ik::ConstraintKind;

use super::InitialGuess;
use super::frames::FitProblem;
use super::options::FINEST_SPACING;

/// Sec. 4.5: shift the root at each constrained frame by the average shift
/// of its position constraints' targets from where the points are, and
/// propagate the shifts to every frame smoothly: one Eq. 2 B-spline at the
/// coarsest spacing. (A fit down to the finest level follows the average's
/// jumps where a foot's contact starts or ends, which makes the later
/// levels' errors rise and the pelvis jerk.) Forward kinematics covers
/// the problem's error joints.
pub(super) fn shift_root(
    p: &FitProblem<'_>,
    poses: &mut [Pose],
    frames: &[usize],
) -> Result<(), Error> {
    let FitProblem {
        skeleton,
        motion,
        constraints,
        error_joints: joints,
        options,
        ..
    } = *p;
    let mut params = Vec::new();
    let mut values = Vec::new();
    let mut world = Vec::new();
    for &f in frames {
        forward_kinematics_subset_into(
            skeleton,
            &poses[f],
            motion.frame_translations(f),
            joints,
            &mut world,
        );
        let (mut sum, mut n, mut low) = (DVec3::ZERO, 0, f64::INFINITY);
        // Eased contacts (a foot landing or lifting) do not move the root:
        // their goals are reached only in part.
        for c in constraints
            .at(f)
            .iter()
            .filter(|c| c.is_contact() && c.ease() >= 1.0)
        {
            if let ConstraintKind::Position {
                point,
                target_world,
            } = c.kind()
            {
                let w = world[point.joint];
                let d = *target_world - (w.position_world + w.rotation_world * point.offset_local);
                sum += d;
                low = low.min(d.y);
                n += 1;
            }
        }
        if n > 0 {
            params.push(f as f64);
            let mut s = sum / n as f64;
            if options.initial_guess_mode == InitialGuess::LowestContact {
                s.y = low;
            }
            values.extend(s.to_array());
        }
    }
    if params.is_empty() {
        return Ok(());
    }
    let ml = Multilevel::fit(
        Domain::frames(motion.len()),
        3,
        &params,
        &values,
        &MultilevelOptions::default()
            .levels(1)
            .coarsest_spacing(options.coarsest_spacing.max(FINEST_SPACING)),
    )?;
    let mut shift = vec![0.0; 3 * motion.len()];
    ml.eval_frames_into(0..motion.len(), &mut shift);
    for (p, s) in poses.iter_mut().zip(shift.chunks_exact(3)) {
        p.root_position += DVec3::new(s[0], s[1], s[2]);
    }
    Ok(())
}
