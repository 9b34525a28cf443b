//! `--batch` over a folder of a few hundred real clips with broken files
//! among them: the run keeps going past every bad file, reports each by
//! name with the reason, writes every good output and exits 1.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{listing, mocap_dir, s, scratch, text};
use spacetime::{Clip, read_bvh_file, write_bvh, write_bvh_file_atomic};
use tests::Rng;

/// Frames per slice: short, so a few hundred clips stay quick.
const SLICE: usize = 48;

/// Writes `per_clip` evenly spaced slices of every real clip into `dir`
/// (at most `limit` clips, from the ones `keep` accepts); returns the
/// slice names with their frame counts and joint names.
fn write_slices(
    mocap: &Path,
    dir: &Path,
    per_clip: usize,
    keep: impl Fn(&str) -> bool,
) -> BTreeMap<String, (usize, Vec<String>)> {
    let mut clips: Vec<PathBuf> = std::fs::read_dir(mocap)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .filter(|p| keep(&p.file_stem().unwrap().to_string_lossy()))
        .collect();
    clips.sort();
    assert!(!clips.is_empty(), "no clips in {}", mocap.display());
    let mut out = BTreeMap::new();
    for path in clips {
        let clip = read_bvh_file(&path).unwrap().clip;
        let len = clip.motion.len();
        assert!(len > SLICE, "{} is too short", path.display());
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        let names: Vec<String> = clip
            .skeleton
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect();
        for k in 0..per_clip {
            let start = k * (len - SLICE) / (per_clip - 1).max(1);
            let name = format!("{stem}_{k:02}.bvh");
            let slice = Clip {
                skeleton: clip.skeleton.clone(),
                motion: clip.motion.slice(start..start + SLICE).unwrap(),
            };
            write_bvh_file_atomic(dir.join(&name), &slice, false).unwrap();
            out.insert(name, (SLICE, names.clone()));
        }
    }
    out
}

/// Broken files among the good ones, as (file name, what the reason
/// must say); written from `good` (the text of a good slice).
fn write_broken(dir: &Path, good: &str) -> Vec<(String, &'static str)> {
    let lines: Vec<&str> = good.lines().collect();
    let first_frame = lines
        .iter()
        .position(|l| l.starts_with("Frame Time"))
        .unwrap()
        + 1;
    let with_value = |frame: usize, value: &str| {
        let mut l: Vec<String> = lines.iter().map(|x| (*x).to_owned()).collect();
        let mut v: Vec<&str> = lines[first_frame + frame].split_whitespace().collect();
        v[4] = value;
        l[first_frame + frame] = v.join(" ");
        l.join("\n") + "\n"
    };
    let mut garbage = vec![0u8; 3000];
    let mut rng = Rng(9);
    for b in &mut garbage {
        *b = (rng.next_u32() >> 24) as u8;
    }
    // A whole hierarchy and header, then binary frames.
    let mut half_binary = (lines[..first_frame].join("\n") + "\n").into_bytes();
    half_binary.extend_from_slice(&garbage[..500]);
    let files: Vec<(&str, Vec<u8>, &'static str)> = vec![
        ("000_empty.bvh", Vec::new(), "unexpected end of file"),
        (
            "accad_zz_garbage.bvh",
            garbage.clone(),
            "expected 'HIERARCHY'",
        ),
        ("bad_half_binary.bvh", half_binary, "(a channel value)"),
        (
            "cmu_zz_truncated_mid_line.bvh",
            {
                // Cut after the tenth value of a frame line.
                let f = first_frame + SLICE / 2;
                let part: Vec<&str> = lines[f].split_whitespace().take(10).collect();
                format!("{}\n{}", lines[..f].join("\n"), part.join(" ")).into_bytes()
            },
            "has 10 values, expected",
        ),
        (
            "cmu_zz_truncated_frames.bvh",
            (lines[..first_frame + SLICE / 2].join("\n") + "\n").into_bytes(),
            "truncated",
        ),
        (
            "cmu_zz_truncated_hierarchy.bvh",
            (lines[..lines.iter().position(|l| l.starts_with("MOTION")).unwrap() / 2].join("\n")
                + "\n")
                .into_bytes(),
            "unexpected end of file",
        ),
        (
            "mmm_nan.bvh",
            with_value(3, "nan").into_bytes(),
            "finite number",
        ),
        (
            "mmm_inf.bvh",
            with_value(5, "-inf").into_bytes(),
            "finite number",
        ),
        (
            "zzz_nan_root.bvh",
            with_value(0, "NaN").into_bytes(),
            "finite number",
        ),
    ];
    for (name, bytes, _) in &files {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    files
        .into_iter()
        .map(|(n, _, why)| (n.to_owned(), why))
        .collect()
}

/// Checks a finished batch: exit 1, a `failed` line per bad file with its
/// reason, an output per good file (parsed: same joints and frames), no
/// output for a bad one, and the summary's counts.
fn check_batch(
    o: &std::process::Output,
    input_dir: &Path,
    out_dir: &Path,
    good: &BTreeMap<String, (usize, Vec<String>)>,
    bad: &[(String, &str)],
    verb: &str,
) {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{:?}\n{err}", o.status);
    assert!(!err.contains("panicked"), "{err}");
    for (name, why) in bad {
        let path = input_dir.join(name);
        let line = err
            .lines()
            .find(|l| l.starts_with(&format!("failed {}: ", path.display())))
            .unwrap_or_else(|| panic!("{name} is not reported:\n{err}"));
        assert!(line.contains(why), "{name}: reason '{line}' lacks '{why}'");
        assert!(!out_dir.join(name).exists(), "{name} has an output");
    }
    let failed = err.lines().filter(|l| l.starts_with("failed ")).count();
    assert_eq!(failed, bad.len(), "only the bad files fail:\n{err}");
    for (name, (frames, joints)) in good {
        let clip = read_bvh_file(out_dir.join(name))
            .unwrap_or_else(|e| panic!("{name}: output unreadable: {e}"))
            .clip;
        assert_eq!(clip.motion.len(), *frames, "{name}");
        let names: Vec<&str> = clip
            .skeleton
            .joints()
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        assert_eq!(names, *joints, "{name}");
    }
    let total = good.len() + bad.len();
    let summary = format!(
        "{verb} {} of {total} clips into {}; {} failed",
        good.len(),
        out_dir.display(),
        bad.len()
    );
    assert!(
        err.lines().any(|l| l == summary),
        "no '{summary}' in:\n{err}"
    );
    assert!(
        err.lines()
            .any(|l| l == format!("error: {} of {total} clips failed", bad.len())),
        "{err}"
    );
    // Only the outputs, no temporary files.
    let mut expected: Vec<String> = good.keys().cloned().collect();
    expected.sort();
    assert_eq!(listing(out_dir), expected);
}

#[test]
fn retarget_batch_goes_past_bad_files_and_writes_every_good_one() {
    let Some(mocap) = mocap_dir() else {
        return;
    };
    let d = scratch("batch-retarget");
    let input = d.join("clips");
    std::fs::create_dir_all(&input).unwrap();
    let good = write_slices(&mocap, &input, 12, |_| true);
    assert!(good.len() >= 200, "{} clips", good.len());
    let first = input.join(good.keys().next().unwrap());
    let bad = write_broken(&input, &std::fs::read_to_string(first).unwrap());
    // Things a batch must pass over without reporting them.
    std::fs::write(input.join("notes.txt"), b"not a clip").unwrap();
    std::fs::create_dir_all(input.join("folder.bvh")).unwrap();
    let out = d.join("out");
    let o = common::run(&[
        "retarget",
        "--batch",
        s(&input),
        "--scale",
        "legs=1.15,arms=0.9",
        "--levels",
        "2",
        "-o",
        s(&out),
    ]);
    check_batch(&o, &input, &out, &good, &bad, "retargeted");
    let ok_lines = text(&o.stdout)
        .lines()
        .filter(|l| l.starts_with("ok "))
        .count();
    assert_eq!(ok_lines, good.len());
    // Nothing was written into the input folder.
    assert!(!listing(&input).iter().any(|n| n.ends_with(".tmp")));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn terrain_batch_reports_bad_files_in_its_json() {
    let Some(mocap) = mocap_dir() else {
        return;
    };
    let d = scratch("batch-terrain");
    let input = d.join("walks");
    std::fs::create_dir_all(&input).unwrap();
    // The walks of several rigs, a few slices each.
    let good = write_slices(&mocap, &input, 3, |n| {
        n.contains("walk") && !n.contains("stand")
    });
    assert!(good.len() >= 12, "{} clips", good.len());
    let first = input.join(good.keys().next().unwrap());
    let bad = write_broken(&input, &std::fs::read_to_string(first).unwrap());
    let out = d.join("out");
    let o = common::run(&[
        "terrain",
        "--batch",
        s(&input),
        "--levels",
        "3",
        "--json",
        "-o",
        s(&out),
    ]);
    check_batch(&o, &input, &out, &good, &bad, "walked over the terrain");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["done"].as_u64().unwrap() as usize, good.len());
    assert_eq!(v["failed"].as_u64().unwrap() as usize, bad.len());
    let clips = v["clips"].as_array().unwrap();
    assert_eq!(clips.len(), good.len() + bad.len());
    for (name, why) in &bad {
        let path = input.join(name).display().to_string();
        let entry = clips
            .iter()
            .find(|c| c["input"] == path.as_str())
            .unwrap_or_else(|| panic!("{name} missing from the JSON"));
        let e = entry["error"].as_str().unwrap();
        assert!(e.contains(why), "{name}: '{e}' lacks '{why}'");
    }
    for c in clips.iter().filter(|c| c.get("error").is_none()) {
        assert!(
            c["fit"]["levels"].as_array().is_some_and(|l| !l.is_empty()),
            "{c}"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The slices round-trip: a written slice reads back to the same motion
/// (so the batch inputs are what the test thinks they are).
#[test]
fn slices_round_trip() {
    let Some(mocap) = mocap_dir() else {
        return;
    };
    let d = scratch("batch-slices");
    let good = write_slices(&mocap, &d, 1, |n| n.starts_with("cmu_mb_02"));
    for name in good.keys() {
        let text = std::fs::read_to_string(d.join(name)).unwrap();
        let clip = spacetime::read_bvh_str(&text).unwrap().clip;
        let mut again = Vec::new();
        write_bvh(&mut again, &clip).unwrap();
        assert_eq!(String::from_utf8(again).unwrap(), text, "{name}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
