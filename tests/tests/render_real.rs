//! Rendering real clips and their edits to PNG, SVG and GIF, and the
//! per-level error plot; every output is decoded and checked.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::path::{Path, PathBuf};

use glam::DVec3;
use spacetime::render::{
    EDIT_COLORS, FrameSelection, GHOST, Layout, RenderOptions, Role, Scene, Shape, View,
    decode_png, error_series_from_json, read_gif_info, render_error_plot, to_png, write_render,
};
use spacetime::{Clip, Terrain, TerrainOptions, character_height, read_bvh_file};

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spacetime-render-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The clip with each frame's pose changed by `change`.
fn with_poses(clip: &Clip, change: impl Fn(&mut quatmap::Pose)) -> Clip {
    let poses = clip
        .motion
        .poses()
        .iter()
        .map(|p| {
            let mut p = p.clone();
            change(&mut p);
            p
        })
        .collect();
    Clip {
        skeleton: clip.skeleton.clone(),
        motion: clip.motion.with_poses(&clip.skeleton, poses).unwrap(),
    }
}

/// The clip with its root moved by `shift` at every frame.
fn shifted(clip: &Clip, shift: DVec3) -> Clip {
    with_poses(clip, |p| p.root_position += shift)
}

/// The bones drawn per frame, counted from the rest offsets: every
/// joint–parent link and End Site of non-zero length (the walk has no
/// translated non-root joints, so these lengths hold at every frame).
fn bone_count(clip: &Clip) -> usize {
    let sk = &clip.skeleton;
    let eps = 1e-9 * character_height(sk, Some(&clip.motion));
    assert!(sk.translated_joints().is_empty());
    let links = (1..sk.len())
        .filter(|&i| sk.joint(i).offset.length() > eps)
        .count();
    let ends = sk
        .joints()
        .iter()
        .filter(|j| j.end_site.is_some_and(|e| e.length() > eps))
        .count();
    links + ends
}

fn walk() -> Option<Clip> {
    let path = tests::mocap_clip("cmu_mb_02_01_walk.bvh")?;
    let clip = read_bvh_file(&path).unwrap().clip;
    // Drop cgspeed's T-pose frame 0.
    let motion = clip.motion.slice(1..clip.motion.len()).unwrap();
    Some(Clip {
        skeleton: clip.skeleton,
        motion,
    })
}

fn non_background(img: &spacetime::render::Image) -> usize {
    img.rgba
        .chunks_exact(4)
        .filter(|p| p[..3] != [255, 255, 255])
        .count()
}

#[test]
fn real_walk_and_edit_render_to_png_svg_gif() {
    let Some(clip) = walk() else { return };
    let h = character_height(&clip.skeleton, Some(&clip.motion));
    // Shifted across the side view (along its screen right), so the
    // edit stands beside its ghost.
    let right =
        spacetime::render::scene_camera(&Scene::new(clip.clone()), &RenderOptions::default())
            .unwrap()
            .right();
    let edited = shifted(&clip, 0.3 * h * right);
    let scene = Scene::new(clip.clone()).with_edited(edited);
    let dir = scratch("formats");
    let frames = vec![10, 80, 150, 220, 290];
    let opts = RenderOptions::default()
        .size(640, 360)
        .frames(FrameSelection::List(frames.clone()));

    // PNG: decodes at the size asked for, not blank, edit colour present.
    let png = dir.join("walk.png");
    write_render(&png, &scene, &opts, false).unwrap();
    let img = decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!((img.width, img.height), (640, 360));
    let drawn = non_background(&img);
    assert!(
        drawn > 640 * 360 / 100,
        "only {drawn} non-background pixels of {}",
        640 * 360
    );
    let edit = img.count(EDIT_COLORS[0]);
    let ghost = img.count(GHOST);
    assert!(
        edit > 200,
        "edited colour {:?}: {edit} pixels",
        EDIT_COLORS[0]
    );
    assert!(ghost > 50, "ghost colour: {ghost} pixels");
    // Refuses to overwrite without the flag, and leaves the file alone.
    let before = std::fs::read(&png).unwrap();
    assert!(write_render(&png, &scene, &opts.clone().size(320, 180), false).is_err());
    assert_eq!(std::fs::read(&png).unwrap(), before);
    write_render(&png, &scene, &opts.clone().size(320, 180), true).unwrap();
    assert_eq!(
        decode_png(&std::fs::read(&png).unwrap()).unwrap().width,
        320
    );

    // SVG: one bone line per bone, clip and frame drawn.
    let svg_path = dir.join("walk.svg");
    write_render(&svg_path, &scene, &opts, false).unwrap();
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..40.min(svg.len())]);
    assert!(svg.trim_end().ends_with("</svg>"));
    assert_eq!(svg.matches("<svg").count(), 1);
    for l in svg.lines() {
        assert!(
            l.starts_with('<') && l.ends_with('>'),
            "not an element: {l}"
        );
    }
    let bones = svg.matches(r#"<line class="bone""#).count();
    let expected = 2 * bone_count(&clip) * frames.len();
    assert_eq!(
        bones,
        expected,
        "bone lines: {bones}, expected 2 clips × {} bones × {} frames",
        bone_count(&clip),
        frames.len()
    );
    assert!(svg.contains(&EDIT_COLORS[0].to_hex()));
    assert!(svg.contains(r#"class="contact""#), "planted feet marked");

    // GIF: one image per frame asked for, delay from the frame time.
    let gif = dir.join("walk.gif");
    let every = 12;
    let gopts = RenderOptions::default()
        .size(320, 180)
        .frames(FrameSelection::Every(every));
    write_render(&gif, &scene, &gopts, false).unwrap();
    let info = read_gif_info(&std::fs::read(&gif).unwrap()).unwrap();
    assert_eq!((info.width, info.height), (320, 180));
    assert_eq!(info.delays.len(), clip.motion.len().div_ceil(every));
    let cs = (clip.motion.frame_time() * every as f64 * 100.0).round() as u16;
    assert!(
        info.delays.iter().all(|&d| d == cs),
        "{:?} vs {cs}",
        info.delays
    );
    // The first frame shows the edit in its colour over the grey ghost
    // (both colours are in the fixed palette, so they survive exactly).
    let edit = info.first.count(EDIT_COLORS[0]);
    let ghost = info.first.count(GHOST);
    assert!(
        edit > 50 && ghost > 20,
        "first GIF frame: edit {edit}, ghost {ghost} pixels"
    );

    // GIF by default: subsampled to at most 30 fps.
    let gif30 = dir.join("walk30.gif");
    write_render(
        &gif30,
        &scene,
        &RenderOptions::default().size(160, 90),
        false,
    )
    .unwrap();
    let info = read_gif_info(&std::fs::read(&gif30).unwrap()).unwrap();
    let step = (clip.motion.fps() / 30.0).ceil() as usize;
    assert_eq!(info.delays.len(), clip.motion.len().div_ceil(step));
    let fps = 100.0 / f64::from(info.delays[0]);
    assert!(fps <= 30.0 + 1e-9 && fps > 20.0, "{fps} fps");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_view_and_layout_draws_the_figure() {
    let Some(clip) = walk() else { return };
    let scene = Scene::new(clip);
    for view in [View::Side, View::Front, View::Top, View::Perspective] {
        for layout in [Layout::Overlay, Layout::Strip] {
            let fig = spacetime::render::render_still(
                &scene,
                &RenderOptions::default()
                    .size(400, 240)
                    .view(view)
                    .layout(layout),
            )
            .unwrap();
            let img = decode_png(&to_png(&fig).unwrap()).unwrap();
            let solo = img.count(spacetime::render::SOLO);
            assert!(solo > 100, "{view:?} {layout:?}: {solo} figure pixels");
        }
    }
}

#[test]
fn terrain_doorways_and_targets_are_drawn() {
    let Some(clip) = walk() else { return };
    let h = character_height(&clip.skeleton, Some(&clip.motion));
    let t = Terrain::random(
        -3.0 * h,
        3.0 * h,
        -3.0 * h,
        3.0 * h,
        &TerrainOptions::for_height(h, 0.05, 0.0, 7),
    )
    .unwrap();
    let root = clip.motion.pose(100).root_position;
    let json = scene_json(&t, root, h);
    let edited = shifted(&clip, DVec3::new(0.0, 0.02 * h, 0.0));
    let scene = Scene::new(clip)
        .with_edited(edited)
        .with_setting_json(&json, "scene.json")
        .unwrap();
    let fig = spacetime::render::render_still(
        &scene,
        &RenderOptions::default().frames(FrameSelection::List(vec![100, 200])),
    )
    .unwrap();
    let svg = spacetime::render::to_svg(&fig);
    assert_eq!(
        svg.matches(r#"class="doorway""#).count(),
        3,
        "two posts and a lintel"
    );
    assert_eq!(svg.matches(r#"class="target""#).count(), 2, "one cross");
    assert!(svg.contains(r#"<polyline class="ground""#));
    // Bad scenes are rejected with the field named.
    let bad = Scene::new(scene.original().clone())
        .with_setting_json(r#"{"terrain": {"x0": 0, "z0": 0, "spacing": 1, "nx": 2, "nz": 2, "heights": [0, 0, 0]}}"#, "s.json")
        .unwrap_err()
        .to_string();
    assert!(bad.contains("s.json") && bad.contains("3 heights"), "{bad}");
    let bad = Scene::new(scene.original().clone())
        .with_setting_json(
            r#"{"doorways": [{"x0": 0, "z0": 0, "x1": 1, "z1": 0}]}"#,
            "s.json",
        )
        .unwrap_err()
        .to_string();
    assert!(bad.contains("doorways[0].height"), "{bad}");
}

/// A scene file with the terrain `t`, a doorway beside `root` and a
/// target above it, as a user would write it.
fn scene_json(t: &Terrain, root: DVec3, h: f64) -> String {
    let ((nx, nz), (x0, z0), spacing) = (t.grid_size(), t.origin(), t.spacing());
    let hs: Vec<String> = t.control_heights().iter().map(|v| format!("{v}")).collect();
    format!(
        r#"{{"terrain": {{"x0": {x0}, "z0": {z0}, "spacing": {spacing}, "nx": {nx}, "nz": {nz}, "heights": [{}]}},
 "doorways": [{{"x0": {}, "z0": {}, "x1": {}, "z1": {}, "height": {}}}],
 "targets": [{{"frame": 100, "position": [{}, {}, {}]}}]}}"#,
        hs.join(","),
        root.x - 0.5 * h,
        root.z,
        root.x - 0.5 * h,
        root.z + 0.5 * h,
        1.2 * h,
        root.x,
        root.y + 0.5 * h,
        root.z
    )
}

#[test]
fn error_plot_from_bench_and_fit_reports() {
    let bench = r#"{"scenarios": [
        {"name": "terrain", "levels": [
            {"frames_per_knot": 16, "seconds": 0.1, "ik_iterations": 3, "max_error_percent": 4.0, "mean_error_percent": 1.5},
            {"frames_per_knot": 8, "seconds": 0.1, "ik_iterations": 3, "max_error_percent": 1.0, "mean_error_percent": 0.3},
            {"frames_per_knot": 4, "seconds": 0.1, "ik_iterations": 3, "max_error_percent": 0.2, "mean_error_percent": 0.05},
            {"frames_per_knot": 2, "seconds": 0.1, "ik_iterations": 3, "max_error_percent": 0.0, "mean_error_percent": 0.004}]},
        {"name": "hand", "levels": [
            {"frames_per_knot": 16, "max_error_percent": 2.0, "mean_error_percent": 0.5},
            {"frames_per_knot": 8, "max_error_percent": 0.5, "mean_error_percent": 0.1}]}]}"#;
    let series = error_series_from_json(bench, "bench.json").unwrap();
    assert_eq!(series.len(), 2);
    assert_eq!(series[0].levels.len(), 4);
    let dir = scratch("plot");
    let fig = render_error_plot(&series, 640, 400).unwrap();
    let path = dir.join("errors.png");
    spacetime::render::write_file_atomic(&path, &to_png(&fig).unwrap(), false).unwrap();
    let img = decode_png(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!((img.width, img.height), (640, 400));
    assert!(non_background(&img) > 2000);
    for (k, c) in EDIT_COLORS.iter().take(2).enumerate() {
        assert!(img.count(*c) > 100, "series {k} colour {c:?}");
    }
    // A log scale: the first series' max errors 4, 1, 0.2, 0 (drawn at
    // the floor) fall down the image with gaps in the ratio of their logs.
    let ys: Vec<f32> = fig
        .shapes
        .iter()
        .find_map(|s| match s {
            Shape::Polyline {
                points,
                role: Role::Series,
                ..
            } => Some(points.iter().map(|p| p.1).collect()),
            _ => None,
        })
        .unwrap();
    assert_eq!(ys.len(), 4);
    assert!(ys.windows(2).all(|w| w[1] > w[0]), "{ys:?}");
    let ratio = f64::from((ys[1] - ys[0]) / (ys[2] - ys[1]));
    let expected = 4f64.log10() / 5f64.log10();
    assert!((ratio - expected).abs() < 0.01, "{ratio} vs {expected}");
    let svg = spacetime::render::to_svg(&fig);
    assert!(svg.contains("frames per knot"));

    let fit =
        r#"{"levels": [{"frames_per_knot": 32, "max_error_percent": 3, "mean_error_percent": 1}]}"#;
    assert_eq!(error_series_from_json(fit, "fit.json").unwrap().len(), 1);
    for (bad, what) in [
        ("{", "fit.json:1:"),
        (r#"{"other": 1}"#, "neither"),
        (
            r#"{"levels": [{"frames_per_knot": 4}]}"#,
            "levels[0].max_error_percent",
        ),
        (r#"{"scenarios": [{"levels": []}]}"#, "no levels"),
    ] {
        let e = error_series_from_json(bad, "fit.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains(what), "{bad}: {e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_inputs_write_nothing() {
    let scene = Scene::new(spacetime::example_walk());
    let dir = scratch("bad");
    let check = |p: &Path, opts: &RenderOptions, what: &str| {
        let e = write_render(p, &scene, opts, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains(what), "{}: {e}", p.display());
        assert!(!p.exists(), "{} was written", p.display());
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert!(left.is_empty(), "temporary files left: {left:?}");
    };
    let ok = RenderOptions::default().size(200, 100);
    check(&dir.join("a.jpg"), &ok, "unknown output format");
    check(&dir.join("a"), &ok, "unknown output format");
    check(
        &dir.join("a.png"),
        &ok.clone().frames(FrameSelection::List(vec![0, 100_000])),
        "frame 100000",
    );
    check(
        &dir.join("a.gif"),
        &ok.clone().frames(FrameSelection::Every(0)),
        "at least 1",
    );
    check(&dir.join("a.svg"), &ok.clone().size(0, 100), "image size");
    check(&dir.join("missing/a.png"), &ok, "missing");
    assert!(read_bvh_file(dir.join("missing.bvh")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// On the Bandai rig `joint_Root` stays at the origin while `Hips` walks
/// on its own position channels: the link between them is travel, not a
/// bone, and the still root is no part of the figure. Every other bone is
/// drawn, and the figure alone sets the framing (the origin does not).
#[test]
fn render_leaves_out_the_still_root_link() {
    let Some(path) = tests::mocap_clip("bandai2_walk_normal_001.bvh") else {
        return;
    };
    let clip = spacetime::read_bvh_file(&path).unwrap().clip;
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let h = character_height(sk, Some(m));
    let eps = 1e-9 * h;
    let root = sk.find("joint_Root").unwrap();
    let frames = vec![0, 90, 180, m.len() - 1];
    // Bones of non-zero length at each frame, less the root's link, and
    // the joint dots less the root's.
    let (mut bones, mut dots, mut root_links) = (0, 0, 0);
    for &f in &frames {
        let w = spacetime::forward_kinematics(sk, m.pose(f), m.frame_translations(f));
        for i in 0..sk.len() {
            let p = w[i].position_world;
            if let Some(a) = sk.parent(i) {
                if p.distance(w[a].position_world) > eps {
                    if a == root {
                        root_links += 1;
                    } else {
                        bones += 1;
                    }
                }
            }
            if i != root {
                dots += 1;
            }
            if let Some(e) = spacetime::end_site_world(sk, &w, i) {
                if e.distance(p) > eps {
                    bones += 1;
                    dots += 1;
                }
            }
        }
    }
    let fig = spacetime::render::render_still(
        &Scene::new(clip.clone()),
        &RenderOptions::default()
            .size(640, 360)
            .frames(FrameSelection::List(frames.clone())),
    )
    .unwrap();
    println!(
        "bone lines {} (expected {bones}, the root's {root_links} links left out), joint dots {} (expected {dots})",
        fig.count(Role::Bone),
        fig.count(Role::Joint)
    );
    assert_eq!(root_links, frames.len(), "one root link per frame");
    assert_eq!(fig.count(Role::Bone), bones);
    assert_eq!(fig.count(Role::Joint), dots);

    // The last frame alone, seen from the front (world Z across the
    // picture): the figure, some 4.6 m from the origin along Z, fills the
    // picture's height.
    let last = m.len() - 1;
    let fig = spacetime::render::render_still(
        &Scene::new(clip.clone()),
        &RenderOptions::default()
            .size(240, 240)
            .view(View::Front)
            .contacts(false)
            .frames(FrameSelection::List(vec![last])),
    )
    .unwrap();
    let ys: Vec<f32> = fig
        .shapes
        .iter()
        .filter_map(|s| match s {
            Shape::Dot {
                c,
                role: Role::Joint,
                ..
            } => Some(c.1),
            _ => None,
        })
        .collect();
    let span =
        ys.iter().copied().fold(f32::MIN, f32::max) - ys.iter().copied().fold(f32::MAX, f32::min);
    println!("front view of the last frame: the figure spans {span:.1} of 240 px");
    assert!(span > 0.6 * 240.0, "the figure spans {span} px of 240");
}

/// The clip turned by `angle` radians about the world Y axis through the
/// origin (its root position and orientation rotated at every frame).
fn turned(clip: &Clip, angle: f64) -> Clip {
    let r = glam::DQuat::from_rotation_y(angle);
    with_poses(clip, |p| {
        p.root_position = r * p.root_position;
        p.rotations[0] = (r * p.rotations[0]).normalize();
    })
}

/// The extent of `xs`.
fn extent(xs: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    hi - lo
}

/// Whichever way the walk goes (its own direction, turned to walk along
/// world Z, or at an odd angle), the side view looks across it: the
/// root's path spans the picture's width as far as it walks, and the
/// front view looks along it.
#[test]
fn the_side_view_looks_across_the_walk_whichever_way_it_goes() {
    let Some(clip) = walk() else { return };
    for deg in [0.0f64, 90.0, 37.0, 180.0, -120.0] {
        let c = turned(&clip, deg.to_radians());
        let path: Vec<DVec3> = c.motion.poses().iter().map(|p| p.root_position).collect();
        let first = path[0].with_y(0.0);
        // How far the walk gets from its start, horizontally.
        let reach = path
            .iter()
            .map(|p| p.with_y(0.0).distance(first))
            .fold(0.0, f64::max);
        let scene = Scene::new(c.clone());
        let heading = spacetime::render::travel_heading(&c);
        assert_eq!(
            heading.source,
            spacetime::render::HeadingSource::Travel,
            "{deg}°"
        );
        let across = |view: View| {
            let cam = spacetime::render::scene_camera(&scene, &RenderOptions::default().view(view))
                .unwrap();
            extent(path.iter().filter_map(|&p| cam.project(p)).map(|uv| uv.x))
        };
        let (side, front) = (across(View::Side), across(View::Front));
        println!(
            "turned {deg:>6.1}°: reach {reach:.1}, side view spans {side:.1}, front view {front:.1}"
        );
        assert!(
            side >= 0.95 * reach,
            "{deg}°: the side view spans {side:.1} of the walk's {reach:.1}"
        );
        assert!(
            front <= 0.3 * reach,
            "{deg}°: the front view spans {front:.1} of {reach:.1}"
        );
        // The picture agrees: the overlay's poses go left to right.
        let fig = spacetime::render::render_still(
            &scene,
            &RenderOptions::default()
                .layout(Layout::Overlay)
                .frames(FrameSelection::List(vec![10, 150, 290])),
        )
        .unwrap();
        let xs: Vec<f32> = fig
            .shapes
            .iter()
            .filter_map(|s| match s {
                Shape::Text {
                    at,
                    role: Role::FrameNumber,
                    ..
                } => Some(at.0),
                _ => None,
            })
            .collect();
        assert_eq!(xs.len(), 3, "{deg}°: {:?}", fig.texts(Role::FrameNumber));
        assert!(
            xs.windows(2).all(|w| w[1] > w[0] + 100.0),
            "{deg}°: frame numbers at x = {xs:?}"
        );
    }
}

/// A figure that stays in place is seen from where it faces: its
/// shoulders are side by side in the front view and one behind the other
/// in the side view.
#[test]
fn a_figure_in_place_is_seen_by_its_facing() {
    let Some(path) = tests::mocap_clip("bandai2_raise_up_right_hand_normal_001.bvh") else {
        return;
    };
    let clip = read_bvh_file(&path).unwrap().clip;
    for deg in [0.0f64, 65.0] {
        let c = turned(&clip, deg.to_radians());
        let heading = spacetime::render::travel_heading(&c);
        assert_eq!(
            heading.source,
            spacetime::render::HeadingSource::Facing,
            "{deg}°: {heading:?}"
        );
        let map = spacetime::HumanoidMap::detect(&c.skeleton);
        let (l, r) = (
            map.limb(spacetime::LimbId::LeftArm).unwrap().upper(),
            map.limb(spacetime::LimbId::RightArm).unwrap().upper(),
        );
        let w = spacetime::forward_kinematics(
            &c.skeleton,
            c.motion.pose(0),
            c.motion.frame_translations(0),
        );
        let scene = Scene::new(c.clone());
        let apart = |view: View| {
            let cam = spacetime::render::scene_camera(&scene, &RenderOptions::default().view(view))
                .unwrap();
            let (a, b) = (
                cam.project(w[l].position_world).unwrap(),
                cam.project(w[r].position_world).unwrap(),
            );
            (a.x - b.x).abs()
        };
        let shoulders = w[l].position_world.distance(w[r].position_world);
        let (front, side) = (apart(View::Front), apart(View::Side));
        println!(
            "turned {deg}°: shoulders {shoulders:.1} apart, {front:.1} across the front view, {side:.1} across the side view"
        );
        assert!(front > 0.8 * shoulders, "{deg}°: front {front:.1}");
        assert!(side < 0.3 * shoulders, "{deg}°: side {side:.1}");
    }
}

/// The rows from `from` down holding a pixel near `c` (within 40 per
/// channel): the span from the first to the last, pixels.
fn rows_spanned(img: &spacetime::render::Image, c: spacetime::render::Rgba, from: u32) -> u32 {
    let near = |p: spacetime::render::Rgba| {
        p.r.abs_diff(c.r) < 40 && p.g.abs_diff(c.g) < 40 && p.b.abs_diff(c.b) < 40
    };
    let rows: Vec<u32> = (from..img.height)
        .filter(|&y| (0..img.width).any(|x| near(img.pixel(x, y))))
        .collect();
    match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0,
    }
}

/// In a strip (960 × 540, the default size) the figure stands at least
/// 70 % of the picture's height on real clips of every kind, with a
/// number under each pose, the legend above the figures, and the
/// numbers the only drawing under the poses.
#[test]
fn strips_fill_the_height_and_number_the_poses_on_real_clips() {
    let names = [
        "cmu_mb_02_01_walk.bvh",
        "bandai2_walk_normal_001.bvh",
        "accad_f1_B09_walk_turn_left90.bvh",
        "cmu_mb_05_20_dance_leaps.bvh",
        "bandai2_raise_up_right_hand_normal_001.bvh",
        "assimp_boxing_toes.bvh",
    ];
    for name in names {
        let Some(path) = tests::mocap_clip(name) else {
            return;
        };
        let clip = read_bvh_file(&path).unwrap().clip;
        let scene = Scene::new(clip).with_original_name(name.trim_end_matches(".bvh"));
        for view in [View::Side, View::Front] {
            let fig = spacetime::render::render_still(
                &scene,
                &RenderOptions::default().view(view).layout(Layout::Strip),
            )
            .unwrap();
            let img = decode_png(&to_png(&fig).unwrap()).unwrap();
            // Below the legend, whose first swatch has the figure's colour.
            let legend_bottom = fig
                .text_anchors(Role::Legend)
                .iter()
                .map(|a| a.1)
                .fold(0.0f32, f32::max);
            let from = legend_bottom.ceil() as u32 + 2;
            let tall = f64::from(rows_spanned(&img, spacetime::render::SOLO, from)) / 540.0;
            let numbers = fig.texts(Role::FrameNumber);
            println!(
                "{name} {view:?}: {} panels, figure {:.0} % of the height",
                numbers.len(),
                100.0 * tall
            );
            assert!(tall >= 0.7, "{name} {view:?}: figure {:.0} %", 100.0 * tall);
            assert!(numbers.len() >= 2, "{name} {view:?}: {numbers:?}");
            assert!(numbers[0].starts_with("frame "), "{numbers:?}");
            let legend = fig.texts(Role::Legend);
            assert_eq!(legend.first(), Some(&name.trim_end_matches(".bvh")));
            // Everything but text lies between the legend and the
            // numbers; the numbers' ink is below it.
            let (mut top, mut bottom) = (f32::MAX, f32::MIN);
            for s in &fig.shapes {
                if let Shape::Line { a, b, role, .. } = s {
                    if *role == Role::Bone {
                        top = top.min(a.1.min(b.1));
                        bottom = bottom.max(a.1.max(b.1));
                    }
                }
            }
            for s in &fig.shapes {
                match s {
                    Shape::Text {
                        at,
                        role: Role::FrameNumber,
                        ..
                    } => assert!(at.1 > bottom, "{name}: number at {at:?}, bones to {bottom}"),
                    Shape::Text {
                        at,
                        role: Role::Legend,
                        ..
                    } => assert!(at.1 < top, "{name}: legend at {at:?}, bones from {top}"),
                    _ => {}
                }
            }
        }
    }
}

/// The error plot's labels are drawn from the font's outlines: the text
/// covers many pixels, a good part of them partly (anti-aliased edges).
#[test]
fn the_error_plot_labels_have_real_glyphs() {
    let json = r#"{"levels": [
        {"frames_per_knot": 16, "max_error_percent": 4.0, "mean_error_percent": 1.0},
        {"frames_per_knot": 8, "max_error_percent": 1.0, "mean_error_percent": 0.2}]}"#;
    let series = error_series_from_json(json, "fit.json").unwrap();
    let fig = render_error_plot(&series, 640, 360).unwrap();
    let mut bare = fig.clone();
    bare.shapes.retain(|s| !matches!(s, Shape::Text { .. }));
    let a = decode_png(&to_png(&fig).unwrap()).unwrap();
    let b = decode_png(&to_png(&bare).unwrap()).unwrap();
    let differ: Vec<&[u8]> = a
        .rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .filter(|(p, q)| p != q)
        .map(|(p, _)| p)
        .collect();
    let partial = differ.iter().filter(|p| p[0] > 80 && p[0] < 235).count();
    println!(
        "plot text: {} pixels, {partial} partly covered",
        differ.len()
    );
    assert!(differ.len() > 1000, "{} text pixels", differ.len());
    assert!(partial * 4 > differ.len(), "{partial} anti-aliased");
}
