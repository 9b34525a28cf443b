//! The numerical IK solver: analytic gradient vs finite differences,
//! exactness without constraints, reaching reachable goals, compromise on
//! unreachable ones, and joint limits.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::sync::Arc;

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use quatmap::{Displacement, Pose};
use spacetime::ik::{
    Backend, BodyPoint, Constraint, ConstraintKind, FlatGround, IkProblem, IkSolution, IkStatus,
    JointLimit, JointLimitKind, NumericalOptions, NumericalSolver, Rigidity,
};
use spacetime::{Joint, Skeleton, forward_kinematics};

/// A rotation vector with angle in `[0, max_angle]` (radians), drawn as
/// `quatmap::strategies::rotation_vector` draws it (same values for the same
/// seed). Not taken from quatmap's `proptest` feature: turned on by a
/// dev-dependency it would rebuild quatmap, and every crate above it,
/// between `cargo build` and `cargo test --workspace`.
fn rotation_vector(max_angle: f64) -> impl Strategy<Value = DVec3> {
    let unit = (-1.0..=1.0f64, -1.0..=1.0f64, -1.0..=1.0f64)
        .prop_map(|(x, y, z)| DVec3::new(x, y, z))
        .prop_filter("away from zero", |v| v.length() > 1e-3)
        .prop_map(DVec3::normalize);
    (unit, 0.0..=max_angle).prop_map(|(a, t)| a * t)
}

/// A small humanoid tree (units: about 1.7 tall): pelvis, spine, chest,
/// head, two arms and two legs of three segments each.
fn figure() -> Skeleton {
    let mut joints = Vec::new();
    let mut add = |name: &str, parent: Option<usize>, offset: DVec3| {
        joints.push(Joint {
            name: name.into(),
            parent,
            offset,
            channels: vec![],
            end_site: None,
        });
        joints.len() - 1
    };
    let pelvis = add("pelvis", None, DVec3::new(0.0, 1.0, 0.0));
    let spine = add("spine", Some(pelvis), DVec3::new(0.0, 0.15, 0.0));
    let chest = add("chest", Some(spine), DVec3::new(0.0, 0.2, 0.0));
    add("head", Some(chest), DVec3::new(0.0, 0.25, 0.0));
    for side in [-1.0, 1.0] {
        let s = add("shoulder", Some(chest), DVec3::new(0.18 * side, 0.15, 0.0));
        let e = add("elbow", Some(s), DVec3::new(0.28 * side, 0.0, 0.0));
        let w = add("wrist", Some(e), DVec3::new(0.25 * side, 0.0, 0.0));
        add("hand", Some(w), DVec3::new(0.08 * side, 0.0, 0.0));
    }
    for side in [-1.0, 1.0] {
        let h = add("hip", Some(pelvis), DVec3::new(0.1 * side, -0.05, 0.0));
        let k = add("knee", Some(h), DVec3::new(0.0, -0.45, 0.0));
        let a = add("ankle", Some(k), DVec3::new(0.0, -0.42, 0.0));
        add("toe", Some(a), DVec3::new(0.0, -0.05, 0.14));
    }
    // Unique names.
    let mut seen = std::collections::HashMap::new();
    for j in &mut joints {
        let c = seen.entry(j.name.clone()).or_insert(0);
        *c += 1;
        if *c > 1 {
            j.name = format!("{}{}", j.name, c);
        }
    }
    Skeleton::new(joints).unwrap()
}

fn pose_from(rvs: &[DVec3], root: DVec3) -> Pose {
    Pose::new(root, rvs.iter().map(|v| quatmap::exp(*v)).collect())
}

fn random_pose() -> impl Strategy<Value = Pose> {
    let n = figure().len();
    (proptest::collection::vec(rotation_vector(0.6), n))
        .prop_map(|r| pose_from(&r, DVec3::new(0.0, 1.0, 0.0)))
}

const H: f64 = 1.7;

fn goals_of(sk: &Skeleton, pose: &Pose, with_orientation: bool) -> Vec<Constraint> {
    let w = forward_kinematics(sk, pose, &[]);
    let mut cs = Vec::new();
    for name in ["hand", "hand2", "toe", "toe2"] {
        let j = sk.find(name).unwrap();
        cs.push(Constraint::position(BodyPoint::joint(j), w[j].position_world).unwrap());
        if with_orientation {
            cs.push(Constraint::orientation(j, w[j].rotation_world).unwrap());
        }
    }
    cs
}

/// The end-effector goals of `pose` displaced by a root shift and the
/// rotation vectors `d` (reachable by construction).
fn perturbed_goals(sk: &Skeleton, pose: &Pose, d: Vec<DVec3>) -> Vec<Constraint> {
    let mut dv = vec![DVec3::new(0.02, -0.03, 0.01)];
    dv.extend(d);
    let target = pose.oplus(&Displacement::new(dv));
    goals_of(sk, &target, true)
}

fn objective_at(solver_opts: NumericalOptions, problem: &IkProblem<'_>) -> IkSolution {
    let mut s = NumericalSolver::new(solver_opts);
    let mut out = IkSolution::new();
    s.solve(problem, &mut out).unwrap();
    out
}

#[test]
fn no_constraints_returns_the_reference_exactly() {
    let sk = figure();
    let r: Vec<DVec3> = (0..sk.len())
        .map(|i| DVec3::new(0.1 * i as f64, -0.05, 0.2))
        .collect();
    let reference = pose_from(&r, DVec3::new(0.3, 1.0, -0.2));
    let rig = Rigidity::for_skeleton(&sk);
    for backend in [Backend::ConjugateGradient, Backend::LevenbergMarquardt] {
        let p = IkProblem {
            skeleton: &sk,
            reference: &reference,
            translations: &[],
            constraints: &[],
            limits: &[],
            rigidity: &rig,
            length_scale: H,
        };
        let out = objective_at(NumericalOptions::default().backend(backend), &p);
        assert_eq!(out.pose, reference, "{backend:?}");
        assert_eq!(out.iterations, 0);
        assert_eq!(out.status, IkStatus::Reached);
    }
}

/// Every constraint kind and both limits at once, some violated.
fn mixed_constraints(sk: &Skeleton, pose: &Pose) -> (Vec<Constraint>, Vec<JointLimit>) {
    let w = forward_kinematics(sk, pose, &[]);
    let hand = sk.find("hand").unwrap();
    let toe = sk.find("toe").unwrap();
    let head = sk.find("head").unwrap();
    let elbow = sk.find("elbow").unwrap();
    let shoulder = sk.find("shoulder").unwrap();
    let cs = vec![
        Constraint::position(
            BodyPoint::at(hand, DVec3::new(0.02, 0.01, 0.0)),
            w[hand].position_world + DVec3::new(0.1, -0.2, 0.15),
        )
        .unwrap(),
        Constraint::orientation(hand, DQuat::from_rotation_y(0.7) * w[hand].rotation_world)
            .unwrap(),
        Constraint::new(ConstraintKind::AboveSurface {
            point: BodyPoint::joint(toe),
            surface: Arc::new(Wavy),
        })
        .unwrap(),
        Constraint::new(ConstraintKind::BelowHeight {
            point: BodyPoint::joint(head),
            max_height: w[head].position_world.y - 0.1,
        })
        .unwrap(),
        Constraint::new(ConstraintKind::AbovePlane {
            point: BodyPoint::joint(toe),
            normal: DVec3::new(0.1, 1.0, 0.0),
            distance: w[toe].position_world.y + 0.2,
        })
        .unwrap(),
    ];
    let ls = vec![
        JointLimit::new(
            elbow,
            JointLimitKind::Hinge {
                axis_local: DVec3::Z,
                min: 0.3,
                max: 0.4,
            },
        )
        .unwrap(),
        JointLimit::new(
            shoulder,
            JointLimitKind::Cone {
                axis_local: DVec3::NEG_X,
                max_swing: 0.1,
                twist_min: -0.05,
                twist_max: 0.05,
            },
        )
        .unwrap(),
        JointLimit::new(
            sk.find("knee").unwrap(),
            JointLimitKind::Axis {
                axis_local: DVec3::new(1.0, 0.2, -0.1),
            },
        )
        .unwrap(),
    ];
    (cs, ls)
}

/// A smooth surface with an exact gradient.
#[derive(Debug)]
struct Wavy;
impl spacetime::ik::HeightField for Wavy {
    fn height(&self, x: f64, z: f64) -> f64 {
        0.3 + 0.1 * (3.0 * x).sin() * (2.0 * z).cos()
    }
    fn gradient(&self, x: f64, z: f64) -> (f64, f64) {
        (
            0.3 * (3.0 * x).cos() * (2.0 * z).cos(),
            -0.2 * (3.0 * x).sin() * (2.0 * z).sin(),
        )
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The analytic gradient that drives CG and LM equals central finite
    /// differences of g(x), with every constraint kind and limit active.
    #[test]
    fn gradient_matches_central_differences(pose in random_pose(), xs in proptest::collection::vec(-0.3..0.3f64, 100)) {
        let sk = figure();
        let (cs, ls) = mixed_constraints(&sk, &pose);
        let rig = Rigidity::for_skeleton(&sk);
        let p = IkProblem { skeleton: &sk, reference: &pose, translations: &[], constraints: &cs, limits: &ls, rigidity: &rig, length_scale: H };
        let (g, grad, x) = spacetime::ik::debug_gradient(&p, &xs);
        let n = x.len();
        prop_assert!(n > 0);
        let h = 1e-6;
        for i in 0..n {
            let mut xp = x.clone();
            xp[i] += h;
            let mut xm = x.clone();
            xm[i] -= h;
            let fd = (spacetime::ik::debug_gradient(&p, &xp).0 - spacetime::ik::debug_gradient(&p, &xm).0) / (2.0 * h);
            let tol = 1e-5 * (1.0 + g.abs().sqrt() + fd.abs());
            prop_assert!((fd - grad[i]).abs() < tol, "component {i}: fd {fd}, analytic {}, g {g}", grad[i]);
        }
    }

    /// Perturbed poses' own end-effector goals are reachable; both
    /// backends reach them to 1e-4 of the height.
    #[test]
    fn reachable_goals_are_reached(pose in random_pose(), d in proptest::collection::vec(rotation_vector(0.3), 20)) {
        let sk = figure();
        let cs = perturbed_goals(&sk, &pose, d);
        let rig = Rigidity::for_skeleton(&sk);
        let p = IkProblem { skeleton: &sk, reference: &pose, translations: &[], constraints: &cs, limits: &[], rigidity: &rig, length_scale: H };
        for backend in [Backend::LevenbergMarquardt, Backend::ConjugateGradient] {
            let out = objective_at(NumericalOptions::default().backend(backend), &p);
            prop_assert!(out.max_residual() < 1e-4 * H, "{backend:?}: max residual {} after {} iterations, {:?}", out.max_residual(), out.iterations, out.status);
            // The returned residuals are those of an independent FK of the pose.
            let w = forward_kinematics(&sk, &out.pose, &[]);
            let hand = sk.find("hand").unwrap();
            let ConstraintKind::Position { target_world, .. } = cs[0].kind() else { unreachable!() };
            prop_assert!(((w[hand].position_world - *target_world).length() - out.residuals[0]).abs() < 1e-12);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// `stop_when_reached` stops at the first iterate that meets every
    /// goal: the answer meets them (checked by an independent FK), took
    /// no more iterations than the converged solve, and its objective is
    /// no lower than the converged one's (it is not the nearest pose);
    /// a reference that already meets them comes back exactly.
    #[test]
    fn stop_when_reached_meets_the_goals_sooner(pose in random_pose(), d in proptest::collection::vec(rotation_vector(0.3), 20)) {
        let sk = figure();
        let cs = perturbed_goals(&sk, &pose, d);
        let rig = Rigidity::for_skeleton(&sk);
        let p = IkProblem { skeleton: &sk, reference: &pose, translations: &[], constraints: &cs, limits: &[], rigidity: &rig, length_scale: H };
        let full = objective_at(NumericalOptions::default(), &p);
        let early = objective_at(NumericalOptions::default().stop_when_reached(true), &p);
        let tol = NumericalOptions::default().reached_tolerance;
        prop_assert_eq!(early.status, IkStatus::Reached);
        let w = forward_kinematics(&sk, &early.pose, &[]);
        for (c, r) in cs.iter().zip(&early.residuals) {
            let v = match c.kind() {
                ConstraintKind::Position { point, target_world } => (w[point.joint].position_world - *target_world).length() / H,
                ConstraintKind::Orientation { joint, target_world } => quatmap::log(target_world.conjugate() * w[*joint].rotation_world).length(),
                _ => unreachable!(),
            };
            prop_assert!(v <= tol * (1.0 + 1e-9), "violation {v} (reported {r})");
        }
        prop_assert!(early.iterations <= full.iterations, "{} > {}", early.iterations, full.iterations);
        prop_assert!(early.objective >= full.objective * (1.0 - 1e-9), "{} < {}", early.objective, full.objective);
        // Goals at the reference's own positions: nothing to do.
        let own = goals_of(&sk, &pose, true);
        let q = IkProblem { constraints: &own, ..p };
        let out = objective_at(NumericalOptions::default().stop_when_reached(true), &q);
        prop_assert_eq!(out.iterations, 0);
        prop_assert_eq!(&out.pose, &pose);
    }
}

#[test]
fn unreachable_goal_is_a_compromise_with_its_residual() {
    let sk = figure();
    let pose = Pose::identity(sk.len());
    let pose = Pose::new(DVec3::new(0.0, 1.0, 0.0), pose.rotations);
    let hand = sk.find("hand").unwrap();
    let far = DVec3::new(50.0, 1.0, 0.0);
    let cs = vec![Constraint::position(BodyPoint::joint(hand), far).unwrap()];
    let rig = Rigidity::for_skeleton(&sk);
    let p = IkProblem {
        skeleton: &sk,
        reference: &pose,
        translations: &[],
        constraints: &cs,
        limits: &[],
        rigidity: &rig,
        length_scale: H,
    };
    for backend in [Backend::LevenbergMarquardt, Backend::ConjugateGradient] {
        let out = objective_at(NumericalOptions::default().backend(backend), &p);
        assert_eq!(
            out.status,
            IkStatus::Compromise,
            "{backend:?}: {} iterations, g {}",
            out.iterations,
            out.objective
        );
        let w = forward_kinematics(&sk, &out.pose, &[]);
        let got = (w[hand].position_world - far).length();
        assert!(
            (got - out.residuals[0]).abs() < 1e-9,
            "{backend:?}: residual {} vs FK {got}",
            out.residuals[0]
        );
        assert!(out.pose.is_finite());
        // The root translation is free (penalised softly), so the figure
        // moves toward the goal rather than stopping at arm's length.
        assert!(got < 49.0, "{backend:?}: still {got} away");
    }
}

/// The figure standing straight (identity rotations) and its joints.
fn standing(sk: &Skeleton) -> (Pose, Vec<spacetime::WorldTransform>) {
    let pose = Pose::new(
        DVec3::new(0.0, 1.0, 0.0),
        Pose::identity(sk.len()).rotations,
    );
    let w = forward_kinematics(sk, &pose, &[]);
    (pose, w)
}

/// Rigidity 1e3 everywhere but `joint` (1): goals then ask that joint to
/// move.
fn stiff_but(sk: &Skeleton, joint: usize) -> Rigidity {
    let mut rig = Rigidity::uniform(sk.len(), 1e3).unwrap();
    rig.set(1 + joint, 1.0).unwrap();
    rig
}

fn one_joint_problem<'a>(
    sk: &'a Skeleton,
    pose: &'a Pose,
    cs: &'a [Constraint],
    limits: &'a [JointLimit],
    rig: &'a Rigidity,
) -> IkProblem<'a> {
    IkProblem {
        skeleton: sk,
        reference: pose,
        translations: &[],
        constraints: cs,
        limits,
        rigidity: rig,
        length_scale: H,
    }
}

#[test]
fn joint_limits_hold_within_the_penalty_slack() {
    let sk = figure();
    let (pose, w) = standing(&sk);
    let hand = sk.find("hand").unwrap();
    let elbow = sk.find("elbow").unwrap();
    // Pull the hand toward the shoulder: the elbow wants to bend a lot.
    let goal = w[hand].position_world + DVec3::new(0.3, 0.3, 0.0);
    let cs = vec![Constraint::position(BodyPoint::joint(hand), goal).unwrap()];
    let limit = JointLimit::new(
        elbow,
        JointLimitKind::Hinge {
            axis_local: DVec3::Z,
            min: -0.5,
            max: 0.5,
        },
    )
    .unwrap();
    // Everything but the elbow stiff, so the goal asks the elbow to bend.
    let rig = stiff_but(&sk, elbow);
    let limits = [limit];
    let p = one_joint_problem(&sk, &pose, &cs, &limits, &rig);
    for backend in [Backend::LevenbergMarquardt, Backend::ConjugateGradient] {
        let out = objective_at(NumericalOptions::default().backend(backend), &p);
        let q = out.pose.rotations[elbow];
        let q = if q.w < 0.0 { -q } else { q };
        let twist = 2.0 * DVec3::new(q.x, q.y, q.z).dot(DVec3::Z).atan2(q.w);
        assert!(
            twist.abs() <= 0.5 + 1e-3,
            "{backend:?}: hinge angle {twist} beyond 0.5"
        );
        // Without the limit the elbow would bend past it.
        let p2 = IkProblem { limits: &[], ..p };
        let free = objective_at(NumericalOptions::default().backend(backend), &p2);
        let q = free.pose.rotations[elbow];
        let q = if q.w < 0.0 { -q } else { q };
        let t2 = 2.0 * DVec3::new(q.x, q.y, q.z).dot(DVec3::Z).atan2(q.w);
        assert!(
            t2.abs() > 0.55,
            "{backend:?}: the test goal does not exercise the limit ({t2})"
        );
    }
}

/// An `Axis` limit makes the joint a hinge: with a goal that would turn
/// the knee about every axis, its displacement stays on the axis (to the
/// penalty's slack), for both backends; without it the knee leaves the
/// axis. A zero axis is an error.
#[test]
fn axis_limit_makes_a_hinge() {
    let sk = figure();
    let (pose, w) = standing(&sk);
    let toe = sk.find("toe").unwrap();
    let knee = sk.find("knee").unwrap();
    let cs = vec![
        Constraint::position(
            BodyPoint::joint(toe),
            w[toe].position_world + DVec3::new(0.15, 0.2, 0.1),
        )
        .unwrap(),
    ];
    let axis = DVec3::new(1.0, 0.0, 0.3).normalize();
    let limit = JointLimit::new(knee, JointLimitKind::Axis { axis_local: axis }).unwrap();
    // Everything but the knee stiff, so the goal asks the knee to turn.
    let rig = stiff_but(&sk, knee);
    let limits = [limit];
    let p = one_joint_problem(&sk, &pose, &cs, &limits, &rig);
    for backend in [Backend::LevenbergMarquardt, Backend::ConjugateGradient] {
        let out = objective_at(NumericalOptions::default().backend(backend), &p);
        let v = quatmap::log(out.pose.rotations[knee]);
        assert!(
            v.length() > 0.05,
            "{backend:?}: the knee did not turn ({v})"
        );
        assert!(
            v.cross(axis).length() < 1e-3 * v.length(),
            "{backend:?}: knee displacement {v} leaves the axis {axis}"
        );
        let free = objective_at(
            NumericalOptions::default().backend(backend),
            &IkProblem { limits: &[], ..p },
        );
        let v = quatmap::log(free.pose.rotations[knee]);
        assert!(
            v.cross(axis).length() > 0.1 * v.length(),
            "{backend:?}: the test goal does not exercise the axis ({v})"
        );
    }
    assert!(
        JointLimit::new(
            knee,
            JointLimitKind::Axis {
                axis_local: DVec3::ZERO
            }
        )
        .is_err()
    );
    assert!(
        JointLimit::new(
            knee,
            JointLimitKind::Axis {
                axis_local: DVec3::new(f64::NAN, 0.0, 1.0)
            }
        )
        .is_err()
    );
}

#[test]
fn bad_problems_are_errors() {
    let sk = figure();
    let pose = Pose::identity(sk.len());
    let rig = Rigidity::for_skeleton(&sk);
    assert!(Constraint::position(BodyPoint::joint(1), DVec3::new(f64::NAN, 0.0, 0.0)).is_err());
    assert!(Constraint::orientation(1, DQuat::from_xyzw(0.0, 0.0, f64::INFINITY, 1.0)).is_err());
    let cs = vec![Constraint::position(BodyPoint::joint(999), DVec3::ZERO).unwrap()];
    let p = IkProblem {
        skeleton: &sk,
        reference: &pose,
        translations: &[],
        constraints: &cs,
        limits: &[],
        rigidity: &rig,
        length_scale: H,
    };
    let mut s = NumericalSolver::default();
    let mut out = IkSolution::new();
    let e = s.solve(&p, &mut out).unwrap_err().to_string();
    assert!(e.contains("joint 999"), "{e}");
    let short = Pose::identity(3);
    let p = IkProblem {
        reference: &short,
        constraints: &[],
        ..p
    };
    assert!(s.solve(&p, &mut out).is_err());
    let ground = Constraint::new(ConstraintKind::AboveSurface {
        point: BodyPoint::joint(1),
        surface: Arc::new(FlatGround { height: 0.0 }),
    });
    assert!(ground.is_ok());
}
