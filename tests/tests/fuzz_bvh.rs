//! Deterministic fuzzing of the BVH reader (and writer): structure-aware
//! mutants of the real clips (cut to a few frames), random valid files
//! from random skeletons, and mutants of those, each checked against the
//! properties of [`tests::fuzz::check_bvh`] (no panic; errors name a line
//! and column; accepted clips are finite, have the declared frame count and
//! round-trip through the writer).
//!
//! Case `k` is seeded by `k` alone, so a failure reproduces on its own:
//!
//! ```sh
//! SPACETIME_FUZZ_FIRST=k SPACETIME_FUZZ_CASES=1 cargo test --release -p tests --test fuzz_bvh
//! ```
//!
//! `SPACETIME_FUZZ_CASES` (default 3000) sets the number of cases, e.g.
//! `SPACETIME_FUZZ_CASES=1000000` for a long run on all cores. Failing
//! inputs are written to the target's temporary folder.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod fuzz_harness;

use fuzz_harness::run_cases;
use tests::fuzz::{Verdict, bvh_prefix, check_bvh, mutate_bvh, random_bvh, read_error};
use tests::{Rng, mocap_clips};

/// What case `k` reads, and whether it must be accepted (cases 4, 5 and 6
/// of every ten are unmutated generated files, which are valid).
fn input(k: u64, seeds: &[Vec<u8>]) -> (Vec<u8>, bool) {
    let mut rng = Rng(k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xB7E1_5162_8AED_2A6B);
    // Warm the generator up: nearby seeds start far apart.
    for _ in 0..3 {
        rng.next_u32();
    }
    match k % 10 {
        0..=3 if !seeds.is_empty() => {
            let mut text = rng.pick(seeds).clone();
            mutate_bvh(&mut rng, &mut text);
            (text, false)
        }
        4..=6 => (random_bvh(&mut rng).into_bytes(), true),
        _ => {
            let mut text = random_bvh(&mut rng).into_bytes();
            mutate_bvh(&mut rng, &mut text);
            (text, false)
        }
    }
}

#[test]
fn fuzz_bvh_reader() {
    let seeds: Vec<Vec<u8>> = mocap_clips()
        .iter()
        .map(|p| bvh_prefix(&std::fs::read(p).unwrap(), 2))
        .collect();
    for (s, p) in seeds.iter().zip(mocap_clips()) {
        assert_eq!(check_bvh(s), Verdict::Accepted, "{}", p.display());
    }
    run_cases(
        "bvh",
        "bvh",
        3000,
        |k| input(k, &seeds).0,
        |k, text| {
            let verdict = check_bvh(text);
            let must_accept = k % 10 >= 4 && k % 10 <= 6;
            assert!(
                !must_accept || verdict == Verdict::Accepted,
                "a generated valid file was rejected: {}",
                read_error(text)
            );
            verdict
        },
    )
    .assert_two_sided(5);
}

/// The crashes and property failures the fuzzers found, kept as
/// regression tests.
mod regressions {
    use super::*;

    /// A joint named `x{`, written as `JOINT x{ {`: the writer put it back
    /// as `JOINT x{` + `{`, which reads as joint `x` followed by a stray
    /// `{`, so the written file did not read back. Names may not end in
    /// `{` now.
    #[test]
    fn a_joint_name_ending_in_a_brace_is_rejected() {
        let text = "HIERARCHY\nROOT x{ {\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n}\n\
                    MOTION\nFrames: 1\nFrame Time: 0.1\n1 2 3\n";
        let e = spacetime::read_bvh_str(text).unwrap_err().to_string();
        assert!(e.starts_with("<input>:2:6: ") && e.contains("'{'"), "{e}");
        assert_eq!(check_bvh(text.as_bytes()), Verdict::Rejected);
        // A brace inside a name is fine and round-trips.
        let ok = text.replace("x{ {", "x{y {");
        assert_eq!(check_bvh(ok.as_bytes()), Verdict::Accepted);
    }

    /// `Frame Time: 5e-324` was accepted: 1 / 5e-324 is infinite, so the
    /// clip's frame rate was too (and code that turns seconds into frames
    /// with it overflowed). Frame times below 1e-12 s are rejected now.
    #[test]
    fn a_frame_time_whose_rate_overflows_is_rejected() {
        for (t, ok) in [
            ("5e-324", false),
            ("1e-320", false),
            ("1e-13", false),
            ("1e-12", true),
        ] {
            let text = format!(
                "HIERARCHY\nROOT a\n{{\n OFFSET 0 0 0\n CHANNELS 1 Zrotation\n}}\n\
                 MOTION\nFrames: 1\nFrame Time: {t}\n1\n"
            );
            let r = spacetime::read_bvh_str(&text);
            assert_eq!(r.is_ok(), ok, "{t}: {r:?}");
            if let Err(e) = r {
                let e = e.to_string();
                assert!(
                    e.starts_with("<input>:9:13: ") && e.contains("frame time"),
                    "{e}"
                );
            }
            let v = check_bvh(text.as_bytes());
            assert_eq!(v == Verdict::Accepted, ok);
        }
    }
}
