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

use crate::bytes::{Reader, Writer, check_magic};
use crate::exemplar::set::ExemplarSet;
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

/// Seed of the shapeme codebook's k-means++ seeding in [`ShapemeIndex::build`] (the codebook
/// is a function of the set).
const SHAPEME_SEED: u64 = 0x0053_4841_5045_4d45; // "SHAPEME"

/// First bytes of a shapeme index file ([`ShapemeIndex::to_bytes`]).
pub const SHAPEME_INDEX_MAGIC: &[u8; 8] = b"ECPFSHM\0";

/// Version of the shapeme index format.
pub const SHAPEME_INDEX_VERSION: u32 = 1;

/// The shapeme stage of an [`crate::ExemplarMatcher`] over one set: the codebook learned from
/// the set's descriptors and every exemplar's histogram over it.
///
/// Learning it is most of a matcher's start-up (about half a second for the default set on two
/// cores), so it can be saved ([`ShapemeIndex::to_bytes`]) and given to a later matcher over
/// the same set ([`crate::ExemplarMatcher::with_shapeme_index`]). The bytes name the set (its
/// [`ExemplarSet::checksum`]) and the shapeme count they were made with, and end with a
/// checksum, so an index is never used with another set or another setting.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapemeIndex {
    set_checksum: u64,
    shapemes: usize,
    codebook: ShapemeCodebook,
    /// `set.len() × codebook.len()` histograms.
    histograms: Vec<f32>,
}

impl ShapemeIndex {
    /// Learns `shapemes` shapemes from `set` and computes every exemplar's histogram.
    ///
    /// # Errors
    /// As [`ShapemeCodebook::train`].
    pub fn build(set: &ExemplarSet, shapemes: usize) -> Result<Self> {
        let codebook = ShapemeCodebook::train(set.contexts(), shapemes, SHAPEME_SEED)?;
        let one = |unpacked: &mut ShapeContexts, contexts: &PackedShapeContexts| {
            contexts.unpack_into(unpacked);
            let mut h = Vec::new();
            codebook.histogram_into(unpacked, &mut h).map(|()| h)
        };
        // In parallel over exemplars where rayon is on; the first error in the set's order.
        #[cfg(feature = "rayon")]
        let each: Vec<Result<Vec<f32>>> = set
            .contexts()
            .par_iter()
            .map_init(ShapeContexts::new, one)
            .collect();
        #[cfg(not(feature = "rayon"))]
        let each: Vec<Result<Vec<f32>>> = {
            let mut unpacked = ShapeContexts::new();
            set.contexts()
                .iter()
                .map(|c| one(&mut unpacked, c))
                .collect()
        };
        let mut histograms = Vec::with_capacity(set.len() * codebook.len());
        for h in each {
            histograms.extend_from_slice(&h?);
        }
        Ok(Self {
            set_checksum: set.checksum(),
            shapemes,
            codebook,
            histograms,
        })
    }

    /// The codebook.
    pub fn codebook(&self) -> &ShapemeCodebook {
        &self.codebook
    }

    /// Every exemplar's histogram, `codebook().len()` values each, in the set's order.
    pub fn histograms(&self) -> &[f32] {
        &self.histograms
    }

    /// Checks that the index was made from `set` with `shapemes` shapemes.
    pub(crate) fn check_belongs(&self, set: &ExemplarSet, shapemes: usize) -> Result<()> {
        if self.set_checksum != set.checksum() {
            return Err(VisionError::InvalidParameter {
                name: "shapeme index",
                value: format!("made from the set with checksum {:016x}", self.set_checksum),
                expected: "an index made from this exemplar set",
            });
        }
        if self.shapemes != shapemes {
            return Err(VisionError::InvalidParameter {
                name: "shapeme index",
                value: format!("{} shapemes", self.shapemes),
                expected: "an index made with the matcher's shapeme count",
            });
        }
        Ok(())
    }

    /// Serialises the index: the magic word, the version, the set's checksum, the exemplar
    /// count, the shapeme count asked for, the bin layout, the codebook's centres and bin
    /// norms, the histograms, and an FNV-1a checksum of everything before it.
    pub fn to_bytes(&self) -> Vec<u8> {
        let book = &self.codebook;
        let mut w = Writer::default();
        w.bytes(SHAPEME_INDEX_MAGIC);
        w.u32(SHAPEME_INDEX_VERSION);
        w.u64(self.set_checksum);
        w.u64((self.histograms.len() / book.len().max(1)) as u64);
        w.u64(self.shapemes as u64);
        w.u32(book.radial_bins as u32);
        w.u32(book.angular_bins as u32);
        w.u64(book.len() as u64);
        for &v in book
            .centers
            .iter()
            .chain(&book.norms)
            .chain(&self.histograms)
        {
            w.f32(v);
        }
        w.finish()
    }

    /// Parses an index written by [`ShapemeIndex::to_bytes`] for `set`.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] for another magic word or version, or an index of
    /// another set (by [`ExemplarSet::checksum`]) or bin layout; [`VisionError::Corrupt`] for
    /// truncated or corrupted bytes, counts that do not fit them and non-finite values.
    pub fn from_bytes(bytes: &[u8], set: &ExemplarSet) -> Result<Self> {
        const WHAT: &str = "shapeme index";
        check_magic(
            bytes,
            SHAPEME_INDEX_MAGIC,
            WHAT,
            "an ecpf shapeme index (magic ECPFSHM)",
        )?;
        let r = &mut Reader::checked(WHAT, bytes, SHAPEME_INDEX_MAGIC.len())?;
        let version = r.u32()?;
        if version != SHAPEME_INDEX_VERSION {
            return Err(VisionError::InvalidParameter {
                name: "shapeme index version",
                value: version.to_string(),
                expected: "version 1",
            });
        }
        let set_checksum = r.u64()?;
        let exemplars = r.u64()?;
        let shapemes = r.u64()?;
        let (radial_bins, angular_bins) = (r.u32()? as usize, r.u32()? as usize);
        let k = r.u64()?;
        let params = set.params();
        if set_checksum != set.checksum() || exemplars != set.len() as u64 {
            return Err(VisionError::InvalidParameter {
                name: WHAT,
                value: format!(
                    "made from a set of {exemplars} exemplars with checksum {set_checksum:016x}"
                ),
                expected: "an index made from this exemplar set",
            });
        }
        if (radial_bins, angular_bins) != (params.radial_bins, params.angular_bins) {
            return Err(bin_layout_mismatch(
                "shapeme index bins",
                (params.radial_bins, params.angular_bins),
                (radial_bins, angular_bins),
            ));
        }
        let bins = params.bins() as u64;
        // Centres (2 values a bin), norms (1) and histograms, all 4 bytes each.
        let values = k
            .checked_mul(3 * bins)
            .and_then(|v| v.checked_add(exemplars.checked_mul(k)?))
            .and_then(|v| v.checked_mul(4));
        if k == 0 || k > shapemes || values != Some(r.remaining() as u64) {
            return Err(r.corrupt("a shapeme count whose values fill the file"));
        }
        let (k, bins) = (k as usize, bins as usize);
        let centers = r.finite_f32s(k * 2 * bins, "finite shapeme centres")?;
        let norms = r.finite_f32s(k * bins, "finite shapeme norms")?;
        let histograms = r.finite_f32s(set.len() * k, "finite histograms")?;
        let mut codebook = ShapemeCodebook {
            bins,
            radial_bins,
            angular_bins,
            centers,
            norms,
            bounds: GroupBounds::default(),
        };
        codebook.refresh_bounds();
        Ok(Self {
            set_checksum,
            shapemes: shapemes as usize,
            codebook,
            histograms,
        })
    }
}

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

/// Descriptors given as contiguous bin vectors and bin norms, with their group sums.
#[derive(Clone, Copy)]
struct Descriptors<'a> {
    bins: usize,
    data: &'a [f32],
    norms: &'a [f32],
    sums: Sums<'a>,
}

/// Where [`Descriptors`] keep their group sums.
#[derive(Clone, Copy)]
enum Sums<'a> {
    /// In the planar layout of [`group_sums_into`], three blocks of `stride` per descriptor.
    Planar { sums: &'a [f32], stride: usize },
    /// Transposed only, as the training set keeps them (the seeding bounds every training
    /// descriptor against each new centre), which saves a second copy at the training's peak.
    Bounds(&'a GroupBounds),
    /// None (the centres, which are never a query).
    None,
}

impl<'a> Descriptors<'a> {
    /// Descriptor `i`'s bin vectors and bin norms.
    #[inline(always)]
    fn get(&self, i: usize) -> (&'a [f32], &'a [f32]) {
        let b = self.bins;
        (
            &self.data[i * 2 * b..(i + 1) * 2 * b],
            &self.norms[i * b..(i + 1) * b],
        )
    }

    /// Descriptor `i`'s group sums as a query of [`GroupBounds::bounds_into`], with the length
    /// of their planar blocks (gathered into `buf` when they are kept transposed).
    #[inline(always)]
    fn query<'s>(&'s self, i: usize, buf: &'s mut Vec<f32>) -> (&'s [f32], usize) {
        match self.sums {
            Sums::Planar { sums, stride } => (&sums[i * 3 * stride..(i + 1) * 3 * stride], stride),
            Sums::Bounds(bounds) => {
                bounds.query_into(i, buf);
                (buf.as_slice(), buf.len() / 3)
            }
            Sums::None => (&[], 0),
        }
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
        let sums = {
            let mut planar = Vec::new();
            group_sums_into(
                &data,
                &norms,
                book.radial_bins,
                book.angular_bins,
                &mut planar,
            );
            let (groups, stride) = group_layout(book.radial_bins, book.angular_bins);
            let mut sums = GroupBounds::default();
            sums.fill_planar(&planar, count, groups, stride);
            sums
        };
        let training = Descriptors {
            bins,
            data: &data,
            norms: &norms,
            sums: Sums::Bounds(&sums),
        };
        book.seed_plus_plus(&training, &sums, count, k, seed);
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

    /// Nearest shapeme (eq. 11; ties to the lower index) of each of `count` descriptors.
    fn assign_all(&self, descriptors: &Descriptors<'_>, count: usize) -> Vec<usize> {
        let centers = Descriptors {
            bins: self.bins,
            data: &self.centers,
            norms: &self.norms,
            sums: Sums::None,
        };
        let one = |(bounds, buf): &mut (Vec<f32>, Vec<f32>), i: usize| {
            let (data, norms) = descriptors.get(i);
            let (query, stride) = descriptors.query(i, buf);
            nearest_center(&centers, &self.bounds, data, norms, query, stride, bounds)
        };
        let init = || (Vec::new(), Vec::new());
        #[cfg(feature = "rayon")]
        let out = (0..count).into_par_iter().map_init(init, one).collect();
        #[cfg(not(feature = "rayon"))]
        let out = {
            let mut buffers = init();
            (0..count).map(|i| one(&mut buffers, i)).collect()
        };
        out
    }

    /// k-means++ seeding: the first centre and each next one drawn with probability
    /// proportional to the distance to the nearest centre so far, from a SplitMix64 stream.
    /// A descriptor is compared with a new centre only where the lower bound of eq. (11) is
    /// below its distance to the nearest centre so far, which gives the same draws.
    fn seed_plus_plus(
        &mut self,
        training: &Descriptors<'_>,
        sums: &GroupBounds,
        count: usize,
        k: usize,
        seed: u64,
    ) {
        let mut draw = seed;
        let mut uniform = || {
            draw = ecpf_core::rng::splitmix64(draw);
            (draw >> 11) as f64 / (1u64 << 53) as f64
        };
        let push = |book: &mut Self, i: usize| {
            let (data, norms) = training.get(i);
            book.centers.extend_from_slice(data);
            book.norms.extend_from_slice(norms);
        };
        // The bounds of every training descriptor against the newest centre.
        let (mut bounds, mut buf) = (Vec::new(), Vec::new());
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
            let (query, stride) = training.query(last, &mut buf);
            sums.bounds_into(query, stride, &mut bounds);
            for (i, (d, &lb)) in nearest_d.iter_mut().zip(&bounds).enumerate() {
                if lb >= *d {
                    continue; // the new centre is no nearer
                }
                let (data, norms) = training.get(i);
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
        let descriptors = Descriptors {
            bins: self.bins,
            data: contexts.data(),
            norms: contexts.norms(),
            sums: Sums::Planar {
                sums: contexts.group_norms(),
                stride: group_layout(self.radial_bins, self.angular_bins).1,
            },
        };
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
/// eq. (11) to the descriptor `data`, `norms` (planar group sums `groups`, blocks of
/// `stride`); ties go to the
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
    stride: usize,
    bounds: &mut Vec<f32>,
) -> usize {
    center_bounds.bounds_into(groups, stride, bounds);
    let Some(first) = (0..bounds.len()).min_by(|&a, &b| bounds[a].total_cmp(&bounds[b])) else {
        return 0;
    };
    let cost = |c: usize| {
        let (cd, cn) = centers.get(c);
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
        stride: usize,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EdgePoint, ShapeContextParams, ShapeContextScratch};

    fn contexts(phase: f32, wobble: f32) -> ShapeContexts {
        let points: Vec<EdgePoint> = (0..90)
            .map(|i| {
                let t = i as f32 / 90.0 * std::f32::consts::TAU + phase;
                let r = 40.0 + wobble * (5.0 * t).sin();
                EdgePoint {
                    x_px: r * t.cos(),
                    y_px: 1.4 * r * t.sin(),
                    tangent_x: -t.sin(),
                    tangent_y: t.cos(),
                }
            })
            .collect();
        let mut out = ShapeContexts::new();
        ShapeContexts::compute_into(
            &points,
            &ShapeContextParams::default(),
            &mut ShapeContextScratch::default(),
            &mut out,
        )
        .unwrap();
        out
    }

    /// The pruned search for the nearest shapeme finds the index that comparing every centre
    /// finds (the least eq. (11) distance, ties to the lower index).
    #[test]
    fn the_pruned_nearest_centre_is_the_exhaustive_one() {
        let training: Vec<PackedShapeContexts> = [(0.0, 6.0), (0.4, 12.0), (1.1, 3.0)]
            .iter()
            .map(|&(p, w)| PackedShapeContexts::pack(&contexts(p, w)))
            .collect();
        let book = ShapemeCodebook::train(&training, 16, 3).unwrap();
        let query = contexts(0.7, 9.0);
        let centers = Descriptors {
            bins: book.bins,
            data: &book.centers,
            norms: &book.norms,
            sums: Sums::None,
        };
        let stride = group_layout(book.radial_bins, book.angular_bins).1;
        let mut bounds = Vec::new();
        for i in 0..query.len() {
            let (data, norms) = (query.descriptor(i).unwrap(), query.bin_norms(i).unwrap());
            let mut best = (f32::INFINITY, 0);
            for c in 0..book.len() {
                let (cd, cn) = centers.get(c);
                let d = descriptor_cost(data, norms, cd, cn);
                if d < best.0 {
                    best = (d, c);
                }
            }
            let got = nearest_center(
                &centers,
                &book.bounds,
                data,
                norms,
                query.group_norms_of(i),
                stride,
                &mut bounds,
            );
            assert_eq!(got, best.1, "descriptor {i}");
        }
    }
}
