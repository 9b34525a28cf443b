//! The `spacetime` binary as a user runs it: outputs, refusals, errors.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use common::{kill_after, run, s, scratch, text};

#[test]
fn example_refuses_to_overwrite_without_force() {
    let d = scratch("example");
    let out = d.join("walk.bvh");
    let o = run(&["example", "-o", s(&out)]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let before = std::fs::read(&out).unwrap();
    std::fs::write(&out, b"not a bvh").unwrap();
    let o = run(&["example", "-o", s(&out)]);
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(err.contains("walk.bvh") && err.contains("--force"), "{err}");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        b"not a bvh",
        "refused write changed the file"
    );
    let o = run(&["example", "-o", s(&out), "--force"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(
        std::fs::read(&out).unwrap(),
        before,
        "the example is deterministic"
    );
    // No temporary files are left behind.
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
}

#[test]
fn info_json_describes_the_example() {
    let d = scratch("info");
    let walk = d.join("walk.bvh");
    assert!(run(&["example", "-o", s(&walk)]).status.success());
    let o = run(&["info", s(&walk), "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let clip = spacetime::read_bvh_file(&walk).unwrap().clip;
    assert_eq!(v["frames"].as_u64().unwrap() as usize, clip.motion.len());
    assert_eq!(v["joints"].as_array().unwrap().len(), clip.skeleton.len());
    assert!(
        v["humanoid"]["missing"].as_array().unwrap().is_empty(),
        "{}",
        v["humanoid"]
    );
    let h = v["height"].as_f64().unwrap();
    assert!((h - spacetime::character_height(&clip.skeleton, Some(&clip.motion))).abs() < 1e-9);
    for foot in ["left", "right"] {
        assert!(
            v["contacts"][foot]["foot"].as_array().unwrap().len() >= 3,
            "{foot}: {}",
            v["contacts"]
        );
        // The foot model: the heel first, every point's contacts inside
        // the foot's, and the same as the library's.
        let points = v["contacts"][foot]["points"].as_array().unwrap();
        assert_eq!(points[0]["kind"], "heel", "{foot}: {points:?}");
        assert!(points.len() >= 2, "{foot}: {points:?}");
        let iv = |x: &serde_json::Value| -> Vec<(u64, u64)> {
            x.as_array()
                .unwrap()
                .iter()
                .map(|r| (r[0].as_u64().unwrap(), r[1].as_u64().unwrap()))
                .collect()
        };
        let feet = iv(&v["contacts"][foot]["foot"]);
        let map = spacetime::HumanoidMap::detect(&clip.skeleton);
        let lib = spacetime::detect_contacts(
            &clip.skeleton,
            &clip.motion,
            &map,
            &spacetime::ContactOptions::default(),
        )
        .unwrap();
        let side = if foot == "left" {
            spacetime::Foot::Left
        } else {
            spacetime::Foot::Right
        };
        for (p, q) in points.iter().zip(&lib.foot(side).points) {
            assert_eq!(p["kind"], q.kind.name());
            let pi = iv(&p["intervals"]);
            let want: Vec<(u64, u64)> = q
                .intervals
                .iter()
                .map(|r| (r.start as u64, r.end as u64))
                .collect();
            assert_eq!(pi, want, "{foot} {}", q.kind.name());
            for (a, b) in pi {
                assert!(
                    feet.iter().any(|&(fa, fb)| fa <= a && b <= fb),
                    "{foot} {}: {a}..{b} outside {feet:?}",
                    q.kind.name()
                );
            }
        }
        assert_eq!(points.len(), lib.foot(side).points.len());
    }
}

#[test]
fn positions_json_matches_library_forward_kinematics() {
    let d = scratch("positions");
    let walk = d.join("walk.bvh");
    assert!(run(&["example", "-o", s(&walk)]).status.success());
    let o = run(&["positions", s(&walk), "--frames", "0,-1,5..7", "--json"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let clip = spacetime::read_bvh_file(&walk).unwrap().clip;
    let last = clip.motion.len() - 1;
    let frames = v["positions"].as_object().unwrap();
    let mut keys: Vec<usize> = frames.keys().map(|k| k.parse().unwrap()).collect();
    keys.sort_unstable();
    assert_eq!(keys, vec![0, 5, 6, last]);
    for f in keys {
        let w = spacetime::forward_kinematics(
            &clip.skeleton,
            clip.motion.pose(f),
            clip.motion.frame_translations(f),
        );
        for (i, j) in clip.skeleton.joints().iter().enumerate() {
            let p = &frames[&f.to_string()][&j.name];
            for (k, c) in w[i].position_world.to_array().iter().enumerate() {
                assert!(
                    (p[k].as_f64().unwrap() - c).abs() < 1e-9,
                    "frame {f} joint {}",
                    j.name
                );
            }
            if j.end_site.is_some() {
                assert!(
                    frames[&f.to_string()]
                        .get(format!("{}_end", j.name))
                        .is_some()
                );
            }
        }
    }
    // CSV: a header and one row per frame, 3 numbers per column.
    let o = run(&["positions", s(&walk), "--frames", "2..4"]);
    let csv = text(&o.stdout);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    assert_eq!(lines[0].split(',').count(), lines[1].split(',').count());
    assert!(lines[1].starts_with("2,"));
    let o = run(&["positions", s(&walk), "--frames", "0,99999"]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("99999"), "{}", text(&o.stderr));
}

#[test]
fn convert_cuts_resamples_and_never_writes_onto_its_input() {
    let d = scratch("convert");
    let walk = d.join("walk.bvh");
    assert!(run(&["example", "-o", s(&walk)]).status.success());
    let original = std::fs::read(&walk).unwrap();
    let o = run(&["convert", s(&walk), s(&walk), "--force"]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("input"), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&walk).unwrap(), original);

    let cut = d.join("cut.bvh");
    let o = run(&[
        "convert",
        s(&walk),
        s(&cut),
        "--frames",
        "10..30",
        "--fps",
        "30",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let src = spacetime::read_bvh_file(&walk).unwrap().clip;
    let c = spacetime::read_bvh_file(&cut).unwrap().clip;
    assert_eq!(c.motion.len(), 10, "20 frames at 60 fps become 10 at 30");
    assert!((c.motion.fps() - 30.0).abs() < 1e-3);
    let ws = spacetime::forward_kinematics(&src.skeleton, src.motion.pose(12), &[]);
    let wc = spacetime::forward_kinematics(&c.skeleton, c.motion.pose(1), &[]);
    let h = spacetime::character_height(&src.skeleton, None);
    for (a, b) in ws.iter().zip(&wc) {
        assert!((a.position_world - b.position_world).length() < 1e-6 * h);
    }
    for (args, needle) in [
        (vec!["--frames", "30..10"], "30..10"),
        (vec!["--frames", "0..100000"], "100000"),
        (vec!["--fps", "-5"], "-5"),
    ] {
        let out = d.join("bad.bvh");
        let mut a = vec!["convert", s(&walk), s(&out)];
        a.extend(args);
        let o = run(&a);
        assert!(!o.status.success());
        assert!(text(&o.stderr).contains(needle), "{}", text(&o.stderr));
        assert!(!out.exists(), "no output on error");
    }
}

#[test]
fn bad_input_names_file_and_line_and_writes_nothing() {
    let d = scratch("bad");
    let bad = d.join("broken.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 zero\n}\n").unwrap();
    let out = d.join("out.bvh");
    for cmd in [vec!["info", s(&bad)], vec!["convert", s(&bad), s(&out)]] {
        let o = run(&cmd);
        assert!(!o.status.success());
        let e = text(&o.stderr);
        assert!(e.contains("broken.bvh:4:"), "{e}");
        assert!(!out.exists());
    }
    let o = run(&["info", s(&d.join("missing.bvh"))]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("missing.bvh"));
}

#[test]
fn demo_writes_its_clips_and_pictures_and_refuses_to_overwrite() {
    let d = scratch("demo");
    let o = run(&["demo", "-o", s(&d), "--gif"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // The steps are numbered 1, 2, 3, … once each.
    let steps: Vec<usize> = text(&o.stdout)
        .lines()
        .filter_map(|l| l.split_once(". ")?.0.parse().ok())
        .collect();
    assert_eq!(
        steps,
        (1..=steps.len()).collect::<Vec<_>>(),
        "{}",
        text(&o.stdout)
    );
    assert_eq!(steps.len(), 7, "{}", text(&o.stdout));
    for name in ["walk.bvh", "retargeted.bvh", "terrain.bvh"] {
        let clip = spacetime::read_bvh_file(d.join(name)).unwrap().clip;
        assert!(clip.motion.len() > 100, "{name}");
    }
    let walk = spacetime::read_bvh_file(d.join("walk.bvh")).unwrap().clip;
    let long = spacetime::read_bvh_file(d.join("retargeted.bvh"))
        .unwrap()
        .clip;
    let (hw, hl) = (
        spacetime::character_height(&walk.skeleton, Some(&walk.motion)),
        spacetime::character_height(&long.skeleton, Some(&long.motion)),
    );
    assert!(
        hl > 1.05 * hw,
        "retargeted to longer legs: height {hl} vs {hw}"
    );
    for name in ["demo.png", "demo_perspective.png", "errors.png"] {
        let bytes = std::fs::read(d.join(name)).unwrap();
        let img = spacetime::render::decode_png(&bytes).unwrap();
        assert!(img.width > 100 && img.height > 100, "{name}");
    }
    let scene = std::fs::read_to_string(d.join("scene.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&scene).unwrap();
    assert_eq!(v["doorways"].as_array().unwrap().len(), 1);
    let o = run(&["demo", "-o", s(&d)]);
    assert!(
        !o.status.success(),
        "a second run without --force must refuse"
    );
    assert!(run(&["demo", "-o", s(&d), "--force"]).status.success());
}

/// Killing the process while it writes a large output never leaves a
/// partial file: the previous output stays intact until the new one is
/// complete and renamed into place.
#[test]
fn an_interrupted_write_leaves_the_previous_output_intact() {
    let d = scratch("interrupt");
    // A large clip (about 30,000 frames), made by the library.
    let big =
        spacetime::example_walk_with(&spacetime::ExampleWalkOptions::default().steps(900)).unwrap();
    let input = d.join("big.bvh");
    spacetime::write_bvh_file_atomic(&input, &big, false).unwrap();
    let out = d.join("out.bvh");
    let previous = b"previous contents\n".to_vec();
    let mut saw_old = 0;
    let mut saw_new = 0;
    let mut mid_write = 0;
    for delay_ms in [5u64, 20, 50, 100, 200, 400, 800, 1600] {
        std::fs::write(&out, &previous).unwrap();
        kill_after(&["convert", s(&input), s(&out), "--force"], delay_ms);
        // A temporary file left behind means the kill landed mid-write.
        for e in std::fs::read_dir(&d).unwrap().filter_map(Result::ok) {
            if e.file_name().to_string_lossy().ends_with(".tmp") {
                mid_write += 1;
                std::fs::remove_file(e.path()).unwrap();
            }
        }
        let now = std::fs::read(&out).unwrap();
        if now == previous {
            saw_old += 1;
        } else {
            // Not the old file: then it must be the whole new one.
            let clip = spacetime::read_bvh_str(std::str::from_utf8(&now).unwrap())
                .unwrap_or_else(|e| {
                    panic!("after a kill at {delay_ms} ms the output is partial: {e}")
                })
                .clip;
            assert_eq!(clip.motion.len(), big.motion.len(), "kill at {delay_ms} ms");
            saw_new += 1;
        }
    }
    // The kills must have hit the write at least once, or the test proves nothing.
    assert!(
        saw_old > 0,
        "no kill landed before the rename (old {saw_old}, new {saw_new})"
    );
    eprintln!(
        "interrupted writes: previous file kept {saw_old}× ({mid_write} kills mid-write), complete new file {saw_new}×"
    );
}

#[test]
fn zero_levels_is_refused_naming_the_flag_and_writes_nothing() {
    let d = scratch("levels");
    let input = d.join("walk.bvh");
    assert!(run(&["example", "-o", s(&input)]).status.success());
    for cmd in [
        vec!["morph", s(&input), "--keys", "legs=0:1.0"],
        vec!["retarget", s(&input), "--scale", "legs=1.2"],
        vec!["terrain", s(&input)],
    ] {
        let out = d.join(format!("{}.bvh", cmd[0]));
        let mut args = cmd.clone();
        args.extend(["--levels", "0", "-o", s(&out)]);
        let o = run(&args);
        assert!(!o.status.success(), "{args:?}");
        assert!(
            text(&o.stderr).contains("--levels"),
            "{args:?}: {}",
            text(&o.stderr)
        );
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}

/// `spacetime bench --only-terrain --runs 1 --json` with `extra`, parsed.
fn bench_json(extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["bench", "--only-terrain", "--runs", "1", "--json"];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn bench_json_has_the_table_1_fields_and_an_interleaved_baseline() {
    let v = bench_json(&["--baseline-runs", "2"]);
    let sc = &v["scenarios"].as_array().unwrap()[0];
    assert_eq!(sc["name"], "walk on rough terrain");
    let frames = sc["frames"].as_u64().unwrap();
    assert!(frames >= 400, "{frames} frames");
    assert!(sc["constraints"].as_u64().unwrap() > sc["constrained_frames"].as_u64().unwrap());
    assert!(sc["reduced_parameters"].as_u64().unwrap() < sc["parameters"].as_u64().unwrap());
    assert!(sc["preprocessing_seconds"].as_f64().unwrap() >= 0.0);
    let levels = sc["levels"].as_array().unwrap();
    let spacings: Vec<f64> = levels
        .iter()
        .map(|l| l["frames_per_knot"].as_f64().unwrap())
        .collect();
    assert_eq!(spacings, [16.0, 8.0, 4.0, 2.0]);
    let errors: Vec<f64> = levels
        .iter()
        .map(|l| l["max_error_percent"].as_f64().unwrap())
        .collect();
    assert!(errors.windows(2).all(|w| w[1] < w[0]), "{errors:?}");
    for l in levels {
        assert!(l["seconds"].as_f64().unwrap() > 0.0);
        assert!(
            l["mean_error_percent"].as_f64().unwrap() <= l["max_error_percent"].as_f64().unwrap()
        );
        assert!(l["max_error_frame"].as_u64().unwrap() < frames);
    }
    let b = &sc["baselines"].as_array().unwrap()[0];
    assert_eq!(b["runs"], 2);
    assert_eq!(b["reached_target"], true);
    assert!(b["max_error_percent"].as_f64().unwrap() <= errors[3]);
    let (secs, hier) = (
        b["seconds"].as_f64().unwrap(),
        b["hierarchical_seconds"].as_f64().unwrap(),
    );
    assert!(secs > 0.0 && hier > 0.0);
    assert!((b["ratio"].as_f64().unwrap() - secs / hier).abs() < 1e-9 * (secs / hier));
    // A baseline stopped by its time limit runs once, and says so.
    let v = bench_json(&["--baseline-runs", "3", "--baseline-seconds", "0.001"]);
    let b = &v["scenarios"][0]["baselines"][0];
    assert_eq!(b["reached_target"], false, "{b}");
    assert_eq!(b["runs"], 1, "{b}");
    assert!(b["max_error_percent"].as_f64().unwrap() > errors[3], "{b}");
    // Bad input: a clear error naming the option.
    let o = run(&["bench", "--amplitude=-1"]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("--amplitude"),
        "{}",
        text(&o.stderr)
    );
}
