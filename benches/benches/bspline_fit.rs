//! Multilevel fit vs. global least squares (Lee & Shin 1999, Sec. 7).
//!
//! Data: `count` scattered points of dimension 60 over a 10,000-frame domain,
//! a smooth signal plus noise, from a seeded SplitMix64 generator. The
//! multilevel fits end at 2 frames per knot: 4 levels from 16 frames, 8
//! levels from 256 frames. The global fit solves the normal equations
//! `(AᵀA + λI) B = AᵀX` at 2 frames per knot (5,003 control points) with a
//! banded Cholesky factorisation (half-bandwidth 3, since each point touches
//! 4 consecutive control points), right-hand sides in an nalgebra `DMatrix`;
//! `λ = 1e-9 · max diag(AᵀA)` keeps control points with no data solvable.
//! A dense nalgebra Cholesky of the same 5,003² system is also timed once
//! (not by criterion: it takes seconds) for the paper's comparison.

#![allow(missing_docs)] // criterion_group! generates an undocumented public function.

use std::hint::black_box;
use std::time::{Duration, Instant};

use bspline_ml::{
    Domain, FitScratch, KnotSpacing, Knots, Multilevel, MultilevelOptions, cubic_basis,
};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;

const DIM: usize = 60;
const FRAMES: usize = 10_000;
const FINEST: f64 = 2.0;

struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn domain() -> Domain {
    Domain::new(0.0, (FRAMES - 1) as f64).expect("valid domain")
}

fn data(count: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng(0x5EED);
    let len = (FRAMES - 1) as f64;
    let params: Vec<f64> = (0..count).map(|_| rng.next_f64() * len).collect();
    let mut values = Vec::with_capacity(count * DIM);
    for &t in &params {
        for c in 0..DIM {
            let f = (c + 1) as f64;
            let smooth = (t * 0.002 * f).sin() + 0.5 * (t * 0.013 + f).cos();
            values.push(smooth + 0.01 * (rng.next_f64() - 0.5));
        }
    }
    (params, values)
}

fn options(levels: usize) -> MultilevelOptions {
    MultilevelOptions::default()
        .levels(levels)
        .coarsest_spacing(FINEST * (1u64 << (levels - 1)) as f64)
}

/// Global least squares at spacing `FINEST`: banded normal equations.
#[allow(clippy::needless_range_loop)] // Indices mirror the band formulas.
fn global_ls(params: &[f64], values: &[f64]) -> (Knots, DMatrix<f64>) {
    let knots = Knots::new(domain(), KnotSpacing::new(FINEST).expect("spacing")).expect("knots");
    let m = knots.control_count();
    // band[r][k] = (AᵀA)[r][r − k] for k = 0..=3 (lower band, row-major).
    let mut band = vec![[0.0f64; 4]; m];
    let mut rhs = DMatrix::<f64>::zeros(m, DIM);
    for (&t, x) in params.iter().zip(values.chunks_exact(DIM)) {
        let (i, u) = knots.locate(t);
        let w = cubic_basis(u);
        for a in 0..4 {
            for b in 0..=a {
                band[i + a][a - b] += w[a] * w[b];
            }
            for (c, &xc) in x.iter().enumerate() {
                rhs[(i + a, c)] += w[a] * xc;
            }
        }
    }
    let max_diag = band.iter().fold(0.0f64, |m, r| m.max(r[0]));
    let ridge = 1e-9 * max_diag.max(1.0);
    for r in &mut band {
        r[0] += ridge;
    }
    // Banded Cholesky: L stored in the same lower band.
    for r in 0..m {
        for k in (1..4).rev() {
            if k > r {
                continue;
            }
            let j = r - k;
            let mut s = band[r][k];
            for l in 1..4 {
                if k + l < 4 && l <= j {
                    s -= band[r][k + l] * band[j][l];
                }
            }
            band[r][k] = s / band[j][0];
        }
        let mut d = band[r][0];
        for k in 1..4.min(r + 1) {
            d -= band[r][k] * band[r][k];
        }
        band[r][0] = d.sqrt();
    }
    // Forward then backward substitution, every right-hand side column.
    for mut col in rhs.column_iter_mut() {
        for r in 0..m {
            let mut s = col[r];
            for k in 1..4.min(r + 1) {
                s -= band[r][k] * col[r - k];
            }
            col[r] = s / band[r][0];
        }
        for r in (0..m).rev() {
            let mut s = col[r];
            for k in 1..4 {
                if r + k < m {
                    s -= band[r + k][k] * col[r + k];
                }
            }
            col[r] = s / band[r][0];
        }
    }
    (knots, rhs)
}

/// The same normal equations, dense, solved by nalgebra's Cholesky.
fn global_ls_dense(params: &[f64], values: &[f64]) -> Option<DMatrix<f64>> {
    let knots = Knots::new(domain(), KnotSpacing::new(FINEST).expect("spacing")).expect("knots");
    let m = knots.control_count();
    let mut ata = DMatrix::<f64>::zeros(m, m);
    let mut rhs = DMatrix::<f64>::zeros(m, DIM);
    for (&t, x) in params.iter().zip(values.chunks_exact(DIM)) {
        let (i, u) = knots.locate(t);
        let w = cubic_basis(u);
        for a in 0..4 {
            for b in 0..4 {
                ata[(i + a, i + b)] += w[a] * w[b];
            }
            for (c, &xc) in x.iter().enumerate() {
                rhs[(i + a, c)] += w[a] * xc;
            }
        }
    }
    let max_diag = (0..m).fold(0.0f64, |mx, r| mx.max(ata[(r, r)]));
    for r in 0..m {
        ata[(r, r)] += 1e-9 * max_diag.max(1.0);
    }
    Some(ata.cholesky()?.solve(&rhs))
}

fn global_residual(knots: &Knots, control: &DMatrix<f64>, params: &[f64], values: &[f64]) -> f64 {
    let mut max = 0.0f64;
    for (&t, x) in params.iter().zip(values.chunks_exact(DIM)) {
        let (i, u) = knots.locate(t);
        let w = cubic_basis(u);
        for (c, &xc) in x.iter().enumerate() {
            let f: f64 = (0..4).map(|a| w[a] * control[(i + a, c)]).sum();
            max = max.max((xc - f).abs());
        }
    }
    max
}

fn report(params: &[f64], values: &[f64]) {
    let time = |f: &mut dyn FnMut()| {
        let start = Instant::now();
        f();
        start.elapsed()
    };
    for levels in [4, 8] {
        let fit = Multilevel::fit(domain(), DIM, params, values, &options(levels)).expect("fit");
        eprintln!(
            "multilevel {levels} levels (coarsest {} frames): max residual (max abs component) {:.3e}; history {:?}",
            options(levels).get_coarsest_spacing(),
            fit.max_residual(),
            fit.residual_history()
                .iter()
                .map(|r| format!("{r:.2e}"))
                .collect::<Vec<_>>()
        );
    }
    let (knots, control) = global_ls(params, values);
    eprintln!(
        "global LS (banded Cholesky): max residual {:.3e}",
        global_residual(&knots, &control, params, values)
    );
    let mut dense = None;
    let t = time(&mut || dense = global_ls_dense(params, values));
    match dense {
        Some(d) => {
            let m = knots.control_count();
            let diff = (&d - &control).abs().max();
            eprintln!(
                "global LS (dense nalgebra Cholesky, {m}x{m}): one run {:.2} s, max residual {:.3e}, max |dense − banded| {:.1e}",
                t.as_secs_f64(),
                global_residual(&knots, &d, params, values),
                diff
            );
        }
        None => eprintln!("dense Cholesky failed"),
    }
}

fn bench(c: &mut Criterion) {
    let (params, values) = data(5_000);
    if std::env::var_os("BSPLINE_BENCH_SKIP_REPORT").is_none() {
        report(&params, &values);
    }
    let mut group = c.benchmark_group("fit_5000x60");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    let mut scratch = FitScratch::new();
    for levels in [4, 8] {
        let opts = options(levels);
        group.bench_function(BenchmarkId::new("multilevel", levels), |b| {
            b.iter(|| {
                Multilevel::fit_with(domain(), DIM, &params, &values, &opts, &mut scratch)
                    .expect("fit")
            })
        });
    }
    group.bench_function("global_ls_banded", |b| {
        b.iter(|| global_ls(black_box(&params), black_box(&values)))
    });
    let fit = Multilevel::fit(domain(), DIM, &params, &values, &options(8)).expect("fit");
    let merged = fit.to_spline();
    let mut out = vec![0.0; FRAMES * DIM];
    group.bench_function("eval_frames_8_levels_summed", |b| {
        b.iter(|| fit.eval_frames_into(0..FRAMES, &mut out))
    });
    group.bench_function("eval_frames_merged", |b| {
        b.iter(|| merged.eval_frames_into(0..FRAMES, &mut out))
    });
    group.bench_function("merge_8_levels", |b| b.iter(|| fit.to_spline()));
    group.finish();

    let mut group = c.benchmark_group("multilevel8_scaling");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    for count in [1_250, 2_500, 5_000, 10_000] {
        let (params, values) = data(count);
        group.bench_function(BenchmarkId::from_parameter(count), |b| {
            b.iter(|| {
                Multilevel::fit_with(domain(), DIM, &params, &values, &options(8), &mut scratch)
                    .expect("fit")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
