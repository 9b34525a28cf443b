//! Limbs built from a captured reference pose (ball-jointed elbows).
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use common::*;
use std::f64::consts::PI;

use glam::{DQuat, DVec3};
use limb_ik::{LimbBuilder, LimbGoal, LimbIkError, ReferencePose, SolveOptions};
use proptest::prelude::*;

fn point() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn reference() -> impl Strategy<Value = ReferencePose> {
    (
        point(),
        unit(),
        unit(),
        0.05..1.0f64,
        0.05..1.0f64,
        rotation(),
        rotation(),
        rotation(),
        rotation(),
    )
        .prop_filter("bent", |(_, d1, d2, ..)| d1.cross(*d2).length() > 0.05)
        .prop_map(|(s, d1, d2, l1, l2, parent, qs, qe, qw)| ReferencePose {
            parent_rotation_world: parent,
            shoulder_position_world: s,
            elbow_position_world: s + d1 * l1,
            wrist_position_world: s + d1 * l1 + d2 * l2,
            shoulder_local: qs,
            elbow_local: qe,
            wrist_local: qw,
            fallback_hinge_axis_upper: None,
        })
}

fn goal_of(r: &ReferencePose) -> LimbGoal {
    LimbGoal::new(
        r.shoulder_position_world,
        r.parent_rotation_world,
        r.wrist_position_world,
    )
    .with_wrist_rotation_world(
        r.parent_rotation_world * r.shoulder_local * r.elbow_local * r.wrist_local,
    )
}

proptest! {
    /// The reference pose is the limb's swivel-0 pose at its reference hinge
    /// angle, and solving for it returns the rig's own rotations.
    #[test]
    fn reference_pose_round_trips(r in reference()) {
        let limb = LimbBuilder::from_reference_pose(&r).unwrap().build().unwrap();
        let beta = limb.reference_hinge_angle();
        prop_assert!(quat_angle(limb.elbow_local(beta), r.elbow_local) < 1e-12);
        prop_assert!(wrap(limb.hinge_angle_of(r.elbow_local).unwrap() - beta).abs() < 1e-12);
        let theta = limb.swivel_of(r.shoulder_local, beta).unwrap();
        prop_assert!(theta.abs() < 1e-9, "reference θ {theta}");
        let s = limb.solve(&goal_of(&r), 0.0, &SolveOptions::default().preferred_hinge_angle(beta)).unwrap();
        prop_assert!(quat_angle(s.shoulder_local, r.shoulder_local) < 1e-7);
        prop_assert!(quat_angle(s.elbow_local, r.elbow_local) < 1e-7);
        prop_assert!(quat_angle(s.wrist_local, r.wrist_local) < 1e-7);
        prop_assert!((s.elbow_position_world - r.elbow_position_world).length() < 1e-9);
        // The derived axis is the plane normal: across both bones.
        let upper = r.parent_rotation_world * r.shoulder_local;
        let a_world = upper * limb.hinge_axis_upper();
        let d1 = (r.elbow_position_world - r.shoulder_position_world).normalize();
        let d2 = (r.wrist_position_world - r.elbow_position_world).normalize();
        prop_assert!(a_world.dot(d1).abs() < 1e-12 && a_world.dot(d2).abs() < 1e-12);
        prop_assert!(a_world.dot(d1.cross(d2)) > 0.0);
    }

    /// Solving a captured limb for a new goal changes only the hinge angle
    /// of the elbow: the rest of its rotation (twist) is kept.
    #[test]
    fn captured_elbow_keeps_its_twist(r in reference(), offset in point(), theta in -3.0..3.0f64, q in rotation()) {
        let limb = LimbBuilder::from_reference_pose(&r).unwrap().build().unwrap();
        let l = limb.upper_length() + limb.lower_length();
        let goal = LimbGoal::new(r.shoulder_position_world, r.parent_rotation_world,
            r.wrist_position_world + offset * 0.3 * l).with_wrist_rotation_world(q);
        let s = limb.solve(&goal, theta, &SolveOptions::default()).unwrap();
        // s.elbow_local · R_ref⁻¹ is a rotation about the hinge axis.
        let delta = s.elbow_local * r.elbow_local.inverse();
        let a = limb.hinge_axis_upper();
        let v = delta.xyz();
        prop_assert!((v - v.dot(a) * a).length() < 1e-12, "{delta:?} not about {a}");
        // And the answer still meets the goal (independent FK).
        let f = fk(goal.shoulder_position_world, goal.parent_rotation_world, limb.elbow_upper(),
            limb.wrist_lower(), s.shoulder_local, s.elbow_local, s.wrist_local);
        let err = (f.wrist_world - goal.wrist_position_world).length();
        prop_assert!((err - s.residual).abs() < 1e-10 * l);
        prop_assert!(mat_angle(f.hand_world, mat(q)) < 1e-9);
    }
}

fn straight(elbow_local: DQuat, fallback: Option<DVec3>) -> ReferencePose {
    ReferencePose {
        parent_rotation_world: DQuat::from_rotation_z(0.3),
        shoulder_position_world: DVec3::new(0.1, 1.4, 0.0),
        elbow_position_world: DVec3::new(0.4, 1.4, 0.0),
        wrist_position_world: DVec3::new(0.65, 1.4, 0.0),
        shoulder_local: DQuat::from_rotation_y(0.2),
        elbow_local,
        wrist_local: DQuat::IDENTITY,
        fallback_hinge_axis_upper: fallback,
    }
}

#[test]
fn straight_reference_limb() {
    // No plane, no fallback, elbow rotation identity: no axis to find.
    assert_eq!(
        LimbBuilder::from_reference_pose(&straight(DQuat::IDENTITY, None)),
        Err(LimbIkError::StraightReferenceLimb)
    );
    // Caller's fallback axis, projected across the bone.
    let r = straight(DQuat::IDENTITY, Some(DVec3::new(0.3, 0.0, 1.0)));
    let limb = LimbBuilder::from_reference_pose(&r)
        .unwrap()
        .build()
        .unwrap();
    let bone = limb.elbow_upper().normalize();
    assert!(limb.hinge_axis_upper().dot(bone).abs() < 1e-12);
    assert!(limb.reference_hinge_angle().abs() < 1e-15);
    // Axis from the elbow's own rotation (rotation about upper-frame Z).
    let r = straight(DQuat::from_rotation_z(0.2), None);
    let limb = LimbBuilder::from_reference_pose(&r)
        .unwrap()
        .build()
        .unwrap();
    let a = limb.hinge_axis_upper();
    assert!(a.dot(limb.elbow_upper().normalize()).abs() < 1e-12);
    // The reference still round-trips.
    let s = limb
        .solve(
            &goal_of(&r),
            0.0,
            &SolveOptions::default().preferred_hinge_angle(limb.reference_hinge_angle()),
        )
        .unwrap();
    assert!(quat_angle(s.elbow_local, r.elbow_local) < 1e-7);
    assert!(quat_angle(s.shoulder_local, r.shoulder_local) < 1e-7);
}

/// The reference hinge angle and the rest rotation come from the elbow
/// rotation's half angle without evaluating it again: at hinge angles
/// next to ±π (where the angle wraps and the half angle turns by π), for
/// both signs of the quaternion, and for an elbow turned by π about an
/// axis across the hinge (no twist about it at all), the limb still
/// reproduces the elbow rotation at its reference hinge angle, and its
/// wrist there is the reference pose's.
#[test]
fn reference_hinge_angle_at_the_wrap_and_without_twist() {
    let base = ReferencePose {
        parent_rotation_world: DQuat::from_rotation_z(0.3),
        shoulder_position_world: DVec3::new(0.1, 1.4, 0.0),
        elbow_position_world: DVec3::new(0.4, 1.2, 0.05),
        wrist_position_world: DVec3::new(0.5, 0.9, 0.2),
        shoulder_local: DQuat::from_rotation_y(0.2),
        elbow_local: DQuat::IDENTITY,
        wrist_local: DQuat::from_rotation_x(0.1),
        fallback_hinge_axis_upper: None,
    };
    let a = LimbBuilder::from_reference_pose(&base)
        .unwrap()
        .build()
        .unwrap()
        .hinge_axis_upper();
    let swing = DQuat::from_axis_angle(a.any_orthonormal_vector(), 0.4);
    let eps = 1e-9;
    let mut cases = Vec::new();
    for beta in [PI - eps, -PI + eps, PI, 0.5 * PI, -0.5 * PI, 0.3] {
        let q = DQuat::from_axis_angle(a, beta) * swing;
        cases.push((q, Some(beta)));
        cases.push((-q, Some(beta)));
    }
    // π about an axis across the hinge: no twist about the hinge (the
    // half angle's sine and cosine are both at rounding level, so β_ref is
    // whatever they give; the rest rotation must still undo it).
    let across = DQuat::from_axis_angle(a.any_orthonormal_vector(), PI);
    cases.push((across, None));
    cases.push((-across, None));
    // The same exactly (s = c = 0): a bend in the z = 0 plane with
    // unrotated parent and shoulder has the hinge axis ±z, and the elbow
    // turns by π about x.
    let planar = ReferencePose {
        parent_rotation_world: DQuat::IDENTITY,
        shoulder_position_world: DVec3::new(0.0, 1.0, 0.0),
        elbow_position_world: DVec3::new(0.3, 0.8, 0.0),
        wrist_position_world: DVec3::new(0.4, 0.5, 0.0),
        shoulder_local: DQuat::IDENTITY,
        ..base
    };
    let flat = LimbBuilder::from_reference_pose(&planar)
        .unwrap()
        .build()
        .unwrap();
    assert_eq!(flat.hinge_axis_upper().x, 0.0);
    assert_eq!(flat.hinge_axis_upper().y, 0.0);
    let mut all: Vec<_> = cases.into_iter().map(|(q, b)| (base, q, b)).collect();
    all.push((planar, DQuat::from_xyzw(1.0, 0.0, 0.0, 0.0), Some(0.0)));
    all.push((planar, DQuat::from_xyzw(0.0, -1.0, 0.0, 0.0), Some(0.0)));
    for (pose, q, beta) in all {
        let r = ReferencePose {
            elbow_local: q,
            ..pose
        };
        let builder = LimbBuilder::from_reference_pose(&r).unwrap();
        let limb = builder.build().unwrap();
        let b = limb.reference_hinge_angle();
        assert!(b > -PI && b <= PI, "{b}");
        if let Some(beta) = beta {
            assert!(wrap(b - beta).abs() < 1e-9, "β_ref {b} for {beta}");
        }
        assert!(
            quat_angle(limb.elbow_local(b), q) < 1e-12,
            "{q:?}: elbow at β_ref {:?}",
            limb.elbow_local(b)
        );
        let s = limb
            .solve(
                &goal_of(&r),
                0.0,
                &SolveOptions::default().preferred_hinge_angle(b),
            )
            .unwrap();
        assert!(quat_angle(s.elbow_local, q) < 1e-7, "{q:?}");
    }
}

proptest! {
    /// `build_one_sided` limits the hinge to the reference's side of
    /// straight: the reference hinge angle is inside, one end is the
    /// straight angle (the limb's farthest reach, at the bend angle
    /// ∠(E − S, W − E) below the reference's), the other folds by π, and
    /// the mirrored bend through straight is outside.
    #[test]
    fn one_sided_limits_hold_the_reference_bend(r in reference()) {
        let builder = LimbBuilder::from_reference_pose(&r).unwrap();
        let limb = builder.build_one_sided().unwrap();
        let lim = limb.hinge_limits();
        let beta = limb.reference_hinge_angle();
        prop_assert!(lim.wrap_inside(beta).is_some());
        prop_assert!((lim.max() - lim.min() - PI).abs() < 1e-12);
        let l = limb.upper_length() + limb.lower_length();
        prop_assert!((limb.distance_for_hinge_angle(lim.min()) - limb.reach().1).abs() < 1e-9 * l);
        // A bent reference bends the positive way about its plane normal:
        // straight lies its bend angle below it.
        let u = r.elbow_position_world - r.shoulder_position_world;
        let w = r.wrist_position_world - r.elbow_position_world;
        let bend = u.cross(w).length().atan2(u.dot(w));
        prop_assert!(wrap(beta - bend - lim.min()).abs() < 1e-9, "min {} β {beta} bend {bend}", lim.min());
        let mirrored = 2.0 * lim.min() - beta;
        if bend > 1e-3 && bend < PI - 1e-3 {
            prop_assert!(lim.wrap_inside(mirrored).is_none());
        }
        // The builder's own limits are untouched by it.
        prop_assert!(builder.build().unwrap().hinge_limits().is_unlimited());
    }
}

/// A builder from a reference pose is checked once; replacing its rest
/// rotations with bad values is still refused by the build.
#[test]
fn replaced_rest_rotations_are_checked_again() {
    let r = straight(DQuat::from_rotation_z(0.4), None);
    let b = LimbBuilder::from_reference_pose(&r).unwrap();
    assert!(b.build().is_ok() && b.build_one_sided().is_ok());
    let nan = DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0);
    let zero = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    for bad in [b.elbow_rest_local(nan), b.wrist_rest_local(nan)] {
        assert!(matches!(bad.build(), Err(LimbIkError::NonFinite { .. })));
        assert!(matches!(
            bad.build_one_sided(),
            Err(LimbIkError::NonFinite { .. })
        ));
    }
    for bad in [b.elbow_rest_local(zero), b.wrist_rest_local(zero)] {
        assert!(matches!(
            bad.build(),
            Err(LimbIkError::ZeroQuaternion { .. })
        ));
    }
    // Scaled rotations are normalised, as for any builder.
    let scaled = b.elbow_rest_local(r.elbow_local * 3.0).build().unwrap();
    assert!((scaled.elbow_rest_local().length() - 1.0).abs() < 1e-15);
}
