//! `spacetime terrain IN.bvh -o OUT.bvh`: walk a clip over rough terrain
//! and under doorways (paper Sec. 6).

use std::path::{Path, PathBuf};

use serde_json::json;
use spacetime::apps::terrain::{
    Doorway, GridOptions, TerrainEditInfo, TerrainEditOptions, TerrainSource, terrain_edit,
};
use spacetime::{FitReport, Terrain};

use super::batch::{Done, run_batch};
use super::output::{eprint_levels, read_clip, write_clip};

/// Arguments of `spacetime terrain`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip (a walk); omit with --batch.
    #[arg(required_unless_present = "batch")]
    input: Option<PathBuf>,
    /// The output BVH (with --batch: the output folder).
    #[arg(short, long, value_name = "OUT.bvh")]
    output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Every .bvh of this folder, in parallel, into the folder given by -o.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["input", "scene"])]
    batch: Option<PathBuf>,
    /// Random terrain seed: any integer (a negative one is taken as its
    /// 64-bit two's complement, so every integer names its own terrain).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = parse_seed)]
    seed: u64,
    /// Random terrain amplitude: control heights within ± this fraction of the character height.
    #[arg(long, default_value_t = 0.15, allow_negative_numbers = true)]
    amplitude: f64,
    /// Random terrain control-point spacing, world units (default: 80 % of the character height).
    #[arg(long, allow_negative_numbers = true)]
    spacing: Option<f64>,
    /// A grid of heights instead of the random terrain: CSV (one row per line, rows along +Z) or a binary PGM (P5, 8/16-bit).
    #[arg(long, value_name = "FILE", requires = "cell")]
    grid: Option<PathBuf>,
    /// The grid's cell size, world units.
    #[arg(long, value_name = "SIZE")]
    cell: Option<f64>,
    /// Grid height scale: height = offset + scale·value (a PGM value is sample/maxval), above the clip's floor.
    #[arg(long, default_value_t = 1.0)]
    height_scale: f64,
    /// Grid height offset, world units.
    #[arg(long, default_value_t = 0.0)]
    height_offset: f64,
    /// World position X,Z of the grid's first sample (default: the grid centred under the walk).
    #[arg(long, value_name = "X,Z", value_parser = parse_pair, allow_hyphen_values = true)]
    origin: Option<(f64, f64)>,
    /// A doorway the head and chest must pass below: x0,z0,x1,z1,height in world units (repeatable).
    #[arg(long, value_name = "X0,Z0,X1,Z1,HEIGHT", allow_hyphen_values = true)]
    doorway: Vec<Doorway>,
    /// Largest tilt of a planted foot following the slope, degrees.
    #[arg(long, default_value_t = 20.0)]
    max_tilt: f64,
    /// Fitting levels at most (the fit stops at the first level whose max error is at most 0.25 % of the height; finer than the paper's 4 follow each frame's IK answer and bring back one-frame pops).
    #[arg(long, default_value_t = 4, value_parser = super::output::parse_levels)]
    levels: usize,
    /// Frames per knot at the coarsest level.
    #[arg(long, default_value_t = 16.0)]
    coarsest_spacing: f64,
    /// Also write the terrain and doorways used as JSON (for a renderer).
    #[arg(long, value_name = "OUT.json")]
    scene: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Fit without the default joint limits (knees and elbows one-sided
    /// hinges; hips, shoulders, spine and neck cones: the clip's own
    /// ranges widened by 15°; `spacetime info` lists them).
    #[arg(long)]
    no_limits: bool,
    #[command(flatten)]
    humanoid: super::humanoid_arg::HumanoidArg,
}

fn parse_seed(s: &str) -> Result<u64, String> {
    s.parse::<u64>()
        .or_else(|_| s.parse::<i64>().map(|v| v as u64))
        .map_err(|_| format!("'{s}' is not an integer seed"))
}

fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    match v[..] {
        [a, b] => match (a.parse::<f64>(), b.parse::<f64>()) {
            (Ok(x), Ok(z)) if x.is_finite() && z.is_finite() => Ok((x, z)),
            _ => Err(format!("'{s}' is not two finite numbers X,Z")),
        },
        _ => Err(format!("'{s}' is not X,Z")),
    }
}

fn options(args: &Args) -> Result<TerrainEditOptions, String> {
    let terrain = match &args.grid {
        Some(path) => {
            let cell = args.cell.unwrap_or(0.0);
            let mut g = GridOptions::new(cell)
                .scale(args.height_scale)
                .offset(args.height_offset);
            if let Some((x, z)) = args.origin {
                g = g.origin(x, z);
            }
            let terrain = Terrain::read_grid_file(path, &g).map_err(|e| e.to_string())?;
            TerrainSource::Given {
                terrain,
                centre: args.origin.is_none(),
            }
        }
        None => {
            if !(args.amplitude.is_finite() && args.amplitude >= 0.0) {
                return Err(super::usage(format!(
                    "--amplitude {} must be a non-negative number",
                    args.amplitude
                )));
            }
            if let Some(s) = args.spacing
                && !(s.is_finite() && s > 0.0)
            {
                return Err(super::usage(format!(
                    "--spacing {s} must be a positive length"
                )));
            }
            if args.amplitude > 0.5 {
                super::warn(format!(
                    "--amplitude {}: control heights up to ±{:.0} % of the character's height; a terrain that steep is more climbing than walking",
                    args.amplitude,
                    100.0 * args.amplitude
                ))?;
            }
            TerrainSource::Random {
                amplitude: args.amplitude,
                spacing: args.spacing,
                seed: args.seed,
            }
        }
    };
    let mut o = TerrainEditOptions {
        terrain,
        doorways: args.doorway.clone(),
        max_tilt_degrees: args.max_tilt,
        ..TerrainEditOptions::default()
    };
    if args.no_limits {
        o.limits = None;
    }
    o.fit = o
        .fit
        .levels(args.levels)
        .coarsest_spacing(args.coarsest_spacing);
    Ok(o)
}

/// Warns (before anything is written) where the planted feet's heights
/// span more than half the character's height.
fn check_steepness(input: &Path, info: &TerrainEditInfo) -> Result<(), String> {
    if let Some(span) = info.steepness_percent() {
        super::warn(format!(
            "{}: the planted feet's heights span {span:.0} % of the character's height; a terrain that steep is more climbing than walking (lower --amplitude)",
            input.display(),
        ))?;
    }
    Ok(())
}

/// The options with `--humanoid`'s map of `clip`'s skeleton.
fn with_humanoid(
    opts: &TerrainEditOptions,
    arg: &super::humanoid_arg::HumanoidArg,
    clip: &spacetime::Clip,
) -> Result<TerrainEditOptions, String> {
    let mut o = opts.clone();
    if let Some(map) = arg.map(&clip.skeleton)? {
        o.fit = o.fit.humanoid(map);
    }
    Ok(o)
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    super::output::one_stdout(&args.output, args.json)?;
    let opts = options(&args)?;
    if let Some(dir) = &args.batch {
        let force = args.force;
        return run_batch(
            dir,
            &args.output,
            "walked over the terrain",
            args.json,
            |input, output| {
                let clip = read_clip(input)?;
                let opts = with_humanoid(&opts, &args.humanoid, &clip)?;
                let (out, report, info) = terrain_edit(&clip, &opts).map_err(|e| e.to_string())?;
                check_steepness(input, &info)?;
                write_clip(output, &out, &[input], force)?;
                let json = serde_json::from_str(&report_json(input, output, &report, &info))
                    .map_err(|e| e.to_string())?;
                Ok(Done {
                    max_error_percent: report.final_max_error_percent(),
                    json,
                })
            },
        );
    }
    let Some(input) = &args.input else {
        return Err(super::usage("give an input clip or --batch DIR"));
    };
    if let Some(scene) = &args.scene
        && scene.exists()
        && !args.force
    {
        return Err(format!(
            "{} exists (pass --force to replace it)",
            scene.display()
        ));
    }
    if !args.force && spacetime::would_replace(&args.output) {
        return Err(format!(
            "{} exists (pass --force to replace it)",
            args.output.display()
        ));
    }
    let clip = read_clip(input)?;
    let opts = with_humanoid(&opts, &args.humanoid, &clip)?;
    let (out, report, info) =
        terrain_edit(&clip, &opts).map_err(|e| format!("{}: {e}", input.display()))?;
    check_steepness(input, &info)?;
    write_clip(&args.output, &out, &[input.as_path()], args.force)?;
    if let Some(scene) = &args.scene {
        let text = info.scene.to_json_string() + "\n";
        spacetime::write_file_atomic(scene, text.as_bytes(), args.force)
            .map_err(|e| e.to_string())?;
    }
    if args.json {
        println!("{}", report_json(input, &args.output, &report, &info));
    } else {
        print_report(input, &args.output, &report, &info);
    }
    let quality = super::quality::edit_summary(&clip, &out, Some(&info.scene.terrain));
    super::quality::print_edit_summary(quality.as_deref(), args.json);
    Ok(())
}

fn report_json(input: &Path, output: &Path, r: &FitReport, info: &TerrainEditInfo) -> String {
    let mut v = json!({
        "input": input.display().to_string(),
        "output": output.display().to_string(),
    });
    if let (Some(o), serde_json::Value::Object(edit)) = (v.as_object_mut(), info.to_json()) {
        o.extend(edit);
        o.insert("fit".into(), json!(r));
    }
    v.to_string()
}

fn print_report(input: &Path, output: &Path, r: &FitReport, info: &TerrainEditInfo) {
    let lifts: Vec<f64> = info.contacts.iter().map(|c| c.lift).collect();
    let (lo, hi) = lifts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &l| {
            (a.min(l), b.max(l))
        });
    let tilt = info
        .contacts
        .iter()
        .map(|c| c.tilt_degrees)
        .fold(0.0, f64::max);
    eprintln!("{} -> {}", input.display(), output.display());
    if info.contacts.is_empty() {
        eprintln!("  no foot contacts: nothing stands on the terrain");
    } else {
        eprintln!(
            "  {} foot contacts lifted {:.3} .. {:.3} ({:.1} .. {:.1} % of height {:.3}), max tilt {:.1}°",
            info.contacts.len(),
            lo,
            hi,
            100.0 * lo / info.height,
            100.0 * hi / info.height,
            info.height,
            tilt
        );
    }
    eprintln!(
        "  {} constraints on {} frames ({} frames under doorways); initial max error {:.4} %",
        r.constraints, r.constrained_frames, info.doorway_frames, r.initial_max_error_percent
    );
    eprint_levels(&r.levels);
}
