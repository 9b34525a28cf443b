//! The fit's options, their defaults and their checks.

use crate::ik::{HybridOptions, JointLimit, NumericalOptions, Rigidity};
use crate::{Error, HumanoidMap, Motion, Skeleton};

use super::FrameConstraints;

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

/// Options of [`fit_motion`](super::fit_motion); the defaults are the paper's Table 1 setup.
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
    /// marked as contacts ([`Constraint::as_contact`](crate::ik::Constraint::as_contact)) before level 1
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
    /// [`FitReport::level_maps`](super::FitReport::level_maps) (off).
    pub keep_levels: bool,
    /// How many IK answers per knot interval a level needs (4). A level of
    /// `s` frames per knot solves IK at every `⌊s/n⌋`-th constrained frame
    /// and at the first and last frame of every run of constrained frames
    /// (every isolated constraint included), so the coarse levels, whose
    /// spline cannot follow a frame's answer anyway, solve a few per knot
    /// instead of all `s`; levels of fewer than `2n` frames per knot
    /// solve every frame, and each level's errors are measured at every
    /// constrained frame. 0 solves every frame at every level (the paper's
    /// procedure): on the terrain walk of `cmu_max_131_01` that is 123 M
    /// instructions against 82 M, at the same level-4 error (0.3350 %
    /// against 0.3348 % of the height; docs/table1.md).
    pub samples_per_knot: f64,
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
            samples_per_knot: 4.0,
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

    /// Sets the IK answers per knot interval (0: every frame).
    #[must_use]
    pub fn samples_per_knot(mut self, n: f64) -> Self {
        self.samples_per_knot = n;
        self
    }

    /// The constrained frames (indices into `frames`, ascending) a level
    /// of `spacing` frames per knot solves IK at
    /// ([`FitOptions::samples_per_knot`]); `None` when it is every one.
    #[must_use]
    pub(crate) fn level_samples(&self, frames: &[usize], spacing: f64) -> Option<Vec<usize>> {
        if self.samples_per_knot <= 0.0 {
            return None;
        }
        let step = (spacing / self.samples_per_knot).floor();
        if step < 2.0 {
            return None;
        }
        let step = step as usize;
        let n = frames.len();
        Some(
            (0..n)
                .filter(|&j| {
                    let f = frames[j];
                    f % step == 0
                        || j == 0
                        || j + 1 == n
                        || frames[j - 1] + 1 != f
                        || frames[j + 1] != f + 1
                })
                .collect(),
        )
    }

    /// Sets the humanoid map the hybrid solver uses, and the
    /// applications (feet, limbs, head) built on this fit.
    #[must_use]
    pub fn humanoid(mut self, map: HumanoidMap) -> Self {
        self.humanoid = Some(map);
        self
    }

    /// The humanoid map set with [`FitOptions::humanoid`], else the one
    /// detected on `skeleton` ([`HumanoidMap::detect`]). The map must
    /// belong to `skeleton`; the applications use it for the clip they
    /// edit.
    #[must_use]
    pub fn humanoid_map(&self, skeleton: &crate::Skeleton) -> HumanoidMap {
        self.humanoid
            .clone()
            .unwrap_or_else(|| HumanoidMap::detect(skeleton))
    }
    /// Sets the rigidity.
    #[must_use]
    pub fn rigidity(mut self, r: Rigidity) -> Self {
        self.rigidity = Some(r);
        self
    }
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

/// The fitter's default rigidity: [`Rigidity::for_skeleton`] with the
/// root translation at [`FIT_ROOT_RIGIDITY`].
pub(super) fn default_rigidity(skeleton: &Skeleton) -> Rigidity {
    let mut r = Rigidity::for_skeleton(skeleton);
    // Index 0 (the root translation) always exists and 40 is positive.
    let _ = r.set(0, FIT_ROOT_RIGIDITY);
    r
}

/// Checks a fit's inputs once for the whole fit (what `IkProblem::validate`
/// would check per frame).
///
/// # Errors
/// An argument error ([`Error::is_argument`]) naming what is wrong.
pub(super) fn validate(
    skeleton: &Skeleton,
    motion: &Motion,
    constraints: &FrameConstraints,
    limits: &[JointLimit],
    rigidity: &Rigidity,
    height: f64,
    options: &FitOptions,
) -> Result<(), Error> {
    if !(height.is_finite() && height > 0.0) {
        return Err(Error::out_of_range(
            "character height",
            height,
            "a positive number",
        ));
    }
    if !(options.coarsest_spacing.is_finite() && options.coarsest_spacing > 0.0) {
        return Err(Error::out_of_range(
            "coarsest knot spacing (frames)",
            options.coarsest_spacing,
            "a positive number",
        ));
    }
    if options.levels == 0 || options.levels > 30 {
        return Err(Error::out_of_range(
            "levels",
            options.levels as f64,
            "a count from 1 to 30",
        ));
    }
    if !(options.samples_per_knot.is_finite() && options.samples_per_knot >= 0.0) {
        return Err(Error::out_of_range(
            "IK answers per knot interval",
            options.samples_per_knot,
            "a non-negative number (0: every frame)",
        ));
    }
    if !(options.tolerance_percent.is_finite() && options.tolerance_percent >= 0.0) {
        return Err(Error::out_of_range(
            "tolerance (% of the height)",
            options.tolerance_percent,
            "a non-negative number",
        ));
    }
    // What `IkProblem::validate` checks per frame, once for the whole fit:
    // the solvers skip it (a motion's poses are finite and all of one
    // length, its translations one count per frame).
    if motion.pose(0).len() != skeleton.len()
        || motion.frame_translations(0).len() != skeleton.translated_joints().len()
    {
        return Err(Error::Incompatible {
            what: format!(
                "the motion's poses have {} rotations and {} translations, the skeleton has {} joints ({} translated)",
                motion.pose(0).len(),
                motion.frame_translations(0).len(),
                skeleton.len(),
                skeleton.translated_joints().len()
            ),
        });
    }
    if rigidity.weights().len() != skeleton.len() + 1 {
        return Err(Error::Incompatible {
            what: format!(
                "rigidity has {} weights, the skeleton needs {}",
                rigidity.weights().len(),
                skeleton.len() + 1
            ),
        });
    }
    if let Some((i, l)) = limits
        .iter()
        .enumerate()
        .find(|(_, l)| l.joint() >= skeleton.len())
    {
        return Err(Error::joint(
            l.joint().to_string(),
            format!(
                "joint limit {i} names joint {} but the skeleton has {} joints",
                l.joint(),
                skeleton.len()
            ),
        ));
    }
    for (f, cs) in constraints.iter() {
        if f >= motion.len() {
            return Err(Error::FrameOutOfRange {
                what: "a constraint".into(),
                frame: f,
                frames: motion.len(),
            });
        }
        for c in cs {
            if c.joint() >= skeleton.len() {
                return Err(Error::joint(
                    c.joint().to_string(),
                    format!(
                        "a constraint at frame {f} names joint {} but the skeleton has {} joints",
                        c.joint(),
                        skeleton.len()
                    ),
                ));
            }
        }
    }
    Ok(())
}
