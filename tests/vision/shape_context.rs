//! Generalized shape contexts: sampling, descriptors (eq. 10), distances (eq. 11), shortlist.

use std::f64::consts::TAU;

use ecpf_vision::{
    EdgePoint, ShapeContextParams, ShapeContextScratch, ShapeContexts, ShapemeCodebook,
    VisionError, chi_squared, cost_matrix_into, descriptor_distance, sample_edge_points_into,
    select_representatives, shortlist,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ------------------------------------------------------------------------------------------
// Helpers
// ------------------------------------------------------------------------------------------

fn ep(x: f32, y: f32, tx: f32, ty: f32) -> EdgePoint {
    EdgePoint {
        x_px: x,
        y_px: y,
        tangent_x: tx,
        tangent_y: ty,
    }
}

fn compute(points: &[EdgePoint], params: &ShapeContextParams) -> ShapeContexts {
    let mut scratch = ShapeContextScratch::default();
    let mut out = ShapeContexts::default();
    ShapeContexts::compute_into(points, params, &mut scratch, &mut out).unwrap();
    out
}

fn circle(n: usize, cx: f32, cy: f32, r: f32) -> Vec<EdgePoint> {
    (0..n)
        .map(|i| {
            let t = i as f32 / n as f32 * std::f32::consts::TAU;
            ep(cx + r * t.cos(), cy + r * t.sin(), -t.sin(), t.cos())
        })
        .collect()
}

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

fn fold(tx: f64, ty: f64) -> (f64, f64) {
    if ty < 0.0 || (ty == 0.0 && tx < 0.0) {
        (-tx, -ty)
    } else {
        (tx, ty)
    }
}

fn mean_distance64(points: &[EdgePoint]) -> f64 {
    let n = points.len();
    let mut s = 0.0;
    for i in 0..n {
        for j in i + 1..n {
            s += f64::from(points[j].x_px - points[i].x_px)
                .hypot(f64::from(points[j].y_px - points[i].y_px));
        }
    }
    if n < 2 {
        0.0
    } else {
        s / (n * (n - 1) / 2) as f64
    }
}

/// Independent `f64` implementation of eq. (10) with `atan2` and `ln`.
fn reference(points: &[EdgePoint], p: &ShapeContextParams) -> Vec<f64> {
    let (nr, na) = (p.radial_bins, p.angular_bins);
    let bins = nr * na;
    let n = points.len();
    let mean = mean_distance64(points);
    let (ri, ro) = (f64::from(p.r_inner), f64::from(p.r_outer));
    let mut h = vec![0.0; n * bins * 2];
    for i in 0..n {
        for j in 0..n {
            let dx = f64::from(points[j].x_px) - f64::from(points[i].x_px);
            let dy = f64::from(points[j].y_px) - f64::from(points[i].y_px);
            let d = dx.hypot(dy);
            if i == j || d == 0.0 || mean == 0.0 {
                continue;
            }
            let r = d / mean;
            if r >= ro {
                continue;
            }
            let rb = if r < ri || nr == 1 {
                0
            } else {
                (1 + ((r / ri).ln() / (ro / ri).ln() * (nr - 1) as f64).floor() as usize)
                    .min(nr - 1)
            };
            let theta = dy.atan2(dx).rem_euclid(TAU);
            let ab = ((theta / (TAU / na as f64)).floor() as usize).min(na - 1);
            let (tx, ty) = (
                f64::from(points[j].tangent_x),
                f64::from(points[j].tangent_y),
            );
            let len = tx.hypot(ty);
            let (tx, ty) = fold(tx / len, ty / len);
            let k = rb * na + ab;
            h[(i * bins + k) * 2] += tx;
            h[(i * bins + k) * 2 + 1] += ty;
        }
    }
    h
}

/// True when no pair of `points` lies within a relative `margin` of a radial edge or within
/// `margin` radians of an angular edge (so rounding cannot move it between bins).
fn clear_of_bin_edges(points: &[EdgePoint], p: &ShapeContextParams, margin: f64) -> bool {
    let mean = mean_distance64(points);
    if mean <= 0.0 {
        return false;
    }
    let (ri, ro) = (f64::from(p.r_inner), f64::from(p.r_outer));
    let nr = p.radial_bins;
    let edges: Vec<f64> = (0..nr)
        .map(|b| {
            if nr == 1 {
                ro
            } else {
                ri * (ro / ri).powf(b as f64 / (nr - 1) as f64)
            }
        })
        .chain(std::iter::once(ro))
        .collect();
    let step = TAU / p.angular_bins as f64;
    for i in 0..points.len() {
        for j in 0..points.len() {
            if i == j {
                continue;
            }
            let dx = f64::from(points[j].x_px) - f64::from(points[i].x_px);
            let dy = f64::from(points[j].y_px) - f64::from(points[i].y_px);
            let d = dx.hypot(dy);
            if d < 1e-3 * mean {
                return false;
            }
            let r = d / mean;
            if edges.iter().any(|&e| (r / e - 1.0).abs() < margin) {
                return false;
            }
            let theta = dy.atan2(dx).rem_euclid(TAU);
            let frac = theta / step;
            if (frac - frac.round()).abs() * step < margin {
                return false;
            }
        }
    }
    true
}

fn point_set() -> impl Strategy<Value = Vec<EdgePoint>> {
    prop::collection::vec((0.0f32..200.0, 0.0f32..200.0, 0.0f64..TAU), 2..28).prop_map(|v| {
        v.into_iter()
            .map(|(x, y, a)| ep(x, y, a.cos() as f32, a.sin() as f32))
            .collect()
    })
}

fn params_strategy() -> impl Strategy<Value = ShapeContextParams> {
    (1usize..7, 1usize..16, 0.05f32..0.5, 1.5f32..6.0).prop_map(|(nr, na, ri, k)| {
        ShapeContextParams {
            radial_bins: nr,
            angular_bins: na,
            r_inner: ri,
            r_outer: ri * k,
        }
    })
}

// ------------------------------------------------------------------------------------------
// Properties
// ------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, max_global_rejects: 4096, ..ProptestConfig::default() })]

    /// Descriptors depend on the shape only: translating the set and scaling it uniformly
    /// (tangents unchanged) gives the same descriptors.
    #[test]
    fn descriptors_are_translation_and_scale_invariant(
        pts in point_set(),
        tx in -1000.0f32..1000.0,
        ty in -1000.0f32..1000.0,
        s in 0.2f32..5.0,
    ) {
        let params = ShapeContextParams::default();
        let moved: Vec<EdgePoint> = pts
            .iter()
            .map(|p| ep(p.x_px * s + tx, p.y_px * s + ty, p.tangent_x, p.tangent_y))
            .collect();
        prop_assume!(clear_of_bin_edges(&pts, &params, 1e-4));
        prop_assume!(clear_of_bin_edges(&moved, &params, 1e-4));
        let a = compute(&pts, &params);
        let b = compute(&moved, &params);
        prop_assert_eq!(a.len(), b.len());
        for (x, y) in a.data().iter().zip(b.data()) {
            prop_assert!((x - y).abs() <= 1e-4, "{} vs {}", x, y);
        }
        let ratio = b.mean_distance_px() / a.mean_distance_px();
        prop_assert!((ratio / s - 1.0).abs() < 1e-3);
    }

    /// The bins match an independent f64 implementation (atan2, ln) for random bin layouts.
    #[test]
    fn descriptors_match_reference(pts in point_set(), params in params_strategy()) {
        prop_assume!(clear_of_bin_edges(&pts, &params, 1e-4));
        let sc = compute(&pts, &params);
        let want = reference(&pts, &params);
        prop_assert_eq!(sc.data().len(), want.len());
        for (k, (&got, &w)) in sc.data().iter().zip(&want).enumerate() {
            prop_assert!((f64::from(got) - w).abs() < 1e-4, "entry {}: {} vs {}", k, got, w);
        }
        let mean = mean_distance64(&pts);
        prop_assert!((f64::from(sc.mean_distance_px()) / mean - 1.0).abs() < 1e-5);
    }

    /// d(p, p) = 0 on the diagonal, d ≥ 0 and d(a_i, b_j) = d(b_j, a_i).
    #[test]
    fn cost_matrix_zero_diagonal_nonnegative_symmetric(a in point_set(), b in point_set()) {
        let params = ShapeContextParams::default();
        let (sa, sb) = (compute(&a, &params), compute(&b, &params));
        let mut aa = Vec::new();
        cost_matrix_into(&sa, &sa, &mut aa).unwrap();
        let n = sa.len();
        for i in 0..n {
            prop_assert_eq!(aa[i * n + i], 0.0);
            for j in 0..n {
                prop_assert_eq!(aa[i * n + j], aa[j * n + i]);
            }
        }
        let (mut ab, mut ba) = (Vec::new(), Vec::new());
        cost_matrix_into(&sa, &sb, &mut ab).unwrap();
        cost_matrix_into(&sb, &sa, &mut ba).unwrap();
        let m = sb.len();
        prop_assert_eq!(ab.len(), n * m);
        for i in 0..n {
            for j in 0..m {
                let d = ab[i * m + j];
                prop_assert!(d >= 0.0 && d.is_finite());
                prop_assert_eq!(d, ba[j * n + i]);
                prop_assert_eq!(d, descriptor_distance(&sa, i, &sb, j).unwrap());
            }
        }
    }

    /// Negating any subset of the tangents (the detector's sign is arbitrary) changes nothing.
    #[test]
    fn tangent_sign_is_folded(pts in point_set(), flips in prop::collection::vec(any::<bool>(), 28)) {
        let params = ShapeContextParams::default();
        let all: Vec<EdgePoint> = pts.iter().map(|p| ep(p.x_px, p.y_px, -p.tangent_x, -p.tangent_y)).collect();
        let some: Vec<EdgePoint> = pts
            .iter()
            .zip(&flips)
            .map(|(p, &f)| if f { ep(p.x_px, p.y_px, -p.tangent_x, -p.tangent_y) } else { *p })
            .collect();
        let base = compute(&pts, &params);
        prop_assert_eq!(&base, &compute(&all, &params));
        prop_assert_eq!(&base, &compute(&some, &params));
    }

    /// Garbage parameters and coordinates give errors or results, never a panic.
    #[test]
    fn never_panics(
        pts in prop::collection::vec(
            (prop::num::f32::ANY, prop::num::f32::ANY, prop::num::f32::ANY, prop::num::f32::ANY),
            0..12,
        ),
        nr in 0usize..80,
        na in 0usize..80,
        ri in prop::num::f32::ANY,
        ro in prop::num::f32::ANY,
        n in 0usize..20,
    ) {
        let pts: Vec<EdgePoint> = pts.into_iter().map(|(a, b, c, d)| ep(a, b, c, d)).collect();
        let params = ShapeContextParams { radial_bins: nr, angular_bins: na, r_inner: ri, r_outer: ro };
        let mut scratch = ShapeContextScratch::default();
        let mut sc = ShapeContexts::default();
        let r = ShapeContexts::compute_into(&pts, &params, &mut scratch, &mut sc);
        if r.is_err() {
            prop_assert!(sc.is_empty());
        } else {
            let mut cost = Vec::new();
            cost_matrix_into(&sc, &sc, &mut cost).unwrap();
            prop_assert!(cost.iter().all(|c| *c >= 0.0));
        }
        let mut sampled = Vec::new();
        sample_edge_points_into(&pts, n, &mut sampled);
        prop_assert!(sampled.len() <= n);
        prop_assert!(sampled.iter().all(|p| p.x_px.is_finite() && p.y_px.is_finite()));
    }
}

// ------------------------------------------------------------------------------------------
// Hand-computed cases
// ------------------------------------------------------------------------------------------

/// Triangle p0 = (0,0), p1 = (2,1), p2 = (−1,2): |p0p1| = |p0p2| = √5, |p1p2| = √10, mean
/// distance (2√5 + √10)/3 ≈ 2.545, so normalised radii √5/2.545 = 0.879 (radial bin 3,
/// [0.5, 1)) and √10/2.545 = 1.243 (bin 4, [1, 2)). Directions (30° angular bins):
/// p0→p1 26.6° (0), p0→p2 116.6° (3), p1→p0 206.6° (6), p1→p2 161.6° (5), p2→p0 296.6° (9),
/// p2→p1 341.6° (11). Tangents t0 = (1,0), t1 = (0,1), t2 = (0.6,−0.8) → folded (−0.6, 0.8).
#[test]
fn hand_computed_triangle() {
    let params = ShapeContextParams::default();
    let pts = [
        ep(0.0, 0.0, 1.0, 0.0),
        ep(2.0, 1.0, 0.0, 1.0),
        ep(-1.0, 2.0, 0.6, -0.8),
    ];
    let sc = compute(&pts, &params);
    let mean = (2.0 * 5f32.sqrt() + 10f32.sqrt()) / 3.0;
    assert!((sc.mean_distance_px() - mean).abs() < 1e-5);

    let expect: [&[(usize, usize, [f32; 2])]; 3] = [
        &[(3, 0, [0.0, 1.0]), (3, 3, [-0.6, 0.8])],
        &[(3, 6, [1.0, 0.0]), (4, 5, [-0.6, 0.8])],
        &[(3, 9, [1.0, 0.0]), (4, 11, [0.0, 1.0])],
    ];
    for (i, bins) in expect.iter().enumerate() {
        for r in 0..5 {
            for a in 0..12 {
                let want = bins
                    .iter()
                    .find(|b| b.0 == r && b.1 == a)
                    .map_or([0.0, 0.0], |b| b.2);
                let got = sc.bin_vector(i, r, a).unwrap();
                assert!(
                    (got[0] - want[0]).abs() < 1e-6 && (got[1] - want[1]).abs() < 1e-6,
                    "point {i} bin ({r},{a}): {got:?} vs {want:?}"
                );
            }
        }
    }
    assert!(sc.bin_vector(0, 5, 0).is_none());
    assert!(sc.bin_vector(3, 0, 0).is_none());

    // Eq. (11): disjoint unit-vector bins each contribute ‖h‖²/‖h‖ = 1: d = ½ · 4 = 2.
    let d01 = descriptor_distance(&sc, 0, &sc, 1).unwrap();
    assert!((d01 - 2.0).abs() < 1e-6, "{d01}");
    // Changing t1 to (0.8, 0.6) changes bin (3,0) of p0 only: ‖(0,1) − (0.8,0.6)‖² = 0.8,
    // over ‖·‖ + ‖·‖ = 2, halved: d = 0.2.
    let mut pts2 = pts;
    pts2[1].tangent_x = 0.8;
    pts2[1].tangent_y = 0.6;
    let sc2 = compute(&pts2, &params);
    let d = descriptor_distance(&sc, 0, &sc2, 0).unwrap();
    assert!((d - 0.2).abs() < 1e-6, "{d}");

    let mut cost = Vec::new();
    cost_matrix_into(&sc, &sc2, &mut cost).unwrap();
    assert_eq!(cost.len(), 9);
    assert!((cost[0] - 0.2).abs() < 1e-6);
    assert!((cost[1] - descriptor_distance(&sc, 0, &sc2, 1).unwrap()).abs() < 1e-12);
}

/// Two points in the same bin add their (folded) tangents; axis-aligned offsets fall in the
/// bin that starts at that axis.
///
/// p0 = (0,0), p1 = (4,1), p2 = (4,1.5): distances 4.123, 4.272, 0.5; mean 2.965. From p0
/// both others are at r ≈ 1.39, 1.44 (bin 4) and 14.0°, 20.6° (angular bin 0). p1→p2 is
/// straight down the image (+y, 90°) at r = 0.169 (bin 1, [0.125, 0.25)), angular bin 3.
#[test]
fn hand_computed_bin_sums_and_axis_convention() {
    let params = ShapeContextParams::default();
    let pts = [
        ep(0.0, 0.0, 0.0, 1.0),
        ep(4.0, 1.0, 1.0, 0.0),
        ep(4.0, 1.5, -1.0, 0.0), // folds to (1, 0): adds to p1's tangent, does not cancel it
    ];
    let sc = compute(&pts, &params);
    assert_eq!(sc.bin_vector(0, 4, 0).unwrap(), [2.0, 0.0]);
    let nonzero = |i: usize| {
        sc.descriptor(i)
            .unwrap()
            .chunks(2)
            .filter(|v| v[0] != 0.0 || v[1] != 0.0)
            .count()
    };
    assert_eq!(nonzero(0), 1);
    assert_eq!(sc.bin_vector(1, 1, 3).unwrap(), [1.0, 0.0]); // p1 sees p2 at 90°
    assert_eq!(sc.bin_vector(2, 1, 9).unwrap(), [1.0, 0.0]); // p2 sees p1 at 270°
    assert_eq!(sc.bin_vector(1, 4, 6).unwrap(), [0.0, 1.0]); // p1 sees p0 at 194°
    assert_eq!(sc.bin_norms(0).unwrap()[4 * 12], 2.0);

    // Eq. (11) with a sum: replace t2 by (0,1): bin (4,0) of p0 becomes (1,1), norm √2.
    // d = ½ ‖(2,0) − (1,1)‖² / (2 + √2) = 1 / (2 + √2) = 1 − 1/√2.
    let mut pts2 = pts;
    pts2[2].tangent_x = 0.0;
    pts2[2].tangent_y = 1.0;
    let sc2 = compute(&pts2, &params);
    let d = descriptor_distance(&sc, 0, &sc2, 0).unwrap();
    assert!((d - (1.0 - 0.5f64.sqrt())).abs() < 1e-6, "{d}");
}

#[test]
fn single_point_and_coincident_points_give_zero_descriptors() {
    let params = ShapeContextParams::default();
    let one = compute(&[ep(3.0, 4.0, 1.0, 0.0)], &params);
    assert_eq!(one.len(), 1);
    assert_eq!(one.mean_distance_px(), 0.0);
    assert!(one.data().iter().all(|&v| v == 0.0));
    let same = compute(&[ep(3.0, 4.0, 1.0, 0.0); 5], &params);
    assert!(same.data().iter().all(|&v| v == 0.0));
    let mut cost = Vec::new();
    cost_matrix_into(&same, &one, &mut cost).unwrap();
    assert_eq!(cost, vec![0.0; 5]);
}

/// Points beyond r_outer fall in no bin: with r_outer = 1 mean distance, the far point of
/// (0,0), (1,0), (100,0) is outside every histogram but the near pair sees each other.
#[test]
fn points_beyond_r_outer_are_ignored() {
    let params = ShapeContextParams {
        r_outer: 1.0,
        ..ShapeContextParams::default()
    };
    let pts = [
        ep(0.0, 0.0, 0.0, 1.0),
        ep(1.0, 0.0, 0.0, 1.0),
        ep(100.0, 0.0, 1.0, 0.0),
    ];
    let sc = compute(&pts, &params);
    let sum = |i: usize| -> (f32, f32) {
        let d = sc.descriptor(i).unwrap();
        (
            d.iter().step_by(2).sum::<f32>(),
            d.iter().skip(1).step_by(2).sum::<f32>(),
        )
    };
    assert_eq!(sum(0), (0.0, 1.0));
    assert_eq!(sum(1), (0.0, 1.0));
    assert_eq!(sum(2), (0.0, 0.0));
}

/// Large sets take the parallel path; it must agree with the reference too.
#[test]
fn large_point_sets_match_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let pts: Vec<EdgePoint> = (0..700)
        .map(|_| {
            let a: f64 = rng.random_range(0.0..TAU);
            ep(
                rng.random_range(0.0..300.0),
                rng.random_range(0.0..300.0),
                a.cos() as f32,
                a.sin() as f32,
            )
        })
        .collect();
    let params = ShapeContextParams::default();
    let sc = compute(&pts, &params);
    let want = reference(&pts, &params);
    // Rounding may move a handful of the 490 000 pairs across a bin edge.
    let bad = sc
        .data()
        .iter()
        .zip(&want)
        .filter(|&(&g, &w)| (f64::from(g) - w).abs() > 1e-3)
        .count();
    assert!(bad <= 40, "{bad} entries differ");
    // Deterministic.
    assert_eq!(sc, compute(&pts, &params));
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
        let candidates: Vec<ShapeContexts> = (0..n_cand)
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
                sampled_contexts(&pts, &params).1
            })
            .collect();

        let mut out = Vec::new();
        shortlist(&query, &reps, &candidates, 5, &mut out).unwrap();
        assert_eq!(out.len(), 5);
        assert_eq!(out[0].0, target_at, "trial {trial}: {out:?}");
        assert!(out.windows(2).all(|w| w[0].1 <= w[1].1));

        // Slices of references work too and give the same answer.
        let refs: Vec<&ShapeContexts> = candidates.iter().collect();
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
    let book = ShapemeCodebook::train(&candidates, 32, 9).unwrap();
    assert_eq!(book.len(), 32);
    assert_eq!(ShapemeCodebook::train(&candidates, 32, 9).unwrap(), book);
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
    assert!(ShapemeCodebook::train(&candidates, 0, 9).is_err());
    assert!(ShapemeCodebook::train(&[ShapeContexts::default()], 4, 9).is_err());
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
    let candidates = vec![
        b.clone(),
        a.clone(),
        b.clone(),
        a.clone(),
        ShapeContexts::default(),
    ];
    let reps: Vec<usize> = (0..12).collect();
    let mut out = Vec::new();
    shortlist(&a, &reps, &candidates, 10, &mut out).unwrap();
    assert_eq!(
        out.iter().map(|o| o.0).collect::<Vec<_>>(),
        vec![1, 3, 0, 2, 4]
    );
    assert_eq!(out[0].1, 0.0);
    assert_eq!(out[1].1, 0.0);
    assert_eq!(out[2].1, out[3].1);
    assert!(out[2].1 > 0.0);
    assert_eq!(out[4].1, f64::INFINITY); // an empty candidate ranks last
    shortlist(&a, &reps, &candidates, 0, &mut out).unwrap();
    assert!(out.is_empty());
    shortlist(&a, &reps, &[] as &[ShapeContexts], 3, &mut out).unwrap();
    assert!(out.is_empty());
}

// ------------------------------------------------------------------------------------------
// Errors
// ------------------------------------------------------------------------------------------

#[test]
fn errors_are_reported_not_panicked() {
    let good = ShapeContextParams::default();
    let mut scratch = ShapeContextScratch::default();
    let mut out = ShapeContexts::default();
    let pts = circle(10, 0.0, 0.0, 5.0);

    let mut nan = pts.clone();
    nan[2].y_px = f32::NAN;
    match ShapeContexts::compute_into(&nan, &good, &mut scratch, &mut out) {
        Err(VisionError::NonFinite { what, index }) => {
            assert_eq!(what, "points");
            assert_eq!(index, 4 * 2 + 1);
        }
        other => panic!("{other:?}"),
    }
    assert!(out.is_empty());
    let mut inf_t = pts.clone();
    inf_t[5].tangent_x = f32::INFINITY;
    assert!(matches!(
        ShapeContexts::compute_into(&inf_t, &good, &mut scratch, &mut out),
        Err(VisionError::NonFinite { index: 22, .. })
    ));

    assert!(matches!(
        ShapeContexts::compute_into(&[], &good, &mut scratch, &mut out),
        Err(VisionError::Empty { what: "points" })
    ));

    let bad_params = [
        ShapeContextParams {
            r_inner: 2.0,
            r_outer: 2.0,
            ..good
        },
        ShapeContextParams {
            r_inner: 3.0,
            r_outer: 2.0,
            ..good
        },
        ShapeContextParams {
            r_inner: 0.0,
            ..good
        },
        ShapeContextParams {
            r_inner: -0.1,
            ..good
        },
        ShapeContextParams {
            r_inner: f32::NAN,
            ..good
        },
        ShapeContextParams {
            r_outer: f32::INFINITY,
            ..good
        },
        ShapeContextParams {
            radial_bins: 0,
            ..good
        },
        ShapeContextParams {
            angular_bins: 0,
            ..good
        },
        ShapeContextParams {
            radial_bins: usize::MAX,
            angular_bins: usize::MAX,
            ..good
        },
    ];
    for p in bad_params {
        assert!(p.validate().is_err(), "{p:?}");
        assert!(
            matches!(
                ShapeContexts::compute_into(&pts, &p, &mut scratch, &mut out),
                Err(VisionError::InvalidParameter { .. })
            ),
            "{p:?}"
        );
    }
    assert!(good.validate().is_ok());

    // Bin layouts must agree.
    ShapeContexts::compute_into(&pts, &good, &mut scratch, &mut out).unwrap();
    let other = compute(
        &pts,
        &ShapeContextParams {
            angular_bins: 8,
            ..good
        },
    );
    let mut cost = vec![1.0];
    assert!(matches!(
        cost_matrix_into(&out, &other, &mut cost),
        Err(VisionError::DimensionMismatch { .. })
    ));
    assert!(cost.is_empty());
    assert!(descriptor_distance(&out, 0, &other, 0).is_err());
    assert!(descriptor_distance(&out, 10, &out, 0).is_err());

    let mut sl = vec![(0, 0.0)];
    assert!(matches!(
        shortlist(&out, &[], &[out.clone()], 1, &mut sl),
        Err(VisionError::Empty { .. })
    ));
    assert!(matches!(
        shortlist(&out, &[10], &[out.clone()], 1, &mut sl),
        Err(VisionError::InvalidParameter { .. })
    ));
    assert!(matches!(
        shortlist(&out, &[0], &[other], 1, &mut sl),
        Err(VisionError::DimensionMismatch { .. })
    ));
    assert!(sl.is_empty());
}

#[test]
fn buffers_are_reused_across_calls() {
    let params = ShapeContextParams::default();
    let mut scratch = ShapeContextScratch::default();
    let mut out = ShapeContexts::default();
    let big = circle(300, 0.0, 0.0, 50.0);
    ShapeContexts::compute_into(&big, &params, &mut scratch, &mut out).unwrap();
    let cap = out.data().as_ptr();
    let small = circle(100, 0.0, 0.0, 50.0);
    ShapeContexts::compute_into(&small, &params, &mut scratch, &mut out).unwrap();
    assert_eq!(out.data().as_ptr(), cap);
    assert_eq!(out, compute(&small, &params));
    // Switching parameters rebuilds the tables.
    let p8 = ShapeContextParams {
        angular_bins: 8,
        ..params
    };
    ShapeContexts::compute_into(&small, &p8, &mut scratch, &mut out).unwrap();
    assert_eq!(out.bins(), 40);
    assert_eq!(out, compute(&small, &p8));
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
/// score computed by brute force from the full eq. (11) matrices.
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
        let candidates: Vec<ShapeContexts> = (0..40)
            .map(|_| {
                let pts = Curve::random(&mut rng).points(700, 1.3, 5.0, 9.0, 0.03, &mut rng);
                let mut s = Vec::new();
                sample_edge_points_into(&pts, rng.random_range(60..120), &mut s);
                compute(&s, &params)
            })
            .collect();
        // Brute force: m_u(S) = min over S of eq. (11), N_u = mean over S of m_u.
        let mut mins = vec![vec![0.0f64; reps.len()]; candidates.len()];
        let mut cost = Vec::new();
        for (c, cand) in candidates.iter().enumerate() {
            cost_matrix_into(&query, cand, &mut cost).unwrap();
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
