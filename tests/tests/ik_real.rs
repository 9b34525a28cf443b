//! IK on real skeletons and poses: perturb a captured pose, take the
//! perturbed pose's own hand and foot positions and orientations as goals
//! (reachable by construction) and solve from the unperturbed pose.
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use quatmap::Pose;
use spacetime::ik::{
    Backend, IkProblem, IkSolution, IkStatus, NumericalOptions, NumericalSolver, Rigidity,
};
use spacetime::{HumanoidMap, LimbId, character_height, forward_kinematics, read_bvh_file};

#[test]
fn numerical_solvers_reach_perturbed_goals_on_real_clips() {
    let clips = tests::mocap_clips();
    if clips.is_empty() {
        return;
    }
    let mut rng = tests::Rng(42);
    let mut checked = 0;
    for path in clips.iter().filter(|p| {
        let n = p.file_name().unwrap().to_string_lossy().to_string();
        n.contains("walk") || n.contains("pick_up") || n.contains("boxing")
    }) {
        let clip = read_bvh_file(path).unwrap().clip;
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let map = HumanoidMap::detect(sk);
        let h = character_height(sk, Some(m));
        let rig = Rigidity::for_skeleton(sk);
        let ends: Vec<usize> = LimbId::ALL
            .iter()
            .filter_map(|&id| map.limb(id))
            .map(|l| l.lower())
            .collect();
        assert_eq!(
            ends.len(),
            4,
            "{}: limbs {:?}",
            path.display(),
            map.missing()
        );
        for trial in 0..3 {
            let f = (m.len() / 2 + 17 * trial).min(m.len() - 1);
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
            for backend in [Backend::LevenbergMarquardt, Backend::ConjugateGradient] {
                let mut solver = NumericalSolver::new(NumericalOptions::default().backend(backend));
                let mut out = IkSolution::new();
                solver.solve(&p, &mut out).unwrap();
                // Independent check: FK of the returned pose against the goals.
                let wo = forward_kinematics(sk, &out.pose, tr);
                let worst = ends
                    .iter()
                    .map(|&j| (wo[j].position_world - w[j].position_world).length())
                    .fold(0.0, f64::max);
                assert!(
                    worst < 1e-4 * h,
                    "{} frame {f} {backend:?}: worst end-effector error {worst} ({}% of height {h}), {:?} after {} iterations",
                    path.display(),
                    100.0 * worst / h,
                    out.status,
                    out.iterations
                );
                // CG on the stiff penalty converges slowly (the reason LM is
                // the default); only LM must also report convergence.
                if backend == Backend::LevenbergMarquardt {
                    assert_ne!(
                        out.status,
                        IkStatus::NotConverged,
                        "{} {backend:?}: {} iterations, worst {worst}",
                        path.display(),
                        out.iterations
                    );
                }
                assert!(out.pose.is_finite());
                let _: &Pose = &out.pose;
            }
            checked += 1;
        }
    }
    assert!(checked >= 6, "only {checked} poses checked");
}
