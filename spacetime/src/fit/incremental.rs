//! What a fit remembers from level to level and from one fit to the next:
//! the [`LevelMemory`] strategy each level of the loop hands its work to.
//! A plain fit ([`Fresh`]) remembers nothing: every constrained frame is
//! solved and every frame composed. [`IncrementalFitter`] keeps a
//! [`FitCache`] ([`Cached`]): an edit then recomputes only what it
//! changes, with the same numbers, bit for bit.

use bspline_ml::{Knots, UniformSpline};
use glam::DVec3;
use quatmap::Pose;
use rayon::prelude::*;

use crate::ik::JointLimit;
use crate::{Error, Motion, Skeleton};

use super::frames::Answers;
use super::level::{LevelScratch, Samples, fit_and_compose};
use super::options::{default_rigidity, validate};
use super::report::FrameErrors;
use super::{FitOptions, FitReport, FrameConstraints, fit_motion_with};

/// How a fit's levels use what an earlier fit computed. The level loop
/// ([`super::fit_motion`]) calls, per level: [`recall`](Self::recall)
/// before the IK, [`errors_above`](Self::errors_above) with the errors
/// the IK measured, [`fit_and_compose`](Self::fit_and_compose) for Eq. 2
/// and `⊕`, [`errors_after`](Self::errors_after) while measuring the
/// level's errors, and [`store`](Self::store) at its end.
pub(super) trait LevelMemory: Sync {
    /// A new fit begins.
    fn begin_fit(&mut self) {}

    /// The hinge axes the input motion shows (`measure` computes them).
    fn hinge_axes(&mut self, measure: impl FnOnce() -> [Option<DVec3>; 4]) -> [Option<DVec3>; 4] {
        measure()
    }

    /// Starts a level at knot spacing `spacing` over the constrained
    /// `frames` whose reference poses are `poses`: puts the frames that
    /// need IK into `answers.todo` (indices into `frames`) and fills the
    /// others' rows and errors with remembered ones. Returns how many were
    /// reused.
    fn recall(
        &mut self,
        level: usize,
        spacing: f64,
        frames: &[usize],
        poses: &[Pose],
        answers: &mut Answers,
    ) -> usize;

    /// The errors of the level above after it, as this level's IK measured
    /// them at its reference poses.
    fn errors_above(&mut self, _level: usize, _errors: &[FrameErrors]) {}

    /// Eq. 2 and `⊕`: the level's map fitted to the answers and composed
    /// onto `poses`; returns the map when it is to be kept.
    fn fit_and_compose(
        &mut self,
        knots: Knots,
        samples: Samples<'_>,
        answers: &Answers,
        poses: &mut Vec<Pose>,
        scratch: &mut LevelScratch,
    ) -> Result<Option<UniformSpline>, Error>;

    /// The remembered errors after the level of constrained frame `j`
    /// (frame `f`), where neither its pose nor its constraints changed.
    fn errors_after(&self, _j: usize, _f: usize) -> Option<FrameErrors> {
        None
    }

    /// Ends a level: keeps what it computed. `map` is the level's map,
    /// `maps` the report's [`FitReport::level_maps`].
    fn store(
        &mut self,
        level: LevelDone<'_>,
        map: Option<UniformSpline>,
        maps: &mut Vec<UniformSpline>,
    );
}

/// What a level computed, for [`LevelMemory::store`].
pub(super) struct LevelDone<'a> {
    pub(super) level: usize,
    pub(super) spacing: f64,
    pub(super) frames: &'a [usize],
    /// The constrained frames its errors are of: every one (`frames` is
    /// a subset of them on a level that subsamples its IK).
    pub(super) error_frames: &'a [usize],
    pub(super) answers: &'a mut Answers,
    /// Every frame's pose after the level.
    pub(super) poses: &'a Vec<Pose>,
    /// Per constrained frame, its errors after the level (empty when the
    /// next level's IK measures them).
    pub(super) errors: Vec<FrameErrors>,
}

/// A fit that remembers nothing: every constrained frame is solved at
/// every level, every frame composed.
pub(super) struct Fresh {
    /// Keep each level's map for the report ([`FitOptions::keep_levels`]).
    pub(super) keep_levels: bool,
    /// Parallel composition ([`FitOptions::parallel`]).
    pub(super) parallel: bool,
}

impl LevelMemory for Fresh {
    fn recall(
        &mut self,
        _: usize,
        _: f64,
        frames: &[usize],
        _: &[Pose],
        answers: &mut Answers,
    ) -> usize {
        answers.begin(frames.len());
        answers.todo.extend(0..frames.len());
        0
    }

    fn fit_and_compose(
        &mut self,
        knots: Knots,
        samples: Samples<'_>,
        _: &Answers,
        poses: &mut Vec<Pose>,
        scratch: &mut LevelScratch,
    ) -> Result<Option<UniformSpline>, Error> {
        fit_and_compose(
            knots,
            samples,
            poses,
            scratch,
            self.parallel,
            self.keep_levels,
        )
    }

    fn store(
        &mut self,
        _: LevelDone<'_>,
        map: Option<UniformSpline>,
        maps: &mut Vec<UniformSpline>,
    ) {
        if self.keep_levels {
            maps.extend(map);
        }
    }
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
    /// Per constrained frame the level solved, its errors before it; per
    /// constrained frame (every one), its errors after it and the
    /// constraint stamps they are of.
    input_errors: Vec<FrameErrors>,
    errors: Vec<FrameErrors>,
    error_stamps: Vec<u64>,
    /// Which fit stored this level ([`FitCache::fits`] then).
    fit: u64,
}

/// What a fit computed, kept by [`IncrementalFitter`] for the next.
#[derive(Clone, Debug, Default)]
pub(super) struct FitCache {
    /// The number of fits that stored into this cache.
    fits: u64,
    /// Each level's.
    levels: Vec<LevelCache>,
    /// The hinge axes the input shows ([`crate::ik::hinge_axes_from_motion`]).
    hinge_axes: Option<[Option<DVec3>; 4]>,
}

/// A fit through a [`FitCache`]: the memory of [`IncrementalFitter`].
pub(super) struct Cached<'a> {
    cache: &'a mut FitCache,
    constraints: &'a FrameConstraints,
    /// [`FitOptions::keep_levels`] and [`FitOptions::parallel`].
    keep_levels: bool,
    parallel: bool,
    /// This fit's number.
    fit: u64,
    /// The level being fitted as the cache had it (taken out, put back
    /// updated by `store`).
    prev: Option<LevelCache>,
    /// The cached level's map, when this level runs incrementally (the
    /// same constrained frames and knots, so the cached control points and
    /// poses line up with this fit's).
    spline: Option<UniformSpline>,
    /// Whether this level runs incrementally.
    incremental: bool,
    /// Per frame, whether its pose before this level differs from the
    /// cached one.
    dirty: Vec<bool>,
    /// Per frame, whether this level recomputed its pose.
    moved: Vec<bool>,
    /// Per control point, whether Eq. 2 was recomputed for it.
    changed_controls: Vec<bool>,
    /// Every frame's pose before the level (to the cache).
    input: Vec<Pose>,
    /// A spare pose buffer.
    recycled: Vec<Pose>,
    /// The fit that stored the level above in the cache, when that level
    /// ran incrementally in this fit (see `dirty`).
    above_fit: Option<u64>,
    /// The same for this level, for the next.
    this_fit: Option<u64>,
}

impl<'a> Cached<'a> {
    pub(super) fn new(
        cache: &'a mut FitCache,
        constraints: &'a FrameConstraints,
        options: &FitOptions,
    ) -> Self {
        Cached {
            cache,
            constraints,
            keep_levels: options.keep_levels,
            parallel: options.parallel,
            fit: 0,
            prev: None,
            spline: None,
            incremental: false,
            dirty: Vec::new(),
            moved: Vec::new(),
            changed_controls: Vec::new(),
            input: Vec::new(),
            recycled: Vec::new(),
            above_fit: None,
            this_fit: None,
        }
    }

    /// Marks the frames whose pose before this level differs from the
    /// cached one. When the cached level and the one before it were stored
    /// by the same fit, and that level ran incrementally now, a frame it
    /// did not move still has that fit's pose: only moved frames can
    /// differ.
    fn mark_dirty(&mut self, poses: &[Pose]) {
        let len = poses.len();
        self.dirty.clear();
        match self.prev.as_ref().filter(|_| self.incremental) {
            Some(c) if self.above_fit == Some(c.fit) && self.moved.len() == len => {
                self.dirty.extend(
                    poses
                        .iter()
                        .zip(&c.input)
                        .zip(&self.moved)
                        .map(|((p, q), &m)| m && p != q),
                )
            }
            Some(c) => self
                .dirty
                .extend(poses.iter().zip(&c.input).map(|(p, q)| p != q)),
            None => self.dirty.resize(len, true),
        }
    }

    /// Eq. 2 recomputed for the control points whose proximity set holds a
    /// re-solved frame, and the map evaluated and composed only where such
    /// a control point, or the pose before the level, changed; everything
    /// else is the cached fit's, which is what the full computation gives.
    fn refit_incrementally(
        &mut self,
        knots: Knots,
        samples: Samples<'_>,
        answers: &Answers,
        poses: &mut Vec<Pose>,
        scratch: &mut LevelScratch,
        parallel: bool,
    ) -> Result<Option<UniformSpline>, Error> {
        let (Some(mut sp), Some(c)) = (self.spline.take(), self.prev.as_mut()) else {
            return Err(Error::Internal("a cached level without its spline"));
        };
        let m = knots.control_count();
        let changed = &mut self.changed_controls;
        changed.clear();
        changed.resize(m, false);
        for &j in &answers.todo {
            let (i, _) = knots.locate(samples.params[j]);
            for flag in &mut changed[i..(i + 4).min(m)] {
                *flag = true;
            }
        }
        let mut k = 0;
        while k < m {
            if changed[k] {
                let start = k;
                while k < m && changed[k] {
                    k += 1;
                }
                sp.refit_controls_with(samples.params, samples.rows, start..k, &mut scratch.fit)?;
            } else {
                k += 1;
            }
        }
        // The cached output becomes this level's output buffer (moved, not
        // copied): `out[f]` holds the cached output; a frame whose input or
        // nearby control points changed gets `input ⊕ d(f)`.
        let mut out = std::mem::take(&mut c.output);
        let (dim, dirty, changed) = (samples.dim, &self.dirty, &*changed);
        let one = |row: &mut Vec<f64>, (f, (o, p)): (usize, (&mut Pose, &Pose))| {
            let (i, _) = knots.locate(f as f64);
            let touched = changed[i..(i + 4).min(m)].iter().any(|&b| b);
            if dirty[f] || touched {
                row.resize(dim, 0.0);
                sp.eval_frames_into(f..f + 1, row);
                o.clone_from(p);
                o.oplus_assign_flat(row);
                true
            } else {
                false
            }
        };
        self.moved.clear();
        if parallel {
            out.par_iter_mut()
                .zip(poses.par_iter())
                .enumerate()
                .map_init(Vec::new, one)
                .collect_into_vec(&mut self.moved);
        } else {
            let mut row = Vec::new();
            self.moved.extend(
                out.iter_mut()
                    .zip(poses.iter())
                    .enumerate()
                    .map(|x| one(&mut row, x)),
            );
        }
        // The input goes to the cache, the output on to the next level.
        self.recycled = std::mem::replace(&mut self.input, std::mem::replace(poses, out));
        Ok(Some(sp))
    }
}

impl LevelMemory for Cached<'_> {
    fn begin_fit(&mut self) {
        self.cache.fits += 1;
        self.fit = self.cache.fits;
    }

    fn hinge_axes(&mut self, measure: impl FnOnce() -> [Option<DVec3>; 4]) -> [Option<DVec3>; 4] {
        // The input, skeleton and options are a cache's for its life.
        *self.cache.hinge_axes.get_or_insert_with(measure)
    }

    fn recall(
        &mut self,
        level: usize,
        spacing: f64,
        frames: &[usize],
        poses: &[Pose],
        answers: &mut Answers,
    ) -> usize {
        let len = poses.len();
        self.prev = self.cache.levels.get_mut(level).map(std::mem::take);
        self.spline = None;
        if let Some(c) = self.prev.as_mut()
            && c.spacing == spacing
            && c.frames == frames
            && c.input.len() == len
        {
            // Moved out (and back in by `store`), not copied.
            self.spline = c.spline.take();
        }
        self.incremental = self.spline.is_some();
        self.mark_dirty(poses);
        self.this_fit = self
            .prev
            .as_ref()
            .filter(|_| self.incremental)
            .map(|c| c.fit);
        // Frames whose reference pose and constraints are those of the
        // cached fit reuse its IK answer (bit for bit the same result).
        answers.begin(frames.len());
        let dim = answers.dim();
        let mut reused = 0;
        let constraints = self.constraints;
        match self.prev.as_mut() {
            Some(c) if self.incremental && c.input_errors.len() == frames.len() => {
                // The same frames in the same order: the cached answers are
                // taken whole (swapped, not copied) and the re-solved ones
                // overwritten by the IK.
                std::mem::swap(&mut answers.rows, &mut c.rows);
                for (j, &f) in frames.iter().enumerate() {
                    if !self.dirty[f] && c.stamps[j] == constraints.stamp(f) {
                        answers.input_errors[j] = c.input_errors[j];
                        reused += 1;
                    } else {
                        answers.todo.push(j);
                    }
                }
            }
            Some(c)
                if !self.incremental
                    && c.input.len() == len
                    && c.input_errors.len() == c.frames.len() =>
            {
                for (j, &f) in frames.iter().enumerate() {
                    let hit =
                        c.frames.binary_search(&f).ok().filter(|&i| {
                            c.stamps[i] == constraints.stamp(f) && c.input[f] == poses[f]
                        });
                    match hit {
                        Some(i) => {
                            answers.rows[j * dim..(j + 1) * dim]
                                .copy_from_slice(&c.rows[i * dim..(i + 1) * dim]);
                            answers.input_errors[j] = c.input_errors[i];
                            reused += 1;
                        }
                        None => answers.todo.push(j),
                    }
                }
            }
            _ => answers.todo.extend(0..frames.len()),
        }
        reused
    }

    fn errors_above(&mut self, level: usize, errors: &[FrameErrors]) {
        if let Some(c) = level
            .checked_sub(1)
            .and_then(|l| self.cache.levels.get_mut(l))
        {
            c.errors.clear();
            c.errors.extend_from_slice(errors);
        }
    }

    fn fit_and_compose(
        &mut self,
        knots: Knots,
        samples: Samples<'_>,
        answers: &Answers,
        poses: &mut Vec<Pose>,
        scratch: &mut LevelScratch,
    ) -> Result<Option<UniformSpline>, Error> {
        let parallel = self.parallel;
        if self.incremental {
            return self.refit_incrementally(knots, samples, answers, poses, scratch, parallel);
        }
        self.input.clone_from(poses);
        let map = fit_and_compose(knots, samples, poses, scratch, parallel, true)?;
        self.moved.clear();
        self.moved.resize(poses.len(), true);
        Ok(map)
    }

    fn errors_after(&self, j: usize, f: usize) -> Option<FrameErrors> {
        self.prev
            .as_ref()
            .filter(|c| {
                self.incremental
                    && !self.moved[f]
                    && c.error_stamps.get(j) == Some(&self.constraints.stamp(f))
            })
            .and_then(|c| c.errors.get(j).copied())
    }

    fn store(
        &mut self,
        done: LevelDone<'_>,
        map: Option<UniformSpline>,
        maps: &mut Vec<UniformSpline>,
    ) {
        let LevelDone {
            level,
            spacing,
            frames,
            error_frames,
            answers,
            poses,
            mut errors,
        } = done;
        let levels = &mut self.cache.levels;
        if levels.len() <= level {
            levels.resize_with(level + 1, LevelCache::default);
        }
        let mut lc = self.prev.take().unwrap_or_default();
        lc.frames.clear();
        lc.frames.extend_from_slice(frames);
        lc.stamps.clear();
        lc.stamps
            .extend(frames.iter().map(|&f| self.constraints.stamp(f)));
        lc.error_stamps.clear();
        lc.error_stamps
            .extend(error_frames.iter().map(|&f| self.constraints.stamp(f)));
        if lc.rows.len() == answers.rows.len() {
            // The next level overwrites every row it uses.
            std::mem::swap(&mut lc.rows, &mut answers.rows);
        } else {
            lc.rows.clone_from(&answers.rows);
        }
        lc.fit = self.fit;
        lc.spacing = spacing;
        std::mem::swap(&mut lc.input, &mut self.input);
        if lc.output.is_empty() {
            // Taken as this level's output buffer: reuse the spare one.
            std::mem::swap(&mut lc.output, &mut self.recycled);
        }
        lc.output.clone_from(poses);
        std::mem::swap(&mut lc.errors, &mut errors);
        std::mem::swap(&mut lc.input_errors, &mut answers.input_errors);
        if self.keep_levels {
            maps.extend(map.clone());
        }
        lc.spline = map;
        levels[level] = lc;
        self.above_fit = self.this_fit;
    }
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
    /// An argument error ([`Error::is_argument`]) for a height that is not positive or bad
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
    /// As [`fit_motion`](super::fit_motion).
    pub fn refit(&mut self) -> Result<(&Motion, &FitReport), Error> {
        let out = fit_motion_with(
            &self.skeleton,
            &self.original,
            &self.constraints,
            &self.limits,
            self.height,
            &self.options,
            &mut Cached::new(&mut self.cache, &self.constraints, &self.options),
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
