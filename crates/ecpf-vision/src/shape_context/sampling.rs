//! Step 1 of the pipeline: the edge pixels a shape is described by. [`sample_edge_points_with`]
//! spreads `n` points evenly along the edges; [`select_representatives_with`] picks the spread
//! subset of them whose descriptors [`shortlist`](super::shortlist) compares.

use crate::EdgePoint;

/// Default number of points sampled on a shape's edges (Mori & Malik use 100).
pub const DEFAULT_SAMPLE_COUNT: usize = 100;
/// Oversampling factor of the farthest-point stage of [`sample_edge_points_with`].
const OVERSAMPLE: usize = 3;

/// Reusable buffers of [`sample_edge_points_with`] and [`select_representatives_with`], so that
/// repeated sampling allocates nothing once the buffers have grown to the largest input.
#[derive(Debug, Clone, Default)]
pub struct SampleScratch {
    xs: Vec<f32>,
    ys: Vec<f32>,
    min_d2: Vec<f32>,
    picked: Vec<usize>,
    nn: Vec<Neighbours>,
    alive: Vec<bool>,
}

/// Picks `n` points spread evenly along the edges, into `out` (cleared first).
///
/// Convenience form of [`sample_edge_points_with`] that allocates fresh scratch buffers (three
/// `f32`s per input point); see there for the method and guarantees.
pub fn sample_edge_points_into(points: &[EdgePoint], n: usize, out: &mut Vec<EdgePoint>) {
    let mut scratch = SampleScratch::default();
    sample_edge_points_with(points, n, &mut scratch, out);
}

/// Picks `n` points spread evenly along the edges, into `out` (cleared first), reusing
/// `scratch`.
///
/// **Method** (two deterministic stages):
///
/// 1. *Farthest-point sampling* (Gonzalez's k-center heuristic) of `3n` candidates: the first
///    is the input point farthest from the input's centroid, each next one the input point
///    farthest from those already chosen (ties: lowest input index). This is `O(3n · len)`
///    with a vectorisable inner loop, a 2-approximate k-center cover that cannot miss a part
///    of the edges, but on a curve its spacing varies by up to 2× (gaps halve in rounds).
/// 2. *Least-gap thinning*, a variant of Belongie, Malik & Puzicha's (2002) "drop a point of
///    the closest pair": while more than `n` remain, drop the point whose removal opens the
///    smallest gap, i.e. with the smallest sum of distances to its two nearest remaining
///    neighbours (ties: the latest farthest-point pick). Plain closest-pair removal, like
///    farthest-point sampling, halves or doubles gaps in rounds and leaves a 2:1 spacing
///    pattern on a uniform curve; weighing the gap that removal opens evens the spacing out.
///    `O((3n)²)`.
///
/// On a circle of 2 000 pixels, n = 100 gives nearest-neighbour spacings between 0.75 and
/// 1.2 times the ideal (farthest-point sampling alone: 0.78 to 1.55). About 1.4 ms for 2 000
/// and 6 ms for 20 000 input pixels (n = 100, `sample_edge_points` bench, shared 2-core box).
///
/// * Deterministic: no random numbers; ties are broken by index.
/// * Output order is the farthest-point order of stage 1, so early outputs are spread out;
///   use [`select_representatives`] when a strictly farthest-point subset is needed.
/// * If `points` holds at most `n` points with finite coordinates, all of them are returned
///   in input order.
/// * Points with a non-finite coordinate are never returned (this function cannot fail);
///   duplicate positions are the first to be thinned out.
/// * Empty input (or `n == 0`) gives an empty output.
///
/// Both stages keep isolated pixels (they have far neighbours): remove small clutter before
/// sampling if it matters. Cost is `O(n · len + n²)`, meant for n in the hundreds.
pub fn sample_edge_points_with(
    points: &[EdgePoint],
    n: usize,
    scratch: &mut SampleScratch,
    out: &mut Vec<EdgePoint>,
) {
    out.clear();
    farthest_point_indices(points, n.saturating_mul(OVERSAMPLE), scratch);
    thin_least_gap(points, n, scratch);
    out.extend(scratch.picked.iter().map(|&i| points[i]));
}

/// Reduces `scratch.picked` to `n` indices by least-gap thinning (see
/// [`sample_edge_points_with`]), keeping the survivors' order.
fn thin_least_gap(points: &[EdgePoint], n: usize, scratch: &mut SampleScratch) {
    let SampleScratch {
        xs,
        ys,
        picked,
        nn,
        alive,
        ..
    } = scratch;
    let m = picked.len();
    if m <= n {
        return;
    }
    xs.clear();
    ys.clear();
    xs.extend(picked.iter().map(|&i| points[i].x_px));
    ys.extend(picked.iter().map(|&i| points[i].y_px));
    alive.clear();
    alive.resize(m, true);

    // The two nearest alive neighbours of `i`, by index and distance.
    let nearest2 = |i: usize, alive: &[bool]| -> Neighbours {
        let (xi, yi) = (xs[i], ys[i]);
        let (mut d1, mut j1, mut d2, mut j2) = (f32::INFINITY, NONE, f32::INFINITY, NONE);
        for k in 0..m {
            if k == i || !alive[k] {
                continue;
            }
            let (dx, dy) = (xs[k] - xi, ys[k] - yi);
            let e = dx * dx + dy * dy;
            if e < d1 || j1 == NONE {
                (d2, j2) = (d1, j1);
                (d1, j1) = (e, k);
            } else if e < d2 || j2 == NONE {
                (d2, j2) = (e, k);
            }
        }
        Neighbours {
            cost: d1.sqrt() + d2.sqrt(),
            j1,
            j2,
        }
    };
    nn.clear();
    for i in 0..m {
        let v = nearest2(i, alive);
        nn.push(v);
    }

    let mut remaining = m;
    while remaining > n {
        // The point whose removal opens the smallest gap (ties: the latest pick).
        let mut victim = NONE;
        for k in 0..m {
            if alive[k] && (victim == NONE || nn[k].cost <= nn[victim].cost) {
                victim = k;
            }
        }
        if victim == NONE {
            break; // unreachable: remaining > n ≥ 0
        }
        alive[victim] = false;
        remaining -= 1;
        for k in 0..m {
            if alive[k] && (nn[k].j1 == victim || nn[k].j2 == victim) {
                nn[k] = nearest2(k, alive);
            }
        }
    }
    let mut idx = 0;
    picked.retain(|_| {
        let keep = alive[idx];
        idx += 1;
        keep
    });
}

/// "No index".
const NONE: usize = usize::MAX;

/// The two nearest neighbours of a sample and the gap its removal would open, pixels.
#[derive(Debug, Clone, Copy)]
struct Neighbours {
    cost: f32,
    j1: usize,
    j2: usize,
}

/// Chooses `r` representative point indices, spread by farthest-point sampling over `points`
/// (stage 1 of [`sample_edge_points_with`]: the first is the point farthest from the centroid,
/// each next one the point farthest from those chosen; ties: lowest index), into `out`
/// (cleared first), in selection order.
///
/// Use it on the points a query's [`ShapeContexts`] was computed from, and pass the indices
/// to [`shortlist`]. Returns `min(r, finite points)` indices (all finite points in input order
/// when there are at most `r`); allocates fresh scratch (see
/// [`select_representatives_with`]).
///
/// [`ShapeContexts`]: crate::ShapeContexts
/// [`shortlist`]: crate::shortlist
pub fn select_representatives(points: &[EdgePoint], r: usize, out: &mut Vec<usize>) {
    let mut scratch = SampleScratch::default();
    select_representatives_with(points, r, &mut scratch, out);
}

/// [`select_representatives`] with caller-owned scratch buffers.
pub fn select_representatives_with(
    points: &[EdgePoint],
    r: usize,
    scratch: &mut SampleScratch,
    out: &mut Vec<usize>,
) {
    out.clear();
    farthest_point_indices(points, r, scratch);
    out.extend_from_slice(&scratch.picked);
}

/// Farthest-point sampling of `n` indices into `scratch.picked` (see
/// [`sample_edge_points_with`]).
fn farthest_point_indices(points: &[EdgePoint], n: usize, scratch: &mut SampleScratch) {
    let SampleScratch {
        xs,
        ys,
        min_d2,
        picked,
        ..
    } = scratch;
    picked.clear();
    let finite = |p: &EdgePoint| p.x_px.is_finite() && p.y_px.is_finite();
    let n_finite = points.iter().filter(|p| finite(p)).count();
    if n == 0 || n_finite == 0 {
        return;
    }
    if n_finite <= n {
        picked.extend((0..points.len()).filter(|&i| finite(&points[i])));
        return;
    }

    // Structure-of-arrays copies; non-finite points get coordinates 0 and a distance of
    // -inf, so they can never win the arg-max. Chosen points get -1 (below any distance).
    xs.clear();
    ys.clear();
    min_d2.clear();
    let (mut cx, mut cy) = (0.0f64, 0.0f64);
    for p in points {
        if finite(p) {
            xs.push(p.x_px);
            ys.push(p.y_px);
            min_d2.push(f32::INFINITY);
            cx += f64::from(p.x_px);
            cy += f64::from(p.y_px);
        } else {
            xs.push(0.0);
            ys.push(0.0);
            min_d2.push(f32::NEG_INFINITY);
        }
    }
    let cx = (cx / n_finite as f64) as f32;
    let cy = (cy / n_finite as f64) as f32;

    // First point: farthest from the centroid (lowest index on ties).
    let mut best = usize::MAX;
    let mut best_d2 = f32::NEG_INFINITY;
    for i in 0..xs.len() {
        if min_d2[i] == f32::NEG_INFINITY {
            continue;
        }
        let (dx, dy) = (xs[i] - cx, ys[i] - cy);
        let d2 = dx * dx + dy * dy;
        if d2 > best_d2 || best == usize::MAX {
            best = i;
            best_d2 = d2;
        }
    }

    while picked.len() < n {
        picked.push(best);
        if picked.len() == n {
            break;
        }
        // Mark the chosen point as taken (its own distance, 0, cannot lower -1).
        min_d2[best] = -1.0;
        best = update_and_argmax(xs, ys, min_d2, xs[best], ys[best]);
        if best >= xs.len() {
            break; // unreachable: some untaken finite point has min_d2 ≥ 0 > -1
        }
    }
}

/// Lanes of [`update_and_argmax`].
const FPS_LANES: usize = 8;

/// Lowers `min_d2[i]` to the squared distance from `(px, py)` and returns the first index of
/// the largest `min_d2` — in one pass, with per-lane maxima so that the loop vectorises.
fn update_and_argmax(xs: &[f32], ys: &[f32], min_d2: &mut [f32], px: f32, py: f32) -> usize {
    let mut lane_max = [f32::NEG_INFINITY; FPS_LANES];
    let mut lane_idx = [0usize; FPS_LANES];
    let mut chunk_max = [f32::NEG_INFINITY; FPS_LANES];
    let mut base = 0;
    let mut m_it = min_d2.chunks_exact_mut(FPS_LANES);
    let mut x_it = xs.chunks_exact(FPS_LANES);
    let mut y_it = ys.chunks_exact(FPS_LANES);
    for ((m, x), y) in (&mut m_it).zip(&mut x_it).zip(&mut y_it) {
        for l in 0..FPS_LANES {
            let (dx, dy) = (x[l] - px, y[l] - py);
            let d2 = dx * dx + dy * dy;
            let v = if d2 < m[l] { d2 } else { m[l] };
            m[l] = v;
            chunk_max[l] = v;
        }
        for l in 0..FPS_LANES {
            if chunk_max[l] > lane_max[l] {
                lane_max[l] = chunk_max[l];
                lane_idx[l] = base + l;
            }
        }
        base += FPS_LANES;
    }
    let mut best = (f32::NEG_INFINITY, usize::MAX);
    for ((m, &x), &y) in m_it
        .into_remainder()
        .iter_mut()
        .zip(x_it.remainder())
        .zip(y_it.remainder())
    {
        let (dx, dy) = (x - px, y - py);
        let d2 = dx * dx + dy * dy;
        if d2 < *m {
            *m = d2;
        }
        if *m > best.0 {
            best = (*m, base);
        }
        base += 1;
    }
    for l in 0..FPS_LANES {
        let (v, i) = (lane_max[l], lane_idx[l]);
        if v > best.0 || (v == best.0 && i < best.1) {
            best = (v, i);
        }
    }
    best.1
}
