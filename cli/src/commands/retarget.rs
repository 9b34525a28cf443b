//! `spacetime retarget IN.bvh (--target SKELETON.bvh | --scale legs=1.2,…)
//! [--map MAP.json] [--pin-hands A..B] [--levels N] [--json] -o OUT.bvh
//! [--force]`, or `--batch DIR -o OUTDIR` for every clip of a folder.

use std::path::{Path, PathBuf};

use serde_json::json;
use spacetime::LimbId;
use spacetime::apps::retarget::{
    JointMapping, PartScales, RetargetOptions, RetargetReport, RetargetTarget, retarget,
};

use super::batch::{Done, run_batch};
use super::output::{eprint_levels, read_clip, write_clip};
use spacetime::frames::parse_frame_range;

/// Arguments of `spacetime retarget`.
#[derive(clap::Args)]
// One of --target and --scale, and only one: clap names both when neither
// is given.
#[command(group(clap::ArgGroup::new("character").required(true).args(["target", "scale"])))]
pub(crate) struct Args {
    /// The clip to retarget (omit with --batch).
    #[arg(required_unless_present = "batch", conflicts_with = "batch")]
    input: Option<PathBuf>,
    /// Retarget every .bvh file of this folder; -o is then the output folder.
    #[arg(long, value_name = "DIR")]
    batch: Option<PathBuf>,
    /// A BVH file whose skeleton (hierarchy) is the target character.
    #[arg(long, value_name = "SKELETON.bvh")]
    target: Option<PathBuf>,
    /// Per-part scale factors of the source skeleton: parts all, legs, arms, spine, head.
    #[arg(long, value_name = "legs=1.2,arms=0.9,spine=0.8")]
    scale: Option<String>,
    /// A joint mapping file: {"source joint": "target joint", ...}.
    #[arg(long, value_name = "MAP.json")]
    map: Option<PathBuf>,
    /// Pin the hands to the source's world positions over frames A..B (B exclusive);
    /// `left:A..B` or `right:A..B` pins one hand. Repeatable.
    #[arg(long, value_name = "A..B")]
    pin_hands: Vec<String>,
    /// Levels of the hierarchical fit.
    #[arg(long, default_value_t = 4, value_parser = super::output::parse_levels)]
    levels: usize,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// The output BVH (with --batch: the output folder).
    #[arg(short, long, value_name = "OUT.bvh")]
    output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Fit without the default joint limits (knees and elbows one-sided
    /// hinges; hips, shoulders, spine and neck cones: the clip's own
    /// ranges widened by 15°; `spacetime info` lists them).
    #[arg(long)]
    no_limits: bool,
    #[command(flatten)]
    humanoid: super::humanoid_arg::HumanoidArg,
    /// A humanoid-map override file for the --target skeleton (the
    /// --humanoid format).
    #[arg(long, value_name = "MAP.json", requires = "target")]
    target_humanoid: Option<PathBuf>,
}

/// What every clip of a run shares.
struct Job {
    target: RetargetTarget,
    mapping: Option<JointMapping>,
    pins: Vec<(Option<LimbId>, String)>,
    levels: usize,
    target_path: Option<PathBuf>,
    force: bool,
    limits: bool,
    humanoid: Option<spacetime::HumanoidNames>,
    target_humanoid: Option<spacetime::HumanoidNames>,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    super::output::one_stdout(&args.output, args.json)?;
    let (target, target_path) = match (&args.target, &args.scale) {
        (Some(p), _) => (
            RetargetTarget::Skeleton(read_clip(p)?.skeleton),
            Some(p.clone()),
        ),
        (None, Some(spec)) => (
            RetargetTarget::Scale(PartScales::parse(spec).map_err(super::usage)?),
            None,
        ),
        (None, None) => return Err("give --target SKELETON.bvh or --scale PART=FACTOR,…".into()),
    };
    let mapping = match &args.map {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            Some(JointMapping::from_json_str(&text).map_err(|e| format!("{}: {e}", p.display()))?)
        }
        None => None,
    };
    let pins = args
        .pin_hands
        .iter()
        .map(|s| parse_pin(s))
        .collect::<Result<Vec<_>, _>>()?;
    let job = Job {
        target,
        mapping,
        pins,
        levels: args.levels,
        target_path,
        force: args.force,
        limits: !args.no_limits,
        humanoid: args.humanoid.names()?,
        target_humanoid: args
            .target_humanoid
            .as_deref()
            .map(super::humanoid_arg::read_names)
            .transpose()?,
    };
    match (&args.batch, &args.input) {
        (Some(dir), _) => run_batch(
            dir,
            &args.output,
            "retargeted",
            args.json,
            |input, output| {
                let (r, _) = retarget_one(&job, input, output)?;
                Ok(Done {
                    max_error_percent: r.fit.final_max_error_percent(),
                    json: report_json(input, output, &r),
                })
            },
        ),
        (None, Some(input)) => {
            let (report, quality) = retarget_one(&job, input, &args.output)?;
            if args.json {
                println!("{}", report_json(input, &args.output, &report));
            } else {
                print_report(input, &args.output, &report);
            }
            super::quality::print_edit_summary(quality.as_deref(), args.json);
            Ok(())
        }
        (None, None) => Err(super::usage("give IN.bvh or --batch DIR")),
    }
}

/// `A..B`, `left:A..B` or `right:A..B`.
fn parse_pin(spec: &str) -> Result<(Option<LimbId>, String), String> {
    match spec.split_once(':') {
        Some(("left", r)) => Ok((Some(LimbId::LeftArm), r.to_string())),
        Some(("right", r)) => Ok((Some(LimbId::RightArm), r.to_string())),
        Some((side, _)) => Err(super::usage(format!(
            "--pin-hands '{spec}': '{side}' is not left or right"
        ))),
        None => Ok((None, spec.to_string())),
    }
}

/// Retargets one clip; returns the report and the quality line.
fn retarget_one(
    job: &Job,
    input: &Path,
    output: &Path,
) -> Result<(RetargetReport, Option<String>), String> {
    let clip = read_clip(input)?;
    let defaults = RetargetOptions::default();
    let fit = defaults.fit.clone().levels(job.levels);
    let mut options = defaults.fit(fit);
    if !job.limits {
        options = options.limits(None);
    }
    if let Some(m) = &job.mapping {
        options = options.mapping(m.clone());
    }
    if let Some(n) = &job.humanoid {
        options = options.humanoid(n.clone());
    }
    if let Some(n) = &job.target_humanoid {
        options = options.target_humanoid(n.clone());
    }
    for (arm, spec) in &job.pins {
        let range =
            parse_frame_range(spec, clip.motion.len()).map_err(|e| format!("--pin-hands: {e}"))?;
        match arm {
            Some(a) => options = options.pin_hand(*a, range),
            None => {
                options = options
                    .pin_hand(LimbId::LeftArm, range.clone())
                    .pin_hand(LimbId::RightArm, range);
            }
        }
    }
    let (out, report) =
        retarget(&clip, &job.target, &options).map_err(|e| format!("{}: {e}", input.display()))?;
    let mut inputs: Vec<&Path> = vec![input];
    if let Some(t) = &job.target_path {
        inputs.push(t);
    }
    write_clip(output, &out, &inputs, job.force)?;
    Ok((report, super::quality::edit_summary(&clip, &out, None)))
}

fn report_json(input: &Path, output: &Path, r: &RetargetReport) -> serde_json::Value {
    let mut v = r.to_json();
    if let Some(o) = v.as_object_mut() {
        o.insert("input".into(), json!(input.display().to_string()));
        o.insert("output".into(), json!(output.display().to_string()));
    }
    v
}

fn print_report(input: &Path, output: &Path, r: &RetargetReport) {
    eprintln!("{} -> {}", input.display(), output.display());
    eprintln!(
        "matched {} joints, {} target joints unmatched{}",
        r.matched.len(),
        r.unmatched_target.len(),
        if r.unmatched_target.is_empty() {
            String::new()
        } else {
            format!(" (identity rotations): {}", r.unmatched_target.join(", "))
        }
    );
    eprintln!(
        "leg ratio {:.4}, height {:.3} -> {:.3}, {} contacts, {} pinned frames",
        r.leg_ratio, r.source_height, r.target_height, r.contacts, r.pinned_frames
    );
    eprintln!(
        "initial max error {:.3} % of height",
        r.fit.initial_max_error_percent
    );
    eprint_levels(&r.fit.levels);
}
