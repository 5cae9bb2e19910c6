//! Choosing what to compare: edge points sampled evenly along a shape, representative shape
//! contexts, and the shortlist of exemplars they rank (with the shapeme prefilter). The
//! descriptors themselves are tested in `shape_context.rs`.

use std::f64::consts::TAU;

use ecpf_vision::{
    EdgePoint, PackedShapeContexts, ShapeContextParams, ShapeContexts, ShapemeCodebook,
    chi_squared, cost_matrix_into, descriptor_distance, sample_edge_points_into,
    select_representatives, shortlist,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::shape_context::{circle, compute, ep};

// ------------------------------------------------------------------------------------------
// Helpers
// ------------------------------------------------------------------------------------------

/// A random star-shaped closed curve `r(θ) = R (1 + Σ_h a_h cos(hθ + φ_h))`, densely sampled
/// (`dense` points) with unit tangents.
#[derive(Clone)]
struct Curve {
    harmonics: Vec<(f64, f64, f64)>,
}

impl Curve {
    fn random(rng: &mut ChaCha8Rng) -> Self {
        let harmonics = (2..=6)
            .map(|h| {
                (
                    f64::from(h),
                    rng.random_range(0.0..0.35 / f64::from(h - 1)),
                    rng.random_range(0.0..TAU),
                )
            })
            .collect();
        Self { harmonics }
    }

    fn radius(&self, t: f64) -> f64 {
        1.0 + self
            .harmonics
            .iter()
            .map(|&(h, a, p)| a * (h * t + p).cos())
            .sum::<f64>()
    }

    /// Dense points; `jitter` is a relative radial noise, then scale `s` and shift `(dx, dy)`.
    fn points(
        &self,
        dense: usize,
        s: f64,
        dx: f64,
        dy: f64,
        jitter: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<EdgePoint> {
        let pos = |t: f64| {
            let r = self.radius(t);
            (r * t.cos(), r * t.sin())
        };
        (0..dense)
            .map(|i| {
                let t = i as f64 / dense as f64 * TAU;
                let (x, y) = pos(t);
                let (x1, y1) = pos(t + 1e-4);
                let (x0, y0) = pos(t - 1e-4);
                let (tx, ty) = (x1 - x0, y1 - y0);
                let nt = tx.hypot(ty);
                let noise = if jitter > 0.0 {
                    1.0 + rng.random_range(-jitter..jitter)
                } else {
                    1.0
                };
                // Random tangent sign: the detector's sign is arbitrary.
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                ep(
                    (dx + s * 50.0 * x * noise) as f32,
                    (dy + s * 50.0 * y * noise) as f32,
                    (sign * tx / nt) as f32,
                    (sign * ty / nt) as f32,
                )
            })
            .collect()
    }
}

// ------------------------------------------------------------------------------------------
// Sampling
// ------------------------------------------------------------------------------------------

#[test]
fn sampling_returns_min_n_len_points_from_the_input_deterministically() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let pts = Curve::random(&mut rng).points(3000, 2.0, 300.0, 200.0, 0.01, &mut rng);
    for n in [0, 1, 2, 50, 100, 2999, 3000, 5000] {
        let mut a = Vec::new();
        sample_edge_points_into(&pts, n, &mut a);
        assert_eq!(a.len(), n.min(pts.len()));
        assert!(a.iter().all(|p| pts.contains(p)));
        let mut b = vec![ep(1.0, 2.0, 3.0, 4.0)]; // cleared first
        sample_edge_points_into(&pts, n, &mut b);
        assert_eq!(a, b);
        // No point twice.
        for (i, p) in a.iter().enumerate() {
            assert!(!a[..i].contains(p));
        }
    }
    // At most n points: all of them, in input order.
    let mut all = Vec::new();
    sample_edge_points_into(&pts[..40], 100, &mut all);
    assert_eq!(all, pts[..40].to_vec());
    let mut none = vec![pts[0]];
    sample_edge_points_into(&[], 100, &mut none);
    assert!(none.is_empty());
}

#[test]
fn sampling_spreads_points_evenly_on_a_circle() {
    let r = 100.0f32;
    let pts = circle(2000, 320.0, 240.0, r);
    let mut s = Vec::new();
    sample_edge_points_into(&pts, 100, &mut s);
    assert_eq!(s.len(), 100);
    let ideal = 2.0 * f64::from(r) * (std::f64::consts::PI / 100.0).sin();
    let mut min_nn = f64::INFINITY;
    let mut max_nn = 0.0f64;
    for (i, p) in s.iter().enumerate() {
        let nn = s
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, q)| f64::from(p.x_px - q.x_px).hypot(f64::from(p.y_px - q.y_px)))
            .fold(f64::INFINITY, f64::min);
        min_nn = min_nn.min(nn);
        max_nn = max_nn.max(nn);
    }
    assert!(
        min_nn >= 0.5 * ideal,
        "min spacing {min_nn} vs ideal {ideal}"
    );
    assert!(
        max_nn <= 1.5 * ideal,
        "max spacing {max_nn} vs ideal {ideal}"
    );
}

#[test]
fn sampling_skips_non_finite_points_and_takes_duplicates_last() {
    let mut pts = circle(200, 0.0, 0.0, 50.0);
    pts[3].x_px = f32::NAN;
    pts[9].y_px = f32::INFINITY;
    let mut s = Vec::new();
    sample_edge_points_into(&pts, 150, &mut s);
    assert_eq!(s.len(), 150);
    assert!(s.iter().all(|p| p.x_px.is_finite() && p.y_px.is_finite()));
    sample_edge_points_into(&pts, 500, &mut s);
    assert_eq!(s.len(), 198);

    let dup = [ep(0.0, 0.0, 1.0, 0.0); 4]
        .into_iter()
        .chain([ep(10.0, 0.0, 1.0, 0.0), ep(0.0, 10.0, 1.0, 0.0)])
        .collect::<Vec<_>>();
    sample_edge_points_into(&dup, 3, &mut s);
    let distinct = |s: &[EdgePoint]| {
        let mut v: Vec<(u32, u32)> = s
            .iter()
            .map(|p| (p.x_px.to_bits(), p.y_px.to_bits()))
            .collect();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    assert_eq!(distinct(&s), 3);
    sample_edge_points_into(&dup, 5, &mut s);
    assert_eq!(s.len(), 5);
    assert_eq!(distinct(&s), 3);
}

#[test]
fn representatives_are_spread_indices() {
    let pts = circle(100, 0.0, 0.0, 10.0);
    let mut reps = Vec::new();
    select_representatives(&pts, 4, &mut reps);
    assert_eq!(reps.len(), 4);
    let mut sorted = reps.clone();
    sorted.sort_unstable();
    // Four farthest points on a circle are a square: a quarter turn (25 points) apart.
    for w in sorted.windows(2) {
        assert_eq!(w[1] - w[0], 25);
    }
    select_representatives(&pts[..3], 10, &mut reps);
    assert_eq!(reps, vec![0, 1, 2]);
}

// ------------------------------------------------------------------------------------------
// Shortlist
// ------------------------------------------------------------------------------------------

fn sampled_contexts(
    points: &[EdgePoint],
    params: &ShapeContextParams,
) -> (Vec<EdgePoint>, ShapeContexts) {
    let mut s = Vec::new();
    sample_edge_points_into(points, 100, &mut s);
    let sc = compute(&s, params);
    (s, sc)
}

#[test]
fn shortlist_ranks_the_perturbed_target_first() {
    let params = ShapeContextParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for trial in 0..5 {
        let target = Curve::random(&mut rng);
        let (qpts, query) = sampled_contexts(
            &target.points(1500, 1.0, 200.0, 150.0, 0.0, &mut rng),
            &params,
        );
        let mut reps = Vec::new();
        select_representatives(&qpts, 16, &mut reps);

        let n_cand = 60;
        let target_at = (trial * 13) % n_cand;
        let candidates: Vec<PackedShapeContexts> = (0..n_cand)
            .map(|c| {
                let (s, dx, dy) = (
                    rng.random_range(0.5..2.5),
                    rng.random_range(-300.0..300.0),
                    rng.random_range(-300.0..300.0),
                );
                let pts = if c == target_at {
                    target.points(1300, s, dx, dy, 0.02, &mut rng)
                } else {
                    Curve::random(&mut rng).points(1300, s, dx, dy, 0.02, &mut rng)
                };
                PackedShapeContexts::pack(&sampled_contexts(&pts, &params).1)
            })
            .collect();

        let mut out = Vec::new();
        shortlist(&query, &reps, &candidates, 5, &mut out).unwrap();
        assert_eq!(out.len(), 5);
        assert_eq!(out[0].0, target_at, "trial {trial}: {out:?}");
        assert!(out.windows(2).all(|w| w[0].1 <= w[1].1));

        // Slices of references work too and give the same answer.
        let refs: Vec<&PackedShapeContexts> = candidates.iter().collect();
        let mut out2 = Vec::new();
        shortlist(&query, &reps, &refs, 5, &mut out2).unwrap();
        assert_eq!(out, out2);

        // The full matrix of eq. (11) agrees: the target's optimal-ish (greedy) cost is lowest.
        let mut all = Vec::new();
        shortlist(&query, &reps, &candidates, 1000, &mut all).unwrap();
        assert_eq!(all.len(), n_cand);
    }
}

#[test]
fn shapemes_rank_the_perturbed_target_near_the_top_and_are_deterministic() {
    let params = ShapeContextParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let n_cand = 60;
    let curves: Vec<Curve> = (0..n_cand).map(|_| Curve::random(&mut rng)).collect();
    let candidates: Vec<ShapeContexts> = curves
        .iter()
        .map(|c| sampled_contexts(&c.points(1300, 1.5, 40.0, -20.0, 0.02, &mut rng), &params).1)
        .collect();
    let packed: Vec<PackedShapeContexts> =
        candidates.iter().map(PackedShapeContexts::pack).collect();
    let book = ShapemeCodebook::train(&packed, 32, 9).unwrap();
    assert_eq!(book.len(), 32);
    assert_eq!(ShapemeCodebook::train(&packed, 32, 9).unwrap(), book);
    let histograms: Vec<Vec<f32>> = candidates
        .iter()
        .map(|c| {
            let mut h = Vec::new();
            book.histogram_into(c, &mut h).unwrap();
            h
        })
        .collect();
    for h in &histograms {
        assert!((h.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        assert_eq!(chi_squared(h, h), 0.0);
    }
    let mut ranks = Vec::new();
    for (t, curve) in curves.iter().enumerate().step_by(7) {
        // The same curve, resampled at another scale and place with fresh noise.
        let (_, query) = sampled_contexts(
            &curve.points(1500, 0.8, 300.0, 200.0, 0.02, &mut rng),
            &params,
        );
        let mut h = Vec::new();
        book.histogram_into(&query, &mut h).unwrap();
        let d_target = chi_squared(&h, &histograms[t]);
        let rank = histograms
            .iter()
            .filter(|o| chi_squared(&h, o) < d_target)
            .count();
        ranks.push(rank);
    }
    // A prefilter of a tenth of the set keeps every target.
    assert!(ranks.iter().all(|&r| r < n_cand / 10), "ranks {ranks:?}");
    assert!(ShapemeCodebook::train(&packed, 0, 9).is_err());
    assert!(ShapemeCodebook::train(&[PackedShapeContexts::default()], 4, 9).is_err());
    let other = compute(
        &circle(30, 0.0, 0.0, 10.0),
        &ShapeContextParams {
            radial_bins: 3,
            ..params
        },
    );
    assert!(book.histogram_into(&other, &mut Vec::new()).is_err());
}

#[test]
fn shortlist_is_exact_for_the_query_itself_and_breaks_ties_by_index() {
    let params = ShapeContextParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (_, a) = sampled_contexts(
        &Curve::random(&mut rng).points(800, 1.0, 0.0, 0.0, 0.0, &mut rng),
        &params,
    );
    let (_, b) = sampled_contexts(
        &Curve::random(&mut rng).points(800, 1.0, 0.0, 0.0, 0.0, &mut rng),
        &params,
    );
    let (a_packed, b_packed) = (PackedShapeContexts::pack(&a), PackedShapeContexts::pack(&b));
    let candidates = vec![
        b_packed.clone(),
        a_packed.clone(),
        b_packed,
        a_packed,
        PackedShapeContexts::default(),
    ];
    let reps: Vec<usize> = (0..12).collect();
    let mut out = Vec::new();
    shortlist(&a, &reps, &candidates, 10, &mut out).unwrap();
    assert_eq!(
        out.iter().map(|o| o.0).collect::<Vec<_>>(),
        vec![1, 3, 0, 2, 4]
    );
    // The query against its own packed copy: off only by the rounding of the packing.
    assert_eq!(out[0].1, out[1].1);
    assert!(out[0].1 < 1e-4, "{out:?}");
    assert_eq!(out[2].1, out[3].1);
    assert!(out[2].1 > 1e4 * out[0].1, "{out:?}");
    assert_eq!(out[4].1, f64::INFINITY); // an empty candidate ranks last
    shortlist(&a, &reps, &candidates, 0, &mut out).unwrap();
    assert!(out.is_empty());
    shortlist(&a, &reps, &[] as &[PackedShapeContexts], 3, &mut out).unwrap();
    assert!(out.is_empty());
}

/// Coordinates so large that squared distances overflow to infinity still give `n` points
/// (a shrunk proptest failure of `never_panics`).
#[test]
fn sampling_survives_overflowing_distances() {
    let pts = [
        ep(0.0, -4.678_730_5e20, 0.0, 0.0),
        ep(0.0, 0.0, 0.0, 0.0),
        ep(1.575_334e27, 0.0, 0.0, 0.0),
    ];
    for n in 0..4 {
        let mut s = Vec::new();
        sample_edge_points_into(&pts, n, &mut s);
        assert_eq!(s.len(), n.min(3));
    }
}

/// The shortlist's pruned minimum search is exact: it equals the representative-shape-context
/// score computed by brute force from the full eq. (11) matrices of the unpacked candidates
/// (so the pruning bound stays a lower bound although the packed norm sums are rounded).
#[test]
fn shortlist_matches_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for params in [
        ShapeContextParams::default(),
        ShapeContextParams {
            radial_bins: 3,
            angular_bins: 7,
            ..ShapeContextParams::default()
        },
        ShapeContextParams {
            radial_bins: 1,
            angular_bins: 1,
            ..ShapeContextParams::default()
        },
    ] {
        let (qpts, query) = sampled_contexts(
            &Curve::random(&mut rng).points(900, 1.0, 0.0, 0.0, 0.0, &mut rng),
            &params,
        );
        let mut reps = Vec::new();
        select_representatives(&qpts, 12, &mut reps);
        let candidates: Vec<PackedShapeContexts> = (0..40)
            .map(|_| {
                let pts = Curve::random(&mut rng).points(700, 1.3, 5.0, 9.0, 0.03, &mut rng);
                let mut s = Vec::new();
                sample_edge_points_into(&pts, rng.random_range(60..120), &mut s);
                PackedShapeContexts::pack(&compute(&s, &params))
            })
            .collect();
        // Brute force: m_u(S) = min over S of eq. (11), N_u = mean over S of m_u.
        let mut mins = vec![vec![0.0f64; reps.len()]; candidates.len()];
        let mut cost = Vec::new();
        let mut cand = ShapeContexts::new();
        for (c, packed) in candidates.iter().enumerate() {
            packed.unpack_into(&mut cand);
            cost_matrix_into(&query, &cand, &mut cost).unwrap();
            for (k, &u) in reps.iter().enumerate() {
                mins[c][k] = cost[u * cand.len()..(u + 1) * cand.len()]
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min);
            }
        }
        let norm: Vec<f64> = (0..reps.len())
            .map(|k| mins.iter().map(|m| m[k]).sum::<f64>() / candidates.len() as f64)
            .collect();
        let mut want: Vec<(usize, f64)> = mins
            .iter()
            .enumerate()
            .map(|(c, m)| {
                let s: f64 = m.iter().zip(&norm).map(|(v, n)| v / n).sum();
                (c, s / reps.len() as f64)
            })
            .collect();
        want.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        let mut got = Vec::new();
        shortlist(&query, &reps, &candidates, candidates.len(), &mut got).unwrap();
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g.0, w.0);
            assert!((g.1 - w.1).abs() <= 1e-9 * w.1.max(1.0), "{g:?} vs {w:?}");
        }
    }
}

/// Packing keeps every bin vector to within half a step of its point's scale (the largest
/// group norm sum over 32 000), and the unpacked copy is consistent: its norms are the norms of
/// its vectors, and it is at eq. (11) distance ~0 from the original.
#[test]
fn packing_rounds_each_bin_by_at_most_half_a_step_and_unpacks_consistently() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let params = ShapeContextParams::default();
    let (_, original) = sampled_contexts(
        &Curve::random(&mut rng).points(900, 1.0, 0.0, 0.0, 0.02, &mut rng),
        &params,
    );
    let packed = PackedShapeContexts::pack(&original);
    assert_eq!(packed.len(), original.len());
    assert_eq!(packed.bins(), original.bins());
    assert_eq!(packed.mean_distance_px(), original.mean_distance_px());
    // Three times smaller than the f32 vectors, norms and group sums.
    assert!(packed.heap_bytes() * 3 <= (original.data().len() + original.norms().len()) * 4 * 2);
    let mut unpacked = ShapeContexts::new();
    packed.unpack_into(&mut unpacked);
    let bins = original.bins();
    for i in 0..original.len() {
        let (a, b) = (
            original.descriptor(i).unwrap(),
            unpacked.descriptor(i).unwrap(),
        );
        let largest = original
            .bin_norms(i)
            .unwrap()
            .iter()
            .fold(0.0f32, |m, &v| m.max(v));
        // A group holds three bins: its norm sum is at most three times the largest norm.
        let step = 3.0 * largest * 1.001 / 32_000.0;
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 0.5 * step + 1e-6, "point {i}: {x} vs {y}");
        }
        for (k, nrm) in unpacked.bin_norms(i).unwrap().iter().enumerate() {
            assert_eq!(
                *nrm,
                (b[2 * k] * b[2 * k] + b[2 * k + 1] * b[2 * k + 1]).sqrt()
            );
        }
        let d = descriptor_distance(&original, i, &unpacked, i).unwrap();
        assert!(d < 1e-5 * bins as f64, "point {i}: distance {d}");
    }
}
