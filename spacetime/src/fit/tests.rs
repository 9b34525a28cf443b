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
