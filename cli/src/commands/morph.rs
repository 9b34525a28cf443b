//! `spacetime morph IN.bvh --keys PART=F:S,… -o OUT.bvh`: bone lengths
//! scaled over time, stride kept, heels planted.

use std::path::PathBuf;

use serde_json::json;
use spacetime::apps::morph::{MorphOptions, morph, parse_scale_keys};

use super::output::{print_fit, read_clip, write_clip};

/// Arguments of `spacetime morph`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The clip to morph.
    input: PathBuf,
    /// Scale keys of one body part (legs, arms, spine, head, all):
    /// `PART=FRAME:SCALE,FRAME:SCALE,…`, e.g. `legs=0:1.0,100:1.5,200:0.8`.
    /// Repeat for more parts.
    #[arg(long = "keys", value_name = "PART=F:S,...", required = true)]
    keys: Vec<String>,
    /// Fitting levels (coarsest 16 frames per knot, halving).
    #[arg(long, default_value_t = 4, value_parser = super::output::parse_levels)]
    levels: usize,
    /// Print the fit report as JSON.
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
    let mut options = MorphOptions::default();
    for spec in &args.keys {
        let (part, curve) = parse_scale_keys(spec).map_err(super::usage)?;
        options = options.curve(part, curve);
    }
    options.fit = options.fit.levels(args.levels);
    if args.no_limits {
        options = options.limits(None);
    }
    if spacetime::would_replace(&args.output) && !args.force {
        return Err(format!(
            "{}: the file exists (pass --force to replace it)",
            args.output.display()
        ));
    }
    let clip = read_clip(&args.input)?;
    if let Some(map) = args.humanoid.map(&clip.skeleton)? {
        options.fit = options.fit.humanoid(map);
    }
    let (out, report) = morph(&clip, &options).map_err(|e| e.to_string())?;
    write_clip(&args.output, &out, &[&args.input], args.force)?;
    if args.json {
        let v = json!({ "output": args.output.display().to_string(), "fit": report });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        );
    } else {
        eprintln!(
            "morphed {} -> {}",
            args.input.display(),
            args.output.display()
        );
        print_fit(&report);
    }
    let quality = super::quality::edit_summary(&clip, &out, None);
    super::quality::print_edit_summary(quality.as_deref(), args.json);
    Ok(())
}
