//! A 300-joint rig (the example figure grown with fingers, a tail and
//! hair by `spacetime example --joints 300`) through info, convert,
//! retarget and terrain; every output reads back with the rig intact and
//! round-trips through the writer unchanged. The timing study of the same
//! commands at up to 100,000 frames is `scripts/scale.sh` (docs/scale.md).
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::path::Path;

use common::{assert_ok, run, s, scratch};
use spacetime::{Clip, HumanoidMap, read_bvh_file, read_bvh_str, write_bvh};

const JOINTS: usize = 300;
const FRAMES: usize = 240;

/// Reads `path`, checks it is the rig (same joint names and parents as
/// `rig`, `frames` frames, finite), and that writing it and reading it
/// back gives the same clip and the same text again.
fn check_output(path: &Path, rig: &Clip, frames: usize) -> Clip {
    let what = path.display();
    let text1 = std::fs::read_to_string(path).unwrap();
    let clip = read_bvh_str(&text1)
        .unwrap_or_else(|e| panic!("{what}: {e}"))
        .clip;
    assert_eq!(clip.skeleton.len(), rig.skeleton.len(), "{what}");
    for (a, b) in clip.skeleton.joints().iter().zip(rig.skeleton.joints()) {
        assert_eq!(a.name, b.name, "{what}");
        assert_eq!(a.parent, b.parent, "{what}: {}", a.name);
        assert_eq!(
            a.end_site.is_some(),
            b.end_site.is_some(),
            "{what}: {}",
            a.name
        );
    }
    assert_eq!(clip.motion.len(), frames, "{what}");
    assert!(clip.motion.poses().iter().all(spacetime::Pose::is_finite));
    let mut again = Vec::new();
    write_bvh(&mut again, &clip).unwrap();
    let text2 = String::from_utf8(again).unwrap();
    let back = read_bvh_str(&text2).unwrap().clip;
    assert_eq!(back.skeleton, clip.skeleton, "{what}");
    for (p, q) in back.motion.poses().iter().zip(clip.motion.poses()) {
        assert!(p.root_position.distance(q.root_position) < 1e-6, "{what}");
        for (a, b) in p.rotations.iter().zip(&q.rotations) {
            assert!(a.angle_between(*b) < 1e-6, "{what}");
        }
    }
    let mut third = Vec::new();
    write_bvh(&mut third, &back).unwrap();
    assert!(
        third == text2.as_bytes(),
        "{what}: writing the read-back clip changes the text"
    );
    clip
}

#[test]
fn a_300_joint_rig_goes_through_info_convert_retarget_and_terrain() {
    let d = scratch("big-rig");
    let rig_path = d.join("rig.bvh");
    let frames = FRAMES.to_string();
    let joints = JOINTS.to_string();
    assert_ok(
        &run(&[
            "example",
            "-o",
            s(&rig_path),
            "--joints",
            &joints,
            "--frames",
            &frames,
        ]),
        "example --joints 300",
    );
    let rig = read_bvh_file(&rig_path).unwrap().clip;
    assert_eq!(rig.skeleton.len(), JOINTS);
    assert_eq!(rig.motion.len(), FRAMES);
    check_output(&rig_path, &rig, FRAMES);

    // info: the whole rig, a complete humanoid, foot contacts.
    let o = run(&["info", s(&rig_path), "--json"]);
    assert_ok(&o, "info");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["joints"].as_array().unwrap().len(), JOINTS);
    assert_eq!(v["frames"].as_u64().unwrap() as usize, FRAMES);
    assert!(
        v["humanoid"]["missing"].as_array().unwrap().is_empty(),
        "{}",
        v["humanoid"]
    );
    for foot in ["left", "right"] {
        assert!(
            v["contacts"][foot]["foot"].as_array().unwrap().len() >= 3,
            "{foot}: {}",
            v["contacts"]
        );
    }

    // convert: a cut and a resample keep the rig.
    let cut = d.join("cut.bvh");
    assert_ok(
        &run(&["convert", s(&rig_path), s(&cut), "--frames", "20..220"]),
        "convert --frames",
    );
    let c = check_output(&cut, &rig, 200);
    assert_eq!(c.motion.pose(0), rig.motion.pose(20));
    let slow = d.join("slow.bvh");
    assert_ok(
        &run(&["convert", s(&rig_path), s(&slow), "--fps", "30"]),
        "convert --fps",
    );
    check_output(&slow, &rig, FRAMES.div_ceil(2));

    // retarget by part scales, and from the plain figure onto the rig.
    let longer = d.join("longer.bvh");
    let o = run(&[
        "retarget",
        s(&rig_path),
        "--scale",
        "legs=1.2,arms=0.9",
        "-o",
        s(&longer),
        "--json",
    ]);
    assert_ok(&o, "retarget --scale");
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(r["height"].as_f64().unwrap() > r["source_height"].as_f64().unwrap());
    check_output(&longer, &rig, FRAMES);
    let plain = d.join("plain.bvh");
    assert_ok(
        &run(&["example", "-o", s(&plain), "--frames", &frames]),
        "example",
    );
    let onto = d.join("onto_rig.bvh");
    let o = run(&[
        "retarget",
        s(&plain),
        "--target",
        s(&rig_path),
        "-o",
        s(&onto),
        "--json",
    ]);
    assert_ok(&o, "retarget --target rig");
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["matched"].as_array().unwrap().len(), 21, "{r}");
    assert_eq!(
        r["unmatched_target"].as_array().unwrap().len(),
        JOINTS - 21,
        "{r}"
    );
    check_output(&onto, &rig, FRAMES);

    // terrain: the rig walks over rough ground; the feet follow it.
    let rough = d.join("rough.bvh");
    let o = run(&["terrain", s(&rig_path), "-o", s(&rough), "--json"]);
    assert_ok(&o, "terrain");
    let t: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(t["contacts"].as_array().unwrap().len() >= 6, "{t}");
    let final_error = t["fit"]["levels"].as_array().unwrap().last().unwrap()["max_error_percent"]
        .as_f64()
        .unwrap();
    assert!(
        final_error < 1.0,
        "terrain max error {final_error} % of height"
    );
    let walked = check_output(&rough, &rig, FRAMES);
    let map = HumanoidMap::detect(&walked.skeleton);
    assert!(map.missing().is_empty(), "{:?}", map.missing());
    // The edit moved the body: the output is not the input.
    assert_ne!(walked.motion, rig.motion);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn example_size_options_are_checked() {
    let d = scratch("big-rig-options");
    let out = d.join("x.bvh");
    for (args, needle) in [
        (vec!["--joints", "20"], "--joints 20"),
        (vec!["--joints", "1000000"], "--joints 1000000"),
        (vec!["--frames", "0"], "--frames"),
        (vec!["--frames", "10000000"], "--frames 10000000: at most"),
        (vec!["--fps", "0"], "--fps 0"),
    ] {
        let mut a = vec!["example", "-o", s(&out)];
        a.extend(&args);
        common::assert_usage_error(&run(&a), &a.join(" "), &[needle]);
        assert!(!out.exists());
    }
    // Exactly the frames asked for, at any rate.
    for (frames, fps) in [("1", "60"), ("2", "60"), ("34", "60"), ("1001", "24")] {
        let o = run(&[
            "example",
            "-o",
            s(&out),
            "--frames",
            frames,
            "--fps",
            fps,
            "--force",
        ]);
        assert_ok(&o, frames);
        let clip = read_bvh_file(&out).unwrap().clip;
        assert_eq!(clip.motion.len().to_string(), frames);
        assert!((clip.motion.fps() - fps.parse::<f64>().unwrap()).abs() < 1e-6);
    }
    let _ = std::fs::remove_dir_all(&d);
}
