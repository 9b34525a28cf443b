//! IK solvers on 1,000 frames of a real walk: numerical conjugate
//! gradients (the paper's Sec. 5.1 method), numerical Levenberg–Marquardt
//! and the hybrid solver (closed-form limbs, Sec. 5.2).
//!
//! ```text
//! cargo bench --manifest-path benches/Cargo.toml --bench ik
//! ```
//!
//! The clip is `cmu_max_131_01_start_walk_stop.bvh` (frames 0..1000), found
//! in `$SPACETIME_MOCAP_DIR` or `../../shared/data/mocap` beside the
//! project, else the built-in example walk (30 steps). Both feet (position
//! and orientation) and both hands (position) are constrained to their own
//! positions moved by a few percent of the height:
//!
//! * `moved`: by (2, 3, 2) % of the height, every solver iterating to its
//!   optimum (the hybrid with `skip_iterations_when_reached(false)`);
//! * `limbs_only`: by (1, 2, 1) % (up and forward, so the limbs reach with
//!   the reference torso), the hybrid's default no-iterate path.
//!
//! Before the criterion runs, one pass per solver prints to stderr the
//! median time per frame, the mean iterations, the worst goal error (a
//! fraction of the height) and the median objective, so accuracy can be
//! compared. Iterative solvers run on every 25th frame (CG on every 100th),
//! the no-iterate path on all frames; criterion reports per-frame
//! throughput.

// `criterion_group!` defines an undocumented `pub fn`; unwrapping is fine
// in a bench.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec3;
use spacetime::ik::{
    Backend, BodyPoint, Constraint, HybridOptions, HybridSolver, IkProblem, IkSolution,
    NumericalOptions, NumericalSolver, Rigidity,
};
use spacetime::{
    Clip, ExampleWalkOptions, HumanoidMap, LimbId, Pose, character_height, example_walk_with,
    forward_kinematics, read_bvh_file,
};

const CLIP: &str = "cmu_max_131_01_start_walk_stop.bvh";
const FRAMES: usize = 1000;

fn load_clip() -> (Clip, String) {
    let dir = std::env::var_os("SPACETIME_MOCAP_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap"),
        PathBuf::from,
    );
    let p = dir.join(CLIP);
    if p.is_file() {
        if let Ok(b) = read_bvh_file(&p) {
            return (b.clip, CLIP.to_string());
        }
    }
    let clip = example_walk_with(&ExampleWalkOptions::default().steps(30)).unwrap();
    (clip, "example walk (30 steps)".to_string())
}

/// One frame's problem data.
struct Frame {
    reference: Pose,
    translations: Vec<DVec3>,
    constraints: Vec<Constraint>,
}

struct Setup {
    clip: Clip,
    map: HumanoidMap,
    rigidity: Rigidity,
    height: f64,
    moved: Vec<Frame>,
    limbs_only: Vec<Frame>,
}

fn frames(clip: &Clip, map: &HumanoidMap, h: f64, shift: DVec3) -> Vec<Frame> {
    let (sk, m) = (&clip.skeleton, &clip.motion);
    (0..m.len().min(FRAMES))
        .map(|f| {
            let reference = m.pose(f).clone();
            let translations = m.frame_translations(f).to_vec();
            let w = forward_kinematics(sk, &reference, &translations);
            let mut constraints = Vec::new();
            for id in LimbId::ALL {
                let Some(l) = map.limb(id) else { continue };
                let j = l.lower();
                constraints.push(
                    Constraint::position(BodyPoint::joint(j), w[j].position_world + shift * h)
                        .unwrap(),
                );
                if id.is_leg() {
                    constraints.push(Constraint::orientation(j, w[j].rotation_world).unwrap());
                }
            }
            Frame {
                reference,
                translations,
                constraints,
            }
        })
        .collect()
}

fn setup() -> (Setup, String) {
    let (clip, name) = load_clip();
    let map = HumanoidMap::detect(&clip.skeleton);
    let height = character_height(&clip.skeleton, Some(&clip.motion));
    let rigidity = Rigidity::for_skeleton(&clip.skeleton);
    let moved = frames(&clip, &map, height, DVec3::new(0.02, 0.03, 0.02));
    let limbs_only = frames(&clip, &map, height, DVec3::new(0.01, 0.02, 0.01));
    (
        Setup {
            clip,
            map,
            rigidity,
            height,
            moved,
            limbs_only,
        },
        name,
    )
}

impl Setup {
    fn problem<'a>(&'a self, f: &'a Frame) -> IkProblem<'a> {
        IkProblem {
            skeleton: &self.clip.skeleton,
            reference: &f.reference,
            translations: &f.translations,
            constraints: &f.constraints,
            limits: &[],
            rigidity: &self.rigidity,
            length_scale: self.height,
        }
    }
}

/// A solver under test.
enum Solver {
    Numerical(Box<NumericalSolver>),
    Hybrid(Box<HybridSolver>),
}

impl Solver {
    fn solve(&mut self, s: &Setup, f: &Frame, out: &mut IkSolution) {
        let p = s.problem(f);
        match self {
            Self::Numerical(n) => n.solve(&p, out).unwrap(),
            Self::Hybrid(h) => h.solve(&p, &s.map, out).unwrap(),
        }
    }
}

fn solvers() -> Vec<(&'static str, Solver, &'static str, usize)> {
    let cg = NumericalOptions::default().backend(Backend::ConjugateGradient);
    let lm = NumericalOptions::default().backend(Backend::LevenbergMarquardt);
    vec![
        (
            "numerical_cg",
            Solver::Numerical(Box::new(NumericalSolver::new(cg))),
            "moved",
            100,
        ),
        (
            "numerical_lm",
            Solver::Numerical(Box::new(NumericalSolver::new(lm))),
            "moved",
            25,
        ),
        (
            "hybrid",
            Solver::Hybrid(Box::new(HybridSolver::new(
                HybridOptions::default().skip_iterations_when_reached(false),
            ))),
            "moved",
            25,
        ),
        (
            "hybrid",
            Solver::Hybrid(Box::new(HybridSolver::new(HybridOptions::default()))),
            "limbs_only",
            1,
        ),
    ]
}

fn report(s: &Setup, label: &str, solver: &mut Solver, set: &[&Frame]) {
    let mut out = IkSolution::new();
    let mut times = Vec::with_capacity(set.len());
    let mut objectives = Vec::with_capacity(set.len());
    let (mut iterations, mut worst, mut zero) = (0usize, 0.0f64, 0usize);
    for f in set {
        solver.solve(s, f, &mut out);
        // Time a repeat (warm scratch space).
        let t = Instant::now();
        solver.solve(s, f, &mut out);
        times.push(t.elapsed().as_secs_f64());
        iterations += out.iterations;
        zero += usize::from(out.iterations == 0);
        worst = worst.max(out.max_residual() / s.height);
        objectives.push(out.objective);
    }
    times.sort_by(f64::total_cmp);
    objectives.sort_by(f64::total_cmp);
    eprintln!(
        "ik {label}: {} frames, median {:.2} us/frame, mean {:.1} iterations ({zero} without iterating), worst goal error {worst:.1e} of height, median objective {:.5}",
        set.len(),
        times[times.len() / 2] * 1e6,
        iterations as f64 / set.len() as f64,
        objectives[objectives.len() / 2],
    );
}

fn bench(c: &mut Criterion) {
    let (s, name) = setup();
    eprintln!(
        "ik bench: {name}, {} frames, {} joints",
        s.moved.len(),
        s.clip.skeleton.len()
    );
    let mut group = c.benchmark_group("ik");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (label, mut solver, case, every) in solvers() {
        let all = if case == "moved" {
            &s.moved
        } else {
            &s.limbs_only
        };
        let set: Vec<&Frame> = all.iter().step_by(every).collect();
        let id = format!("{label}/{case}");
        report(&s, &id, &mut solver, &set);
        let mut out = IkSolution::new();
        group.throughput(Throughput::Elements(set.len() as u64));
        group.bench_function(&id, |b| {
            b.iter(|| {
                for f in &set {
                    solver.solve(&s, f, &mut out);
                    black_box(out.objective);
                }
            });
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
