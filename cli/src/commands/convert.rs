//! `spacetime convert IN.bvh OUT.bvh [--fps N] [--frames A..B]`

use std::path::PathBuf;

use super::output::{read_clip, write_clip};
use spacetime::frames::parse_frame_range;

/// Arguments of `spacetime convert`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The input clip.
    input: PathBuf,
    /// The output clip (never the input; an existing file only with --force).
    output: PathBuf,
    /// Resample to this many frames per second (frame time 1e-12 to 1e12 s; at most 50 million values: frames × the larger of the channel and joint counts).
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
    let mut out = read_clip(&args.input)?;
    if let Some(spec) = &args.frames {
        let range =
            parse_frame_range(spec, out.motion.len()).map_err(|e| format!("--frames: {e}"))?;
        out.motion = out.motion.slice(range).map_err(|e| e.to_string())?;
    }
    if let Some(fps) = args.fps {
        // Refused before anything is allocated or written when the clip
        // would be too large for a BVH file.
        out = out.resample(fps).map_err(|e| format!("--fps: {e}"))?;
    }
    write_clip(&args.output, &out, &[&args.input], args.force)?;
    eprintln!(
        "wrote {} ({} frames at {:.4} fps)",
        args.output.display(),
        out.motion.len(),
        out.motion.fps()
    );
    Ok(())
}
