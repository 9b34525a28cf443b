//! `--humanoid MAP.json` on every command that finds a humanoid's parts
//! (#20): a rig whose joint names match no convention (every joint renamed
//! `j0`, `j1`, …) is refused (or, by `edit`, edited without its feet held)
//! without the file, and with the map file
//! (`info --print-humanoid` of the original, renamed) every command gives
//! exactly the motion it gives on the original clip.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::{assert_ok, run, s, scratch, text};

/// The clip's text with every joint renamed `j<k>` in file order, and the
/// renaming.
fn renamed(bvh: &str) -> (String, BTreeMap<String, String>) {
    let mut names = BTreeMap::new();
    let mut out = String::new();
    for line in bvh.lines() {
        let t = line.trim_start();
        let indent = &line[..line.len() - t.len()];
        let kw = ["ROOT ", "JOINT "].into_iter().find(|k| t.starts_with(k));
        match kw {
            Some(k) => {
                let old = t[k.len()..].trim().to_string();
                let new = format!("j{}", names.len());
                names.insert(old, new.clone());
                out.push_str(&format!("{indent}{k}{new}\n"));
            }
            None => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    (out, names)
}

/// The part of a BVH file after `MOTION` (the numbers).
fn motion_part(p: &Path) -> String {
    let t = std::fs::read_to_string(p).unwrap();
    t[t.find("MOTION").unwrap()..].to_string()
}

/// The override file of the original clip with its names renamed.
fn renamed_map(original: &Path, names: &BTreeMap<String, String>, out: &Path) {
    let o = run(&["info", s(original), "--print-humanoid"]);
    assert_ok(&o, "info --print-humanoid");
    let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    fn rename(v: &mut serde_json::Value, names: &BTreeMap<String, String>) {
        match v {
            serde_json::Value::String(x) => *x = names[x.as_str()].clone(),
            serde_json::Value::Array(a) => a.iter_mut().for_each(|e| rename(e, names)),
            serde_json::Value::Object(m) => m.values_mut().for_each(|e| rename(e, names)),
            _ => {}
        }
    }
    rename(&mut v, names);
    std::fs::write(out, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn every_command_takes_the_humanoid_map() {
    let d = scratch("humanoid-arg");
    let orig = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&orig)]), "example");
    let (text_r, names) = renamed(&std::fs::read_to_string(&orig).unwrap());
    let anon = d.join("anon.bvh");
    std::fs::write(&anon, text_r).unwrap();
    let map = d.join("map.json");
    renamed_map(&orig, &names, &map);
    // The renamed clip has no recognisable parts.
    let o = run(&["info", s(&anon)]);
    assert!(text(&o.stdout).contains("(missing)"), "{}", text(&o.stdout));
    // Each command on (clip, extra args); its constraint file for `edit`.
    let cons = |hand: &str, file: &str| {
        let p = d.join(file);
        std::fs::write(
            &p,
            format!(
                r#"{{"constraints": [{{"frame": 40, "joint": "{hand}", "position": [10, 120, 60]}}]}}"#
            ),
        )
        .unwrap();
        p
    };
    let hand = "LeftHand";
    let hand_anon = names[hand].clone();
    let c_orig = cons(hand, "c_orig.json");
    let c_anon = cons(&hand_anon, "c_anon.json");
    let urdf = tests::g1_urdf();
    type Case<'a> = (&'a str, Vec<String>, Vec<String>, &'a str);
    let mut cases: Vec<Case> = vec![
        (
            "retarget",
            vec!["--scale".into(), "legs=1.2".into()],
            vec![],
            "bvh",
        ),
        ("terrain", vec!["--seed".into(), "7".into()], vec![], "bvh"),
        (
            "morph",
            vec!["--keys".into(), "legs=0:1.0,100:1.2".into()],
            vec![],
            "bvh",
        ),
        ("transition", vec!["@self".into()], vec![], "bvh"),
        (
            "edit",
            vec!["--constraints".into(), s(&c_orig).into()],
            vec!["--constraints".into(), s(&c_anon).into()],
            "bvh",
        ),
    ];
    if let Some(u) = &urdf {
        cases.push(("robot", vec!["--urdf".into(), s(u).into()], vec![], "csv"));
    }
    for (cmd, extra, extra_anon, ext) in cases {
        let extra_anon = if extra_anon.is_empty() {
            extra.clone()
        } else {
            extra_anon
        };
        let args = |input: &Path, extra: &[String], out: &Path, map: Option<&Path>| {
            let mut a: Vec<String> = vec![cmd.into(), s(input).into()];
            for e in extra {
                a.push(if e == "@self" {
                    s(input).into()
                } else {
                    e.clone()
                });
            }
            a.extend(["-o".into(), s(out).into()]);
            if let Some(m) = map {
                a.extend(["--humanoid".into(), s(m).into()]);
            }
            a
        };
        let run_s = |a: Vec<String>| run(&a.iter().map(String::as_str).collect::<Vec<_>>());
        let want = d.join(format!("{cmd}_orig.{ext}"));
        assert_ok(&run_s(args(&orig, &extra, &want, None)), cmd);
        // Without the map the renamed rig is refused, or (edit: no feet
        // to hold) edited differently.
        let bad = d.join(format!("{cmd}_bad.{ext}"));
        let o = run_s(args(&anon, &extra_anon, &bad, None));
        if o.status.success() {
            assert!(
                motion_part(&want) != motion_part(&bad),
                "{cmd} without --humanoid gave the original rig's motion"
            );
        } else {
            assert!(!bad.exists(), "{cmd}: output written on failure");
        }
        // With it, the same motion.
        let got = d.join(format!("{cmd}_anon.{ext}"));
        assert_ok(&run_s(args(&anon, &extra_anon, &got, Some(&map))), cmd);
        if ext == "bvh" {
            assert!(
                motion_part(&want) == motion_part(&got),
                "{cmd}: the motion with --humanoid differs from the original rig's"
            );
        } else {
            assert_eq!(
                std::fs::read(&want).unwrap(),
                std::fs::read(&got).unwrap(),
                "{cmd}: the robot motion with --humanoid differs"
            );
        }
    }
    // A map file naming a joint the clip lacks is an error naming both.
    std::fs::write(d.join("bad.json"), r#"{"head": "Nope"}"#).unwrap();
    let o = run(&[
        "terrain",
        s(&anon),
        "-o",
        s(&d.join("x.bvh")),
        "--humanoid",
        s(&d.join("bad.json")),
    ]);
    common::assert_clean_failure(&o, "bad map", &["bad.json", "Nope"]);
    // A malformed one names the file, line and column.
    std::fs::write(d.join("broken.json"), "{\n  \"head\": [\n").unwrap();
    let o = run(&["info", s(&anon), "--humanoid", s(&d.join("broken.json"))]);
    common::assert_clean_failure(
        &o,
        "broken map",
        &["broken.json:2:10:", "expected a string"],
    );
}
