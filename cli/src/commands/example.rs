//! `spacetime example -o walk.bvh`

use std::path::PathBuf;

use super::output::write_clip;

/// Arguments of `spacetime example`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Where to write the BVH.
    #[arg(short, long, value_name = "OUT.bvh")]
    output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    force: bool,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let clip = spacetime::example_walk();
    write_clip(&args.output, &clip, &[], args.force)?;
    println!(
        "wrote {} ({} joints, {} frames at {:.0} fps)",
        args.output.display(),
        clip.skeleton.len(),
        clip.motion.len(),
        clip.motion.fps()
    );
    Ok(())
}
