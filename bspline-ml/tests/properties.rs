//! Laws of the single-level fit, the multilevel fit and the refinement,
//! checked against independent computation.

#![allow(clippy::unwrap_used)] // Test helpers outside #[test] functions unwrap too.

use bspline_ml::{
    Domain, Error, FitScratch, KnotSpacing, Knots, Multilevel, MultilevelOptions, ResidualNorm,
    UniformSpline,
};
use proptest::prelude::*;

/// Small deterministic generator (SplitMix64) for fixed test data.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

fn knots(t0: f64, t1: f64, s: f64) -> Knots {
    Knots::new(Domain::new(t0, t1).unwrap(), KnotSpacing::new(s).unwrap()).unwrap()
}

/// Scattered data over `[0, len]`: a smooth signal plus noise, `dim` components.
fn scattered(seed: u64, count: usize, len: f64, dim: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng(seed);
    let params: Vec<f64> = (0..count).map(|_| rng.range(0.0, len)).collect();
    let mut values = Vec::with_capacity(count * dim);
    for &t in &params {
        for c in 0..dim {
            let f = (t * 0.05 * (c + 1) as f64).sin() + 0.3 * (t * 0.31 + c as f64).cos();
            values.push(f + 0.1 * rng.range(-1.0, 1.0));
        }
    }
    (params, values)
}

fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol,
        "{what}: {a} vs {b} (difference {:e})",
        (a - b).abs()
    );
}

/// Sum of squared residuals before any level and after each level,
/// computed independently of the fitter (level by level, by evaluation).
fn squared_residual_history(fit: &Multilevel, params: &[f64], values: &[f64]) -> Vec<f64> {
    let dim = fit.dim();
    let mut res = values.to_vec();
    let mut out = vec![values.iter().map(|x| x * x).sum::<f64>()];
    let mut f = vec![0.0; dim];
    for level in fit.levels() {
        for (i, &t) in params.iter().enumerate() {
            level.eval_into(t, &mut f);
            for c in 0..dim {
                res[i * dim + c] -= f[c];
            }
        }
        out.push(res.iter().map(|x| x * x).sum());
    }
    out
}

#[test]
fn residuals_non_increasing_fixed_case() {
    // A smooth signal at 400 scattered frames: both the max residual and the
    // sum of squares fall level by level.
    let mut rng = Rng(7);
    let params: Vec<f64> = (0..400).map(|_| rng.range(0.0, 1000.0)).collect();
    let values: Vec<f64> = params
        .iter()
        .flat_map(|&t| {
            [
                (t * 0.01).sin() + 2.0,
                (t * 0.023).cos(),
                0.5 * (t * 0.004).sin(),
            ]
        })
        .collect();
    let opts = MultilevelOptions::default()
        .levels(8)
        .coarsest_spacing(128.0);
    let fit = Multilevel::fit(
        Domain::new(0.0, 1000.0).unwrap(),
        3,
        &params,
        &values,
        &opts,
    )
    .unwrap();
    let h = fit.residual_history();
    assert_eq!(h.len(), 9);
    for (k, w) in h.windows(2).enumerate() {
        assert!(
            w[1] <= w[0],
            "level {k}: max residual rose from {} to {}",
            w[0],
            w[1]
        );
    }
    let sq = squared_residual_history(&fit, &params, &values);
    for (k, w) in sq.windows(2).enumerate() {
        assert!(
            w[1] <= w[0],
            "level {k}: squared residual rose from {} to {}",
            w[0],
            w[1]
        );
    }
    // Independent check of the reported residual: evaluate the sum directly.
    let mut out = [0.0; 3];
    let mut max = 0.0f64;
    for (i, &t) in params.iter().enumerate() {
        fit.eval_into(t, &mut out);
        for c in 0..3 {
            max = max.max((values[i * 3 + c] - out[c]).abs());
        }
    }
    assert_close(max, fit.max_residual(), 1e-12, "max residual");
    assert!(fit.max_residual() < 1e-3 * h[0], "history {h:?}");
}

#[test]
fn max_residual_is_not_monotone_in_general() {
    // Eq. 2 is a local quasi-interpolant, not a projection: on rough data a
    // level can raise the max residual at one point while lowering the sum of
    // squares (found by proptest; kept as documentation of the behaviour).
    let params = [0.0, 0.800139794234006, 0.0, 0.9529202001170155, 0.0];
    let values = [0.0, 9.904604031224109, 0.0, -9.01443283026136, 0.0];
    let opts = MultilevelOptions::default().levels(1).coarsest_spacing(2.4);
    let fit = Multilevel::fit(Domain::new(0.0, 1.0).unwrap(), 1, &params, &values, &opts).unwrap();
    let h = fit.residual_history();
    assert!(h[1] > h[0], "{h:?}");
    let sq = squared_residual_history(&fit, &params, &values);
    assert!(sq[1] < sq[0], "{sq:?}");
}

#[test]
fn tolerance_stops_early_and_euclidean_norm() {
    let (params, values) = scattered(11, 300, 500.0, 2);
    let domain = Domain::new(0.0, 500.0).unwrap();
    let all = Multilevel::fit(
        domain,
        2,
        &params,
        &values,
        &MultilevelOptions::default().levels(6),
    )
    .unwrap();
    let tol = all.residual_history()[3];
    let some = Multilevel::fit(
        domain,
        2,
        &params,
        &values,
        &MultilevelOptions::default().levels(6).tolerance(tol),
    )
    .unwrap();
    assert_eq!(some.levels().len(), 3);
    assert_eq!(some.max_residual(), tol);
    let eu = Multilevel::fit(
        domain,
        2,
        &params,
        &values,
        &MultilevelOptions::default()
            .levels(2)
            .residual_norm(ResidualNorm::Euclidean),
    )
    .unwrap();
    let first = ResidualNorm::Euclidean.max_over_rows(&values, 2);
    assert_eq!(eu.residual_history()[0], first);
    assert_eq!(eu.residual_norm(), ResidualNorm::Euclidean);
}

#[test]
fn interpolates_points_four_spacings_apart() {
    // Distinct integer frames with spacing 1/4: neighbours are ≥ 4 spacings
    // apart, so no control point sees two points and Eq. 2 interpolates.
    let mut rng = Rng(3);
    let mut params = Vec::new();
    let mut frame = 0.0;
    while frame <= 200.0 {
        params.push(frame);
        frame += (1.0 + 3.0 * rng.next_f64()).floor();
    }
    let values: Vec<f64> = params
        .iter()
        .flat_map(|_| [rng.range(-5.0, 5.0), rng.range(-5.0, 5.0)])
        .collect();
    let k = knots(0.0, 200.0, 0.25);
    let s = UniformSpline::fit(k, 2, &params, &values).unwrap();
    for (i, &t) in params.iter().enumerate() {
        let f = s.eval(t);
        for c in 0..2 {
            assert_close(
                f[c],
                values[2 * i + c],
                1e-9,
                &format!("point {i} at {t}, component {c}"),
            );
        }
    }
    // As the last of several levels, the multilevel fit interpolates too.
    let opts = MultilevelOptions::default().levels(6).coarsest_spacing(8.0);
    let fit =
        Multilevel::fit(Domain::new(0.0, 200.0).unwrap(), 2, &params, &values, &opts).unwrap();
    assert!(
        fit.max_residual() < 1e-9,
        "max residual {}",
        fit.max_residual()
    );
}

#[test]
fn partition_of_unity_reproduces_constant_control_points() {
    // Σ_k B_k = 1: equal control points give that constant everywhere,
    // including the overhang of the knot range past the domain.
    let k = knots(0.0, 31.0, 3.0);
    let s = UniformSpline::from_control(k, 2, [2.5, -1.0].repeat(k.control_count())).unwrap();
    for i in 0..=330 {
        let t = i as f64 * 0.1;
        let f = s.eval(t);
        assert_close(f[0], 2.5, 1e-14, &format!("t {t}"));
        assert_close(f[1], -1.0, 1e-14, &format!("t {t}"));
    }
}

#[test]
fn empty_data_is_the_zero_function() {
    let k = knots(-3.0, 40.0, 2.5);
    let s = UniformSpline::fit(k, 4, &[], &[]).unwrap();
    assert!(s.control().iter().all(|&c| c == 0.0));
    assert_eq!(s.control().len(), k.control_count() * 4);
    let fit = Multilevel::fit(k.domain(), 4, &[], &[], &MultilevelOptions::default()).unwrap();
    assert!(fit.levels().is_empty());
    assert_eq!(fit.max_residual(), 0.0);
    assert_eq!(fit.eval(10.0), vec![0.0; 4]);
    assert!(fit.to_spline().control().iter().all(|&c| c == 0.0));
}

#[test]
fn together_equals_one_by_one() {
    let dim = 5;
    let (params, values) = scattered(21, 250, 300.0, dim);
    let domain = Domain::new(0.0, 300.0).unwrap();
    let k = Knots::new(domain, KnotSpacing::new(3.5).unwrap()).unwrap();
    let together = UniformSpline::fit(k, dim, &params, &values).unwrap();
    let opts = MultilevelOptions::default()
        .levels(5)
        .coarsest_spacing(40.0);
    let ml = Multilevel::fit(domain, dim, &params, &values, &opts).unwrap();
    let mut frames_together = vec![0.0; 301 * dim];
    together.eval_frames_into(0..301, &mut frames_together);
    for c in 0..dim {
        let column: Vec<f64> = values.iter().skip(c).step_by(dim).copied().collect();
        let alone = UniformSpline::fit(k, 1, &params, &column).unwrap();
        for (row, &b) in alone.control().iter().enumerate() {
            assert_eq!(
                together.control()[row * dim + c].to_bits(),
                b.to_bits(),
                "component {c} row {row}"
            );
        }
        let mut frames_alone = vec![0.0; 301];
        alone.eval_frames_into(0..301, &mut frames_alone);
        for (f, &v) in frames_alone.iter().enumerate() {
            assert_eq!(
                frames_together[f * dim + c].to_bits(),
                v.to_bits(),
                "component {c} frame {f}"
            );
        }
        let ml_alone = Multilevel::fit(domain, 1, &params, &column, &opts).unwrap();
        for (lt, la) in ml.levels().iter().zip(ml_alone.levels()) {
            for (row, &b) in la.control().iter().enumerate() {
                assert_eq!(
                    lt.control()[row * dim + c].to_bits(),
                    b.to_bits(),
                    "ml component {c} row {row}"
                );
            }
        }
    }
}

#[test]
fn frames_eval_matches_pointwise_eval() {
    let (params, values) = scattered(5, 100, 99.0, 3);
    let s = UniformSpline::fit(knots(0.0, 99.0, 1.7), 3, &params, &values).unwrap();
    let mut out = vec![0.0; 50 * 3];
    s.eval_frames_into(20..70, &mut out);
    for f in 20..70 {
        let v = s.eval(f as f64);
        assert_eq!(&out[(f - 20) * 3..(f - 19) * 3], v.as_slice(), "frame {f}");
    }
}

#[test]
fn refit_with_reuses_and_matches_fit() {
    let (params, values) = scattered(9, 120, 100.0, 4);
    let k = knots(0.0, 100.0, 2.0);
    let mut scratch = FitScratch::new();
    let mut s = UniformSpline::fit_with(k, 4, &params[..60], &values[..240], &mut scratch).unwrap();
    s.refit_with(&params, &values, &mut scratch).unwrap();
    assert_eq!(s, UniformSpline::fit(k, 4, &params, &values).unwrap());
}

#[test]
fn merged_spline_equals_sum_of_levels() {
    let (params, values) = scattered(13, 500, 777.0, 3);
    let domain = Domain::new(0.0, 777.0).unwrap();
    // 777 / 50 is not an integer: the knot range overhangs the domain.
    let opts = MultilevelOptions::default()
        .levels(6)
        .coarsest_spacing(50.0);
    let fit = Multilevel::fit(domain, 3, &params, &values, &opts).unwrap();
    let merged = fit.to_spline();
    assert_eq!(merged.knots(), fit.levels()[5].knots());
    let end = merged.knots().knot_end();
    let mut max_diff = 0.0f64;
    for k in 0..=20_000 {
        let t = end * k as f64 / 20_000.0;
        let (a, b) = (fit.eval(t), merged.eval(t));
        for c in 0..3 {
            max_diff = max_diff.max((a[c] - b[c]).abs());
        }
    }
    assert!(max_diff <= 1e-12, "merged vs sum differ by {max_diff:e}");
    // Frames too, through both fast paths.
    let mut sum = vec![0.0; 778 * 3];
    let mut one = vec![0.0; 778 * 3];
    fit.eval_frames_into(0..778, &mut sum);
    merged.eval_frames_into(0..778, &mut one);
    for (a, b) in sum.iter().zip(&one) {
        assert_close(*a, *b, 1e-12, "frames");
    }
    // The coarse level refined to the finest knots is the same function.
    let coarse = &fit.levels()[0];
    let refined = coarse.refine_to(merged.knots()).unwrap();
    for k in 0..=1000 {
        let t = end * k as f64 / 1000.0;
        assert_close(coarse.eval(t)[1], refined.eval(t)[1], 1e-12, "refine_to");
    }
}

#[test]
fn option_and_data_errors() {
    let domain = Domain::new(0.0, 10.0).unwrap();
    let fit = |opts: MultilevelOptions, params: &[f64], values: &[f64]| {
        Multilevel::fit(domain, 1, params, values, &opts)
    };
    let ok = MultilevelOptions::default();
    assert!(matches!(
        fit(ok.coarsest_spacing(0.0), &[], &[]),
        Err(Error::InvalidSpacing { .. })
    ));
    assert!(matches!(
        fit(ok.coarsest_spacing(f64::NAN), &[], &[]),
        Err(Error::InvalidSpacing { .. })
    ));
    assert!(matches!(
        fit(ok.levels(0), &[], &[]),
        Err(Error::InvalidLevels { value: 0, .. })
    ));
    assert!(matches!(
        fit(ok.levels(1000), &[], &[]),
        Err(Error::InvalidLevels { value: 1000, .. })
    ));
    assert!(matches!(
        fit(ok.tolerance(-1.0), &[], &[]),
        Err(Error::InvalidTolerance { .. })
    ));
    assert!(matches!(
        fit(ok.tolerance(f64::NAN), &[], &[]),
        Err(Error::InvalidTolerance { .. })
    ));
    assert!(matches!(
        fit(ok, &[1.0, 11.0], &[0.0, 0.0]),
        Err(Error::ParamOutOfDomain { index: 1, .. })
    ));
    assert!(matches!(
        fit(ok, &[f64::INFINITY], &[0.0]),
        Err(Error::NonFiniteParam { index: 0, .. })
    ));
    assert!(matches!(
        fit(ok, &[1.0, 2.0], &[0.0, f64::NAN]),
        Err(Error::NonFiniteValue {
            index: 1,
            component: 0,
            ..
        })
    ));
    let k = Knots::new(domain, KnotSpacing::new(2.0).unwrap()).unwrap();
    assert!(matches!(
        UniformSpline::from_control(k, 1, vec![0.0; 3]),
        Err(Error::ControlLength {
            expected: 8,
            got: 3
        })
    ));
    assert!(matches!(
        UniformSpline::zero(k, 0),
        Err(Error::ZeroDimension)
    ));
    let msg = fit(ok, &[1.0, 11.0], &[0.0, 0.0]).unwrap_err().to_string();
    assert!(msg.contains("point 1") && msg.contains("11"), "{msg}");
}

fn data_strategy() -> impl Strategy<Value = (f64, f64, Vec<(f64, [f64; 2])>)> {
    (1.0f64..200.0, 0.3f64..20.0).prop_flat_map(|(len, s)| {
        let point = (0.0..=len, prop::array::uniform2(-10.0f64..10.0));
        (Just(len), Just(s), prop::collection::vec(point, 0..120))
    })
}

fn values_row(s: &UniformSpline, i: usize) -> Vec<f64> {
    s.control()[2 * i..2 * (i + 1)].to_vec()
}

fn split(points: &[(f64, [f64; 2])]) -> (Vec<f64>, Vec<f64>) {
    (
        points.iter().map(|p| p.0).collect(),
        points.iter().flat_map(|p| p.1).collect(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    // Refitting only the control points around the changed values gives the
    // full fit of the new data, bit for bit; a range short of them does not
    // (when the change matters), so the test can fail.
    #[test]
    fn refitting_the_controls_around_a_change_equals_the_full_fit(
        (len, s, points) in data_strategy(),
        pick in 0.0f64..1.0,
        x in -10.0f64..10.0,
    ) {
        prop_assume!(!points.is_empty());
        // Half the cases ascending (the binary-searched path), half not.
        let mut points = points;
        if pick < 0.5 {
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        let (params, values) = split(&points);
        let k = knots(0.0, len, s);
        let mut scratch = FitScratch::new();
        let mut spline = UniformSpline::fit_with(k, 2, &params, &values, &mut scratch).unwrap();
        let j = ((pick * points.len() as f64) as usize).min(points.len() - 1);
        let mut values2 = values.clone();
        values2[2 * j] = x;
        values2[2 * j + 1] = -x;
        let full = UniformSpline::fit(k, 2, &params, &values2).unwrap();
        let (i, _) = k.locate(params[j]);
        let mut short = spline.clone();
        spline.refit_controls_with(&params, &values2, i..i + 4, &mut scratch).unwrap();
        prop_assert_eq!(&spline, &full);
        let stale = values_row(&short, i + 3) != values_row(&full, i + 3);
        short.refit_controls_with(&params, &values2, i..i + 3, &mut scratch).unwrap();
        // Control point i + 3 was not recomputed: where the change moved
        // it, the short refit is not the full fit.
        prop_assert_eq!(short != full, stale);
        prop_assert!(spline.refit_controls_with(&params, &values2, 0..k.control_count() + 1, &mut scratch).is_err());
    }

    // No property of the form "residuals never rise level by level" is
    // tested on arbitrary data: Eq. 2 is a quasi-interpolant, not a
    // projection, and proptest found data where both the max and the sum of
    // squared residuals rise at a level (see
    // `max_residual_is_not_monotone_in_general`). Smooth data is checked in
    // the fixed cases above.

    #[test]
    fn interpolates_when_sparse(s in 0.2f64..5.0, gaps in prop::collection::vec(4.0f64..9.0, 1..40), x in prop::collection::vec(-10.0f64..10.0, 40)) {
        let mut params = vec![0.0];
        for g in &gaps {
            let last = *params.last().unwrap();
            params.push(last + g * s);
        }
        let len = *params.last().unwrap();
        let values = &x[..params.len()];
        let k = knots(0.0, len, s);
        let spline = UniformSpline::fit(k, 1, &params, values).unwrap();
        for (i, &t) in params.iter().enumerate() {
            let f = spline.eval(t)[0];
            prop_assert!((f - values[i]).abs() < 1e-9, "point {i} at {t}: {f} vs {}", values[i]);
        }
    }

    #[test]
    fn a_point_changes_only_nearby((len, s, points) in data_strategy(), extra in 0.0f64..1.0, x in -10.0f64..10.0) {
        let (params, values) = split(&points);
        let k = knots(0.0, len, s);
        let t_new = extra * len;
        let before = UniformSpline::fit(k, 2, &params, &values).unwrap();
        let mut params2 = params.clone();
        let mut values2 = values.clone();
        params2.push(t_new);
        values2.extend([x, -x]);
        let after = UniformSpline::fit(k, 2, &params2, &values2).unwrap();
        // Control points: only b_j with t_new in [t_j − 2s, t_j + 2s) may change.
        for row in 0..k.control_count() {
            let t_j = (row as f64 - 1.0) * s;
            let seen = t_j - 2.0 * s <= t_new && t_new < t_j + 2.0 * s;
            let last_interval_end = (k.param(t_new) - k.intervals() as f64).abs() < 1e-12;
            if !seen && !last_interval_end {
                prop_assert_eq!(before.control_point(row), after.control_point(row), "row {}", row);
            }
        }
        // Values: unchanged at least 4 spacings away.
        for i in 0..=500 {
            let t = k.knot_end() * i as f64 / 500.0;
            if (t - t_new).abs() >= 4.0 * s {
                prop_assert_eq!(before.eval(t), after.eval(t), "t {}", t);
            }
        }
    }

    #[test]
    fn merged_equals_sum((len, s, points) in data_strategy(), levels in 1usize..7) {
        let (params, values) = split(&points);
        let opts = MultilevelOptions::default().levels(levels).coarsest_spacing(s * 4.0);
        let fit = Multilevel::fit(Domain::new(0.0, len).unwrap(), 2, &params, &values, &opts).unwrap();
        let merged = fit.to_spline();
        for i in 0..=200 {
            let t = merged.knots().knot_end() * i as f64 / 200.0;
            let (a, b) = (fit.eval(t), merged.eval(t));
            for c in 0..2 {
                prop_assert!((a[c] - b[c]).abs() <= 1e-12 * (1.0 + a[c].abs()), "t {t}: {} vs {}", a[c], b[c]);
            }
        }
    }
}
