//! Table 1's terrain walk under criterion: the whole 4-level hierarchical
//! fit (16, 8, 4, 2 frames per knot, the fitter's default IK,
//! single-threaded, with the default joint limits as `spacetime bench`
//! applies them) and the single large optimisation it is measured
//! against, stopped at the hierarchical fit's final max error, in one run
//! so their ratio is of one machine state.
//!
//! ```text
//! cargo bench --manifest-path benches/Cargo.toml --bench table1
//! ```
//!
//! On the built-in example walk (14 steps, as `spacetime bench`) and on
//! the real walk
//! `cmu_max_131_01_start_walk_stop.bvh` from `$SPACETIME_MOCAP_DIR` or
//! `../../shared/data/mocap` (skipped, with a note, when it is not there).
//! `spacetime bench` prints the same scenario as the paper's table.

#![allow(missing_docs, clippy::unwrap_used)]

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use spacetime::ik::limits_for;
use spacetime::{
    BenchOptions, Clip, ExampleWalkOptions, GlobalFitOptions, HumanoidMap, example_walk_with,
    fit_motion, fit_motion_global, read_bvh_file, terrain_walk_problem,
};

const WALK: &str = "cmu_max_131_01_start_walk_stop.bvh";

fn clips() -> Vec<(String, Clip)> {
    // The walk `spacetime bench` runs on without `--clip`.
    let example = example_walk_with(&ExampleWalkOptions::default().steps(14)).unwrap();
    let mut out = vec![("example".to_owned(), example)];
    let dir = std::env::var_os("SPACETIME_MOCAP_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap"),
        PathBuf::from,
    );
    match read_bvh_file(dir.join(WALK)) {
        Ok(b) => out.push(("cmu_max_131_01".to_owned(), b.clip)),
        Err(e) => eprintln!(
            "table1: real walk skipped ({}: {e})",
            dir.join(WALK).display()
        ),
    }
    out
}

fn bench(c: &mut Criterion) {
    let options = BenchOptions::default();
    let fit = &options.fit;
    for (name, clip) in clips() {
        let (sk, m) = (&clip.skeleton, &clip.motion);
        let p = terrain_walk_problem(&clip, &options).unwrap();
        // The default joint limits, as `spacetime bench` applies them.
        let map = HumanoidMap::detect(sk);
        let limits = limits_for(sk, m, &map, options.limits.as_ref()).unwrap();
        let (_, report) = fit_motion(sk, m, &p.constraints, &limits, p.height, fit).unwrap();
        let target = report.final_max_error_percent();
        let finest = fit.coarsest_spacing / f64::from(1u32 << (fit.levels - 1));
        eprintln!(
            "table1 {name}: {} frames, {} constraints, max error after {} levels {target:.4} %",
            m.len(),
            p.constraints.len(),
            report.levels.len()
        );
        let mut group = c.benchmark_group(format!("table1/{name}"));
        group.sample_size(20);
        group.bench_function("hierarchical_4_levels", |b| {
            b.iter(|| fit_motion(sk, m, &p.constraints, &limits, p.height, fit).unwrap());
        });
        group.sample_size(10);
        group.bench_function("single_optimisation_to_same_error", |b| {
            b.iter(|| {
                let stop = GlobalFitOptions {
                    spacing: finest,
                    target_max_error_percent: target,
                    max_iterations: usize::MAX,
                    max_seconds: 120.0,
                };
                let (_, g) = fit_motion_global(sk, m, &p.constraints, p.height, &stop).unwrap();
                assert!(g.reached_target, "{g:?}");
            });
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
