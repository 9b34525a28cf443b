//! Deterministic fuzzing of the constraint-file reader
//! (`spacetime::apps::edit::EditSpec::from_json_str`): random constraint
//! files (mostly valid, with random slips and extreme numbers) and
//! mutants of them, for the example walk, a short slice of it, and
//! skeletons with odd joint names, each checked against the properties of
//! [`tests::fuzz::check_edit_spec`] (no panic; errors name the constraint
//! by index and joint, or the field, or the line; accepted files are valid
//! and round-trip). Every 32nd accepted file on the short clip is also
//! fitted ([`edit_clip`]): the edit must succeed with a finite clip and a
//! finite report.
//!
//! Case `k` is seeded by `k` alone, so a failure reproduces on its own:
//!
//! ```sh
//! SPACETIME_FUZZ_FIRST=k SPACETIME_FUZZ_CASES=1 cargo test --release -p tests --test fuzz_edit
//! ```
//!
//! `SPACETIME_FUZZ_CASES` (default 3000) sets the number of cases.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod fuzz_harness;

use fuzz_harness::run_cases;
use spacetime::apps::edit::{EditSpec, edit_clip};
use spacetime::{Clip, example_walk, read_bvh};
use tests::Rng;
use tests::fuzz::{
    JSON_NAME, Verdict, check_clip_finite, check_edit_spec, mutate_json, random_bvh,
    random_edit_json,
};

/// The clips constraint files are read against: the example walk, its
/// first 40 frames (fitted), and three generated clips with odd names.
fn clips() -> Vec<Clip> {
    let walk = example_walk();
    let short = Clip {
        skeleton: walk.skeleton.clone(),
        motion: walk.motion.slice(0..40).unwrap(),
    };
    let mut out = vec![walk, short];
    let mut seed = 7;
    while out.len() < 5 {
        seed += 1;
        let text = random_bvh(&mut Rng(seed));
        if let Ok(r) = read_bvh(text.as_bytes(), "generated.bvh") {
            out.push(r.clip);
        }
    }
    out
}

fn rng_for(k: u64) -> Rng {
    let mut rng = Rng(k.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ 0x8CB9_2BA7_2F3D_8DD7);
    for _ in 0..3 {
        rng.next_u32();
    }
    rng
}

/// Case `k`'s clip (index into [`clips`]).
fn clip_of(k: u64) -> usize {
    (k % 5) as usize
}

/// Edits the short clip with an accepted spec: the fit must succeed, and
/// the clip and report must be finite.
fn check_edit(clip: &Clip, json: &str) {
    let spec = EditSpec::from_json_str(json, JSON_NAME, &clip.skeleton, clip.motion.len()).unwrap();
    let (out, report) = match edit_clip(clip, &spec) {
        Ok(r) => r,
        Err(e) => panic!("an accepted constraint file does not edit: {e}"),
    };
    check_clip_finite(&out);
    assert_eq!(out.motion.len(), clip.motion.len());
    assert!(report.levels.len() <= spec.fit.levels + 1);
    let finite = report.initial_max_error_percent.is_finite()
        && report.levels.iter().all(|l| {
            l.max_error_percent.is_finite()
                && l.mean_error_percent.is_finite()
                && l.max_orientation_error_degrees.is_finite()
                && l.frames_per_knot.is_finite()
                && l.frames_per_knot >= 0.25
        });
    assert!(finite, "non-finite fit report: {report:?}");
}

#[test]
fn fuzz_constraint_file_reader() {
    let clips = clips();
    let make = |k: u64| {
        let mut rng = rng_for(k);
        let c = &clips[clip_of(k)];
        let mut text = random_edit_json(&mut rng, &c.skeleton, c.motion.len()).into_bytes();
        if rng.chance(0.5) {
            mutate_json(&mut rng, &mut text);
        }
        text
    };
    run_cases("edit", "json", 3000, make, |k, bytes| {
        let c = &clips[clip_of(k)];
        // The CLI reads files as UTF-8 text; invalid bytes are replaced.
        let json = String::from_utf8_lossy(bytes);
        let verdict = check_edit_spec(&json, &c.skeleton, c.motion.len());
        if verdict == Verdict::Accepted && clip_of(k) == 1 && (k / 5) % 32 == 0 {
            check_edit(c, &json);
        }
        verdict
    })
    .assert_two_sided(10);
}

/// The crashes and property failures the fuzzers found, kept as
/// regression tests.
mod regressions {
    use super::*;
    use spacetime::ik::ConstraintKind;

    fn walk() -> Clip {
        let w = example_walk();
        Clip {
            skeleton: w.skeleton.clone(),
            motion: w.motion.slice(0..40).unwrap(),
        }
    }

    /// `"levels": 30` (documented as allowed) halved 16 frames per knot
    /// down to 3e-8, and `"coarsest_spacing": 1e-6` started there: the fit
    /// asked for 4.6 GB and 139 GB of knots and aborted the process. Levels
    /// finer than ¼ frame per knot are fitted at ¼ now.
    #[test]
    fn levels_finer_than_a_quarter_frame_do_not_exhaust_memory() {
        let clip = walk();
        for top in [
            r#""levels": 30"#,
            r#""coarsest_spacing": 1e-6, "levels": 3"#,
        ] {
            let json = format!(
                r#"{{{top}, "constraints": [{{"frames": [10, 20], "joint": "LeftHand",
                   "position": [0, 100, 30]}}]}}"#
            );
            assert_eq!(
                check_edit_spec(&json, &clip.skeleton, clip.motion.len()),
                Verdict::Accepted
            );
            let spec = EditSpec::from_json_str(&json, "e.json", &clip.skeleton, clip.motion.len())
                .unwrap();
            let (out, report) = edit_clip(&clip, &spec).unwrap();
            check_clip_finite(&out);
            assert_eq!(report.levels.len(), spec.fit.levels);
            assert!(report.levels.iter().all(|l| l.frames_per_knot >= 0.25));
            assert!(report.final_max_error_percent() < 1e-3, "{report:?}");
        }
    }

    /// A plane normal of `[28.5, 15.3, 1.8e308]` was accepted, and
    /// normalising it (`|n|²` overflows) gave the zero vector: a plane
    /// constraint that nothing violates.
    #[test]
    fn a_huge_plane_normal_keeps_its_direction() {
        let clip = walk();
        let json = r#"{"constraints": [{"above_plane": {"normal": [0, 1e160, 1e160],
            "distance": 1e160}, "frame": 0, "joint": "LeftHand"}]}"#;
        assert_eq!(
            check_edit_spec(json, &clip.skeleton, clip.motion.len()),
            Verdict::Accepted
        );
        let spec =
            EditSpec::from_json_str(json, "e.json", &clip.skeleton, clip.motion.len()).unwrap();
        let fc = spec.frame_constraints().unwrap();
        let ConstraintKind::AbovePlane {
            normal, distance, ..
        } = fc.at(0)[0].kind()
        else {
            panic!("not a plane");
        };
        let s = 0.5f64.sqrt();
        assert!(
            (*normal - glam::DVec3::new(0.0, s, s)).length() < 1e-15,
            "{normal}"
        );
        assert!((distance - s).abs() < 1e-15, "{distance}");
    }

    /// An offset of 1e160 was accepted and the fit reported an infinite
    /// error (its square overflows); a weight of 1e308 overflows `√(2ω)`.
    /// Coordinates beyond ±10¹² and weights above 10¹² are rejected now,
    /// naming the constraint.
    #[test]
    fn coordinates_and_weights_beyond_the_bounds_are_rejected() {
        let clip = walk();
        for (field, value) in [
            ("offset", "[1e160, 0, 0]"),
            ("position", "[0, 1.0000001e12, 0]"),
            ("weight", "1e13"),
            ("weight", "1e308"),
        ] {
            let extra = if field == "position" {
                String::new()
            } else {
                r#", "position": [0, 100, 30]"#.to_string()
            };
            let json = format!(
                r#"{{"constraints": [{{"frame": 3, "joint": "Head", "below_height": 200}},
                   {{"frame": 5, "joint": "LeftHand", "{field}": {value}{extra}}}]}}"#
            );
            assert_eq!(
                check_edit_spec(&json, &clip.skeleton, clip.motion.len()),
                Verdict::Rejected
            );
            let e = EditSpec::from_json_str(&json, "e.json", &clip.skeleton, clip.motion.len())
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("invalid argument: e.json: constraint 1 (joint 'LeftHand'): ")
                    && (e.contains("beyond ±1e12") || e.contains("up to 1e12")),
                "{field} {value}: {e}"
            );
        }
        // At the bounds: accepted.
        let json = r#"{"constraints": [{"frame": 5, "joint": "LeftHand", "weight": 1e12,
            "offset": [1e12, 0, 0], "position": [0, -1e12, 0]}]}"#;
        assert_eq!(
            check_edit_spec(json, &clip.skeleton, clip.motion.len()),
            Verdict::Accepted
        );
    }
}
