//! `spacetime quality` and the quality line of the edit commands, as a
//! user runs them.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use common::{assert_clean_failure, assert_ok, run, s, scratch, text};

#[test]
fn quality_reports_json_plots_and_names_bad_files() {
    let d = scratch("quality");
    let walk = d.join("walk.bvh");
    let tall = d.join("tall.bvh");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    // The edit commands print the one-line summary after the fit report,
    // both messages on standard error (standard output is for data).
    let o = run(&["retarget", s(&walk), "--scale", "legs=1.2", "-o", s(&tall)]);
    assert_ok(&o, "retarget");
    assert!(o.stdout.is_empty(), "{}", text(&o.stdout));
    let out = text(&o.stderr);
    let last = out.lines().last().unwrap();
    assert!(
        last.starts_with("quality: pop ") && last.contains("bone drift"),
        "{out}"
    );

    let plot = d.join("quality.png");
    let o = run(&["quality", s(&walk), s(&tall), "--json", "--plot", s(&plot)]);
    assert_ok(&o, "quality --json --plot");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let frames = spacetime::read_bvh_file(&walk).unwrap().clip.motion.len();
    assert_eq!(v["frames"].as_u64().unwrap() as usize, frames);
    assert!(v["summary"].as_str().unwrap().starts_with("quality: pop "));
    // The same line as the retarget printed: the report is of the files.
    assert_eq!(v["summary"].as_str().unwrap(), last);
    assert!(v["pop"]["percent"].as_f64().unwrap() >= 0.0);
    assert!(v["pop"]["joint"].is_string() && v["pop"]["frame"].is_u64());
    assert!(v["accel"]["ratio"].as_f64().unwrap() > 0.0);
    assert!(v["bone_drift"]["percent"].as_f64().unwrap() < 1e-6);
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 6, "{points:?}");
    for p in points {
        for k in [
            "foot",
            "kind",
            "slide_edited",
            "slide_original",
            "slide_beyond",
        ] {
            assert!(!p[k].is_null(), "{k}: {p}");
        }
        assert!(p["depth_in_contact"]["beyond"]["percent"].is_f64(), "{p}");
    }
    for k in ["pop", "slide_speed_edited", "slide_speed_original"] {
        assert_eq!(v["series"][k].as_array().unwrap().len(), frames, "{k}");
    }
    let png = std::fs::read(&plot).unwrap();
    let img = spacetime::render::decode_png(&png).unwrap();
    assert_eq!((img.width, img.height), (960, 540));
    // An existing plot is replaced only with --force.
    let o = run(&["quality", s(&walk), s(&tall), "--plot", s(&plot)]);
    assert_clean_failure(&o, "existing plot", &["quality.png", "--force"]);
    let o = run(&["quality", s(&walk), s(&tall), "--plot", s(&plot), "--force"]);
    assert_ok(&o, "--force");
    let table = text(&o.stdout);
    assert!(
        table.contains("left heel") && table.contains("right tip"),
        "{table}"
    );

    // Errors name the file.
    let missing = d.join("missing.bvh");
    let o = run(&["quality", s(&walk), s(&missing)]);
    assert_clean_failure(&o, "missing file", &["missing.bvh"]);
    let bad = d.join("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let o = run(&["quality", s(&bad), s(&walk)]);
    assert_clean_failure(&o, "bad file", &["bad.bvh"]);
    // Different frame counts: both counts named.
    let short = d.join("short.bvh");
    assert_ok(
        &run(&["convert", s(&walk), s(&short), "--frames", "0..100"]),
        "convert",
    );
    let o = run(&["quality", s(&walk), s(&short)]);
    assert_clean_failure(&o, "frame counts", &[&frames.to_string(), "100"]);
}

#[test]
fn json_edits_keep_stdout_one_document_and_terrain_uses_its_scene() {
    let d = scratch("quality-terrain");
    let walk = d.join("walk.bvh");
    let out = d.join("terrain.bvh");
    let scene = d.join("scene.json");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    let o = run(&[
        "terrain",
        s(&walk),
        "-o",
        s(&out),
        "--scene",
        s(&scene),
        "--json",
    ]);
    assert_ok(&o, "terrain --json");
    let _: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let err = text(&o.stderr);
    let line = err.lines().find(|l| l.starts_with("quality: ")).unwrap();
    // The terrain command measured against its terrain, as `quality
    // --scene` does.
    let o = run(&["quality", s(&walk), s(&out), "--scene", s(&scene), "--json"]);
    assert_ok(&o, "quality --scene");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["surface"], serde_json::Value::Bool(true));
    assert_eq!(v["summary"].as_str().unwrap(), line);
    // Without the scene the edited clip is measured against its own floor:
    // another answer for a walk over hills.
    let o = run(&["quality", s(&walk), s(&out), "--json"]);
    let v2: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v2["surface"], serde_json::Value::Bool(false));
    assert_ne!(v2["worst"], v["worst"]);
    let o = run(&["quality", s(&walk), s(&out), "--scene", s(&walk)]);
    assert_clean_failure(&o, "bad scene", &["walk.bvh"]);
}
