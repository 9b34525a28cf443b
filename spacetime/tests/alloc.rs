//! The fitter's hot path allocates nothing per frame: the allocations a
//! level adds do not grow with the number of constrained frames, for each
//! IK backend (also when consecutive frames' problems differ in size, as
//! single and double support do on a walk), with and without the default
//! humanoid joint limits.
//!
//! The heap is counted by dhat's testing mode (one test in this binary, so
//! nothing else allocates meanwhile).
#![allow(clippy::unwrap_used)] // tests may unwrap: a failure is the report

use spacetime::ik::{HumanoidLimitOptions, HybridOptions, humanoid_limits};
use spacetime::{
    BenchOptions, ExampleWalkOptions, FitOptions, HumanoidMap, IkBackend, example_walk_with,
    fit_motion, terrain_walk_problem,
};

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

/// The heap blocks allocated while `f` runs.
fn allocations_of<T>(f: impl FnOnce() -> T) -> u64 {
    let before = dhat::HeapStats::get().total_blocks;
    std::hint::black_box(f());
    dhat::HeapStats::get().total_blocks - before
}

#[test]
fn levels_allocate_the_same_for_short_and_long_clips() {
    let _profiler = dhat::Profiler::builder().testing().build();
    let backends = [
        (
            "the default (hybrid, numerical fallback)",
            FitOptions::default_ik(),
        ),
        ("numerical", IkBackend::default()),
        (
            "hybrid iterating",
            IkBackend::Hybrid(HybridOptions::default()),
        ),
    ];
    for ((name, ik), limited) in backends.into_iter().flat_map(|b| [(b, false), (b, true)]) {
        let name = format!("{name}{}", if limited { ", limits" } else { "" });
        // Per clip length: the allocations of 4 more levels, per level.
        let mut per_level = Vec::new();
        for steps in [7, 28] {
            let clip = example_walk_with(&ExampleWalkOptions::default().steps(steps)).unwrap();
            let p = terrain_walk_problem(&clip, &BenchOptions::default()).unwrap();
            let (sk, m) = (&clip.skeleton, &clip.motion);
            let limits = if limited {
                let map = HumanoidMap::detect(sk);
                humanoid_limits(sk, m, &map, &HumanoidLimitOptions::default()).unwrap()
            } else {
                Vec::new()
            };
            let fit = |levels: usize| {
                let o = FitOptions::default().parallel(false).ik(ik).levels(levels);
                allocations_of(|| fit_motion(sk, m, &p.constraints, &limits, p.height, &o).unwrap())
            };
            let (two, six) = (fit(2), fit(6));
            assert!(six > two, "{name}: more levels allocate more buffers");
            per_level.push(((six - two) as f64 / 4.0, p.constraints.frame_count()));
        }
        let ((short, short_frames), (long, long_frames)) = (per_level[0], per_level[1]);
        eprintln!(
            "{name}: {short:.1} allocations per level for {short_frames} constrained frames, {long:.1} for {long_frames}"
        );
        assert!(long_frames >= 3 * short_frames);
        // A per-frame allocation would add one per constrained frame (about
        // 700 more here) to each level; a few new sizes are allowed.
        assert!(
            long <= short + 8.0,
            "{name}: a level allocates {short:.1} times for {short_frames} constrained frames, {long:.1} for {long_frames}"
        );
    }
}
