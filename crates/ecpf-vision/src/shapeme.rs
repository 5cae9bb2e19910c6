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
    PackedShapeContexts, ShapeContexts, bin_layout_mismatch, descriptor_cost,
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
        };
        if bins == 0 {
            return Ok(book);
        }
        book.seed_plus_plus(&data, &norms, count, k, seed);
        let mut assigned = vec![usize::MAX; count];
        for _ in 0..LLOYD_ITERATIONS {
            let next = book.assign_all(&data, &norms, count);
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

    /// The shapeme nearest (eq. 11) to a descriptor given as bin vectors and bin norms (ties
    /// go to the lower index).
    fn nearest(&self, data: &[f32], norms: &[f32]) -> usize {
        nearest_center(&self.centers, &self.norms, self.bins, data, norms)
    }

    /// Nearest shapeme of each of `count` descriptors.
    fn assign_all(&self, data: &[f32], norms: &[f32], count: usize) -> Vec<usize> {
        let b = self.bins;
        let one = |i: usize| {
            self.nearest(
                &data[i * 2 * b..(i + 1) * 2 * b],
                &norms[i * b..(i + 1) * b],
            )
        };
        #[cfg(feature = "rayon")]
        let out = (0..count).into_par_iter().map(one).collect();
        #[cfg(not(feature = "rayon"))]
        let out = (0..count).map(one).collect();
        out
    }

    /// k-means++ seeding: the first centre and each next one drawn with probability
    /// proportional to the distance to the nearest centre so far, from a SplitMix64 stream.
    fn seed_plus_plus(&mut self, data: &[f32], norms: &[f32], count: usize, k: usize, seed: u64) {
        let b = self.bins;
        let mut draw = seed;
        let mut uniform = || {
            draw = ecpf_core::rng::splitmix64(draw);
            (draw >> 11) as f64 / (1u64 << 53) as f64
        };
        let push = |book: &mut Self, i: usize| {
            book.centers
                .extend_from_slice(&data[i * 2 * b..(i + 1) * 2 * b]);
            book.norms.extend_from_slice(&norms[i * b..(i + 1) * b]);
        };
        let first = ((uniform() * count as f64) as usize).min(count - 1);
        push(self, first);
        let mut nearest_d = vec![f32::INFINITY; count];
        for _ in 1..k {
            let c = self.len() - 1;
            let (cd, cn) = (
                &self.centers[c * 2 * b..(c + 1) * 2 * b],
                &self.norms[c * b..(c + 1) * b],
            );
            for (i, d) in nearest_d.iter_mut().enumerate() {
                let e = descriptor_cost(
                    &data[i * 2 * b..(i + 1) * 2 * b],
                    &norms[i * b..(i + 1) * b],
                    cd,
                    cn,
                );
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
        }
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
        let nearest = self.assign_all(contexts.data(), contexts.norms(), contexts.len());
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

/// The index of the centre (bin vectors `centers`, bin norms `center_norms`, `bins` bins each)
/// nearest by eq. (11) to the descriptor `data`, `norms`; ties go to the lower index.
#[inline(always)]
fn nearest_center_kernel(
    centers: &[f32],
    center_norms: &[f32],
    bins: usize,
    data: &[f32],
    norms: &[f32],
) -> usize {
    let mut best = (f32::INFINITY, 0);
    for (c, (cd, cn)) in centers
        .chunks_exact(2 * bins)
        .zip(center_norms.chunks_exact(bins))
        .enumerate()
    {
        let d = descriptor_cost(data, norms, cd, cn);
        if d < best.0 {
            best = (d, c);
        }
    }
    best.1
}

avx2_dispatch! {
    /// [`nearest_center_kernel`], with AVX2 where the CPU has it.
    fn nearest_center(
        centers: &[f32],
        center_norms: &[f32],
        bins: usize,
        data: &[f32],
        norms: &[f32],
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
