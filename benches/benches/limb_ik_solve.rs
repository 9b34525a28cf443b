//! Closed-form limb solves vs `k`'s Jacobian IK on the same human arm and
//! the same random reachable position + orientation goals.
//!
//! Run: `cargo bench --manifest-path benches/Cargo.toml --bench limb_ik_solve`. Success rates and errors
//! are printed to stderr during setup.

// criterion_group! generates an undocumented `pub fn`.
#![allow(missing_docs)]

#[path = "limb_ik_support/mod.rs"]
mod support;

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use limb_ik::SolveOptions;
use support::*;

const N_OURS: usize = 10_000;
const N_K: usize = 500;

fn bench(c: &mut Criterion) {
    let limb = arm_limb();
    let goals = goals(&limb, N_OURS, 7);
    let options = SolveOptions::default();
    let limb_goals: Vec<_> = goals.iter().map(limb_goal).collect();

    let ours: Vec<_> = goals
        .iter()
        .map(|g| limb_errors(&limb, g, &options))
        .collect();
    print_stats(
        &format!("limb-ik closed form ({N_OURS} goals)"),
        &stats(&ours),
    );
    let arm = k_arm();
    let solver = k_solver();
    let theirs: Vec<_> = goals[..N_K]
        .iter()
        .map(|g| k_solve(&arm, &solver, g))
        .collect();
    print_stats(
        &format!("k JacobianIkSolver ({N_K} goals)"),
        &stats(&theirs),
    );

    let mut group = c.benchmark_group("arm_ik");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    group.throughput(Throughput::Elements(N_OURS as u64));
    group.bench_function("limb_ik_closed_form_10000", |b| {
        b.iter(|| {
            for (g, lg) in goals.iter().zip(&limb_goals) {
                black_box(limb.solve(black_box(lg), g.swivel, &options).ok());
            }
        });
    });
    group.throughput(Throughput::Elements(N_K as u64));
    group.bench_function("k_jacobian_500", |b| {
        b.iter(|| {
            for g in &goals[..N_K] {
                arm.set_joint_positions_unchecked(&K_START);
                black_box(k::InverseKinematicsSolver::solve(&solver, &arm, &k_target(g)).is_ok());
            }
        });
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
