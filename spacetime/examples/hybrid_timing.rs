//! Rough timing of the hybrid IK solver against the numerical (LM) one on
//! a real pose: `cargo run --release -p spacetime --example hybrid_timing -- clip.bvh`.

use std::time::Instant;

use glam::DVec3;
use spacetime::ik::{
    BodyPoint, Constraint, HybridOptions, HybridSolver, IkProblem, IkSolution, NumericalOptions,
    NumericalSolver, Rigidity,
};
use spacetime::{HumanoidMap, LimbId, character_height, forward_kinematics, read_bvh_file};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: hybrid_timing clip.bvh")?;
    let clip = read_bvh_file(&path)?.clip;
    let (sk, m) = (&clip.skeleton, &clip.motion);
    let map = HumanoidMap::detect(sk);
    let h = character_height(sk, Some(m));
    let rig = Rigidity::for_skeleton(sk);
    let f = m.len() / 2;
    let reference = m.pose(f).clone();
    let tr = m.frame_translations(f);
    let w = forward_kinematics(sk, &reference, tr);
    let mut cs = Vec::new();
    for id in LimbId::ALL {
        let Some(l) = map.limb(id) else { continue };
        let j = l.lower();
        let shift = DVec3::new(0.02, 0.03, 0.02) * h;
        cs.push(Constraint::position(
            BodyPoint::joint(j),
            w[j].position_world + shift,
        )?);
        if id.is_leg() {
            cs.push(Constraint::orientation(j, w[j].rotation_world)?);
        }
    }
    let p = IkProblem {
        skeleton: sk,
        reference: &reference,
        translations: tr,
        constraints: &cs,
        limits: &[],
        rigidity: &rig,
        length_scale: h,
    };
    let mut out = IkSolution::new();
    if std::env::args().nth(2).as_deref() == Some("no-iterate") {
        // Only the no-iterate path, for profiling (callgrind).
        let mut s = HybridSolver::new(HybridOptions::default());
        let runs = 20_000;
        s.solve(&p, &map, &mut out)?;
        let t = Instant::now();
        for _ in 0..runs {
            s.solve(&p, &map, &mut out)?;
        }
        println!(
            "hybrid, no-iterate path: {:.2} us/solve, {} iterations",
            t.elapsed().as_secs_f64() * 1e6 / runs as f64,
            out.iterations
        );
        return Ok(());
    }
    let runs = 50;
    for (label, opts) in [
        (
            "hybrid, free spine",
            HybridOptions::default().skip_iterations_when_reached(false),
        ),
        (
            "hybrid, shared spine",
            HybridOptions::default()
                .spine(spacetime::ik::SpineMode::Shared)
                .skip_iterations_when_reached(false),
        ),
        ("hybrid, no-iterate path", HybridOptions::default()),
    ] {
        let mut s = HybridSolver::new(opts);
        s.solve(&p, &map, &mut out)?;
        let t = Instant::now();
        for _ in 0..runs {
            s.solve(&p, &map, &mut out)?;
        }
        println!(
            "{label}: {:.3} ms/solve, {} unknowns, {} iterations, objective {:.5}, max residual {:.2e}",
            t.elapsed().as_secs_f64() * 1e3 / runs as f64,
            s.unknowns(),
            out.iterations,
            out.objective,
            out.max_residual()
        );
    }
    let mut s = NumericalSolver::new(NumericalOptions::default());
    s.solve(&p, &mut out)?;
    let t = Instant::now();
    for _ in 0..runs {
        s.solve(&p, &mut out)?;
    }
    println!(
        "numerical LM: {:.3} ms/solve, {} iterations, objective {:.5}, max residual {:.2e}",
        t.elapsed().as_secs_f64() * 1e3 / runs as f64,
        out.iterations,
        out.objective,
        out.max_residual()
    );
    Ok(())
}
