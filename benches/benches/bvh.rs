//! BVH parse and write throughput on the largest shared clip, ours against
//! the `bvh_anim` crate.
//!
//! ```text
//! cargo bench --manifest-path benches/Cargo.toml --bench bvh
//! ```
//!
//! The clip is `cmu_mb_01_03_climb_ladder_hang.bvh`, found in
//! `$SPACETIME_MOCAP_DIR` or `../../shared/data/mocap` beside the project;
//! the bench prints a message and does nothing when it is missing.

// `criterion_group!` defines an undocumented `pub fn`.
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use spacetime::{read_bvh, write_bvh};

const CLIP: &str = "cmu_mb_01_03_climb_ladder_hang.bvh";

fn clip_path() -> Option<PathBuf> {
    let dir = std::env::var_os("SPACETIME_MOCAP_DIR").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap"),
        PathBuf::from,
    );
    let p = dir.join(CLIP);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!(
            "SKIPPED: {} not found; set SPACETIME_MOCAP_DIR to the folder of shared clips",
            p.display()
        );
        None
    }
}

fn bench_bvh(c: &mut Criterion) {
    let Some(path) = clip_path() else {
        return;
    };
    let Ok(bytes) = std::fs::read(&path) else {
        eprintln!("SKIPPED: cannot read {}", path.display());
        return;
    };
    let mut parse = c.benchmark_group("bvh_parse");
    parse.sample_size(10);
    parse.throughput(Throughput::Bytes(bytes.len() as u64));
    parse.bench_function("spacetime", |b| {
        b.iter(|| read_bvh(black_box(&bytes[..]), CLIP).map(|r| r.clip.motion.len()))
    });
    parse.bench_function("bvh_anim", |b| {
        b.iter(|| bvh_anim::from_bytes(black_box(&bytes[..])).map(|b| b.num_frames()))
    });
    parse.finish();

    let Ok(read) = read_bvh(&bytes[..], CLIP) else {
        eprintln!("SKIPPED: {CLIP} does not parse");
        return;
    };
    let mut out = Vec::with_capacity(bytes.len() * 2);
    if write_bvh(&mut out, &read.clip).is_err() {
        return;
    }
    let mut write = c.benchmark_group("bvh_write");
    write.sample_size(10);
    write.throughput(Throughput::Bytes(out.len() as u64));
    write.bench_function("spacetime", |b| {
        b.iter(|| {
            out.clear();
            write_bvh(&mut out, black_box(&read.clip)).map(|()| out.len())
        })
    });
    if let Ok(peer) = bvh_anim::from_bytes(&bytes[..]) {
        write.bench_function("bvh_anim", |b| {
            b.iter(|| {
                out.clear();
                black_box(&peer).write_to(&mut out).map(|()| out.len())
            })
        });
    }
    write.finish();
}

criterion_group!(benches, bench_bvh);
criterion_main!(benches);
