//! `spacetime convert IN.bvh OUT.bvh [--fps N] [--frames A..B]`

use std::path::PathBuf;

use spacetime::Clip;

use super::output::{read_clip, write_clip};
use crate::frames::parse_frame_range;

/// Arguments of `spacetime convert`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The input clip.
    input: PathBuf,
    /// The output clip (never the input; an existing file only with --force).
    output: PathBuf,
    /// Resample to this many frames per second.
    #[arg(long)]
    fps: Option<f64>,
    /// Keep frames A..B (B exclusive, negatives from the end); applied before --fps.
    #[arg(long, value_name = "A..B")]
    frames: Option<String>,
    /// Replace the output file if it exists.
    #[arg(long)]
    force: bool,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let clip = read_clip(&args.input)?;
    let mut motion = clip.motion;
    if let Some(spec) = &args.frames {
        let range = parse_frame_range(spec, motion.len()).map_err(|e| format!("--frames: {e}"))?;
        motion = motion.slice(range).map_err(|e| e.to_string())?;
    }
    if let Some(fps) = args.fps {
        motion = motion.resample(fps).map_err(|e| format!("--fps: {e}"))?;
    }
    let out = Clip {
        skeleton: clip.skeleton,
        motion,
    };
    write_clip(&args.output, &out, &[&args.input], args.force)?;
    eprintln!(
        "wrote {} ({} frames at {:.4} fps)",
        args.output.display(),
        out.motion.len(),
        out.motion.fps()
    );
    Ok(())
}
