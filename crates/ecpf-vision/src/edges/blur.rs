//! The Gaussian blur of 8-bit images with OpenCV's bit-exact fixed-point arithmetic
//! ([`gaussian_blur_into`]); it is also the optional pre-smoothing of Canny and of the edge map.

use image::GrayImage;

use super::ACC_BLOCK;
use super::bands::{BAND_ROWS, for_band_pairs};
use super::params::{MAX_SIGMA_PX, check_image, check_ksize, check_range, check_same_size};
use super::scratch::EdgeScratch;
use crate::Result;

/// OpenCV `BORDER_REFLECT_101` (`gfedcb|abcdefgh|gfedcba`) index into `0..n` (`n >= 1`).
fn reflect101(i: isize, n: usize) -> usize {
    if n <= 1 {
        return 0;
    }
    let period = 2 * (n as isize - 1);
    let mut j = i.rem_euclid(period);
    if j >= n as isize {
        j = period - j;
    }
    j as usize
}

/// Taps of a Gaussian kernel: `ksize`, or OpenCV's 8-bit rule `round(6·sigma+1)|1` for 0.
pub(crate) fn kernel_taps(sigma: f32, ksize: usize) -> usize {
    if ksize > 0 {
        ksize
    } else {
        ((f64::from(sigma) * 6.0 + 1.0).round_ties_even() as usize) | 1
    }
}

/// OpenCV's 8-bit Gaussian kernel of `n` taps: `exp(-d²/2σ²)` normalised to 1, converted to 8
/// fraction bits with error diffusion so that the taps sum to exactly 256
/// (`getGaussianKernelBitExact` + `getGaussianKernelFixedPoint_ED`).
fn gaussian_kernel_q8(sigma: f32, n: usize, out: &mut Vec<u16>) {
    out.clear();
    let sigma = f64::from(sigma);
    let n = n | 1;
    let half = n / 2;
    let scale2x = -0.125 / (sigma * sigma);
    let value = |i: usize| {
        let x = 1.0 - n as f64 + 2.0 * i as f64;
        (x * x * scale2x).exp()
    };
    let sum: f64 = 2.0 * (0..half).map(value).sum::<f64>() + 1.0;
    let mul = 1.0 / sum;
    out.resize(n, 0);
    let mut err = 0.0f64;
    let mut total: i64 = 0;
    for i in 0..half {
        let adj = value(i) * mul * 256.0 + err;
        let v = adj.round_ties_even();
        err = adj - v;
        let v = v.clamp(0.0, 128.0) as i64;
        out[i] = v as u16;
        out[n - 1 - i] = v as u16;
        total += 2 * v;
    }
    out[half] = (256 - total).clamp(0, 256) as u16;
}

/// Separable fixed-point blur of `src` (`w x h`) into `dst`; `tmp` holds two padded
/// intermediate rows per band. Exact integer sums, one rounding: bit-compatible with OpenCV's
/// 8-bit path (`(sum_ij kx_i ky_j p + 2^15) >> 16`, taps in 1/256).
///
/// Each output row is produced by a vertical pass over the source rows, `v = sum_j k_j p_j`
/// (at most 65280), stored split as `q = v >> 8` and `r = v & 255`, and a horizontal pass that
/// stays in 16-bit lanes: with `A = sum_i k_i q_i` and `B = sum_i k_i r_i` (both at most
/// 65280), `(256 A + B + 2^15) >> 16 = (A + (B >> 8) + 128) >> 8`, and `A + (B >> 8) + 128`
/// never exceeds 65408.
fn blur_q8(src: &[u8], w: usize, h: usize, kernel: &[u16], tmp: &mut Vec<u16>, dst: &mut [u8]) {
    let r = kernel.len() / 2;
    let stride = w + 2 * r;
    tmp.resize(2 * stride * h.div_ceil(BAND_ROWS), 0);
    for_band_pairs(dst, w * BAND_ROWS, tmp, 2 * stride, |y0, band, work| {
        let (q, rem) = work.split_at_mut(stride);
        for (k, out) in band.chunks_mut(w).enumerate() {
            let y = y0 + k;
            blur_vertical_row(src, w, h, y, kernel, &mut q[r..r + w], &mut rem[r..r + w]);
            for d in 1..=r {
                let (left, right) = (
                    reflect101(-(d as isize), w),
                    reflect101((w - 1 + d) as isize, w),
                );
                q[r - d] = q[r + left];
                rem[r - d] = rem[r + left];
                q[r + w - 1 + d] = q[r + right];
                rem[r + w - 1 + d] = rem[r + right];
            }
            blur_horizontal_row(q, rem, kernel, out);
        }
    });
}

/// `v[x] = sum_j k_j src[reflect101(y + j - r)][x]`, written as `q = v >> 8`, `rem = v & 255`.
fn blur_vertical_row(
    src: &[u8],
    w: usize,
    h: usize,
    y: usize,
    kernel: &[u16],
    q: &mut [u16],
    rem: &mut [u16],
) {
    let row = |j: usize| {
        let sy = reflect101(y as isize + j as isize - (kernel.len() / 2) as isize, h);
        &src[sy * w..sy * w + w]
    };
    match kernel.len() {
        3 => vertical_taps::<3>(std::array::from_fn(row), kernel, q, rem),
        5 => vertical_taps::<5>(std::array::from_fn(row), kernel, q, rem),
        7 => vertical_taps::<7>(std::array::from_fn(row), kernel, q, rem),
        9 => vertical_taps::<9>(std::array::from_fn(row), kernel, q, rem),
        _ => {
            // Any size: accumulate tap by tap in `q`, then split.
            for (j, &kj) in kernel.iter().enumerate() {
                let srow = row(j);
                for (o, &p) in q.iter_mut().zip(srow) {
                    let prev = if j == 0 { 0 } else { *o };
                    *o = prev.wrapping_add(kj.wrapping_mul(u16::from(p)));
                }
            }
            for (a, b) in q.iter_mut().zip(rem.iter_mut()) {
                *b = *a & 255;
                *a >>= 8;
            }
        }
    }
}

/// Vertical pass with `N` taps, folding the symmetric pairs (a side tap is at most 128, so
/// `k (a + b) <= 65280`).
#[inline(always)]
fn vertical_taps<const N: usize>(rows: [&[u8]; N], kernel: &[u16], q: &mut [u16], rem: &mut [u16]) {
    let w = q.len();
    let r = N / 2;
    let rows: [&[u8]; N] = rows.map(|s| &s[..w.min(s.len())]);
    if rows.iter().any(|s| s.len() < w) || kernel.len() != N || rem.len() < w {
        return;
    }
    let rem = &mut rem[..w];
    let k: [u16; N] = std::array::from_fn(|j| kernel[j]);
    for x in 0..w {
        let mut s = k[r].wrapping_mul(u16::from(rows[r][x]));
        for j in 0..r {
            let pair = u16::from(rows[j][x]) + u16::from(rows[N - 1 - j][x]);
            s = s.wrapping_add(k[j].wrapping_mul(pair));
        }
        q[x] = s >> 8;
        rem[x] = s & 255;
    }
}

/// The horizontal pass over the split rows `q`, `rem` (padded by `r` on each side).
fn blur_horizontal_row(q: &[u16], rem: &[u16], kernel: &[u16], out: &mut [u8]) {
    match kernel.len() {
        3 => horizontal_taps::<3>(q, rem, kernel, out),
        5 => horizontal_taps::<5>(q, rem, kernel, out),
        7 => horizontal_taps::<7>(q, rem, kernel, out),
        9 => horizontal_taps::<9>(q, rem, kernel, out),
        _ => {
            let w = out.len();
            if q.len() < w + kernel.len() - 1 || rem.len() < q.len() {
                return;
            }
            for (bi, ob) in out.chunks_mut(ACC_BLOCK).enumerate() {
                let x0 = bi * ACC_BLOCK;
                let len = ob.len();
                let mut acc_q = [0u16; ACC_BLOCK];
                let mut acc_r = [0u16; ACC_BLOCK];
                for (i, &ki) in kernel.iter().enumerate() {
                    let (qs, rs) = (&q[x0 + i..x0 + i + len], &rem[x0 + i..x0 + i + len]);
                    for ((a, b), (&vq, &vr)) in acc_q
                        .iter_mut()
                        .zip(acc_r.iter_mut())
                        .zip(qs.iter().zip(rs))
                    {
                        *a = a.wrapping_add(ki.wrapping_mul(vq));
                        *b = b.wrapping_add(ki.wrapping_mul(vr));
                    }
                }
                for ((o, &a), &b) in ob.iter_mut().zip(acc_q.iter()).zip(acc_r.iter()) {
                    *o = (a.wrapping_add(b >> 8).wrapping_add(128) >> 8) as u8;
                }
            }
        }
    }
}

#[inline(always)]
fn horizontal_taps<const N: usize>(q: &[u16], rem: &[u16], kernel: &[u16], out: &mut [u8]) {
    let w = out.len();
    let r = N / 2;
    if q.len() < w + N - 1 || rem.len() < w + N - 1 || kernel.len() != N {
        return;
    }
    let wq: [&[u16]; N] = std::array::from_fn(|i| &q[i..i + w]);
    let wr: [&[u16]; N] = std::array::from_fn(|i| &rem[i..i + w]);
    let k: [u16; N] = std::array::from_fn(|j| kernel[j]);
    for x in 0..w {
        let mut a = k[r].wrapping_mul(wq[r][x]);
        let mut b = k[r].wrapping_mul(wr[r][x]);
        for j in 0..r {
            a = a.wrapping_add(k[j].wrapping_mul(wq[j][x] + wq[N - 1 - j][x]));
            b = b.wrapping_add(k[j].wrapping_mul(wr[j][x] + wr[N - 1 - j][x]));
        }
        out[x] = (a.wrapping_add(b >> 8).wrapping_add(128) >> 8) as u8;
    }
}
/// Gaussian blur of an 8-bit image that reproduces `cv2.GaussianBlur(src, (ksize, ksize),
/// sigma)` with `BORDER_DEFAULT` (reflect-101), using OpenCV's bit-exact fixed-point
/// arithmetic. `sigma` in pixels (`0` copies); `ksize` odd taps, or `0` for OpenCV's automatic
/// `round(6·sigma + 1) | 1`.
///
/// Errors: empty `src`, `dst` of another size, `sigma` not finite or outside `[0, 32]`, `ksize`
/// even or above [`MAX_KSIZE`].
///
/// [`MAX_KSIZE`]: crate::MAX_KSIZE
pub fn gaussian_blur_into(
    src: &GrayImage,
    sigma: f32,
    ksize: usize,
    scratch: &mut EdgeScratch,
    dst: &mut GrayImage,
) -> Result<()> {
    let (w, h) = check_image("src", src)?;
    check_same_size("dst", (w, h), dst)?;
    check_range("sigma", sigma, MAX_SIGMA_PX, "finite, in [0, 32] px")?;
    check_ksize(ksize)?;
    let d: &mut [u8] = dst;
    if sigma == 0.0 {
        d.copy_from_slice(src.as_raw());
        return Ok(());
    }
    gaussian_kernel_q8(sigma, kernel_taps(sigma, ksize), &mut scratch.kernel_q8);
    blur_q8(
        src.as_raw(),
        w,
        h,
        &scratch.kernel_q8,
        &mut scratch.tmp16,
        d,
    );
    Ok(())
}
/// The optional Gaussian pre-smoothing shared by [`canny_into`] and [`edge_map_into`]: `src`
/// itself when `sigma` is 0, else `src` blurred into `out` with the fixed-point kernel of
/// `sigma` and `ksize` taps (0: OpenCV's automatic size).
///
/// [`canny_into`]: crate::canny_into
/// [`edge_map_into`]: crate::edge_map_into
pub(super) fn pre_blur<'a>(
    src: &'a GrayImage,
    sigma: f32,
    ksize: usize,
    kernel_q8: &mut Vec<u16>,
    tmp16: &mut Vec<u16>,
    out: &'a mut Vec<u8>,
) -> &'a [u8] {
    if sigma <= 0.0 {
        return src.as_raw();
    }
    let (w, h) = (src.width() as usize, src.height() as usize);
    gaussian_kernel_q8(sigma, kernel_taps(sigma, ksize), kernel_q8);
    out.resize(w * h, 0);
    blur_q8(src.as_raw(), w, h, kernel_q8, tmp16, out);
    out
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opencv_kernel_sigma_1_4() {
        let mut k = Vec::new();
        gaussian_kernel_q8(1.4, kernel_taps(1.4, 5), &mut k);
        assert_eq!(k, vec![28, 61, 78, 61, 28]);
        assert_eq!(kernel_taps(1.4, 0), 9);
    }

    #[test]
    fn reflect101_matches_opencv() {
        let idx: Vec<usize> = (-3..8).map(|i| reflect101(i, 5)).collect();
        assert_eq!(idx, vec![3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
        assert_eq!(reflect101(-2, 1), 0);
        assert_eq!(reflect101(2, 2), 0);
        assert_eq!(reflect101(3, 2), 1);
    }
}
