//! `spacetime example -o walk.bvh [--frames N] [--joints N] [--fps F]`

use std::path::PathBuf;

use spacetime::{Clip, ExampleWalkOptions};

use super::output::write_clip;

/// The figure's own joint count (without extra joints).
const BASE_JOINTS: usize = 21;

/// Arguments of `spacetime example`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Where to write the BVH.
    #[arg(short, long, value_name = "OUT.bvh")]
    output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    force: bool,
    /// Walk on for exactly this many frames (default: 8 steps, 265 frames at 60 fps).
    #[arg(long, value_name = "N")]
    frames: Option<usize>,
    /// Frames per second.
    #[arg(long, default_value_t = 60.0)]
    fps: f64,
    /// Grow the figure to this many joints with fingers, a tail and hair strands
    /// (for tests and benchmarks on big rigs; at least 21, the plain figure).
    #[arg(long, value_name = "N", default_value_t = BASE_JOINTS)]
    joints: usize,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let clip = build(&args)?;
    write_clip(&args.output, &clip, &[], args.force)?;
    eprintln!(
        "wrote {} ({} joints, {} frames at {:.0} fps)",
        args.output.display(),
        clip.skeleton.len(),
        clip.motion.len(),
        clip.motion.fps()
    );
    Ok(())
}

fn build(args: &Args) -> Result<Clip, String> {
    if args.joints < BASE_JOINTS {
        return Err(super::usage(format!(
            "--joints {}: the figure has {BASE_JOINTS} joints; give at least that",
            args.joints
        )));
    }
    let max_joints = BASE_JOINTS + ExampleWalkOptions::MAX_EXTRA_JOINTS;
    if args.joints > max_joints {
        return Err(super::usage(format!(
            "--joints {}: at most {max_joints}",
            args.joints
        )));
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(super::usage(format!(
            "--fps {} is not a positive number",
            args.fps
        )));
    }
    let mut options = ExampleWalkOptions::default()
        .fps(args.fps)
        .extra_joints(args.joints - BASE_JOINTS);
    if let Some(n) = args.frames {
        if n == 0 {
            return Err(super::usage("--frames must be at least 1"));
        }
        // A walk of `steps` steps has round(steps · step_time · fps) + 1
        // frames: take enough steps, then cut to exactly `n`.
        let per_step = options.step_time * args.fps;
        let steps = ((n.saturating_sub(1) as f64 / per_step).ceil() as usize).max(1);
        if steps > ExampleWalkOptions::MAX_STEPS {
            return Err(super::usage(format!(
                "--frames {n}: at most {} frames at {} fps",
                (ExampleWalkOptions::MAX_STEPS as f64 * per_step).round() + 1.0,
                args.fps
            )));
        }
        options = options.steps(steps);
    }
    let clip = spacetime::example_walk_with(&options).map_err(|e| e.to_string())?;
    match args.frames {
        Some(n) if n < clip.motion.len() => Ok(Clip {
            motion: clip.motion.slice(0..n).map_err(|e| e.to_string())?,
            skeleton: clip.skeleton,
        }),
        Some(n) if n > clip.motion.len() => Err(format!(
            "--frames {n}: at most {} frames at {} fps",
            clip.motion.len(),
            args.fps
        )),
        _ => Ok(clip),
    }
}
