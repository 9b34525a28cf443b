//! The files part of #22, through the binary: extreme requests are clear
//! errors that leave nothing behind, the tools never write a file their
//! own reader refuses, `positions` keeps every joint in well-formed CSV
//! and JSON, messages never print a file's control bytes, a dangling link
//! output gets its target created, and a deep file answers quickly.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{assert_clean_failure, assert_ok, bin, listing, run, s, scratch, text};

/// The example walk (265 frames, 21 joints, 66 channels) in `d`, as path
/// and text.
fn walk(d: &Path) -> (PathBuf, String) {
    let p = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&p)]), "example");
    let t = std::fs::read_to_string(&p).unwrap();
    (p, t)
}

/// `--fps 3e7` aborted at 8.6e7 frames and `--fps 1e6` ran past 60 s at
/// 3 GB, leaving a 524 MB temporary file when stopped; `--fps 1e-13`
/// wrote `Frame Time: 10000000000000`, which the reader refuses. Each is
/// now an error before anything is allocated or written: the folder holds
/// only the input.
#[test]
fn convert_fps_extremes_are_clear_errors_and_leave_no_temporary_file() {
    let d = scratch("limits-fps");
    let (walk, _) = walk(&d);
    let out = d.join("o.bvh");
    for (fps, needles) in [
        ("3e7", &["--fps", "132000001 frames", "50000000"][..]),
        ("1e6", &["--fps", "4400001 frames", "50000000"][..]),
        ("1e-13", &["--fps", "frame time", "1e-12 to 1e12"][..]),
    ] {
        let t0 = Instant::now();
        let o = run(&["convert", s(&walk), s(&out), "--fps", fps]);
        assert_clean_failure(&o, &format!("--fps {fps}"), needles);
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "--fps {fps}: {:?}",
            t0.elapsed()
        );
        assert_eq!(listing(&d), ["walk.bvh"], "--fps {fps}");
    }
    // The extremes that fit are written and read back.
    for fps in ["1e5", "1e-12"] {
        assert_ok(
            &run(&["convert", s(&walk), s(&out), "--fps", fps, "--force"]),
            fps,
        );
        assert_ok(&run(&["info", s(&out)]), "info of the resampled clip");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// An edit with a goal 10¹² away wrote a root at 1005175918229.78, which
/// `info` refused. Now the write is refused, naming the frame, the joint
/// and the value, and nothing is written; a goal beyond 10¹² is refused
/// with the constraint in words (no Debug structure).
#[test]
fn edit_with_a_1e12_goal_is_refused_not_written_unreadable() {
    let d = scratch("limits-edit");
    let (walk, _) = walk(&d);
    let out = d.join("e.bvh");
    let c = d.join("c.json");
    std::fs::write(
        &c,
        r#"{"constraints": [{"frames": [50, 200], "joint": "LeftFoot", "position": [1e12, 0, 0]}]}"#,
    )
    .unwrap();
    let o = run(&["edit", s(&walk), "--constraints", s(&c), "-o", s(&out)]);
    assert_clean_failure(&o, "edit", &["frame", "'Hips'", "x position at", "±1e12"]);
    assert_eq!(listing(&d), ["c.json", "walk.bvh"]);
    std::fs::write(
        &c,
        r#"{"constraints": [{"frame": 100, "joint": "Hips", "position": [1e13, 90, 0]}]}"#,
    )
    .unwrap();
    let o = run(&["edit", s(&walk), "--constraints", s(&c), "-o", s(&out)]);
    assert_clean_failure(
        &o,
        "edit 1e13",
        &["constraint 0", "position constraint on joint 0"],
    );
    let err = text(&o.stderr);
    assert!(!err.contains("BodyPoint") && !err.contains("{ "), "{err}");
    assert_eq!(listing(&d), ["c.json", "walk.bvh"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// The fields of one CSV record (RFC 4180: a quoted field may hold commas,
/// doubled quotes and line ends), parsed independently of the writer.
fn csv_records(text: &str) -> Vec<Vec<String>> {
    let mut records = Vec::new();
    let mut record = Vec::new();
    let mut field = String::new();
    let mut chars = text.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() => quoted = true,
            (false, ',') => record.push(std::mem::take(&mut field)),
            (false, '\n') => {
                record.push(std::mem::take(&mut field));
                records.push(std::mem::take(&mut record));
            }
            (false, c) => field.push(c),
        }
    }
    assert!(!quoted, "an unterminated quoted field");
    if !field.is_empty() || !record.is_empty() {
        record.push(field);
        records.push(record);
    }
    records
}

/// A joint named `Head_end` beside Head's End Site gave two `Head_end`
/// columns (and `--json` dropped one); a comma in a name shifted the CSV's
/// columns. Every row has the header's field count, the names are
/// unique, and the JSON has every joint and End Site at every frame.
#[test]
fn positions_csv_and_json_keep_every_joint() {
    let d = scratch("limits-positions");
    let (_, walk) = walk(&d);
    let odd = walk
        .replace("JOINT LeftHand", "JOINT Head_end")
        .replace("JOINT RightHand", "JOINT Right,\"Hand\"");
    assert_ne!(odd, walk);
    let clip = d.join("odd.bvh");
    std::fs::write(&clip, &odd).unwrap();
    let read = spacetime::read_bvh_file(&clip).unwrap().clip;
    let sk = &read.skeleton;
    let points = sk.len() + sk.joints().iter().filter(|j| j.end_site.is_some()).count();

    let o = run(&["positions", s(&clip), "--frames", "0,10..13"]);
    assert_ok(&o, "positions");
    let records = csv_records(&text(&o.stdout));
    let header = &records[0];
    assert_eq!(header.len(), 2 + 3 * points);
    assert_eq!(records.len(), 1 + 4);
    for (k, r) in records.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "row {k}: {r:?}");
    }
    let unique: std::collections::HashSet<&String> = header.iter().collect();
    assert_eq!(unique.len(), header.len(), "{header:?}");
    for name in ["Head_end.x", "Head_end~2.y", "Right,\"Hand\".z"] {
        assert!(header.iter().any(|h| h == name), "{name} not in {header:?}");
    }
    for r in &records[1..] {
        assert!(
            r[2..]
                .iter()
                .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)),
            "{r:?}"
        );
    }

    let o = run(&["positions", s(&clip), "--json", "--frames", "0,5"]);
    assert_ok(&o, "positions --json");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for f in ["0", "5"] {
        let frame = v["positions"][f].as_object().unwrap();
        assert_eq!(frame.len(), points, "frame {f}");
        assert!(frame.contains_key("Head_end") && frame.contains_key("Head_end~2"));
        assert!(frame.contains_key("Right,\"Hand\""));
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// An ESC sequence in a joint name (or any token) reached the terminal;
/// now standard error carries `\x1b`, never the byte.
#[test]
fn control_bytes_from_a_file_are_escaped_on_standard_error() {
    let d = scratch("limits-esc");
    let (_, walk) = walk(&d);
    let bad = d.join("esc.bvh");
    std::fs::write(
        &bad,
        walk.replace("JOINT Neck", "JOINT Ne\u{1b}[31mck\u{7}"),
    )
    .unwrap();
    let o = run(&["info", s(&bad)]);
    assert_clean_failure(&o, "info", &["Ne\\x1b[31mck\\x07", "control character"]);
    assert!(
        !o.stderr.iter().any(|&b| b < 0x20 && b != b'\n'),
        "{:?}",
        text(&o.stderr)
    );
    let cr = d.join("cr.bvh");
    std::fs::write(&cr, walk.replace('\n', "\r")).unwrap();
    let o = run(&["info", s(&cr)]);
    assert_clean_failure(&o, "info of a CR-only file", &["CR alone"]);
    assert!(
        o.stderr.len() < 400,
        "{} bytes: {}",
        o.stderr.len(),
        text(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// A dangling symbolic link as the output was replaced by a regular file;
/// now the link stays and its target is created (without `--force`:
/// nothing is replaced), then replaced with `--force`.
#[cfg(unix)]
#[test]
fn a_dangling_link_output_creates_its_target() {
    let d = scratch("limits-link");
    let (walk, _) = walk(&d);
    std::fs::create_dir_all(d.join("clips")).unwrap();
    let link = d.join("out.bvh");
    std::os::unix::fs::symlink("clips/new.bvh", &link).unwrap();
    assert_ok(
        &run(&["convert", s(&walk), s(&link), "--frames", "0..10"]),
        "convert",
    );
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let target = d.join("clips/new.bvh");
    let first = spacetime::read_bvh_file(&target).unwrap().clip;
    assert_eq!(first.motion.len(), 10);
    let o = run(&["convert", s(&walk), s(&link), "--frames", "0..20"]);
    assert_clean_failure(&o, "convert onto the linked file", &["--force"]);
    assert_ok(
        &run(&[
            "convert",
            s(&walk),
            s(&link),
            "--frames",
            "0..20",
            "--force",
        ]),
        "convert --force",
    );
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(
        spacetime::read_bvh_file(&target).unwrap().clip.motion.len(),
        20
    );
    assert_eq!(listing(&d), ["clips", "out.bvh", "walk.bvh"]);
    assert_eq!(listing(&d.join("clips")), ["new.bvh"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// The issue's 2.8 MB file nested 100,000 deep kept `info`, `retarget`
/// and `terrain` busy past 60 s. Each answers within 2 s now (asserted:
/// 10 s, for a loaded machine; the times are printed): the reader refuses
/// nesting beyond 10,000, and a file at the cap is described quickly.
#[test]
fn deep_nesting_100000_answers_in_under_2_s() {
    let d = scratch("limits-deep");
    let chain = tests::deep_chain_bvh;
    let deep = d.join("deep.bvh");
    std::fs::write(&deep, chain(100_000)).unwrap();
    let at_cap = d.join("cap.bvh");
    std::fs::write(&at_cap, chain(10_000)).unwrap();
    let out = d.join("out.bvh");
    let mut times = Vec::new();
    for args in [
        vec!["info", s(&deep)],
        vec!["retarget", s(&deep), "--scale", "legs=1.1", "-o", s(&out)],
        vec!["terrain", s(&deep), "-o", s(&out)],
    ] {
        let t0 = Instant::now();
        let o = run(&args);
        times.push((args[0], "100,000", t0.elapsed()));
        assert_clean_failure(&o, args[0], &["deep.bvh:40002:1", "deeper than 10000"]);
    }
    let t0 = Instant::now();
    assert_ok(&run(&["info", s(&at_cap)]), "info at the cap");
    times.push(("info", "10,000", t0.elapsed()));
    let t0 = Instant::now();
    assert_ok(
        &run(&["convert", s(&at_cap), s(&out)]),
        "convert at the cap",
    );
    times.push(("convert", "10,000", t0.elapsed()));
    let written = std::fs::metadata(&out).unwrap().len();
    assert!(
        written < 2_000_000,
        "{written} bytes (one tab per level: 250 MB)"
    );
    for (what, depth, t) in &times {
        eprintln!("{what} at depth {depth}: {:.3} s", t.as_secs_f64());
        assert!(
            *t < Duration::from_secs(10),
            "{what} at depth {depth}: {t:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `serve` loaded a clip whose every session then failed with 400 (its
/// feet stand beyond the ±10¹² a constraint holds). Now the server makes
/// a session before it starts and refuses the clip with that message.
#[test]
fn serve_refuses_a_clip_whose_sessions_would_fail() {
    let d = scratch("limits-serve");
    let (_, walk) = walk(&d);
    // The root 2 units short of 10¹² along x: its channels are readable,
    // a foot's hold goal is not.
    let mut far = String::new();
    let mut data = false;
    for line in walk.lines() {
        if data && !line.trim().is_empty() {
            let mut v: Vec<String> = line.split(' ').map(str::to_owned).collect();
            v[0] = format!("{}", v[0].parse::<f64>().unwrap() + 1e12 - 2.0);
            far.push_str(&v.join(" "));
        } else {
            far.push_str(line);
        }
        far.push('\n');
        data |= line.starts_with("Frame Time");
    }
    let clip = d.join("far.bvh");
    std::fs::write(&clip, far).unwrap();
    let mut child = bin()
        .args(["serve", s(&clip), "--port", "0"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("serve started on a clip whose sessions fail");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    assert_clean_failure(&o, "serve", &["far.bvh", "cannot make a session", "±1e12"]);
    let _ = std::fs::remove_dir_all(&d);
}
