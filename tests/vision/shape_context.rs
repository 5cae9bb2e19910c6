//! Generalized shape contexts: descriptors (eq. 10) and distances (eq. 11), checked against an
//! independent implementation and hand-computed cases, and the errors of the whole pipeline.
//! Sampling and the shortlist are in `shortlist.rs`.

use std::f64::consts::TAU;

use ecpf_vision::{
    EdgePoint, PackedShapeContexts, ShapeContextParams, ShapeContextScratch, ShapeContexts,
    VisionError, cost_matrix_into, descriptor_distance, sample_edge_points_into, shortlist,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// ------------------------------------------------------------------------------------------
// Helpers
// ------------------------------------------------------------------------------------------

pub(crate) fn ep(x: f32, y: f32, tx: f32, ty: f32) -> EdgePoint {
    EdgePoint {
        x_px: x,
        y_px: y,
        tangent_x: tx,
        tangent_y: ty,
    }
}

pub(crate) fn compute(points: &[EdgePoint], params: &ShapeContextParams) -> ShapeContexts {
    let mut scratch = ShapeContextScratch::default();
    let mut out = ShapeContexts::default();
    ShapeContexts::compute_into(points, params, &mut scratch, &mut out).unwrap();
    out
}

pub(crate) fn circle(n: usize, cx: f32, cy: f32, r: f32) -> Vec<EdgePoint> {
    (0..n)
        .map(|i| {
            let t = i as f32 / n as f32 * std::f32::consts::TAU;
            ep(cx + r * t.cos(), cy + r * t.sin(), -t.sin(), t.cos())
        })
        .collect()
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
        shortlist(&out, &[], &[PackedShapeContexts::pack(&out)], 1, &mut sl),
        Err(VisionError::Empty { .. })
    ));
    assert!(matches!(
        shortlist(&out, &[10], &[PackedShapeContexts::pack(&out)], 1, &mut sl),
        Err(VisionError::InvalidParameter { .. })
    ));
    assert!(matches!(
        shortlist(&out, &[0], &[PackedShapeContexts::pack(&other)], 1, &mut sl),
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
