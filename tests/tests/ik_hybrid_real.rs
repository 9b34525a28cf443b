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
    HybridOptions, HybridSolver, IkProblem, IkSolution, IkStatus, JointLimit, JointLimitKind,
    NumericalOptions, NumericalSolver, Rigidity, SpineMode,
};
use spacetime::{HumanoidMap, LimbId, character_height, forward_kinematics, read_bvh_file};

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
