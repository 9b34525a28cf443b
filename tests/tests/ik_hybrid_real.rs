//! The hybrid IK solver (closed-form limbs, Sec. 5.2) on real skeletons
//! and poses: perturb a captured pose, take the perturbed pose's own hand
//! and foot positions (feet also orientations) as goals (reachable by
//! construction), solve from the unperturbed pose, check the goals by
//! independent forward kinematics and compare the objective with the
//! numerical Levenberg–Marquardt solver's on the same figure: the
//! closed-form limbs' elbows and knees are 1-DOF hinges, so the numerical
//! solver gets `JointLimitKind::Axis` limits on the same axes (with
//! 3-DOF ball elbows and knees it has more freedom, and its objective is
//! lower for that reason alone: reported too).

// Unwrapping in the helpers is as fine as in the tests themselves.
#![allow(clippy::unwrap_used)]

use spacetime::ik::{
    BodyPoint, Constraint, HybridOptions, HybridSolver, IkProblem, IkSolution, IkStatus,
    JointLimit, JointLimitKind, NumericalOptions, NumericalSolver, Rigidity, SpineMode,
};
use spacetime::{
    FitOptions, HumanoidMap, IkBackend as FitIk, LimbId, character_height, fit_motion,
    forward_kinematics, read_bvh_file,
};

/// Objective ratios hybrid / numerical (sorted) and the worst goal error
/// (fraction of the height) for one hybrid configuration over the
/// perturbed poses; the numerical solver's elbows and knees are hinges on
/// the hybrid's axes when `hinged`, else ball joints.
fn run(
    options: HybridOptions,
    label: &str,
    trials: usize,
    hinged: bool,
) -> Option<(Vec<f64>, f64, usize)> {
    let clips = tests::mocap_clips();
    if clips.is_empty() {
        return None;
    }
    let mut rng = tests::Rng(7);
    let mut ratios = Vec::new();
    let mut worst_rel = 0.0f64;
    let mut zero_iter = 0;
    let mut not_converged = 0;
    for path in &clips {
        let clip = read_bvh_file(path).unwrap().clip;
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let ends: Vec<usize> = LimbId::ALL
            .iter()
            .filter_map(|&id| map.limb(id))
            .map(|l| l.lower())
            .collect();
        if ends.len() != 4 || m.is_empty() {
            continue;
        }
        let h = character_height(sk, Some(m));
        let rig = Rigidity::for_skeleton(sk);
        let mut hybrid = HybridSolver::new(options);
        let mut numerical = NumericalSolver::new(NumericalOptions::default());
        let (mut oh, mut on) = (IkSolution::new(), IkSolution::new());
        for trial in 0..trials {
            let f = (m.len() / 3 + 23 * trial) % m.len();
            let reference = m.pose(f).clone();
            let tr = m.frame_translations(f);
            let (cs, w) = tests::perturbed_goals(sk, &reference, tr, &ends, h, &mut rng);
            let p = IkProblem {
                skeleton: sk,
                reference: &reference,
                translations: tr,
                constraints: &cs,
                limits: &[],
                rigidity: &rig,
                length_scale: h,
            };
            hybrid.solve(&p, &map, &mut oh).unwrap();
            let hinges: Vec<JointLimit> = hybrid
                .hinge_axes()
                .filter(|_| hinged)
                .map(|(j, axis_local)| {
                    JointLimit::new(j, JointLimitKind::Axis { axis_local }).unwrap()
                })
                .collect();
            assert_eq!(hinges.len(), if hinged { 4 } else { 0 });
            // The hybrid's middle joints do turn about those axes only.
            for (j, axis) in hybrid.hinge_axes() {
                let v = quatmap::log(reference.rotations[j].conjugate() * oh.pose.rotations[j]);
                assert!(
                    v.cross(axis).length() < 1e-9,
                    "{} joint {j}: displacement {v} off the hinge axis {axis}",
                    path.display()
                );
            }
            let same_figure = IkProblem {
                limits: &hinges,
                ..p
            };
            numerical.solve(&same_figure, &mut on).unwrap();
            assert!(oh.pose.is_finite() && oh.objective.is_finite());
            assert_eq!(hybrid.closed_form_limbs(), 4, "{}", path.display());
            let wo = forward_kinematics(sk, &oh.pose, tr);
            let worst = ends
                .iter()
                .map(|&j| (wo[j].position_world - w[j].position_world).length())
                .fold(0.0, f64::max);
            worst_rel = worst_rel.max(worst / h);
            assert!(
                worst < 1e-4 * h,
                "{label} {} frame {f}: worst end error {} of height, {:?} after {} iterations",
                path.display(),
                worst / h,
                oh.status,
                oh.iterations
            );
            if oh.status == IkStatus::NotConverged {
                not_converged += 1;
            }
            if oh.iterations == 0 {
                zero_iter += 1;
            }
            if std::env::var_os("HYBRID_DEBUG").is_some() && oh.objective > 1.3 * on.objective {
                eprintln!(
                    "  {label} {} f{f}: hybrid {:.4e} ({} it, {:?}) numerical {:.4e} ({} it)",
                    path.file_name().unwrap().to_string_lossy(),
                    oh.objective,
                    oh.iterations,
                    oh.status,
                    on.objective,
                    on.iterations
                );
                let mut big: Vec<(f64, String)> = (0..sk.len())
                    .map(|j| {
                        (
                            quatmap::log(reference.rotations[j].conjugate() * oh.pose.rotations[j])
                                .length(),
                            sk.joint(j).name.clone(),
                        )
                    })
                    .collect();
                big.sort_by(|a, b| b.0.total_cmp(&a.0));
                eprintln!("    {:?}", &big[..4]);
            }
            ratios.push(oh.objective / on.objective);
        }
    }
    ratios.sort_by(f64::total_cmp);
    let med = ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN);
    let p95 = ratios
        .get((ratios.len() * 95) / 100)
        .copied()
        .unwrap_or(f64::NAN);
    let figure = if hinged { "hinged" } else { "ball-jointed" };
    eprintln!(
        "{label}, numerical {figure}: {} poses, objective ratio hybrid/numerical min {:.4} median {med:.4} 95th percentile {p95:.4} max {:.4}; worst goal error {worst_rel:.2e} of height; {zero_iter} answered without iterating, {not_converged} hit the iteration limit",
        ratios.len(),
        ratios.first().copied().unwrap_or(f64::NAN),
        ratios.last().copied().unwrap_or(f64::NAN),
    );
    Some((ratios, worst_rel, not_converged))
}

#[test]
fn hybrid_reaches_perturbed_goals_and_matches_numerical_objective() {
    let Some((ratios, worst, _)) = run(
        HybridOptions::default().skip_iterations_when_reached(false),
        "free spine, iterate",
        4,
        true,
    ) else {
        return;
    };
    assert!(ratios.len() >= 6, "only {} poses", ratios.len());
    assert!(worst < 1e-4);
    // Measured (84 poses): 81 at 1.0000 (the same minimum), then 1.014,
    // 1.30 and 1.94: Eq. 6 is not convex and from the same start the two
    // parametrisations can settle in different minima (in the worst one
    // the hybrid straightens a crouching knee by 0.44 rad where the
    // numerical solver turns the hip and ankle). So: at least 95 % of the
    // poses within 1.05x, and a bound on the rest so regressions show.
    let within = ratios.iter().filter(|&&r| r <= 1.05).count();
    assert!(
        within * 100 >= 95 * ratios.len(),
        "only {within} of {} poses within 1.05x: {ratios:?}",
        ratios.len()
    );
    let med = ratios[ratios.len() / 2];
    // (Equal up to the penalty slack of the hinges and the stopping tests.)
    assert!(
        med <= 1.001,
        "median hybrid/numerical objective ratio {med}"
    );
    let max = ratios.last().copied().unwrap_or(0.0);
    assert!(
        max <= 2.5,
        "hybrid objective up to {max}x the numerical one"
    );
    // Nor is the hybrid ever much better: the same minimum, or a local one.
    assert!(
        ratios[0] >= 0.999,
        "hybrid below the numerical: {}",
        ratios[0]
    );
}

#[test]
fn hybrid_configurations_report() {
    // The numerical solver with ball-jointed elbows and knees: more
    // freedom, a lower objective (median about 1.12x below the hybrid's).
    if run(
        HybridOptions::default().skip_iterations_when_reached(false),
        "free spine, iterate",
        2,
        false,
    )
    .is_none()
    {
        return;
    }
    for (opts, label) in [
        (HybridOptions::default(), "free spine, skip when reached"),
        (
            HybridOptions::default()
                .spine(SpineMode::Shared)
                .skip_iterations_when_reached(false),
            "shared spine, iterate",
        ),
        (
            HybridOptions::default().spine(SpineMode::Shared),
            "shared spine, skip when reached",
        ),
    ] {
        if run(opts, label, 2, true).is_none() {
            return;
        }
    }
}

/// The hinge axes `hinge_axes_from_motion` measures are the knees' own:
/// unit, across the thigh (to 1e-4: some rigs translate their joints a
/// little every frame), and the bend-plane normal of nearly every bent
/// frame lies within 25° of it (captured knees are 3-DOF rotations, so
/// not exactly; the worst clip here has 96 %). A straight knee (its
/// rotation the identity, which in these rigs' rest poses is a straight
/// leg) is then solved in closed form on that axis, bending the way the
/// clip's knees bend, where without the axis the limb cannot be built and
/// the problem goes to the numerical solver.
#[test]
fn straight_knees_solve_in_closed_form_on_the_measured_hinge_axis() {
    let clips = tests::mocap_clips();
    if clips.is_empty() {
        eprintln!("skipped: no mocap clips (set SPACETIME_MOCAP_DIR)");
        return;
    }
    let options = HybridOptions::default()
        .iterate_numerically(true)
        .stop_when_reached(true);
    let mut straight_cases = 0;
    for path in &clips {
        let name = tests::clip_name(path);
        let clip = read_bvh_file(path).unwrap().clip;
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let axes = spacetime::ik::hinge_axes_from_motion(sk, m, &map);
        let h = character_height(sk, Some(m));
        let rig = Rigidity::for_skeleton(sk);
        for (li, id) in LimbId::ALL.into_iter().enumerate() {
            let Some(limb) = map.limb(id) else {
                assert!(axes[li].is_none(), "{name}: an axis for a missing limb");
                continue;
            };
            let (u, mid, low) = (limb.upper(), limb.middle(), limb.lower());
            let a = axes[li].unwrap_or_else(|| panic!("{name} {}: no axis", id.name()));
            assert!((a.length() - 1.0).abs() < 1e-12, "{name} {}", id.name());
            let bone = sk.joint(mid).offset.normalize();
            assert!(
                a.dot(bone).abs() < 1e-4,
                "{name} {}: axis {a} not across the bone",
                id.name()
            );
            if !matches!(id, LimbId::LeftLeg | LimbId::RightLeg) {
                continue;
            }
            let (mut bent, mut close) = (0usize, 0usize);
            for f in 0..m.len() {
                let w = forward_kinematics(sk, m.pose(f), m.frame_translations(f));
                let ub = w[mid].position_world - w[u].position_world;
                let lb = w[low].position_world - w[mid].position_world;
                let n = ub.cross(lb);
                if n.length() <= 0.1 * ub.length() * lb.length() {
                    continue;
                }
                bent += 1;
                if (w[u].rotation_world.inverse() * n).normalize().dot(a) > 25f64.to_radians().cos()
                {
                    close += 1;
                }
            }
            assert!(
                close as f64 >= 0.9 * bent as f64 && bent > 0,
                "{name} {}: only {close} of {bent} bent frames within 25° of the axis",
                id.name()
            );

            // The knee straightened at a mid-clip frame, the ankle pulled
            // 5 % of the leg toward the hip, its orientation kept.
            let f = m.len() / 2;
            let mut reference = m.pose(f).clone();
            reference.rotations[mid] = glam::DQuat::IDENTITY;
            let tr = m.frame_translations(f);
            let w = forward_kinematics(sk, &reference, tr);
            let (hip, knee, ankle) = (
                w[u].position_world,
                w[mid].position_world,
                w[low].position_world,
            );
            let (ub, lb) = (knee - hip, ankle - knee);
            if ub.cross(lb).length() > 1e-9 * ub.length() * lb.length() {
                continue; // this rig's rest knee is not straight
            }
            straight_cases += 1;
            let target = hip + 0.95 * (ankle - hip);
            let cs = [
                Constraint::position(BodyPoint::joint(low), target).unwrap(),
                Constraint::orientation(low, w[low].rotation_world).unwrap(),
            ];
            let problem = IkProblem {
                skeleton: sk,
                reference: &reference,
                translations: tr,
                constraints: &cs,
                limits: &[],
                rigidity: &rig,
                length_scale: h,
            };
            let mut out = IkSolution::new();
            let mut without = HybridSolver::new(options);
            without.solve(&problem, &map, &mut out).unwrap();
            assert_eq!(
                without.closed_form_limbs(),
                0,
                "{name} {}: built without an axis",
                id.name()
            );
            let mut with = HybridSolver::new(options.fallback_hinge_axes(axes));
            with.solve(&problem, &map, &mut out).unwrap();
            assert_eq!(with.closed_form_limbs(), 1, "{name} {}", id.name());
            assert_eq!(
                out.iterations,
                0,
                "{name} {}: not answered in closed form",
                id.name()
            );
            assert_eq!(out.status, IkStatus::Reached, "{name} {}", id.name());
            // Independent forward kinematics of the answer.
            let wo = forward_kinematics(sk, &out.pose, tr);
            assert!(
                (wo[low].position_world - target).length() < 1e-6 * h,
                "{name} {}",
                id.name()
            );
            let turn = quatmap::log(w[low].rotation_world.conjugate() * wo[low].rotation_world);
            assert!(
                turn.length() < 1e-9,
                "{name} {}: ankle turned {turn}",
                id.name()
            );
            let ub = wo[mid].position_world - wo[u].position_world;
            let lb = wo[low].position_world - wo[mid].position_world;
            let n = wo[u].rotation_world.inverse() * ub.cross(lb);
            assert!(
                n.normalize().dot(a) > 1.0 - 1e-9,
                "{name} {}: the knee bent about {} (axis {a})",
                id.name(),
                n.normalize()
            );
        }
    }
    assert!(straight_cases > 0, "no rig with a straight rest knee");
    eprintln!("{straight_cases} straight knees solved in closed form");
}

/// The fitter's IK leaves out the elbow-nearest start candidate
/// (`HybridOptions::elbow_candidate`); on the real terrain walk
/// (`spacetime bench`'s problem, the feet held point by point) the fit
/// with it differs from the fit without by under 0.005 percentage points
/// of max and mean error at every level (0.0024 measured at level 1), and
/// under 0.1° of orientation error, and every joint of every frame by
/// under 0.1 rad (0.088 measured, 5°; 0.0017 when the ankle alone was
/// held): the candidate wins rarely and by little.
#[test]
fn the_fit_needs_no_elbow_candidate_on_the_terrain_walk() {
    let Some(path) = tests::mocap_clip("cmu_max_131_01_start_walk_stop.bvh") else {
        eprintln!("skipped: no mocap clips (set SPACETIME_MOCAP_DIR)");
        return;
    };
    let clip = read_bvh_file(&path).unwrap().clip;
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let walk = spacetime::terrain_walk_problem(&clip, &spacetime::BenchOptions::default()).unwrap();
    let FitIk::Hybrid(fitters) = FitOptions::default_ik() else {
        panic!("the fitter's IK is not the hybrid");
    };
    assert!(!fitters.elbow_candidate);
    let fit = |o: HybridOptions| {
        let options = FitOptions {
            ik: FitIk::Hybrid(o),
            parallel: false,
            ..FitOptions::default()
        };
        fit_motion(sk, m, &walk.constraints, &[], walk.height, &options).unwrap()
    };
    let (without, rw) = fit(fitters);
    let (with, rc) = fit(fitters.elbow_candidate(true));
    assert_eq!(rw.levels.len(), rc.levels.len());
    for (k, (a, b)) in rw.levels.iter().zip(&rc.levels).enumerate() {
        eprintln!(
            "level {}: max {:.4} / {:.4} %, mean {:.4} / {:.4} %, orientation {:.3} / {:.3}°",
            k + 1,
            a.max_error_percent,
            b.max_error_percent,
            a.mean_error_percent,
            b.mean_error_percent,
            a.max_orientation_error_degrees,
            b.max_orientation_error_degrees
        );
        assert!(
            (a.max_error_percent - b.max_error_percent).abs() < 5e-3,
            "level {}",
            k + 1
        );
        assert!(
            (a.mean_error_percent - b.mean_error_percent).abs() < 5e-3,
            "level {}",
            k + 1
        );
        assert!(
            (a.max_orientation_error_degrees - b.max_orientation_error_degrees).abs() < 0.1,
            "level {}",
            k + 1
        );
    }
    let mut worst = 0.0f64;
    for f in 0..m.len() {
        for (p, q) in without
            .pose(f)
            .rotations
            .iter()
            .zip(&with.pose(f).rotations)
        {
            worst = worst.max(quatmap::log(p.conjugate() * *q).length());
        }
    }
    eprintln!("largest joint difference {worst:.2e} rad");
    assert!(worst < 0.1, "a joint differs by {worst} rad");
}
