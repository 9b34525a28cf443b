//! Side by side: `limb-ik`'s closed form and `k`'s Jacobian IK on a human
//! arm (upper 0.30, fore 0.25) and the same random reachable position +
//! orientation goals: time per solve, success rate, final errors.
//!
//! `cargo run --manifest-path benches/Cargo.toml --release --example compare_k`

#[path = "../benches/limb_ik_support/mod.rs"]
mod support;

use std::time::Instant;

use limb_ik::SolveOptions;
use support::*;

fn main() {
    let limb = arm_limb();
    let goals = goals(&limb, 10_000, 7);
    let options = SolveOptions::default();

    let ours: Vec<_> = goals
        .iter()
        .map(|g| limb_errors(&limb, g, &options))
        .collect();
    print_stats("limb-ik closed form, 10000 goals", &stats(&ours));
    let limb_goals: Vec<_> = goals.iter().map(limb_goal).collect();
    // Best of 20 passes over the 10 000 goals, solve only.
    let t_ours = (0..20)
        .map(|_| {
            let start = Instant::now();
            for (g, lg) in goals.iter().zip(&limb_goals) {
                std::hint::black_box(
                    limb.solve(std::hint::black_box(lg), g.swivel, &options)
                        .ok(),
                );
            }
            start.elapsed().as_secs_f64() / goals.len() as f64
        })
        .fold(f64::INFINITY, f64::min);

    let arm = k_arm();
    for (name, solver) in [
        (
            "k default (1e-3, 5e-3 rad, 0.5, 10 it)",
            k::JacobianIkSolver::default(),
        ),
        (
            "k tight (1e-6, 1e-6 rad, 0.5, 100 it)",
            k::JacobianIkSolver::new(1e-6, 1e-6, 0.5, 100),
        ),
        (
            "k tight, full step (1e-6, 1e-6 rad, 1.0, 100 it; benched)",
            k_solver(),
        ),
    ] {
        let n = 1000;
        let theirs: Vec<_> = goals[..n]
            .iter()
            .map(|g| k_solve(&arm, &solver, g))
            .collect();
        print_stats(&format!("{name}, {n} goals"), &stats(&theirs));
        // Best of 3 passes, solve only.
        let t = (0..3)
            .map(|_| {
                let start = Instant::now();
                for g in &goals[..n] {
                    arm.set_joint_positions_unchecked(&K_START);
                    let target = k_target(g);
                    std::hint::black_box(
                        k::InverseKinematicsSolver::solve(&solver, &arm, &target).is_ok(),
                    );
                }
                start.elapsed().as_secs_f64() / n as f64
            })
            .fold(f64::INFINITY, f64::min);
        eprintln!(
            "  time per solve: limb-ik {:.3} µs, k {:.1} µs, ratio {:.0}x",
            t_ours * 1e6,
            t * 1e6,
            t / t_ours
        );
    }
}
