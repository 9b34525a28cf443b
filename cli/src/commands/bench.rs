//! `spacetime bench [--clip WALK.bvh] [--json]`: the Table 1 benchmark.

use std::path::PathBuf;

use spacetime::ik::{Backend, HumanoidLimitOptions, HybridOptions, NumericalOptions};
use spacetime::{
    BenchOptions, BenchReport, ExampleWalkOptions, FitOptions, IkBackend, InitialGuess,
    example_walk_with, morphing, retarget_with_hands, terrain_walk, transition_scenario,
};

use super::output::{print_levels, read_clip};

/// Arguments of `spacetime bench`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// A walk to run on (default: the built-in example walk, 14 steps).
    #[arg(long, value_name = "WALK.bvh")]
    clip: Option<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Timed runs per scenario (the median is reported).
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Terrain amplitude, fraction of the character height.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    amplitude: f64,
    /// Terrain seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Skip the single large optimisation baseline (slow).
    #[arg(long)]
    no_baseline: bool,
    /// Time limit of the baseline, seconds.
    #[arg(long, default_value_t = 120.0)]
    baseline_seconds: f64,
    /// Runs of the baseline, each right after one more run of the fit; the
    /// ratio compares the two medians.
    #[arg(long, default_value_t = 3)]
    baseline_runs: usize,
    /// Run the per-frame IK on all cores (the table's times are single-threaded by default).
    #[arg(long)]
    parallel: bool,
    /// Only the terrain-walk scenario (skip retarget, morphing, transition).
    #[arg(long)]
    only_terrain: bool,
    /// Fit without the default joint limits, which every scenario applies
    /// as the editing commands do (knees and elbows one-sided hinges;
    /// hips, shoulders, spine and neck cones: the clip's own ranges
    /// widened by 15°).
    #[arg(long)]
    no_limits: bool,
    /// The IK solver at the constrained frames.
    #[arg(long, value_enum, default_value_t = IkChoice::HybridLm)]
    ik: IkChoice,
    /// The initial root shift (Sec. 4.5): the paper's average of the contact shifts, the lowest one vertically, or none.
    #[arg(long, value_enum, default_value_t = GuessChoice::Average)]
    guess: GuessChoice,
    /// Instead of Table 1: the editor's latency over HTTP (a pin dragged on
    /// a clip cut to --frames frames).
    #[arg(long)]
    editor: bool,
    /// With --editor: the clip's length in frames.
    #[arg(long, default_value_t = 500)]
    frames: usize,
    /// With --editor: the number of pin moves.
    #[arg(long, default_value_t = 60)]
    moves: usize,
    /// The human-to-robot retarget on this URDF against per-frame IK, per
    /// clip (--clip, or every .bvh of --clips DIR).
    #[arg(long, value_name = "ROBOT.urdf")]
    robot: Option<PathBuf>,
    /// With --robot: every .bvh of this folder whose name says walk or run.
    #[arg(long, value_name = "DIR")]
    clips: Option<PathBuf>,
}

/// `--guess`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum GuessChoice {
    /// Average of the contact shifts.
    Average,
    /// Average horizontally, lowest vertically.
    Lowest,
    /// No initial shift.
    Off,
}

/// `--ik`: which solver the fitter calls.
#[derive(Clone, Copy, clap::ValueEnum)]
pub(crate) enum IkChoice {
    /// Numerical, Levenberg–Marquardt.
    Lm,
    /// Numerical, conjugate gradients (the paper's).
    Cg,
    /// Hybrid: closed-form limbs, numerical torso (until the constraints
    /// are met).
    Hybrid,
    /// Hybrid closed form where the torso need not move, else numerical LM
    /// until the constraints are met (the default: the fastest).
    HybridLm,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    if args.editor {
        return super::bench_editor::run(args.clip.as_deref(), args.frames, args.moves, args.json);
    }
    if let Some(urdf) = &args.robot {
        let mut clips: Vec<PathBuf> = args.clip.iter().cloned().collect();
        if let Some(dir) = &args.clips {
            let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
                .map_err(|e| format!("{}: {e}", dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    let n = p
                        .file_name()
                        .map(|n| n.to_string_lossy().to_lowercase())
                        .unwrap_or_default();
                    n.ends_with(".bvh") && (n.contains("walk") || n.contains("run"))
                })
                .collect();
            found.sort();
            clips.extend(found);
        }
        if clips.is_empty() {
            return Err("bench --robot needs --clip X.bvh or --clips DIR".into());
        }
        return super::bench_robot::run(urdf, &clips, args.runs, args.json);
    }
    let (clip, name) = match &args.clip {
        Some(p) => (read_clip(p)?, p.display().to_string()),
        None => (
            example_walk_with(&ExampleWalkOptions::default().steps(14))
                .map_err(|e| e.to_string())?,
            "built-in example walk (14 steps)".to_string(),
        ),
    };
    if !(args.amplitude.is_finite() && args.amplitude >= 0.0) {
        return Err(super::usage(format!(
            "--amplitude {} must be a non-negative number",
            args.amplitude
        )));
    }
    let mut options = BenchOptions {
        runs: args.runs.max(1),
        terrain_amplitude: args.amplitude,
        seed: args.seed,
        baseline: !args.no_baseline,
        baseline_seconds: args.baseline_seconds,
        baseline_runs: args.baseline_runs,
        limits: (!args.no_limits).then(HumanoidLimitOptions::default),
        ..BenchOptions::default()
    };
    let ik = match args.ik {
        IkChoice::Lm => {
            IkBackend::Numerical(NumericalOptions::default().backend(Backend::LevenbergMarquardt))
        }
        IkChoice::Cg => {
            IkBackend::Numerical(NumericalOptions::default().backend(Backend::ConjugateGradient))
        }
        IkChoice::Hybrid => IkBackend::Hybrid(HybridOptions::default().stop_when_reached(true)),
        IkChoice::HybridLm => FitOptions::default_ik(),
    };
    options.fit = options.fit.parallel(args.parallel).ik(ik);
    options.fit = match args.guess {
        GuessChoice::Average => options.fit.initial_guess_mode(InitialGuess::Average),
        GuessChoice::Lowest => options.fit.initial_guess_mode(InitialGuess::LowestContact),
        GuessChoice::Off => options.fit.initial_guess(false),
    };
    let mut scenarios =
        vec![terrain_walk(&clip, &name, &options).map_err(|e| format!("terrain walk: {e}"))?];
    if !args.only_terrain {
        // The other scenarios' own default fits (their exact finish, for
        // example) are replaced by the bench's, so the table compares like
        // with like.
        scenarios.push(
            retarget_with_hands(&clip, &name, &options).map_err(|e| format!("retarget: {e}"))?,
        );
        scenarios.push(morphing(&clip, &name, &options).map_err(|e| format!("morphing: {e}"))?);
        scenarios.push(
            transition_scenario(&clip, &name, &options).map_err(|e| format!("transition: {e}"))?,
        );
    }
    let report = BenchReport { scenarios };
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else {
        print_table(&report);
    }
    Ok(())
}

fn print_table(report: &BenchReport) {
    for s in &report.scenarios {
        println!("{} — {}", s.name, s.clip);
        println!(
            "  # of parameters (reduced)   {} ({})",
            s.parameters, s.reduced_parameters
        );
        println!("  # of frames                 {}", s.frames);
        println!(
            "  # of constraints            {} on {} frames",
            s.constraints, s.constrained_frames
        );
        println!(
            "  preprocessing               {:.3} ms",
            1e3 * s.preprocessing_seconds
        );
        print_levels(&s.levels);
        println!(
            "  total (median of runs)      {:.3} ms",
            1e3 * s.total_seconds
        );
        for b in &s.baselines {
            println!(
                "  baseline: {}: {:.3} s, {} unknowns, {} iterations, max error {:.4} % ({}), {:.2}x the time of the hierarchical fit ({:.3} ms; {})",
                b.name,
                b.seconds,
                b.unknowns,
                b.iterations,
                b.max_error_percent,
                if b.reached_target {
                    "reached the hierarchical fit's error"
                } else {
                    "did NOT reach the hierarchical fit's error"
                },
                b.ratio,
                1e3 * b.hierarchical_seconds,
                if b.runs == 1 {
                    "one run each".to_owned()
                } else {
                    format!("medians of {} runs, each after one of the fit", b.runs)
                }
            );
        }
    }
}
