//! Numerical faults: the IK solvers and the fitter on degenerate figures
//! (zero-length bones, collinear bones, all bones zero, deep chains) with
//! random and adversarial constraints (unreachable, contradictory on one
//! joint, 10¹² away, on every joint, every kind at once, extreme weights
//! and length scales). Whatever the input, a solve must return a finite
//! pose of unit quaternions, finite residuals that match the pose's own
//! forward kinematics, a finite objective and an iteration count within
//! the configured limit; a fit must return a finite motion and a finite
//! report. Malformed input (NaN or infinite targets, zero normals and
//! quaternions, bad weights) is rejected by the constructors with an
//! error saying what is wrong.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use std::sync::Arc;

use glam::{DQuat, DVec3};
use quatmap::Pose;
use spacetime::ik::{
    Backend, BodyPoint, Constraint, ConstraintKind, FlatGround, HybridOptions, HybridSolver,
    IkProblem, IkSolution, IkStatus, JointLimit, JointLimitKind, NumericalOptions, NumericalSolver,
    Rigidity, SpineMode,
};
use spacetime::{
    Channel, Clip, FitOptions, FrameConstraints, HumanoidMap, IkBackend, Joint, Motion, Skeleton,
    end_site_world, example_skeleton, fit_motion, forward_kinematics,
};
use tests::Rng;
use tests::fuzz::check_clip_finite;

/// The shapes of figure the faults are tried on.
#[derive(Clone, Copy, Debug)]
enum Shape {
    /// A random tree, a fifth of its bones of zero length, a tenth of its
    /// joints translated per frame.
    Tree,
    /// Chains whose bones all point along +Y (some of zero length).
    Collinear,
    /// Every bone of zero length.
    AllZero,
    /// One chain 100 joints deep.
    Deep,
    /// The example humanoid with some bones zeroed or straightened (for
    /// the hybrid solver's closed-form limbs).
    Humanoid,
}

const SHAPES: [Shape; 5] = [
    Shape::Tree,
    Shape::Collinear,
    Shape::AllZero,
    Shape::Deep,
    Shape::Humanoid,
];

fn joint(name: String, parent: Option<usize>, offset: DVec3) -> Joint {
    Joint {
        name,
        parent,
        offset,
        channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
        end_site: None,
    }
}

fn random_skeleton(rng: &mut Rng, shape: Shape) -> Skeleton {
    let mut joints = Vec::new();
    match shape {
        Shape::Humanoid => {
            joints = example_skeleton().joints().to_vec();
            for j in joints.iter_mut().skip(1) {
                match rng.below(6) {
                    0 => j.offset = DVec3::ZERO,
                    1 => j.offset = DVec3::new(0.0, -j.offset.length(), 0.0),
                    _ => {}
                }
            }
        }
        _ => {
            let n = match shape {
                Shape::Deep => 100,
                Shape::AllZero => 6,
                _ => 2 + rng.below(18),
            };
            let mut path = vec![0usize];
            for i in 0..n {
                let parent = (i > 0).then(|| {
                    if !matches!(shape, Shape::Deep) {
                        path.truncate(1 + rng.below(path.len()));
                    }
                    path[path.len() - 1]
                });
                let offset = match shape {
                    Shape::AllZero => DVec3::ZERO,
                    _ if rng.chance(0.2) => DVec3::ZERO,
                    Shape::Collinear => DVec3::new(0.0, rng.next_f64().abs() * 0.3, 0.0),
                    _ => rng.vec3(0.3),
                };
                let mut j = joint(format!("j{i}"), parent, offset);
                if i > 0 && matches!(shape, Shape::Tree) && rng.chance(0.1) {
                    j.channels.push(Channel::Xposition);
                }
                joints.push(j);
                if i > 0 {
                    path.push(i);
                }
            }
        }
    }
    if let Some(last) = joints.last_mut() {
        last.end_site = Some(DVec3::new(0.0, 0.1, 0.0));
    }
    Skeleton::new(joints).unwrap()
}

/// A random pose: joints turned up to π, the root near the origin.
fn random_pose(rng: &mut Rng, sk: &Skeleton) -> Pose {
    let rotations = (0..sk.len())
        .map(|_| quatmap::exp(rng.vec3(std::f64::consts::PI / 3.0_f64.sqrt())))
        .collect();
    Pose::new(rng.vec3(1.0), rotations)
}

/// Per-frame translations of the translated joints: their offsets moved.
fn random_translations(rng: &mut Rng, sk: &Skeleton) -> Vec<DVec3> {
    sk.translated_joints()
        .iter()
        .map(|&j| sk.joint(j).offset + rng.vec3(0.1))
        .collect()
}

/// The figure's extent in a pose (at least 1e-3, for all-zero figures).
fn extent(sk: &Skeleton, pose: &Pose, translations: &[DVec3]) -> f64 {
    let w = forward_kinematics(sk, pose, translations);
    let lo = w
        .iter()
        .fold(DVec3::splat(f64::INFINITY), |a, t| a.min(t.position_world));
    let hi = w.iter().fold(DVec3::splat(f64::NEG_INFINITY), |a, t| {
        a.max(t.position_world)
    });
    (hi - lo).max_element().max(1e-3)
}

/// A random unit direction.
fn direction(rng: &mut Rng) -> DVec3 {
    loop {
        let v = rng.vec3(1.0);
        if v.length() > 0.1 {
            return v.normalize();
        }
    }
}

/// The adversarial constraint sets.
#[derive(Clone, Copy, Debug)]
enum Goals {
    /// Positions and orientations of a random pose (reachable).
    Reachable,
    /// Positions 10 to 100 figure sizes away.
    Unreachable,
    /// One position 10¹² away.
    Far,
    /// Two positions and two orientations on each of a few joints, far
    /// apart.
    Contradictory,
    /// A position and an orientation on every joint.
    EveryJoint,
    /// Every kind at once, with offsets, random weights and limits.
    Mixed,
}

const GOALS: [Goals; 6] = [
    Goals::Reachable,
    Goals::Unreachable,
    Goals::Far,
    Goals::Contradictory,
    Goals::EveryJoint,
    Goals::Mixed,
];

/// A weight from tiny to huge.
fn weight(rng: &mut Rng) -> f64 {
    *rng.pick(&[1e-6, 1.0, 1e3, 1e6, 1e9, 1e12])
}

fn constraints(
    rng: &mut Rng,
    sk: &Skeleton,
    translations: &[DVec3],
    size: f64,
    goals: Goals,
) -> (Vec<Constraint>, Vec<JointLimit>) {
    let n = sk.len();
    let other = random_pose(rng, sk);
    let w = forward_kinematics(sk, &other, translations);
    let pos = |j: usize, t: DVec3| Constraint::position(BodyPoint::joint(j), t).unwrap();
    let ori = |j: usize, q: DQuat| Constraint::orientation(j, q).unwrap();
    let mut cs = Vec::new();
    let mut limits = Vec::new();
    match goals {
        Goals::Reachable => {
            for _ in 0..1 + rng.below(4) {
                let j = rng.below(n);
                cs.push(pos(j, w[j].position_world));
                if rng.chance(0.5) {
                    cs.push(ori(j, w[j].rotation_world));
                }
            }
        }
        Goals::Unreachable => {
            for _ in 0..1 + rng.below(3) {
                let j = rng.below(n);
                let d = size * (10.0 + 90.0 * rng.next_f64().abs());
                cs.push(pos(j, w[j].position_world + direction(rng) * d));
            }
        }
        Goals::Far => {
            let j = rng.below(n);
            cs.push(pos(j, direction(rng) * 1e12));
            if rng.chance(0.5) {
                let k = rng.below(n);
                cs.push(pos(k, w[k].position_world));
            }
        }
        Goals::Contradictory => {
            for _ in 0..1 + rng.below(3) {
                let j = rng.below(n);
                let d = direction(rng) * size;
                cs.push(pos(j, w[j].position_world + d));
                cs.push(pos(j, w[j].position_world - d));
                cs.push(ori(j, w[j].rotation_world));
                cs.push(ori(
                    j,
                    -(w[j].rotation_world * quatmap::exp(direction(rng) * 3.0)),
                ));
            }
        }
        Goals::EveryJoint => {
            for (j, t) in w.iter().enumerate() {
                cs.push(pos(j, t.position_world));
                cs.push(ori(j, t.rotation_world));
            }
        }
        Goals::Mixed => {
            for _ in 0..2 + rng.below(6) {
                let j = rng.below(n);
                let point = BodyPoint::at(
                    j,
                    if rng.chance(0.5) {
                        DVec3::ZERO
                    } else {
                        let r = *rng.pick(&[0.1, 10.0, 1e6]);
                        rng.vec3(r)
                    },
                );
                let kind = match rng.below(6) {
                    0 => ConstraintKind::Position {
                        point,
                        target_world: w[j].position_world + rng.vec3(size),
                    },
                    1 => ConstraintKind::Orientation {
                        joint: j,
                        target_world: quatmap::exp(rng.vec3(2.0)),
                    },
                    2 => {
                        // Normals need not be unit: `n · p ≥ d` scaled.
                        let s = *rng.pick(&[1.0, 1e-6, 1e200]);
                        ConstraintKind::AbovePlane {
                            point,
                            normal: direction(rng) * s,
                            distance: rng.next_f64() * *rng.pick(&[size, 1e12]) * s,
                        }
                    }
                    3 => ConstraintKind::AboveSurface {
                        point,
                        surface: Arc::new(FlatGround {
                            height: rng.next_f64() * *rng.pick(&[size, 1e12]),
                        }),
                    },
                    4 => ConstraintKind::BelowHeight {
                        point,
                        max_height: rng.next_f64() * *rng.pick(&[size, 1e12]),
                    },
                    _ => ConstraintKind::Position {
                        point,
                        target_world: direction(rng) * 1e12,
                    },
                };
                cs.push(Constraint::with_weight(kind, weight(rng)).unwrap());
            }
            for _ in 0..rng.below(4) {
                let j = rng.below(n);
                let kind = if rng.chance(0.5) {
                    let a = rng.next_f64() * 2.0;
                    JointLimitKind::Hinge {
                        axis_local: direction(rng),
                        min: a,
                        max: a + rng.next_f64().abs() * 0.5,
                    }
                } else {
                    JointLimitKind::Cone {
                        axis_local: direction(rng),
                        max_swing: rng.next_f64().abs() * 3.0,
                        twist_min: -0.1,
                        twist_max: 0.1,
                    }
                };
                limits.push(
                    JointLimit::new(j, kind)
                        .unwrap()
                        .with_weight(weight(rng))
                        .unwrap(),
                );
            }
        }
    }
    (cs, limits)
}

/// The violation of `c` at world transforms `w`, computed here
/// independently of the solvers.
fn violation(c: &Constraint, w: &[spacetime::WorldTransform]) -> f64 {
    let at = |p: &BodyPoint| w[p.joint].position_world + w[p.joint].rotation_world * p.offset_local;
    match c.kind() {
        ConstraintKind::Position {
            point,
            target_world,
        } => (at(point) - *target_world).length(),
        ConstraintKind::Orientation {
            joint,
            target_world,
        } => {
            let d = target_world.conjugate() * w[*joint].rotation_world;
            2.0 * d.xyz().length().atan2(d.w.abs())
        }
        ConstraintKind::AbovePlane {
            point,
            normal,
            distance,
        } => (distance - normal.dot(at(point))).max(0.0),
        ConstraintKind::AboveSurface { point, surface } => {
            let p = at(point);
            (surface.height(p.x, p.z) - p.y).max(0.0)
        }
        ConstraintKind::BelowHeight { point, max_height } => (at(point).y - max_height).max(0.0),
    }
}

/// Checks one IK answer: finite unit pose, finite objective, residuals
/// that match the pose, iterations within `limit`, a consistent status.
fn check_solution(
    what: &str,
    p: &IkProblem<'_>,
    out: &IkSolution,
    limit: usize,
    reached_tolerance: f64,
) {
    let sk = p.skeleton;
    assert_eq!(out.pose.len(), sk.len(), "{what}: pose size");
    assert!(
        out.pose.root_position.is_finite(),
        "{what}: root {}",
        out.pose.root_position
    );
    for (i, q) in out.pose.rotations.iter().enumerate() {
        assert!(
            q.is_finite() && (q.length() - 1.0).abs() < 1e-9,
            "{what}: joint {i} rotation {q}"
        );
    }
    let w = forward_kinematics(sk, &out.pose, p.translations);
    for (i, t) in w.iter().enumerate() {
        assert!(
            t.position_world.is_finite() && end_site_world(sk, &w, i).is_none_or(|e| e.is_finite()),
            "{what}: joint {i} at {}",
            t.position_world
        );
    }
    assert!(
        out.objective.is_finite() && out.objective >= 0.0,
        "{what}: objective {}",
        out.objective
    );
    assert!(
        out.iterations <= limit,
        "{what}: {} iterations, the limit is {limit}",
        out.iterations
    );
    assert_eq!(
        out.status == IkStatus::NotConverged,
        out.iterations >= limit,
        "{what}: status {:?} after {} of {limit} iterations",
        out.status,
        out.iterations
    );
    assert_eq!(
        out.residuals.len(),
        p.constraints.len(),
        "{what}: residuals"
    );
    for (k, (c, &r)) in p.constraints.iter().zip(&out.residuals).enumerate() {
        let v = violation(c, &w);
        assert!(
            r.is_finite() && r >= 0.0,
            "{what}: constraint {k} residual {r}"
        );
        let scale = v.abs().max(p.length_scale).max(1.0);
        assert!(
            (r - v).abs() <= 1e-7 * scale,
            "{what}: constraint {k} ({:?}) reports {r:e}, its pose gives {v:e}",
            c.kind()
        );
        if out.status == IkStatus::Reached {
            let tol = match c.kind() {
                ConstraintKind::Orientation { .. } => reached_tolerance,
                _ => reached_tolerance * p.length_scale,
            };
            assert!(
                r <= tol * 1.000_001,
                "{what}: Reached but constraint {k} is {r:e} off"
            );
        }
    }
}

#[test]
fn ik_solvers_stay_finite_on_degenerate_figures_and_adversarial_goals() {
    let mut rng = Rng(0xFA17_5EED);
    let mut solves = 0;
    for round in 0..4 {
        for shape in SHAPES {
            let sk = random_skeleton(&mut rng, shape);
            let map = HumanoidMap::detect(&sk);
            for goals in GOALS {
                let reference = random_pose(&mut rng, &sk);
                let translations = random_translations(&mut rng, &sk);
                let size = extent(&sk, &reference, &translations);
                let (cs, limits) = constraints(&mut rng, &sk, &translations, size, goals);
                let rigidity = if rng.chance(0.7) {
                    Rigidity::for_skeleton(&sk)
                } else {
                    Rigidity::uniform(sk.len(), *rng.pick(&[1e-6, 1.0, 1e6])).unwrap()
                };
                let length_scale = size * *rng.pick(&[1.0, 1.0, 1e-9, 1e9]);
                let p = IkProblem {
                    skeleton: &sk,
                    reference: &reference,
                    translations: &translations,
                    constraints: &cs,
                    limits: &limits,
                    rigidity: &rigidity,
                    length_scale,
                };
                // Deep chains are large problems (300 unknowns and more):
                // fewer iterations keep the test fast.
                let big = sk.len() > 60;
                // (Every joint of a deep chain: 600 rows, 300 unknowns.)
                let big_max = if matches!(goals, Goals::EveryJoint) {
                    2
                } else {
                    8
                };
                let mut out = IkSolution::new();
                for backend in [Backend::LevenbergMarquardt, Backend::ConjugateGradient] {
                    let max = match (big, backend, rng.below(3)) {
                        (true, _, _) => big_max,
                        (false, _, 0) => 3,
                        (false, Backend::ConjugateGradient, _) => 300,
                        (false, Backend::LevenbergMarquardt, _) => 0,
                    };
                    let opts = NumericalOptions::default()
                        .backend(backend)
                        .max_iterations(max);
                    let limit = match (max, backend) {
                        (0, Backend::LevenbergMarquardt) => 200,
                        (0, Backend::ConjugateGradient) => 5000,
                        (m, _) => m,
                    };
                    let what = format!("round {round} {shape:?} {goals:?} {backend:?} max {max}");
                    NumericalSolver::new(opts).solve(&p, &mut out).unwrap();
                    check_solution(&what, &p, &out, limit, opts.reached_tolerance);
                    solves += 1;
                }
                for (k, spine) in [SpineMode::Free, SpineMode::Shared].into_iter().enumerate() {
                    let mut opts = HybridOptions::default().spine(spine);
                    opts.max_iterations = if big || k == 1 { 5 } else { 40 };
                    opts.numerical =
                        NumericalOptions::default().max_iterations(if big { big_max } else { 0 });
                    if rng.chance(0.3) {
                        opts = opts.skip_iterations_when_reached(false);
                    }
                    let mut solver = HybridSolver::new(opts);
                    solver.solve(&p, &map, &mut out).unwrap();
                    let limit = if solver.closed_form_limbs() == 0 {
                        if big { big_max } else { 200 }
                    } else {
                        opts.max_iterations
                    };
                    let what = format!(
                        "round {round} {shape:?} {goals:?} hybrid {spine:?} ({} closed-form limbs)",
                        solver.closed_form_limbs()
                    );
                    check_solution(&what, &p, &out, limit, opts.reached_tolerance);
                    solves += 1;
                }
            }
        }
    }
    assert_eq!(solves, 4 * SHAPES.len() * GOALS.len() * 4);
}

/// A short random clip of a figure: smooth random joint motion.
fn random_clip(rng: &mut Rng, sk: &Skeleton, frames: usize) -> Clip {
    let start = random_pose(rng, sk);
    let speed: Vec<DVec3> = (0..=sk.len()).map(|_| rng.vec3(0.05)).collect();
    let poses: Vec<Pose> = (0..frames)
        .map(|f| {
            let t = f as f64;
            Pose::new(
                start.root_position + speed[0] * t,
                start
                    .rotations
                    .iter()
                    .zip(&speed[1..])
                    .map(|(q, v)| (*q * quatmap::exp(*v * t)).normalize())
                    .collect(),
            )
        })
        .collect();
    let translations: Vec<DVec3> = (0..frames)
        .flat_map(|_| random_translations(rng, sk))
        .collect();
    let motion = Motion::new(sk, 1.0 / 30.0, poses, translations).unwrap();
    Clip {
        skeleton: sk.clone(),
        motion,
    }
}

#[test]
fn fitting_stays_finite_on_degenerate_figures_and_adversarial_goals() {
    let mut rng = Rng(0xF17_FA17);
    let mut fits = 0;
    for shape in SHAPES {
        let sk = random_skeleton(&mut rng, shape);
        let frames = if matches!(shape, Shape::Deep) { 6 } else { 16 };
        let clip = random_clip(&mut rng, &sk, frames);
        let m = &clip.motion;
        let size = extent(&sk, m.pose(0), m.frame_translations(0));
        for goals in GOALS {
            let mut fc = FrameConstraints::new();
            let mut limits = Vec::new();
            for f in 0..frames {
                // Every frame for the every-joint set (and every other
                // frame for the rest).
                if matches!(goals, Goals::EveryJoint) || f % 2 == 0 {
                    let (cs, ls) = constraints(&mut rng, &sk, m.frame_translations(f), size, goals);
                    let cs = cs
                        .into_iter()
                        .map(|c| {
                            let contact = rng.chance(0.3);
                            c.as_contact(contact)
                        })
                        .collect();
                    fc.set_frame(f, cs);
                    if f == 0 {
                        limits = ls;
                    }
                }
            }
            let big = sk.len() > 60;
            let humanoid = matches!(shape, Shape::Humanoid);
            let ik = if humanoid && rng.chance(0.5) {
                IkBackend::Hybrid(HybridOptions {
                    max_iterations: 10,
                    ..HybridOptions::default()
                })
            } else {
                IkBackend::Numerical(NumericalOptions::default().max_iterations(if big {
                    4
                } else {
                    25
                }))
            };
            let levels = 1 + rng.below(4);
            let exact = rng.chance(0.3);
            let options = FitOptions::default()
                .levels(levels)
                .coarsest_spacing(*rng.pick(&[2.0, 8.0, 16.0]))
                .exact_finish(exact)
                .ik(ik)
                .parallel(false);
            let what = format!("{shape:?} {goals:?} {ik:?} levels {levels} exact {exact}");
            let height = size * *rng.pick(&[1.0, 1.0, 1e-6]);
            let (out, report) = fit_motion(&sk, m, &fc, &limits, height, &options)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            fits += 1;
            assert_eq!(out.len(), m.len(), "{what}");
            check_clip_finite(&Clip {
                skeleton: sk.clone(),
                motion: out,
            });
            assert_eq!(report.constrained_frames, fc.frame_count(), "{what}");
            assert_eq!(report.constraints, fc.len(), "{what}");
            assert!(
                report.initial_max_error_percent.is_finite(),
                "{what}: {report:?}"
            );
            assert!(
                !report.levels.is_empty() && report.levels.len() <= levels + usize::from(exact),
                "{what}: {} levels",
                report.levels.len()
            );
            // Hybrid frames may fall back to the numerical solver (200).
            let per_frame = match ik {
                IkBackend::Numerical(o) => o.max_iterations,
                IkBackend::Hybrid(h) => h.max_iterations.max(200),
            };
            for l in &report.levels {
                assert!(
                    l.max_error_percent.is_finite()
                        && l.mean_error_percent.is_finite()
                        && l.max_orientation_error_degrees.is_finite()
                        && l.mean_error_percent <= l.max_error_percent * (1.0 + 1e-12),
                    "{what}: {l:?}"
                );
                assert!(
                    l.ik_iterations <= per_frame * report.constrained_frames,
                    "{what}: {} IK iterations over {} frames",
                    l.ik_iterations,
                    report.constrained_frames
                );
            }
        }
    }
    assert_eq!(fits, SHAPES.len() * GOALS.len());
}

#[test]
fn constructors_reject_non_finite_and_degenerate_targets() {
    let p = BodyPoint::joint(1);
    let bad_vectors = [
        DVec3::new(f64::NAN, 0.0, 0.0),
        DVec3::new(0.0, f64::INFINITY, 0.0),
        DVec3::new(0.0, 0.0, f64::NEG_INFINITY),
    ];
    let check = |r: Result<Constraint, spacetime::Error>, what: &str| {
        let e = r.err().unwrap_or_else(|| panic!("{what} was accepted"));
        let msg = e.to_string();
        assert!(
            msg.contains("non-finite or degenerate target") || msg.contains("weight"),
            "{what}: {msg}"
        );
    };
    for v in bad_vectors {
        check(Constraint::position(p, v), &format!("position target {v}"));
        check(
            Constraint::position(BodyPoint::at(1, v), DVec3::ZERO),
            &format!("point offset {v}"),
        );
        check(
            Constraint::new(ConstraintKind::AbovePlane {
                point: p,
                normal: v,
                distance: 0.0,
            }),
            &format!("plane normal {v}"),
        );
        check(
            Constraint::new(ConstraintKind::BelowHeight {
                point: BodyPoint::at(1, v),
                max_height: 0.0,
            }),
            &format!("below-height offset {v}"),
        );
        check(
            Constraint::new(ConstraintKind::AboveSurface {
                point: BodyPoint::at(1, v),
                surface: Arc::new(FlatGround { height: 0.0 }),
            }),
            &format!("above-surface offset {v}"),
        );
    }
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        check(
            Constraint::orientation(1, DQuat::from_xyzw(0.0, 0.0, 0.0, x)),
            &format!("orientation w {x}"),
        );
        check(
            Constraint::new(ConstraintKind::AbovePlane {
                point: p,
                normal: DVec3::Y,
                distance: x,
            }),
            &format!("plane distance {x}"),
        );
        check(
            Constraint::new(ConstraintKind::BelowHeight {
                point: p,
                max_height: x,
            }),
            &format!("max height {x}"),
        );
    }
    check(
        Constraint::orientation(1, DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
        "the zero quaternion",
    );
    check(
        Constraint::new(ConstraintKind::AbovePlane {
            point: p,
            normal: DVec3::ZERO,
            distance: 1.0,
        }),
        "a zero plane normal",
    );
    let kind = ConstraintKind::Position {
        point: p,
        target_world: DVec3::ZERO,
    };
    for w in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        check(
            Constraint::with_weight(kind.clone(), w),
            &format!("weight {w}"),
        );
    }
    // Limits and rigidity too.
    for (axis, min, max) in [
        (DVec3::ZERO, 0.0, 1.0),
        (DVec3::new(f64::NAN, 0.0, 0.0), 0.0, 1.0),
        (DVec3::X, f64::NAN, 1.0),
        (DVec3::X, 0.0, f64::INFINITY),
        (DVec3::X, 1.0, 0.0),
        // Beyond the twist's (−π, π]: degrees for radians.
        (DVec3::X, -10.0, 150.0),
        (DVec3::X, 1e300, 1e300),
        (DVec3::X, -4.0, 0.0),
    ] {
        let e = JointLimit::new(
            0,
            JointLimitKind::Hinge {
                axis_local: axis,
                min,
                max,
            },
        );
        assert!(
            e.is_err_and(|e| e.to_string().contains("joint limit on joint 0")),
            "hinge {axis} {min} {max}"
        );
    }
    let pi = std::f64::consts::PI;
    for (twist_min, twist_max, ok) in [(-pi, pi, true), (-0.1, 3.5, false), (-1e300, 0.0, false)] {
        let e = JointLimit::new(
            2,
            JointLimitKind::Cone {
                axis_local: DVec3::Y,
                max_swing: 1.0,
                twist_min,
                twist_max,
            },
        );
        assert_eq!(e.is_ok(), ok, "twist {twist_min}..{twist_max}");
        if let Err(e) = e {
            let e = e.to_string();
            assert!(e.contains("joint 2") && e.contains("twist range"), "{e}");
        }
    }
    for a in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(Rigidity::uniform(3, a).is_err(), "rigidity {a}");
    }
}

/// A random humanoid from `seed`: the generator (to draw more from), the
/// skeleton, its humanoid map, a random pose and the default rigidity.
fn random_humanoid(seed: u64) -> (Rng, Skeleton, HumanoidMap, Pose, Rigidity) {
    let mut rng = Rng(seed);
    let sk = random_skeleton(&mut rng, Shape::Humanoid);
    let map = HumanoidMap::detect(&sk);
    let pose = random_pose(&mut rng, &sk);
    let rig = Rigidity::for_skeleton(&sk);
    (rng, sk, map, pose, rig)
}

#[test]
fn solvers_and_fitter_reject_malformed_problems() {
    let (mut rng, sk, map, pose, rig) = random_humanoid(77);
    let good = [Constraint::position(BodyPoint::joint(3), DVec3::ONE).unwrap()];
    let out_of_range = [Constraint::position(BodyPoint::joint(sk.len()), DVec3::ONE).unwrap()];
    let mut nan_pose = pose.clone();
    nan_pose.root_position.x = f64::NAN;
    let short_pose = Pose::identity(sk.len() - 1);
    let short_rig = Rigidity::uniform(sk.len() - 1, 1.0).unwrap();
    let base = IkProblem {
        skeleton: &sk,
        reference: &pose,
        translations: &[],
        constraints: &good,
        limits: &[],
        rigidity: &rig,
        length_scale: 1.7,
    };
    let cases: Vec<(IkProblem<'_>, &str)> = vec![
        (
            IkProblem {
                length_scale: 0.0,
                ..base
            },
            "length scale",
        ),
        (
            IkProblem {
                length_scale: f64::NAN,
                ..base
            },
            "length scale",
        ),
        (
            IkProblem {
                length_scale: f64::INFINITY,
                ..base
            },
            "length scale",
        ),
        (
            IkProblem {
                reference: &nan_pose,
                ..base
            },
            "non-finite",
        ),
        (
            IkProblem {
                reference: &short_pose,
                ..base
            },
            "rotations",
        ),
        (
            IkProblem {
                rigidity: &short_rig,
                ..base
            },
            "rigidity",
        ),
        (
            IkProblem {
                constraints: &out_of_range,
                ..base
            },
            "constraint 0",
        ),
        (
            IkProblem {
                translations: &[DVec3::ZERO],
                ..base
            },
            "translations",
        ),
    ];
    for (p, needle) in &cases {
        let mut out = IkSolution::new();
        let e = NumericalSolver::default()
            .solve(p, &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "numerical: '{e}' lacks '{needle}'");
        let e = HybridSolver::default()
            .solve(p, &map, &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "hybrid: '{e}' lacks '{needle}'");
    }
    let clip = random_clip(&mut rng, &sk, 10);
    let m = &clip.motion;
    let mut fc = FrameConstraints::new();
    fc.add(2, good[0].clone());
    let fit = |fc: &FrameConstraints, h: f64, o: FitOptions| {
        fit_motion(&sk, m, fc, &[], h, &o).unwrap_err().to_string()
    };
    for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(fit(&fc, h, FitOptions::default()).contains("height"), "{h}");
    }
    for s in [0.0, -2.0, f64::NAN, f64::INFINITY] {
        assert!(
            fit(&fc, 1.0, FitOptions::default().coarsest_spacing(s)).contains("spacing"),
            "{s}"
        );
    }
    for l in [0, 31] {
        assert!(fit(&fc, 1.0, FitOptions::default().levels(l)).contains("levels"));
    }
    for t in [-1.0, f64::NAN] {
        assert!(fit(&fc, 1.0, FitOptions::default().tolerance_percent(t)).contains("tolerance"));
    }
    let mut outside = FrameConstraints::new();
    outside.add(10, good[0].clone());
    assert!(fit(&outside, 1.0, FitOptions::default()).contains("frame 10"));
    let mut bad_joint = FrameConstraints::new();
    bad_joint.add(1, out_of_range[0].clone());
    assert!(fit(&bad_joint, 1.0, FitOptions::default()).contains("joint"));
    // What the per-frame IK no longer checks is checked once per fit: the
    // rigidity's length, the limits' joints, a motion of another rig.
    assert!(fit(&fc, 1.0, FitOptions::default().rigidity(short_rig.clone())).contains("rigidity"));
    let limit = JointLimit::new(
        sk.len(),
        JointLimitKind::Hinge {
            axis_local: DVec3::X,
            min: -1.0,
            max: 1.0,
        },
    )
    .unwrap();
    for o in [
        FitOptions::default(),
        FitOptions::default().ik(IkBackend::Numerical(Default::default())),
    ] {
        let e = fit_motion(&sk, m, &fc, std::slice::from_ref(&limit), 1.0, &o)
            .unwrap_err()
            .to_string();
        assert!(e.contains("joint limit 0"), "{e}");
    }
    let fewer = Skeleton::new(sk.joints()[..sk.len() - 1].to_vec()).unwrap();
    let e = fit_motion(
        &fewer,
        m,
        &FrameConstraints::new(),
        &[],
        1.0,
        &FitOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("rotations"), "{e}");
}

/// Finite but extreme numbers. Coordinates beyond ±10¹² and weights above
/// 10¹² are rejected by the constructor (a target at 1e160 used to give an
/// infinite objective, a weight of 1e308 an infinite `√(2ω)`); huge plane
/// normals and quaternions are only directions and are accepted (they used
/// to normalise to zero once `|n|²` overflowed, which made the plane
/// constraint vacuous and the orientation goal NaN) and solved finitely.
#[test]
fn extreme_finite_numbers_are_rejected_or_solved_finitely() {
    let (_, sk, map, reference, rig) = random_humanoid(0xE_F1_E7);
    let hand = sk.find("LeftHand").unwrap();
    let p = BodyPoint::joint(hand);
    let mut solved = 0;
    for big in [1.000_000_1e12, 1e100, 1e160, 1e300, f64::MAX] {
        let v = DVec3::new(big, -big, 0.5 * big);
        let rejected: [(ConstraintKind, f64, &str); 5] = [
            (
                ConstraintKind::Position {
                    point: p,
                    target_world: v,
                },
                1e6,
                "target",
            ),
            (
                ConstraintKind::Position {
                    point: BodyPoint::at(hand, v),
                    target_world: DVec3::ONE,
                },
                1e6,
                "offset",
            ),
            (
                ConstraintKind::AbovePlane {
                    point: p,
                    normal: DVec3::Y,
                    distance: big,
                },
                1e6,
                "plane distance",
            ),
            (
                ConstraintKind::BelowHeight {
                    point: p,
                    max_height: -big,
                },
                1e6,
                "max height",
            ),
            (
                ConstraintKind::Position {
                    point: p,
                    target_world: DVec3::ONE,
                },
                big,
                "weight",
            ),
        ];
        for (kind, w, what) in rejected {
            let e = Constraint::with_weight(kind, w)
                .err()
                .unwrap_or_else(|| panic!("{what} {big:e} accepted"))
                .to_string();
            assert!(
                e.contains("beyond ±1e12") || e.contains("up to 1e12"),
                "{what} {big:e}: {e}"
            );
        }
        let accepted = [
            (
                ConstraintKind::AbovePlane {
                    point: p,
                    normal: DVec3::new(0.0, big, big),
                    distance: 0.0,
                },
                "plane normal",
            ),
            (
                ConstraintKind::Orientation {
                    joint: hand,
                    target_world: DQuat::from_xyzw(big, 0.0, 0.0, big),
                },
                "quaternion",
            ),
        ];
        for (kind, what) in accepted {
            let what = format!("{what} {big:e}");
            let c = Constraint::new(kind).unwrap_or_else(|e| panic!("{what}: {e}"));
            match c.kind() {
                ConstraintKind::AbovePlane { normal, .. } => {
                    let want = DVec3::new(0.0, 1.0, 1.0).normalize();
                    assert!((*normal - want).length() < 1e-15, "{what}: normal {normal}");
                }
                ConstraintKind::Orientation { target_world, .. } => {
                    let want = DQuat::from_xyzw(1.0, 0.0, 0.0, 1.0).normalize();
                    assert!(
                        target_world.abs_diff_eq(want, 1e-15),
                        "{what}: {target_world}"
                    );
                }
                _ => unreachable!(),
            }
            let cs = [c];
            let problem = IkProblem {
                skeleton: &sk,
                reference: &reference,
                translations: &[],
                constraints: &cs,
                limits: &[],
                rigidity: &rig,
                length_scale: 1.7,
            };
            let mut out = IkSolution::new();
            NumericalSolver::default()
                .solve(&problem, &mut out)
                .unwrap();
            check_solution(&format!("numerical, {what}"), &problem, &out, 200, 1e-5);
            let mut solver = HybridSolver::default();
            solver.solve(&problem, &map, &mut out).unwrap();
            let limit = if solver.closed_form_limbs() == 0 {
                200
            } else {
                100
            };
            check_solution(&format!("hybrid, {what}"), &problem, &out, limit, 1e-5);
            solved += 1;
        }
    }
    assert_eq!(solved, 10);
    // At the bound itself everything is accepted and solved finitely.
    let far = DVec3::new(1e12, -1e12, 1e12);
    let cs = [
        Constraint::with_weight(
            ConstraintKind::Position {
                point: BodyPoint::at(hand, far),
                target_world: -far,
            },
            1e12,
        )
        .unwrap(),
        Constraint::new(ConstraintKind::BelowHeight {
            point: p,
            max_height: -1e12,
        })
        .unwrap(),
    ];
    let problem = IkProblem {
        skeleton: &sk,
        reference: &reference,
        translations: &[],
        constraints: &cs,
        limits: &[],
        rigidity: &rig,
        length_scale: 1.7e-3,
    };
    let mut out = IkSolution::new();
    for backend in [Backend::LevenbergMarquardt, Backend::ConjugateGradient] {
        let opts = NumericalOptions::default()
            .backend(backend)
            .max_iterations(300);
        NumericalSolver::new(opts)
            .solve(&problem, &mut out)
            .unwrap();
        check_solution(
            &format!("{backend:?} at the bound"),
            &problem,
            &out,
            300,
            1e-5,
        );
    }
}

/// The hybrid solver's free-spine solve warm-starts from a shared-spine
/// solve; when that used up the iteration limit, the free solve still ran
/// one more iteration, so `iterations` was the limit plus one (found by
/// the random test above: a hand goal 10¹² away, 41 of 40 iterations).
#[test]
fn hybrid_iterations_stay_within_the_limit() {
    let walk = spacetime::example_walk();
    let sk = walk.skeleton;
    let map = HumanoidMap::detect(&sk);
    let reference = walk.motion.pose(30).clone();
    let rig = Rigidity::for_skeleton(&sk);
    let hand = sk.find("LeftHand").unwrap();
    let cs = [Constraint::position(BodyPoint::joint(hand), DVec3::new(1e12, 0.0, 0.0)).unwrap()];
    let problem = IkProblem {
        skeleton: &sk,
        reference: &reference,
        translations: &[],
        constraints: &cs,
        limits: &[],
        rigidity: &rig,
        length_scale: 173.0,
    };
    for limit in [1, 2, 5, 40] {
        let options = HybridOptions {
            max_iterations: limit,
            ..HybridOptions::default()
        };
        let mut solver = HybridSolver::new(options);
        let mut out = IkSolution::new();
        solver.solve(&problem, &map, &mut out).unwrap();
        assert_eq!(solver.closed_form_limbs(), 1);
        check_solution(&format!("limit {limit}"), &problem, &out, limit, 1e-5);
        // (`check_solution` holds the iterations to the limit and the
        // status to them.) The small limits stop the warm start itself,
        // the case of the bug; with 40 it may settle first, on a
        // compromise: the goal is out of reach.
        if limit <= 5 {
            assert_eq!(out.status, IkStatus::NotConverged, "limit {limit}");
        }
        assert_ne!(out.status, IkStatus::Reached, "limit {limit}");
    }
}
