//! Hierarchical motion fitting (paper Sec. 4): per-frame IK answers fitted
//! coarse to fine by multilevel B-spline displacement maps, each level
//! composed onto the motion with `⊕`.
//!
//! For level `k = 1..h` with knot spacing `s_k = s_0 / 2^(k−1)` frames:
//!
//! 1. at every constrained frame `t_j`, IK from the reference
//!    `m_{k−1}(t_j)` gives `m^{t_j}` ([`frames`]);
//! 2. `d^{t_j} = m^{t_j} ⊖ m_{k−1}(t_j)`;
//! 3. one uniform cubic B-spline `d_k` at spacing `s_k` is fitted to all
//!    `d^{t_j}` at once (Eq. 2, every component in one pass; [`level`]);
//! 4. `m_k(t) = m_{k−1}(t) ⊕ d_k(t)` at **every** frame.
//!
//! Levels compose by `⊕`; their displacements are never summed. The IK
//! calls of one level are independent and run in parallel, with results
//! identical to a serial run. Before level 1 the initial guess (Sec. 4.5,
//! [`initial_guess`]) moves the root towards the contacts. What a level can
//! reuse from an earlier fit is up to its [`incremental::LevelMemory`]:
//! nothing for [`fit_motion`], the last fit's answers for
//! [`IncrementalFitter`].

mod constraints;
mod frames;
pub(crate) mod ground;
mod incremental;
mod initial_guess;
mod level;
mod options;
mod report;

use std::time::Instant;

use bspline_ml::{Domain, KnotSpacing, Knots};
use quatmap::Pose;

use crate::ik::{JointLimit, hinge_axes_from_motion};
use crate::{Error, HumanoidMap, Motion, Skeleton};

pub use constraints::FrameConstraints;
pub use incremental::IncrementalFitter;
#[cfg(feature = "bench")]
pub(crate) use level::compose;
pub(crate) use options::FINEST_SPACING;
pub use options::{FitOptions, IkBackend, InitialGuess};
pub use report::{FitReport, LevelReport};

use frames::{Answers, FitProblem, constrained_joints, errors_at};
use incremental::{Fresh, LevelDone, LevelMemory};
use level::{LevelScratch, Samples};
use options::{default_rigidity, validate};
use report::aggregate_errors;

/// Edits `motion` to meet `constraints` by hierarchical displacement
/// mapping (Sec. 4). Returns the new motion and a per-level report.
///
/// `height` is the character height the errors and IK residuals are
/// measured against (see [`crate::character_height`]).
///
/// `limits` are penalties in every IK solve (an answer counts as reached
/// only inside them); their twist ranges also hold at every output frame:
/// a joint (a knee's bend) that the displacement map carries outside its
/// range between constrained frames is turned back to the nearer bound
/// ([`JointLimit::clamped`]), after the report's errors were measured.
///
/// # Errors
/// An argument error ([`Error::is_argument`]) for a constrained frame outside the motion, a
/// constraint naming a joint outside the skeleton, or bad options;
/// [`Error::Spline`] for a spacing the spline cannot use.
pub fn fit_motion(
    skeleton: &Skeleton,
    motion: &Motion,
    constraints: &FrameConstraints,
    limits: &[JointLimit],
    height: f64,
    options: &FitOptions,
) -> Result<(Motion, FitReport), Error> {
    let mut fresh = Fresh {
        keep_levels: options.keep_levels,
        parallel: options.parallel,
    };
    fit_motion_with(
        skeleton,
        motion,
        constraints,
        limits,
        height,
        options,
        &mut fresh,
    )
}

/// [`fit_motion`] with what each level may reuse decided by `memory`.
fn fit_motion_with(
    skeleton: &Skeleton,
    motion: &Motion,
    constraints: &FrameConstraints,
    limits: &[JointLimit],
    height: f64,
    options: &FitOptions,
    memory: &mut impl LevelMemory,
) -> Result<(Motion, FitReport), Error> {
    let t_start = Instant::now();
    let rigidity = options
        .rigidity
        .clone()
        .unwrap_or_else(|| default_rigidity(skeleton));
    validate(
        skeleton,
        motion,
        constraints,
        limits,
        &rigidity,
        height,
        options,
    )?;
    let frames: Vec<usize> = constraints.frames().collect();
    let error_joints = constrained_joints(skeleton, constraints);
    // The hybrid IK's humanoid map, detected once for every level.
    let detected;
    let map = match (&options.ik, &options.humanoid) {
        (IkBackend::Hybrid(_), Some(m)) => Some(m),
        (IkBackend::Hybrid(_), None) => {
            detected = HumanoidMap::detect(skeleton);
            Some(&detected)
        }
        (IkBackend::Numerical(_), _) => None,
    };
    let mut p = FitProblem {
        skeleton,
        motion,
        constraints,
        limits,
        rigidity: &rigidity,
        height,
        error_joints: &error_joints,
        map,
        ik: options.ik,
        options,
    };
    let mut poses: Vec<Pose> = motion.poses().to_vec();
    if options.initial_guess {
        initial_guess::shift_root(&p, &mut poses, &frames)?;
    }
    p.ik = ik_with_hinge_axes(&p, memory);
    let mut report = FitReport::new(height, frames.len(), constraints.len());
    report.preprocessing_seconds = t_start.elapsed().as_secs_f64();
    memory.begin_fit();
    if !frames.is_empty() {
        fit_levels(&p, &frames, &mut poses, memory, &mut report)?;
    }
    // Every twist (a knee's bend) inside its limit at every frame, not
    // only at the constrained ones (after the memory took the last level's
    // output, so an incremental refit does the same).
    crate::ik::clamp_twists(&mut poses, limits);
    // The feet the levels left below the ground lifted onto it.
    if let Some(finish) = constraints.ground_finish() {
        report.lifted_frames = ground::lift_feet(&p, finish, &mut poses)?;
    }
    Ok((motion.with_poses(skeleton, poses)?, report))
}

/// The levels of Sec. 4, coarse to fine, onto `poses` (`m_0`, after the
/// initial guess).
fn fit_levels(
    p: &FitProblem<'_>,
    frames: &[usize],
    poses: &mut Vec<Pose>,
    memory: &mut impl LevelMemory,
    report: &mut FitReport,
) -> Result<(), Error> {
    let (len, dim) = (poses.len(), 3 * (p.skeleton.len() + 1));
    let all_params: Vec<f64> = frames.iter().map(|&f| f as f64).collect();
    let mut answers = Answers::new(frames.len(), dim);
    let mut scratch = LevelScratch::default();
    let levels = p.options.levels + usize::from(p.options.exact_finish);
    // Per level the constrained frames (indices) its IK solves, `None`
    // for every one (`FitOptions::samples_per_knot`).
    let samples: Vec<Option<Vec<usize>>> = (0..levels)
        .map(|level| {
            p.options
                .level_samples(frames, level_spacing(p.options, level))
        })
        .collect();
    // The constrained frames a subsampled level solves, and their
    // parameters (reused from level to level).
    let (mut level_frames, mut level_params) = (Vec::new(), Vec::new());
    // Whether the level above's errors after it are left to this level's
    // IK, which measures them at its reference poses anyway.
    let mut deferred = false;
    for level in 0..levels {
        let t_level = Instant::now();
        let spacing = level_spacing(p.options, level);
        let knots = Knots::new(Domain::frames(len), KnotSpacing::new(spacing)?)?;
        // 1–2. IK at the level's constrained frames from m_{k−1}: d^{t_j}.
        let sampled = &samples[level];
        let (ik_frames, params): (&[usize], &[f64]) = match sampled {
            Some(idx) => {
                level_frames.clear();
                level_frames.extend(idx.iter().map(|&j| frames[j]));
                level_params.clear();
                level_params.extend(idx.iter().map(|&j| all_params[j]));
                (&level_frames, &level_params)
            }
            None => (frames, &all_params),
        };
        answers.reshape(ik_frames.len());
        let reused = memory.recall(level, spacing, ik_frames, poses, &mut answers);
        let work = answers.solve(p, poses, ik_frames)?;
        if level == 0 {
            let e = if sampled.is_some() {
                let before = errors_at(p, poses, frames, |_, _| None);
                aggregate_errors(&before, frames, p.height)
            } else {
                aggregate_errors(&answers.input_errors, frames, p.height)
            };
            report.initial_max_error_percent = e.max_percent;
            report.initial_max_error_frame = e.max_frame;
        } else if deferred {
            if let Some(above) = report.levels.last_mut() {
                aggregate_errors(&answers.input_errors, frames, p.height).fill(above);
            }
            memory.errors_above(level, &answers.input_errors);
        }
        // 3–4. d_k fitted to the level's d^{t_j} (Eq. 2); m_k = m_{k−1} ⊕ d_k.
        let data = Samples {
            params,
            rows: &answers.rows,
            dim,
        };
        let map = memory.fit_and_compose(knots, data, &answers, poses, &mut scratch)?;
        // The errors after the level: measured now after the last level,
        // when the tolerance may stop the fit, or when the next level does
        // not solve every frame; else by the next level's IK.
        deferred = level + 1 < levels
            && p.options.tolerance_percent <= 0.0
            && samples[level + 1].is_none();
        let errors = if deferred {
            Vec::new()
        } else {
            errors_at(p, poses, frames, |j, f| memory.errors_after(j, f))
        };
        let mut r = LevelReport::new(spacing, work, reused);
        if !deferred {
            aggregate_errors(&errors, frames, p.height).fill(&mut r);
        }
        r.seconds = t_level.elapsed().as_secs_f64();
        let max_error = r.max_error_percent;
        report.levels.push(r);
        let done = LevelDone {
            level,
            spacing,
            frames: ik_frames,
            error_frames: frames,
            answers: &mut answers,
            poses,
            errors,
        };
        memory.store(done, map, &mut report.level_maps);
        if p.options.tolerance_percent > 0.0 && max_error <= p.options.tolerance_percent {
            break;
        }
    }
    Ok(())
}

/// Level `level`'s knot spacing (from 0): the coarsest halved per level,
/// and [`FINEST_SPACING`] for the exact finish and at the finest. (Never
/// finer than that: finer levels only add knots; `"levels": 30` halves 16
/// frames per knot to 3e-8, billions of knots, and the allocation aborted
/// the process.)
fn level_spacing(options: &FitOptions, level: usize) -> f64 {
    if level >= options.levels {
        // The exact finish: ¼ frame per knot interpolates data at distinct
        // integer frames.
        return FINEST_SPACING;
    }
    // Halving is exact in floating point.
    (options.coarsest_spacing * 0.5f64.powi(level as i32)).max(FINEST_SPACING)
}

/// The hybrid backend with the hinge axes the input's bent knees and
/// elbows show, for the frames where a limb is straight (measured once per
/// memory).
fn ik_with_hinge_axes(p: &FitProblem<'_>, memory: &mut impl LevelMemory) -> IkBackend {
    match (p.ik, p.map) {
        (IkBackend::Hybrid(o), Some(map)) if o.fallback_hinge_axes.iter().any(Option::is_none) => {
            let measured = memory.hinge_axes(|| hinge_axes_from_motion(p.skeleton, p.motion, map));
            IkBackend::Hybrid(o.or_fallback_hinge_axes(measured))
        }
        (ik, _) => ik,
    }
}

#[cfg(test)]
mod tests;
