//! Sensor noise: Gaussian grey-level noise from a quantile table, seeded per camera and frame.

use ecpf_core::Real;
use image::RgbImage;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::gait::mix_seed;

/// 65,536 quantiles of N(0, σ²), rounded to whole gray levels: indexing it with uniform 16-bit
/// numbers draws Gaussian noise (quantised to 1/65,536 in probability).
pub(super) fn noise_table(sigma: Real) -> Vec<i8> {
    let sigma = if sigma.is_finite() {
        sigma.clamp(0.0, 40.0)
    } else {
        0.0
    };
    (0..65_536)
        .map(|i| {
            let p = (i as Real + 0.5) / 65_536.0;
            (sigma * inverse_normal_cdf(p)).round().clamp(-127.0, 127.0) as i8
        })
        .collect()
}

/// The stream seed of one image's noise.
pub(super) fn noise_seed(seed: u64, tag: u64, camera: usize, index: u64) -> u64 {
    mix_seed(mix_seed(mix_seed(seed, tag), camera as u64 + 1), index + 1)
}

/// Adds table noise to every channel of `image` from a ChaCha8 stream seeded with `seed`: each
/// 64-bit draw gives the 16-bit table indices of four consecutive channel values, lowest
/// bits first.
pub(super) fn add_noise(image: &mut RgbImage, table: &[i8], seed: u64) {
    let Ok(table) = <&[i8; 65_536]>::try_from(table) else {
        debug_assert!(false, "a noise table has 65 536 entries");
        return;
    };
    if table.iter().all(|&v| v == 0) {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let raw: &mut [u8] = image;
    // The draws come a batch at a time: `fill_bytes` yields the stream `next_u64` would, as
    // little-endian bytes, with one bounds check per batch instead of one per draw.
    let mut draws = [0u8; 8 * NOISE_BATCH];
    for block in raw.chunks_mut(4 * NOISE_BATCH) {
        let bytes = &mut draws[..8 * block.len().div_ceil(4)];
        rng.fill_bytes(bytes);
        for (chunk, draw) in block.chunks_mut(4).zip(bytes.chunks_exact(8)) {
            for (px, index) in chunk.iter_mut().zip(draw.chunks_exact(2)) {
                let n = table[usize::from(u16::from_le_bytes([index[0], index[1]]))];
                // Branch-free (a branch on the noise's sign mispredicts half the time).
                *px = (i16::from(*px) + i16::from(n)).clamp(0, 255) as u8;
            }
        }
    }
}

/// Draws per batch of [`add_noise`].
const NOISE_BATCH: usize = 512;

/// Φ⁻¹(p) by Acklam's rational approximation (relative error below 1.2e-9).
pub(super) fn inverse_normal_cdf(p: Real) -> Real {
    const A: [Real; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [Real; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [Real; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [Real; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: Real = 0.02425;
    let tail = |q: Real| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p <= 0.0 {
        Real::NEG_INFINITY
    } else if p >= 1.0 {
        Real::INFINITY
    } else if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - P_LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_normal_cdf_matches_known_quantiles() {
        assert!(inverse_normal_cdf(0.5).abs() < 1e-12);
        assert!((inverse_normal_cdf(0.975) - 1.959_963_985).abs() < 1e-6);
        assert!((inverse_normal_cdf(0.001) + 3.090_232_306).abs() < 1e-6);
    }

    /// The batched noise is the one drawn per four channel values with `next_u64`, on images
    /// whose byte count is and is not a multiple of four and spans several batches.
    #[test]
    fn batched_noise_is_the_stream_drawn_one_by_one() {
        let table = noise_table(6.0);
        for (w, h) in [(1, 1), (37, 23), (644, 11)] {
            let base = RgbImage::from_fn(w, h, |x, y| {
                image::Rgb([(x * 7) as u8, (y * 13) as u8, ((x + y) * 3) as u8])
            });
            let mut expected = base.clone();
            let mut rng = ChaCha8Rng::seed_from_u64(99);
            let raw: &mut [u8] = &mut expected;
            for chunk in raw.chunks_mut(4) {
                let r = rng.next_u64();
                for (k, px) in chunk.iter_mut().enumerate() {
                    let n = table[((r >> (16 * k)) & 0xFFFF) as usize];
                    *px = (*px as i16 + n as i16).clamp(0, 255) as u8;
                }
            }
            let mut got = base.clone();
            add_noise(&mut got, &table, 99);
            assert_eq!(got, expected, "{w}x{h}");
        }
    }

    #[test]
    fn noise_table_has_the_requested_spread() {
        let t = noise_table(2.5);
        let n = t.len() as Real;
        let mean = t.iter().map(|&v| v as Real).sum::<Real>() / n;
        let var = t.iter().map(|&v| (v as Real - mean).powi(2)).sum::<Real>() / n;
        assert!(mean.abs() < 0.01);
        // Rounding to integers adds 1/12 to the variance.
        assert!(
            (var.sqrt() - (2.5f64 * 2.5 + 1.0 / 12.0).sqrt()).abs() < 0.05,
            "{var}"
        );
    }
}
