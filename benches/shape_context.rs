//! Generalized shape contexts: descriptors, eq. (11) cost matrices, representative-shape-context
//! shortlists, edge-point sampling.
//!
//! Peer figures: there is no direct peer figure for this code. Mori & Malik (2006) report
//! seconds per frame for shape-context matching against their exemplar set in Matlab; here a
//! frame's descriptors, a 100×100 cost matrix and a 5 000-exemplar shortlist are the numbers to
//! compare against that.

#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ecpf_vision::{
    DEFAULT_REPRESENTATIVE_COUNT, EdgePoint, PackedShapeContexts, SampleScratch,
    ShapeContextParams, ShapeContextScratch, ShapeContexts, cost_matrix_into,
    sample_edge_points_with, shortlist,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random blob-like closed curve of `n` points (radius ≈ 60 px), with unit tangents.
fn random_shape(rng: &mut ChaCha8Rng, n: usize) -> Vec<EdgePoint> {
    let h: Vec<(f32, f32, f32)> = (2..=6)
        .map(|k| {
            (
                k as f32,
                rng.random_range(0.0..0.3 / (k - 1) as f32),
                rng.random_range(0.0..std::f32::consts::TAU),
            )
        })
        .collect();
    let (cx, cy) = (
        rng.random_range(100.0..500.0),
        rng.random_range(100.0..400.0),
    );
    let pos = |t: f32| {
        let r = 60.0
            * (1.0
                + h.iter()
                    .map(|&(k, a, p)| a * (k * t + p).cos())
                    .sum::<f32>());
        (cx + r * t.cos(), cy + r * t.sin())
    };
    (0..n)
        .map(|i| {
            let t = i as f32 / n as f32 * std::f32::consts::TAU;
            let (x, y) = pos(t);
            let (x1, y1) = pos(t + 1e-3);
            let (tx, ty) = (x1 - x, y1 - y);
            let l = tx.hypot(ty);
            EdgePoint {
                x_px: x + rng.random_range(-0.5..0.5),
                y_px: y + rng.random_range(-0.5..0.5),
                tangent_x: tx / l,
                tangent_y: ty / l,
            }
        })
        .collect()
}

fn contexts(points: &[EdgePoint]) -> ShapeContexts {
    let mut scratch = ShapeContextScratch::default();
    let mut out = ShapeContexts::default();
    ShapeContexts::compute_into(
        points,
        &ShapeContextParams::default(),
        &mut scratch,
        &mut out,
    )
    .unwrap();
    out
}

fn bench_compute(c: &mut Criterion) {
    let mut g = c.benchmark_group("shape_context/compute_into");
    let params = ShapeContextParams::default();
    for n in [50usize, 100, 200] {
        let pts = random_shape(&mut ChaCha8Rng::seed_from_u64(n as u64), n);
        let mut scratch = ShapeContextScratch::default();
        let mut out = ShapeContexts::default();
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &pts, |b, pts| {
            b.iter(|| {
                ShapeContexts::compute_into(black_box(pts), &params, &mut scratch, &mut out)
                    .unwrap();
                black_box(out.data().len())
            })
        });
    }
    g.finish();
}

fn bench_cost_matrix(c: &mut Criterion) {
    let mut g = c.benchmark_group("shape_context/cost_matrix_into");
    for n in [50usize, 100, 200] {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + n as u64);
        let a = contexts(&random_shape(&mut rng, n));
        let b = contexts(&random_shape(&mut rng, n));
        let mut out = Vec::new();
        g.throughput(Throughput::Elements((n * n) as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &(a, b), |bch, (a, b)| {
            bch.iter(|| {
                cost_matrix_into(black_box(a), black_box(b), &mut out).unwrap();
                black_box(out[0])
            })
        });
    }
    g.finish();
}

fn bench_shortlist(c: &mut Criterion) {
    let mut g = c.benchmark_group("shape_context/shortlist");
    g.sample_size(10);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let query = contexts(&random_shape(&mut rng, 100));
    let reps: Vec<usize> = (0..DEFAULT_REPRESENTATIVE_COUNT).collect();
    let all: Vec<PackedShapeContexts> = (0..5000)
        .map(|_| PackedShapeContexts::pack(&contexts(&random_shape(&mut rng, 100))))
        .collect();
    for count in [100usize, 1000, 5000] {
        let cands = &all[..count];
        let mut out = Vec::new();
        g.throughput(Throughput::Elements(count as u64));
        g.bench_with_input(BenchmarkId::from_parameter(count), &cands, |b, cands| {
            b.iter(|| {
                shortlist(black_box(&query), &reps, cands, 20, &mut out).unwrap();
                black_box(out[0])
            })
        });
    }
    g.finish();
}

fn bench_sampling(c: &mut Criterion) {
    let mut g = c.benchmark_group("shape_context/sample_edge_points");
    for len in [2_000usize, 20_000] {
        let pts = random_shape(&mut ChaCha8Rng::seed_from_u64(len as u64), len);
        let mut scratch = SampleScratch::default();
        let mut out = Vec::new();
        g.throughput(Throughput::Elements(len as u64));
        g.bench_with_input(BenchmarkId::new("n100_of", len), &pts, |b, pts| {
            b.iter(|| {
                sample_edge_points_with(black_box(pts), 100, &mut scratch, &mut out);
                black_box(out.len())
            })
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_compute,
    bench_cost_matrix,
    bench_shortlist,
    bench_sampling
);
criterion_main!(benches);
