//! Shapemes: vector-quantised shape contexts for a cheap first ranking of many exemplars
//! (Mori, Belongie & Malik, "Efficient shape matching using shape contexts", PAMI 2005, §4).
//!
//! A codebook of `k` *shapemes* (prototype descriptors) is learned from the descriptors of an
//! exemplar set by k-means under the eq. (11) distance: k-means++ seeding from a fixed seed,
//! then Lloyd iterations whose centres are the mean bin vectors of their members. A shape is
//! then summarised by the histogram of its descriptors' nearest shapemes, and two shapes are
//! compared by the χ² distance of their histograms: `O(k)` per exemplar, against
//! `O(r · n)` descriptor comparisons for the representative shape contexts of
//! [`crate::shortlist`]. [`crate::ExemplarMatcher`] uses it to cut thousands of exemplars to a
//! few dozen before the exact representative-shape-context ranking.
//!
//! Deterministic: the same descriptors and settings give the same codebook, with or without
//! rayon (every descriptor is assigned independently; sums run in index order).

use crate::shape_context::{
    GroupBounds, PackedShapeContexts, ShapeContexts, bin_layout_mismatch, descriptor_cost,
    group_layout, group_sums_into,
};
use crate::simd::avx2_dispatch;
use crate::{Result, VisionError};

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Most descriptors used to train a codebook; larger sets are subsampled with a fixed stride.
pub const MAX_TRAINING_DESCRIPTORS: usize = 20_000;

/// Lloyd iterations of the training (fewer when no assignment changes).
const LLOYD_ITERATIONS: usize = 12;

/// A learned codebook of shapemes.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapemeCodebook {
    bins: usize,
    radial_bins: usize,
    angular_bins: usize,
    /// `k × bins × 2` interleaved bin vectors.
    centers: Vec<f32>,
    /// `k × bins` bin norms of the centres.
    norms: Vec<f32>,
    /// The centres' sums per (ring, angular group): with a descriptor's own, they give the
    /// lower bounds of eq. (11) that prune the search for its nearest centre (exactly, as in
    /// [`crate::shortlist`]).
    bounds: GroupBounds,
}

/// Descriptors given as contiguous bin vectors, bin norms and group sums (in the planar
/// layout of [`group_sums_into`]).
#[derive(Clone, Copy)]
struct Descriptors<'a> {
    bins: usize,
    /// Groups per descriptor, and the length of each planar block of their sums.
    groups_stride: (usize, usize),
    data: &'a [f32],
    norms: &'a [f32],
    groups: &'a [f32],
}

impl<'a> Descriptors<'a> {
    /// Descriptor `i`'s bin vectors, bin norms and group sums.
    #[inline(always)]
    fn get(&self, i: usize) -> (&'a [f32], &'a [f32], &'a [f32]) {
        let (b, g) = (self.bins, 3 * self.groups_stride.1);
        (
            &self.data[i * 2 * b..(i + 1) * 2 * b],
            &self.norms[i * b..(i + 1) * b],
            &self.groups[i * g..(i + 1) * g],
        )
    }
}

impl ShapemeCodebook {
    /// Learns `k` shapemes from every descriptor of `sets` (at most
    /// [`MAX_TRAINING_DESCRIPTORS`] of them, taken with an even stride). `seed` fixes the
    /// k-means++ seeding. Fewer distinct descriptors than `k` give a smaller codebook.
    ///
    /// # Errors
    /// * [`VisionError::InvalidParameter`] if `k` is 0;
    /// * [`VisionError::Empty`] if `sets` hold no descriptor;
    /// * [`VisionError::DimensionMismatch`] if the sets use different bin layouts.
    pub fn train(sets: &[PackedShapeContexts], k: usize, seed: u64) -> Result<Self> {
        if k == 0 {
            return Err(VisionError::InvalidParameter {
                name: "shapemes",
                value: k.to_string(),
                expected: "at least 1",
            });
        }
        let Some(first) = sets.iter().find(|s| !s.is_empty()) else {
            return Err(VisionError::Empty {
                what: "descriptors to learn shapemes from",
            });
        };
        if let Some(s) = sets.iter().find(|s| {
            !s.is_empty()
                && (s.radial_bins() != first.radial_bins()
                    || s.angular_bins() != first.angular_bins())
        }) {
            return Err(bin_layout_mismatch(
                "exemplar shape context bins",
                (first.radial_bins(), first.angular_bins()),
                (s.radial_bins(), s.angular_bins()),
            ));
        }
        let bins = first.bins();
        let total: usize = sets.iter().map(|s| s.len()).sum();
        let stride = total.div_ceil(MAX_TRAINING_DESCRIPTORS).max(1);
        // The training descriptors: (vectors, norms) of every `stride`-th one.
        let taken = total.div_ceil(stride);
        let mut data = Vec::with_capacity(taken * 2 * bins);
        let mut norms = Vec::with_capacity(taken * bins);
        let mut flat = 0usize;
        let mut unpacked = ShapeContexts::new();
        for s in sets {
            if flat.div_ceil(stride) * stride >= flat + s.len() {
                flat += s.len();
                continue; // no descriptor of this set is taken
            }
            s.unpack_into(&mut unpacked);
            for i in 0..unpacked.len() {
                if flat.is_multiple_of(stride)
                    && let (Some(d), Some(n)) = (unpacked.descriptor(i), unpacked.bin_norms(i))
                {
                    data.extend_from_slice(d);
                    norms.extend_from_slice(n);
                }
                flat += 1;
            }
        }
        let count = norms.len() / bins.max(1);
        let mut book = Self {
            bins,
            radial_bins: first.radial_bins(),
            angular_bins: first.angular_bins(),
            centers: Vec::new(),
            norms: Vec::new(),
            bounds: GroupBounds::default(),
        };
        if bins == 0 {
            return Ok(book);
        }
        let mut groups = Vec::new();
        group_sums_into(
            &data,
            &norms,
            book.radial_bins,
            book.angular_bins,
            &mut groups,
        );
        let training = book.descriptors(&data, &norms, &groups);
        book.seed_plus_plus(&training, count, k, seed);
        book.refresh_bounds();
        let mut assigned = vec![usize::MAX; count];
        for _ in 0..LLOYD_ITERATIONS {
            let next = book.assign_all(&training, count);
            if next == assigned {
                break;
            }
            assigned = next;
            book.update_centers(&data, &assigned);
        }
        Ok(book)
    }

    /// Number of shapemes.
    pub fn len(&self) -> usize {
        self.norms.len() / self.bins.max(1)
    }

    /// True when the codebook has no shapeme.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Descriptors of this codebook's bin layout.
    fn descriptors<'a>(
        &self,
        data: &'a [f32],
        norms: &'a [f32],
        groups: &'a [f32],
    ) -> Descriptors<'a> {
        Descriptors {
            bins: self.bins,
            groups_stride: group_layout(self.radial_bins, self.angular_bins),
            data,
            norms,
            groups,
        }
    }

    /// Nearest shapeme (eq. 11; ties to the lower index) of each of `count` descriptors.
    fn assign_all(&self, descriptors: &Descriptors<'_>, count: usize) -> Vec<usize> {
        let centers = self.descriptors(&self.centers, &self.norms, &[]);
        let one = |bounds: &mut Vec<f32>, i: usize| {
            let (data, norms, groups) = descriptors.get(i);
            nearest_center(&centers, &self.bounds, data, norms, groups, bounds)
        };
        #[cfg(feature = "rayon")]
        let out = (0..count).into_par_iter().map_init(Vec::new, one).collect();
        #[cfg(not(feature = "rayon"))]
        let out = {
            let mut bounds = Vec::new();
            (0..count).map(|i| one(&mut bounds, i)).collect()
        };
        out
    }

    /// k-means++ seeding: the first centre and each next one drawn with probability
    /// proportional to the distance to the nearest centre so far, from a SplitMix64 stream.
    /// A descriptor is compared with a new centre only where the lower bound of eq. (11) is
    /// below its distance to the nearest centre so far, which gives the same draws.
    fn seed_plus_plus(&mut self, training: &Descriptors<'_>, count: usize, k: usize, seed: u64) {
        let mut draw = seed;
        let mut uniform = || {
            draw = ecpf_core::rng::splitmix64(draw);
            (draw >> 11) as f64 / (1u64 << 53) as f64
        };
        let push = |book: &mut Self, i: usize| {
            let (data, norms, _) = training.get(i);
            book.centers.extend_from_slice(data);
            book.norms.extend_from_slice(norms);
        };
        // The bounds of every training descriptor against the newest centre.
        let (groups, stride) = training.groups_stride;
        let mut all = GroupBounds::default();
        all.fill_planar(training.groups, count, groups, stride);
        let mut bounds = Vec::new();
        let first = ((uniform() * count as f64) as usize).min(count - 1);
        push(self, first);
        let mut last = first;
        let mut nearest_d = vec![f32::INFINITY; count];
        for _ in 1..k {
            let (cd, cn) = {
                let c = self.len() - 1;
                let b = self.bins;
                (
                    &self.centers[c * 2 * b..(c + 1) * 2 * b],
                    &self.norms[c * b..(c + 1) * b],
                )
            };
            all.bounds_into(training.get(last).2, stride, &mut bounds);
            for (i, (d, &lb)) in nearest_d.iter_mut().zip(&bounds).enumerate() {
                if lb >= *d {
                    continue; // the new centre is no nearer
                }
                let (data, norms, _) = training.get(i);
                let e = descriptor_cost(data, norms, cd, cn);
                if e < *d {
                    *d = e;
                }
            }
            let total: f64 = nearest_d.iter().map(|&d| f64::from(d)).sum();
            if total.is_nan() || total <= 0.0 {
                break; // every descriptor coincides with a centre
            }
            let mut target = uniform() * total;
            let mut pick = count - 1;
            for (i, &d) in nearest_d.iter().enumerate() {
                target -= f64::from(d);
                if target <= 0.0 && d > 0.0 {
                    pick = i;
                    break;
                }
            }
            push(self, pick);
            last = pick;
        }
    }

    /// Recomputes the centres' group sums for the bounds of the nearest-centre search.
    fn refresh_bounds(&mut self) {
        let mut planar = Vec::new();
        group_sums_into(
            &self.centers,
            &self.norms,
            self.radial_bins,
            self.angular_bins,
            &mut planar,
        );
        let (groups, stride) = group_layout(self.radial_bins, self.angular_bins);
        self.bounds.fill_planar(&planar, self.len(), groups, stride);
    }

    /// Moves every centre to the mean bin vectors of its members (empty clusters stay).
    fn update_centers(&mut self, data: &[f32], assigned: &[usize]) {
        let b2 = 2 * self.bins;
        let k = self.len();
        let mut sums = vec![0.0f64; k * b2];
        let mut counts = vec![0usize; k];
        for (i, &c) in assigned.iter().enumerate() {
            counts[c] += 1;
            for (s, &v) in sums[c * b2..(c + 1) * b2]
                .iter_mut()
                .zip(&data[i * b2..(i + 1) * b2])
            {
                *s += f64::from(v);
            }
        }
        for c in 0..k {
            if counts[c] == 0 {
                continue;
            }
            let inv = 1.0 / counts[c] as f64;
            for (dst, &s) in self.centers[c * b2..(c + 1) * b2]
                .iter_mut()
                .zip(&sums[c * b2..(c + 1) * b2])
            {
                *dst = (s * inv) as f32;
            }
            for j in 0..self.bins {
                let (x, y) = (
                    self.centers[c * b2 + 2 * j],
                    self.centers[c * b2 + 2 * j + 1],
                );
                self.norms[c * self.bins + j] = (x * x + y * y).sqrt();
            }
        }
        self.refresh_bounds();
    }

    /// The shapeme histogram of `contexts` into `out` (`len()` entries summing to 1; all zero
    /// for an empty set).
    ///
    /// # Errors
    /// [`VisionError::DimensionMismatch`] if `contexts` use another bin layout than the codebook.
    pub fn histogram_into(&self, contexts: &ShapeContexts, out: &mut Vec<f32>) -> Result<()> {
        out.clear();
        out.resize(self.len(), 0.0);
        if contexts.is_empty() || self.is_empty() {
            return Ok(());
        }
        if contexts.radial_bins() != self.radial_bins
            || contexts.angular_bins() != self.angular_bins
        {
            return Err(VisionError::DimensionMismatch {
                what: "shape context bins against the shapeme codebook",
                expected: format!("{}x{}", self.radial_bins, self.angular_bins),
                got: format!("{}x{}", contexts.radial_bins(), contexts.angular_bins()),
            });
        }
        // Counts first (integers, so the order of the parallel assignment does not matter),
        // then one division each.
        let descriptors =
            self.descriptors(contexts.data(), contexts.norms(), contexts.group_norms());
        let nearest = self.assign_all(&descriptors, contexts.len());
        let mut counts = vec![0u32; self.len()];
        for c in nearest {
            counts[c] += 1;
        }
        let n = contexts.len() as f32;
        for (o, &c) in out.iter_mut().zip(&counts) {
            *o = c as f32 / n;
        }
        Ok(())
    }
}

/// The index of the centre (of `centers`, whose group sums are `center_bounds`) nearest by
/// eq. (11) to the descriptor `data`, `norms` (planar group sums `groups`); ties go to the
/// lower index. The lower bound of every centre is computed first (into `bounds`), the centre
/// with the least bound is compared first, and the others only where their bound does not
/// exceed the nearest distance so far: the same index as comparing every centre, for less
/// than half the work.
#[inline(always)]
fn nearest_center_kernel(
    centers: &Descriptors<'_>,
    center_bounds: &GroupBounds,
    data: &[f32],
    norms: &[f32],
    groups: &[f32],
    bounds: &mut Vec<f32>,
) -> usize {
    center_bounds.bounds_into(groups, centers.groups_stride.1, bounds);
    let Some(first) = (0..bounds.len()).min_by(|&a, &b| bounds[a].total_cmp(&bounds[b])) else {
        return 0;
    };
    let cost = |c: usize| {
        let (cd, cn) = (
            &centers.data[c * 2 * centers.bins..(c + 1) * 2 * centers.bins],
            &centers.norms[c * centers.bins..(c + 1) * centers.bins],
        );
        descriptor_cost(data, norms, cd, cn)
    };
    let mut best = (f32::INFINITY, 0);
    let d = cost(first);
    if d < best.0 {
        best = (d, first);
    }
    for (c, &lb) in bounds.iter().enumerate() {
        if c == first || lb > best.0 {
            continue;
        }
        let d = cost(c);
        if d < best.0 || (d == best.0 && c < best.1) {
            best = (d, c);
        }
    }
    best.1
}

avx2_dispatch! {
    /// [`nearest_center_kernel`], with AVX2 where the CPU has it.
    fn nearest_center(
        centers: &Descriptors<'_>,
        center_bounds: &GroupBounds,
        data: &[f32],
        norms: &[f32],
        groups: &[f32],
        bounds: &mut Vec<f32>,
    ) -> usize = nearest_center_kernel;
}

/// The χ² distance `½ Σ (a − b)² / (a + b)` of two histograms of equal length (0/0 terms
/// count 0). In `[0, 1]` for histograms that sum to 1.
pub fn chi_squared(a: &[f32], b: &[f32]) -> f32 {
    let mut s = 0.0f32;
    for (&x, &y) in a.iter().zip(b) {
        let d = x - y;
        s += d * d / (x + y + f32::MIN_POSITIVE);
    }
    0.5 * s
}
