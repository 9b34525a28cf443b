//! `spacetime export IN.bvh OUT.glb|OUT.gltf [--unit cm|m|in|auto |
//! --metres-per-unit X] [--mesh]`: the clip as glTF 2.0 for game engines and web
//! viewers (node hierarchy, rest pose, one animation).

use std::path::PathBuf;

use spacetime::gltf::{Container, GltfOptions, guess_metres_per_unit};
use spacetime::{is_same_file, would_replace, write_file_atomic};

use super::output::read_clip;

/// Arguments of `spacetime export`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip (BVH; `-` for standard input).
    input: PathBuf,
    /// The glTF file: .glb (binary) or .gltf (JSON, buffer embedded).
    output: PathBuf,
    /// The clip's unit: cm, m, in, or auto (from the character height:
    /// 100–250 cm, 1–2.5 m, 40–100 in, else scaled to 1.7 m).
    #[arg(long, default_value = "auto", conflicts_with = "metres_per_unit")]
    unit: String,
    /// Metres per clip unit, instead of --unit.
    #[arg(long, value_name = "X")]
    metres_per_unit: Option<f64>,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Add a skinned body (a capsule per bone, each bound to the joint
    /// that moves it), so that any viewer shows a figure, not empty nodes.
    #[arg(long)]
    mesh: bool,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let out = &args.output;
    let Some(container) = Container::from_path(out) else {
        return Err(super::usage(format!(
            "{}: the output must be a .glb or a .gltf file",
            out.display()
        )));
    };
    if is_same_file(&args.input, out) {
        return Err(format!("output {} is the input file", out.display()));
    }
    if would_replace(out) && !args.force {
        return Err(format!(
            "{} exists (pass --force to replace it)",
            out.display()
        ));
    }
    let clip = read_clip(&args.input)?;
    let unit = match (args.metres_per_unit, args.unit.as_str()) {
        (Some(x), _) => x,
        (None, "cm") => 0.01,
        (None, "m") => 1.0,
        (None, "in") => 0.0254,
        (None, "auto") => guess_metres_per_unit(spacetime::character_height(
            &clip.skeleton,
            Some(&clip.motion),
        )),
        (None, other) => {
            return Err(super::usage(format!(
                "--unit {other}: expected cm, m, in or auto"
            )));
        }
    };
    let options = GltfOptions {
        metres_per_unit: Some(unit),
        mesh: args.mesh,
    };
    let bytes = container
        .encode(&clip, &options)
        .map_err(|e| e.to_string())?;
    write_file_atomic(out, &bytes, args.force).map_err(|e| e.to_string())?;
    eprintln!(
        "wrote {} ({} joints, {} frames at {:.4} fps, {unit} m per unit)",
        out.display(),
        clip.skeleton.len(),
        clip.motion.len(),
        clip.motion.fps()
    );
    Ok(())
}
