//! `spacetime quality ORIGINAL.bvh EDITED.bvh [--scene S.json] [--json]
//! [--plot OUT.png] [--force]`: how an edit changed a motion (foot slide
//! and depth per foot point, one-frame pops, accelerations, bone drift),
//! measured from the two files alone; and the one-line summary the edit
//! commands print after their fit reports.

use std::path::{Path, PathBuf};

use spacetime::apps::terrain::TerrainScene;
use spacetime::ik::HeightField;
use spacetime::quality::{QualityOptions, QualityReport, measure_quality, render_quality_plot};
use spacetime::render::{Format, to_png, to_svg, write_file_atomic};
use spacetime::{Clip, HumanoidMap, LimbId, is_same_file};

use super::output::read_clip;

/// Arguments of `spacetime quality`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The original clip.
    original: PathBuf,
    /// The edited version of it (the same number of frames).
    edited: PathBuf,
    /// The terrain the edited clip walks on: a scene JSON as `spacetime terrain --scene` writes it (else its own floor).
    #[arg(long, value_name = "S.json")]
    scene: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Also plot the per-frame pop and planted-foot slide (.png or .svg).
    #[arg(long, value_name = "OUT.png")]
    plot: Option<PathBuf>,
    /// The plot's size in pixels, WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "960x540", value_parser = parse_size)]
    plot_size: (u32, u32),
    /// Replace an existing plot.
    #[arg(long)]
    force: bool,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("'{s}' is not WIDTHxHEIGHT in pixels, such as 960x540");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    match (w.trim().parse::<u32>(), h.trim().parse::<u32>()) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(bad()),
    }
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let plot_format = match &args.plot {
        Some(out) => {
            let inputs = [
                Some(&args.original),
                Some(&args.edited),
                args.scene.as_ref(),
            ];
            if inputs.into_iter().flatten().any(|i| is_same_file(i, out)) {
                return Err(format!(
                    "--plot {} is an input file; choose another output path",
                    out.display()
                ));
            }
            let format =
                Format::from_path(out).map_err(|e| super::usage(format!("--plot: {e}")))?;
            if format == Format::Gif {
                return Err(super::usage(format!(
                    "--plot {}: the plot is a still; use a .png or .svg file",
                    out.display()
                )));
            }
            if spacetime::would_replace(out) && !args.force {
                return Err(format!(
                    "{} exists (pass --force to replace it)",
                    out.display()
                ));
            }
            Some(format)
        }
        None => None,
    };
    let original = read_clip(&args.original)?;
    let edited = read_clip(&args.edited)?;
    let scene = match &args.scene {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            Some(
                TerrainScene::from_json_str(&text, &p.display().to_string())
                    .map_err(|e| e.to_string())?,
            )
        }
        None => None,
    };
    let surface = scene.as_ref().map(|s| &s.terrain as &dyn HeightField);
    let report =
        measure_quality(&original, &edited, surface, &QualityOptions::default()).map_err(|e| {
            format!(
                "{} vs {}: {e}",
                args.original.display(),
                args.edited.display()
            )
        })?;
    if let (Some(out), Some(format)) = (&args.plot, plot_format) {
        let (w, h) = args.plot_size;
        let fig = render_quality_plot(&report, w, h).map_err(|e| format!("--plot: {e}"))?;
        let bytes = match format {
            Format::Svg => to_svg(&fig).into_bytes(),
            _ => to_png(&fig).map_err(|e| e.to_string())?,
        };
        write_file_atomic(out, &bytes, args.force).map_err(|e| e.to_string())?;
    }
    if args.json {
        let mut v = serde_json::to_value(&report).map_err(|e| e.to_string())?;
        if let Some(o) = v.as_object_mut() {
            o.insert(
                "original".into(),
                args.original.display().to_string().into(),
            );
            o.insert("edited".into(), args.edited.display().to_string().into());
            o.insert("summary".into(), report.summary_line().into());
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        );
    } else {
        print_report(&args.original, &args.edited, &report);
    }
    Ok(())
}

fn print_report(original: &Path, edited: &Path, r: &QualityReport) {
    println!(
        "{} -> {}: {} frames",
        original.display(),
        edited.display(),
        r.frames
    );
    let floor = |f: Option<f64>| f.map_or_else(|| "-".to_owned(), |f| format!("{f:.3}"));
    println!(
        "  height {:.3} -> {:.3}, floor {} -> {}{}",
        r.original_height,
        r.edited_height,
        floor(r.original_floor),
        floor(r.edited_floor),
        if r.surface {
            " (edited depths against the scene's terrain)"
        } else {
            ""
        }
    );
    let list = |v: &[String]| {
        if v.is_empty() {
            String::new()
        } else {
            format!(": {}", v.join(", "))
        }
    };
    println!(
        "  {} joints and {} End Sites matched by name; unmatched {} in the original{}, {} in the edited{}",
        r.matched_joints,
        r.matched_end_sites,
        r.unmatched_original.len(),
        list(&r.unmatched_original),
        r.unmatched_edited.len(),
        list(&r.unmatched_edited),
    );
    println!("{}", r.summary_line());
    print!("{}", r.point_table());
    if let Some(b) = &r.bone_drift {
        println!(
            "  bone {} -> {}: length changes {:.3} % over the clip (original {:.3} %)",
            b.parent, b.joint, b.edited_change_percent, b.original_change_percent
        );
    }
    if let Some(a) = &r.accel {
        println!(
            "  acceleration of {}: {:.4} % per frame² (original {:.4} %), x{:.3}",
            a.joint, a.edited_percent, a.original_percent, a.ratio
        );
    }
}

/// The edit commands' quality line for `edited` against `original` (on
/// `surface` where the edit walks on one): `None` when either clip has no
/// two legs, so the line is left out; a note when it cannot be measured.
pub(crate) fn edit_summary(
    original: &Clip,
    edited: &Clip,
    surface: Option<&dyn HeightField>,
) -> Option<String> {
    let legs = |c: &Clip| {
        let map = HumanoidMap::detect(&c.skeleton);
        map.limb(LimbId::LeftLeg).is_some() && map.limb(LimbId::RightLeg).is_some()
    };
    if !(legs(original) && legs(edited)) {
        return None;
    }
    Some(
        match measure_quality(original, edited, surface, &QualityOptions::default()) {
            Ok(r) => r.summary_line(),
            Err(e) => format!("quality: not measured ({e})"),
        },
    )
}

/// The transition's quality line: its output follows clip A, then a blend,
/// then clip B, so neither input is an original to compare frame by
/// frame (the unfitted blend would be; the library does not hand it out).
pub(crate) const TRANSITION_NOTE: &str =
    "quality: not measured (a transition's frames follow neither input frame for frame)";

/// Prints an edit command's quality line after its fit report: on stdout,
/// or on stderr under `--json` so that stdout stays one JSON document.
pub(crate) fn print_edit_summary(line: Option<&str>, _json: bool) {
    // A message: standard error (standard output carries data only).
    if let Some(l) = line {
        eprintln!("{l}");
    }
}
