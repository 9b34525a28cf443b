//! Property tests of the laws stated in quatmap's docs.

use std::f64::consts::PI;

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use quatmap::{
    Displacement, Pose, exp, log, make_hemisphere_continuous, pose_distance, right_jacobian,
    right_jacobian_inverse, rotated_point_jacobian,
};

// The strategies of `quatmap::strategies`, compiled into this test from the
// same file rather than through quatmap's `proptest` feature: a dev-dependency
// that turns the feature on would give quatmap other features under
// `cargo test --workspace` than under `cargo build`, and so rebuild quatmap and
// every crate above it between the two.
#[path = "../src/strategies.rs"]
#[allow(dead_code, unreachable_pub)]
mod strategies;
use strategies::{displacement, pose, rotation_vector, rotation_vector_near_pi, unit_quat, vec3};

/// Angle between two rotations, ignoring quaternion sign.
fn rot_angle(a: DQuat, b: DQuat) -> f64 {
    let d = a.dot(b).abs().min(1.0);
    2.0 * d.acos()
}

fn same_rotation(a: DQuat, b: DQuat, tol: f64) -> bool {
    // |a·b| = 1 for the same rotation; compare componentwise up to sign,
    // which is better conditioned than acos near 1.
    (a - b).length().min((a + b).length()) <= tol
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn log_exp_is_identity_inside_the_ball(v in rotation_vector(PI - 1e-9)) {
        let back = log(exp(v));
        prop_assert!((back - v).length() <= 1e-12 * (1.0 + v.length()),
            "v = {v}, log(exp(v)) = {back}, diff {}", (back - v).length());
    }

    #[test]
    fn exp_log_is_identity_up_to_sign(q in unit_quat()) {
        let back = exp(log(q));
        prop_assert!(same_rotation(back, q, 1e-14), "q = {q}, exp(log(q)) = {back}");
        prop_assert!(log(q).length() <= PI + 1e-15);
    }

    #[test]
    fn exp_is_unit_and_matches_glam(v in vec3(20.0)) {
        let q = exp(v);
        prop_assert!((q.length() - 1.0).abs() < 1e-15);
        let g = DQuat::from_scaled_axis(v);
        prop_assert!(same_rotation(q, g, 1e-13), "ours {q}, glam {g}");
    }

    #[test]
    fn exp_log_agree_with_nalgebra(v in rotation_vector(PI - 1e-6)) {
        let na_q = nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(v.x, v.y, v.z));
        let ours = exp(v);
        let theirs = DQuat::from_xyzw(na_q.i, na_q.j, na_q.k, na_q.w);
        prop_assert!(same_rotation(ours, theirs, 1e-13), "ours {ours}, nalgebra {theirs}");
        let na_log = na_q.scaled_axis();
        let ours_log = log(ours);
        let na_log = DVec3::new(na_log.x, na_log.y, na_log.z);
        prop_assert!((ours_log - na_log).length() < 1e-10 * (1.0 + v.length()),
            "log ours {ours_log}, nalgebra {na_log}");
    }

    #[test]
    fn oplus_then_ominus_gives_back_d(m in pose(6), d in displacement(6, PI - 1e-6)) {
        let back = m.oplus(&d).ominus(&m);
        for (a, b) in back.vectors.iter().zip(&d.vectors) {
            prop_assert!((*a - *b).length() <= 1e-11 * (1.0 + b.length()),
                "got {a}, want {b}");
        }
    }

    #[test]
    fn ominus_then_oplus_gives_back_m(m0 in pose(6), m in pose(6)) {
        let m2 = m0.oplus(&m.ominus(&m0));
        prop_assert!((m2.root_position - m.root_position).length() < 1e-12);
        for (a, b) in m2.rotations.iter().zip(&m.rotations) {
            prop_assert!(same_rotation(*a, *b, 1e-13), "{a} vs {b}");
        }
        prop_assert!(pose_distance(&m2, &m) < 1e-7);
    }

    #[test]
    fn right_jacobian_matches_central_differences(v in rotation_vector(3.0), dir in vec3(1.0)) {
        // exp(v + h·dir) ≈ exp(v)·exp(h·J_r(v)·dir): differentiate
        // log(exp(v)⁻¹·exp(v + h·dir)) at h = 0.
        let h = 1e-6;
        let q0 = exp(v).conjugate();
        let fd = (log(q0 * exp(v + dir * h)) - log(q0 * exp(v - dir * h))) / (2.0 * h);
        let an = right_jacobian(v) * dir;
        prop_assert!((fd - an).length() < 1e-7 * (1.0 + dir.length()), "fd {fd}, analytic {an}");
    }

    #[test]
    fn right_jacobian_inverse_is_inverse(v in rotation_vector(PI)) {
        let p = right_jacobian(v) * right_jacobian_inverse(v);
        let e = (p - glam::DMat3::IDENTITY).to_cols_array().iter().map(|x| x.abs()).fold(0.0, f64::max);
        prop_assert!(e < 1e-12, "J·J⁻¹ − I max {e}");
    }

    #[test]
    fn right_jacobian_inverse_is_log_derivative(v in rotation_vector(3.0), w in vec3(1.0)) {
        let h = 1e-6;
        let q = exp(v);
        let fd = (log(q * exp(w * h)) - log(q * exp(-w * h))) / (2.0 * h);
        let an = right_jacobian_inverse(v) * w;
        prop_assert!((fd - an).length() < 1e-6 * (1.0 + w.length()), "fd {fd}, analytic {an}");
    }

    #[test]
    fn rotated_point_jacobian_matches_central_differences(
        q0 in unit_quat(), v in rotation_vector(3.0), p in vec3(2.0), dir in vec3(1.0)
    ) {
        let h = 1e-6;
        let f = |x: DVec3| (q0 * exp(x)) * p;
        let fd = (f(v + dir * h) - f(v - dir * h)) / (2.0 * h);
        let an = rotated_point_jacobian(q0, v, p) * dir;
        prop_assert!((fd - an).length() < 1e-7 * (1.0 + p.length()), "fd {fd}, analytic {an}");
    }

    #[test]
    fn no_nan_near_pi(v in rotation_vector_near_pi()) {
        let q = exp(v);
        prop_assert!(q.is_finite());
        let l = log(q);
        prop_assert!(l.is_finite() && l.length() <= PI + 1e-12);
        prop_assert!(same_rotation(exp(l), q, 1e-14));
        prop_assert!(right_jacobian(v).is_finite() && right_jacobian_inverse(v).is_finite());
    }

    #[test]
    fn hemisphere_continuity(qs in proptest::collection::vec(unit_quat(), 1..50)) {
        let mut fixed = qs.clone();
        make_hemisphere_continuous(&mut fixed);
        for w in fixed.windows(2) {
            prop_assert!(w[0].dot(w[1]) >= 0.0);
        }
        for (a, b) in fixed.iter().zip(&qs) {
            prop_assert!(*a == *b || *a == -*b);
        }
    }

    #[test]
    fn flat_and_one_vector_oplus_are_oplus(m in pose(5), d in displacement(5, 3.0), zero in 0usize..6) {
        // With one rotation vector zero: that joint keeps its bits.
        let mut d = d;
        d.vectors[zero] = DVec3::ZERO;
        let expected = m.oplus(&d);
        let mut flat = m.clone();
        flat.oplus_assign_flat(&d.to_flat());
        let mut one = m.clone();
        for (i, v) in d.vectors.iter().enumerate().rev() {
            one.oplus_assign_at(i, *v);
        }
        for got in [&flat, &one] {
            prop_assert_eq!(got.root_position, expected.root_position);
            for (i, (a, b)) in got.rotations.iter().zip(&expected.rotations).enumerate() {
                prop_assert!((*a - *b).length() < 1e-15, "rotation {}: {:?} vs {:?}", i, a, b);
                if d.vectors[i + 1] == DVec3::ZERO {
                    prop_assert_eq!(a.to_array().map(f64::to_bits), m.rotations[i].to_array().map(f64::to_bits));
                }
            }
        }
    }

    #[test]
    fn summing_levels_is_not_composing(
        m in pose(4),
        d1 in displacement(4, 1.5),
        d2 in displacement(4, 1.5),
    ) {
        // The paper's warning: (m ⊕ d1) ⊕ d2 ≠ m ⊕ (d1 + d2) unless the
        // rotation vectors are parallel.
        let composed = m.oplus(&d1).oplus(&d2);
        let summed_vectors = d1.vectors.iter().zip(&d2.vectors).map(|(a, b)| *a + *b).collect();
        let summed = m.oplus(&Displacement::new(summed_vectors));
        // Root positions do add.
        prop_assert!((composed.root_position - summed.root_position).length() < 1e-12);
        // Rotations differ by about |v1 × v2| / 2 (BCH); check where that is large.
        for i in 0..4 {
            let (a, b) = (d1.vectors[i + 1], d2.vectors[i + 1]);
            let bch = 0.5 * a.cross(b).length();
            if bch > 0.05 {
                let diff = rot_angle(composed.rotations[i], summed.rotations[i]);
                prop_assert!(diff > 0.2 * bch, "rotation {i}: diff {diff}, BCH estimate {bch}");
            }
        }
    }
}

#[test]
fn summing_levels_differs_for_a_generic_case() {
    let m = Pose::identity(1);
    let d1 = Displacement::new(vec![DVec3::ZERO, DVec3::new(0.8, 0.0, 0.0)]);
    let d2 = Displacement::new(vec![DVec3::ZERO, DVec3::new(0.0, 0.9, 0.0)]);
    let composed = m.oplus(&d1).oplus(&d2);
    let summed = m.oplus(&Displacement::new(vec![
        DVec3::ZERO,
        DVec3::new(0.8, 0.9, 0.0),
    ]));
    let diff = rot_angle(composed.rotations[0], summed.rotations[0]);
    assert!(diff > 0.3, "composition and sum differ by only {diff} rad");
}

#[test]
fn no_nan_for_tiny_and_huge_vectors() {
    let mut s = 1.0f64;
    while s > 1e-300 {
        for dir in [DVec3::X, DVec3::new(1.0, -2.0, 0.5).normalize()] {
            let v = dir * s;
            let q = exp(v);
            assert!(
                q.is_finite() && (q.length() - 1.0).abs() < 1e-15,
                "exp({v}) = {q}"
            );
            let l = log(q);
            assert!(l.is_finite(), "log(exp({v})) = {l}");
            if s < 3.0 {
                assert!(
                    (l - v).length() <= 1e-15 * s.max(1e-300) * 4.0 + 1e-300,
                    "log(exp({v})) = {l}"
                );
            }
            assert!(right_jacobian(v).is_finite() && right_jacobian_inverse(v).is_finite());
        }
        s *= 0.1;
    }
    for big in [1e10, 1e100, 1e200, 1e300, f64::MAX] {
        let q = exp(DVec3::new(big, -big, big));
        assert!(
            q.is_finite() && (q.length() - 1.0).abs() < 1e-12,
            "exp({big}) = {q}"
        );
        assert!(log(q).is_finite());
    }
    assert_eq!(log(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0)), DVec3::ZERO);
    let sub = log(DQuat::from_xyzw(1e-310, 0.0, 0.0, 1.0)).x;
    assert!((sub - 2e-310).abs() < 1e-320, "subnormal log {sub}");
}

#[test]
fn log_at_pi_plus_minus_1e_12() {
    for axis in [DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 1.0).normalize()] {
        for eps in [-1e-12, 0.0, 1e-12] {
            let v = axis * (PI + eps);
            let l = log(exp(v));
            assert!(l.is_finite());
            assert!(
                (l.length() - (PI - eps.abs())).abs() < 1e-11,
                "|log| = {}",
                l.length()
            );
            // Continuous in direction: along ±axis, never sideways.
            assert!(l.normalize().dot(axis).abs() > 1.0 - 1e-12);
        }
    }
}

#[test]
fn log_is_continuous_across_small_angles() {
    // Across the series/closed-form switches (exp at |v| = 0.2, log at
    // tan(θ/2) = 0.1) the result must not jump.
    let axis = DVec3::new(0.3, -0.4, 0.5).normalize();
    for t in [0.99e-4, 1e-4, 1.01e-4, 2e-4] {
        let v = axis * t;
        assert!((log(exp(v)) - v).length() < 1e-19, "t = {t}");
    }
    let at = 2.0 * 0.1f64.atan();
    for t in [0.2 - 1e-12, 0.2, 0.2 + 1e-12, at - 1e-12, at, at + 1e-12] {
        let v = axis * t;
        assert!((log(exp(v)) - v).length() < 1e-16, "t = {t}");
    }
}

/// The sine and cosine series `exp` sums below `|v| = 0.2` agree with
/// `sin_cos` to a few ulps on both sides of the switch.
#[test]
fn exp_series_matches_sin_cos() {
    let mut worst = 0.0f64;
    for i in 0..20_000 {
        let t = 0.3 * f64::from(i) / 20_000.0;
        let axis = DVec3::new(1.0, f64::from(i % 7) - 3.0, 0.5).normalize();
        let q = exp(axis * t);
        let (s, c) = (0.5 * t).sin_cos();
        let r = DQuat::from_xyzw(axis.x * s, axis.y * s, axis.z * s, c);
        worst = worst.max((q - r).length());
    }
    assert!(worst < 4e-16, "worst difference {worst:e}");
}

/// The arctangent series `log` sums below `tan(θ/2) = 0.1` agrees with
/// `2·atan2(s, w)·xyz/s` to a few ulps, on both sides of the switch and
/// at the angles displacements have, and round-trips through `exp`.
#[test]
fn log_series_matches_atan2() {
    let mut worst = 0.0f64;
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..20_000 {
        let axis = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.5).normalize();
        // θ up to 0.3 rad (tan(θ/2) up to 0.15): the series and atan2.
        let theta = if i % 2 == 0 {
            0.3 * next()
        } else {
            2.0 * 0.1f64.atan() * (0.999 + 0.002 * next())
        };
        let q = DQuat::from_axis_angle(axis, theta);
        let xyz = DVec3::new(q.x, q.y, q.z);
        let s = xyz.length();
        let reference = xyz * (2.0 * s.atan2(q.w) / s);
        let v = log(q);
        worst = worst.max((v - reference).length() / reference.length());
        assert!(
            (exp(v) * DVec3::X - q * DVec3::X).length() < 4e-16,
            "{theta}"
        );
    }
    assert!(worst < 1e-15, "worst relative difference {worst:e}");
}
