//! The level loop's tests.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use super::*;
use crate::ik::NumericalOptions;

/// A level's errors, measured by the next level's IK at its input
/// poses, are those a pass of forward kinematics after the level gives,
/// bit for bit: the same as after the last level of a shorter fit, and
/// as when a tolerance makes the fit measure them after every level.
#[test]
fn errors_measured_by_the_next_level_are_those_measured_after_it() {
    let clip = crate::example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let p = crate::terrain_walk_problem(&clip, &crate::BenchOptions::default()).unwrap();
    let bits = |l: &LevelReport| {
        [
            l.max_error_percent,
            l.mean_error_percent,
            l.max_orientation_error_degrees,
        ]
        .map(f64::to_bits)
    };
    for ik in [
        FitOptions::default_ik(),
        IkBackend::Numerical(NumericalOptions::default()),
    ] {
        let opts = FitOptions::default().ik(ik).parallel(false);
        let (out, full) = fit_motion(sk, m, &p.constraints, &[], p.height, &opts).unwrap();
        assert!(full.levels.iter().all(|l| l.max_error_percent > 0.0));
        for k in 1..=opts.levels {
            let (_, short) = fit_motion(
                sk,
                m,
                &p.constraints,
                &[],
                p.height,
                &opts.clone().levels(k),
            )
            .unwrap();
            assert_eq!(
                bits(&short.levels[k - 1]),
                bits(&full.levels[k - 1]),
                "level {k}"
            );
            assert_eq!(
                short.initial_max_error_percent.to_bits(),
                full.initial_max_error_percent.to_bits()
            );
        }
        let (out_t, tol) = fit_motion(
            sk,
            m,
            &p.constraints,
            &[],
            p.height,
            &opts.clone().tolerance_percent(1e-9),
        )
        .unwrap();
        assert_eq!(out_t, out);
        assert_eq!(tol.levels.len(), full.levels.len());
        for (a, b) in tol.levels.iter().zip(&full.levels) {
            assert_eq!(bits(a), bits(b));
        }
    }
}

/// A coarse level solves every `⌊s/n⌋`-th constrained frame and both ends
/// of every run (an isolated constraint is a run of one); a level of
/// fewer than `2n` frames per knot, or `n = 0`, solves them all.
#[test]
fn coarse_levels_sample_every_few_frames_and_keep_every_run_end() {
    let frames: Vec<usize> = (3..40).chain([50]).chain(60..70).collect();
    let o = FitOptions::default();
    let kept: Vec<usize> = o
        .level_samples(&frames, 16.0)
        .unwrap()
        .iter()
        .map(|&j| frames[j])
        .collect();
    assert_eq!(
        kept,
        vec![3, 4, 8, 12, 16, 20, 24, 28, 32, 36, 39, 50, 60, 64, 68, 69]
    );
    let o = |n: f64| FitOptions::default().samples_per_knot(n);
    assert!(o(4.0).level_samples(&frames, 8.0).unwrap().len() > kept.len());
    assert!(o(4.0).level_samples(&frames, 7.9).is_none());
    assert!(o(0.0).level_samples(&frames, 16.0).is_none());
}

/// Solving IK at a few frames per knot on the coarse levels ends where
/// solving every frame does: the same level-4 errors within 0.01 % of the
/// height, after fewer IK solves, and from the same initial errors (that
/// a sampled level's errors are those of every constrained frame is
/// `errors_measured_by_the_next_level_are_those_measured_after_it`, whose
/// default fit samples its first two levels). Bad counts are refused.
#[test]
fn sampled_coarse_levels_end_where_every_frame_does() {
    let clip = crate::example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let p = crate::terrain_walk_problem(&clip, &crate::BenchOptions::default()).unwrap();
    let fit = |n: f64| {
        let opts = FitOptions::default().samples_per_knot(n).parallel(false);
        fit_motion(sk, m, &p.constraints, &[], p.height, &opts)
            .unwrap()
            .1
    };
    let (sampled, every) = (fit(4.0), fit(0.0));
    let (a, b) = (sampled.levels.last().unwrap(), every.levels.last().unwrap());
    assert!(
        (a.max_error_percent - b.max_error_percent).abs() < 0.01,
        "{} against {}",
        a.max_error_percent,
        b.max_error_percent
    );
    assert!((a.mean_error_percent - b.mean_error_percent).abs() < 0.01);
    assert!(sampled.levels[0].ik_iterations < every.levels[0].ik_iterations);
    assert_eq!(
        sampled.initial_max_error_percent.to_bits(),
        every.initial_max_error_percent.to_bits()
    );
    for bad in [f64::NAN, -1.0, f64::INFINITY] {
        let opts = FitOptions::default().samples_per_knot(bad);
        let e = fit_motion(sk, m, &p.constraints, &[], p.height, &opts).unwrap_err();
        assert!(e.to_string().contains("IK answers per knot"), "{e}");
    }
}
