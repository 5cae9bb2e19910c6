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
//!
//! # Layout
//!
//! This module holds the descriptors themselves ([`ShapeContexts`], eq. 10); the steps around
//! them live in its submodules:
//!
//! - `params.rs`: [`ShapeContextParams`], the bin geometry;
//! - `sampling.rs`: step 1, [`sample_edge_points_with`] and [`select_representatives_with`];
//! - `distance.rs`: step 3, eq. (11) ([`descriptor_distance`], [`cost_matrix_into`]);
//! - `pruning.rs`: step 4, [`shortlist`];
//! - `packed.rs`: [`PackedShapeContexts`], the compact form many candidates are stored in.

mod distance;
mod packed;
mod params;
mod pruning;
mod sampling;

pub(crate) use distance::{capped_cost_matrix_into, descriptor_cost};
pub use distance::{cost_matrix_into, descriptor_distance};
pub use packed::PackedShapeContexts;
pub use params::{MAX_SHAPE_CONTEXT_BINS, ShapeContextParams};
pub(crate) use pruning::GroupBounds;
pub use pruning::{DEFAULT_REPRESENTATIVE_COUNT, shortlist};
pub use sampling::{
    DEFAULT_SAMPLE_COUNT, SampleScratch, sample_edge_points_into, sample_edge_points_with,
    select_representatives, select_representatives_with,
};

use pruning::GROUP_LANES;

use crate::simd::avx2_dispatch;
use crate::{EdgePoint, Result, VisionError};

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Point counts from which [`ShapeContexts::compute_into`] and [`cost_matrix_into`] split
/// their rows over the rayon thread pool (smaller problems run serially: the pool's overhead
/// would dominate). Results are bit-identical either way.
#[cfg(feature = "rayon")]
const PAR_MIN_POINTS: usize = 512;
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
///     cost_matrix_into, sample_edge_points_into, shortlist, EdgePoint, PackedShapeContexts,
///     ShapeContextParams, ShapeContextScratch, ShapeContexts,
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
/// // Rank exemplars (stored packed) with 4 representative descriptors of the query: the
/// // circle itself ranks before a sparser circle.
/// let mut sparse = ShapeContexts::default();
/// ShapeContexts::compute_into(&sampled[..50], &params, &mut scratch, &mut sparse)?;
/// let exemplars = vec![
///     PackedShapeContexts::pack(&sparse),
///     PackedShapeContexts::pack(&contexts),
/// ];
/// let mut best = Vec::new();
/// shortlist(&contexts, &[0, 1, 2, 3], &exemplars, 1, &mut best)?;
/// assert_eq!(best[0].0, 1);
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
    /// padded to `padded_groups()` (see [`GroupBounds`]).
    group_norms: Vec<f32>,
    mean_distance_px: f32,
}

/// Angular groups per ring of the pruning bound (contiguous runs of angular bins).
const ANGULAR_GROUPS: usize = 4;

/// Number of pruning groups of `radial_bins` rings of `angular_groups` groups, padded to a
/// multiple of [`GROUP_LANES`].
fn padded_group_count(radial_bins: usize, angular_groups: usize) -> usize {
    (radial_bins * angular_groups).div_ceil(GROUP_LANES) * GROUP_LANES
}

/// The pruning group of bin `k` (`ring × angular_bins + angular bin`): its ring's
/// `angular_groups` groups split the angular bins into contiguous runs.
fn group_of_bin(k: usize, angular_bins: usize, angular_groups: usize) -> usize {
    let (r, a) = (k / angular_bins, k % angular_bins);
    r * angular_groups + a * angular_groups / angular_bins
}

/// The pruning groups of a bin layout: how many (ring, angular group) sums a descriptor has,
/// and the length of each of the three planar blocks of [`group_sums_into`]'s output (padded
/// to a multiple of [`GROUP_LANES`]).
pub(crate) fn group_layout(radial_bins: usize, angular_bins: usize) -> (usize, usize) {
    let ng = angular_bins.min(ANGULAR_GROUPS);
    (radial_bins * ng, padded_group_count(radial_bins, ng))
}

/// The sums per (ring, angular group) that [`GroupBounds`] compares, of every descriptor
/// given as interleaved bin vectors `data` and bin norms `norms` (`radial_bins ×
/// angular_bins` bins each), into `out` (resized): per descriptor, planar `[norm sums | x
/// sums | y sums]`, each block as long as [`group_layout`] says.
pub(crate) fn group_sums_into(
    data: &[f32],
    norms: &[f32],
    radial_bins: usize,
    angular_bins: usize,
    out: &mut Vec<f32>,
) {
    let bins = radial_bins * angular_bins;
    let ng = angular_bins.min(ANGULAR_GROUPS);
    if bins == 0 || ng == 0 {
        out.clear();
        return;
    }
    let groups = padded_group_count(radial_bins, ng);
    out.resize(norms.len() / bins * 3 * groups, 0.0);
    let group_of: Vec<usize> = (0..bins)
        .map(|k| group_of_bin(k, angular_bins, ng))
        .collect();
    for ((norms, data), out) in norms
        .chunks_exact(bins)
        .zip(data.chunks_exact(2 * bins))
        .zip(out.chunks_exact_mut(3 * groups))
    {
        out.fill(0.0);
        for (&g, (k, &v)) in group_of.iter().zip(norms.iter().enumerate()) {
            out[g] += v;
            out[groups + g] += data[2 * k];
            out[2 * groups + g] += data[2 * k + 1];
        }
    }
}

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
        group_sums_into(
            &self.data,
            &self.norms,
            self.radial_bins,
            self.angular_bins,
            &mut self.group_norms,
        );
    }

    /// Number of pruning groups, padded to a multiple of [`GROUP_LANES`].
    pub(crate) fn padded_groups(&self) -> usize {
        padded_group_count(self.radial_bins, self.angular_groups)
    }

    /// Number of pruning groups.
    pub(crate) fn group_count(&self) -> usize {
        self.radial_bins * self.angular_groups
    }

    /// Group norm sums of point `i` (see [`GroupBounds`]).
    pub(crate) fn group_norms_of(&self, i: usize) -> &[f32] {
        let g = 3 * self.padded_groups();
        &self.group_norms[i * g..(i + 1) * g]
    }

    /// Group norm sums of every point, [`group_sums_len`] values each.
    pub(crate) fn group_norms(&self) -> &[f32] {
        &self.group_norms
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
            return Err(bin_layout_mismatch(
                what,
                (self.radial_bins, self.angular_bins),
                (other.radial_bins, other.angular_bins),
            ));
        }
        Ok(())
    }
}

/// The error of two bin layouts, `(radial, angular)` bins, that differ.
pub(crate) fn bin_layout_mismatch(
    what: &'static str,
    expected: (usize, usize),
    got: (usize, usize),
) -> VisionError {
    VisionError::DimensionMismatch {
        what,
        expected: format!("{} radial × {} angular bins", expected.0, expected.1),
        got: format!("{} radial × {} angular bins", got.0, got.1),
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
        // Phase 1: the bin of every other point, eight at a time (vectorised with AVX2).
        bins_of(
            xi,
            yi,
            self.xs,
            self.ys,
            inner,
            outer2,
            self.angle_edges,
            self.angular_bins,
            bin_of,
        );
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

avx2_dispatch! {
    /// The bin of each point `(xs[j], ys[j])` seen from `(xi, yi)`, [`NO_BIN`] outside the
    /// outer radius and at the point itself; see [`bins_of_kernel`].
    #[allow(clippy::too_many_arguments)]
    fn bins_of(
        xi: f32,
        yi: f32,
        xs: &[f32],
        ys: &[f32],
        inner_edges_px2: &[f32],
        outer_px2: f32,
        angle_edges: &[f32],
        angular_bins: u32,
        bin_of: &mut [u32],
    ) = bins_of_kernel;
}

/// The kernel of [`bins_of`]: blocks of eight points in fixed-size arrays, each edge compared
/// with a whole block, so that the compiler vectorises it; the same operations per point as
/// the remainder's scalar loop, so the bins are the same in both (and on every target).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn bins_of_kernel(
    xi: f32,
    yi: f32,
    xs: &[f32],
    ys: &[f32],
    inner_edges_px2: &[f32],
    outer_px2: f32,
    angle_edges: &[f32],
    angular_bins: u32,
    bin_of: &mut [u32],
) {
    const LANES: usize = 8;
    let n = bin_of.len().min(xs.len()).min(ys.len());
    let (bin_of, xs, ys) = (&mut bin_of[..n], &xs[..n], &ys[..n]);
    let one = |x: f32, y: f32| -> u32 {
        let (dx, dy) = (x - xi, y - yi);
        let d2 = dx * dx + dy * dy;
        let mut rb = 0u32;
        for &e in inner_edges_px2 {
            rb += u32::from(d2 >= e);
        }
        let p = pseudo_angle(dx, dy);
        let mut ab = 0u32;
        for &e in angle_edges {
            ab += u32::from(p >= e);
        }
        if d2 > 0.0 && d2 < outer_px2 {
            rb * angular_bins + ab
        } else {
            NO_BIN
        }
    };
    let mut blocks = bin_of.chunks_exact_mut(LANES);
    let mut x_blocks = xs.chunks_exact(LANES);
    let mut y_blocks = ys.chunks_exact(LANES);
    for ((b, x), y) in (&mut blocks).zip(&mut x_blocks).zip(&mut y_blocks) {
        let (mut d2, mut p) = ([0.0f32; LANES], [0.0f32; LANES]);
        for k in 0..LANES {
            let (dx, dy) = (x[k] - xi, y[k] - yi);
            d2[k] = dx * dx + dy * dy;
            p[k] = pseudo_angle(dx, dy);
        }
        let (mut rb, mut ab) = ([0u32; LANES], [0u32; LANES]);
        for &e in inner_edges_px2 {
            for k in 0..LANES {
                rb[k] += u32::from(d2[k] >= e);
            }
        }
        for &e in angle_edges {
            for k in 0..LANES {
                ab[k] += u32::from(p[k] >= e);
            }
        }
        for k in 0..LANES {
            b[k] = if d2[k] > 0.0 && d2[k] < outer_px2 {
                rb[k] * angular_bins + ab[k]
            } else {
                NO_BIN
            };
        }
    }
    for ((b, &x), &y) in blocks
        .into_remainder()
        .iter_mut()
        .zip(x_blocks.remainder())
        .zip(y_blocks.remainder())
    {
        *b = one(x, y);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocked (and, where the CPU has it, AVX2) bins are the plain per-point loop's, for
    /// point counts that are and are not multiples of eight, with repeated points, points on
    /// the bin edges' axes and points beyond the outer radius.
    #[test]
    fn blocked_bins_are_the_per_point_loops() {
        let inner = [4.0f32, 25.0, 100.0, 400.0];
        let outer = 1600.0f32;
        let angle_edges: Vec<f32> = (1..12).map(|k| k as f32 / 3.0).collect();
        let mut state = 5u64;
        let mut coordinate = || {
            state = ecpf_core::rng::splitmix64(state);
            ((state >> 40) % 121) as f32 * 0.5 - 30.0
        };
        for n in [1usize, 7, 8, 9, 100, 203] {
            let xs: Vec<f32> = (0..n).map(|_| coordinate()).collect();
            let ys: Vec<f32> = (0..n).map(|_| coordinate()).collect();
            for i in [0, n / 2, n - 1] {
                let (xi, yi) = (xs[i], ys[i]);
                let expected: Vec<u32> = xs
                    .iter()
                    .zip(&ys)
                    .map(|(&x, &y)| {
                        let (dx, dy) = (x - xi, y - yi);
                        let d2 = dx * dx + dy * dy;
                        let rb = inner.iter().filter(|&&e| d2 >= e).count() as u32;
                        let p = pseudo_angle(dx, dy);
                        let ab = angle_edges.iter().filter(|&&e| p >= e).count() as u32;
                        if d2 > 0.0 && d2 < outer {
                            rb * 12 + ab
                        } else {
                            NO_BIN
                        }
                    })
                    .collect();
                let mut got = vec![0u32; n];
                bins_of(xi, yi, &xs, &ys, &inner, outer, &angle_edges, 12, &mut got);
                assert_eq!(got, expected, "n = {n}, i = {i}");
            }
        }
    }
}
