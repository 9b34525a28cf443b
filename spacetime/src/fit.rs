//! Hierarchical motion fitting (paper Sec. 4): per-frame IK answers fitted
//! coarse to fine by multilevel B-spline displacement maps, each level
//! composed onto the motion with `⊕`.
//!
//! For level `k = 1..h` with knot spacing `s_k = s_0 / 2^(k−1)` frames:
//!
//! 1. at every constrained frame `t_j`, IK from the reference
//!    `m_{k−1}(t_j)` gives `m^{t_j}`;
//! 2. `d^{t_j} = m^{t_j} ⊖ m_{k−1}(t_j)`;
//! 3. one uniform cubic B-spline `d_k` at spacing `s_k` is fitted to all
//!    `d^{t_j}` at once (Eq. 2, every component in one pass);
//! 4. `m_k(t) = m_{k−1}(t) ⊕ d_k(t)` at **every** frame.
//!
//! Levels compose by `⊕`; their displacements are never summed. The IK
//! calls of one level are independent and run in parallel, with results
//! identical to a serial run.

use std::collections::BTreeMap;
use std::time::Instant;

use bspline_ml::{
    Domain, FitScratch, KnotSpacing, Knots, Multilevel, MultilevelOptions, UniformSpline,
};
use glam::DVec3;
use quatmap::{Displacement, Pose};
use rayon::prelude::*;
use serde::Serialize;

use crate::fk::{WorldTransform, forward_kinematics_subset_into};
use crate::ik::{
    Constraint, ConstraintKind, HybridOptions, HybridSolver, IkProblem, IkSolution, JointLimit,
    NumericalOptions, NumericalSolver, Rigidity, constraint_violation, hinge_axes_from_motion,
};
use crate::{Error, HumanoidMap, Motion, Skeleton};

/// Constraints keyed by frame: what the edited motion must meet.
///
/// An interval constraint (a foot planted from frame `a` to `b`) is one
/// constraint per frame of the interval ([`FrameConstraints::add_interval`]).
/// Every change to a frame's constraints gives that frame a new *stamp*,
/// which lets [`IncrementalFitter`] reuse the IK answers of untouched
/// frames.
#[derive(Clone, Debug, Default)]
pub struct FrameConstraints {
    by_frame: BTreeMap<usize, (u64, Vec<Constraint>)>,
}

/// Stamps are unique across every `FrameConstraints` of the process.
fn next_stamp() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

impl FrameConstraints {
    /// No constraints.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `c` at `frame`.
    pub fn add(&mut self, frame: usize, c: Constraint) {
        let e = self.by_frame.entry(frame).or_default();
        e.0 = next_stamp();
        e.1.push(c);
    }

    /// Adds one constraint per frame of `frames` (end exclusive), made by
    /// `make(frame)`.
    ///
    /// # Errors
    /// The first error `make` returns.
    pub fn add_interval(
        &mut self,
        frames: std::ops::Range<usize>,
        mut make: impl FnMut(usize) -> Result<Constraint, Error>,
    ) -> Result<(), Error> {
        for f in frames {
            self.add(f, make(f)?);
        }
        Ok(())
    }

    /// Removes every constraint at `frame`.
    pub fn clear_frame(&mut self, frame: usize) {
        self.by_frame.remove(&frame);
    }

    /// Replaces the constraints at `frame` (none: the frame is
    /// unconstrained).
    pub fn set_frame(&mut self, frame: usize, constraints: Vec<Constraint>) {
        if constraints.is_empty() {
            self.by_frame.remove(&frame);
        } else {
            self.by_frame.insert(frame, (next_stamp(), constraints));
        }
    }

    /// The constrained frames, ascending.
    pub fn frames(&self) -> impl Iterator<Item = usize> + '_ {
        self.by_frame.keys().copied()
    }

    /// The constraints at `frame` (empty when none).
    #[must_use]
    pub fn at(&self, frame: usize) -> &[Constraint] {
        self.by_frame.get(&frame).map_or(&[], |e| e.1.as_slice())
    }

    /// The stamp of `frame`'s constraints: it changes whenever they do
    /// (0 for an unconstrained frame).
    #[must_use]
    pub fn stamp(&self, frame: usize) -> u64 {
        self.by_frame.get(&frame).map_or(0, |e| e.0)
    }

    /// The number of constrained frames.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.by_frame.len()
    }

    /// The total number of constraints.
    #[must_use]
    pub fn len(&self) -> usize {
        self.by_frame.values().map(|e| e.1.len()).sum()
    }

    /// Whether there is no constraint.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.by_frame.is_empty()
    }

    /// Iterates `(frame, constraints)` ascending.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &[Constraint])> + '_ {
        self.by_frame.iter().map(|(f, e)| (*f, e.1.as_slice()))
    }
}

/// Which IK solver runs at the constrained frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkBackend {
    /// The numerical penalty-method solver of Sec. 5.1.
    Numerical(NumericalOptions),
    /// The hybrid solver of Sec. 5.2: closed-form limbs on the elbow
    /// circle, numerical root and spine. Uses the humanoid map of
    /// [`FitOptions::humanoid`] (detected from the skeleton when unset);
    /// frames whose constraints it cannot reduce fall back to the
    /// numerical solver.
    Hybrid(HybridOptions),
}

impl Default for IkBackend {
    fn default() -> Self {
        IkBackend::Numerical(NumericalOptions::default())
    }
}

/// How the initial guess (Sec. 4.5) measures the root shift at a frame
/// from the shifts `dᵢ = target − current` of its contact constraints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
pub enum InitialGuess {
    /// The average of the `dᵢ` (the paper's rule).
    #[default]
    Average,
    /// The average horizontally, the lowest `dᵢ.y` vertically: the pelvis
    /// drops far enough for the lowest planted foot, so every leg can reach
    /// its target with the torso as it is (a raised foot bends its knee).
    /// With the hybrid solver more frames are then solved in closed form
    /// without iterating.
    LowestContact,
}

/// Options of [`fit_motion`]; the defaults are the paper's Table 1 setup.
#[derive(Clone, Debug)]
pub struct FitOptions {
    /// Frames per knot at the coarsest level (16). It sets how far in time
    /// an edit spreads (Figure 2). Levels finer than ¼ frame per knot (where
    /// the spline already interpolates every frame) are fitted at ¼.
    pub coarsest_spacing: f64,
    /// The number of levels (4: 16, 8, 4, 2 frames per knot), at most 30.
    pub levels: usize,
    /// Stop early once the max constraint error is at most this percentage
    /// of the character's height (0: run every level).
    pub tolerance_percent: f64,
    /// The IK solver (the hybrid: closed-form limbs where the torso need
    /// not move, else numerical Levenberg–Marquardt until every constraint
    /// is met; see [`FitOptions::default_ik`]).
    pub ik: IkBackend,
    /// The humanoid map for the hybrid solver (default: detected).
    pub humanoid: Option<HumanoidMap>,
    /// Per-joint rigidity (default: [`Rigidity::for_skeleton`] with the
    /// root translation stiffened from 4 to 40).
    pub rigidity: Option<Rigidity>,
    /// Shift the root by the average shift of the position constraints
    /// marked as contacts ([`Constraint::as_contact`]) before level 1
    /// (Sec. 4.5), propagated smoothly by one B-spline at
    /// the coarsest spacing (on). It does not depend on `levels`, so the
    /// first `k` levels of any run are the same.
    pub initial_guess: bool,
    /// After the last level, one more level fine enough (¼ frame per knot)
    /// to interpolate the IK answers, so every constraint is met at its
    /// frame; the map stays C² (off).
    pub exact_finish: bool,
    /// How the initial root shift is measured when `initial_guess` is on
    /// ([`InitialGuess::Average`], the paper's).
    pub initial_guess_mode: InitialGuess,
    /// Run the per-frame IK calls on all cores (on). Results are identical
    /// either way.
    pub parallel: bool,
    /// Keep each level's displacement map `d_k` in
    /// [`FitReport::level_maps`] (off).
    pub keep_levels: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            coarsest_spacing: 16.0,
            levels: 4,
            tolerance_percent: 0.0,
            ik: Self::default_ik(),
            humanoid: None,
            rigidity: None,
            initial_guess: true,
            initial_guess_mode: InitialGuess::Average,
            exact_finish: false,
            parallel: true,
            keep_levels: false,
        }
    }
}

impl FitOptions {
    /// The fitter's default IK: [`HybridOptions`] with
    /// [`iterate_numerically`](HybridOptions::iterate_numerically) and
    /// [`stop_when_reached`](HybridOptions::stop_when_reached), limbs
    /// started at their reference swivel alone (no
    /// [`elbow_candidate`](HybridOptions::elbow_candidate)). Each
    /// level needs IK answers that meet the constraints near the current
    /// motion, not the exact minimiser of Eq. 6: on the terrain walk this is
    /// about 10x faster than converged numerical LM at the same or lower
    /// errors per level (`spacetime bench --ik lm` compares).
    #[must_use]
    pub fn default_ik() -> IkBackend {
        IkBackend::Hybrid(
            HybridOptions::default()
                .iterate_numerically(true)
                .stop_when_reached(true)
                .elbow_candidate(false),
        )
    }

    /// Sets the coarsest spacing, frames per knot.
    #[must_use]
    pub fn coarsest_spacing(mut self, frames: f64) -> Self {
        self.coarsest_spacing = frames;
        self
    }
    /// Sets the number of levels.
    #[must_use]
    pub fn levels(mut self, levels: usize) -> Self {
        self.levels = levels;
        self
    }
    /// Sets the early-stop tolerance, percent of height.
    #[must_use]
    pub fn tolerance_percent(mut self, p: f64) -> Self {
        self.tolerance_percent = p;
        self
    }
    /// Sets the IK backend.
    #[must_use]
    pub fn ik(mut self, ik: IkBackend) -> Self {
        self.ik = ik;
        self
    }
    /// Turns the initial guess on or off.
    #[must_use]
    pub fn initial_guess(mut self, on: bool) -> Self {
        self.initial_guess = on;
        self
    }
    /// Sets how the initial root shift is measured (and turns it on).
    #[must_use]
    pub fn initial_guess_mode(mut self, mode: InitialGuess) -> Self {
        self.initial_guess = true;
        self.initial_guess_mode = mode;
        self
    }
    /// Turns the exact finish on or off.
    #[must_use]
    pub fn exact_finish(mut self, on: bool) -> Self {
        self.exact_finish = on;
        self
    }
    /// Turns parallel IK on or off.
    #[must_use]
    pub fn parallel(mut self, on: bool) -> Self {
        self.parallel = on;
        self
    }
    /// Keeps (or not) the per-level displacement maps in the report.
    #[must_use]
    pub fn keep_levels(mut self, on: bool) -> Self {
        self.keep_levels = on;
        self
    }

    /// Sets the humanoid map the hybrid solver uses.
    #[must_use]
    pub fn humanoid(mut self, map: HumanoidMap) -> Self {
        self.humanoid = Some(map);
        self
    }
    /// Sets the rigidity.
    #[must_use]
    pub fn rigidity(mut self, r: Rigidity) -> Self {
        self.rigidity = Some(r);
        self
    }
}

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
    /// ([`IncrementalFitter`]); 0 for a fresh fit.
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

/// What [`fit_motion`] did.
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
    /// With [`FitOptions::keep_levels`], level `k`'s map `d_k` (rows of
    /// `3·(joints + 1)`: root translation, then each joint's rotation
    /// vector): the result is `m_0 ⊕ d_1 ⊕ … ⊕ d_h`, where `m_0` is the clip
    /// after the initial guess. Empty otherwise.
    #[serde(skip)]
    pub level_maps: Vec<UniformSpline>,
}

impl FitReport {
    /// The max error after the last level (or before any), % of height.
    #[must_use]
    pub fn final_max_error_percent(&self) -> f64 {
        self.levels
            .last()
            .map_or(self.initial_max_error_percent, |l| l.max_error_percent)
    }
}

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
/// [`Error::InvalidArgument`] for a constrained frame outside the motion, a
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
    fit_motion_cached(skeleton, motion, constraints, limits, height, options, None)
}

/// What one level of a fit computed, kept between fits so that an edit
/// recomputes only what it changes: the IK answers of constrained frames
/// whose reference pose and constraints did not change are reused, and
/// (with the same constrained frames) only the control points near
/// re-solved frames, and the frames that they or a changed pose reach, are
/// recomputed.
#[derive(Clone, Debug, Default)]
struct LevelCache {
    /// The constrained frames, their constraint stamps and IK answers.
    frames: Vec<usize>,
    stamps: Vec<u64>,
    rows: Vec<f64>,
    /// Frames per knot.
    spacing: f64,
    /// Every frame's pose before and after the level.
    input: Vec<Pose>,
    output: Vec<Pose>,
    /// The level's displacement map.
    spline: Option<UniformSpline>,
    /// Per constrained frame, its errors before and after the level.
    input_errors: Vec<FrameError>,
    errors: Vec<FrameError>,
    /// Which fit stored this level ([`FitCache::fits`] then).
    fit: u64,
}

/// What a fit computed, kept by [`IncrementalFitter`] for the next.
#[derive(Clone, Debug, Default)]
struct FitCache {
    /// The number of fits that stored into this cache.
    fits: u64,
    /// Each level's.
    levels: Vec<LevelCache>,
    /// The hinge axes the input shows ([`hinge_axes_from_motion`]).
    hinge_axes: Option<[Option<glam::DVec3>; 4]>,
}

/// One frame's constraint errors: max and sum of the length violations,
/// their count, and the max orientation violation (radians).
type FrameError = (f64, f64, usize, f64);

/// A cache checked to hold a spline holds one.
fn unreachable_cache() -> Error {
    Error::InvalidArgument("internal: a cached level without its spline".into())
}

#[allow(clippy::too_many_arguments)]
fn fit_motion_cached(
    skeleton: &Skeleton,
    motion: &Motion,
    constraints: &FrameConstraints,
    limits: &[JointLimit],
    height: f64,
    options: &FitOptions,
    mut cache: Option<&mut FitCache>,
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
    let nj = skeleton.len();
    let dim = 3 * (nj + 1);
    let len = motion.len();
    let mut poses: Vec<Pose> = motion.poses().to_vec();

    if options.initial_guess {
        shift_root(
            skeleton,
            motion,
            &mut poses,
            constraints,
            &frames,
            &error_joints,
            options,
        )?;
    }
    let mut report = FitReport {
        height,
        constrained_frames: frames.len(),
        constraints: constraints.len(),
        initial_max_error_percent: 0.0,
        initial_max_error_frame: None,
        preprocessing_seconds: 0.0,
        levels: Vec::new(),
        level_maps: Vec::new(),
    };
    // The hybrid IK's humanoid map, detected once for every level, and
    // the hinge axes the input's bent knees and elbows show, for the
    // frames where a limb is straight.
    let detected;
    let map = match (&options.ik, &options.humanoid) {
        (IkBackend::Hybrid(_), Some(m)) => Some(m),
        (IkBackend::Hybrid(_), None) => {
            detected = HumanoidMap::detect(skeleton);
            Some(&detected)
        }
        (IkBackend::Numerical(_), _) => None,
    };
    let ik = match (options.ik, map) {
        (IkBackend::Hybrid(o), Some(map)) if o.fallback_hinge_axes.iter().any(Option::is_none) => {
            // The input, skeleton and options are a cache's for its life.
            let measured = match cache.as_deref_mut() {
                Some(c) => *c
                    .hinge_axes
                    .get_or_insert_with(|| hinge_axes_from_motion(skeleton, motion, map)),
                None => hinge_axes_from_motion(skeleton, motion, map),
            };
            IkBackend::Hybrid(o.or_fallback_hinge_axes(measured))
        }
        (ik, _) => ik,
    };
    report.preprocessing_seconds = t_start.elapsed().as_secs_f64();
    let domain = Domain::frames(len);
    let mut rows = vec![0.0; frames.len() * dim];
    let params: Vec<f64> = frames.iter().map(|&f| f as f64).collect();
    let mut level_scratch = LevelScratch::default();
    let mut scratch = FitScratch::new();
    let (mut todo, mut todo_frames, mut todo_rows) = (Vec::new(), Vec::new(), Vec::new());
    // Per constrained frame, the errors at `poses` before the level: from
    // the level's IK solves (which run forward kinematics at those poses
    // anyway), or the cached level's for the frames it does not re-solve.
    let (mut input_errors, mut todo_errors) = (Vec::new(), Vec::new());
    // The level above's errors after it were left to this level's IK
    // (`input_errors` are they).
    let mut deferred = false;
    let (mut dirty, mut changed_controls, mut moved) = (Vec::new(), Vec::new(), Vec::new());
    let mut input: Vec<Pose> = Vec::new();
    let mut recycled: Vec<Pose> = Vec::new();
    // The fit that stored the level above in the cache, when that level ran
    // incrementally in this fit (see `dirty`).
    let mut above_fit: Option<u64> = None;
    let fit_id = match cache.as_deref_mut() {
        Some(c) => {
            c.fits += 1;
            c.fits
        }
        None => 0,
    };
    let mut spacing = options.coarsest_spacing;
    let total_levels = options.levels + usize::from(options.exact_finish);
    for level in 0..total_levels {
        if frames.is_empty() {
            break;
        }
        if level == options.levels {
            // The exact finish: ¼ frame per knot interpolates data at
            // distinct integer frames.
            spacing = FINEST_SPACING;
        }
        // Never finer than that: finer levels only add knots (`"levels": 30`
        // halves 16 frames per knot to 3e-8, billions of knots, and the
        // allocation aborted the process).
        spacing = spacing.max(FINEST_SPACING);
        let t_level = Instant::now();
        let knots = Knots::new(domain, KnotSpacing::new(spacing)?)?;
        // This level as the cached fit computed it (taken out, put back
        // updated at the end of the level).
        let mut prev = cache
            .as_deref_mut()
            .and_then(|c| c.levels.get_mut(level))
            .map(std::mem::take);
        // Incremental: the same constrained frames and knots, so the
        // cached control points and poses line up with this fit's. Its
        // spline is moved out (and back in at the end), not copied.
        let mut inc_spline = None;
        if let Some(c) = prev.as_mut()
            && c.spacing == spacing
            && c.frames == frames
            && c.input.len() == len
        {
            inc_spline = c.spline.take();
        }
        let is_inc = inc_spline.is_some();
        // Frames whose pose before this level differs from the cached one.
        // When the cached level and the one before it were stored by the
        // same fit, and that level ran incrementally now, a frame it did
        // not move still has that fit's pose: only moved frames can differ.
        dirty.clear();
        match prev.as_ref().filter(|_| is_inc) {
            Some(c) if above_fit == Some(c.fit) && moved.len() == len => dirty.extend(
                poses
                    .iter()
                    .zip(&c.input)
                    .zip(&moved)
                    .map(|((p, q), &m)| m && p != q),
            ),
            Some(c) => dirty.extend(poses.iter().zip(&c.input).map(|(p, q)| p != q)),
            None => dirty.resize(len, true),
        }
        // For the next level: this level's cached fit, if it ran
        // incrementally now (its `moved` then says which frames changed).
        let this_fit = prev.as_ref().filter(|_| is_inc).map(|c| c.fit);
        // Frames whose reference pose and constraints are those of the
        // cached fit reuse its IK answer (bit for bit the same result).
        todo.clear();
        input_errors.clear();
        input_errors.resize(frames.len(), (0.0, 0.0, 0, 0.0));
        let mut reused = 0;
        match prev.as_mut() {
            Some(c) if is_inc && c.input_errors.len() == frames.len() => {
                // The same frames in the same order: the cached answers are
                // taken whole (swapped, not copied) and the re-solved ones
                // overwritten below.
                std::mem::swap(&mut rows, &mut c.rows);
                for (j, &f) in frames.iter().enumerate() {
                    if !dirty[f] && c.stamps[j] == constraints.stamp(f) {
                        input_errors[j] = c.input_errors[j];
                        reused += 1;
                    } else {
                        todo.push(j);
                    }
                }
            }
            Some(c)
                if !is_inc && c.input.len() == len && c.input_errors.len() == c.frames.len() =>
            {
                for (j, &f) in frames.iter().enumerate() {
                    let hit =
                        c.frames.binary_search(&f).ok().filter(|&i| {
                            c.stamps[i] == constraints.stamp(f) && c.input[f] == poses[f]
                        });
                    match hit {
                        Some(i) => {
                            rows[j * dim..(j + 1) * dim]
                                .copy_from_slice(&c.rows[i * dim..(i + 1) * dim]);
                            input_errors[j] = c.input_errors[i];
                            reused += 1;
                        }
                        None => todo.push(j),
                    }
                }
            }
            _ => todo.extend(0..frames.len()),
        }
        // Every frame to solve (`todo` is then 0..n): straight into `rows`.
        let every = todo.len() == frames.len();
        if !every {
            todo_frames.clear();
            todo_frames.extend(todo.iter().map(|&j| frames[j]));
            todo_rows.resize(todo.len() * dim, 0.0);
            todo_errors.resize(todo.len(), (0.0, 0.0, 0, 0.0));
        }
        let (iterations, iterated, max_unknowns) = solve_frames(
            skeleton,
            motion,
            &poses,
            constraints,
            limits,
            &rigidity,
            height,
            if every { &frames } else { &todo_frames },
            if every { &mut rows } else { &mut todo_rows },
            if every {
                &mut input_errors
            } else {
                &mut todo_errors
            },
            &error_joints,
            map,
            ik,
            options,
        )?;
        if !every {
            for (k, &j) in todo.iter().enumerate() {
                rows[j * dim..(j + 1) * dim].copy_from_slice(&todo_rows[k * dim..(k + 1) * dim]);
                input_errors[j] = todo_errors[k];
            }
        }
        if level == 0 {
            let e = aggregate_errors(&input_errors, &frames, height);
            report.initial_max_error_percent = e.max_percent;
            report.initial_max_error_frame = e.max_frame;
        } else if deferred {
            // The level above's errors after it.
            if let Some(r) = report.levels.last_mut() {
                aggregate_errors(&input_errors, &frames, height).fill(r);
            }
            if let Some(c) = cache
                .as_deref_mut()
                .and_then(|c| c.levels.get_mut(level - 1))
            {
                c.errors.clone_from(&input_errors);
            }
        }
        if cache.is_some() && !is_inc {
            input.clone_from(&poses);
        }
        // Incremental: the cached output becomes this level's output
        // buffer (moved, not copied); only the frames that change are
        // recomputed into it.
        let mut out = match prev.as_mut() {
            Some(c) if is_inc => std::mem::take(&mut c.output),
            _ => Vec::new(),
        };
        // The level's displacement map, composed onto the motion. With a
        // cached level, Eq. 2 is recomputed only for the control points
        // whose proximity set holds a re-solved frame, and the map is
        // evaluated and composed only where such a control point, or the
        // pose before the level, changed; everything else is the cached
        // fit's, which is what the full computation would give.
        moved.clear();
        let inc = prev.as_ref().filter(|_| is_inc);
        let spline = match inc {
            Some(_) => {
                let Some(mut sp) = inc_spline.take() else {
                    return Err(unreachable_cache());
                };
                let m = knots.control_count();
                changed_controls.clear();
                changed_controls.resize(m, false);
                for &j in &todo {
                    let (i, _) = knots.locate(params[j]);
                    for flag in &mut changed_controls[i..(i + 4).min(m)] {
                        *flag = true;
                    }
                }
                let mut k = 0;
                while k < m {
                    if changed_controls[k] {
                        let start = k;
                        while k < m && changed_controls[k] {
                            k += 1;
                        }
                        sp.refit_controls_with(&params, &rows, start..k, &mut scratch)?;
                    } else {
                        k += 1;
                    }
                }
                // `out[f]` holds the cached output; a frame whose input or
                // nearby control points changed gets `input ⊕ d(f)`.
                let one = |row: &mut Vec<f64>, (f, (o, p)): (usize, (&mut Pose, &Pose))| {
                    let (i, _) = knots.locate(f as f64);
                    let touched = changed_controls[i..(i + 4).min(m)].iter().any(|&b| b);
                    if dirty[f] || touched {
                        row.resize(dim, 0.0);
                        sp.eval_frames_into(f..f + 1, row);
                        o.clone_from(p);
                        compose_pose(o, row);
                        true
                    } else {
                        false
                    }
                };
                if options.parallel {
                    out.par_iter_mut()
                        .zip(poses.par_iter())
                        .enumerate()
                        .map_init(Vec::new, one)
                        .collect_into_vec(&mut moved);
                } else {
                    let mut row = Vec::new();
                    moved.extend(
                        out.iter_mut()
                            .zip(poses.iter())
                            .enumerate()
                            .map(|x| one(&mut row, x)),
                    );
                }
                // The input goes to the cache, the output on to the next
                // level.
                recycled = std::mem::replace(
                    &mut input,
                    std::mem::replace(&mut poses, std::mem::take(&mut out)),
                );
                Some(sp)
            }
            None => {
                let sp = fit_and_compose(
                    knots,
                    dim,
                    &params,
                    &rows,
                    &mut poses,
                    &mut level_scratch,
                    &mut scratch,
                    options.parallel,
                    cache.is_some() || options.keep_levels,
                )?;
                moved.resize(len, true);
                sp
            }
        };
        // The constraint errors after the level, per constrained frame
        // (cached where neither the pose nor the constraints changed):
        // measured here after the last level, or when the tolerance may
        // stop the fit; otherwise the next level's IK measures them at its
        // input poses (these) and they are filled in there.
        deferred = level + 1 < total_levels && options.tolerance_percent <= 0.0;
        let mut frame_errors = if deferred {
            Vec::new()
        } else {
            errors_reusing(
                skeleton,
                motion,
                &poses,
                constraints,
                &frames,
                &error_joints,
                |j, f| {
                    inc.filter(|c| !moved[f] && c.stamps[j] == constraints.stamp(f))
                        .and_then(|c| c.errors.get(j).copied())
                },
                options.parallel,
            )
        };
        let mut level_report = LevelReport {
            frames_per_knot: spacing,
            seconds: t_level.elapsed().as_secs_f64(),
            ik_iterations: iterations,
            iterated_frames: iterated,
            max_unknowns,
            reused_frames: reused,
            max_error_percent: f64::NAN,
            mean_error_percent: f64::NAN,
            max_orientation_error_degrees: f64::NAN,
            max_error_frame: None,
            max_orientation_error_frame: None,
        };
        if !deferred {
            aggregate_errors(&frame_errors, &frames, height).fill(&mut level_report);
        }
        let max_e = level_report.max_error_percent;
        report.levels.push(level_report);
        if let Some(c) = cache.as_deref_mut().map(|c| &mut c.levels) {
            if c.len() <= level {
                c.resize_with(level + 1, LevelCache::default);
            }
            let mut lc = prev.unwrap_or_default();
            lc.frames.clone_from(&frames);
            lc.stamps.clear();
            lc.stamps
                .extend(frames.iter().map(|&f| constraints.stamp(f)));
            if lc.rows.len() == rows.len() {
                // The next level overwrites every row it uses.
                std::mem::swap(&mut lc.rows, &mut rows);
            } else {
                lc.rows.clone_from(&rows);
            }
            lc.fit = fit_id;
            lc.spacing = spacing;
            std::mem::swap(&mut lc.input, &mut input);
            if lc.output.is_empty() {
                // Taken as this level's output buffer: reuse the spare one.
                std::mem::swap(&mut lc.output, &mut recycled);
            }
            lc.output.clone_from(&poses);
            std::mem::swap(&mut lc.errors, &mut frame_errors);
            std::mem::swap(&mut lc.input_errors, &mut input_errors);
            if options.keep_levels {
                report.level_maps.extend(spline.clone());
            }
            lc.spline = spline;
            c[level] = lc;
        } else if options.keep_levels {
            report.level_maps.extend(spline);
        }
        above_fit = this_fit;
        if options.tolerance_percent > 0.0 && max_e <= options.tolerance_percent {
            break;
        }
        spacing *= 0.5;
    }
    // Every twist (a knee's bend) inside its limit at every frame, not
    // only at the constrained ones (after the cache took the last level's
    // output, so an incremental refit does the same).
    crate::ik::clamp_twists(&mut poses, limits);
    let out = motion.with_poses(skeleton, poses)?;
    Ok((out, report))
}

/// The finest knot spacing of any level, frames per knot: at ¼ frame a
/// cubic B-spline already interpolates data at distinct integer frames (the
/// exact finish), so finer spacings change nothing at the frames and cost
/// four more knots per frame at every halving.
pub(crate) const FINEST_SPACING: f64 = 0.25;

/// The root translation's rigidity in the fitter's default [`Rigidity`]
/// (per unit of character height; [`Rigidity::for_skeleton`] gives 4).
///
/// With the root cheap, the per-frame IK fixes whichever foot is
/// constrained by moving the whole body, so its answers jump in the root
/// component where the constrained foot changes (frames 1–2 apart at a
/// step); no spline of 2 frames per knot follows that, and the max error
/// sits at those frames. Stiffer, each foot is met mostly by its own leg,
/// whose components do not conflict between the feet.
const FIT_ROOT_RIGIDITY: f64 = 40.0;

fn default_rigidity(skeleton: &Skeleton) -> Rigidity {
    let mut r = Rigidity::for_skeleton(skeleton);
    // Index 0 (the root translation) always exists and 40 is positive.
    let _ = r.set(0, FIT_ROOT_RIGIDITY);
    r
}

fn validate(
    skeleton: &Skeleton,
    motion: &Motion,
    constraints: &FrameConstraints,
    limits: &[JointLimit],
    rigidity: &Rigidity,
    height: f64,
    options: &FitOptions,
) -> Result<(), Error> {
    let bad = |s: String| Err(Error::InvalidArgument(s));
    if !(height.is_finite() && height > 0.0) {
        return bad(format!("character height {height} is not positive"));
    }
    if !(options.coarsest_spacing.is_finite() && options.coarsest_spacing > 0.0) {
        return bad(format!(
            "coarsest knot spacing {} is not a positive number of frames",
            options.coarsest_spacing
        ));
    }
    if options.levels == 0 || options.levels > 30 {
        return bad(format!("{} levels; use 1 to 30", options.levels));
    }
    if !(options.tolerance_percent.is_finite() && options.tolerance_percent >= 0.0) {
        return bad(format!(
            "tolerance {}% is not a non-negative number",
            options.tolerance_percent
        ));
    }
    // What `IkProblem::validate` checks per frame, once for the whole fit:
    // the solvers skip it (a motion's poses are finite and all of one
    // length, its translations one count per frame).
    if motion.pose(0).len() != skeleton.len()
        || motion.frame_translations(0).len() != skeleton.translated_joints().len()
    {
        return bad(format!(
            "the motion's poses have {} rotations and {} translations, the skeleton has {} joints ({} translated)",
            motion.pose(0).len(),
            motion.frame_translations(0).len(),
            skeleton.len(),
            skeleton.translated_joints().len()
        ));
    }
    if rigidity.weights().len() != skeleton.len() + 1 {
        return bad(format!(
            "rigidity has {} weights, the skeleton needs {}",
            rigidity.weights().len(),
            skeleton.len() + 1
        ));
    }
    if let Some((i, l)) = limits
        .iter()
        .enumerate()
        .find(|(_, l)| l.joint() >= skeleton.len())
    {
        return bad(format!(
            "joint limit {i} names joint {} but the skeleton has {} joints",
            l.joint(),
            skeleton.len()
        ));
    }
    for (f, cs) in constraints.iter() {
        if f >= motion.len() {
            return bad(format!(
                "a constraint at frame {f} is outside the clip's frames 0..{}",
                motion.len()
            ));
        }
        for c in cs {
            if c.joint() >= skeleton.len() {
                return bad(format!(
                    "a constraint at frame {f} names joint {} but the skeleton has {} joints",
                    c.joint(),
                    skeleton.len()
                ));
            }
        }
    }
    Ok(())
}

/// IK at every constrained frame from the current poses; row `i` of
/// `rows` gets `m^{t_i} ⊖ m(t_i)` and `errors[i]` the frame's constraint
/// errors at `m(t_i)` (those of [`frame_error`], forward kinematics over
/// `error_joints`). Returns the summed iterations and the
/// number of frames that iterated, and the most unknowns of any frame.
#[allow(clippy::too_many_arguments)]
fn solve_frames(
    skeleton: &Skeleton,
    motion: &Motion,
    poses: &[Pose],
    constraints: &FrameConstraints,
    limits: &[JointLimit],
    rigidity: &Rigidity,
    height: f64,
    frames: &[usize],
    rows: &mut [f64],
    errors: &mut [FrameError],
    error_joints: &[usize],
    map: Option<&HumanoidMap>,
    ik: IkBackend,
    options: &FitOptions,
) -> Result<(usize, usize, usize), Error> {
    let dim = 3 * (skeleton.len() + 1);
    let solve_one = |state: &mut FrameState,
                     ((&f, row), error): ((&usize, &mut [f64]), &mut FrameError)|
     -> Result<(usize, usize, usize), Error> {
        let (solver, sol, d, world, eased) = state;
        let given = constraints.at(f);
        // Eased constraints (`Constraint::with_ease`) go to the IK as goals
        // eased from the reference pose's points.
        let ik_constraints = if given.iter().any(|c| c.ease() < 1.0) {
            forward_kinematics_subset_into(
                skeleton,
                &poses[f],
                motion.frame_translations(f),
                error_joints,
                world,
            );
            eased.clear();
            eased.extend(given.iter().map(|c| {
                if c.ease() < 1.0 {
                    let (p, r) = match c.kind() {
                        ConstraintKind::Position { point, .. } => {
                            let w = world[point.joint];
                            (
                                w.position_world + w.rotation_world * point.offset_local,
                                w.rotation_world,
                            )
                        }
                        _ => {
                            let w = world[c.joint()];
                            (w.position_world, w.rotation_world)
                        }
                    };
                    c.eased_from(p, r)
                } else {
                    c.clone()
                }
            }));
            &eased[..]
        } else {
            given
        };
        let problem = IkProblem {
            skeleton,
            reference: &poses[f],
            translations: motion.frame_translations(f),
            constraints: ik_constraints,
            limits,
            rigidity,
            length_scale: height,
        };
        // The fit's constraints, limits and rigidity were validated once
        // (`validate`) and every pose it builds is finite (inputs are, and
        // each level's map is fitted only to finite answers), so the
        // solvers skip the per-problem check.
        // The frame's errors before the level, from the solver's forward
        // kinematics of the reference pose where it kept them (the same
        // numbers `frame_error` computes), else from a pass of its own.
        let mut reference_world = None;
        let unknowns = match (solver, map) {
            (FrameSolver::Hybrid(s), Some(map)) => {
                s.solve_validated(&problem, map, sol);
                // Answered in closed form: the solver has the displacement
                // (the same numbers `ominus_into` would compute).
                if !s.closed_form_displacement(row) {
                    sol.pose.ominus_into(&poses[f], d);
                    d.write_flat(row);
                }
                reference_world = s.reference_world();
                s.unknowns()
            }
            (FrameSolver::Hybrid(_), None) => {
                unreachable_backend()?;
                0
            }
            (FrameSolver::Numerical(s), _) => {
                s.solve_validated(&problem, sol);
                sol.pose.ominus_into(&poses[f], d);
                d.write_flat(row);
                s.unknowns()
            }
        };
        *error = match reference_world {
            Some(w) => errors_in_world(given, w),
            None => frame_error(skeleton, motion, poses, constraints, f, error_joints, world),
        };
        Ok((sol.iterations, usize::from(sol.iterations > 0), unknowns))
    };
    let init = || {
        let solver = match ik {
            IkBackend::Numerical(o) => FrameSolver::Numerical(Box::new(NumericalSolver::new(o))),
            IkBackend::Hybrid(o) => {
                let mut s = HybridSolver::new(o);
                // The rows come from `closed_form_displacement` then.
                s.closed_form_without_pose(true);
                FrameSolver::Hybrid(Box::new(s))
            }
        };
        (
            solver,
            IkSolution::new(),
            Displacement::default(),
            Vec::new(),
            Vec::new(),
        )
    };
    if options.parallel {
        frames
            .par_iter()
            .zip(rows.par_chunks_mut(dim))
            .zip(errors.par_iter_mut())
            .map_init(init, solve_one)
            .try_reduce(
                || (0, 0, 0),
                |a, b| Ok((a.0 + b.0, a.1 + b.1, a.2.max(b.2))),
            )
    } else {
        let mut state = init();
        let mut total = (0, 0, 0);
        for item in frames
            .iter()
            .zip(rows.chunks_mut(dim))
            .zip(errors.iter_mut())
        {
            let (i, f, u) = solve_one(&mut state, item)?;
            total = (total.0 + i, total.1 + f, total.2.max(u));
        }
        Ok(total)
    }
}

/// One worker's IK solver, answer, displacement and forward-kinematics
/// scratch.
/// The last is scratch for a frame's eased constraints.
type FrameState = (
    FrameSolver,
    IkSolution,
    Displacement,
    Vec<WorldTransform>,
    Vec<Constraint>,
);

/// One worker's IK solver.
enum FrameSolver {
    Numerical(Box<NumericalSolver>),
    Hybrid(Box<HybridSolver>),
}

/// The hybrid solver always has a map (detected when not given).
fn unreachable_backend() -> Result<(), Error> {
    Err(Error::InvalidArgument(
        "the hybrid IK backend needs a humanoid map".into(),
    ))
}

/// `m ← m ⊕ d` for one pose, `d` a flat row.
fn compose_pose(pose: &mut Pose, row: &[f64]) {
    pose.root_position += DVec3::new(row[0], row[1], row[2]);
    for (q, v) in pose.rotations.iter_mut().zip(row[3..].chunks_exact(3)) {
        turn(q, DVec3::new(v[0], v[1], v[2]));
    }
}

/// `q ← q·exp(v)`, renormalised; `q` untouched for `v = 0`.
fn turn(q: &mut glam::DQuat, v: DVec3) {
    if v != DVec3::ZERO {
        *q = (*q * quatmap::exp(v)).normalize();
    }
}

/// `m(t) ← m(t) ⊕ d(t)` at every frame, `d` given as flat rows.
pub(crate) fn compose(poses: &mut [Pose], field: &[f64], dim: usize, parallel: bool) {
    each_frame(poses, field, dim, parallel, compose_pose);
}

/// `apply(pose, row)` for every frame's pose and its `width`-wide row of
/// `field`, on all cores when `parallel`.
fn each_frame(
    poses: &mut [Pose],
    field: &[f64],
    width: usize,
    parallel: bool,
    apply: impl Fn(&mut Pose, &[f64]) + Sync,
) {
    if parallel {
        poses
            .par_iter_mut()
            .zip(field.par_chunks(width))
            .for_each(|(p, r)| apply(p, r));
    } else {
        for (p, r) in poses.iter_mut().zip(field.chunks(width)) {
            apply(p, r);
        }
    }
}

/// Buffers of [`fit_and_compose`], kept across levels.
#[derive(Debug, Default)]
struct LevelScratch {
    /// The displacement columns some IK answer moves.
    cols: Vec<usize>,
    /// The rows cut down to them.
    compact: Vec<f64>,
    /// The map at every frame.
    field: Vec<f64>,
}

/// One level's displacement map fitted (Eq. 2) to the IK answers `rows`
/// (`dim` wide, at `params`) and composed onto every pose, `m ← m ⊕ d`.
/// Eq. 2 and the map's evaluation are linear and column by column: a
/// column no answer moves (a joint no frame's solve turned) has a zero
/// map, so only the moved columns are fitted, evaluated and composed, bit
/// for bit the numbers of the full width. Returns the full-width map when
/// `want_map` (else it may return `None`).
#[allow(clippy::too_many_arguments)]
fn fit_and_compose(
    knots: Knots,
    dim: usize,
    params: &[f64],
    rows: &[f64],
    poses: &mut [Pose],
    buf: &mut LevelScratch,
    scratch: &mut FitScratch,
    parallel: bool,
    want_map: bool,
) -> Result<Option<UniformSpline>, Error> {
    let len = poses.len();
    let LevelScratch {
        cols,
        compact,
        field,
    } = buf;
    cols.clear();
    cols.resize(dim, 0);
    for r in rows.chunks_exact(dim) {
        for (m, &v) in cols.iter_mut().zip(r) {
            *m |= usize::from(v != 0.0);
        }
    }
    let mut k = 0;
    for c in 0..dim {
        if cols[c] != 0 {
            cols[k] = c;
            k += 1;
        }
    }
    cols.truncate(k);
    if k == 0 {
        // No frame moved (every constraint already met).
        return Ok(Some(UniformSpline::zero(knots, dim)?));
    }
    if 4 * k >= 3 * dim {
        let sp = UniformSpline::fit_with(knots, dim, params, rows, scratch)?;
        field.resize(len * dim, 0.0);
        sp.eval_frames_into(0..len, field);
        compose(poses, field, dim, parallel);
        return Ok(Some(sp));
    }
    compact.clear();
    for r in rows.chunks_exact(dim) {
        compact.extend(cols.iter().map(|&c| r[c]));
    }
    let sc = UniformSpline::fit_with(knots, k, params, compact, scratch)?;
    field.resize(len * k, 0.0);
    sc.eval_frames_into(0..len, &mut field[..len * k]);
    compose_columns(poses, &field[..len * k], cols, parallel);
    if !want_map {
        return Ok(None);
    }
    // The full map, for the cache and the report.
    let mut control = vec![0.0; knots.control_count() * dim];
    for (full, part) in control
        .chunks_exact_mut(dim)
        .zip(sc.control().chunks_exact(k))
    {
        for (&c, &v) in cols.iter().zip(part) {
            full[c] = v;
        }
    }
    Ok(Some(UniformSpline::from_control(knots, dim, control)?))
}

/// [`compose`] for a field of only the columns `cols` (ascending, at
/// least one) of the full rows (the others zero): only the root and the
/// joints with a moved column are composed, as [`compose_pose`] does them.
fn compose_columns(poses: &mut [Pose], field: &[f64], cols: &[usize], parallel: bool) {
    const NONE: usize = usize::MAX;
    let k = cols.len();
    // Per moved joint (0 the root translation, 1 + j joint j): its three
    // components' places in a field row (`NONE` for a zero component).
    // The root is always there: `compose_pose` adds its zeros too (which
    // turn a −0 coordinate into +0).
    let mut groups: Vec<(usize, [usize; 3])> = vec![(0, [NONE; 3])];
    for (i, &c) in cols.iter().enumerate() {
        let g = c / 3;
        if groups.last().is_none_or(|&(h, _)| h != g) {
            groups.push((g, [NONE; 3]));
        }
        if let Some(last) = groups.last_mut() {
            last.1[c % 3] = i;
        }
    }
    each_frame(poses, field, k, parallel, |pose, part| {
        for &(g, at) in &groups {
            let v = DVec3::from_array(at.map(|i| if i == NONE { 0.0 } else { part[i] }));
            if g == 0 {
                pose.root_position += v;
            } else {
                turn(&mut pose.rotations[g - 1], v);
            }
        }
    });
}

/// [`FrameError`] of each of `frames`, in order, except where
/// `reuse(j, frame)` gives a frame's errors (a cached fit's, for an
/// unchanged frame).
#[allow(clippy::too_many_arguments)]
fn errors_reusing(
    skeleton: &Skeleton,
    motion: &Motion,
    poses: &[Pose],
    constraints: &FrameConstraints,
    frames: &[usize],
    joints: &[usize],
    reuse: impl Fn(usize, usize) -> Option<FrameError> + Sync,
    parallel: bool,
) -> Vec<FrameError> {
    let one = |world: &mut Vec<WorldTransform>, (j, &f): (usize, &usize)| {
        reuse(j, f)
            .unwrap_or_else(|| frame_error(skeleton, motion, poses, constraints, f, joints, world))
    };
    if parallel {
        frames
            .par_iter()
            .enumerate()
            .map_init(Vec::new, one)
            .collect()
    } else {
        let mut world = Vec::new();
        frames
            .iter()
            .enumerate()
            .map(|x| one(&mut world, x))
            .collect()
    }
}

/// The joints any constraint of `constraints` reads: the constrained
/// joints and their ancestors, ascending.
fn constrained_joints(skeleton: &Skeleton, constraints: &FrameConstraints) -> Vec<usize> {
    let mut mark = vec![false; skeleton.len()];
    for f in constraints.frames() {
        for c in constraints.at(f) {
            crate::fk::mark_chain(skeleton, c.joint(), &mut mark);
        }
    }
    (0..skeleton.len()).filter(|&j| mark[j]).collect()
}

/// The constraint errors of frame `f`; forward kinematics runs over
/// `joints` only (those of [`constrained_joints`]).
fn frame_error(
    skeleton: &Skeleton,
    motion: &Motion,
    poses: &[Pose],
    constraints: &FrameConstraints,
    f: usize,
    joints: &[usize],
    world: &mut Vec<WorldTransform>,
) -> FrameError {
    forward_kinematics_subset_into(
        skeleton,
        &poses[f],
        motion.frame_translations(f),
        joints,
        world,
    );
    errors_in_world(constraints.at(f), world)
}

/// The errors of `constraints` given the world transforms of their joints
/// and ancestors.
fn errors_in_world(constraints: &[Constraint], world: &[WorldTransform]) -> FrameError {
    let (mut max_l, mut sum_l, mut n_l, mut max_o) = (0.0f64, 0.0, 0, 0.0f64);
    for c in constraints {
        // Eased constraints guide, they are not met (`Constraint::with_ease`).
        if c.ease() < 1.0 {
            continue;
        }
        let v = constraint_violation(
            c,
            |j, off| world[j].position_world + world[j].rotation_world * off,
            |j| world[j].rotation_world,
        );
        if matches!(c.kind(), ConstraintKind::Orientation { .. }) {
            max_o = max_o.max(v);
        } else {
            max_l = max_l.max(v);
            sum_l += v;
            n_l += 1;
        }
    }
    (max_l, sum_l, n_l, max_o)
}

/// The errors of a level, aggregated over its constrained frames.
struct ErrorSummary {
    /// Max length-type violation, % of height.
    max_percent: f64,
    /// Mean length-type violation, % of height.
    mean_percent: f64,
    /// Max orientation violation, degrees.
    max_orientation_degrees: f64,
    /// The (first) frame of `max_percent`.
    max_frame: Option<usize>,
    /// The (first) frame of `max_orientation_degrees`, if it is above 0.
    max_orientation_frame: Option<usize>,
}

impl ErrorSummary {
    /// Writes the summary into a level's report.
    fn fill(&self, r: &mut LevelReport) {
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
fn aggregate_errors(per_frame: &[FrameError], frames: &[usize], height: f64) -> ErrorSummary {
    let (mut max_l, mut sum_l, mut n_l, mut max_o) = (0.0f64, 0.0, 0, 0.0f64);
    let (mut frame_l, mut frame_o) = (None, None);
    for (&(a, b, c, d), &f) in per_frame.iter().zip(frames) {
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

/// Sec. 4.5: shift the root at each constrained frame by the average shift
/// of its position constraints' targets from where the points are, and
/// propagate the shifts to every frame smoothly: one Eq. 2 B-spline at the
/// coarsest spacing. (A fit down to the finest level follows the average's
/// jumps where a foot's contact starts or ends, which makes the later
/// levels' errors rise and the pelvis jerk.) Forward kinematics covers
/// `joints`, those of [`constrained_joints`].
fn shift_root(
    skeleton: &Skeleton,
    motion: &Motion,
    poses: &mut [Pose],
    constraints: &FrameConstraints,
    frames: &[usize],
    joints: &[usize],
    options: &FitOptions,
) -> Result<(), Error> {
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

/// Direct manipulation (Sec. 4.4, Figure 2): a fit that is edited one
/// constraint at a time and refitted, reusing the previous solution.
///
/// The fitted motion is always `fit_motion` of the original motion and the
/// current constraints, bit for bit; what is reused are the IK answers of
/// constrained frames whose reference pose and constraints did not change
/// since the last fit (an edit at frame `t` changes level `k` only within
/// about four knot spacings of `t`, so the frames farther away keep their
/// answers). [`FitOptions::coarsest_spacing`] sets how far in time an edit
/// spreads.
#[derive(Clone, Debug)]
pub struct IncrementalFitter {
    skeleton: Skeleton,
    original: Motion,
    constraints: FrameConstraints,
    limits: Vec<JointLimit>,
    height: f64,
    options: FitOptions,
    cache: FitCache,
    result: Option<(Motion, FitReport)>,
}

impl IncrementalFitter {
    /// A fitter of `original` with no constraints yet.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a height that is not positive or bad
    /// options.
    pub fn new(
        skeleton: Skeleton,
        original: Motion,
        height: f64,
        options: FitOptions,
    ) -> Result<Self, Error> {
        validate(
            &skeleton,
            &original,
            &FrameConstraints::new(),
            &[],
            &options
                .rigidity
                .clone()
                .unwrap_or_else(|| default_rigidity(&skeleton)),
            height,
            &options,
        )?;
        Ok(Self {
            skeleton,
            original,
            constraints: FrameConstraints::new(),
            limits: Vec::new(),
            height,
            options,
            cache: FitCache::default(),
            result: None,
        })
    }

    /// The constraints, to read.
    #[must_use]
    pub fn constraints(&self) -> &FrameConstraints {
        &self.constraints
    }

    /// The constraints, to edit (add, move or remove); call
    /// [`IncrementalFitter::refit`] afterwards.
    pub fn constraints_mut(&mut self) -> &mut FrameConstraints {
        self.result = None;
        &mut self.constraints
    }

    /// Replaces the joint limits (the cache is dropped).
    pub fn set_limits(&mut self, limits: Vec<JointLimit>) {
        self.limits = limits;
        self.cache = FitCache::default();
        self.result = None;
    }

    /// The options.
    #[must_use]
    pub fn options(&self) -> &FitOptions {
        &self.options
    }

    /// Replaces the options (the cache is dropped, as every level changes).
    ///
    /// # Errors
    /// When the new options are invalid; the old ones stay.
    pub fn set_options(&mut self, options: FitOptions) -> Result<(), Error> {
        validate(
            &self.skeleton,
            &self.original,
            &FrameConstraints::new(),
            &[],
            &options
                .rigidity
                .clone()
                .unwrap_or_else(|| default_rigidity(&self.skeleton)),
            self.height,
            &options,
        )?;
        self.options = options;
        self.cache = FitCache::default();
        self.result = None;
        Ok(())
    }

    /// The skeleton.
    #[must_use]
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// The unedited motion.
    #[must_use]
    pub fn original(&self) -> &Motion {
        &self.original
    }

    /// The character height errors are measured against.
    #[must_use]
    pub fn height(&self) -> f64 {
        self.height
    }

    /// Fits the motion to the current constraints, reusing what the last
    /// fit computed, and returns it with its report.
    ///
    /// # Errors
    /// As [`fit_motion`].
    pub fn refit(&mut self) -> Result<(&Motion, &FitReport), Error> {
        let out = fit_motion_cached(
            &self.skeleton,
            &self.original,
            &self.constraints,
            &self.limits,
            self.height,
            &self.options,
            Some(&mut self.cache),
        )?;
        let (m, r) = self.result.insert(out);
        Ok((m, r))
    }

    /// The last fitted motion, if the constraints have not changed since.
    #[must_use]
    pub fn current(&self) -> Option<(&Motion, &FitReport)> {
        self.result.as_ref().map(|(m, r)| (m, r))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

    use super::*;

    /// A level's errors, measured by the next level's IK at its input
    /// poses, are those a pass of forward kinematics after the level gives,
    /// bit for bit: the same as after the last level of a shorter fit, and
    /// as when a tolerance makes the fit measure them after every level.
    #[test]
    fn errors_measured_by_the_next_level_are_those_measured_after_it() {
        let clip = crate::example_walk();
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let p = crate::terrain_walk_problem(&clip, &crate::BenchOptions::default()).unwrap();
        let bits = |l: &LevelReport| {
            [
                l.max_error_percent,
                l.mean_error_percent,
                l.max_orientation_error_degrees,
            ]
            .map(f64::to_bits)
        };
        for ik in [
            FitOptions::default_ik(),
            IkBackend::Numerical(NumericalOptions::default()),
        ] {
            let opts = FitOptions::default().ik(ik).parallel(false);
            let (out, full) = fit_motion(sk, m, &p.constraints, &[], p.height, &opts).unwrap();
            assert!(full.levels.iter().all(|l| l.max_error_percent > 0.0));
            for k in 1..=opts.levels {
                let (_, short) = fit_motion(
                    sk,
                    m,
                    &p.constraints,
                    &[],
                    p.height,
                    &opts.clone().levels(k),
                )
                .unwrap();
                assert_eq!(
                    bits(&short.levels[k - 1]),
                    bits(&full.levels[k - 1]),
                    "level {k}"
                );
                assert_eq!(
                    short.initial_max_error_percent.to_bits(),
                    full.initial_max_error_percent.to_bits()
                );
            }
            let (out_t, tol) = fit_motion(
                sk,
                m,
                &p.constraints,
                &[],
                p.height,
                &opts.clone().tolerance_percent(1e-9),
            )
            .unwrap();
            assert_eq!(out_t, out);
            assert_eq!(tol.levels.len(), full.levels.len());
            for (a, b) in tol.levels.iter().zip(&full.levels) {
                assert_eq!(bits(a), bits(b));
            }
        }
    }

    /// Fitting, evaluating and composing only the moved columns gives the
    /// poses and the map of the full-width fit, bit for bit (including
    /// columns that hold only −0 and a −0 root coordinate), and the full
    /// width when most columns move or none; the map is built only when
    /// asked for.
    #[test]
    fn fitting_only_the_moved_columns_changes_no_bit() {
        let clip = crate::example_walk();
        let m = &clip.motion;
        let len = m.len();
        let dim = 3 * (clip.skeleton.len() + 1);
        let knots = Knots::new(Domain::frames(len), KnotSpacing::new(4.0).unwrap()).unwrap();
        let frames: Vec<usize> = (0..len).step_by(3).collect();
        let params: Vec<f64> = frames.iter().map(|&f| f as f64).collect();
        let few = vec![0usize, 1, 2, 4, 9, 10, 11, dim - 1];
        let most: Vec<usize> = (0..dim).filter(|c| c % 7 != 0).collect();
        for moved in [few, most, Vec::new()] {
            let mut rows = vec![0.0; frames.len() * dim];
            for (i, r) in rows.chunks_exact_mut(dim).enumerate() {
                for (n, &c) in moved.iter().enumerate() {
                    r[c] = 0.02 * ((i * 7 + n * 3) as f64).sin();
                }
                r[7] = -0.0;
            }
            let mut scratch = FitScratch::new();
            let full = UniformSpline::fit_with(knots, dim, &params, &rows, &mut scratch).unwrap();
            let mut field = vec![0.0; len * dim];
            full.eval_frames_into(0..len, &mut field);
            // A −0 root coordinate (+0 after composing its zero).
            let mut input = m.poses().to_vec();
            input[5].root_position.x = -0.0;
            let mut expected = input.clone();
            if !moved.is_empty() {
                // (With nothing moved the poses are left as they are.)
                compose(&mut expected, &field, dim, false);
            }
            for (parallel, want_map) in [(false, true), (true, true), (false, false)] {
                let mut poses = input.clone();
                let mut buf = LevelScratch::default();
                let sp = fit_and_compose(
                    knots,
                    dim,
                    &params,
                    &rows,
                    &mut poses,
                    &mut buf,
                    &mut scratch,
                    parallel,
                    want_map,
                )
                .unwrap();
                assert_eq!(buf.cols.len(), moved.len());
                let bits = |c: &[f64]| c.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    sp.is_some(),
                    want_map || moved.is_empty() || 4 * moved.len() >= 3 * dim
                );
                if let Some(sp) = sp {
                    assert_eq!(
                        bits(sp.control()),
                        bits(full.control()),
                        "{} moved",
                        moved.len()
                    );
                }
                for (f, (a, b)) in poses.iter().zip(&expected).enumerate() {
                    assert_eq!(
                        a.root_position.to_array().map(f64::to_bits),
                        b.root_position.to_array().map(f64::to_bits),
                        "frame {f}"
                    );
                    for (qa, qb) in a.rotations.iter().zip(&b.rotations) {
                        assert_eq!(
                            qa.to_array().map(f64::to_bits),
                            qb.to_array().map(f64::to_bits),
                            "frame {f}"
                        );
                    }
                }
            }
        }
    }
}
