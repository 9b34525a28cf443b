//! `spacetime export` (#20): glTF files the Khronos validator finds no
//! error and no warning in, whose joints, read back by this test's own
//! glTF code (GLB chunks, the embedded buffer, the node tree and the
//! animation's samplers), stand where `spacetime positions` puts them.
//!
//! The validator is the npm package gltf-validator (pinned in
//! e2e/package-lock.json; `npm ci --prefix e2e`); without Node.js or the
//! package the validator test says so and skips, except under `CI=true`.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{assert_ok, mocap_dir, run, s, scratch, text};

/// The clips exported: the built-in walk, and a real clip of two rigs
/// when the shared clips are there.
fn clips(d: &Path) -> Vec<PathBuf> {
    let walk = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    let mut v = vec![walk];
    if let Some(m) = mocap_dir() {
        v.push(m.join("accad_f1_B09_walk_turn_left90.bvh"));
        v.push(m.join("cmu_mb_02_01_walk.bvh"));
    }
    v
}

#[test]
fn the_khronos_validator_finds_no_error_and_no_warning() {
    let e2e = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../e2e");
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let missing = |what: &str| {
        assert!(
            !ci,
            "glTF validator test: {what}; under CI=true it must run"
        );
        eprintln!("SKIPPED: glTF validator test: {what}");
    };
    if Command::new("node").arg("--version").output().is_err() {
        return missing("node is not installed");
    }
    if !e2e.join("node_modules/gltf-validator").is_dir() {
        return missing("gltf-validator is not installed (npm ci --prefix e2e)");
    }
    let d = scratch("gltf-validate");
    let mut files = Vec::new();
    for (i, clip) in clips(&d).iter().enumerate() {
        for ext in ["glb", "gltf"] {
            let out = d.join(format!("c{i}.{ext}"));
            assert_ok(&run(&["export", s(clip), s(&out)]), "export");
            files.push(out);
            let out = d.join(format!("c{i}_mesh.{ext}"));
            assert_ok(
                &run(&["export", s(clip), s(&out), "--mesh"]),
                "export --mesh",
            );
            files.push(out);
        }
    }
    // An edit command writes glTF when its output says .glb.
    let edited = d.join("tall.glb");
    let walk = d.join("walk.bvh");
    assert_ok(
        &run(&[
            "retarget",
            s(&walk),
            "--scale",
            "legs=1.2",
            "-o",
            s(&edited),
        ]),
        "retarget -o tall.glb",
    );
    files.push(edited);
    let o = Command::new("node")
        .arg("validate-gltf.mjs")
        .args(&files)
        .current_dir(&e2e)
        .output()
        .unwrap();
    assert_ok(&o, "node validate-gltf.mjs");
    let lines: Vec<serde_json::Value> = text(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), files.len());
    for r in &lines {
        assert_eq!(r["errors"], 0, "{r}");
        assert_eq!(r["warnings"], 0, "{r}");
    }
}

/// The test's own reading of a glTF file: JSON and binary buffer.
fn read_gltf(path: &Path) -> (serde_json::Value, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap();
    if bytes.starts_with(b"glTF") {
        let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
        assert_eq!(u32_at(4), 2, "GLB version");
        assert_eq!(u32_at(8), bytes.len(), "GLB length");
        let json_len = u32_at(12);
        assert_eq!(&bytes[16..20], b"JSON");
        let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
        let b = 20 + json_len;
        let bin_len = u32_at(b);
        assert_eq!(&bytes[b + 4..b + 8], b"BIN\0");
        (json, bytes[b + 8..b + 8 + bin_len].to_vec())
    } else {
        let json: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        let uri = json["buffers"][0]["uri"].as_str().unwrap().to_string();
        let data = uri.split_once(";base64,").unwrap().1;
        (json, decode_base64(data))
    }
}

/// RFC 4648 base64 (the test's own decoder).
fn decode_base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let mut out = Vec::new();
    for chunk in s.as_bytes().chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let mut v = 0u32;
        for &c in chunk {
            v = v << 6 | u32::from(if c == b'=' { 0 } else { val(c) });
        }
        let b = v.to_be_bytes();
        out.extend_from_slice(&b[1..4 - pad]);
    }
    out
}

/// Accessor `i`'s float32 values.
fn floats(json: &serde_json::Value, bin: &[u8], i: usize) -> Vec<f32> {
    let a = &json["accessors"][i];
    let v = &json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
    let off = v["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = v["byteLength"].as_u64().unwrap() as usize;
    assert_eq!(a["componentType"], 5126, "float32");
    bin[off..off + len]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// World positions by node name at keyframe `f`, from the file alone.
fn positions(json: &serde_json::Value, bin: &[u8], f: usize) -> Vec<(String, glam::DVec3)> {
    let nodes = json["nodes"].as_array().unwrap();
    let mut t: Vec<glam::DVec3> = nodes
        .iter()
        .map(|n| {
            let a = n["translation"].as_array().map_or([0.0; 3], |a| {
                [
                    a[0].as_f64().unwrap(),
                    a[1].as_f64().unwrap(),
                    a[2].as_f64().unwrap(),
                ]
            });
            glam::DVec3::from_array(a)
        })
        .collect();
    let mut r: Vec<glam::DQuat> = vec![glam::DQuat::IDENTITY; nodes.len()];
    let anim = &json["animations"][0];
    for ch in anim["channels"].as_array().unwrap() {
        let sampler = &anim["samplers"][ch["sampler"].as_u64().unwrap() as usize];
        let out = floats(json, bin, sampler["output"].as_u64().unwrap() as usize);
        let node = ch["target"]["node"].as_u64().unwrap() as usize;
        match ch["target"]["path"].as_str().unwrap() {
            "translation" => {
                t[node] = glam::DVec3::new(
                    f64::from(out[3 * f]),
                    f64::from(out[3 * f + 1]),
                    f64::from(out[3 * f + 2]),
                );
            }
            "rotation" => {
                r[node] = glam::DQuat::from_xyzw(
                    f64::from(out[4 * f]),
                    f64::from(out[4 * f + 1]),
                    f64::from(out[4 * f + 2]),
                    f64::from(out[4 * f + 3]),
                )
                .normalize();
            }
            other => panic!("unexpected path {other}"),
        }
    }
    let mut parent = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for c in n["children"].as_array().into_iter().flatten() {
            parent[c.as_u64().unwrap() as usize] = Some(i);
        }
    }
    let world = |mut i: usize| {
        let (mut p, mut q) = (t[i], r[i]);
        while let Some(up) = parent[i] {
            p = t[up] + r[up] * p;
            q = r[up] * q;
            i = up;
        }
        let _ = q;
        p
    };
    nodes
        .iter()
        .enumerate()
        .map(|(i, n)| (n["name"].as_str().unwrap().to_string(), world(i)))
        .collect()
}

#[test]
fn the_joints_of_the_file_stand_where_positions_puts_them() {
    let d = scratch("gltf-positions");
    for clip in clips(&d) {
        let read = spacetime::read_bvh_file(&clip).unwrap().clip;
        let h = spacetime::character_height(&read.skeleton, Some(&read.motion));
        let unit = spacetime::gltf::guess_metres_per_unit(h);
        let n = read.motion.len();
        let frames = [0, n / 3, n - 1];
        let list = frames.map(|f| f.to_string()).join(",");
        let o = run(&["positions", s(&clip), "--frames", &list, "--json"]);
        assert_ok(&o, "positions");
        let want: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for ext in ["glb", "gltf"] {
            let out = d.join(format!("x.{ext}"));
            assert_ok(&run(&["export", s(&clip), s(&out), "--force"]), "export");
            let (json, bin) = read_gltf(&out);
            // A rotation channel per joint (and translations).
            assert!(
                json["animations"][0]["samplers"].as_array().unwrap().len() > read.skeleton.len()
            );
            for f in frames {
                let got = positions(&json, &bin, f);
                let w = &want["positions"][f.to_string()];
                for (name, p) in &got {
                    let e = &w[name.as_str()];
                    let e = glam::DVec3::new(
                        e[0].as_f64().unwrap(),
                        e[1].as_f64().unwrap(),
                        e[2].as_f64().unwrap(),
                    ) * unit;
                    assert!(
                        p.distance(e) < 1e-5 * h * unit,
                        "{} {ext} frame {f} {name}: {p} vs {e}",
                        clip.display()
                    );
                }
                assert_eq!(
                    got.len(),
                    w.as_object().unwrap().len(),
                    "every joint and End Site"
                );
            }
        }
    }
}

/// `-o out.glb` on an edit command carries the same motion as its BVH.
#[test]
fn an_edit_written_as_glb_is_the_edit() {
    let d = scratch("gltf-edit");
    let walk = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    let bvh = d.join("tall.bvh");
    let glb = d.join("tall.glb");
    for out in [&bvh, &glb] {
        assert_ok(
            &run(&["retarget", s(&walk), "--scale", "legs=1.2", "-o", s(out)]),
            "retarget",
        );
    }
    let via = d.join("via.glb");
    assert_ok(&run(&["export", s(&bvh), s(&via)]), "export");
    // The edit's own glTF and the export of its BVH agree to the BVH
    // text's rounding (6 decimals) in float32.
    let (a, abin) = read_gltf(&glb);
    let (b, bbin) = read_gltf(&via);
    for f in [0, 100, 200] {
        for ((na, pa), (nb, pb)) in positions(&a, &abin, f).iter().zip(positions(&b, &bbin, f)) {
            assert_eq!(na, &nb);
            assert!(pa.distance(pb) < 1e-5, "frame {f} {na}: {pa} vs {pb}");
        }
    }
}

#[test]
fn bad_outputs_are_refused() {
    let d = scratch("gltf-bad");
    let walk = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    let o = run(&["export", s(&walk), s(&d.join("x.obj"))]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains(".glb or a .gltf"),
        "{}",
        text(&o.stderr)
    );
    let glb = d.join("x.glb");
    assert_ok(&run(&["export", s(&walk), s(&glb)]), "export");
    let before = std::fs::read(&glb).unwrap();
    let o = run(&["export", s(&walk), s(&glb)]);
    assert!(!o.status.success());
    assert!(text(&o.stderr).contains("--force"), "{}", text(&o.stderr));
    assert_eq!(std::fs::read(&glb).unwrap(), before);
}

/// three.js's GLTFLoader in Chromium loads an export, finds its animation
/// and, played to a few frames, puts the feet and the head where
/// `spacetime positions` does (to 0.1 mm). Needs Node.js, Chromium and
/// `npm ci --prefix e2e` (playwright-core, three); skipped without them
/// except under `CI=true`.
#[test]
fn three_js_loads_and_plays_the_export() {
    let e2e = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../e2e");
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let missing = |what: &str| {
        assert!(!ci, "three.js glTF test: {what}; under CI=true it must run");
        eprintln!("SKIPPED: three.js glTF test: {what}");
    };
    let chromium = std::env::var_os("CHROMIUM")
        .map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from);
    if Command::new("node").arg("--version").output().is_err() {
        return missing("node is not installed");
    }
    if !chromium.is_file() {
        return missing("chromium is not installed");
    }
    if !e2e.join("node_modules/three").is_dir()
        || !e2e.join("node_modules/playwright-core").is_dir()
    {
        return missing("three or playwright-core is not installed (npm ci --prefix e2e)");
    }
    let d = scratch("gltf-three");
    let walk = d.join("walk.bvh");
    assert_ok(&run(&["example", "-o", s(&walk)]), "example");
    let glb = d.join("walk.glb");
    assert_ok(&run(&["export", s(&walk), s(&glb), "--mesh"]), "export");
    let clip = spacetime::read_bvh_file(&walk).unwrap().clip;
    let unit = spacetime::gltf::guess_metres_per_unit(spacetime::character_height(
        &clip.skeleton,
        Some(&clip.motion),
    ));
    let n = clip.motion.len();
    let o = run(&[
        "positions",
        s(&walk),
        "--frames",
        &format!("0,{},{}", n / 2, n - 1),
        "--json",
    ]);
    assert_ok(&o, "positions");
    let want: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut checks = Vec::new();
    for f in [0, n / 2, n - 1] {
        for joint in ["LeftFoot", "RightToeBase_end", "Head"] {
            let p = &want["positions"][f.to_string()][joint];
            let p: Vec<f64> = (0..3).map(|k| p[k].as_f64().unwrap() * unit).collect();
            checks.push(serde_json::json!({"frame": f, "joint": joint, "position": p}));
        }
    }
    let expect = d.join("expect.json");
    std::fs::write(
        &expect,
        serde_json::json!({"frame_time": clip.motion.frame_time(), "frames": n, "checks": checks})
            .to_string(),
    )
    .unwrap();
    let o = Command::new("node")
        .arg("gltf.test.mjs")
        .arg(&glb)
        .arg(&expect)
        .current_dir(&e2e)
        .env("CHROMIUM", &chromium)
        .output()
        .unwrap();
    let out = text(&o.stdout);
    assert!(o.status.success(), "{out}\n{}", text(&o.stderr));
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(r["animations"], 1, "{r}");
    let duration = (n - 1) as f64 * clip.motion.frame_time();
    assert!(
        (r["duration"].as_f64().unwrap() - duration).abs() < 1e-4,
        "{r}"
    );
    // The body (--mesh) as three.js skins it: its box holds every joint
    // and End Site of the frame, and reaches no farther than the capsules'
    // radius (3 % of the height) beyond them.
    let h = spacetime::character_height(&clip.skeleton, Some(&clip.motion)) * unit;
    let skinned = r["skinned"].as_array().unwrap();
    assert_eq!(skinned.len(), 3, "{r}");
    for b in skinned {
        let f = b["frame"].as_u64().unwrap().to_string();
        let (mut lo, mut hi) = (
            glam::DVec3::splat(f64::INFINITY),
            glam::DVec3::splat(f64::NEG_INFINITY),
        );
        for p in want["positions"][&f].as_object().unwrap().values() {
            let p = glam::DVec3::new(
                p[0].as_f64().unwrap(),
                p[1].as_f64().unwrap(),
                p[2].as_f64().unwrap(),
            ) * unit;
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let v = |k: &str| {
            let a = b[k].as_array().unwrap();
            glam::DVec3::new(
                a[0].as_f64().unwrap(),
                a[1].as_f64().unwrap(),
                a[2].as_f64().unwrap(),
            )
        };
        let (blo, bhi) = (v("min"), v("max"));
        let tol = 1e-3 * h;
        for k in 0..3 {
            assert!(
                blo[k] <= lo[k] + tol && bhi[k] >= hi[k] - tol,
                "frame {f}: the body {blo}..{bhi} does not hold the joints {lo}..{hi}"
            );
            assert!(
                blo[k] >= lo[k] - 0.03 * h - tol && bhi[k] <= hi[k] + 0.03 * h + tol,
                "frame {f}: the body {blo}..{bhi} reaches beyond the joints {lo}..{hi} by more than the radius"
            );
        }
    }
}
