//! `spacetime render IN.bvh [EDITED.bvh …] -o OUT.png|OUT.gif|OUT.svg`
//! and `spacetime render --report FIT.json -o errors.png`.

use std::path::{Path, PathBuf};

use spacetime::is_same_file;
use spacetime::render::{
    Format, FrameSelection, Layout, RenderOptions, Scene, View, error_series_from_json,
    render_error_plot, to_png, to_svg, write_file_atomic, write_render,
};

use super::output::read_clip;
use spacetime::frames::parse_frame_list;

/// Arguments of `spacetime render`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The original clip, then edited versions of it (drawn in colour
    /// over the original, which is ghosted in grey).
    #[arg(value_name = "CLIP.bvh", required_unless_present = "report")]
    inputs: Vec<PathBuf>,
    /// The output: .png or .svg (a filmstrip of frames), .gif (an animation).
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// The view, set from the clip's heading (the principal direction of the root's path; where the figure faces if it stays in place): side (across it, the profile), front (along it, facing the figure), top, persp.
    #[arg(long, default_value = "side")]
    view: String,
    /// Frames: comma-separated indices (negative from the end) and A..B ranges (B exclusive).
    #[arg(long, value_name = "LIST", conflicts_with = "every")]
    frames: Option<String>,
    /// Every N-th frame (default: 8 frames for a still, ≤ 30 fps for a GIF).
    #[arg(long, value_name = "N")]
    every: Option<usize>,
    /// Image width, pixels.
    #[arg(long, default_value_t = 960)]
    width: u32,
    /// Image height, pixels.
    #[arg(long, default_value_t = 540)]
    height: u32,
    /// Still layout: auto, overlay (frames at their world positions) or strip (side by side).
    #[arg(long, default_value = "auto")]
    layout: String,
    /// A scene JSON: {"terrain": {"x0","z0","spacing","nx","nz","heights"}, "doorways": [{"x0","z0","x1","z1","height"}], "targets": [{"frame","position"}]}.
    #[arg(long, value_name = "SCENE.json")]
    scene: Option<PathBuf>,
    /// Plot the per-level max and mean error of a fit report or `bench --json` output instead.
    #[arg(long, value_name = "FIT.json", conflicts_with_all = ["inputs", "scene", "frames", "every"])]
    report: Option<PathBuf>,
    /// Do not mark planted feet.
    #[arg(long)]
    no_contacts: bool,
    /// Draw neither frame numbers nor the legend.
    #[arg(long)]
    no_labels: bool,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
}

fn read_text(path: &Path, what: &str) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{what} {}: {e}", path.display()))
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let out = &args.output;
    let sources = args
        .inputs
        .iter()
        .chain(args.scene.iter())
        .chain(args.report.iter());
    for input in sources {
        if is_same_file(input, out) {
            return Err(format!(
                "output {} is an input file; choose another output path",
                out.display()
            ));
        }
    }
    let format = Format::from_path(out).map_err(super::usage)?;
    if !args.force && spacetime::would_replace(out) {
        return Err(format!(
            "{} exists (pass --force to replace it)",
            out.display()
        ));
    }
    let write_err = |e: spacetime::Error| {
        let s = e.to_string();
        if spacetime::would_replace(out) && !args.force {
            format!("{s} (pass --force to replace it)")
        } else {
            s
        }
    };
    if let Some(report) = &args.report {
        let json = read_text(report, "report")?;
        let series = error_series_from_json(&json, &report.display().to_string())
            .map_err(|e| e.to_string())?;
        let fig = render_error_plot(&series, args.width, args.height).map_err(|e| e.to_string())?;
        let bytes = match format {
            Format::Png => to_png(&fig).map_err(|e| e.to_string())?,
            Format::Svg => to_svg(&fig).into_bytes(),
            Format::Gif => {
                return Err(super::usage(
                    "--report draws a still: use a .png or .svg output",
                ));
            }
        };
        return write_file_atomic(out, &bytes, args.force).map_err(write_err);
    }
    let view = View::from_name(&args.view).map_err(|e| super::usage(format!("--view: {e}")))?;
    let layout = match args.layout.as_str() {
        "auto" => Layout::Auto,
        "overlay" => Layout::Overlay,
        "strip" => Layout::Strip,
        other => {
            return Err(format!(
                "--layout: unknown layout '{other}' (expected auto, overlay or strip)"
            ));
        }
    };
    let Some((first, rest)) = args.inputs.split_first() else {
        return Err(super::usage("no clip given"));
    };
    // The legend names each clip by its file name.
    let stem = |p: &Path| {
        p.file_stem().map_or_else(
            || p.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        )
    };
    let mut scene = Scene::new(read_clip(first)?).with_original_name(stem(first));
    for p in rest {
        scene = scene.with_edited_named(read_clip(p)?, stem(p));
    }
    if let Some(path) = &args.scene {
        let json = read_text(path, "scene")?;
        scene = scene
            .with_setting_json(&json, &path.display().to_string())
            .map_err(|e| e.to_string())?;
    }
    let frames = match (&args.frames, args.every) {
        (Some(spec), _) => FrameSelection::List(
            parse_frame_list(spec, scene.frames()).map_err(|e| format!("--frames: {e}"))?,
        ),
        (None, Some(n)) => FrameSelection::Every(n),
        (None, None) => FrameSelection::Auto,
    };
    let options = RenderOptions::default()
        .view(view)
        .size(args.width, args.height)
        .frames(frames)
        .layout(layout)
        .contacts(!args.no_contacts)
        .labels(!args.no_labels);
    write_render(out, &scene, &options, args.force).map_err(write_err)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn run_with(argv: &[&str]) -> Result<(), String> {
        let cli = Cli::try_parse_from(std::iter::once("render").chain(argv.iter().copied()))
            .map_err(|e| e.to_string())?;
        run(cli.args)
    }

    #[test]
    fn bad_inputs_error_without_writing() {
        let dir = std::env::temp_dir().join(format!("spacetime-cli-render-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let walk = dir.join("walk.bvh");
        spacetime::write_bvh_file_atomic(&walk, &spacetime::example_walk(), false).unwrap();
        let w = walk.to_str().unwrap();
        let out = |name: &str| dir.join(name).to_str().unwrap().to_owned();
        let cases: [(Vec<String>, &str); 6] = [
            (
                vec![w.into(), "-o".into(), out("a.jpg")],
                "unknown output format",
            ),
            (
                vec![out("missing.bvh"), "-o".into(), out("a.png")],
                "missing.bvh",
            ),
            (
                vec![
                    w.into(),
                    "-o".into(),
                    out("a.png"),
                    "--frames".into(),
                    "0,x".into(),
                ],
                "--frames",
            ),
            (
                vec![
                    w.into(),
                    "-o".into(),
                    out("a.gif"),
                    "--frames".into(),
                    "9999".into(),
                ],
                "9999",
            ),
            (
                vec![
                    w.into(),
                    "-o".into(),
                    out("a.svg"),
                    "--view".into(),
                    "up".into(),
                ],
                "--view",
            ),
            (vec![w.into(), "-o".into(), w.into()], "input"),
        ];
        for (argv, what) in &cases {
            let argv: Vec<&str> = argv.iter().map(String::as_str).collect();
            let e = run_with(&argv).unwrap_err();
            assert!(e.contains(what), "{argv:?}: {e}");
            let names: Vec<String> = std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            assert_eq!(names, vec!["walk.bvh".to_owned()], "{argv:?} wrote files");
        }
        // A good run writes, a second one refuses without --force.
        run_with(&[w, "-o", &out("ok.png"), "--width", "200", "--height", "120"]).unwrap();
        assert!(dir.join("ok.png").is_file());
        let e = run_with(&[w, "-o", &out("ok.png")]).unwrap_err();
        assert!(e.contains("--force"), "{e}");
        run_with(&[w, "-o", &out("ok.png"), "--force", "--every", "40"]).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
