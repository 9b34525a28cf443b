//! `spacetime edit IN.bvh --constraints FILE.json -o OUT.bvh`: a clip
//! adapted to the constraints of a constraint file (format:
//! docs/constraints.md).

use std::path::PathBuf;

use spacetime::apps::edit::{EditSpec, edit_clip};

use super::output::{eprint_levels, read_clip, write_clip};

/// Arguments of `spacetime edit`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip.
    input: PathBuf,
    /// The constraint file (JSON; see docs/constraints.md).
    #[arg(long, value_name = "FILE.json")]
    constraints: PathBuf,
    /// The output BVH.
    #[arg(short, long, value_name = "OUT.bvh")]
    output: PathBuf,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Print the fit report as JSON.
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

pub(crate) fn run(args: Args) -> Result<(), String> {
    super::output::one_stdout(&args.output, args.json)?;
    let clip = read_clip(&args.input)?;
    let text = std::fs::read_to_string(&args.constraints)
        .map_err(|e| format!("{}: {e}", args.constraints.display()))?;
    let mut spec = EditSpec::from_json_str(
        &text,
        &args.constraints.display().to_string(),
        &clip.skeleton,
        clip.motion.len(),
    )
    .map_err(|e| e.to_string())?;
    if args.no_limits {
        spec.limits = None;
    }
    if let Some(map) = args.humanoid.map(&clip.skeleton)? {
        spec.fit = spec.fit.humanoid(map);
    }
    let (out, report) = edit_clip(&clip, &spec).map_err(|e| e.to_string())?;
    write_clip(&args.output, &out, &[args.input.as_path()], args.force)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else {
        eprintln!(
            "{} -> {}: {} constraints on {} frames; initial max error {:.4} % of height {:.3}",
            args.input.display(),
            args.output.display(),
            report.constraints,
            report.constrained_frames,
            report.initial_max_error_percent,
            report.height
        );
        eprint_levels(&report.levels);
    }
    let quality = super::quality::edit_summary(&clip, &out, None);
    super::quality::print_edit_summary(quality.as_deref(), args.json);
    Ok(())
}
