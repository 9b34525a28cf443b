//! The editor's refit (Sec. 4.4, Figure 2): one pin dragged at the middle
//! frame of a 500-frame real walk with both feet held, each move a
//! `Session::update_pin` (the incremental fit of every level, the pin
//! residuals). This is the "fit itself" of the editor's latency; the
//! whole round trip over HTTP is `spacetime bench --editor`.
//!
//! ```text
//! cargo bench --manifest-path benches/Cargo.toml --bench editor
//! ```
//!
//! The clip is `cmu_max_131_01_start_walk_stop.bvh` (frames 0..500) from
//! `$SPACETIME_MOCAP_DIR` or `../../shared/data/mocap`, else the built-in
//! example walk. Before the criterion run one pass of 60 moves prints the
//! median time per level and the IK iterations.

#![allow(missing_docs, clippy::unwrap_used)]

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use spacetime::editor::{EditorClip, EditorOptions, PinSpec, Session};
use spacetime::{Clip, ExampleWalkOptions, HumanoidMap, LimbId, example_walk_with, read_bvh_file};

const CLIP: &str = "cmu_max_131_01_start_walk_stop.bvh";
const FRAMES: usize = 500;

fn load_clip() -> (Clip, String) {
    let dir = std::env::var_os("SPACETIME_MOCAP_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap"),
        PathBuf::from,
    );
    let clip = read_bvh_file(dir.join(CLIP)).map_or_else(
        |_| {
            (
                example_walk_with(&ExampleWalkOptions::default().steps(18)).unwrap(),
                "example walk".to_owned(),
            )
        },
        |b| (b.clip, CLIP.to_owned()),
    );
    let (c, name) = clip;
    let motion = c.motion.slice(0..FRAMES.min(c.motion.len())).unwrap();
    (
        Clip {
            skeleton: c.skeleton,
            motion,
        },
        name,
    )
}

struct Drag {
    session: Session,
    pin: u64,
    spec: PinSpec,
    p0: DVec3,
    step: f64,
    k: usize,
}

impl Drag {
    fn new() -> (Drag, String) {
        let (clip, name) = load_clip();
        let hand = HumanoidMap::detect(&clip.skeleton)
            .limb(LimbId::LeftArm)
            .unwrap()
            .lower();
        let c = Arc::new(EditorClip::new(&name, clip).unwrap());
        let frame = c.frames() / 2;
        let p0 = c.original(frame, hand).position_world;
        let step = 0.002 * c.height();
        let mut session = Session::new(Arc::clone(&c), EditorOptions::default()).unwrap();
        let spec = PinSpec {
            joint: hand,
            first: frame,
            last: frame,
            position: Some(p0),
            orientation: None,
        };
        let pin = session.add_pin(spec.clone()).unwrap();
        (
            Drag {
                session,
                pin,
                spec,
                p0,
                step,
                k: 0,
            },
            format!("{name}, {} frames", c.frames()),
        )
    }

    /// One move of the drag: a small circle of 5% of the height.
    fn step(&mut self) {
        self.k += 1;
        let a = self.k as f64 * 0.1;
        let r = 25.0 * self.step;
        self.spec.position = Some(self.p0 + DVec3::new(r * a.cos(), r * a.sin(), 0.0));
        self.session
            .update_pin_with(self.pin, self.spec.clone(), true)
            .unwrap();
    }
}

fn bench(c: &mut Criterion) {
    let (mut drag, label) = Drag::new();
    let mut total = Vec::new();
    let mut levels: Vec<Vec<f64>> = Vec::new();
    let mut iterations: Vec<Vec<usize>> = Vec::new();
    let mut pre = Vec::new();
    for _ in 0..60 {
        let t = Instant::now();
        drag.step();
        total.push(t.elapsed().as_secs_f64() * 1e3);
        let report = &drag.session.last_fit().unwrap().report;
        pre.push(report.preprocessing_seconds * 1e3);
        for (i, l) in report.levels.iter().enumerate() {
            if levels.len() <= i {
                levels.push(Vec::new());
                iterations.push(Vec::new());
            }
            levels[i].push(l.seconds * 1e3);
            iterations[i].push(l.ik_iterations);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    eprintln!(
        "editor drag on {label}: median {:.2} ms per move",
        median(&mut total)
    );
    eprintln!(
        "  preprocessing (initial guess, errors): median {:.2} ms",
        median(&mut pre)
    );
    for (i, (l, it)) in levels.iter_mut().zip(&iterations).enumerate() {
        let mean_it = it.iter().sum::<usize>() as f64 / it.len() as f64;
        eprintln!(
            "  level {}: median {:.2} ms, {mean_it:.0} IK iterations",
            i + 1,
            median(l)
        );
    }
    eprintln!(
        "  max pin residual {:.5} % of height",
        drag.session.last_fit().unwrap().residuals[0].position_percent
    );
    c.bench_function("editor/drag_move_500_frames", |b| b.iter(|| drag.step()));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
