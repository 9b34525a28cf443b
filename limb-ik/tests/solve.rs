//! Property tests of the closed-form solve against an independent forward
//! kinematics.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

mod common;

use common::*;
use glam::{DQuat, DVec3};
use limb_ik::{
    HingeLimits, Limb, LimbBuilder, LimbGoal, LimbIkError, LimbSolution, LimbStatus, SolveOptions,
};
use proptest::prelude::*;

/// FK of a solution, independent of the solver's own formulas.
fn fk_of(g: &Geometry, goal: &LimbGoal, s: &LimbSolution) -> Fk {
    fk(
        goal.shoulder_position_world,
        goal.parent_rotation_world,
        g.elbow_upper,
        g.wrist_lower,
        s.shoulder_local,
        s.elbow_local,
        s.wrist_local,
    )
}

fn position() -> impl Strategy<Value = DVec3> {
    (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

/// A random reachable pose: shoulder rotation, hinge angle inside the
/// limits, wrist rotation; with the goal it produces.
#[derive(Clone, Copy, Debug)]
struct Case {
    g: Geometry,
    shoulder_world: DVec3,
    parent_world: DQuat,
    shoulder_local: DQuat,
    beta: f64,
    wrist_local: DQuat,
}

impl Case {
    fn fk(&self) -> Fk {
        let elbow = DQuat::from_mat3(&hinge_mat(self.g.axis_upper, self.beta, self.g.elbow_rest));
        fk(
            self.shoulder_world,
            self.parent_world,
            self.g.elbow_upper,
            self.g.wrist_lower,
            self.shoulder_local,
            elbow,
            self.wrist_local,
        )
    }

    fn goal(&self) -> LimbGoal {
        let f = self.fk();
        LimbGoal::new(self.shoulder_world, self.parent_world, f.wrist_world)
            .with_wrist_rotation_world(DQuat::from_mat3(&f.hand_world))
    }
}

fn case() -> impl Strategy<Value = Case> {
    (
        geometry(),
        position(),
        rotation(),
        rotation(),
        0.0..1.0f64,
        rotation(),
    )
        .prop_map(
            |(g, shoulder_world, parent_world, shoulder_local, t, wrist_local)| Case {
                g,
                shoulder_world,
                parent_world,
                shoulder_local,
                beta: inside(g.limits, t),
                wrist_local,
            },
        )
}

fn all_finite(s: &LimbSolution) -> bool {
    s.shoulder_local.is_finite()
        && s.elbow_local.is_finite()
        && s.wrist_local.is_finite()
        && s.hinge_angle.is_finite()
        && s.elbow_position_world.is_finite()
        && s.wrist_position_world.is_finite()
        && s.wrist_rotation_world.is_finite()
        && !s.residual.is_nan()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Eq. 7 and its inverse agree with forward kinematics.
    #[test]
    fn eq7_matches_forward_kinematics(g in geometry(), beta in -7.0..7.0f64) {
        let limb = g.limb();
        let l_fk = g.wrist_upper(beta).length();
        let l = limb.distance_for_hinge_angle(beta);
        prop_assert!((l - l_fk).abs() < 1e-12 * g.scale(), "L {l} vs FK {l_fk}");
        let angles = limb.hinge_angles_for_distance(l_fk);
        prop_assert!(angles.is_some(), "no solution for L = {l_fk}");
        let [b1, b2] = angles.unwrap();
        for b in [b1, b2] {
            let lb = g.wrist_upper(b).length();
            prop_assert!((lb - l_fk).abs() < 1e-9 * g.scale(), "branch {b}: L {lb} vs {l_fk}");
        }
        let d = wrap(b1 - beta).abs().min(wrap(b2 - beta).abs());
        // acos is ill-conditioned at the straightest / most folded angle,
        // hence 1e-6 rather than 1e-12.
        prop_assert!(d < 1e-6, "β {beta} not among {b1}, {b2}");
    }

    /// A goal prepared once answers every swivel exactly as a fresh solve
    /// does, reachable or not, and gives the same elbow-nearest swivel.
    #[test]
    fn prepared_goals_solve_bit_for_bit(
        c in case(),
        far in 0.0..3.0f64,
        thetas in proptest::collection::vec(-4.0..4.0f64, 1..4),
        elbow in position(),
    ) {
        let limb = c.g.limb();
        let mut goal = c.goal();
        // Scale the goal out, past reach for larger `far`.
        goal.wrist_position_world = goal.shoulder_position_world
            + (goal.wrist_position_world - goal.shoulder_position_world) * (0.2 + far);
        let opts = SolveOptions::default().preferred_hinge_angle(c.beta);
        let prepared = limb.prepare_goal(&goal, &opts).unwrap();
        for &theta in &thetas {
            let fresh = limb.solve(&goal, theta, &opts).unwrap();
            let again = limb.solve_prepared(&prepared, theta).unwrap();
            prop_assert_eq!(fresh, again);
        }
        prop_assert_eq!(
            limb.swivel_toward_elbow(&goal, elbow, &opts).unwrap().to_bits(),
            limb.swivel_toward_elbow_prepared(&prepared, elbow).unwrap().to_bits()
        );
        prop_assert!(limb.solve_prepared(&prepared, f64::NAN).is_err());
    }

    /// Reachable goals at a random θ: the answer's FK meets the goal.
    #[test]
    fn reachable_goals_are_met(c in case(), theta in -4.0..4.0f64) {
        let limb = c.g.limb();
        let goal = c.goal();
        let s = limb.solve(&goal, theta, &SolveOptions::default()).unwrap();
        let f = fk_of(&c.g, &goal, &s);
        let err = (f.wrist_world - goal.wrist_position_world).length();
        prop_assert!(err <= 1e-10 * c.g.scale(), "position error {err}");
        let goal_rot = mat(goal.wrist_rotation_world.unwrap());
        let ang = mat_angle(f.hand_world, goal_rot);
        prop_assert!(ang <= 1e-9, "orientation error {ang} rad");
        prop_assert_eq!(s.status, LimbStatus::Reached);
        prop_assert!(s.residual <= 1e-10 * c.g.scale());
        prop_assert!((c.g.limits.min()..=c.g.limits.max()).contains(&s.hinge_angle));
        // Reported positions agree with the FK.
        prop_assert!((f.elbow_world - s.elbow_position_world).length() < 1e-10 * c.g.scale());
        prop_assert!((f.wrist_world - s.wrist_position_world).length() < 1e-10 * c.g.scale());
        // The swivel of the answer is the one asked for.
        let back = limb.swivel_of(s.shoulder_local, s.hinge_angle).unwrap();
        prop_assert!(wrap(back - theta).abs() < 1e-8, "θ {theta} came back as {back}");
    }

    /// Without a goal orientation the wrist keeps its rest local rotation.
    #[test]
    fn position_only_keeps_wrist_rest(c in case(), theta in -4.0..4.0f64, rest in rotation()) {
        let limb = LimbBuilder::new(c.g.elbow_upper, c.g.axis_upper, c.g.wrist_lower)
            .elbow_rest_local(c.g.elbow_rest)
            .hinge_limits(c.g.limits)
            .wrist_rest_local(rest)
            .build()
            .unwrap();
        let goal = LimbGoal { wrist_rotation_world: None, ..c.goal() };
        let s = limb.solve(&goal, theta, &SolveOptions::default()).unwrap();
        prop_assert!(quat_angle(s.wrist_local, rest) < 1e-12);
        let f = fk_of(&c.g, &goal, &s);
        prop_assert!((f.wrist_world - goal.wrist_position_world).length() <= 1e-10 * c.g.scale());
    }

    /// Sweeping θ moves the elbow on a circle about the shoulder–wrist
    /// axis by exactly Δθ; the wrist stays put.
    #[test]
    fn swivel_sweeps_the_elbow_circle(c in case(), t1 in -4.0..4.0f64, t2 in -4.0..4.0f64) {
        let limb = c.g.limb();
        let goal = c.goal();
        let o = SolveOptions::default();
        let s1 = limb.solve(&goal, t1, &o).unwrap();
        let s2 = limb.solve(&goal, t2, &o).unwrap();
        let (f1, f2) = (fk_of(&c.g, &goal, &s1), fk_of(&c.g, &goal, &s2));
        let scale = c.g.scale();
        prop_assert!((f1.wrist_world - f2.wrist_world).length() < 1e-10 * scale);
        prop_assert!(mat_angle(f1.hand_world, f2.hand_world) < 1e-9);
        prop_assert!((s1.hinge_angle - s2.hinge_angle).abs() < 1e-12);
        let axis = (goal.wrist_position_world - goal.shoulder_position_world).normalize();
        let rel1 = f1.elbow_world - goal.shoulder_position_world;
        let rel2 = f2.elbow_world - goal.shoulder_position_world;
        prop_assert!((rel1.dot(axis) - rel2.dot(axis)).abs() < 1e-10 * scale);
        let p1 = rel1 - rel1.dot(axis) * axis;
        let p2 = rel2 - rel2.dot(axis) * axis;
        prop_assert!((p1.length() - p2.length()).abs() < 1e-10 * scale);
        if p1.length() > 1e-3 * scale {
            let turned = signed_angle(axis, p1, p2);
            prop_assert!(wrap(turned - (t2 - t1)).abs() < 1e-8, "turned {turned}, Δθ {}", t2 - t1);
        }
    }

    /// Solving for a pose's own wrist goal at its own θ returns the pose.
    #[test]
    fn own_goal_at_own_swivel_returns_the_pose(c in case()) {
        let limb = c.g.limb();
        let theta = limb.swivel_of(c.shoulder_local, c.beta).unwrap();
        let o = SolveOptions::default().preferred_hinge_angle(c.beta);
        let s = limb.solve(&c.goal(), theta, &o).unwrap();
        prop_assert!(wrap(s.hinge_angle - c.beta).abs() < 1e-6, "β {} vs {}", s.hinge_angle, c.beta);
        let d_s = quat_angle(s.shoulder_local, c.shoulder_local);
        let d_w = quat_angle(s.wrist_local, c.wrist_local);
        prop_assert!(d_s < 1e-6 && d_w < 1e-6, "shoulder off by {d_s}, wrist by {d_w}");
        let elbow = DQuat::from_mat3(&hinge_mat(c.g.axis_upper, c.beta, c.g.elbow_rest));
        prop_assert!(quat_angle(s.elbow_local, elbow) < 1e-6);
        prop_assert!((s.elbow_position_world - c.fk().elbow_world).length() < 1e-6 * c.g.scale());
        // And the hinge angle of the pose's elbow rotation is its β.
        let b = limb.hinge_angle_of(elbow).unwrap();
        prop_assert!(wrap(b - c.beta).abs() < 1e-9);
    }

    /// The closed-form nearest-elbow θ beats every sampled θ.
    #[test]
    fn swivel_toward_elbow_is_nearest(c in case(), target in position()) {
        let limb = c.g.limb();
        let goal = c.goal();
        let o = SolveOptions::default();
        let target = goal.shoulder_position_world + target;
        let theta = limb.swivel_toward_elbow(&goal, target, &o).unwrap();
        let best = (limb.solve(&goal, theta, &o).unwrap().elbow_position_world - target).length();
        for i in 0..64 {
            let t = -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 64.0;
            let d = (limb.solve(&goal, t, &o).unwrap().elbow_position_world - target).length();
            prop_assert!(best <= d + 1e-12, "θ* {theta} gives {best}, θ {t} gives {d}");
        }
    }

    /// Any goal, reachable or not: the residual is the distance to the
    /// nearest reachable point, the limits hold, the status is right.
    #[test]
    fn unreachable_goals_report_the_residual(
        g in geometry(),
        shoulder_world in position(),
        parent_world in rotation(),
        dir in unit(),
        radius in 0.0..2.5f64,
        theta in -4.0..4.0f64,
    ) {
        let limb = g.limb();
        let scale = g.scale();
        let goal = LimbGoal::new(shoulder_world, parent_world, shoulder_world + dir * radius * scale);
        let s = limb.solve(&goal, theta, &SolveOptions::default()).unwrap();
        prop_assert!(s.hinge_angle >= g.limits.min() && s.hinge_angle <= g.limits.max(),
            "β {} outside [{}, {}]", s.hinge_angle, g.limits.min(), g.limits.max());
        let (lmin, lmax) = reach_by_sampling(&g);
        let l = radius * scale;
        let expected = (lmin - l).max(l - lmax).max(0.0);
        prop_assert!((s.residual - expected).abs() <= 1e-9 * scale,
            "residual {} expected {expected} (L {l}, reach [{lmin}, {lmax}])", s.residual);
        let f = fk_of(&g, &goal, &s);
        let actual = (f.wrist_world - goal.wrist_position_world).length();
        prop_assert!((actual - s.residual).abs() <= 1e-9 * scale, "FK distance {actual} vs residual {}", s.residual);
        let (rmin, rmax) = limb.reach();
        prop_assert!((rmin - lmin).abs() < 1e-9 * scale && (rmax - lmax).abs() < 1e-9 * scale);
        if expected > 1e-7 * scale {
            let want = if l > lmax { LimbStatus::Stretched } else { LimbStatus::Folded };
            prop_assert_eq!(s.status, want);
        } else if expected == 0.0 && s.residual < 1e-10 * scale {
            prop_assert_eq!(s.status, LimbStatus::Reached);
        }
    }

    /// Goal on the shoulder: a defined, finite answer with the residual of
    /// the shortest reach.
    #[test]
    fn goal_at_the_shoulder(g in geometry(), shoulder_world in position(), parent_world in rotation(), theta in -4.0..4.0f64) {
        let limb = g.limb();
        let goal = LimbGoal::new(shoulder_world, parent_world, shoulder_world);
        let s = limb.solve(&goal, theta, &SolveOptions::default()).unwrap();
        prop_assert!(all_finite(&s));
        let (lmin, _) = reach_by_sampling(&g);
        prop_assert!((s.residual - lmin).abs() < 1e-9 * g.scale());
    }

    /// Wild finite and non-finite inputs: an error or a finite answer,
    /// never NaN.
    #[test]
    fn wild_goals_never_nan(
        g in geometry(),
        v in prop::array::uniform9(prop::num::f64::ANY),
        q in prop::array::uniform8(prop::num::f64::ANY),
        theta in prop::num::f64::ANY,
        pref in prop::option::of(prop::num::f64::ANY),
    ) {
        let limb = g.limb();
        let goal = LimbGoal {
            shoulder_position_world: DVec3::new(v[0], v[1], v[2]),
            parent_rotation_world: DQuat::from_xyzw(q[0], q[1], q[2], q[3]),
            wrist_position_world: DVec3::new(v[3], v[4], v[5]),
            wrist_rotation_world: (v[6] > 0.0).then(|| DQuat::from_xyzw(q[4], q[5], q[6], q[7])),
        };
        let mut o = SolveOptions::default();
        o.preferred_hinge_angle = pref;
        if let Ok(s) = limb.solve(&goal, theta, &o) {
            prop_assert!(all_finite(&s), "{s:?}");
        }
        if let Ok(t) = limb.swivel_toward_elbow(&goal, DVec3::new(v[6], v[7], v[8]), &o) {
            prop_assert!(t.is_finite());
        }
        if let Ok(t) = limb.swivel_of(goal.parent_rotation_world, theta) {
            prop_assert!(t.is_finite());
        }
    }

    /// Wild goals with finite but extreme magnitudes always solve.
    #[test]
    fn extreme_finite_goals_solve(
        g in geometry(),
        exps in prop::array::uniform3(-300i32..300),
        signs in prop::array::uniform3(prop::bool::ANY),
        q in rotation(),
        theta in -1e6..1e6f64,
    ) {
        let limb = g.limb();
        let c = |i: usize| if signs[i] { 1.0 } else { -1.0 } * 10f64.powi(exps[i]);
        let goal = LimbGoal::new(DVec3::ZERO, q, DVec3::new(c(0), c(1), c(2)))
            .with_wrist_rotation_world(DQuat::from_xyzw(c(0), c(1), c(2), 1e-300));
        let s = limb.solve(&goal, theta, &SolveOptions::default()).unwrap();
        prop_assert!(all_finite(&s), "{s:?}");
        prop_assert!(s.residual.is_finite());
    }

    /// Wild construction input: an error or a limb that solves finitely.
    #[test]
    fn wild_construction_never_nan(
        v in prop::array::uniform9(prop::num::f64::ANY),
        q in prop::array::uniform4(prop::num::f64::ANY),
        lim in prop::array::uniform2(prop::num::f64::ANY),
        goal in position(),
    ) {
        let mut b = LimbBuilder::new(
            DVec3::new(v[0], v[1], v[2]),
            DVec3::new(v[3], v[4], v[5]),
            DVec3::new(v[6], v[7], v[8]),
        )
        .elbow_rest_local(DQuat::from_xyzw(q[0], q[1], q[2], q[3]));
        if let Ok(l) = HingeLimits::new(lim[0], lim[1]) {
            b = b.hinge_limits(l);
        }
        if let Ok(limb) = b.build() {
            let s = limb
                .solve(&LimbGoal::new(DVec3::ZERO, DQuat::IDENTITY, goal), 0.3, &SolveOptions::default())
                .unwrap();
            prop_assert!(all_finite(&s), "{s:?}");
        }
    }
}

#[test]
fn zero_ish_lengths_are_rejected() {
    let y = DVec3::new(0.0, -0.3, 0.0);
    for (e, w, seg) in [
        (DVec3::ZERO, y, "upper"),
        (DVec3::new(0.0, -1e-12, 0.0), y, "upper"),
        (y, DVec3::ZERO, "lower"),
        (y, DVec3::new(1e-10, 0.0, 0.0), "lower"),
        (y, DVec3::new(0.0, 1e10, 0.0), "lower"),
    ] {
        match Limb::new(e, DVec3::X, w) {
            Err(LimbIkError::SegmentLength { segment, .. }) => assert_eq!(segment, seg),
            other => panic!("{e} {w}: expected a SegmentLength error, got {other:?}"),
        }
    }
    let err = Limb::new(y, DVec3::X, DVec3::ZERO).unwrap_err();
    assert!(err.to_string().contains("lower segment length 0"), "{err}");
}

#[test]
fn malformed_limbs_are_rejected() {
    let y = DVec3::new(0.0, -0.3, 0.0);
    assert!(matches!(
        Limb::new(y, DVec3::ZERO, y),
        Err(LimbIkError::ZeroDirection { .. })
    ));
    assert!(matches!(
        Limb::new(y, DVec3::Y, DVec3::new(0.0, 0.0, 0.2)),
        Err(LimbIkError::HingeAxisThroughJoint {
            joint: "shoulder",
            ..
        })
    ));
    assert!(matches!(
        Limb::new(y, DVec3::X, DVec3::new(0.2, 0.0, 0.0)),
        Err(LimbIkError::HingeAxisThroughJoint { joint: "wrist", .. })
    ));
    assert!(matches!(
        Limb::new(DVec3::new(f64::NAN, 0.0, 0.0), DVec3::X, y),
        Err(LimbIkError::NonFinite { .. })
    ));
    assert!(matches!(
        LimbBuilder::new(y, DVec3::X, y)
            .elbow_rest_local(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0))
            .build(),
        Err(LimbIkError::ZeroQuaternion { .. })
    ));
    assert!(matches!(
        LimbBuilder::new(y, DVec3::X, y)
            .poles_parent(DVec3::Z, DVec3::Z * 2.0)
            .build(),
        Err(LimbIkError::ParallelPoles { .. })
    ));
    assert!(matches!(
        HingeLimits::new(1.0, 0.0),
        Err(LimbIkError::InvalidLimits { .. })
    ));
    assert!(matches!(
        HingeLimits::new(0.0, 7.0),
        Err(LimbIkError::InvalidLimits { .. })
    ));
    assert!(matches!(
        HingeLimits::new(f64::NAN, 0.0),
        Err(LimbIkError::NonFinite { .. })
    ));
}

#[test]
fn malformed_goals_are_errors() {
    let y = DVec3::new(0.0, -0.3, 0.0);
    let limb = Limb::new(y, DVec3::X, y).unwrap();
    let o = SolveOptions::default();
    let ok = LimbGoal::new(DVec3::ZERO, DQuat::IDENTITY, DVec3::new(0.1, -0.4, 0.0));
    assert!(limb.solve(&ok, 0.0, &o).is_ok());
    assert!(limb.solve(&ok, f64::NAN, &o).is_err());
    let bad = LimbGoal {
        wrist_position_world: DVec3::INFINITY,
        ..ok
    };
    assert!(matches!(
        limb.solve(&bad, 0.0, &o),
        Err(LimbIkError::NonFinite { .. })
    ));
    let bad = LimbGoal {
        parent_rotation_world: DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0),
        ..ok
    };
    assert!(matches!(
        limb.solve(&bad, 0.0, &o),
        Err(LimbIkError::ZeroQuaternion { .. })
    ));
    let overflow = LimbGoal {
        shoulder_position_world: DVec3::splat(-f64::MAX),
        wrist_position_world: DVec3::splat(f64::MAX),
        ..ok
    };
    assert!(matches!(
        limb.solve(&overflow, 0.0, &o),
        Err(LimbIkError::NonFinite { .. })
    ));
}

/// A human arm: perpendicular hinge, flexion limits; θ = 0 puts the elbow
/// toward the pole, and an out-of-reach goal straightens the arm.
#[test]
fn human_arm_pole_and_stretch() {
    let arm = LimbBuilder::new(
        DVec3::new(0.0, -0.30, 0.0),
        DVec3::X,
        DVec3::new(0.0, -0.25, 0.0),
    )
    .hinge_limits(HingeLimits::new(0.0, 2.6).unwrap())
    .poles_parent(DVec3::NEG_Z, DVec3::X)
    .build()
    .unwrap();
    let o = SolveOptions::default();
    let goal = LimbGoal::new(DVec3::ZERO, DQuat::IDENTITY, DVec3::new(0.0, -0.4, 0.0));
    let s = arm.solve(&goal, 0.0, &o).unwrap();
    assert_eq!(s.status, LimbStatus::Reached);
    assert!(
        s.elbow_position_world.z < -0.1,
        "elbow {}",
        s.elbow_position_world
    );
    assert!(s.elbow_position_world.x.abs() < 1e-12);
    let s = arm.solve(&goal, std::f64::consts::FRAC_PI_2, &o).unwrap();
    // +90° about the shoulder→wrist axis (−Y): −Z turns to +X... check sign.
    let expect = DQuat::from_axis_angle(DVec3::NEG_Y, std::f64::consts::FRAC_PI_2) * DVec3::NEG_Z;
    assert!(
        s.elbow_position_world.normalize().dot(expect) > 0.5,
        "{}",
        s.elbow_position_world
    );
    let far = LimbGoal::new(DVec3::ZERO, DQuat::IDENTITY, DVec3::new(0.0, 0.0, -2.0));
    let s = arm.solve(&far, 0.0, &o).unwrap();
    assert_eq!(s.status, LimbStatus::Stretched);
    assert!(s.hinge_angle.abs() < 1e-15);
    assert!((s.residual - 1.45).abs() < 1e-12);
    assert!((s.wrist_position_world - DVec3::new(0.0, 0.0, -0.55)).length() < 1e-12);
    let near = LimbGoal::new(DVec3::ZERO, DQuat::IDENTITY, DVec3::new(0.0, -0.01, 0.0));
    let s = arm.solve(&near, 0.0, &o).unwrap();
    assert_eq!(s.status, LimbStatus::Folded);
    assert!((s.hinge_angle - 2.6).abs() < 1e-15);
}
