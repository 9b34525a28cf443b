//! `spacetime transition A.bvh B.bvh -o OUT.bvh`: clip A faded into clip
//! B, time-warped and aligned, with the foot contacts enforced.

use std::path::PathBuf;

use serde_json::json;
use spacetime::apps::transition::{TransitionOptions, transition};

use super::output::{print_fit, read_clip, write_clip};

/// Arguments of `spacetime transition`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip to start with.
    a: PathBuf,
    /// The clip to end with (same skeleton as A).
    b: PathBuf,
    /// A's frame where the window starts (default: around A's last usable left-foot contact start).
    #[arg(long, value_name = "FRAME_OF_A")]
    at: Option<usize>,
    /// The window length, frames (default: one second).
    #[arg(long, value_name = "FRAMES")]
    window: Option<usize>,
    /// B's frame to line up with the window start (default: B's first usable left-foot contact).
    #[arg(long, value_name = "FRAME_OF_B")]
    b_start: Option<usize>,
    /// Fitting levels (coarsest 16 frames per knot, halving).
    #[arg(long, default_value_t = 4, value_parser = super::output::parse_levels)]
    levels: usize,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// The output clip.
    #[arg(short, long, value_name = "OUT.bvh")]
    output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    force: bool,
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
    let mut options = TransitionOptions::default();
    options.at = args.at;
    options.window = args.window;
    options.b_start = args.b_start;
    options.fit = options.fit.levels(args.levels);
    if args.no_limits {
        options.limits = None;
    }
    if spacetime::would_replace(&args.output) && !args.force {
        return Err(format!(
            "{}: the file exists (pass --force to replace it)",
            args.output.display()
        ));
    }
    let a = read_clip(&args.a)?;
    let b = read_clip(&args.b)?;
    if let Some(map) = args.humanoid.map(&a.skeleton)? {
        options.fit = options.fit.humanoid(map);
    }
    let (out, report, info) = transition(&a, &b, &options)
        .map_err(|e| format!("{} -> {}: {e}", args.a.display(), args.b.display()))?;
    write_clip(&args.output, &out, &[&args.a, &args.b], args.force)?;
    if args.json {
        let v = json!({
            "output": args.output.display().to_string(),
            "transition": info,
            "fit": report,
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        );
    } else {
        eprintln!(
            "{} -> {} -> {}: {} frames",
            args.a.display(),
            args.b.display(),
            args.output.display(),
            info.frames
        );
        eprintln!(
            "  window A frames {}..{} ↔ B frames {}..{}; left-foot contact start A {} ↔ B {}{}",
            info.window_start,
            info.window_start + info.window_frames,
            info.b_window_start,
            info.b_window_start + info.window_frames,
            info.a_key,
            info.b_key,
            if info.phase_aligned {
                ""
            } else {
                " (no contact start to align: window centre used)"
            }
        );
        eprintln!(
            "  B turned {:.2}° about the vertical and moved by ({:.3}, {:.3}){}; {} heel contacts held",
            info.heading_degrees,
            info.translation_xz[0],
            info.translation_xz[1],
            if info.resampled_b {
                ", resampled to A's frame rate"
            } else {
                ""
            },
            info.contacts.len()
        );
        print_fit(&report);
    }
    super::quality::print_edit_summary(Some(super::quality::TRANSITION_NOTE), args.json);
    Ok(())
}
