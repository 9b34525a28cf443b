//! The hybrid solver's tests.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use glam::{DQuat, DVec3};
use quatmap::{Displacement, Pose};

use super::super::options::{BENT_SINE, hinge_axes_from_motion};
use super::*;
use crate::ik::{BodyPoint, Constraint, IkProblem, IkSolution, NumericalSolver, Rigidity};
use crate::{HumanoidMap, LimbId, Skeleton, character_height, example_walk, forward_kinematics};

/// The problem of `constraints` from `reference`, without joint limits.
fn problem<'a>(
    skeleton: &'a Skeleton,
    reference: &'a Pose,
    translations: &'a [DVec3],
    constraints: &'a [Constraint],
    rigidity: &'a Rigidity,
    length_scale: f64,
) -> IkProblem<'a> {
    IkProblem {
        skeleton,
        reference,
        translations,
        constraints,
        limits: &[],
        rigidity,
        length_scale,
    }
}

/// A closed-form answer hands over its displacement (the fitter's
/// IK row): that is the answer's pose ⊖ the reference, the knee's taken
/// about its hinge axis, to rounding, for feet with and without goal
/// orientations and hands, over many frames.
#[test]
fn closed_form_displacements_are_the_answer_minus_the_reference() {
    let clip = example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let rig = Rigidity::for_skeleton(sk);
    let mut solver = HybridSolver::new(
        HybridOptions::default()
            .iterate_numerically(true)
            .stop_when_reached(true),
    );
    let mut out = IkSolution::new();
    let (mut d, mut row) = (Displacement::default(), vec![0.0; 3 * (sk.len() + 1)]);
    let mut checked = 0;
    for f in (0..m.len()).step_by(3) {
        let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
        let mut cs = Vec::new();
        for (i, id) in LimbId::ALL.into_iter().enumerate() {
            let limb = map.limb(id).unwrap();
            let (j, s) = (limb.lower(), w[limb.upper()].position_world);
            let t = (f * 3 + i) as f64;
            // Moved about and 4 % toward the upper joint: in reach.
            let shift = 0.02 * h * DVec3::new(t.sin(), (1.7 * t).cos(), (0.3 * t).sin());
            let target = s + 0.96 * (w[j].position_world + shift - s);
            cs.push(Constraint::position(BodyPoint::joint(j), target).unwrap());
            if i % 2 == f % 2 {
                let q = DQuat::from_rotation_y(0.2 * t.cos()) * w[j].rotation_world;
                cs.push(Constraint::orientation(j, q).unwrap());
            }
        }
        let p = problem(sk, m.pose(f), m.frame_translations(f), &cs, &rig, h);
        solver.solve(&p, &map, &mut out).unwrap();
        if !solver.closed_form_displacement(&mut row) {
            continue;
        }
        out.pose.ominus_into(m.pose(f), &mut d);
        let mut flat = vec![0.0; row.len()];
        d.write_flat(&mut flat);
        for (c, (a, b)) in row.iter().zip(&flat).enumerate() {
            assert!((a - b).abs() < 1e-12, "frame {f}, column {c}: {a} vs {b}");
        }
        checked += 1;
    }
    assert!(checked > 50, "{checked} closed-form frames");
}

/// The elbow-nearest start candidate never raises Eq. 6 at a
/// closed-form answer (the start takes the better of two swivels, one
/// of them the reference's, which is all it takes with the candidate
/// off), over feet and hands moved about within reach.
#[test]
fn the_elbow_candidate_never_raises_the_objective() {
    let clip = example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let rig = Rigidity::for_skeleton(sk);
    let ends: Vec<usize> = LimbId::ALL
        .iter()
        .map(|&id| map.limb(id).unwrap().lower())
        .collect();
    let base = HybridOptions::default();
    let mut on = HybridSolver::new(base);
    let mut off = HybridSolver::new(base.elbow_candidate(false));
    let (mut a, mut b) = (IkSolution::new(), IkSolution::new());
    let (mut both_closed, mut better) = (0, 0);
    for (f, turn) in (0..m.len())
        .step_by(7)
        .flat_map(|f| [(f, false), (f, true)])
    {
        let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
        // Ends moved 3 % of the height along a frame-dependent
        // direction, then 5 % toward their limb's upper joint (in
        // reach); or swung 0.6 rad about the upper joint.
        let cs: Vec<Constraint> = ends
            .iter()
            .zip(LimbId::ALL)
            .enumerate()
            .map(|(i, (&j, id))| {
                let t = (f * 7 + i * 3) as f64;
                let d = DVec3::new(t.sin(), (1.3 * t).cos(), (0.7 * t).sin()).normalize();
                let s = w[map.limb(id).unwrap().upper()].position_world;
                let target = if turn {
                    s + DQuat::from_axis_angle(d, 0.6) * (w[j].position_world - s)
                } else {
                    s + 0.95 * (w[j].position_world + 0.03 * h * d - s)
                };
                Constraint::position(BodyPoint::joint(j), target).unwrap()
            })
            .collect();
        let p = problem(sk, m.pose(f), m.frame_translations(f), &cs, &rig, h);
        on.solve(&p, &map, &mut a).unwrap();
        off.solve(&p, &map, &mut b).unwrap();
        if a.iterations > 0 || b.iterations > 0 {
            continue;
        }
        both_closed += 1;
        assert!(
            a.objective <= b.objective * (1.0 + 1e-12),
            "frame {f}: with the candidate {} > without {}",
            a.objective,
            b.objective
        );
        if a.objective < b.objective * (1.0 - 1e-9) {
            better += 1;
        }
    }
    assert!(both_closed > 10, "{both_closed} closed-form answers");
    // On this walk the candidate rarely or never helps; the real
    // terrain walk's fits with and without it are compared in
    // `tests/tests/ik_hybrid_real.rs`.
    eprintln!("the elbow candidate lowered Eq. 6 in {better} of {both_closed} answers");
}

/// The example walk's knees bend about one axis each (its legs are
/// generated with hinge knees): measured to rounding. Knees that never
/// bend give no axis, nor do knees bent as often one way as the
/// mirrored way (their normals cancel), nor a motion of the wrong
/// skeleton.
#[test]
fn hinge_axes_come_from_bent_frames_that_agree() {
    let clip = example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let axes = hinge_axes_from_motion(sk, m, &map);
    for id in [LimbId::LeftLeg, LimbId::RightLeg] {
        let limb = map.limb(id).unwrap();
        let a = axes[id.index()].unwrap();
        // Every bent frame's plane normal, in the thigh's frame, is the axis.
        let mut bent = 0;
        for f in 0..m.len() {
            let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
            let u = w[limb.middle()].position_world - w[limb.upper()].position_world;
            let l = w[limb.lower()].position_world - w[limb.middle()].position_world;
            let n = u.cross(l);
            if n.length() > BENT_SINE * u.length() * l.length() {
                bent += 1;
                let nu = (w[limb.upper()].rotation_world.inverse() * n).normalize();
                assert!(
                    nu.dot(a) > 1.0 - 1e-9,
                    "{} frame {f}: {nu} vs {a}",
                    id.name()
                );
            }
        }
        assert!(bent > m.len() / 4, "{}: {bent} bent frames", id.name());
    }
    // Straight knees only: no axis for the legs.
    let rest = m.pose(0).clone();
    let mut straight = rest.clone();
    let knees = [LimbId::LeftLeg, LimbId::RightLeg].map(|id| map.limb(id).unwrap().middle());
    for &k in &knees {
        straight.rotations[k] = DQuat::IDENTITY;
    }
    let still = m.with_poses(sk, vec![straight; m.len()]).unwrap();
    let none = hinge_axes_from_motion(sk, &still, &map);
    assert!(none[LimbId::LeftLeg.index()].is_none() && none[LimbId::RightLeg.index()].is_none());
    // Half the frames bent forward, half the mirrored way.
    let poses: Vec<Pose> = (0..m.len())
        .map(|f| {
            let mut p = m.pose(f).clone();
            if f % 2 == 1 {
                for &k in &knees {
                    p.rotations[k] = p.rotations[k].conjugate();
                }
            }
            p
        })
        .collect();
    let mixed = m.with_poses(sk, poses).unwrap();
    let mixed_axes = hinge_axes_from_motion(sk, &mixed, &map);
    assert!(
        mixed_axes[LimbId::LeftLeg.index()].is_none(),
        "{:?}",
        mixed_axes[LimbId::LeftLeg.index()]
    );
    // A map from a bigger skeleton than the motion's: nothing.
    let other = crate::Skeleton::new(sk.joints()[..1].to_vec()).unwrap();
    assert_eq!(hinge_axes_from_motion(&other, m, &map), [None; 4]);
}

/// One solver reused over problems whose structure changes (feet
/// planted and lifted, a hand added, offset points, a knee limit, a
/// rescaled skeleton with the same joints) answers every one exactly
/// as a fresh solver does: the kept set-up never leaks from one
/// structure, or one skeleton's numbers, into the next.
#[test]
fn a_reused_solver_answers_as_a_fresh_one() {
    let clip = example_walk();
    let (sk0, m) = (&clip.skeleton, &clip.motion);
    let big = sk0.scaled(1.3);
    let map = HumanoidMap::detect(sk0);
    let h = character_height(sk0, Some(m));
    let rig = Rigidity::for_skeleton(sk0);
    let foot = |id| map.limb(id).unwrap().lower();
    let (lf, rf) = (foot(LimbId::LeftLeg), foot(LimbId::RightLeg));
    let hand = map.limb(LimbId::LeftArm).unwrap().lower();
    let knee = map.limb(LimbId::LeftLeg).unwrap().middle();
    let limits = [crate::ik::JointLimit::new(
        knee,
        crate::ik::JointLimitKind::Hinge {
            axis_local: DVec3::X,
            min: -2.5,
            max: 0.0,
        },
    )
    .unwrap()];
    type Case<'a> = (
        &'a crate::Skeleton,
        usize,
        Vec<(usize, bool, bool, f64)>,
        bool,
    );
    // (skeleton, frame, [(joint, orientation too, offset point, shift)], knee limit)
    let cases: Vec<Case> = vec![
        (
            sk0,
            10,
            vec![(lf, true, false, 0.02), (rf, true, false, -0.01)],
            false,
        ),
        (
            sk0,
            11,
            vec![(lf, true, false, 0.03), (rf, true, false, 0.0)],
            false,
        ),
        (sk0, 12, vec![(lf, true, false, 0.02)], false),
        (
            sk0,
            13,
            vec![(lf, true, true, 0.02), (hand, false, false, 0.05)],
            false,
        ),
        (sk0, 14, vec![(rf, false, false, -0.2)], false),
        (
            sk0,
            15,
            vec![(lf, true, false, 0.02), (rf, true, false, 0.01)],
            true,
        ),
        (
            &big,
            16,
            vec![(lf, true, false, 0.02), (rf, true, false, 0.01)],
            false,
        ),
        (
            sk0,
            17,
            vec![(lf, true, false, 0.02), (rf, true, false, 0.01)],
            false,
        ),
    ];
    let mut reused = HybridSolver::new(HybridOptions::default());
    let mut reused_iterating = HybridSolver::new(
        HybridOptions::default()
            .iterate_numerically(true)
            .stop_when_reached(true),
    );
    let mut reused_numerical = NumericalSolver::default();
    let (mut a, mut b) = (IkSolution::new(), IkSolution::new());
    let same = |a: &IkSolution, b: &IkSolution, what: &str| {
        assert_eq!(a.pose, b.pose, "{what}: poses differ");
        assert_eq!(a.residuals, b.residuals, "{what}: residuals differ");
        assert_eq!(a.objective.to_bits(), b.objective.to_bits(), "{what}");
        assert_eq!((a.iterations, a.status), (b.iterations, b.status), "{what}");
    };
    for (k, (sk, f, goals, limited)) in cases.iter().enumerate() {
        let reference = m.pose(*f).clone();
        let w = forward_kinematics(sk, &reference, &[]);
        let mut cs = Vec::new();
        for &(j, ori, offset, shift) in goals {
            let off = if offset {
                DVec3::new(0.0, 0.0, 0.05 * h)
            } else {
                DVec3::ZERO
            };
            let point = BodyPoint::at(j, off);
            let p = w[j].position_world + w[j].rotation_world * off;
            let target = p + DVec3::new(0.3 * shift, shift, -0.5 * shift) * h;
            cs.push(Constraint::position(point, target).unwrap());
            if ori {
                let q = DQuat::from_rotation_y(2.0 * shift) * w[j].rotation_world;
                cs.push(Constraint::orientation(j, q).unwrap());
            }
        }
        let p = IkProblem {
            skeleton: sk,
            reference: &reference,
            translations: &[],
            constraints: &cs,
            limits: if *limited { &limits } else { &[] },
            rigidity: &rig,
            length_scale: h,
        };
        for (solver, options) in [
            (&mut reused, HybridOptions::default()),
            (
                &mut reused_iterating,
                HybridOptions::default()
                    .iterate_numerically(true)
                    .stop_when_reached(true),
            ),
        ] {
            solver.solve(&p, &map, &mut a).unwrap();
            HybridSolver::new(options).solve(&p, &map, &mut b).unwrap();
            same(&a, &b, &format!("hybrid, case {k}"));
        }
        reused_numerical.solve(&p, &mut a).unwrap();
        NumericalSolver::default().solve(&p, &mut b).unwrap();
        same(&a, &b, &format!("numerical, case {k}"));
    }
    // The same constraints, one frame with the left knee exactly
    // straight (no hinge axis: that leg is not closed-form, the set of
    // closed-form limbs changes while the structure does not), then
    // bent again, then straight again.
    let lknee = map.limb(LimbId::LeftLeg).unwrap().middle();
    for (k, straight) in [false, true, false, true].into_iter().enumerate() {
        let mut reference = m.pose(40).clone();
        if straight {
            reference.rotations[lknee] = DQuat::IDENTITY;
        }
        let w = forward_kinematics(sk0, &reference, &[]);
        let mut cs = Vec::new();
        for (j, shift) in [(lf, 0.02), (rf, -0.01)] {
            let target = w[j].position_world + DVec3::new(0.0, shift, 0.0) * h;
            cs.push(Constraint::position(BodyPoint::joint(j), target).unwrap());
            cs.push(Constraint::orientation(j, w[j].rotation_world).unwrap());
        }
        let p = problem(sk0, &reference, &[], &cs, &rig, h);
        reused.solve(&p, &map, &mut a).unwrap();
        assert_eq!(reused.closed_form_limbs(), if straight { 1 } else { 2 });
        HybridSolver::new(HybridOptions::default())
            .solve(&p, &map, &mut b)
            .unwrap();
        same(&a, &b, &format!("hybrid, knee case {k}"));
    }
}

/// The residual Jacobian over the reduced unknowns (closed-form limb
/// response by the chain rule) equals central differences of the
/// residual vector itself, in both spine modes, away from the start.
#[test]
fn reduced_jacobian_matches_central_differences() {
    let clip = example_walk();
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let rig = Rigidity::for_skeleton(sk);
    let reference = m.pose(37).clone();
    let w = forward_kinematics(sk, &reference, &[]);
    let mut cs = Vec::new();
    for (k, id) in LimbId::ALL.into_iter().enumerate() {
        let j = map.limb(id).unwrap().lower();
        let shift = DVec3::new(0.02, -0.03 + 0.01 * k as f64, 0.015) * h;
        cs.push(Constraint::position(BodyPoint::joint(j), w[j].position_world + shift).unwrap());
        if matches!(id, LimbId::LeftLeg | LimbId::RightLeg) {
            let q = DQuat::from_rotation_y(0.1) * w[j].rotation_world;
            cs.push(Constraint::orientation(j, q).unwrap());
        }
    }
    let p = problem(sk, &reference, &[], &cs, &rig, h);
    for spine in [SpineMode::Free, SpineMode::Shared] {
        let options = HybridOptions::default().spine(spine);
        let mut s = HybridSolver::new(options);
        assert!(s.model.prepare(&p, &map, &options));
        let (n, m_rows) = (s.model.n(), s.model.m());
        assert!(n > s.model.plans.len(), "{spine:?}: no torso unknowns");
        s.y = vec![0.0; n];
        s.model.start(&p, &mut s.y);
        // Away from the start: every unknown moved a little.
        for (i, v) in s.y.iter_mut().enumerate() {
            *v += 0.01 * ((i as f64) * 0.7).sin();
        }
        s.jacobian(&p);
        let analytic = s.jac.clone();
        let (mut rp, mut rm) = (vec![0.0; m_rows], vec![0.0; m_rows]);
        let mut worst = 0.0f64;
        for i in 0..n {
            let step = 1e-6;
            let yi = s.y[i];
            s.y[i] = yi + step;
            assert!(s.model.eval(&p, &s.y, Some(&mut rp)).is_finite());
            s.y[i] = yi - step;
            assert!(s.model.eval(&p, &s.y, Some(&mut rm)).is_finite());
            s.y[i] = yi;
            for r in 0..m_rows {
                let fd = (rp[r] - rm[r]) / (2.0 * step);
                let a = analytic[i * m_rows + r];
                worst = worst.max((fd - a).abs() / (1.0 + fd.abs()));
            }
        }
        assert!(
            worst < 1e-5,
            "{spine:?}: worst relative Jacobian error {worst}"
        );
    }
}
