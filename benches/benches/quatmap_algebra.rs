//! Time per call of exp, log, ⊕ and ⊖ (a 60-joint pose for the pose ops).
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{DQuat, DVec3};
use quatmap::{Displacement, Pose, exp, log};

/// A deterministic pseudo-random sequence (splitmix64), in [-1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    fn vec(&mut self, r: f64) -> DVec3 {
        DVec3::new(self.next(), self.next(), self.next()) * r
    }
}

fn bench(c: &mut Criterion) {
    let mut rng = Rng(7);
    let vs: Vec<DVec3> = (0..1024).map(|_| rng.vec(1.5)).collect();
    let qs: Vec<DQuat> = vs.iter().map(|v| exp(*v)).collect();
    c.bench_function("exp (1024 calls)", |b| {
        b.iter(|| {
            for v in &vs {
                black_box(exp(black_box(*v)));
            }
        })
    });
    c.bench_function("log (1024 calls)", |b| {
        b.iter(|| {
            for q in &qs {
                black_box(log(black_box(*q)));
            }
        })
    });

    let joints = 60;
    let m0 = Pose::new(
        rng.vec(1.0),
        (0..joints).map(|_| exp(rng.vec(1.5))).collect(),
    );
    let d = Displacement::new((0..=joints).map(|_| rng.vec(0.5)).collect());
    let m1 = m0.oplus(&d);
    let mut out = m0.clone();
    c.bench_function("oplus_assign, 60 joints", |b| {
        b.iter(|| {
            out.clone_from(&m0);
            out.oplus_assign(black_box(&d));
            black_box(&out);
        })
    });
    let mut dd = Displacement::zero(joints);
    c.bench_function("ominus_into, 60 joints", |b| {
        b.iter(|| {
            black_box(&m1).ominus_into(black_box(&m0), &mut dd);
            black_box(&dd);
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
