//! `spacetime robot IN.bvh --urdf ROBOT.urdf [--map MAP.json] -o
//! OUT.{csv,json,npz,bvh} [--fps F] [--ground Z] [--json]`: a human clip
//! onto a humanoid robot, fitted by multilevel displacement maps
//! (`--per-frame` for the per-frame baseline); `--print-map` prints the
//! body map found in the URDF.

use std::path::{Path, PathBuf};

use spacetime::is_same_file;
use spacetime_robot::output::{Format, write};
use spacetime_robot::quality::measure;
use spacetime_robot::retarget::per_frame;
use spacetime_robot::{RetargetOptions, RobotMap, RobotModel, retarget};

use super::output::read_clip;

/// Arguments of `spacetime robot`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The human clip (BVH).
    #[arg(required_unless_present = "print_map")]
    input: Option<PathBuf>,
    /// The robot (URDF: revolute joints, limits; meshes are not needed).
    #[arg(long, value_name = "ROBOT.urdf")]
    urdf: PathBuf,
    /// Which robot links are the pelvis, torso, head, legs and arms (JSON
    /// as --print-map writes it); found from the URDF when not given.
    #[arg(long, value_name = "MAP.json")]
    map: Option<PathBuf>,
    /// Print the body map (found, or --map checked against the URDF) as
    /// JSON on standard output and stop.
    #[arg(long)]
    print_map: bool,
    /// The robot trajectory: .csv (x,y,z,qx,qy,qz,qw, joints), .json,
    /// .npz (numpy arrays) or .bvh (the link frames, for viewing).
    #[arg(
        short,
        long,
        value_name = "OUT.csv",
        required_unless_present = "print_map"
    )]
    output: Option<PathBuf>,
    /// The output's format (csv, json, npz or bvh), where its name does not
    /// say (`-o -` is standard output, CSV by default).
    #[arg(long, value_name = "FORMAT")]
    format: Option<String>,
    /// Output frame rate (the clip is resampled); default the clip's.
    #[arg(long, value_name = "F")]
    fps: Option<f64>,
    /// Height of the ground in the robot's world, metres.
    #[arg(
        long,
        value_name = "Z",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    ground: f64,
    /// Spline levels of the fit.
    #[arg(long, default_value_t = 4, value_parser = super::output::parse_levels)]
    levels: usize,
    /// The per-frame baseline instead (each frame solved from the last, no
    /// displacement-map fit), for comparison.
    #[arg(long)]
    per_frame: bool,
    /// Also draw the robot (its link frames, in colour) over the human clip
    /// (ghosted), where the retarget put it: .png or .svg (a filmstrip of
    /// frames) or .gif (an animation).
    #[arg(long, value_name = "OUT.png")]
    render: Option<PathBuf>,
    /// Print the fit and quality report as JSON on standard output.
    #[arg(long)]
    json: bool,
    /// Replace an existing output file.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    humanoid: super::humanoid_arg::HumanoidArg,
}

fn load(args: &Args) -> Result<(RobotModel, RobotMap), String> {
    let model = RobotModel::from_urdf_file(&args.urdf).map_err(|e| e.to_string())?;
    let map = match &args.map {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            RobotMap::from_json(&text, &model).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => RobotMap::detect(&model).map_err(|e| format!("{}: {e}", args.urdf.display()))?,
    };
    Ok((model, map))
}

fn check_output(args: &Args, out: &Path) -> Result<Format, String> {
    let format = match &args.format {
        Some(f) => Format::from_path(Path::new(&format!("x.{f}")))
            .ok_or_else(|| format!("--format {f}: expected csv, json, npz or bvh"))?,
        None if out == Path::new("-") => Format::Csv,
        None => Format::from_path(out).ok_or_else(|| {
            format!(
                "-o {}: the extension must be .csv, .json, .npz or .bvh (or give --format)",
                out.display()
            )
        })?,
    };
    let inputs = [args.input.as_ref(), Some(&args.urdf), args.map.as_ref()];
    if inputs.into_iter().flatten().any(|i| is_same_file(i, out)) {
        return Err(format!(
            "-o {} is an input file; choose another output path",
            out.display()
        ));
    }
    if spacetime::would_replace(out) && !args.force {
        return Err(format!(
            "{} exists (pass --force to replace it)",
            out.display()
        ));
    }
    Ok(format)
}

/// Draws the robot over the human clip it came from.
fn render(
    clip: &spacetime::Clip,
    (model, map): (&RobotModel, &RobotMap),
    (motion, report): (
        &spacetime_robot::RobotMotion,
        Option<&spacetime_robot::retarget::RetargetReport>,
    ),
    options: &RetargetOptions,
    path: &Path,
    force: bool,
) -> Result<(), String> {
    use spacetime::render::{RenderOptions, Scene, write_render};
    // The fit's report knows it; the per-frame baseline computes it.
    let placement = match report {
        Some(r) => r.placement_in_clip(),
        None => spacetime_robot::retarget::placement_in_clip(clip, model, map, options)
            .map_err(|e| e.to_string())?,
    };
    let robot = spacetime_robot::output::to_bvh_placed(model, motion, &placement)
        .map_err(|e| e.to_string())?;
    let human = match options.fps {
        Some(fps) => clip.resample(fps).map_err(|e| e.to_string())?,
        None => clip.clone(),
    };
    let scene = Scene::new(human)
        .with_original_name("human")
        .with_edited_named(robot, format!("robot ({})", model.name()));
    write_render(path, &scene, &RenderOptions::default(), force).map_err(|e| e.to_string())
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let (model, map) = load(&args)?;
    if args.print_map {
        println!("{}", map.to_json(&model));
        return Ok(());
    }
    let (Some(input), Some(out)) = (&args.input, &args.output) else {
        return Err(super::usage("give the clip and -o OUT (or --print-map)"));
    };
    let format = check_output(&args, out)?;
    super::output::one_stdout(out, args.json)?;
    if let Some(r) = &args.render {
        if is_same_file(r, out) || args.input.as_ref().is_some_and(|i| is_same_file(i, r)) {
            return Err(format!(
                "--render {} is the input or the output",
                r.display()
            ));
        }
        if spacetime::would_replace(r) && !args.force {
            return Err(format!(
                "{} exists (pass --force to replace it)",
                r.display()
            ));
        }
        spacetime::render::Format::from_path(r).map_err(|e| format!("--render: {e}"))?;
    }
    let clip = read_clip(input)?;
    let options = RetargetOptions {
        fps: args.fps,
        ground: args.ground,
        levels: args.levels,
        humanoid: args.humanoid.names()?,
        ..RetargetOptions::default()
    };
    let start = std::time::Instant::now();
    let (motion, report) = if args.per_frame {
        (
            per_frame(&clip, &model, &map, &options).map_err(|e| e.to_string())?,
            None,
        )
    } else {
        let (m, r) = retarget(&clip, &model, &map, &options).map_err(|e| e.to_string())?;
        (m, Some(r))
    };
    let seconds = start.elapsed().as_secs_f64();
    let quality = measure(&clip, &model, &map, &options, &motion).map_err(|e| e.to_string())?;
    write(&model, &motion, out, format, args.force).map_err(|e| e.to_string())?;
    if let Some(path) = &args.render {
        render(
            &clip,
            (&model, &map),
            (&motion, report.as_ref()),
            &options,
            path,
            args.force,
        )?;
        eprintln!("drew {}", path.display());
    }
    eprintln!(
        "robot: {} frames of {} onto '{}' ({} joints) at {:.6} fps in {:.3} s ({:.0} frames/s){}",
        motion.len(),
        input.display(),
        model.name(),
        model.joints().len(),
        motion.fps,
        seconds,
        motion.len() as f64 / seconds.max(1e-9),
        if args.per_frame { ", per frame" } else { "" }
    );
    if let Some(r) = &report {
        eprintln!(
            "fit: leg scale {:.5} m per clip unit; held-foot error per level (cm): {}",
            r.leg_scale,
            r.levels
                .iter()
                .map(|(s, e)| format!("{e:.2} @ {s:.1} frames"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    eprintln!("quality: {}", quality.summary_line());
    eprintln!("wrote {}", out.display());
    if args.json {
        let j = serde_json::json!({
            "frames": motion.len(),
            "fps": motion.fps,
            "joints": motion.joint_names,
            "seconds": seconds,
            "fit": report,
            "quality": quality,
        });
        println!("{j}");
    }
    Ok(())
}
