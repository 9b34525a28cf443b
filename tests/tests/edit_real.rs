//! Generic editing from a constraint file (`apps::edit`, docs/constraints.md)
//! on a real clip: a hand pinned over a frame range, checked with forward
//! kinematics on the BVH read back; bad files give errors that say where.
//!
//! Every check prints the numbers it is about.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::path::PathBuf;
use std::process::Command;

use glam::DVec3;
use spacetime::apps::edit::{EditSpec, edit_clip};
use spacetime::{Clip, character_height, forward_kinematics, read_bvh_file, write_bvh_file_atomic};

const WALK: &str = "bandai2_walk_normal_001.bvh";

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spacetime-edit-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load() -> Option<Clip> {
    Some(read_bvh_file(&tests::mocap_clip(WALK)?).unwrap().clip)
}

fn world(clip: &Clip, j: usize, f: usize, offset: DVec3) -> DVec3 {
    let w = forward_kinematics(
        &clip.skeleton,
        clip.motion.pose(f),
        clip.motion.frame_translations(f),
    );
    w[j].position_world + w[j].rotation_world * offset
}

#[test]
fn pinned_hand_stays_put() {
    let Some(clip) = load() else { return };
    let dir = scratch("pin");
    let sk = &clip.skeleton;
    let h = character_height(sk, Some(&clip.motion));
    let hand = sk.find("Hand_L").unwrap();
    let offset = DVec3::new(0.0, 0.0, 0.05 * h);
    // Hold the palm point where it is at frame 120, raised by 10 % of the
    // height, from frame 110 to 129.
    let (a, b) = (110, 130);
    let target = world(&clip, hand, 120, offset) + DVec3::new(0.0, 0.1 * h, 0.0);
    let json = format!(
        r#"{{
  "coarsest_spacing": 16,
  "levels": 6,
  "constraints": [
    {{"frames": [{a}, {b}], "joint": "Hand_L", "offset": [{}, {}, {}],
      "position": [{}, {}, {}]}}
  ]
}}"#,
        offset.x, offset.y, offset.z, target.x, target.y, target.z
    );
    let spec = EditSpec::from_json_str(&json, "pin.json", sk, clip.motion.len()).unwrap();
    let (out, report) = edit_clip(&clip, &spec).unwrap();
    let path = dir.join("out.bvh");
    write_bvh_file_atomic(&path, &out, false).unwrap();
    let back = read_bvh_file(&path).unwrap().clip;
    let mut worst: f64 = 0.0;
    for f in a..b {
        worst = worst.max((world(&back, hand, f, offset) - target).length() / h * 100.0);
    }
    // Far from the edit (beyond 8 coarsest spacings) nothing moves.
    let mut far: f64 = 0.0;
    for f in (0..a.saturating_sub(130)).chain(b + 130..clip.motion.len()) {
        far = far.max((world(&back, hand, f, offset) - world(&clip, hand, f, offset)).length());
    }
    let moved = (world(&clip, hand, a, offset) - target).length() / h * 100.0;
    eprintln!(
        "{WALK}: hand pinned over {a}..{b} (moved up to {moved:.1}% of h): fit {:.4}%, FK error after BVH round trip {worst:.4}% of h, far frames moved {far:.2e}",
        report.final_max_error_percent()
    );
    assert!(moved > 5.0, "the edit should ask for a change: {moved}%");
    assert!(worst < 1.0, "pinned hand off by {worst}% of the height");
    assert!(far < 1e-6 * h, "frames far from the edit moved by {far}");
}

#[test]
fn bad_files_say_where() {
    let Some(clip) = load() else { return };
    let (sk, n) = (&clip.skeleton, clip.motion.len());
    let err = |json: &str| {
        let e = EditSpec::from_json_str(json, "bad.json", sk, n)
            .unwrap_err()
            .to_string();
        eprintln!("{e}");
        e
    };
    // Malformed JSON: line and column.
    let e = err(
        "{\n  \"constraints\": [\n    {\"frame\": 3, \"joint\": \"Hand_L\" \"below_height\": 1}\n  ]\n}",
    );
    assert!(e.starts_with("bad.json:3:"), "{e}");
    // An unknown field, with its position.
    let e = err("{\"constraints\": [{\"frame\": 3, \"joint\": \"Hand_L\", \"positon\": [0,0,0]}]}");
    assert!(e.starts_with("bad.json:1:") && e.contains("positon"), "{e}");
    // Unknown joint: named, with the constraint's index.
    let e = err(
        r#"{"constraints": [{"frame": 1, "joint": "Hand_L", "below_height": 100},
        {"frame": 3, "joint": "LeftHnd", "below_height": 100}]}"#,
    );
    assert!(e.contains("constraint 1") && e.contains("'LeftHnd'"), "{e}");
    // Frames outside the clip.
    let e = err(&format!(
        r#"{{"constraints": [{{"frames": [10, {}], "joint": "Hand_L", "below_height": 100}}]}}"#,
        n + 5
    ));
    assert!(
        e.contains("constraint 0") && e.contains(&format!("0..{n}")),
        "{e}"
    );
    let e =
        err(r#"{"constraints": [{"frames": [10, 10], "joint": "Hand_L", "below_height": 100}]}"#);
    assert!(e.contains("empty"), "{e}");
    // No target, two targets, frame and frames.
    let e = err(r#"{"constraints": [{"frame": 2, "joint": "Hand_L"}]}"#);
    assert!(e.contains("exactly one") && e.contains("found 0"), "{e}");
    let e = err(
        r#"{"constraints": [{"frame": 2, "joint": "Hand_L", "below_height": 1, "position": [0,0,0]}]}"#,
    );
    assert!(e.contains("found 2"), "{e}");
    let e = err(
        r#"{"constraints": [{"frame": 2, "frames": [1, 3], "joint": "Hand_L", "below_height": 1}]}"#,
    );
    assert!(e.contains("not both"), "{e}");
    // Bad orientation, plane, weight, options.
    let e = err(
        r#"{"constraints": [{"frame": 2, "joint": "Hand_L", "orientation": {"euler_deg": [0, 0, 0], "order": "XXY"}}]}"#,
    );
    assert!(e.contains("XXY"), "{e}");
    let e = err(
        r#"{"constraints": [{"frame": 2, "joint": "Hand_L", "above_plane": {"normal": [0, 0, 0], "distance": 1}}]}"#,
    );
    assert!(e.contains("constraint 0"), "{e}");
    let e = err(
        r#"{"constraints": [{"frame": 2, "joint": "Hand_L", "below_height": 1, "weight": -1}]}"#,
    );
    assert!(e.contains("weight"), "{e}");
    let e = err(
        r#"{"levels": 0, "constraints": [{"frame": 2, "joint": "Hand_L", "below_height": 1}]}"#,
    );
    assert!(e.contains("levels"), "{e}");
    // Good orientation forms parse.
    for o in [
        r#"{"quat": [0, 0, 0, 1]}"#,
        r#"{"euler_deg": [10, 20, 30], "order": "ZXY"}"#,
    ] {
        let json = format!(
            r#"{{"constraints": [{{"frame": 2, "joint": "Hand_L", "orientation": {o}, "weight": 10, "contact": false}}]}}"#
        );
        EditSpec::from_json_str(&json, "ok.json", sk, n).unwrap();
    }
}

#[test]
fn cli_bad_constraint_file_writes_nothing() {
    let Some(bin) = tests::spacetime_binary() else {
        return;
    };
    let Some(clip) = tests::mocap_clip(WALK) else {
        return;
    };
    let dir = scratch("cli");
    let out = dir.join("out.bvh");
    let file = dir.join("c.json");
    let cases = [
        ("{\"constraints\": [\n  {\"frame\": 1,, }]}", "c.json:2:"),
        (
            r#"{"constraints": [{"frame": 1, "joint": "Nope", "below_height": 1}]}"#,
            "'Nope'",
        ),
        (
            r#"{"constraints": [{"frames": [0, 100000], "joint": "Hand_L", "below_height": 1}]}"#,
            "outside the clip",
        ),
    ];
    for (json, needle) in cases {
        std::fs::write(&file, json).unwrap();
        let o = Command::new(&bin)
            .arg("edit")
            .arg(&clip)
            .arg("--constraints")
            .arg(&file)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        eprintln!("{err}");
        assert!(!o.status.success() && err.contains(needle), "{json}: {err}");
        assert!(!out.exists(), "{json}: an output was written");
    }
    let o = Command::new(&bin)
        .arg("edit")
        .arg(&clip)
        .arg("--constraints")
        .arg(dir.join("missing.json"))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("missing.json"), "{err}");
    assert!(!out.exists());
}

/// Raising the Bandai hips over a few frames makes the fitter move the
/// root; the output keeps `joint_Root` exactly still and Hips' channels
/// carry the walk and the edit, which is still met (read back from BVH).
#[test]
fn edit_root_motion_stays_on_the_joint_that_carried_it() {
    let Some(clip) = load() else { return };
    let sk = &clip.skeleton;
    let h = character_height(sk, Some(&clip.motion));
    let hips = sk.find("Hips").unwrap();
    let (a, b) = (100, 120);
    let target = world(&clip, hips, 110, DVec3::ZERO) + DVec3::new(0.0, 0.05 * h, 0.0);
    let json = format!(
        r#"{{"levels": 6, "constraints": [
    {{"frames": [{a}, {b}], "joint": "Hips", "position": [{}, {}, {}]}}]}}"#,
        target.x, target.y, target.z
    );
    let spec = EditSpec::from_json_str(&json, "hips.json", sk, clip.motion.len()).unwrap();
    let (out, report) = edit_clip(&clip, &spec).unwrap();
    let p0 = clip.motion.pose(0);
    let kept = tests::travel_kept(&out, (p0.root_position, p0.rotations[0]), "Hips");
    let met = (world(&out, hips, 110, DVec3::ZERO) - target).length() / h * 100.0;
    println!(
        "{kept:?}; fit {:.4} %; hips off its target at frame 110 by {met:.4} % of h",
        report.final_max_error_percent()
    );
    assert!(kept.root_drift_percent < 1e-4, "the root moved: {kept:?}");
    assert!(kept.root_turn_degrees < 1e-4, "the root turned: {kept:?}");
    assert_eq!(kept.detected, "Hips");
    assert!((kept.channel_travel - kept.world_travel).abs() < 1e-6 * h);
    assert!(kept.world_travel > 900.0, "{kept:?}");
    assert!(met < 1.0, "the edit is not met: {met} % of h");
}

/// The browser editor's export ([`Session::edited_clip`], what `GET
/// /api/sessions/{s}/export` writes) keeps the Bandai root still too: a
/// pin that raises the hips is met with the travel on Hips' channels.
#[test]
fn editor_export_root_motion_stays_on_the_joint_that_carried_it() {
    use spacetime::editor::{EditorClip, EditorOptions, PinSpec, Session};
    let Some(clip) = load() else { return };
    let h = character_height(&clip.skeleton, Some(&clip.motion));
    let hips = clip.skeleton.find("Hips").unwrap();
    let target = world(&clip, hips, 110, DVec3::ZERO) + DVec3::new(0.0, 0.05 * h, 0.0);
    let p0 = clip.motion.pose(0).clone();
    let opened = std::sync::Arc::new(EditorClip::new(WALK, clip).unwrap());
    let mut session = Session::new(opened, EditorOptions::default()).unwrap();
    session
        .add_pin(PinSpec {
            joint: hips,
            first: 105,
            last: 115,
            position: Some(target),
            orientation: None,
        })
        .unwrap();
    let out = session.edited_clip();
    let kept = tests::travel_kept(&out, (p0.root_position, p0.rotations[0]), "Hips");
    let met = (world(&out, hips, 110, DVec3::ZERO) - target).length() / h * 100.0;
    println!("{kept:?}; hips off its target at frame 110 by {met:.4} % of h");
    assert!(kept.root_drift_percent < 1e-4, "the root moved: {kept:?}");
    assert!(kept.root_turn_degrees < 1e-4, "the root turned: {kept:?}");
    assert_eq!(kept.detected, "Hips");
    assert!((kept.channel_travel - kept.world_travel).abs() < 1e-6 * h);
    assert!(met < 1.0, "the pin is not met: {met} % of h");
}
