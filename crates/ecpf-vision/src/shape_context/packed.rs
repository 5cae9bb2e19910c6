//! Shape contexts in the compact form an exemplar set keeps them in ([`PackedShapeContexts`]):
//! 16-bit fixed point with one scale per point, a third of the bytes of [`ShapeContexts`].

use super::{ShapeContexts, padded_group_count};

/// Largest magnitude a packed value is scaled to, a little below `i16::MAX`.
const PACKED_MAX: f32 = 32_000.0;

/// The shape contexts of one point set in 16-bit fixed point, for storing many (an exemplar
/// set of 3 600 exemplars of 100 points with the default 60 bins: 363 MB as
/// [`ShapeContexts`], 88 MB packed).
///
/// Per point `i` there is one scale `s_i` (dimensionless, the descriptor's unit); bin vector
/// components are stored as integers `q` standing for `s_i · q`. Neither the bin norms nor the
/// per-(ring, angular group) sums of [`shortlist`]'s pruning bound are stored: both are
/// recomputed from those vectors when a candidate is unpacked. `s_i` is chosen so that the
/// point's largest group norm sum maps to 32 000: the rounding error of a component is at
/// most `1/64 000` of it.
///
/// [`PackedShapeContexts::unpack_into`] gives back a [`ShapeContexts`] whose values are exactly
/// those the packed form stands for, and [`shortlist`] scores a packed candidate exactly as it
/// would score that unpacked copy.
///
/// [`shortlist`]: super::shortlist
///
/// # Example
///
/// ```
/// use ecpf_vision::{EdgePoint, PackedShapeContexts, ShapeContextParams, ShapeContextScratch, ShapeContexts};
///
/// let points: Vec<EdgePoint> = (0..50)
///     .map(|i| {
///         let t = i as f32 / 50.0 * std::f32::consts::TAU;
///         EdgePoint { x_px: 40.0 * t.cos(), y_px: 60.0 * t.sin(), tangent_x: -t.sin(), tangent_y: t.cos() }
///     })
///     .collect();
/// let mut contexts = ShapeContexts::new();
/// let params = ShapeContextParams::default();
/// ShapeContexts::compute_into(&points, &params, &mut ShapeContextScratch::default(), &mut contexts)?;
///
/// let packed = PackedShapeContexts::pack(&contexts);
/// assert_eq!(packed.len(), 50);
/// // Smaller than the f32 bin vectors alone (which come with norms and group sums).
/// assert!(packed.heap_bytes() < contexts.data().len() * 4);
///
/// let mut unpacked = ShapeContexts::new();
/// packed.unpack_into(&mut unpacked);
/// for (a, b) in contexts.data().iter().zip(unpacked.data()) {
///     assert!((a - b).abs() < 1e-3);
/// }
/// # Ok::<(), ecpf_vision::VisionError>(())
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PackedShapeContexts {
    pub(super) n: usize,
    pub(super) radial_bins: usize,
    pub(super) angular_bins: usize,
    pub(super) bins: usize,
    pub(super) angular_groups: usize,
    /// Per point, the value of one integer step.
    pub(super) scales: Vec<f32>,
    /// `n × bins × 2` components, as [`ShapeContexts::data`].
    pub(super) data: Vec<i16>,
    pub(super) mean_distance_px: f32,
}

impl PackedShapeContexts {
    /// Packs `contexts` (see the type's notes for the rounding).
    pub fn pack(contexts: &ShapeContexts) -> Self {
        let (n, bins) = (contexts.n, contexts.bins);
        let mut out = Self {
            n,
            radial_bins: contexts.radial_bins,
            angular_bins: contexts.angular_bins,
            bins,
            angular_groups: contexts.angular_groups,
            scales: Vec::with_capacity(n),
            data: Vec::with_capacity(n * bins * 2),
            mean_distance_px: contexts.mean_distance_px,
        };
        let groups = out.group_count();
        for i in 0..n {
            let row = &contexts.data[i * 2 * bins..(i + 1) * 2 * bins];
            let largest = contexts
                .group_norms_of(i)
                .iter()
                .take(groups)
                .fold(0.0f32, |m, &v| m.max(v));
            // A little headroom: the sums of the rounded bins' norms may exceed the originals'.
            let scale = if largest > 0.0 && largest.is_finite() {
                largest * (1.0 + 1e-3) / PACKED_MAX
            } else {
                0.0
            };
            out.scales.push(scale);
            out.data.extend(row.iter().map(|&v| quantize(v, scale)));
        }
        out
    }

    /// The shape contexts this packed form stands for, into `out` (its buffers are reused).
    pub fn unpack_into(&self, out: &mut ShapeContexts) {
        // Every value is written below, so the buffers are only resized, not cleared: a
        // buffer of the same size (the usual case, one exemplar after another) is not zeroed
        // first.
        out.n = self.n;
        out.radial_bins = self.radial_bins;
        out.angular_bins = self.angular_bins;
        out.bins = self.bins;
        out.angular_groups = self.angular_groups;
        out.mean_distance_px = self.mean_distance_px;
        out.data.resize(self.n * self.bins * 2, 0.0);
        out.norms.resize(self.n * self.bins, 0.0);
        out.group_norms
            .resize(self.n * self.padded_groups() * 3, 0.0);
        for i in 0..self.n {
            let (d, nrm) = (
                &mut out.data[i * 2 * self.bins..(i + 1) * 2 * self.bins],
                &mut out.norms[i * self.bins..(i + 1) * self.bins],
            );
            dequantize(self.descriptor(i), self.scales[i], d, nrm);
        }
        out.fill_group_norms();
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

    /// See [`ShapeContexts::mean_distance_px`].
    pub fn mean_distance_px(&self) -> f32 {
        self.mean_distance_px
    }

    /// Bytes held on the heap (the buffers' lengths, not their capacities).
    pub fn heap_bytes(&self) -> usize {
        self.scales.len() * 4 + self.data.len() * 2
    }

    /// Descriptor `i`'s `bins × 2` stored components (`i < len()`).
    pub(super) fn descriptor(&self, i: usize) -> &[i16] {
        &self.data[i * 2 * self.bins..(i + 1) * 2 * self.bins]
    }

    /// Number of pruning groups.
    pub(super) fn group_count(&self) -> usize {
        self.radial_bins * self.angular_groups
    }

    /// Number of pruning groups, padded (as [`ShapeContexts`]'s).
    pub(super) fn padded_groups(&self) -> usize {
        padded_group_count(self.radial_bins, self.angular_groups)
    }

    /// Whether `self` and a query use the same bin layout (an empty side is compatible with
    /// anything).
    pub(super) fn compatible_with(&self, query: &ShapeContexts) -> bool {
        self.n == 0
            || query.n == 0
            || (self.radial_bins == query.radial_bins && self.angular_bins == query.angular_bins)
    }
}

/// Rounds `v / scale` to the nearest integer (halves away from zero, as `f32::round`),
/// saturating at the `i16` range (0 for a zero scale).
#[inline]
fn quantize(v: f32, scale: f32) -> i16 {
    if scale > 0.0 {
        saturate(round_to_i32(v / scale))
    } else {
        0
    }
}

/// `x.round() as i32` (saturating; NaN gives 0), without the C library's `roundf` that
/// `f32::round` calls on the baseline x86-64 target. Below 2²³ in magnitude, `x − trunc(x)` is
/// exact in `f32`, so the comparisons with ½ decide exactly as `roundf` does; from 2²³ on,
/// every `f32` is a whole number and the cast alone is the rounding. (With a library call in
/// the large branch, the compiler called `roundf` for every value and selected.)
#[inline(always)]
fn round_to_i32(x: f32) -> i32 {
    if x.abs() >= 8_388_608.0 {
        return x as i32;
    }
    let t = x as i32; // truncates towards zero; NaN gives 0
    let frac = x - t as f32;
    if frac >= 0.5 {
        t + 1
    } else if frac <= -0.5 {
        t - 1
    } else {
        t
    }
}

#[inline]
fn saturate(v: i32) -> i16 {
    v.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16
}

/// The bin vectors (`scale · q`) and bin norms that packed components `q` stand for. The norms
/// are computed as [`ShapeContexts::compute_into`] computes them.
#[inline(always)]
pub(super) fn dequantize(q: &[i16], scale: f32, vectors: &mut [f32], norms: &mut [f32]) {
    for (v, &q) in vectors.iter_mut().zip(q) {
        *v = f32::from(q) * scale;
    }
    for (nrm, v) in norms.iter_mut().zip(vectors.chunks_exact(2)) {
        *nrm = (v[0] * v[0] + v[1] * v[1]).sqrt();
    }
}

#[cfg(test)]
mod tests {
    use super::round_to_i32;

    /// The rounding without `roundf` gives `f32::round`'s integer at halves, just below and
    /// above them, around 2²³ (where every `f32` becomes whole) and `i32`'s range, and for NaN
    /// and infinities.
    #[test]
    fn rounding_without_the_library_call_is_f32_round() {
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.499_999_97,
            -0.499_999_97,
            32_767.5,
            -32_767.5,
            32_768.0,
            -32_768.5,
            8_388_607.5,
            -8_388_607.5,
            8_388_608.0,
            -8_388_609.0,
            2_147_483_520.0,
            2_147_483_648.0,
            -2_147_483_648.0,
            -2_147_483_904.0,
            1e9,
            -1e9,
            3e38,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MIN_POSITIVE,
        ];
        let mut state = 11u64;
        for _ in 0..100_000 {
            state = ecpf_core::rng::splitmix64(state);
            let u = (state >> 40) as f32 / (1u64 << 24) as f32;
            values.push((u - 0.5) * 70_000.0);
            values.push((u - 0.5) * 4.0e7);
            // Halves and their neighbours.
            let half = ((state & 0xFFFF) as f32 - 32_768.0) + 0.5;
            values.extend([
                half,
                f32::from_bits(half.to_bits() + 1),
                f32::from_bits(half.to_bits() - 1),
            ]);
        }
        for x in values {
            assert_eq!(round_to_i32(x), x.round() as i32, "{x:e}");
        }
    }
}
