//! The Table 1 benchmark (paper Sec. 6): scenarios timed level by level,
//! with the baselines the paper argues against.

use std::time::Instant;

use serde::Serialize;

use std::sync::Arc;

use crate::apps::terrain::{contacts_on_surface, root_extent_xz};
use crate::fit::{FitOptions, FrameConstraints, LevelReport, fit_motion};
use crate::fit_global::{GlobalFitOptions, fit_motion_global};
use crate::ik::{HumanoidLimitOptions, limits_for};
use crate::{
    Clip, ContactOptions, Error, HumanoidMap, Terrain, TerrainOptions, character_height,
    detect_contacts_with_height,
};

/// Options of the benchmark.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Timed runs per scenario; the median time of each level is reported
    /// (5).
    pub runs: usize,
    /// Terrain amplitude as a fraction of the character height (0.1).
    pub terrain_amplitude: f64,
    /// The terrain seed (1).
    pub seed: u64,
    /// The fitter options (the defaults: the paper's 16 frames per knot
    /// and 4 levels, [`FitOptions::default_ik`]), run single-threaded
    /// unless `parallel` is set.
    pub fit: FitOptions,
    /// Also run the single large optimisation baseline (on).
    pub baseline: bool,
    /// Time limit of the baseline, seconds (120).
    pub baseline_seconds: f64,
    /// Runs of the baseline (3), each right after one more (warm) run of
    /// the hierarchical fit, so that the ratio compares medians taken over
    /// the same stretch of time on a machine whose speed drifts. A run that
    /// stops at its limits without reaching the error is the last.
    pub baseline_runs: usize,
    /// The joint limits of every scenario's fit: the humanoid limits
    /// measured on the clip, as the editing commands apply them (the
    /// paper's IK has joint limits in every solve; default options);
    /// `None`: no limits. Measured before the timed fits.
    pub limits: Option<HumanoidLimitOptions>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            runs: 5,
            terrain_amplitude: 0.1,
            seed: 1,
            fit: FitOptions::default().parallel(false),
            baseline: true,
            baseline_seconds: 120.0,
            baseline_runs: 3,
            limits: Some(HumanoidLimitOptions::default()),
        }
    }
}

/// One baseline's result.
#[derive(Clone, Debug, Serialize)]
pub struct BaselineReport {
    /// What it is.
    pub name: String,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Its max error at the end, % of height.
    pub max_error_percent: f64,
    /// Unknowns it optimised.
    pub unknowns: usize,
    /// Iterations it ran.
    pub iterations: usize,
    /// Whether it reached the hierarchical fit's final max error.
    pub reached_target: bool,
    /// Runs of it; [`seconds`](Self::seconds) is their median.
    pub runs: usize,
    /// The median time of the hierarchical fit over the runs interleaved
    /// with the baseline's, seconds.
    pub hierarchical_seconds: f64,
    /// `seconds / hierarchical_seconds`: how many times longer the
    /// baseline takes.
    pub ratio: f64,
}

/// One column group of the table.
#[derive(Clone, Debug, Serialize)]
pub struct ScenarioReport {
    /// Scenario name.
    pub name: String,
    /// The clip it ran on.
    pub clip: String,
    /// Frames of the clip.
    pub frames: usize,
    /// Constraints (one per constrained quantity and frame).
    pub constraints: usize,
    /// Constrained frames.
    pub constrained_frames: usize,
    /// IK parameters of the full figure, `3·(joints + 1)`.
    pub parameters: usize,
    /// IK unknowns after the reduction of the solver in use: the most at
    /// any frame (the hybrid's torso and swivels, or the numerical
    /// solver's active joints), as [`crate::LevelReport::max_unknowns`].
    pub reduced_parameters: usize,
    /// Median preprocessing time (validation, initial guess), seconds.
    pub preprocessing_seconds: f64,
    /// Median total fit time, seconds.
    pub total_seconds: f64,
    /// Per level, with median times.
    pub levels: Vec<LevelReport>,
    /// The baselines.
    pub baselines: Vec<BaselineReport>,
}

/// The whole table.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// One entry per scenario.
    pub scenarios: Vec<ScenarioReport>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { 0.0 } else { v[v.len() / 2] }
}

/// Walking on rough terrain: the clip's detected foot contacts moved onto
/// a seeded bicubic B-spline terrain (control points every 80 % of the
/// height), feet constrained in position and orientation through every
/// contact.
///
/// # Errors
/// When the clip has no legs for contacts, or the fit fails.
pub fn terrain_walk(
    clip: &Clip,
    clip_name: &str,
    options: &BenchOptions,
) -> Result<ScenarioReport, Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let TerrainWalkProblem {
        constraints,
        height: h,
    } = terrain_walk_problem(clip, options)?;
    let limits = limits_for(sk, m, &HumanoidMap::detect(sk), options.limits.as_ref())?;
    let parameters = 3 * (sk.len() + 1);
    let mut scenario = timed_scenario(
        "walk on rough terrain",
        clip_name,
        m.len(),
        parameters,
        options.runs,
        || {
            let t = Instant::now();
            let (_, report) = fit_motion(sk, m, &constraints, &limits, h, &options.fit)?;
            Ok((t.elapsed().as_secs_f64(), report))
        },
    )?;
    if options.baseline {
        let final_error = scenario.levels.last().map_or(0.0, |l| l.max_error_percent);
        let finest = options.fit.coarsest_spacing
            / f64::from(1u32 << (options.fit.levels.max(1) - 1).min(20));
        let runs = options.baseline_runs.max(1);
        let (mut hier, mut base, mut last) = (Vec::new(), Vec::new(), None);
        for _ in 0..runs {
            // One untimed run first: the baseline's large arrays leave the
            // caches and the allocator cold, and the table's times are warm.
            std::hint::black_box(fit_motion(sk, m, &constraints, &limits, h, &options.fit)?);
            let t = Instant::now();
            std::hint::black_box(fit_motion(sk, m, &constraints, &limits, h, &options.fit)?);
            hier.push(t.elapsed().as_secs_f64());
            let stop = GlobalFitOptions {
                spacing: finest,
                target_max_error_percent: final_error,
                max_iterations: usize::MAX,
                max_seconds: options.baseline_seconds,
            };
            let (_, g) = fit_motion_global(sk, m, &constraints, h, &stop)?;
            base.push(g.seconds);
            let stop = !g.reached_target;
            last = Some(g);
            if stop {
                // It ran into its limits: another run would only repeat that.
                break;
            }
        }
        if let Some(g) = last {
            let base_runs = base.len();
            let (seconds, hierarchical_seconds) = (median(base), median(hier));
            scenario.baselines.push(BaselineReport {
                name: format!("single-level spacetime optimisation ({finest} frames/knot, CG, all constraints as penalties)"),
                seconds,
                max_error_percent: g.max_error_percent,
                unknowns: g.unknowns,
                iterations: g.iterations,
                reached_target: g.reached_target,
                runs: base_runs,
                hierarchical_seconds,
                ratio: seconds / hierarchical_seconds.max(1e-12),
            });
        }
    }
    Ok(scenario)
}

/// The terrain walk's constraints (see [`terrain_walk`]) and the
/// character height, for timing the fit directly (the criterion bench).
#[derive(Clone, Debug)]
pub struct TerrainWalkProblem {
    /// Feet in position and orientation through every contact, on the
    /// terrain.
    pub constraints: FrameConstraints,
    /// The character height the errors are measured in.
    pub height: f64,
}

/// The constraints of [`terrain_walk`]: the clip's detected foot contacts
/// moved onto a seeded terrain (`options.terrain_amplitude`,
/// `options.seed`).
///
/// # Errors
/// When the clip has no legs for contacts or the terrain cannot be made.
pub fn terrain_walk_problem(
    clip: &Clip,
    options: &BenchOptions,
) -> Result<TerrainWalkProblem, Error> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let contacts = detect_contacts_with_height(sk, m, &map, h, &ContactOptions::default())?;
    // The terrain spans the walk.
    let (lo, hi) = root_extent_xz(m);
    let ground = contacts.ground_toe.min(contacts.ground_heel);
    let terrain = Terrain::random(
        lo.x - h,
        hi.x + h,
        lo.y - h,
        hi.y + h,
        &TerrainOptions::for_height(h, options.terrain_amplitude, ground, options.seed),
    )?;
    let (constraints, _) = contacts_on_surface(sk, m, &contacts, Arc::new(terrain), ground)?;
    Ok(TerrainWalkProblem {
        constraints,
        height: h,
    })
}

/// Runs `fit` `runs` times and builds the scenario's column group from the
/// per-level medians. `fit` returns the total time and the fit report.
fn timed_scenario(
    name: &str,
    clip_name: &str,
    frames: usize,
    parameters: usize,
    runs: usize,
    mut fit: impl FnMut() -> Result<(f64, crate::FitReport), Error>,
) -> Result<ScenarioReport, Error> {
    let mut times: Vec<Vec<f64>> = Vec::new();
    let (mut pre, mut total) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..runs.max(1) {
        let (t, report) = fit()?;
        total.push(t);
        pre.push(t - report.levels.iter().map(|l| l.seconds).sum::<f64>());
        for (k, l) in report.levels.iter().enumerate() {
            if times.len() <= k {
                times.push(Vec::new());
            }
            times[k].push(l.seconds);
        }
        last = Some(report);
    }
    let Some(report) = last else {
        return Err(Error::Internal(
            "a scenario ran no time (runs are at least 1)",
        ));
    };
    Ok(ScenarioReport {
        name: name.into(),
        clip: clip_name.into(),
        frames,
        constraints: report.constraints,
        constrained_frames: report.constrained_frames,
        parameters,
        reduced_parameters: report
            .levels
            .iter()
            .map(|l| l.max_unknowns)
            .max()
            .unwrap_or(0),
        preprocessing_seconds: median(pre),
        total_seconds: median(total),
        levels: report
            .levels
            .iter()
            .enumerate()
            .map(|(k, l)| LevelReport {
                seconds: median(times[k].clone()),
                ..l.clone()
            })
            .collect(),
        baselines: Vec::new(),
    })
}

/// Retargeting with the hands held (Sec. 6, the rope-climbing example):
/// legs ×1.1, both hands pinned to the source's world positions for half a
/// second in the middle of the clip (a grasp), feet planted with the
/// stride scaled.
/// "Preprocessing" is everything before the fit (matching, rest-pose
/// correction, contacts).
///
/// # Errors
/// When the clip lacks the chains or the fit fails.
pub fn retarget_with_hands(
    clip: &Clip,
    clip_name: &str,
    options: &BenchOptions,
) -> Result<ScenarioReport, Error> {
    use crate::apps::retarget::{PartScales, RetargetOptions, RetargetTarget, retarget};
    let n = clip.motion.len();
    let half_second = ((0.5 / clip.motion.frame_time()).round() as usize).clamp(1, n);
    let start = (n.saturating_sub(half_second)) / 2;
    let hands = start..(start + half_second).min(n);
    let target = RetargetTarget::Scale(PartScales::parse("legs=1.1")?);
    let ro = RetargetOptions {
        fit: options.fit.clone(),
        limits: options.limits,
        ..RetargetOptions::default()
    }
    .pin_hand(crate::LimbId::LeftArm, hands.clone())
    .pin_hand(crate::LimbId::RightArm, hands);
    timed_scenario(
        "retarget with hands held",
        clip_name,
        n,
        3 * (clip.skeleton.len() + 1),
        options.runs,
        || {
            let t = Instant::now();
            let (_, r) = retarget(clip, &target, &ro)?;
            Ok((t.elapsed().as_secs_f64(), r.fit))
        },
    )
}

/// Character morphing (Sec. 6, Figure 5(d)): the legs grow to ×1.5 and
/// shrink to ×0.8 over the clip while the stride follows.
///
/// # Errors
/// When the clip lacks legs or the fit fails.
pub fn morphing(
    clip: &Clip,
    clip_name: &str,
    options: &BenchOptions,
) -> Result<ScenarioReport, Error> {
    use crate::apps::morph::{MorphOptions, morph, parse_scale_keys};
    let n = clip.motion.len();
    let keys = format!(
        "legs=0:1.0,{}:1.5,{}:0.8",
        n / 2,
        n.saturating_sub(1).max(n / 2 + 1)
    );
    let mo = MorphOptions {
        curves: vec![parse_scale_keys(&keys)?],
        fit: options.fit.clone(),
        limits: options.limits,
        ..MorphOptions::default()
    };
    timed_scenario(
        "morphing",
        clip_name,
        n,
        3 * (clip.skeleton.len() + 1),
        options.runs,
        || {
            let t = Instant::now();
            let (_, r) = morph(clip, &mo)?;
            Ok((t.elapsed().as_secs_f64(), r))
        },
    )
}

/// A transition (Sec. 6, Figure 5(e)): the clip into itself half a clip
/// later, aligned, time-warped and blended over one second, then the feet
/// enforced.
///
/// # Errors
/// When the clip is too short or the fit fails.
pub fn transition_scenario(
    clip: &Clip,
    clip_name: &str,
    options: &BenchOptions,
) -> Result<ScenarioReport, Error> {
    use crate::apps::transition::{TransitionOptions, transition};
    let to = TransitionOptions {
        fit: options.fit.clone(),
        limits: options.limits,
        ..TransitionOptions::default()
    };
    let mut frames = 0;
    let s = timed_scenario(
        "transition",
        clip_name,
        0,
        3 * (clip.skeleton.len() + 1),
        options.runs,
        || {
            let t = Instant::now();
            let (out, r, _) = transition(clip, clip, &to)?;
            frames = out.motion.len();
            Ok((t.elapsed().as_secs_f64(), r))
        },
    )?;
    Ok(ScenarioReport { frames, ..s })
}
