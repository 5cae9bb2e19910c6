//! Step 3 of the pipeline, eq. (11): the distance between two shape contexts
//! ([`descriptor_distance`]) and the matrix of them between two point sets
//! ([`cost_matrix_into`]), the cost that the bipartite matching of eq. (12) minimises.

use super::ShapeContexts;
use super::pruning::GroupBounds;
use crate::simd::avx2_dispatch;
use crate::{Result, VisionError};

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Work (descriptor pairs × bins) from which [`cost_matrix_into`] goes parallel.
#[cfg(feature = "rayon")]
const PAR_MIN_COST_WORK: usize = 1 << 18;

/// Lanes of the distance kernel's accumulators.
const LANES: usize = 8;

/// Eq. (11) between two descriptors given as interleaved bin vectors and their bin norms:
/// `½ Σ_k ‖a_k − b_k‖² / (‖a_k‖ + ‖b_k‖)`. The denominator gets `f32::MIN_POSITIVE` added, which
/// turns the 0/0 of two empty bins into 0 and changes no other term (any non-empty bin has a
/// norm far above 1e-31). Exactly symmetric in its two descriptors (same operations in the
/// same order). Written as plain loops over fixed-size chunks so that it vectorises.
#[inline(always)]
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
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return Ok(());
    }
    out.resize(n * m, 0.0);
    #[cfg(feature = "rayon")]
    if n * m * a.bins() >= PAR_MIN_COST_WORK {
        out.par_chunks_mut(m)
            .enumerate()
            .for_each(|(i, row)| cost_row(a, b, i, row));
        return Ok(());
    }
    for (i, row) in out.chunks_exact_mut(m).enumerate() {
        cost_row(a, b, i, row);
    }
    Ok(())
}

/// [`cost_matrix_into`]'s matrix scaled by `scale` (> 0) and capped at `cap`:
/// `out[i * b.len() + j] = min(scale · d(a_i, b_j), cap)`, the values `min` would give, with
/// eq. (11) evaluated only for the pairs whose lower bound from the group sums
/// ([`GroupBounds`], of `b` into `b_groups`) stays under the cap. This is what an assignment
/// with outliers ([`crate::match_with_outliers`]) reads, where every cost at or above twice
/// the outlier cost stands for "both unmatched". Rows are split over rayon as in
/// [`cost_matrix_into`].
///
/// # Errors
/// As [`cost_matrix_into`].
pub(crate) fn capped_cost_matrix_into(
    a: &ShapeContexts,
    b: &ShapeContexts,
    scale: f64,
    cap: f64,
    b_groups: &mut GroupBounds,
    out: &mut Vec<f64>,
) -> Result<()> {
    out.clear();
    a.check_compatible(b, "shape context bins")?;
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return Ok(());
    }
    out.resize(n * m, 0.0);
    b_groups.fill_exact(b);
    let b_groups = &*b_groups;
    #[cfg(feature = "rayon")]
    if n * m * a.bins() >= PAR_MIN_COST_WORK {
        out.par_chunks_mut(m)
            .enumerate()
            .for_each_init(Vec::new, |bounds, (i, row)| {
                capped_cost_row(a, b, b_groups, i, scale, cap, bounds, row)
            });
        return Ok(());
    }
    let mut bounds = Vec::new();
    for (i, row) in out.chunks_exact_mut(m).enumerate() {
        capped_cost_row(a, b, b_groups, i, scale, cap, &mut bounds, row);
    }
    Ok(())
}

/// Row `i` of [`capped_cost_matrix_into`]'s matrix (`bounds`: a buffer).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn capped_cost_row_kernel(
    a: &ShapeContexts,
    b: &ShapeContexts,
    b_groups: &GroupBounds,
    i: usize,
    scale: f64,
    cap: f64,
    bounds: &mut Vec<f32>,
    row: &mut [f64],
) {
    let bins = a.bins();
    let ad = &a.data[i * 2 * bins..(i + 1) * 2 * bins];
    let an = &a.norms[i * bins..(i + 1) * bins];
    b_groups.bounds_into(a.group_norms_of(i), a.padded_groups(), bounds);
    for (((o, bd), bn), &bound) in row
        .iter_mut()
        .zip(b.data.chunks_exact(2 * bins))
        .zip(b.norms.chunks_exact(bins))
        .zip(bounds.iter())
    {
        // d ≥ bound, and multiplying by `scale` keeps the order, so a bound at the cap
        // means the capped distance is the cap.
        *o = if f64::from(bound) * scale >= cap {
            cap
        } else {
            (f64::from(descriptor_cost(ad, an, bd, bn)) * scale).min(cap)
        };
    }
}

avx2_dispatch! {
    /// [`capped_cost_row_kernel`], with AVX2 where the CPU has it.
    #[allow(clippy::too_many_arguments)]
    fn capped_cost_row(
        a: &ShapeContexts,
        b: &ShapeContexts,
        b_groups: &GroupBounds,
        i: usize,
        scale: f64,
        cap: f64,
        bounds: &mut Vec<f32>,
        row: &mut [f64],
    ) = capped_cost_row_kernel;
}

/// Row `i` of [`cost_matrix_into`]'s matrix: `row[j] = d(a_i, b_j)`.
#[inline(always)]
fn cost_row_kernel(a: &ShapeContexts, b: &ShapeContexts, i: usize, row: &mut [f64]) {
    let bins = a.bins();
    let ad = &a.data[i * 2 * bins..(i + 1) * 2 * bins];
    let an = &a.norms[i * bins..(i + 1) * bins];
    for ((o, bd), bn) in row
        .iter_mut()
        .zip(b.data.chunks_exact(2 * bins))
        .zip(b.norms.chunks_exact(bins))
    {
        *o = f64::from(descriptor_cost(ad, an, bd, bn));
    }
}

avx2_dispatch! {
    /// [`cost_row_kernel`], with AVX2 where the CPU has it.
    fn cost_row(a: &ShapeContexts, b: &ShapeContexts, i: usize, row: &mut [f64]) = cost_row_kernel;
}

#[cfg(test)]
mod tests {
    use super::*;

    avx2_dispatch! {
        fn dispatched_cost(a: &[f32], an: &[f32], b: &[f32], bn: &[f32]) -> f32 = descriptor_cost;
    }

    /// The capped matrix is the full one, scaled and capped, to the bit: on shapes whose
    /// descriptors are near and far, with caps that leave every pair, some or none under them.
    #[test]
    fn the_capped_matrix_is_the_full_one_capped() {
        use crate::{EdgePoint, ShapeContextParams, ShapeContextScratch};
        let shape = |phase: f32, squash: f32| -> Vec<EdgePoint> {
            (0..80)
                .map(|i| {
                    let t = i as f32 / 80.0 * std::f32::consts::TAU + phase;
                    let r = 40.0 + 12.0 * (3.0 * t).sin();
                    EdgePoint {
                        x_px: r * t.cos(),
                        y_px: squash * r * t.sin(),
                        tangent_x: -t.sin(),
                        tangent_y: t.cos(),
                    }
                })
                .collect()
        };
        let params = ShapeContextParams::default();
        let mut scratch = ShapeContextScratch::default();
        let (mut a, mut b) = (ShapeContexts::new(), ShapeContexts::new());
        ShapeContexts::compute_into(&shape(0.0, 1.0), &params, &mut scratch, &mut a).unwrap();
        ShapeContexts::compute_into(&shape(0.3, 1.6), &params, &mut scratch, &mut b).unwrap();
        let mut full = Vec::new();
        cost_matrix_into(&a, &b, &mut full).unwrap();
        let scale = 1.0 / 79.0;
        for cap in [0.0, 0.05, 0.3, 1.0, f64::INFINITY] {
            let (mut capped, mut groups) = (Vec::new(), GroupBounds::default());
            capped_cost_matrix_into(&a, &b, scale, cap, &mut groups, &mut capped).unwrap();
            assert_eq!(capped.len(), full.len());
            for (c, f) in capped.iter().zip(&full) {
                assert_eq!(c.to_bits(), (f * scale).min(cap).to_bits(), "cap {cap}");
            }
        }
    }

    /// The AVX2 build of eq. (11) gives the baseline build's bits (no fused multiply-add, the
    /// same operations in the same order), on bin counts that are and are not a multiple of
    /// the kernel's lanes, with empty bins.
    #[test]
    fn the_avx2_build_gives_the_baseline_bits() {
        let mut state = 7u64;
        let mut uniform = || {
            state = ecpf_core::rng::splitmix64(state);
            (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        for bins in [1, 8, 60, 61] {
            for _ in 0..50 {
                let mut vectors = |empty: f32| -> (Vec<f32>, Vec<f32>) {
                    let v: Vec<f32> = (0..2 * bins)
                        .map(|_| uniform())
                        .collect::<Vec<_>>()
                        .chunks_exact(2)
                        .flat_map(|p| {
                            if p[0] < empty {
                                [0.0, 0.0]
                            } else {
                                [p[0], p[1]]
                            }
                        })
                        .collect();
                    let n = v.chunks_exact(2).map(|p| p[0].hypot(p[1])).collect();
                    (v, n)
                };
                let ((a, an), (b, bn)) = (vectors(-0.3), vectors(-0.2));
                let (plain, wide) = (
                    descriptor_cost(&a, &an, &b, &bn),
                    dispatched_cost(&a, &an, &b, &bn),
                );
                assert_eq!(plain.to_bits(), wide.to_bits(), "bins {bins}");
            }
        }
    }
}
