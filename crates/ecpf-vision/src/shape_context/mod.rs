//! Generalized shape contexts (Mori & Malik 2005/2006; Belongie, Malik & Puzicha 2002), as
//! used by EC-PF §4.2.1 (eqs. 10–11) to compare the current frame's edges with exemplars.
//!
//! The pipeline is:
//!
//! 1. [`sample_edge_points_into`]: pick `n` (default [`DEFAULT_SAMPLE_COUNT`] = 100) edge
//!    pixels spread evenly along the edges (deterministic farthest-point sampling, then
//!    least-gap thinning).
//! 2. [`ShapeContexts::compute_into`]: one log-polar histogram per sampled point whose bins
//!    hold the *sum of the unit tangents* of the other points that fall in them (eq. 10).
//!    Radii are normalised by the mean pairwise distance of the point set, so descriptors are
//!    translation and scale invariant; angles are measured in the image frame (humans are
//!    upright), so they are *not* rotation invariant.
//! 3. [`cost_matrix_into`]: the n×m matrix of eq. (11) distances, the input of the bipartite
//!    matching of eq. (12).
//! 4. [`shortlist`]: fast pruning of many exemplars with representative shape contexts
//!    (Mori, Belongie & Malik, PAMI 2005).
//!
//! See [`ShapeContexts`] for an example of the whole pipeline.

use std::borrow::Borrow;

use crate::{EdgePoint, Result, VisionError};

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Default number of points sampled on a shape's edges (Mori & Malik use 100).
pub const DEFAULT_SAMPLE_COUNT: usize = 100;

/// Default number of representative shape contexts used by [`shortlist`] (within the 10–20
/// suggested for 100-point shapes; the cost of a shortlist grows linearly with it).
pub const DEFAULT_REPRESENTATIVE_COUNT: usize = 16;

/// Largest accepted `radial_bins × angular_bins` of a [`ShapeContextParams`].
pub const MAX_SHAPE_CONTEXT_BINS: usize = 4096;

/// Point counts from which [`ShapeContexts::compute_into`] and [`cost_matrix_into`] split
/// their rows over the rayon thread pool (smaller problems run serially: the pool's overhead
/// would dominate). Results are bit-identical either way.
#[cfg(feature = "rayon")]
const PAR_MIN_POINTS: usize = 512;
/// Work (descriptor pairs × bins) from which [`cost_matrix_into`] goes parallel.
#[cfg(feature = "rayon")]
const PAR_MIN_COST_WORK: usize = 1 << 18;

// ---------------------------------------------------------------------------------------------
// Point sampling
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// Parameters and tables
// ---------------------------------------------------------------------------------------------

/// Geometry of the log-polar histogram of a shape context.
///
/// Radii are in units of the mean pairwise distance of the point set. The radial bin edges are
/// `radial_bins` log-spaced radii from `r_inner` to `r_outer` (Belongie's convention): bin 0 is
/// the disc `[0, r_inner)`, bin `b ≥ 1` the ring `[e_{b-1}, e_b)` with
/// `e_b = r_inner · (r_outer / r_inner)^(b / (radial_bins − 1))`, so the defaults give the
/// edges 0.125, 0.25, 0.5, 1, 2. Points at distance ≥ `r_outer` (or at distance 0) fall in no
/// bin. Angular bin `a` covers image-frame directions `[a, a + 1) · 2π / angular_bins`,
/// measured from +x towards +y (with y pointing down, that is clockwise on screen).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShapeContextParams {
    /// Number of log-spaced radial bins (default 5), ≥ 1.
    pub radial_bins: usize,
    /// Number of angular bins (default 12), ≥ 1.
    pub angular_bins: usize,
    /// Outer radius of the innermost bin, in mean pairwise distances (default 0.125).
    pub r_inner: f32,
    /// Outer radius of the outermost bin, in mean pairwise distances (default 2.0).
    pub r_outer: f32,
}

impl Default for ShapeContextParams {
    fn default() -> Self {
        Self {
            radial_bins: 5,
            angular_bins: 12,
            r_inner: 0.125,
            r_outer: 2.0,
        }
    }
}

impl ShapeContextParams {
    /// Number of histogram bins, `radial_bins × angular_bins` (60 by default).
    pub fn bins(&self) -> usize {
        self.radial_bins.saturating_mul(self.angular_bins)
    }

    /// Checks `radial_bins, angular_bins ≥ 1`, `bins() ≤` [`MAX_SHAPE_CONTEXT_BINS`] and
    /// `0 < r_inner < r_outer`, both finite; returns [`VisionError::InvalidParameter`]
    /// otherwise.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value: String, expected| {
            Err(VisionError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if self.radial_bins == 0 {
            return bad("radial_bins", self.radial_bins.to_string(), "at least 1");
        }
        if self.angular_bins == 0 {
            return bad("angular_bins", self.angular_bins.to_string(), "at least 1");
        }
        if self.bins() > MAX_SHAPE_CONTEXT_BINS {
            return bad(
                "radial_bins × angular_bins",
                self.bins().to_string(),
                "at most 4096 bins",
            );
        }
        if !(self.r_inner.is_finite() && self.r_inner > 0.0) {
            return bad("r_inner", self.r_inner.to_string(), "finite and > 0");
        }
        if !(self.r_outer.is_finite() && self.r_outer > self.r_inner) {
            return bad("r_outer", self.r_outer.to_string(), "finite and > r_inner");
        }
        Ok(())
    }
}

/// Reusable tables and buffers of [`ShapeContexts::compute_into`]: the bin edges of the last
/// parameters seen (rebuilt only when the parameters change) and per-point buffers. Once grown
/// to the largest point count, computing descriptors allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct ShapeContextScratch {
    params: Option<ShapeContextParams>,
    /// Squared radial edges in mean-distance units: `radial_bins − 1` interior edges, then
    /// `r_outer²`.
    r_edges_sq: Vec<f32>,
    /// Pseudo-angle (see [`pseudo_angle`]) of the `angular_bins − 1` interior angular edges.
    angle_edges: Vec<f32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    /// Folded tangents, interleaved `[tx, ty]`.
    tangents: Vec<f32>,
    /// Bin of each other point, [`NO_BIN`] for none.
    bin_of: Vec<u32>,
}

/// Marker of "falls in no bin".
const NO_BIN: u32 = u32::MAX;

impl ShapeContextScratch {
    /// Builds the bin tables for `params` unless they are already built.
    fn prepare(&mut self, params: &ShapeContextParams) -> Result<()> {
        params.validate()?;
        if self.params.as_ref() == Some(params) {
            return Ok(());
        }
        let nr = params.radial_bins;
        self.r_edges_sq.clear();
        let (ri, ro) = (f64::from(params.r_inner), f64::from(params.r_outer));
        for b in 0..nr.saturating_sub(1) {
            let e = ri * (ro / ri).powf(b as f64 / (nr - 1) as f64);
            self.r_edges_sq.push((e * e) as f32);
        }
        self.r_edges_sq.push((ro * ro) as f32);

        let na = params.angular_bins;
        self.angle_edges.clear();
        for a in 1..na {
            // Edges on an axis (a multiple of a quarter turn) are exact integers, so pixel
            // pairs aligned with an axis fall deterministically in the bin that starts there.
            let e = if (4 * a) % na == 0 {
                (4 * a / na) as f64
            } else {
                let theta = std::f64::consts::TAU * a as f64 / na as f64;
                pseudo_angle64(theta.cos(), theta.sin())
            };
            self.angle_edges.push(e as f32);
        }
        self.params = Some(*params);
        Ok(())
    }
}

/// A cheap monotone stand-in for the angle `atan2(dy, dx) ∈ [0, 2π)`, with values in
/// `[0, 4)` ("diamond angle"): 0 at +x, 1 at +y, 2 at −x, 3 at −y. Undefined (NaN) at (0, 0).
#[inline(always)]
fn pseudo_angle(dx: f32, dy: f32) -> f32 {
    let q = dy.abs() / (dx.abs() + dy.abs());
    let r = if dx < 0.0 { 2.0 - q } else { q };
    if dy < 0.0 { 4.0 - r } else { r }
}

/// [`pseudo_angle`] in `f64`, for the bin tables.
fn pseudo_angle64(dx: f64, dy: f64) -> f64 {
    let q = dy.abs() / (dx.abs() + dy.abs());
    let r = if dx < 0.0 { 2.0 - q } else { q };
    if dy < 0.0 { 4.0 - r } else { r }
}

/// Normalises a tangent to unit length (a zero tangent stays zero) and folds it to the
/// canonical half-plane of angles `[0, π)`: `ty > 0`, or `ty == 0` and `tx ≥ 0`. See
/// [`ShapeContexts`] for why.
#[inline]
fn fold_tangent(tx: f32, ty: f32) -> (f32, f32) {
    let len = tx.hypot(ty);
    let (tx, ty) = if len > 0.0 && len.is_finite() {
        (tx / len, ty / len)
    } else {
        (0.0, 0.0)
    };
    if ty < 0.0 || (ty == 0.0 && tx < 0.0) {
        (-tx, -ty)
    } else {
        (tx, ty)
    }
}

// ---------------------------------------------------------------------------------------------
// Descriptors
// ---------------------------------------------------------------------------------------------

/// The generalized shape contexts of one point set: for each of `n` points, a log-polar
/// histogram of `bins = radial_bins × angular_bins` bins, each bin holding a 2-vector.
///
/// **Eq. (10)**: bin `k` of point `i` holds `Σ t_j` over the other points `j` whose offset
/// `p_j − p_i` falls in bin `k` (see [`ShapeContextParams`] for the bin geometry), where `t_j`
/// is the point's tangent, normalised to unit length here (a zero tangent adds nothing).
///
/// **Tangent fold**: an edge has no direction, so the detector's tangent sign is arbitrary.
/// Summed as is, two parallel edge pixels whose tangents happen to point opposite ways would
/// cancel and a straight edge could give an empty bin. Every tangent is therefore folded to the
/// half-plane of angles `[0, π)` (`t_y > 0`, or `t_y = 0` and `t_x ≥ 0`, y pointing down)
/// before summing, which makes descriptors independent of the sign convention (negating all
/// or any tangents gives bit-identical descriptors). The fold's cut is at horizontal
/// tangents, where a nearly horizontal edge may still partly cancel; it was put there, rather
/// than at vertical tangents, because the silhouettes of upright people are dominated by
/// the near-vertical edges of limbs and torso, which this fold keeps continuous.
///
/// Layout: `data` is `n × bins × 2` contiguous `f32`, point-major, then bin
/// `k = radial_bin × angular_bins + angular_bin`, then `[x, y]`. Per-bin Euclidean norms
/// are kept alongside for [`cost_matrix_into`].
///
/// # Example
///
/// ```
/// use ecpf_vision::{
///     cost_matrix_into, sample_edge_points_into, shortlist, EdgePoint, ShapeContextParams,
///     ShapeContextScratch, ShapeContexts,
/// };
///
/// // A dense circle of edge pixels (radius 40 px) with its tangents.
/// let circle: Vec<EdgePoint> = (0..2000)
///     .map(|i| {
///         let t = i as f32 / 2000.0 * std::f32::consts::TAU;
///         EdgePoint {
///             x_px: 100.0 + 40.0 * t.cos(),
///             y_px: 80.0 + 40.0 * t.sin(),
///             tangent_x: -t.sin(),
///             tangent_y: t.cos(),
///         }
///     })
///     .collect();
/// let mut sampled = Vec::new();
/// sample_edge_points_into(&circle, 100, &mut sampled);
/// assert_eq!(sampled.len(), 100);
///
/// let params = ShapeContextParams::default();
/// let mut scratch = ShapeContextScratch::default();
/// let mut contexts = ShapeContexts::default();
/// ShapeContexts::compute_into(&sampled, &params, &mut scratch, &mut contexts)?;
/// assert_eq!(contexts.len(), 100);
/// assert_eq!(contexts.bins(), 60);
///
/// let mut cost = Vec::new();
/// cost_matrix_into(&contexts, &contexts, &mut cost)?;
/// assert_eq!(cost.len(), 100 * 100);
/// assert_eq!(cost[0], 0.0); // a descriptor is at distance 0 from itself
///
/// // Rank exemplars with 4 representative descriptors of the query.
/// let exemplars = vec![ShapeContexts::default(), contexts.clone()];
/// let mut best = Vec::new();
/// shortlist(&contexts, &[0, 1, 2, 3], &exemplars, 1, &mut best)?;
/// assert_eq!(best, vec![(1, 0.0)]);
/// # Ok::<(), ecpf_vision::VisionError>(())
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ShapeContexts {
    n: usize,
    radial_bins: usize,
    angular_bins: usize,
    bins: usize,
    data: Vec<f32>,
    norms: Vec<f32>,
    /// Angular groups per ring for the pruning bound of [`shortlist`].
    angular_groups: usize,
    /// Per point, per (ring, angular group), planar `[norm sums | x sums | y sums]`, each block
    /// padded to `padded_groups()` (see [`group_lower_bound`]).
    group_norms: Vec<f32>,
    mean_distance_px: f32,
}

/// Angular groups per ring of the pruning bound (contiguous runs of angular bins).
const ANGULAR_GROUPS: usize = 4;

impl ShapeContexts {
    /// An empty set of shape contexts (no points, no bins), ready to be filled by
    /// [`ShapeContexts::compute_into`].
    pub fn new() -> Self {
        Self::default()
    }

    /// Computes the shape contexts of `points` with `params` into `out`, reusing `out`'s
    /// buffers and `scratch` (no allocation once they have grown to the point count; with the
    /// `rayon` feature, sets of ≥ 512 points are split over threads and each rayon task
    /// allocates one `n`-entry buffer). Bin edges are precomputed in `scratch` (rebuilt only
    /// when `params` change) and compared against squared pixel distances and a cheap
    /// monotone pseudo-angle, so the per-pair bin lookup needs no `sqrt`, `log` or `atan2`.
    /// About 35 µs for 50 points, 0.17 ms for 100, 0.44 ms for 200 (`compute_into` bench).
    ///
    /// Radii are normalised by the mean Euclidean distance over all unordered pairs of
    /// `points` (stored as [`ShapeContexts::mean_distance_px`]), which makes the descriptors
    /// invariant to translation and uniform scaling of the point set. Cost is `O(n²)`: pass
    /// sampled points (≈ 100, see [`sample_edge_points_into`]), not raw edge pixels. A single
    /// point, or points that all coincide, give all-zero descriptors (mean distance 0).
    ///
    /// # Errors
    /// * [`VisionError::InvalidParameter`] if `params` fails [`ShapeContextParams::validate`];
    /// * [`VisionError::Empty`] if `points` is empty;
    /// * [`VisionError::NonFinite`] if a coordinate or tangent component is NaN or infinite
    ///   (`index` is the flat index `4 · point + field`, fields in the order `x_px, y_px,
    ///   tangent_x, tangent_y`).
    ///
    /// On error `out` is left empty (`len() == 0`).
    pub fn compute_into(
        points: &[EdgePoint],
        params: &ShapeContextParams,
        scratch: &mut ShapeContextScratch,
        out: &mut ShapeContexts,
    ) -> Result<()> {
        out.clear();
        scratch.prepare(params)?;
        if points.is_empty() {
            return Err(VisionError::Empty { what: "points" });
        }
        for (i, p) in points.iter().enumerate() {
            let fields = [p.x_px, p.y_px, p.tangent_x, p.tangent_y];
            if let Some(f) = fields.iter().position(|v| !v.is_finite()) {
                return Err(VisionError::NonFinite {
                    what: "points",
                    index: 4 * i + f,
                });
            }
        }

        let n = points.len();
        let bins = params.bins();
        scratch.xs.clear();
        scratch.ys.clear();
        scratch.tangents.clear();
        for p in points {
            scratch.xs.push(p.x_px);
            scratch.ys.push(p.y_px);
            let (tx, ty) = fold_tangent(p.tangent_x, p.tangent_y);
            scratch.tangents.push(tx);
            scratch.tangents.push(ty);
        }

        let mean = mean_pairwise_distance(&scratch.xs, &scratch.ys);
        out.n = n;
        out.radial_bins = params.radial_bins;
        out.angular_bins = params.angular_bins;
        out.bins = bins;
        out.mean_distance_px = mean as f32;
        out.data.resize(n * bins * 2, 0.0);
        out.norms.resize(n * bins, 0.0);
        out.angular_groups = params.angular_bins.min(ANGULAR_GROUPS);
        out.group_norms.resize(n * out.padded_groups() * 3, 0.0);
        if mean.is_nan() || mean <= 0.0 {
            // One point, or all points coincide: every pair is at distance 0, no bin is hit.
            return Ok(());
        }

        // Radial edges in squared pixels, so the per-pair test needs no sqrt and no log.
        let mean_sq = (mean * mean) as f32;
        let mut r_edges_px2 = [0.0f32; MAX_RADIAL_EDGES];
        let n_edges = scratch.r_edges_sq.len().min(MAX_RADIAL_EDGES);
        for (e, &s) in r_edges_px2.iter_mut().zip(&scratch.r_edges_sq) {
            *e = s * mean_sq;
        }
        let geo = BinGeometry {
            r_edges_px2: &r_edges_px2[..n_edges],
            angle_edges: &scratch.angle_edges,
            angular_bins: params.angular_bins as u32,
            xs: &scratch.xs,
            ys: &scratch.ys,
            tangents: &scratch.tangents,
        };
        let row_len = bins * 2;

        #[cfg(feature = "rayon")]
        if n >= PAR_MIN_POINTS {
            out.data
                .par_chunks_mut(row_len)
                .zip(out.norms.par_chunks_mut(bins))
                .enumerate()
                .for_each_init(
                    || vec![NO_BIN; n],
                    |bin_of, (i, (row, norms))| geo.row(i, bin_of, row, norms),
                );
            out.fill_group_norms();
            return Ok(());
        }

        scratch.bin_of.clear();
        scratch.bin_of.resize(n, NO_BIN);
        let bin_of = &mut scratch.bin_of;
        for (i, (row, norms)) in out
            .data
            .chunks_exact_mut(row_len)
            .zip(out.norms.chunks_exact_mut(bins))
            .enumerate()
        {
            geo.row(i, bin_of, row, norms);
        }
        out.fill_group_norms();
        Ok(())
    }

    /// Sums the bin norms of each (ring, angular group) of every point.
    fn fill_group_norms(&mut self) {
        let (na, ng) = (self.angular_bins, self.angular_groups);
        if self.bins == 0 || ng == 0 {
            return;
        }
        let groups = self.padded_groups();
        for ((norms, data), out) in self
            .norms
            .chunks_exact(self.bins)
            .zip(self.data.chunks_exact(2 * self.bins))
            .zip(self.group_norms.chunks_exact_mut(3 * groups))
        {
            out.fill(0.0);
            for (k, &v) in norms.iter().enumerate() {
                let (r, a) = (k / na, k % na);
                let g = r * ng + a * ng / na;
                out[g] += v;
                out[groups + g] += data[2 * k];
                out[2 * groups + g] += data[2 * k + 1];
            }
        }
    }

    /// Number of pruning groups, padded to a multiple of [`GROUP_LANES`].
    fn padded_groups(&self) -> usize {
        (self.radial_bins * self.angular_groups).div_ceil(GROUP_LANES) * GROUP_LANES
    }

    /// Group norm sums of point `i` (see [`group_lower_bound`]).
    fn group_norms_of(&self, i: usize) -> &[f32] {
        let g = 3 * self.padded_groups();
        &self.group_norms[i * g..(i + 1) * g]
    }

    /// Resets to no points, keeping the buffers' capacity.
    pub fn clear(&mut self) {
        self.n = 0;
        self.data.clear();
        self.norms.clear();
        self.group_norms.clear();
        self.mean_distance_px = 0.0;
    }

    /// Number of points (descriptors).
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when there are no descriptors.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Number of bins per descriptor, `radial_bins × angular_bins`.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Number of radial bins the descriptors were computed with.
    pub fn radial_bins(&self) -> usize {
        self.radial_bins
    }

    /// Number of angular bins the descriptors were computed with.
    pub fn angular_bins(&self) -> usize {
        self.angular_bins
    }

    /// Mean Euclidean distance over all unordered pairs of the input points, pixels (0 for a
    /// single point): the unit of the bin radii.
    pub fn mean_distance_px(&self) -> f32 {
        self.mean_distance_px
    }

    /// All descriptors: `len() × bins() × 2` contiguous `f32` (see the type's layout notes).
    /// Each value is a sum of folded unit tangents, so it is dimensionless.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// All bin norms: `len() × bins()` contiguous `f32`, the Euclidean norm of each bin vector
    /// of [`ShapeContexts::data`].
    pub fn norms(&self) -> &[f32] {
        &self.norms
    }

    /// Descriptor of point `i`: `bins() × 2` values `[x0, y0, x1, y1, …]`, or `None` if
    /// `i ≥ len()`.
    pub fn descriptor(&self, i: usize) -> Option<&[f32]> {
        if i >= self.n {
            return None;
        }
        let row = self.bins * 2;
        self.data.get(i * row..(i + 1) * row)
    }

    /// Euclidean norms of the `bins()` bin vectors of point `i`, or `None` if `i ≥ len()`.
    pub fn bin_norms(&self, i: usize) -> Option<&[f32]> {
        if i >= self.n {
            return None;
        }
        self.norms.get(i * self.bins..(i + 1) * self.bins)
    }

    /// Bin vector `[x, y]` of point `i`, radial bin `r`, angular bin `a`, or `None` if any
    /// index is out of range.
    pub fn bin_vector(&self, i: usize, r: usize, a: usize) -> Option<[f32; 2]> {
        if r >= self.radial_bins || a >= self.angular_bins {
            return None;
        }
        let d = self.descriptor(i)?;
        let k = r * self.angular_bins + a;
        Some([d[2 * k], d[2 * k + 1]])
    }

    /// Errors unless `self` and `other` use the same bin layout.
    /// An empty side is compatible with anything (it has no descriptors to compare).
    pub(crate) fn check_compatible(&self, other: &ShapeContexts, what: &'static str) -> Result<()> {
        if self.n == 0 || other.n == 0 {
            return Ok(());
        }
        if self.radial_bins != other.radial_bins || self.angular_bins != other.angular_bins {
            return Err(VisionError::DimensionMismatch {
                what,
                expected: format!(
                    "{} radial × {} angular bins",
                    self.radial_bins, self.angular_bins
                ),
                got: format!(
                    "{} radial × {} angular bins",
                    other.radial_bins, other.angular_bins
                ),
            });
        }
        Ok(())
    }
}

/// Most radial edges supported on the stack (`radial_bins ≤ 4096` always fits).
const MAX_RADIAL_EDGES: usize = MAX_SHAPE_CONTEXT_BINS;

/// Everything one descriptor row needs, shared read-only between rows (and threads).
struct BinGeometry<'a> {
    r_edges_px2: &'a [f32],
    angle_edges: &'a [f32],
    angular_bins: u32,
    xs: &'a [f32],
    ys: &'a [f32],
    tangents: &'a [f32],
}

impl BinGeometry<'_> {
    /// Fills descriptor `row` (zeroed) and its bin `norms` for point `i`.
    fn row(&self, i: usize, bin_of: &mut [u32], row: &mut [f32], norms: &mut [f32]) {
        let (xi, yi) = (self.xs[i], self.ys[i]);
        let (inner, outer2) = match self.r_edges_px2.split_last() {
            Some((o, inner)) => (inner, *o),
            None => (&[][..], 0.0),
        };
        // Phase 1: the bin of every other point (a branch-light loop over structure-of-arrays).
        for ((b, &x), &y) in bin_of.iter_mut().zip(self.xs).zip(self.ys) {
            let (dx, dy) = (x - xi, y - yi);
            let d2 = dx * dx + dy * dy;
            let mut rb = 0u32;
            for &e in inner {
                rb += u32::from(d2 >= e);
            }
            let p = pseudo_angle(dx, dy);
            let mut ab = 0u32;
            for &e in self.angle_edges {
                ab += u32::from(p >= e);
            }
            *b = if d2 > 0.0 && d2 < outer2 {
                rb * self.angular_bins + ab
            } else {
                NO_BIN
            };
        }
        // Phase 2: scatter-add the folded tangents, in point order (deterministic).
        for (j, &b) in bin_of.iter().enumerate() {
            if b != NO_BIN {
                let k = b as usize;
                row[2 * k] += self.tangents[2 * j];
                row[2 * k + 1] += self.tangents[2 * j + 1];
            }
        }
        for (nrm, v) in norms.iter_mut().zip(row.chunks_exact(2)) {
            *nrm = (v[0] * v[0] + v[1] * v[1]).sqrt();
        }
    }
}

/// Mean distance over all unordered pairs, accumulated in `f64` per row then summed in row
/// order (identical serially and in parallel). 0 for fewer than two points.
fn mean_pairwise_distance(xs: &[f32], ys: &[f32]) -> f64 {
    let n = xs.len();
    if n < 2 {
        return 0.0;
    }
    let row_sum = |i: usize| -> f64 {
        let (xi, yi) = (xs[i], ys[i]);
        let mut s = 0.0f64;
        for (&x, &y) in xs[i + 1..].iter().zip(&ys[i + 1..]) {
            let (dx, dy) = (x - xi, y - yi);
            s += f64::from((dx * dx + dy * dy).sqrt());
        }
        s
    };
    #[cfg(feature = "rayon")]
    let total: f64 = if n >= PAR_MIN_POINTS {
        let sums: Vec<f64> = (0..n).into_par_iter().map(row_sum).collect();
        sums.iter().sum()
    } else {
        (0..n).map(row_sum).sum()
    };
    #[cfg(not(feature = "rayon"))]
    let total: f64 = (0..n).map(row_sum).sum();
    let pairs = n as f64 * (n as f64 - 1.0) / 2.0;
    total / pairs
}

// ---------------------------------------------------------------------------------------------
// Distances (eq. 11)
// ---------------------------------------------------------------------------------------------

/// Lanes of the distance kernel's accumulators.
const LANES: usize = 8;

/// Eq. (11) between two descriptors given as interleaved bin vectors and their bin norms:
/// `½ Σ_k ‖a_k − b_k‖² / (‖a_k‖ + ‖b_k‖)`. The denominator gets `f32::MIN_POSITIVE` added, which
/// turns the 0/0 of two empty bins into 0 and changes no other term (any non-empty bin has a
/// norm far above 1e-31). Exactly symmetric in its two descriptors (same operations in the
/// same order). Written as plain loops over fixed-size chunks so that it vectorises.
#[inline]
pub(crate) fn descriptor_cost(a: &[f32], an: &[f32], b: &[f32], bn: &[f32]) -> f32 {
    let mut acc = [0.0f32; 2 * LANES];
    let mut a_it = a.chunks_exact(2 * LANES);
    let mut b_it = b.chunks_exact(2 * LANES);
    let mut an_it = an.chunks_exact(LANES);
    let mut bn_it = bn.chunks_exact(LANES);
    for (((ac, bc), anc), bnc) in (&mut a_it).zip(&mut b_it).zip(&mut an_it).zip(&mut bn_it) {
        let mut inv = [0.0f32; LANES];
        for l in 0..LANES {
            inv[l] = 1.0 / (anc[l] + bnc[l] + f32::MIN_POSITIVE);
        }
        for l in 0..2 * LANES {
            let d = ac[l] - bc[l];
            acc[l] += d * d * inv[l / 2];
        }
    }
    let (ar, br) = (a_it.remainder(), b_it.remainder());
    for (l, (&anr, &bnr)) in an_it.remainder().iter().zip(bn_it.remainder()).enumerate() {
        let dx = ar[2 * l] - br[2 * l];
        let dy = ar[2 * l + 1] - br[2 * l + 1];
        acc[l] += (dx * dx + dy * dy) / (anr + bnr + f32::MIN_POSITIVE);
    }
    let mut s = 0.0f32;
    for v in acc {
        s += v;
    }
    0.5 * s
}

/// A lower bound of [`descriptor_cost`] from per-group sums (planar blocks `[X | Ax | Ay]`):
/// norm sums `X_g = Σ_{k∈g} ‖a_k‖` and vector sums `A_g = Σ_{k∈g} a_k`:
/// `½ Σ_g max((X_g − Y_g)², ‖A_g − B_g‖²) / (X_g + Y_g)`. By the Cauchy–Schwarz (Sedrakyan)
/// inequality `Σ_k ‖v_k‖² / w_k ≥ ‖Σ_k v_k‖² / Σ_k w_k`, applied to the eq. (11) terms of a
/// group with `v_k = a_k − b_k`, `w_k = ‖a_k‖ + ‖b_k‖` (vector form), and to the smaller terms
/// `(‖a_k‖ − ‖b_k‖)² / w_k` (reverse triangle inequality; scalar form).
#[inline]
fn group_lower_bound(ag: &[f32], bg: &[f32]) -> f32 {
    let g = ag.len() / 3;
    let (ax, rest) = ag.split_at(g);
    let (avx, avy) = rest.split_at(g);
    let (bx, rest) = bg.split_at(g);
    let (bvx, bvy) = rest.split_at(g);
    let mut acc = [0.0f32; GROUP_LANES];
    let chunks = ax
        .chunks_exact(GROUP_LANES)
        .zip(avx.chunks_exact(GROUP_LANES))
        .zip(avy.chunks_exact(GROUP_LANES))
        .zip(bx.chunks_exact(GROUP_LANES))
        .zip(bvx.chunks_exact(GROUP_LANES))
        .zip(bvy.chunks_exact(GROUP_LANES));
    for (((((x, vx), vy), y), wx), wy) in chunks {
        for l in 0..GROUP_LANES {
            let d = x[l] - y[l];
            let (ex, ey) = (vx[l] - wx[l], vy[l] - wy[l]);
            let (n1, n2) = (d * d, ex * ex + ey * ey);
            let num = if n1 > n2 { n1 } else { n2 };
            acc[l] += num / (x[l] + y[l] + f32::MIN_POSITIVE);
        }
    }
    let mut s = 0.0f32;
    for v in acc {
        s += v;
    }
    0.5 * s
}

/// Lanes of [`group_lower_bound`]; the group count is padded to a multiple (empty groups add 0).
const GROUP_LANES: usize = 4;

/// Relative slack applied to [`group_lower_bound`] before pruning with it, so that `f32`
/// rounding can never prune the true minimum.
const LOWER_BOUND_SLACK: f32 = 1.0 - 1e-4;

/// Eq. (11) distance between descriptor `i` of `a` and descriptor `j` of `b`:
/// `d = ½ Σ_k ‖h_i^k − h_j^k‖² / (‖h_i^k‖ + ‖h_j^k‖)`, with 0/0 terms = 0. Dimensionless,
/// ≥ 0, symmetric, 0 for identical descriptors.
///
/// # Errors
/// [`VisionError::DimensionMismatch`] if the bin layouts differ or an index is out of range.
pub fn descriptor_distance(
    a: &ShapeContexts,
    i: usize,
    b: &ShapeContexts,
    j: usize,
) -> Result<f64> {
    a.check_compatible(b, "shape context bins")?;
    let oob = |what, n: usize, got: usize| VisionError::DimensionMismatch {
        what,
        expected: format!("index < {n}"),
        got: got.to_string(),
    };
    let (ad, an) = a
        .descriptor(i)
        .zip(a.bin_norms(i))
        .ok_or_else(|| oob("descriptor index into a", a.len(), i))?;
    let (bd, bn) = b
        .descriptor(j)
        .zip(b.bin_norms(j))
        .ok_or_else(|| oob("descriptor index into b", b.len(), j))?;
    Ok(f64::from(descriptor_cost(ad, an, bd, bn)))
}

/// The `a.len() × b.len()` matrix of eq. (11) distances, row-major
/// (`out[i * b.len() + j] = d(a_i, b_j)`), into `out` (cleared and resized; no allocation once
/// it has the capacity). `f64` so that an assignment solver can consume it directly; values
/// are computed in `f32` (relative error ≈ 1e-6). Rows are split over rayon when the matrix
/// is large (≥ 2¹⁸ bin terms, e.g. 100 × 100 × 60); the result is identical either way. Either side empty gives an
/// empty matrix.
///
/// # Errors
/// [`VisionError::DimensionMismatch`] if `a` and `b` were computed with different bin layouts
/// (`out` is then empty).
pub fn cost_matrix_into(a: &ShapeContexts, b: &ShapeContexts, out: &mut Vec<f64>) -> Result<()> {
    out.clear();
    a.check_compatible(b, "shape context bins")?;
    let (n, m, bins) = (a.len(), b.len(), a.bins());
    if n == 0 || m == 0 {
        return Ok(());
    }
    out.resize(n * m, 0.0);
    let fill_row = |i: usize, row: &mut [f64]| {
        let ad = &a.data[i * 2 * bins..(i + 1) * 2 * bins];
        let an = &a.norms[i * bins..(i + 1) * bins];
        for ((o, bd), bn) in row
            .iter_mut()
            .zip(b.data.chunks_exact(2 * bins))
            .zip(b.norms.chunks_exact(bins))
        {
            *o = f64::from(descriptor_cost(ad, an, bd, bn));
        }
    };
    #[cfg(feature = "rayon")]
    if n * m * bins >= PAR_MIN_COST_WORK {
        out.par_chunks_mut(m)
            .enumerate()
            .for_each(|(i, row)| fill_row(i, row));
        return Ok(());
    }
    for (i, row) in out.chunks_exact_mut(m).enumerate() {
        fill_row(i, row);
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Fast pruning: representative shape contexts
// ---------------------------------------------------------------------------------------------

/// One representative query descriptor: bin vectors, bin norms, group norm sums.
struct Representative<'a> {
    data: &'a [f32],
    norms: &'a [f32],
    groups: &'a [f32],
}

/// Minimum of eq. (11) between one query descriptor and all descriptors of `cand`
/// (`+∞` if `cand` is empty), exactly, pruning with [`group_lower_bound`]: the bound of every
/// candidate descriptor is computed first (about a third of the cost of eq. 11), the
/// descriptor with the smallest bound is evaluated first, and the others only where their
/// bound is below the best distance found so far. `bounds` is scratch.
fn min_cost_to(q: &Representative<'_>, cand: &ShapeContexts, bounds: &mut Vec<f32>) -> f32 {
    let (m, bins) = (cand.n, cand.bins);
    let mut best = f32::INFINITY;
    if m == 0 || bins == 0 {
        return best;
    }
    let groups = 3 * cand.padded_groups();
    bounds.clear();
    let mut first = 0;
    for (j, cg) in cand.group_norms.chunks_exact(groups).enumerate() {
        let lb = group_lower_bound(q.groups, cg) * LOWER_BOUND_SLACK;
        if lb < bounds.get(first).copied().unwrap_or(f32::INFINITY) {
            first = j;
        }
        bounds.push(lb);
    }
    let exact = |j: usize| {
        descriptor_cost(
            q.data,
            q.norms,
            &cand.data[j * 2 * bins..(j + 1) * 2 * bins],
            &cand.norms[j * bins..(j + 1) * bins],
        )
    };
    best = exact(first);
    for (j, &lb) in bounds.iter().enumerate() {
        if lb < best && j != first {
            let d = exact(j);
            best = if d < best { d } else { best };
        }
    }
    best
}

/// Ranks `candidates` by their representative-shape-context distance to `query` and writes the
/// `k` best as `(candidate index, distance)` into `out` (cleared first), sorted by increasing
/// distance, ties broken by increasing index (deterministic). Fewer than `k` candidates give
/// them all; `k == 0` gives none.
///
/// **Method** (Mori, Belongie & Malik, "Efficient shape matching using shape contexts",
/// PAMI 2005, §3): instead of matching all `n` query descriptors (Hungarian, `O(n³)`), only the
/// `r` *representative* descriptors `u ∈ representatives` of the query are compared, each with
/// its best match in candidate `S`: `m_u(S) = min_j d(q_u, s_j)` (eq. 11). The score is
///
/// `D(Q, S) = (1/r) Σ_u m_u(S) / N_u`, with `N_u = mean over finite-scored candidates of m_u`,
///
/// Mori et al.'s normalisation: dividing by `N_u` (how far representative `u` typically is
/// from the candidate set) stops representatives with large descriptors — points on the
/// periphery, whose histograms gather many tangents — from dominating the sum, and makes
/// scores comparable between representatives. Our choice: the mean is taken over exactly the
/// `candidates` passed (the shortlist is relative to the set searched); if `N_u` is 0 (every
/// candidate matches `u` perfectly) the term is left unnormalised. Because `N_u` is common to
/// all candidates it only re-weights the representatives, never breaks exact matches: a
/// candidate identical to the query scores 0. Candidates with no descriptors score `+∞`.
/// Distances are dimensionless.
///
/// Cost: `r × Σ_S |S|` descriptor comparisons (for `r = 16`, 5 000 candidates of 100 points:
/// 8·10⁶), each min found *exactly* but cheaply: every candidate descriptor first gets a lower
/// bound of eq. (11) from per-(ring, quarter-turn) sums of its bin norms and vectors (20 terms
/// instead of 60 bins, stored by [`ShapeContexts::compute_into`]), and the full eq. (11) is
/// evaluated only where the bound is below the best distance so far (≈ 18 % of descriptors
/// on random blob shapes). Parallel over candidates with rayon; the output is identical with
/// and without rayon. About 0.2 s for 5 000 candidates on a shared 2-core box (`shortlist`
/// bench). Choose `representatives` with [`select_representatives`] (or `0..r` of points
/// from [`sample_edge_points_into`]); [`DEFAULT_REPRESENTATIVE_COUNT`] is a good `r`.
/// Descriptors sum tangents, so query and candidates should have the same number of points.
///
/// # Errors
/// * [`VisionError::Empty`] if `representatives` is empty;
/// * [`VisionError::InvalidParameter`] if a representative index is `≥ query.len()`;
/// * [`VisionError::DimensionMismatch`] if a candidate's bin layout differs from the query's.
///
/// On error `out` is empty.
pub fn shortlist<C>(
    query: &ShapeContexts,
    representatives: &[usize],
    candidates: &[C],
    k: usize,
    out: &mut Vec<(usize, f64)>,
) -> Result<()>
where
    C: Borrow<ShapeContexts> + Sync,
{
    out.clear();
    if representatives.is_empty() {
        return Err(VisionError::Empty {
            what: "representatives",
        });
    }
    if let Some(&u) = representatives.iter().find(|&&u| u >= query.len()) {
        return Err(VisionError::InvalidParameter {
            name: "representatives",
            value: u.to_string(),
            expected: "indices < query.len()",
        });
    }
    for c in candidates {
        query.check_compatible(c.borrow(), "candidate shape context bins")?;
    }
    let r = representatives.len();
    let bins = query.bins;
    let reps: Vec<Representative<'_>> = representatives
        .iter()
        .map(|&u| Representative {
            data: &query.data[u * 2 * bins..(u + 1) * 2 * bins],
            norms: &query.norms[u * bins..(u + 1) * bins],
            groups: query.group_norms_of(u),
        })
        .collect();

    // mins[c * r + u] = m_u(candidate c).
    let mut mins = vec![0.0f32; candidates.len() * r];
    let fill = |bounds: &mut Vec<f32>, c: &C, row: &mut [f32]| {
        let c = c.borrow();
        for (m, q) in row.iter_mut().zip(&reps) {
            *m = min_cost_to(q, c, bounds);
        }
    };
    #[cfg(feature = "rayon")]
    mins.par_chunks_mut(r)
        .zip(candidates.par_iter())
        .for_each_init(Vec::new, |bounds, (row, c)| fill(bounds, c, row));
    #[cfg(not(feature = "rayon"))]
    {
        let mut bounds = Vec::new();
        for (row, c) in mins.chunks_mut(r).zip(candidates) {
            fill(&mut bounds, c, row);
        }
    }

    // N_u over candidates with a finite score.
    let mut norm = vec![0.0f64; r];
    let mut count = 0usize;
    for row in mins.chunks_exact(r) {
        if row.iter().all(|v| v.is_finite()) {
            count += 1;
            for (s, &v) in norm.iter_mut().zip(row) {
                *s += f64::from(v);
            }
        }
    }
    for s in &mut norm {
        *s = if count > 0 && *s > 0.0 {
            *s / count as f64
        } else {
            1.0
        };
    }

    out.extend(mins.chunks_exact(r).enumerate().map(|(c, row)| {
        let score = row
            .iter()
            .zip(&norm)
            .map(|(&v, &nu)| f64::from(v) / nu)
            .sum::<f64>()
            / r as f64;
        (c, score)
    }));
    out.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
    out.truncate(k);
    Ok(())
}
