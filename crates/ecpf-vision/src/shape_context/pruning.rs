//! Step 4 of the pipeline: ranking many exemplars by representative shape contexts
//! ([`shortlist`], Mori, Belongie & Malik, PAMI 2005), each representative's best match found
//! exactly by a search pruned with a cheap lower bound of eq. (11).

use std::borrow::Borrow;

use super::distance::descriptor_cost;
use super::packed::dequantize;
use super::{PackedShapeContexts, ShapeContexts, bin_layout_mismatch};
use crate::simd::avx2_dispatch;
use crate::{Result, VisionError};

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Default number of representative shape contexts used by [`shortlist`] (within the 10–20
/// suggested for 100-point shapes; the cost of a shortlist grows linearly with it).
pub const DEFAULT_REPRESENTATIVE_COUNT: usize = 16;
/// A lower bound of [`descriptor_cost`] from per-group sums (planar blocks `[X | Ax | Ay]`):
/// norm sums `X_g = Σ_{k∈g} ‖a_k‖` and vector sums `A_g = Σ_{k∈g} a_k`:
/// `½ Σ_g max((X_g − Y_g)², ‖A_g − B_g‖²) / (X_g + Y_g)`. By the Cauchy–Schwarz (Sedrakyan)
/// inequality `Σ_k ‖v_k‖² / w_k ≥ ‖Σ_k v_k‖² / Σ_k w_k`, applied to the eq. (11) terms of a
/// group with `v_k = a_k − b_k`, `w_k = ‖a_k‖ + ‖b_k‖` (vector form), and to the smaller terms
/// `(‖a_k‖ − ‖b_k‖)² / w_k` (reverse triangle inequality; scalar form).
///
/// `ag` is the query's (exact), `bg` a packed candidate's (unpacked to `f32`) with its
/// `scale`: its norm sums were rounded to a multiple of `scale`, so they are known only to
/// `± scale / 2`, and the bound takes the least `|X_g − Y_g|` and the largest `X_g + Y_g` that
/// interval allows.
///
/// [`descriptor_cost`]: super::distance::descriptor_cost
#[inline(always)]
pub(super) fn group_lower_bound(ag: &[f32], bg: &[f32], scale: f32) -> f32 {
    let g = ag.len() / 3;
    let half_step = 0.5 * scale;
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
            let d = (x[l] - y[l]).abs() - half_step;
            let d = if d > 0.0 { d } else { 0.0 };
            let (ex, ey) = (vx[l] - wx[l], vy[l] - wy[l]);
            let (n1, n2) = (d * d, ex * ex + ey * ey);
            let num = if n1 > n2 { n1 } else { n2 };
            acc[l] += num / (x[l] + y[l] + half_step + f32::MIN_POSITIVE);
        }
    }
    let mut s = 0.0f32;
    for v in acc {
        s += v;
    }
    0.5 * s
}

/// Lanes of [`group_lower_bound`]; the group count is padded to a multiple (empty groups add 0).
/// 8 fills an AVX2 register ([`crate::simd`]); with 5 × 4 groups it pads 20 to 24, which
/// measured faster on walk than 4 lanes without padding.
pub(super) const GROUP_LANES: usize = 8;

/// Relative slack applied to [`group_lower_bound`] before pruning with it, so that `f32`
/// rounding can never prune the true minimum.
const LOWER_BOUND_SLACK: f32 = 1.0 - 1e-4;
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
    groups: Vec<f32>,
    bounds: Vec<f32>,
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
        // The stored group sums, each of the three blocks padded with zeros (empty groups,
        // which add 0 to the bound) to a multiple of the bound's lanes.
        // Every entry is written (the padding with 0), so the buffer is not cleared first.
        let (stored, padded) = (cand.group_count(), cand.padded_groups());
        self.groups.resize(cand.n * 3 * padded, 0.0);
        if stored > 0 {
            for ((out, packed), &scale) in self
                .groups
                .chunks_exact_mut(3 * padded)
                .zip(cand.group_sums.chunks_exact(3 * stored))
                .zip(&cand.scales)
            {
                for (out, packed) in out
                    .chunks_exact_mut(padded)
                    .zip(packed.chunks_exact(stored))
                {
                    let (values, padding) = out.split_at_mut(stored);
                    for (o, &q) in values.iter_mut().zip(packed) {
                        *o = f32::from(q) * scale;
                    }
                    padding.fill(0.0);
                }
            }
        }
    }
}

/// Minimum of eq. (11) between one query descriptor and all descriptors of `cand`
/// (`+∞` if `cand` is empty), exactly, pruning with [`group_lower_bound`]: the bound of every
/// candidate descriptor is computed first (about a third of the cost of eq. 11), the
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
    let groups = 3 * cand.padded_groups();
    let PruneScratch {
        vectors,
        norms,
        groups: group_sums,
        bounds,
    } = scratch;
    bounds.clear();
    let mut first = 0;
    for (j, (cg, &scale)) in group_sums
        .chunks_exact(groups)
        .zip(&cand.scales)
        .enumerate()
    {
        let lb = group_lower_bound(q.groups, cg, scale) * LOWER_BOUND_SLACK;
        if lb < bounds.get(first).copied().unwrap_or(f32::INFINITY) {
            first = j;
        }
        bounds.push(lb);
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
