//! What a fit reports: per level, the IK work and the constraint errors
//! after it; and the per-frame errors those are aggregated from.

use bspline_ml::UniformSpline;
use serde::Serialize;

use crate::WorldTransform;
use crate::ik::{Constraint, ConstraintKind, constraint_violation};

use super::frames::IkWork;

/// What one level did.
#[derive(Clone, Debug, Serialize)]
pub struct LevelReport {
    /// Knot spacing of this level, frames per knot.
    pub frames_per_knot: f64,
    /// Wall time of the level (IK, fit, composition), seconds.
    pub seconds: f64,
    /// IK iterations summed over the constrained frames.
    pub ik_iterations: usize,
    /// Constrained frames whose IK iterated (the others were answered in
    /// closed form, or reused).
    pub iterated_frames: usize,
    /// The most IK unknowns at any frame of the level: the hybrid solver's
    /// reduced ones (root, spine, swivels) where it solved limbs in closed
    /// form, else the numerical solver's active ones.
    pub max_unknowns: usize,
    /// Constrained frames whose IK answer was reused from the previous fit
    /// ([`IncrementalFitter`](super::IncrementalFitter)); 0 for a fresh fit.
    pub reused_frames: usize,
    /// The largest constraint violation after the level, % of height
    /// (positions and heights; orientations below).
    pub max_error_percent: f64,
    /// The mean violation over the length-type constraints, % of height.
    pub mean_error_percent: f64,
    /// The largest orientation violation after the level, degrees.
    pub max_orientation_error_degrees: f64,
    /// The frame of [`max_error_percent`](Self::max_error_percent) (the
    /// first such frame); `None` without length-type constraints.
    pub max_error_frame: Option<usize>,
    /// The frame of
    /// [`max_orientation_error_degrees`](Self::max_orientation_error_degrees);
    /// `None` when no orientation constraint is violated at all.
    pub max_orientation_error_frame: Option<usize>,
}

/// What [`fit_motion`](super::fit_motion) did.
#[derive(Clone, Debug, Serialize)]
pub struct FitReport {
    /// The character height the errors are relative to.
    pub height: f64,
    /// The number of constrained frames.
    pub constrained_frames: usize,
    /// The number of constraints.
    pub constraints: usize,
    /// The max error before any level (after the initial guess), % height.
    pub initial_max_error_percent: f64,
    /// The frame of [`initial_max_error_percent`](Self::initial_max_error_percent).
    pub initial_max_error_frame: Option<usize>,
    /// Time for validation and the initial guess, seconds.
    pub preprocessing_seconds: f64,
    /// One entry per level run.
    pub levels: Vec<LevelReport>,
    /// With [`FitOptions::keep_levels`](super::FitOptions::keep_levels), level `k`'s map `d_k` (rows of
    /// `3·(joints + 1)`: root translation, then each joint's rotation
    /// vector): the result is `m_0 ⊕ d_1 ⊕ … ⊕ d_h`, where `m_0` is the clip
    /// after the initial guess. Empty otherwise.
    #[serde(skip)]
    pub level_maps: Vec<UniformSpline>,
    /// Frames the ground finish changed after the levels: feet the levels
    /// left below the ground lifted onto it (the foot holds' edits only;
    /// 0 for a fit without them).
    pub lifted_frames: usize,
}

impl LevelReport {
    /// A level's report before its errors are measured (NaN, no frames)
    /// and its time taken.
    pub(super) fn new(frames_per_knot: f64, work: IkWork, reused_frames: usize) -> Self {
        LevelReport {
            frames_per_knot,
            seconds: 0.0,
            ik_iterations: work.iterations,
            iterated_frames: work.iterated_frames,
            max_unknowns: work.max_unknowns,
            reused_frames,
            max_error_percent: f64::NAN,
            mean_error_percent: f64::NAN,
            max_orientation_error_degrees: f64::NAN,
            max_error_frame: None,
            max_orientation_error_frame: None,
        }
    }
}

impl FitReport {
    /// The report of a fit before any level.
    pub(super) fn new(height: f64, constrained_frames: usize, constraints: usize) -> Self {
        FitReport {
            height,
            constrained_frames,
            constraints,
            initial_max_error_percent: 0.0,
            initial_max_error_frame: None,
            preprocessing_seconds: 0.0,
            levels: Vec::new(),
            level_maps: Vec::new(),
            lifted_frames: 0,
        }
    }

    /// The max error after the last level (or before any), % of height.
    #[must_use]
    pub fn final_max_error_percent(&self) -> f64 {
        self.levels
            .last()
            .map_or(self.initial_max_error_percent, |l| l.max_error_percent)
    }
}

/// One constrained frame's errors: length-type violations (positions,
/// heights, inequalities; in the skeleton's units) and orientation
/// violations (radians). Eased constraints are left out
/// ([`Constraint::with_ease`]: they guide, they are not met).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct FrameErrors {
    /// The largest length-type violation.
    pub(super) max_length: f64,
    /// Their sum.
    pub(super) sum_length: f64,
    /// Their number.
    pub(super) length_count: usize,
    /// The largest orientation violation, radians.
    pub(super) max_orientation: f64,
}

impl FrameErrors {
    /// The errors of `constraints` given the world transforms of their
    /// joints and ancestors.
    pub(super) fn in_world(constraints: &[Constraint], world: &[WorldTransform]) -> Self {
        let mut e = Self::default();
        for c in constraints {
            if c.ease() < 1.0 {
                continue;
            }
            let v = constraint_violation(
                c,
                |j, off| world[j].position_world + world[j].rotation_world * off,
                |j| world[j].rotation_world,
            );
            if matches!(c.kind(), ConstraintKind::Orientation { .. }) {
                e.max_orientation = e.max_orientation.max(v);
            } else {
                e.max_length = e.max_length.max(v);
                e.sum_length += v;
                e.length_count += 1;
            }
        }
        e
    }
}

pub(super) struct ErrorSummary {
    /// Max length-type violation, % of height.
    pub(super) max_percent: f64,
    /// Mean length-type violation, % of height.
    pub(super) mean_percent: f64,
    /// Max orientation violation, degrees.
    pub(super) max_orientation_degrees: f64,
    /// The (first) frame of `max_percent`.
    pub(super) max_frame: Option<usize>,
    /// The (first) frame of `max_orientation_degrees`, if it is above 0.
    pub(super) max_orientation_frame: Option<usize>,
}

impl ErrorSummary {
    /// Writes the summary into a level's report.
    pub(super) fn fill(&self, r: &mut LevelReport) {
        r.max_error_percent = self.max_percent;
        r.mean_error_percent = self.mean_percent;
        r.max_orientation_error_degrees = self.max_orientation_degrees;
        r.max_error_frame = self.max_frame;
        r.max_orientation_error_frame = self.max_orientation_frame;
    }
}

/// Max and mean length violation (% of height) and max orientation
/// violation (degrees) of per-frame errors, `per_frame[j]` at `frames[j]`,
/// with the frames of the maxima.
pub(super) fn aggregate_errors(
    per_frame: &[FrameErrors],
    frames: &[usize],
    height: f64,
) -> ErrorSummary {
    let (mut max_l, mut sum_l, mut n_l, mut max_o) = (0.0f64, 0.0, 0, 0.0f64);
    let (mut frame_l, mut frame_o) = (None, None);
    for (e, &f) in per_frame.iter().zip(frames) {
        let (a, b, c, d) = (
            e.max_length,
            e.sum_length,
            e.length_count,
            e.max_orientation,
        );
        if c > 0 && !a.is_nan() && (frame_l.is_none() || a > max_l) {
            max_l = a;
            frame_l = Some(f);
        }
        sum_l += b;
        n_l += c;
        if d > max_o {
            max_o = d;
            frame_o = Some(f);
        }
    }
    let pct = 100.0 / height;
    ErrorSummary {
        max_percent: max_l * pct,
        mean_percent: if n_l > 0 {
            sum_l / n_l as f64 * pct
        } else {
            0.0
        },
        max_orientation_degrees: max_o.to_degrees(),
        max_frame: frame_l,
        max_orientation_frame: frame_o,
    }
}
