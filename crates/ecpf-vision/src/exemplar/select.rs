//! Which candidates of a build become exemplars ([`select_views`]).
//!
//!
//! [`select_views`] keeps [`SelectionParams::target`] candidates by k-medoids within each
//! heading of the grid (each heading keeps its share of the target, in proportion to its
//! candidates): a seeded k-medoids++ start, then Voronoi iteration (each kept candidate replaced
//! by the member of its cell nearest the cell's mean, every candidate reassigned) until nothing
//! moves or [`SelectionParams::refine_passes`] passes. Minimising the summed offset puts the
//! exemplars where the training poses are dense, as frames drawn from the same motions would
//! be; a farthest-point choice, which bounds the worst offset instead, spent the set on rare
//! poses and lost accuracy on walking (see `docs/EXPERIMENTS.md`). No matrix of pairwise
//! distances is kept: time is `O(N · target / headings)` per pass and memory `O(N)` for `N`
//! candidates. It is deterministic, and the same with or without rayon.

use ecpf_core::{JOINT_COUNT, Real};

use super::build::VIEW_DESCRIPTOR_LEN;
use crate::error::{Result, VisionError};
use crate::progress::{Progress, check_cancelled};

/// How [`select_views`] chooses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectionParams {
    /// Candidates kept (all when there are fewer).
    pub target: usize,
    /// Weight of the joints' depth offsets in the view descriptor relative to their image
    /// offsets.
    pub depth_weight: Real,
    /// Most passes of Voronoi iteration after the k-medoids++ start.
    pub refine_passes: usize,
    /// Seed of the k-medoids++ start.
    pub seed: u64,
}

#[inline]
pub(super) fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 3];
    for (x, y) in a.chunks_exact(3).zip(b.chunks_exact(3)) {
        for l in 0..3 {
            let d = x[l] - y[l];
            acc[l] += d * d;
        }
    }
    acc[0] + acc[1] + acc[2]
}

/// What [`select_views`] chose.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The kept candidates, ascending.
    pub chosen: Vec<usize>,
    /// Root-mean-square joint offset from a candidate to its nearest kept one of its stratum,
    /// averaged over the candidates, m (reference stature).
    pub mean_offset_m: Real,
    /// The largest such offset, m.
    pub max_offset_m: Real,
    /// Passes of Voronoi iteration run, summed over the strata.
    pub passes: usize,
}

/// Index of the largest value (the lowest index among equals).
fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    best
}

/// SplitMix64: the seeded stream of the k-medoids++ start.
struct SplitMix(u64);

impl SplitMix {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn row(descriptors: &[f32], i: usize) -> &[f32] {
    &descriptors[i * VIEW_DESCRIPTOR_LEN..(i + 1) * VIEW_DESCRIPTOR_LEN]
}

/// What [`k_medoids`] chose in one stratum.
struct StratumChoice {
    /// The medoids, as indices into the descriptors.
    medoids: Vec<usize>,
    /// Each member's squared distance to its nearest medoid.
    best: Vec<f32>,
    /// Passes of Voronoi iteration run.
    passes: usize,
}

/// Weighted k-medoids of the candidates `members` (indices into `descriptors` and `weights`)
/// with `k` medoids: k-medoids++ start (each next medoid drawn with probability proportional
/// to its weight times the squared distance to the nearest one so far), then Voronoi iteration
/// (each medoid replaced by the member of its cell nearest the cell's weighted mean, every
/// member reassigned) until nothing moves or `passes` passes.
fn k_medoids(
    descriptors: &[f32],
    weights: &[f32],
    members: &[usize],
    k: usize,
    passes: usize,
    rng: &mut SplitMix,
) -> StratumChoice {
    let n = members.len();
    let k = k.min(n);
    let mut best = vec![f32::INFINITY; n];
    let mut owner = vec![0usize; n];
    if k == 0 {
        return StratumChoice {
            medoids: Vec::new(),
            best,
            passes: 0,
        };
    }
    let absorb = |m: usize, slot: usize, best: &mut [f32], owner: &mut [usize]| {
        let c = row(descriptors, members[m]);
        for (i, (b, o)) in best.iter_mut().zip(owner.iter_mut()).enumerate() {
            let v = squared_distance(row(descriptors, members[i]), c);
            if v < *b {
                *b = v;
                *o = slot;
            }
        }
    };
    let first = (rng.next_u64() % n as u64) as usize;
    let mut medoids = vec![first];
    absorb(first, 0, &mut best, &mut owner);
    let weight = |i: usize| f64::from(weights[members[i]]);
    while medoids.len() < k {
        let total: f64 = best
            .iter()
            .enumerate()
            .map(|(i, &b)| weight(i) * f64::from(b))
            .sum();
        if total <= 0.0 {
            break;
        }
        let mut u = rng.unit() * total;
        let mut pick = n - 1;
        for (i, &b) in best.iter().enumerate() {
            u -= weight(i) * f64::from(b);
            if u < 0.0 {
                pick = i;
                break;
            }
        }
        if best[pick] <= 0.0 {
            // Rounding landed on a member that is already a medoid: take the farthest one.
            pick = argmax(&best);
        }
        let slot = medoids.len();
        medoids.push(pick);
        absorb(pick, slot, &mut best, &mut owner);
    }
    let mut run = 0;
    while run < passes {
        run += 1;
        // Each cell's mean, then the member nearest it.
        let kk = medoids.len();
        let mut sums = vec![0.0f64; kk * VIEW_DESCRIPTOR_LEN];
        let mut mass = vec![0.0f64; kk];
        for (i, &o) in owner.iter().enumerate() {
            let w = weight(i);
            mass[o] += w;
            for (s, &v) in sums[o * VIEW_DESCRIPTOR_LEN..(o + 1) * VIEW_DESCRIPTOR_LEN]
                .iter_mut()
                .zip(row(descriptors, members[i]))
            {
                *s += w * f64::from(v);
            }
        }
        let means: Vec<f32> = sums
            .chunks_exact(VIEW_DESCRIPTOR_LEN)
            .zip(&mass)
            .flat_map(|(s, &m)| s.iter().map(move |v| (v / m.max(f64::MIN_POSITIVE)) as f32))
            .collect();
        let mut nearest = vec![(f32::INFINITY, usize::MAX); kk];
        for (i, &o) in owner.iter().enumerate() {
            let v = squared_distance(
                row(descriptors, members[i]),
                &means[o * VIEW_DESCRIPTOR_LEN..(o + 1) * VIEW_DESCRIPTOR_LEN],
            );
            if v < nearest[o].0 {
                nearest[o] = (v, i);
            }
        }
        let mut moved = false;
        for (m, &(_, i)) in medoids.iter_mut().zip(&nearest) {
            if i != usize::MAX && i != *m {
                *m = i;
                moved = true;
            }
        }
        if !moved {
            break;
        }
        best.fill(f32::INFINITY);
        for (slot, &m) in medoids.iter().enumerate() {
            absorb(m, slot, &mut best, &mut owner);
        }
    }
    StratumChoice {
        medoids: medoids.iter().map(|&m| members[m]).collect(),
        best,
        passes: run,
    }
}

/// Splits `target` over strata of `sizes` in proportion (largest remainders first, ties to
/// the lower stratum).
fn apportion(target: usize, sizes: &[usize]) -> Vec<usize> {
    let total: usize = sizes.iter().sum();
    if total == 0 {
        return vec![0; sizes.len()];
    }
    let target = target.min(total);
    let exact: Vec<f64> = sizes
        .iter()
        .map(|&s| target as f64 * s as f64 / total as f64)
        .collect();
    let mut share: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by(|&a, &b| {
        let (fa, fb) = (exact[a] - exact[a].floor(), exact[b] - exact[b].floor());
        fb.total_cmp(&fa).then(a.cmp(&b))
    });
    let mut left = target - share.iter().sum::<usize>();
    while left > 0 {
        let before = left;
        for &i in &order {
            if left > 0 && share[i] < sizes[i] {
                share[i] += 1;
                left -= 1;
            }
        }
        if left == before {
            break;
        }
    }
    share
}

/// Chooses `params.target` of the candidates described by `descriptors`
/// ([`VIEW_DESCRIPTOR_LEN`] floats each): k-medoids within each stratum (`stratum[i]` is
/// candidate `i`'s, e.g. its heading), each stratum keeping its share of the target (see the
/// [module docs](self)). `progress` counts the strata done and may stop the work between
/// them.
pub fn select_views(
    descriptors: &[f32],
    stratum: &[usize],
    weights: &[f32],
    params: &SelectionParams,
    progress: &dyn Progress,
) -> Result<Selection> {
    let n = descriptors.len() / VIEW_DESCRIPTOR_LEN;
    if n == 0
        || !descriptors.len().is_multiple_of(VIEW_DESCRIPTOR_LEN)
        || stratum.len() != n
        || weights.len() != n
    {
        return Err(VisionError::DimensionMismatch {
            what: "view descriptors, strata and weights",
            expected: "one stratum and one weight per descriptor, at least one descriptor"
                .to_string(),
            got: format!(
                "{} floats, {} strata, {} weights",
                descriptors.len(),
                stratum.len(),
                weights.len()
            ),
        });
    }
    if let Some(i) = weights.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(VisionError::NonFinite {
            what: "candidate weights (finite, >= 0)",
            index: i,
        });
    }
    if let Some(i) = descriptors.iter().position(|v| !v.is_finite()) {
        return Err(VisionError::NonFinite {
            what: "view descriptors",
            index: i,
        });
    }
    let strata = stratum.iter().copied().max().unwrap_or(0) + 1;
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); strata];
    for (i, &s) in stratum.iter().enumerate() {
        members[s].push(i);
    }
    let sizes: Vec<usize> = members.iter().map(Vec::len).collect();
    let shares = apportion(params.target.max(1), &sizes);
    let one = |s: usize| -> Result<StratumChoice> {
        check_cancelled(progress)?;
        let mut rng = SplitMix(params.seed ^ (s as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
        let out = k_medoids(
            descriptors,
            weights,
            &members[s],
            shares[s],
            params.refine_passes,
            &mut rng,
        );
        progress.advance(1);
        Ok(out)
    };
    #[cfg(feature = "rayon")]
    let results: Vec<Result<StratumChoice>> = {
        use rayon::prelude::*;
        (0..strata).into_par_iter().map(one).collect()
    };
    #[cfg(not(feature = "rayon"))]
    let results: Vec<Result<StratumChoice>> = (0..strata).map(one).collect();
    let mut chosen = Vec::with_capacity(params.target);
    let mut offsets = Vec::with_capacity(n);
    let mut passes = 0;
    let scale = 1.0 / (JOINT_COUNT as Real).sqrt();
    for result in results {
        let choice = result?;
        chosen.extend(choice.medoids);
        offsets.extend(
            choice
                .best
                .iter()
                .filter(|b| b.is_finite())
                .map(|&b| Real::from(b.max(0.0)).sqrt() * scale),
        );
        passes += choice.passes;
    }
    chosen.sort_unstable();
    let mean_offset_m = offsets.iter().sum::<Real>() / offsets.len().max(1) as Real;
    let max_offset_m = offsets.iter().copied().fold(0.0, Real::max);
    Ok(Selection {
        chosen,
        mean_offset_m,
        max_offset_m,
        passes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selection_covers_each_stratum_in_proportion() {
        // Points on a line at 0, 1, ..., 9 (stratum 0) and 100, ..., 104 (stratum 1).
        let xs: Vec<f32> = (0..10)
            .map(|i| i as f32)
            .chain((100..105).map(|i| i as f32))
            .collect();
        let mut d = vec![0.0f32; xs.len() * VIEW_DESCRIPTOR_LEN];
        for (i, &x) in xs.iter().enumerate() {
            d[i * VIEW_DESCRIPTOR_LEN] = x;
        }
        let strata: Vec<usize> = (0..xs.len()).map(|i| usize::from(i >= 10)).collect();
        let params = SelectionParams {
            target: 6,
            depth_weight: 0.5,
            refine_passes: 20,
            seed: 3,
        };
        let s = select_views(
            &d,
            &strata,
            &vec![1.0; strata.len()],
            &params,
            &crate::progress::Silent,
        )
        .unwrap();
        assert_eq!(s.chosen.len(), 6);
        assert_eq!(
            s.chosen.iter().filter(|&&i| i < 10).count(),
            4,
            "{:?}",
            s.chosen
        );
        // Four medoids of ten evenly spaced points leave no point more than 1.5 away.
        assert!(s.max_offset_m <= 1.5 / 15f64.sqrt() + 1e-9, "{s:?}");
        let again = select_views(
            &d,
            &strata,
            &vec![1.0; strata.len()],
            &params,
            &crate::progress::Silent,
        )
        .unwrap();
        assert_eq!(s, again);
        // Identical candidates are kept once.
        let same = vec![1.0f32; 5 * VIEW_DESCRIPTOR_LEN];
        let s = select_views(&same, &[0; 5], &[1.0; 5], &params, &crate::progress::Silent).unwrap();
        assert_eq!(s.chosen.len(), 1);
        assert_eq!(apportion(7, &[10, 0, 4]), vec![5, 0, 2]);
        assert_eq!(apportion(100, &[3, 2]), vec![3, 2]);
    }
}
