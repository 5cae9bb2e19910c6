//! Step 4 of the pipeline: ranking many exemplars by representative shape contexts
//! ([`shortlist`], Mori, Belongie & Malik, PAMI 2005), each representative's best match found
//! exactly by a search pruned with a cheap lower bound of eq. (11).

use std::borrow::Borrow;

use super::distance::descriptor_cost;
use super::packed::dequantize;
use super::{PackedShapeContexts, ShapeContexts, bin_layout_mismatch, group_of_bin};
use crate::simd::avx2_dispatch;
use crate::{Result, VisionError};

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Default number of representative shape contexts used by [`shortlist`] (within the 10–20
/// suggested for 100-point shapes; the cost of a shortlist grows linearly with it).
pub const DEFAULT_REPRESENTATIVE_COUNT: usize = 16;
/// Lanes of the group sums' padding in [`ShapeContexts`]'s planar layout (empty groups add
/// 0 to the bound).
pub(super) const GROUP_LANES: usize = 8;

/// Descriptors bounded at once by [`GroupBounds::bounds_into`], one per lane of an AVX2
/// register ([`crate::simd`]).
pub(super) const BOUND_LANES: usize = 8;

/// Relative slack applied to the lower bound before pruning with it, so that `f32`
/// rounding can never prune the true minimum.
const LOWER_BOUND_SLACK: f32 = 1.0 - 1e-4;

/// Lower bounds of [`descriptor_cost`] between one query descriptor and each of many
/// descriptors, from their sums per (ring, angular group) (about a seventh of the cost of
/// eq. 11 itself): norm sums `X_g = Σ_{k∈g} ‖a_k‖` and vector sums `A_g = Σ_{k∈g} a_k`,
///
/// `½ Σ_g max((X_g − Y_g)², ‖A_g − B_g‖²) / (X_g + Y_g)`.
///
/// By the Cauchy–Schwarz (Sedrakyan) inequality `Σ_k ‖v_k‖² / w_k ≥ ‖Σ_k v_k‖² / Σ_k w_k`,
/// applied to the eq. (11) terms of a group with `v_k = a_k − b_k`, `w_k = ‖a_k‖ + ‖b_k‖`
/// (vector form), and to the smaller terms `(‖a_k‖ − ‖b_k‖)² / w_k` (reverse triangle
/// inequality; scalar form).
///
/// The many descriptors' sums are kept transposed, eight descriptors to a block and one to a
/// lane, so that the bounds of a block come out of one pass over the groups with no
/// horizontal sums. Every bound is scaled by
/// [`LOWER_BOUND_SLACK`], so that it stays below eq. (11) computed in `f32`.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct GroupBounds {
    /// Number of descriptors.
    n: usize,
    /// Groups per descriptor.
    groups: usize,
    /// Per block of [`BOUND_LANES`] descriptors: the norm sums, the x sums and the y sums, each
    /// `groups × BOUND_LANES`, group-major (padding lanes hold 0).
    sums: Vec<f32>,
}

impl GroupBounds {
    /// Fills the exact sums of `n` descriptors given as interleaved bin vectors `vectors`
    /// and bin norms `norms`, group `g` being bins `starts[g]..starts[g + 1]` (the bins of a
    /// group are contiguous, and `starts` ends with the bin count).
    #[inline(always)]
    fn fill_from_bins(&mut self, n: usize, starts: &[usize], vectors: &[f32], norms: &[f32]) {
        let groups = starts.len().saturating_sub(1);
        let bins = starts.last().copied().unwrap_or(0);
        let plane = groups * BOUND_LANES;
        self.n = n;
        self.groups = groups;
        self.sums.clear();
        self.sums.resize(n.div_ceil(BOUND_LANES) * 3 * plane, 0.0);
        if bins == 0 || plane == 0 {
            return;
        }
        for (j, (v, nrm)) in vectors
            .chunks_exact(2 * bins)
            .zip(norms.chunks_exact(bins))
            .take(n)
            .enumerate()
        {
            let (block, lane) = (j / BOUND_LANES, j % BOUND_LANES);
            let sums = &mut self.sums[block * 3 * plane..(block + 1) * 3 * plane];
            for (g, range) in starts.windows(2).enumerate() {
                let (a, b) = (range[0], range[1]);
                let (mut x, mut vx, mut vy) = (0.0f32, 0.0f32, 0.0f32);
                for (&m, xy) in nrm[a..b].iter().zip(v[2 * a..2 * b].chunks_exact(2)) {
                    x += m;
                    vx += xy[0];
                    vy += xy[1];
                }
                let at = g * BOUND_LANES + lane;
                sums[at] = x;
                sums[plane + at] = vx;
                sums[2 * plane + at] = vy;
            }
        }
    }

    /// Fills the exact sums of `n` descriptors given in the planar layout of
    /// [`ShapeContexts`]: per descriptor three blocks of `stride` values, the first `groups`
    /// of each read.
    pub(crate) fn fill_planar(&mut self, planar: &[f32], n: usize, groups: usize, stride: usize) {
        self.n = n;
        self.groups = groups;
        self.sums.clear();
        self.sums
            .resize(n.div_ceil(BOUND_LANES) * 3 * groups * BOUND_LANES, 0.0);
        for (j, sums) in planar.chunks_exact(3 * stride).take(n).enumerate() {
            let (block, lane) = (j / BOUND_LANES, j % BOUND_LANES);
            let base = block * 3 * groups * BOUND_LANES + lane;
            for (plane, values) in sums.chunks_exact(stride).enumerate() {
                for (g, &v) in values[..groups].iter().enumerate() {
                    self.sums[base + (plane * groups + g) * BOUND_LANES] = v;
                }
            }
        }
    }

    /// Descriptor `j`'s sums as a query of [`GroupBounds::bounds_into`], into `out`: planar
    /// `[X | Ax | Ay]`, blocks of `groups` values (no padding).
    pub(crate) fn query_into(&self, j: usize, out: &mut Vec<f32>) {
        out.clear();
        let (block, lane) = (j / BOUND_LANES, j % BOUND_LANES);
        let first = block * 3 * self.groups * BOUND_LANES + lane;
        out.extend((0..3 * self.groups).map(|k| {
            self.sums
                .get(first + k * BOUND_LANES)
                .copied()
                .unwrap_or(0.0)
        }));
    }

    /// Fills the exact sums of every descriptor of `contexts`.
    pub(crate) fn fill_exact(&mut self, contexts: &ShapeContexts) {
        self.fill_planar(
            contexts.group_norms(),
            contexts.len(),
            contexts.group_count(),
            contexts.padded_groups(),
        );
    }

    /// `out[j]` = the lower bound of eq. (11) between the query whose group sums are `query`
    /// (planar `[X | Ax | Ay]`, each block `stride` long, of which the first `groups` are
    /// read; exact) and descriptor `j`, for every `j < len()` (`out` is cleared first).
    /// Always inlined, so that a caller's AVX2 build covers it.
    #[inline(always)]
    pub(crate) fn bounds_into(&self, query: &[f32], stride: usize, out: &mut Vec<f32>) {
        out.clear();
        let g = self.groups;
        if g == 0 || query.len() < 2 * stride + g {
            out.resize(self.n, 0.0);
            return;
        }
        let (qx, rest) = query.split_at(stride);
        let (qvx, qvy) = rest.split_at(stride);
        let plane = g * BOUND_LANES;
        for block in self.sums.chunks_exact(3 * plane) {
            let (ys, rest) = block.split_at(plane);
            let (wxs, wys) = rest.split_at(plane);
            let mut acc = [0.0f32; BOUND_LANES];
            for ((((&x, &vx), &vy), (y, wx)), wy) in qx[..g]
                .iter()
                .zip(&qvx[..g])
                .zip(&qvy[..g])
                .zip(
                    ys.chunks_exact(BOUND_LANES)
                        .zip(wxs.chunks_exact(BOUND_LANES)),
                )
                .zip(wys.chunks_exact(BOUND_LANES))
            {
                for l in 0..BOUND_LANES {
                    let d = x - y[l];
                    let (ex, ey) = (vx - wx[l], vy - wy[l]);
                    let (n1, n2) = (d * d, ex * ex + ey * ey);
                    let num = if n1 > n2 { n1 } else { n2 };
                    acc[l] += num / (x + y[l] + f32::MIN_POSITIVE);
                }
            }
            out.extend(acc.iter().map(|&a| 0.5 * a * LOWER_BOUND_SLACK));
        }
        out.truncate(self.n);
    }
}

/// One representative query descriptor: bin vectors, bin norms, group norm sums.
struct Representative<'a> {
    data: &'a [f32],
    norms: &'a [f32],
    groups: &'a [f32],
}

/// Buffers of [`shortlist`]'s search of one candidate: the candidate unpacked to `f32` once for
/// all representatives (its group sums, and its descriptors' vectors and norms as
/// [`PackedShapeContexts::unpack_into`] gives them) and the bounds of its descriptors.
/// Unpacking every descriptor at once, in one pass over the packed data, measured faster on
/// walk than unpacking each when eq. 11 first needs it, although the pruning needs only some.
#[derive(Default)]
struct PruneScratch {
    vectors: Vec<f32>,
    norms: Vec<f32>,
    groups: GroupBounds,
    bounds: Vec<f32>,
    /// The first bin of each group, then the bin count.
    group_starts: Vec<usize>,
}

impl PruneScratch {
    #[inline(always)]
    fn unpack(&mut self, cand: &PackedShapeContexts) {
        let bins = cand.bins;
        self.vectors.resize(cand.n * 2 * bins, 0.0);
        self.norms.resize(cand.n * bins, 0.0);
        if bins > 0 {
            for (j, (v, nrm)) in self
                .vectors
                .chunks_exact_mut(2 * bins)
                .zip(self.norms.chunks_exact_mut(bins))
                .enumerate()
            {
                dequantize(cand.descriptor(j), cand.scales[j], v, nrm);
            }
        }
        // The bound's group sums, of exactly the values unpacked.
        self.group_starts.clear();
        for k in 0..bins {
            let g = group_of_bin(k, cand.angular_bins, cand.angular_groups);
            if g == self.group_starts.len() {
                self.group_starts.push(k);
            }
        }
        self.group_starts.push(bins);
        self.groups
            .fill_from_bins(cand.n, &self.group_starts, &self.vectors, &self.norms);
    }
}

/// Minimum of eq. (11) between one query descriptor and all descriptors of `cand`
/// (`+∞` if `cand` is empty), exactly, pruning with [`GroupBounds`]: the bound of every
/// candidate descriptor is computed first (about a seventh of the cost of eq. 11), the
/// descriptor with the smallest bound is evaluated first, and the others only where their
/// bound is below the best distance found so far. `scratch` holds `cand` unpacked
/// ([`PruneScratch::unpack`]), so the distance is the one to
/// [`PackedShapeContexts::unpack_into`]'s copy. (Converting the packed values inside eq. 11
/// itself measured no faster than unpacking each descriptor once.) Always inlined, so that
/// [`candidate_mins`]'s AVX2 build covers it.
#[inline(always)]
fn min_cost_to(
    q: &Representative<'_>,
    cand: &PackedShapeContexts,
    scratch: &mut PruneScratch,
) -> f32 {
    let (m, bins) = (cand.n, cand.bins);
    let mut best = f32::INFINITY;
    if m == 0 || bins == 0 {
        return best;
    }
    let PruneScratch {
        vectors,
        norms,
        groups,
        bounds,
        ..
    } = scratch;
    groups.bounds_into(q.groups, q.groups.len() / 3, bounds);
    let mut first = 0;
    for (j, &lb) in bounds.iter().enumerate() {
        if lb < bounds[first] {
            first = j;
        }
    }
    best = cost_to_unpacked(q, vectors, norms, bins, first);
    for (j, &lb) in bounds.iter().enumerate() {
        if lb < best && j != first {
            let d = cost_to_unpacked(q, vectors, norms, bins, j);
            best = if d < best { d } else { best };
        }
    }
    best
}

/// Eq. (11) between `q` and descriptor `j` of an unpacked candidate (`bins` bins each).
#[inline(always)]
fn cost_to_unpacked(
    q: &Representative<'_>,
    vectors: &[f32],
    norms: &[f32],
    bins: usize,
    j: usize,
) -> f32 {
    descriptor_cost(
        q.data,
        q.norms,
        &vectors[j * 2 * bins..(j + 1) * 2 * bins],
        &norms[j * bins..(j + 1) * bins],
    )
}

/// `row[u]` = [`min_cost_to`] of representative `u` and `cand` (unpacked into `scratch`).
#[inline(always)]
fn candidate_mins_kernel(
    reps: &[Representative<'_>],
    cand: &PackedShapeContexts,
    scratch: &mut PruneScratch,
    row: &mut [f32],
) {
    scratch.unpack(cand);
    for (m, q) in row.iter_mut().zip(reps) {
        *m = min_cost_to(q, cand, scratch);
    }
}

avx2_dispatch! {
    /// [`candidate_mins_kernel`], with AVX2 where the CPU has it.
    fn candidate_mins(
        reps: &[Representative<'_>],
        cand: &PackedShapeContexts,
        scratch: &mut PruneScratch,
        row: &mut [f32],
    ) = candidate_mins_kernel;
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
/// instead of 60 bins; the query's stored by [`ShapeContexts::compute_into`], a candidate's
/// summed when it is unpacked, eight descriptors' bounds at a time), and the full eq. (11) is
/// evaluated only where the bound is below the best distance so far (≈ 18 % of descriptors
/// on random blob shapes, about 20 % on walk's frames against the default set). Parallel over candidates with rayon; the output is identical with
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
///
/// [`sample_edge_points_into`]: crate::sample_edge_points_into
/// [`select_representatives`]: crate::select_representatives
pub fn shortlist<C>(
    query: &ShapeContexts,
    representatives: &[usize],
    candidates: &[C],
    k: usize,
    out: &mut Vec<(usize, f64)>,
) -> Result<()>
where
    C: Borrow<PackedShapeContexts> + Sync,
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
        let c = c.borrow();
        if !c.compatible_with(query) {
            return Err(bin_layout_mismatch(
                "candidate shape context bins",
                (query.radial_bins, query.angular_bins),
                (c.radial_bins, c.angular_bins),
            ));
        }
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
    let fill = |scratch: &mut PruneScratch, c: &C, row: &mut [f32]| {
        let c = c.borrow();
        candidate_mins(&reps, c, scratch, row);
    };
    #[cfg(feature = "rayon")]
    mins.par_chunks_mut(r)
        .zip(candidates.par_iter())
        .for_each_init(PruneScratch::default, |scratch, (row, c)| {
            fill(scratch, c, row)
        });
    #[cfg(not(feature = "rayon"))]
    {
        let mut scratch = PruneScratch::default();
        for (row, c) in mins.chunks_mut(r).zip(candidates) {
            fill(&mut scratch, c, row);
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
