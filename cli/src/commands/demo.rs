//! `spacetime demo -o DIR`: the complete demo on the built-in walk —
//! retarget it to longer legs, walk it over rough terrain under a doorway,
//! and render the result.

use std::path::PathBuf;

use spacetime::apps::retarget::{PartScales, RetargetOptions, RetargetTarget, retarget};
use spacetime::apps::terrain::{Doorway, TerrainEditOptions, terrain_edit};
use spacetime::render::{
    Layout, RenderOptions, Scene, View, error_series_from_json, render_error_plot, to_png,
    write_file_atomic, write_render,
};
use spacetime::{Clip, character_height, example_walk};

use super::output::{print_fit, write_clip};

/// Arguments of `spacetime demo`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The folder for the demo's files (created if missing).
    #[arg(short, long, value_name = "DIR", default_value = "demo")]
    output: PathBuf,
    /// Replace files from an earlier run.
    #[arg(long)]
    force: bool,
    /// Also write an animation (demo.gif; takes a few seconds).
    #[arg(long)]
    gif: bool,
}

pub(crate) fn run(args: Args) -> Result<(), String> {
    let dir = &args.output;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let walk = example_walk();
    write_clip(&dir.join("walk.bvh"), &walk, &[], args.force)?;
    println!(
        "1. the built-in walk: {} joints, {} frames -> {}",
        walk.skeleton.len(),
        walk.motion.len(),
        dir.join("walk.bvh").display()
    );

    let scales = PartScales::parse("legs=1.25,arms=0.9").map_err(|e| e.to_string())?;
    let (long, rr) = retarget(
        &walk,
        &RetargetTarget::Scale(scales),
        &RetargetOptions::default(),
    )
    .map_err(|e| format!("retarget: {e}"))?;
    write_clip(&dir.join("retargeted.bvh"), &long, &[], args.force)?;
    println!(
        "2. retargeted to legs ×1.25, arms ×0.9 (stride ×{:.3}) -> {}",
        rr.leg_ratio,
        dir.join("retargeted.bvh").display()
    );
    print_fit(&rr.fit);

    let h = character_height(&long.skeleton, Some(&long.motion));
    let doorway = doorway_across_the_middle(&long, h)?;
    let options = TerrainEditOptions {
        doorways: vec![doorway],
        ..TerrainEditOptions::default()
    };
    let (over, report, info) =
        terrain_edit(&long, &options).map_err(|e| format!("terrain: {e}"))?;
    write_clip(&dir.join("terrain.bvh"), &over, &[], args.force)?;
    let scene_json = serde_json::to_string(&info.scene).map_err(|e| e.to_string())?;
    write_file_atomic(dir.join("scene.json"), scene_json.as_bytes(), args.force)
        .map_err(|e| e.to_string())?;
    println!(
        "3. over rough terrain (lifts {:.1} .. {:.1} cm) and under a doorway at {:.0} cm ({} frames bend under it) -> {}",
        info.contacts
            .iter()
            .map(|c| c.lift)
            .fold(f64::INFINITY, f64::min),
        info.contacts
            .iter()
            .map(|c| c.lift)
            .fold(f64::NEG_INFINITY, f64::max),
        0.88 * h,
        info.doorway_frames,
        dir.join("terrain.bvh").display()
    );
    print_fit(&report);

    let scene = Scene::new(long.clone())
        .with_original_name("retargeted")
        .with_edited_named(over, "over terrain, under the doorway")
        .with_setting_json(&scene_json, "scene.json")
        .map_err(|e| e.to_string())?;
    let mut step = 4;
    for (name, view) in [
        ("demo.png", View::Side),
        ("demo_perspective.png", View::Perspective),
    ] {
        let path = dir.join(name);
        write_render(
            &path,
            &scene,
            &RenderOptions::default()
                .view(view)
                .layout(Layout::Overlay)
                .size(1200, 440),
            args.force,
        )
        .map_err(|e| e.to_string())?;
        println!("{step}. rendered {}", path.display());
        step += 1;
    }
    if args.gif {
        let path = dir.join("demo.gif");
        write_render(
            &path,
            &scene,
            &RenderOptions::default().view(View::Side).size(640, 360),
            args.force,
        )
        .map_err(|e| e.to_string())?;
        println!("{step}. animation {}", path.display());
        step += 1;
    }
    let report_json = serde_json::to_string(&report).map_err(|e| e.to_string())?;
    let series = error_series_from_json(&report_json, "terrain fit").map_err(|e| e.to_string())?;
    let plot = render_error_plot(&series, 640, 360).map_err(|e| e.to_string())?;
    let path = dir.join("errors.png");
    write_file_atomic(
        &path,
        &to_png(&plot).map_err(|e| e.to_string())?,
        args.force,
    )
    .map_err(|e| e.to_string())?;
    println!("{step}. per-level error plot {}", path.display());
    Ok(())
}

/// A doorway across the walk halfway along it, its ceiling at 88 % of
/// the character height, one step deep.
fn doorway_across_the_middle(clip: &Clip, h: f64) -> Result<Doorway, String> {
    let m = &clip.motion;
    let mid = m.pose(m.len() / 2).root_position;
    let (first, last) = (m.pose(0).root_position, m.pose(m.len() - 1).root_position);
    let dir = (last - first).with_y(0.0).normalize_or_zero();
    let side = glam::DVec3::new(-dir.z, 0.0, dir.x);
    let (a, b) = (
        mid - dir * 0.2 * h - side * 0.4 * h,
        mid + dir * 0.2 * h + side * 0.4 * h,
    );
    Doorway::new(a.x, a.z, b.x, b.z, 0.88 * h).map_err(|e| e.to_string())
}
