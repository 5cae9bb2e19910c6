//! The paper's smoothed edge observation `p_e` ([`EdgeMap`], [`edge_map_into`]): a thresholded
//! Sobel mask spread by a Gaussian and normalised so that a one-pixel line reads 1, which the
//! likelihood samples bilinearly along the projected contours.

use image::GrayImage;

use super::ACC_BLOCK;
use super::bands::{BAND_ROWS, for_band_pairs, for_bands};
use super::blur::pre_blur;
use super::params::{EdgeMapParams, check_image};
use super::scratch::EdgeScratch;
use super::sobel::{rows3, sobel_mask_row};
use crate::Result;

/// The smoothed edge observation `p_e` of Liu et al. §4.3: values in `[0, 1]`, row-major,
/// one per pixel, pixel centres at integer coordinates.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EdgeMap {
    width: usize,
    height: usize,
    /// `width - 1` and `height - 1` as `f32`: the bounds of the interpolation fast path.
    x_last: f32,
    y_last: f32,
    values: Vec<f32>,
}

impl EdgeMap {
    /// A `width x height` map of zeros.
    pub fn new(width: usize, height: usize) -> Self {
        let mut map = Self {
            values: vec![0.0; width * height],
            ..Self::default()
        };
        map.set_size(width, height);
        map
    }

    fn set_size(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.x_last = width as f32 - 1.0;
        self.y_last = height as f32 - 1.0;
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// All values, row-major (`width * height`), each in `[0, 1]`.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// Value at pixel `(x, y)`; 0 outside the map.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        if x >= self.width || y >= self.height {
            return 0.0;
        }
        self.values.get(y * self.width + x).copied().unwrap_or(0.0)
    }

    /// Bilinear interpolation at `(x_px, y_px)` (pixels, centres at integers), treating
    /// everything outside the image as 0; NaN coordinates give 0. Equals [`EdgeMap::get`] at
    /// integer coordinates. The fast path (all four neighbours inside) is two range checks,
    /// two truncations and two 2-element loads.
    #[inline]
    pub fn sample(&self, x_px: f32, y_px: f32) -> f32 {
        // Also false for NaN. On this range truncation is the floor.
        if x_px >= 0.0 && y_px >= 0.0 && x_px < self.x_last && y_px < self.y_last {
            let x0 = x_px as u32 as usize;
            let y0 = y_px as u32 as usize;
            let fx = x_px - x0 as f32;
            let fy = y_px - y0 as f32;
            let i = y0 * self.width + x0;
            let j = i + self.width;
            if let (Some(r0), Some(r1)) = (self.values.get(i..i + 2), self.values.get(j..j + 2)) {
                let top = r0[0] + fx * (r0[1] - r0[0]);
                let bot = r1[0] + fx * (r1[1] - r1[0]);
                return top + fy * (bot - top);
            }
        }
        self.sample_slow(x_px, y_px)
    }

    /// [`EdgeMap::sample`] near and beyond the border: neighbours outside the image read 0.
    #[cold]
    fn sample_slow(&self, x_px: f32, y_px: f32) -> f32 {
        if !(x_px > -1.0 && y_px > -1.0 && x_px < self.width as f32 && y_px < self.height as f32) {
            return 0.0;
        }
        let (xf, yf) = (x_px.floor(), y_px.floor());
        self.sample_border(xf as isize, yf as isize, x_px - xf, y_px - yf)
    }

    #[cold]
    fn sample_border(&self, x0: isize, y0: isize, fx: f32, fy: f32) -> f32 {
        let at = |x: isize, y: isize| {
            if x < 0 || y < 0 {
                0.0
            } else {
                self.get(x as usize, y as usize)
            }
        };
        let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
        let bot = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bot * fy
    }

    /// The map quantised to 8 bits, `round(255 · p)`, e.g. for display or golden files.
    pub fn to_luma8(&self) -> GrayImage {
        let mut img = GrayImage::new(self.width as u32, self.height as u32);
        let d: &mut [u8] = &mut img;
        for (o, &v) in d.iter_mut().zip(&self.values) {
            *o = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        }
        img
    }
}

/// 1D Gaussian of radius `ceil(3·sigma)` in Q15: taps rounded with error diffusion so that
/// they sum to exactly 32768 (a single 32768 for `sigma = 0`).
fn gaussian_kernel_q15(sigma: f32, out: &mut Vec<u16>) {
    out.clear();
    if sigma <= 0.0 {
        out.push(32768);
        return;
    }
    let r = (3.0 * f64::from(sigma)).ceil().max(1.0) as usize;
    let s2 = 2.0 * f64::from(sigma) * f64::from(sigma);
    let value = |i: usize| {
        let d = i as f64 - r as f64;
        (-(d * d) / s2).exp()
    };
    let sum: f64 = (0..=2 * r).map(value).sum();
    out.resize(2 * r + 1, 0);
    let mut err = 0.0f64;
    let mut total: i64 = 0;
    for i in 0..r {
        let adj = value(i) / sum * 32768.0 + err;
        let v = adj.round_ties_even();
        err = adj - v;
        let v = v.clamp(0.0, 16384.0) as i64;
        out[i] = v as u16;
        out[2 * r - i] = v as u16;
        total += 2 * v;
    }
    out[r] = (32768 - total).clamp(0, 32768) as u16;
}

/// Computes the edge map `p_e` of `src` into `out` (resized to the image):
/// 1. optional OpenCV-style Gaussian pre-blur (`pre_blur_sigma`, as [`gaussian_blur_into`]);
/// 2. binary mask `sqrt(gx²+gy²) > threshold` of the 3x3 Sobel gradient (`BORDER_REPLICATE`;
///    the one-pixel frame is never set), computed exactly on integers;
/// 3. separable Gaussian blur of the mask (`blur_sigma_px`, zeros outside the image);
/// 4. division by the kernel's centre tap — the blur's response on a straight one-pixel line —
///    so a pixel on such a line reads 1, and clamping to `[0, 1]`.
///
/// Uses its own buffers of `scratch`: the gradients kept by [`canny_into`] survive.
///
/// Errors: empty `src`, invalid `params` ([`EdgeMapParams::validate`]).
///
/// [`canny_into`]: crate::canny_into
/// [`gaussian_blur_into`]: crate::gaussian_blur_into
pub fn edge_map_into(
    src: &GrayImage,
    params: &EdgeMapParams,
    scratch: &mut EdgeScratch,
    out: &mut EdgeMap,
) -> Result<()> {
    let (w, h) = check_image("src", src)?;
    params.validate()?;
    let EdgeScratch {
        kernel_q8,
        tmp16,
        em_src,
        em_mask,
        em_tmp,
        em_kernel,
        em_kernel_h,
        em_zero,
        ..
    } = scratch;

    let input = pre_blur(src, params.pre_blur_sigma, 0, kernel_q8, tmp16, em_src);

    // 2. Thresholded gradient mask (0/1).
    let t2 = (f64::from(params.threshold) * f64::from(params.threshold))
        .floor()
        .min(f64::from(i32::MAX)) as i32;
    em_mask.resize(w * h, 0);
    for_bands(em_mask, w, |y0, band| {
        for (k, row) in band.chunks_mut(w).enumerate() {
            let y = y0 + k;
            if y == 0 || y + 1 >= h {
                row.fill(0);
                continue;
            }
            let (a, b, c) = rows3(input, w, h, y);
            sobel_mask_row(a, b, c, t2, row);
            row[0] = 0;
            row[w - 1] = 0;
        }
    });

    // 3. + 4. Separable blur of the 0/1 mask with a Q15 kernel `K` (sum exactly 32768): the
    // vertical pass is exact in `u16`, the horizontal one in `f32` with the taps
    // `K_i / (32768 K_c)`, which folds in the normalisation by the centre tap, so a pixel on a
    // straight one-pixel line, vertical or horizontal, gets exactly 1.
    gaussian_kernel_q15(params.blur_sigma_px, em_kernel);
    let r = em_kernel.len() / 2;
    let centre = f64::from(em_kernel[r].max(1));
    em_kernel_h.clear();
    em_kernel_h.extend(
        em_kernel
            .iter()
            .map(|&k| (f64::from(k) / (32768.0 * centre)) as f32),
    );
    let stride = w + 2 * r;
    em_tmp.resize(stride * h.div_ceil(BAND_ROWS), 0.0);
    em_zero.clear();
    em_zero.resize(w, 0);
    out.set_size(w, h);
    out.values.resize(w * h, 0.0);
    let (mask, kv, kh, zero) = (&*em_mask, &*em_kernel, &*em_kernel_h, &*em_zero);
    for_band_pairs(
        &mut out.values,
        w * BAND_ROWS,
        em_tmp,
        stride,
        |y0, band, trow| {
            trow[..r].fill(0.0);
            trow[r + w..].fill(0.0);
            for (k, orow) in band.chunks_mut(w).enumerate() {
                let y = y0 + k;
                let row = |j: usize| {
                    let sy = y as isize + j as isize - r as isize;
                    if sy < 0 || sy >= h as isize {
                        zero
                    } else {
                        &mask[sy as usize * w..sy as usize * w + w]
                    }
                };
                let inner = &mut trow[r..r + w];
                match kv.len() {
                    1 => mask_vertical::<1>(std::array::from_fn(row), kv, inner),
                    3 => mask_vertical::<3>(std::array::from_fn(row), kv, inner),
                    5 => mask_vertical::<5>(std::array::from_fn(row), kv, inner),
                    7 => mask_vertical::<7>(std::array::from_fn(row), kv, inner),
                    9 => mask_vertical::<9>(std::array::from_fn(row), kv, inner),
                    11 => mask_vertical::<11>(std::array::from_fn(row), kv, inner),
                    13 => mask_vertical::<13>(std::array::from_fn(row), kv, inner),
                    _ => {
                        inner.fill(0.0);
                        for (j, &kj) in kv.iter().enumerate() {
                            let kj = f32::from(kj);
                            for (o, &m) in inner.iter_mut().zip(row(j)) {
                                *o += kj * f32::from(m);
                            }
                        }
                    }
                }
                match kh.len() {
                    1 => map_horizontal::<1>(trow, kh, orow),
                    3 => map_horizontal::<3>(trow, kh, orow),
                    5 => map_horizontal::<5>(trow, kh, orow),
                    7 => map_horizontal::<7>(trow, kh, orow),
                    9 => map_horizontal::<9>(trow, kh, orow),
                    11 => map_horizontal::<11>(trow, kh, orow),
                    13 => map_horizontal::<13>(trow, kh, orow),
                    _ => {
                        for (bi, ob) in orow.chunks_mut(ACC_BLOCK).enumerate() {
                            let x0 = bi * ACC_BLOCK;
                            let len = ob.len();
                            let mut acc = [0f32; ACC_BLOCK];
                            let acc = &mut acc[..len];
                            for (i, &ki) in kh.iter().enumerate() {
                                for (a, &v) in acc.iter_mut().zip(&trow[x0 + i..x0 + i + len]) {
                                    *a += ki * v;
                                }
                            }
                            for (o, &a) in ob.iter_mut().zip(acc.iter()) {
                                *o = a.clamp(0.0, 1.0);
                            }
                        }
                    }
                }
            }
        },
    );
    Ok(())
}

/// `out[x] = sum_j K_j m_j[x]` over `N` mask rows (0/1), exact in `u16` (sum <= 32768).
#[inline(always)]
fn mask_vertical<const N: usize>(rows: [&[u8]; N], kernel: &[u16], out: &mut [f32]) {
    let w = out.len();
    let r = N / 2;
    let rows: [&[u8]; N] = rows.map(|s| &s[..w.min(s.len())]);
    if rows.iter().any(|s| s.len() < w) || kernel.len() != N {
        return;
    }
    let k: [u16; N] = std::array::from_fn(|j| kernel[j]);
    for x in 0..w {
        let mut s = k[r].wrapping_mul(u16::from(rows[r][x]));
        for j in 0..r {
            let pair = u16::from(rows[j][x] + rows[N - 1 - j][x]);
            s = s.wrapping_add(k[j].wrapping_mul(pair));
        }
        out[x] = f32::from(s);
    }
}

/// `out[x] = min(1, sum_i k_i t[x + i])` over a row padded by `N / 2` zeros on each side.
#[inline(always)]
fn map_horizontal<const N: usize>(t: &[f32], kernel: &[f32], out: &mut [f32]) {
    let w = out.len();
    let r = N / 2;
    if t.len() < w + N - 1 || kernel.len() != N {
        return;
    }
    let win: [&[f32]; N] = std::array::from_fn(|i| &t[i..i + w]);
    let k: [f32; N] = std::array::from_fn(|j| kernel[j]);
    for x in 0..w {
        let mut s = k[r] * win[r][x];
        for j in 0..r {
            s += k[j] * (win[j][x] + win[N - 1 - j][x]);
        }
        out[x] = s.min(1.0);
    }
}
