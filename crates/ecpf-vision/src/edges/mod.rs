//! Edge features: an OpenCV-compatible Canny detector and the paper's smoothed edge map `p_e`.
//!
//! # Canny ([`canny_into`])
//! Follows `cv::Canny` (modules/imgproc/src/canny.cpp, aperture 3) rule for rule:
//! - optional Gaussian pre-smoothing that reproduces `cv::GaussianBlur` on 8-bit images
//!   (OpenCV's bit-exact fixed-point path: 8-fraction-bit kernel taps obtained by error-diffusion
//!   rounding, exact integer accumulation, one final rounding; `BORDER_REFLECT_101`);
//! - 3x3 Sobel with `BORDER_REPLICATE` (what `cv::Canny` passes to `cv::Sobel`), `i16` gradients;
//! - `i32` magnitudes: `|gx|+|gy|` (L1) or `gx²+gy²` (L2, compared with squared thresholds,
//!   `floor(min(t, 32767)²)`, like OpenCV);
//! - non-maximum suppression with OpenCV's integer sector test (`TG22 = 13573 = tan(22.5°)·2¹⁵`):
//!   horizontal and vertical sectors keep a pixel that is `>` the previous and `>=` the next
//!   neighbour, diagonal sectors need `>` both;
//! - double threshold: `m > floor(low)` may join, `m > floor(high)` seeds; hysteresis over
//!   8-connected pixels with an explicit stack;
//! - output 255 (edge) / 0. Unlike OpenCV, the one-pixel image frame is always cleared (OpenCV
//!   can mark frame pixels, since its Sobel replicates the border); see [`canny_into`].
//!
//! On the golden frame (`tests/data/golden/canny`) the blur is bit-exact and the edges equal
//! `cv2.Canny` everywhere but one frame pixel (L1; L2 is identical). Speed comes from integer
//! row loops the compiler vectorises (16-bit lanes throughout the blur), suppression run only
//! on the pixels above `low` (as OpenCV's SIMD path does), and hysteresis seeded from a list
//! of strong pixels collected during suppression.
//!
//! # Edge map ([`edge_map_into`])
//! Liu et al. 2014 §4.3: "a gradient-based edge detection mask is used to detect edges. The
//! result is thresholded to eliminate spurious edges, smoothed with a Gaussian mask". Done the
//! way PARSEC bodytrack does it (`GradientMagThreshold` + `GaussianBlur`), normalised so that a
//! pixel on a straight one-pixel-wide mask line reads 1.
//!
//! Every routine works on caller-owned buffers ([`EdgeScratch`], `GrayImage`, [`EdgeMap`]); after
//! the first frame of a given size nothing allocates. With the `rayon` feature the row passes run
//! over bands of rows in parallel; results are bit-identical to the serial build.

use image::GrayImage;
#[cfg(feature = "rayon")]
use rayon::prelude::*;

use crate::{EdgePoint, Result, VisionError};

/// Rows per parallel work item.
const BAND_ROWS: usize = 16;
/// Buffers smaller than this (elements, about a 360x360 image) are processed serially: below
/// it the fork-join overhead of the row passes outweighs the gain.
#[cfg(feature = "rayon")]
const PAR_MIN_ELEMENTS: usize = 1 << 17;
/// Pixels per block of stack-allocated accumulators in the horizontal filter passes.
const ACC_BLOCK: usize = 64;
/// Largest accepted Gaussian sigma, pixels (keeps automatic kernels below 200 taps).
pub const MAX_SIGMA_PX: f32 = 32.0;
/// Largest accepted explicit Gaussian kernel size, taps.
pub const MAX_KSIZE: usize = 201;
/// `tan(22.5°) · 2¹⁵`, rounded: OpenCV's integer sector boundary.
const TG22: i32 = 13573;
/// Map states during non-maximum suppression and hysteresis (OpenCV's 0/1/2, plus "done").
const MAP_WEAK: u8 = 0;
const MAP_NONE: u8 = 1;
const MAP_STRONG: u8 = 2;
const MAP_DONE: u8 = 3;

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Parameters of [`canny_into`].
///
/// Thresholds are in units of the 3x3 Sobel gradient magnitude computed on 0..255 intensities
/// (kernel `[-1 0 1] x [1 2 1]`, so a vertical step of height `h` gives `|gx| = 4h`), exactly as
/// `cv2.Canny(img, low, high, apertureSize=3, L2gradient=l2)` interprets them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CannyParams {
    /// Hysteresis low threshold (Sobel magnitude): pixels with magnitude `> floor(low)` join an
    /// edge that holds a strong pixel. Must satisfy `0 <= low <= high`.
    pub low: f32,
    /// Hysteresis high threshold (Sobel magnitude): pixels with magnitude `> floor(high)` seed
    /// edges.
    pub high: f32,
    /// `true`: magnitude `sqrt(gx²+gy²)` (compared squared, like OpenCV); `false`: `|gx|+|gy|`.
    pub l2: bool,
    /// Standard deviation in pixels of the Gaussian pre-smoothing; `0` disables it. At most
    /// [`MAX_SIGMA_PX`].
    pub sigma: f32,
    /// Taps of the (square, separable) Gaussian kernel: odd, at most [`MAX_KSIZE`], or `0` for
    /// OpenCV's automatic 8-bit rule `round(6·sigma + 1) | 1` (9 for `sigma = 1.4`). Like the
    /// `ksize` of `cv2.GaussianBlur`; the default `5` with `sigma = 1.4` reproduces
    /// `cv2.GaussianBlur(img, (5, 5), 1.4)`, the classic Canny pre-filter.
    pub ksize: usize,
}

impl Default for CannyParams {
    /// `low = 50`, `high = 150`, L1 magnitude, 5x5 Gaussian with `sigma = 1.4` (the classic
    /// Canny settings of the OpenCV tutorials).
    fn default() -> Self {
        Self {
            low: 50.0,
            high: 150.0,
            l2: false,
            sigma: 1.4,
            ksize: 5,
        }
    }
}

impl CannyParams {
    /// Checks that every field is finite, `0 <= low <= high`, `0 <= sigma <= MAX_SIGMA_PX` and
    /// `ksize` is 0 or odd and at most [`MAX_KSIZE`].
    pub fn validate(&self) -> Result<()> {
        check_ksize(self.ksize)?;
        check_range("low", self.low, f32::MAX, "finite, >= 0")?;
        check_range("high", self.high, f32::MAX, "finite, >= 0")?;
        if self.low > self.high {
            return Err(VisionError::InvalidParameter {
                name: "low",
                value: format!("{} (high = {})", self.low, self.high),
                expected: "low <= high",
            });
        }
        check_range("sigma", self.sigma, MAX_SIGMA_PX, "finite, in [0, 32] px")
    }
}

/// Parameters of [`edge_map_into`] (the paper's edge observation `p_e`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EdgeMapParams {
    /// Gradient-magnitude threshold, in 3x3 Sobel units on 0..255 intensities (as
    /// [`CannyParams::low`]): mask pixels have `sqrt(gx²+gy²) > threshold`. Default `64`.
    /// bodytrack thresholds `mag² > 16` on a Sobel scaled by 1/8, i.e. magnitude `> 4` there,
    /// which is `> 32` here; that suits its pre-filtered frames, but on noisy cluttered 0..255
    /// frames (the golden `image.png`, noise σ ≈ 5 grey levels) it marks 25 % of the pixels,
    /// mostly background texture. `64` (a clean step of 16 grey levels; about 25 after the
    /// default 1 px pre-blur) marks 4.9 % there: object outlines and real clutter lines, while
    /// pixel noise (Sobel noise ≈ 5 per component after the pre-blur) stays below.
    pub threshold: f32,
    /// Standard deviation in pixels of the Gaussian that spreads the binary mask (kernel radius
    /// `ceil(3·sigma)`). Default `2.0`, which gives the likelihood a wider basin than
    /// bodytrack's 7-tap kernel (`1.0`, [`EdgeMapParams::bodytrack`]); `0` leaves the mask
    /// unblurred.
    pub blur_sigma_px: f32,
    /// Standard deviation in pixels of an OpenCV-style Gaussian applied to the image before the
    /// gradient (as [`CannyParams::sigma`], kernel size from OpenCV's automatic rule
    /// `round(6·sigma + 1) | 1`, 7 taps for 1 px); `0` disables it. Default `1.0`, which
    /// suppresses pixel noise (bodytrack's input is a pre-filtered, down-sampled frame).
    pub pre_blur_sigma: f32,
}

impl Default for EdgeMapParams {
    /// `threshold = 64`, `blur_sigma_px = 2`, `pre_blur_sigma = 1` (see the fields).
    fn default() -> Self {
        Self {
            threshold: 64.0,
            blur_sigma_px: 2.0,
            pre_blur_sigma: 1.0,
        }
    }
}

impl EdgeMapParams {
    /// The edge map as PARSEC bodytrack spreads it: the default threshold and pre-blur, the
    /// mask blurred by its 7-tap kernel (`blur_sigma_px = 1`).
    pub fn bodytrack() -> Self {
        Self {
            blur_sigma_px: 1.0,
            ..Self::default()
        }
    }

    /// Checks that every field is finite and non-negative and the sigmas are at most
    /// [`MAX_SIGMA_PX`].
    pub fn validate(&self) -> Result<()> {
        check_range("threshold", self.threshold, f32::MAX, "finite, >= 0")?;
        check_range(
            "blur_sigma_px",
            self.blur_sigma_px,
            MAX_SIGMA_PX,
            "finite, in [0, 32] px",
        )?;
        check_range(
            "pre_blur_sigma",
            self.pre_blur_sigma,
            MAX_SIGMA_PX,
            "finite, in [0, 32] px",
        )
    }
}

fn check_ksize(ksize: usize) -> Result<()> {
    if ksize == 0 || (ksize % 2 == 1 && ksize <= MAX_KSIZE) {
        Ok(())
    } else {
        Err(VisionError::InvalidParameter {
            name: "ksize",
            value: ksize.to_string(),
            expected: "0 (automatic) or odd and <= 201",
        })
    }
}

fn check_range(name: &'static str, v: f32, max: f32, expected: &'static str) -> Result<()> {
    if v.is_finite() && v >= 0.0 && v <= max {
        Ok(())
    } else {
        Err(VisionError::InvalidParameter {
            name,
            value: v.to_string(),
            expected,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Scratch
// ---------------------------------------------------------------------------------------------

/// Reusable buffers of [`canny_into`], [`gaussian_blur_into`] and [`edge_map_into`].
///
/// Create one per thread (or per camera) and pass it to every call: buffers grow on the first
/// frame of a size and are reused afterwards. After [`canny_into`] the scratch keeps the Sobel
/// gradients of the image it processed (after the pre-smoothing), for [`edge_points_into`] and
/// [`EdgeScratch::gradient_at`]. [`edge_map_into`] uses separate buffers and leaves those
/// gradients untouched.
#[derive(Debug, Clone, Default)]
pub struct EdgeScratch {
    width: usize,
    height: usize,
    kernel_q8: Vec<u16>,
    smoothed: Vec<u8>,
    tmp16: Vec<u16>,
    gx: Vec<i16>,
    gy: Vec<i16>,
    mag: Vec<i32>,
    map: Vec<u8>,
    stack: Vec<usize>,
    seeds: Vec<Vec<usize>>,
    em_src: Vec<u8>,
    em_mask: Vec<u8>,
    em_tmp: Vec<f32>,
    em_kernel: Vec<u16>,
    em_kernel_h: Vec<f32>,
    em_zero: Vec<u8>,
}

impl EdgeScratch {
    /// An empty scratch; buffers are sized by the first call.
    pub fn new() -> Self {
        Self::default()
    }

    /// Width in pixels of the image whose gradients are held (0 before the first Canny run).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels of the image whose gradients are held (0 before the first Canny run).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Horizontal Sobel derivatives of the last [`canny_into`] input (after smoothing),
    /// row-major `width * height`, grey levels · 4 per pixel (x to the right).
    pub fn gradient_x(&self) -> &[i16] {
        &self.gx
    }

    /// Vertical Sobel derivatives (y down) of the last [`canny_into`] input, as
    /// [`EdgeScratch::gradient_x`].
    pub fn gradient_y(&self) -> &[i16] {
        &self.gy
    }

    /// `(gx, gy)` at pixel `(x, y)` from the last [`canny_into`], `None` outside the image.
    pub fn gradient_at(&self, x: usize, y: usize) -> Option<(i16, i16)> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y * self.width + x;
        Some((*self.gx.get(i)?, *self.gy.get(i)?))
    }
}

// ---------------------------------------------------------------------------------------------
// Row-band parallelism helpers
// ---------------------------------------------------------------------------------------------

/// Calls `f(first_row, band)` for consecutive bands of `BAND_ROWS` rows of `row_len` elements.
fn for_bands<T, F>(buf: &mut [T], row_len: usize, f: F)
where
    T: Send,
    F: Fn(usize, &mut [T]) + Sync + Send,
{
    let chunk = row_len * BAND_ROWS;
    if chunk == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if buf.len() >= PAR_MIN_ELEMENTS {
        buf.par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(b, c)| f(b * BAND_ROWS, c));
        return;
    }
    buf.chunks_mut(chunk)
        .enumerate()
        .for_each(|(b, c)| f(b * BAND_ROWS, c));
}

/// Like [`for_bands`], handing band `i` also `extra[i]` (`extra` holds one item per band).
fn for_bands_with<T, E, F>(buf: &mut [T], row_len: usize, extra: &mut [E], f: F)
where
    T: Send,
    E: Send,
    F: Fn(usize, &mut [T], &mut E) + Sync + Send,
{
    let chunk = row_len * BAND_ROWS;
    if chunk == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if buf.len() >= PAR_MIN_ELEMENTS {
        buf.par_chunks_mut(chunk)
            .zip(extra.par_iter_mut())
            .enumerate()
            .for_each(|(b, (c, e))| f(b * BAND_ROWS, c, e));
        return;
    }
    buf.chunks_mut(chunk)
        .zip(extra.iter_mut())
        .enumerate()
        .for_each(|(b, (c, e))| f(b * BAND_ROWS, c, e));
}

/// Calls `f(first_row, band, b_chunk)` for consecutive chunks of `a` (`a_chunk` elements,
/// `BAND_ROWS` rows) and `b` (`b_chunk` elements each, a per-band work area).
fn for_band_pairs<A, B, F>(a: &mut [A], a_chunk: usize, b: &mut [B], b_chunk: usize, f: F)
where
    A: Send,
    B: Send,
    F: Fn(usize, &mut [A], &mut [B]) + Sync + Send,
{
    if a_chunk == 0 || b_chunk == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if a.len() >= PAR_MIN_ELEMENTS {
        a.par_chunks_mut(a_chunk)
            .zip(b.par_chunks_mut(b_chunk))
            .enumerate()
            .for_each(|(i, (x, y))| f(i * BAND_ROWS, x, y));
        return;
    }
    a.chunks_mut(a_chunk)
        .zip(b.chunks_mut(b_chunk))
        .enumerate()
        .for_each(|(i, (x, y))| f(i * BAND_ROWS, x, y));
}

/// Like [`for_bands`] over three row-aligned buffers at once.
fn for_bands3<A, B, C, F>(
    a: &mut [A],
    la: usize,
    b: &mut [B],
    lb: usize,
    c: &mut [C],
    lc: usize,
    f: F,
) where
    A: Send,
    B: Send,
    C: Send,
    F: Fn(usize, &mut [A], &mut [B], &mut [C]) + Sync + Send,
{
    if la == 0 || lb == 0 || lc == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if a.len() >= PAR_MIN_ELEMENTS {
        a.par_chunks_mut(la * BAND_ROWS)
            .zip(b.par_chunks_mut(lb * BAND_ROWS))
            .zip(c.par_chunks_mut(lc * BAND_ROWS))
            .enumerate()
            .for_each(|(i, ((x, y), z))| f(i * BAND_ROWS, x, y, z));
        return;
    }
    a.chunks_mut(la * BAND_ROWS)
        .zip(b.chunks_mut(lb * BAND_ROWS))
        .zip(c.chunks_mut(lc * BAND_ROWS))
        .enumerate()
        .for_each(|(i, ((x, y), z))| f(i * BAND_ROWS, x, y, z));
}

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

// ---------------------------------------------------------------------------------------------
// Gaussian blur (OpenCV 8-bit fixed point)
// ---------------------------------------------------------------------------------------------

/// Taps of a Gaussian kernel: `ksize`, or OpenCV's 8-bit rule `round(6·sigma+1)|1` for 0.
fn kernel_taps(sigma: f32, ksize: usize) -> usize {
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

fn check_image(what: &'static str, img: &GrayImage) -> Result<(usize, usize)> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(VisionError::Empty { what });
    }
    Ok((w, h))
}

fn check_same_size(what: &'static str, expected: (usize, usize), img: &GrayImage) -> Result<()> {
    let got = (img.width() as usize, img.height() as usize);
    if got != expected {
        return Err(VisionError::DimensionMismatch {
            what,
            expected: format!("{}x{}", expected.0, expected.1),
            got: format!("{}x{}", got.0, got.1),
        });
    }
    Ok(())
}

/// Gaussian blur of an 8-bit image that reproduces `cv2.GaussianBlur(src, (ksize, ksize),
/// sigma)` with `BORDER_DEFAULT` (reflect-101), using OpenCV's bit-exact fixed-point
/// arithmetic. `sigma` in pixels (`0` copies); `ksize` odd taps, or `0` for OpenCV's automatic
/// `round(6·sigma + 1) | 1`.
///
/// Errors: empty `src`, `dst` of another size, `sigma` not finite or outside `[0, 32]`, `ksize`
/// even or above [`MAX_KSIZE`].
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

// ---------------------------------------------------------------------------------------------
// Sobel
// ---------------------------------------------------------------------------------------------

/// 3x3 Sobel `(gx, gy)` at column `x` of the rows `a` (above), `b`, `c` (below), with the
/// neighbouring columns `xm`, `xp` (replicated at the image border by the caller).
#[inline(always)]
fn sobel_px(a: &[u8], b: &[u8], c: &[u8], xm: usize, x: usize, xp: usize) -> (i16, i16) {
    let (am, a0, ap) = (i16::from(a[xm]), i16::from(a[x]), i16::from(a[xp]));
    let (bm, bp) = (i16::from(b[xm]), i16::from(b[xp]));
    let (cm, c0, cp) = (i16::from(c[xm]), i16::from(c[x]), i16::from(c[xp]));
    let gx = (ap - am) + 2 * (bp - bm) + (cp - cm);
    let gy = (cm - am) + 2 * (c0 - a0) + (cp - ap);
    (gx, gy)
}

/// Sobel derivatives of one row (`BORDER_REPLICATE` at the left and right ends).
fn sobel_row(a: &[u8], b: &[u8], c: &[u8], gx: &mut [i16], gy: &mut [i16]) {
    let w = gx.len();
    if w == 0 || a.len() < w || b.len() < w || c.len() < w || gy.len() < w {
        return;
    }
    let (g0x, g0y) = sobel_px(a, b, c, 0, 0, 1.min(w - 1));
    gx[0] = g0x;
    gy[0] = g0y;
    if w == 1 {
        return;
    }
    let (glx, gly) = sobel_px(a, b, c, w - 2, w - 1, w - 1);
    gx[w - 1] = glx;
    gy[w - 1] = gly;
    let n = w - 2;
    let (a0, a1, a2) = (&a[..n], &a[1..n + 1], &a[2..n + 2]);
    let (b0, b2) = (&b[..n], &b[2..n + 2]);
    let (c0, c1, c2) = (&c[..n], &c[1..n + 1], &c[2..n + 2]);
    let gxo = &mut gx[1..n + 1];
    let gyo = &mut gy[1..n + 1];
    for i in 0..n {
        let (am, a_, ap) = (i16::from(a0[i]), i16::from(a1[i]), i16::from(a2[i]));
        let (bm, bp) = (i16::from(b0[i]), i16::from(b2[i]));
        let (cm, c_, cp) = (i16::from(c0[i]), i16::from(c1[i]), i16::from(c2[i]));
        gxo[i] = (ap - am) + 2 * (bp - bm) + (cp - cm);
        gyo[i] = (cm - am) + 2 * (c_ - a_) + (cp - ap);
    }
}

/// Binary mask row: 1 where `gx² + gy² > t2` (Sobel, `BORDER_REPLICATE`), else 0.
fn sobel_mask_row(a: &[u8], b: &[u8], c: &[u8], t2: i32, out: &mut [u8]) {
    let w = out.len();
    if w == 0 || a.len() < w || b.len() < w || c.len() < w {
        return;
    }
    let sq = |(gx, gy): (i16, i16)| i32::from(gx) * i32::from(gx) + i32::from(gy) * i32::from(gy);
    out[0] = u8::from(sq(sobel_px(a, b, c, 0, 0, 1.min(w - 1))) > t2);
    if w == 1 {
        return;
    }
    out[w - 1] = u8::from(sq(sobel_px(a, b, c, w - 2, w - 1, w - 1)) > t2);
    let n = w - 2;
    let (a0, a1, a2) = (&a[..n], &a[1..n + 1], &a[2..n + 2]);
    let (b0, b2) = (&b[..n], &b[2..n + 2]);
    let (c0, c1, c2) = (&c[..n], &c[1..n + 1], &c[2..n + 2]);
    let o = &mut out[1..n + 1];
    for i in 0..n {
        let (am, a_, ap) = (i16::from(a0[i]), i16::from(a1[i]), i16::from(a2[i]));
        let (bm, bp) = (i16::from(b0[i]), i16::from(b2[i]));
        let (cm, c_, cp) = (i16::from(c0[i]), i16::from(c1[i]), i16::from(c2[i]));
        let gx = (ap - am) + 2 * (bp - bm) + (cp - cm);
        let gy = (cm - am) + 2 * (c_ - a_) + (cp - ap);
        o[i] = u8::from(sq((gx, gy)) > t2);
    }
}

/// The three source rows around `y` with `BORDER_REPLICATE` at the top and bottom.
#[inline]
fn rows3(src: &[u8], w: usize, h: usize, y: usize) -> (&[u8], &[u8], &[u8]) {
    let ya = y.saturating_sub(1);
    let yc = (y + 1).min(h - 1);
    (
        &src[ya * w..ya * w + w],
        &src[y * w..y * w + w],
        &src[yc * w..yc * w + w],
    )
}

// ---------------------------------------------------------------------------------------------
// Canny
// ---------------------------------------------------------------------------------------------

/// Non-maximum suppression and double threshold of image row `y`, OpenCV's rules.
///
/// `mag`: the padded magnitudes (`stride = w + 2` per row, zero frame), so the neighbours of
/// the pixel at flat index `p` along the quantised gradient are `p - d` and `p + d` with
/// `d = 1` (0°), `stride` (90°), `stride + 1` or `stride - 1` (the diagonals). `out`: the padded
/// map row (`stride`). Strong pixels' flat map indices are appended to `seeds`.
#[allow(clippy::too_many_arguments)]
fn nms_row(
    mag: &[i32],
    stride: usize,
    y: usize,
    gx: &[i16],
    gy: &[i16],
    out: &mut [u8],
    low: i32,
    high: i32,
    seeds: &mut Vec<usize>,
) {
    let w = gx.len();
    let row0 = (y + 1) * stride;
    if stride != w + 2 || gy.len() < w || out.len() < stride || mag.len() < row0 + 2 * stride {
        return;
    }
    out[0] = MAP_NONE;
    out[w + 1] = MAP_NONE;
    let o = &mut out[1..w + 1];
    o.fill(MAP_NONE);
    // As OpenCV's SIMD path: find the candidates (`m > low`, about 10 % of the pixels) with a
    // vectorised compare, then run the sector test, branch-free, on those only.
    // Neighbour offsets by sector code: 0 diagonal (equal gradient signs), 1 anti-diagonal,
    // 2 vertical (90°), 3 horizontal (0°); codes 2 and 3 compare `>=` with the next neighbour.
    let dtab = [stride + 1, stride - 1, stride, 1];
    for (blk, chunk) in mag[row0 + 1..row0 + 1 + w].chunks(ACC_BLOCK).enumerate() {
        let mut cand = [0u8; ACC_BLOCK];
        for (c, &m) in cand.iter_mut().zip(chunk) {
            *c = u8::from(m > low);
        }
        // One bit per pixel: gather the low bit of each byte of a word (the product puts bit
        // `8i` at `56 + i`, all partial products on distinct bits).
        let (words, _) = cand.as_chunks::<8>();
        let mut bits = 0u64;
        for (wi, word) in words.iter().enumerate() {
            let packed = u64::from_le_bytes(*word).wrapping_mul(0x0102_0408_1020_4080) >> 56;
            bits |= packed << (8 * wi);
        }
        while bits != 0 {
            let x = blk * ACC_BLOCK + bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let p = row0 + 1 + x;
            let m = mag[p];
            let xs = i32::from(gx[x]);
            let ys = i32::from(gy[x]);
            let ax = xs.abs();
            let ay = ys.abs() << 15;
            let tg22x = ax * TG22;
            let tg67x = tg22x + (ax << 16);
            // Sector code without branches (they would mispredict about half the time).
            let hor = usize::from(ay < tg22x);
            let straight = hor | usize::from(ay > tg67x);
            let opp = usize::from((xs ^ ys) < 0);
            let code = 2 * straight + (hor | ((1 - straight) & opp));
            let d = dtab[code & 3];
            let e = straight as i32;
            // 0° and 90°: `m > prev && m >= next`; diagonals: `m > prev && m > next`.
            let keep = (m > mag[p - d]) & (m > mag[p + d] - e);
            let strong = keep & (m > high);
            o[x] = u8::from(!keep) + 2 * u8::from(strong);
            if strong {
                seeds.push(p);
            }
        }
    }
}

/// Hysteresis: every weak pixel 8-connected to a strong one becomes an edge (`MAP_DONE`),
/// flooding from the strong pixels in `seeds`. The map's frame holds `MAP_NONE`, so neighbour
/// offsets never leave the buffer.
fn hysteresis(map: &mut [u8], stride: usize, seeds: &[Vec<usize>], stack: &mut Vec<usize>) {
    stack.clear();
    // Each offset is applied both ways: the 8 neighbours.
    let offsets = [stride + 1, stride, stride - 1, 1];
    for &start in seeds.iter().flatten() {
        if map.get(start) != Some(&MAP_STRONG) || start <= stride || start + stride + 1 >= map.len()
        {
            continue;
        }
        map[start] = MAP_DONE;
        stack.push(start);
        while let Some(p) = stack.pop() {
            for off in offsets {
                let q = p - off;
                if map[q] == MAP_WEAK {
                    map[q] = MAP_DONE;
                    stack.push(q);
                }
                let q = p + off;
                if map[q] == MAP_WEAK {
                    map[q] = MAP_DONE;
                    stack.push(q);
                }
            }
        }
    }
}

/// The optional Gaussian pre-smoothing shared by [`canny_into`] and [`edge_map_into`]: `src`
/// itself when `sigma` is 0, else `src` blurred into `out` with the fixed-point kernel of
/// `sigma` and `ksize` taps (0: OpenCV's automatic size).
fn pre_blur<'a>(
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

/// Canny edges of `src` into `dst` (255 = edge, 0 = not), agreeing with `cv2.Canny` on the
/// (optionally pre-smoothed) image; see the module docs for the exact rules.
///
/// `dst` must have the size of `src`. The one-pixel frame of `dst` is always 0. OpenCV may mark
/// frame pixels: on the golden 644x484 frame its L1 output has one, the only pixel where we
/// differ; frame pixels still take part in suppression and hysteresis, so nothing else
/// changes. The Sobel gradients of the processed image stay in `scratch`
/// ([`EdgeScratch::gradient_x`]).
///
/// Errors: empty `src`, `dst` of another size, invalid `params` ([`CannyParams::validate`]).
pub fn canny_into(
    src: &GrayImage,
    params: &CannyParams,
    scratch: &mut EdgeScratch,
    dst: &mut GrayImage,
) -> Result<()> {
    let (w, h) = check_image("src", src)?;
    check_same_size("dst", (w, h), dst)?;
    params.validate()?;

    let EdgeScratch {
        width,
        height,
        kernel_q8,
        smoothed,
        tmp16,
        gx,
        gy,
        mag,
        map,
        stack,
        seeds,
        ..
    } = scratch;
    *width = w;
    *height = h;

    let input = pre_blur(src, params.sigma, params.ksize, kernel_q8, tmp16, smoothed);

    // Thresholds as OpenCV forms them (`cvFloor`, squared for L2).
    let (low, high) = if params.l2 {
        let sq = |t: f32| {
            let t = f64::from(t).min(32767.0);
            (t * t).floor() as i32
        };
        (sq(params.low), sq(params.high))
    } else {
        (
            f64::from(params.low).floor().min(f64::from(i32::MAX)) as i32,
            f64::from(params.high).floor().min(f64::from(i32::MAX)) as i32,
        )
    };

    // Gradients and magnitudes (magnitude rows padded with zeros: `(w + 2) x (h + 2)`).
    let stride = w + 2;
    gx.resize(w * h, 0);
    gy.resize(w * h, 0);
    mag.resize(stride * (h + 2), 0);
    mag[..stride].fill(0);
    mag[stride * (h + 1)..].fill(0);
    let l2 = params.l2;
    for_bands3(
        gx,
        w,
        gy,
        w,
        &mut mag[stride..stride * (h + 1)],
        stride,
        |y0, bx, by, bm| {
            for (k, ((rx, ry), rm)) in bx
                .chunks_mut(w)
                .zip(by.chunks_mut(w))
                .zip(bm.chunks_mut(stride))
                .enumerate()
            {
                let (a, b, c) = rows3(input, w, h, y0 + k);
                sobel_row(a, b, c, rx, ry);
                rm[0] = 0;
                rm[w + 1] = 0;
                let inner = &mut rm[1..w + 1];
                if l2 {
                    for ((m, &dx), &dy) in inner.iter_mut().zip(rx.iter()).zip(ry.iter()) {
                        *m = i32::from(dx) * i32::from(dx) + i32::from(dy) * i32::from(dy);
                    }
                } else {
                    for ((m, &dx), &dy) in inner.iter_mut().zip(rx.iter()).zip(ry.iter()) {
                        *m = i32::from(dx).abs() + i32::from(dy).abs();
                    }
                }
            }
        },
    );

    // Non-maximum suppression into the padded map (frame = MAP_NONE).
    map.resize(stride * (h + 2), MAP_NONE);
    map[..stride].fill(MAP_NONE);
    map[stride * (h + 1)..].fill(MAP_NONE);
    {
        let (gx, gy, mag) = (&*gx, &*gy, &*mag);
        seeds.resize_with(h.div_ceil(BAND_ROWS), Vec::new);
        for_bands_with(
            &mut map[stride..stride * (h + 1)],
            stride,
            seeds,
            |y0, band, band_seeds| {
                band_seeds.clear();
                for (k, out) in band.chunks_mut(stride).enumerate() {
                    let y = y0 + k;
                    nms_row(
                        mag,
                        stride,
                        y,
                        &gx[y * w..(y + 1) * w],
                        &gy[y * w..(y + 1) * w],
                        out,
                        low,
                        high,
                        band_seeds,
                    );
                }
            },
        );
    }

    hysteresis(map, stride, seeds, stack);

    // Final pass: 255 where the map says edge; the image frame is cleared.
    let map = &*map;
    let d: &mut [u8] = dst;
    for_bands(d, w, |y0, band| {
        for (k, out) in band.chunks_mut(w).enumerate() {
            let y = y0 + k;
            if y == 0 || y + 1 >= h {
                out.fill(0);
                continue;
            }
            let mrow = &map[(y + 1) * stride + 1..(y + 1) * stride + 1 + w];
            for (o, &m) in out.iter_mut().zip(mrow) {
                *o = if m >= MAP_STRONG { 255 } else { 0 };
            }
            out[0] = 0;
            out[w - 1] = 0;
        }
    });
    Ok(())
}

/// Allocating convenience wrapper of [`canny_into`].
pub fn canny(src: &GrayImage, params: &CannyParams) -> Result<GrayImage> {
    let mut scratch = EdgeScratch::new();
    let mut dst = GrayImage::new(src.width(), src.height());
    canny_into(src, params, &mut scratch, &mut dst)?;
    Ok(dst)
}

/// Collects every edge pixel of `edges` (value > 0), optionally only where `roi > 0`, with its
/// unit tangent: the Sobel gradient `(gx, gy)` left in `scratch` by the [`canny_into`] call that
/// produced `edges`, rotated by +90° (`t = (-gy, gx) / |g|`). Pixels whose gradient is zero have
/// no direction and are skipped (never the case for Canny edges, whose magnitude is `> low`).
/// `out` is cleared first; points come in row-major order, coordinates in pixels.
///
/// Errors: `edges` or `roi` of another size than the image `scratch` holds gradients for.
pub fn edge_points_into(
    edges: &GrayImage,
    scratch: &EdgeScratch,
    roi: Option<&GrayImage>,
    out: &mut Vec<EdgePoint>,
) -> Result<()> {
    out.clear();
    let (w, h) = (scratch.width, scratch.height);
    check_same_size("edges", (w, h), edges)?;
    if let Some(r) = roi {
        check_same_size("roi", (w, h), r)?;
    }
    let window = roi.map(|r| (r, 0, 0));
    collect_edge_points(edges, scratch, (0, 0, w, h), window, out);
    Ok(())
}

/// [`edge_points_into`] restricted to a window of the image: only pixels where `roi`, which
/// covers the window `x0 .. x0 + roi.width()` × `y0 .. y0 + roi.height()`, is set. The same
/// points, in the same order, as [`edge_points_into`] with `roi` pasted at `(x0, y0)` into an
/// otherwise empty image, without touching the rest of the image.
///
/// Errors: `edges` of another size than the image `scratch` holds gradients for, or a window
/// that does not fit in it.
pub fn edge_points_in_window_into(
    edges: &GrayImage,
    scratch: &EdgeScratch,
    roi: &GrayImage,
    (x0, y0): (u32, u32),
    out: &mut Vec<EdgePoint>,
) -> Result<()> {
    out.clear();
    let (w, h) = (scratch.width, scratch.height);
    check_same_size("edges", (w, h), edges)?;
    let (x0, y0) = (x0 as usize, y0 as usize);
    let (x1, y1) = (x0 + roi.width() as usize, y0 + roi.height() as usize);
    if x1 > w || y1 > h {
        return Err(VisionError::DimensionMismatch {
            what: "roi window",
            expected: format!("inside the {w}x{h} image"),
            got: format!("{}x{} at ({x0}, {y0})", roi.width(), roi.height()),
        });
    }
    collect_edge_points(edges, scratch, (x0, y0, x1, y1), Some((roi, x0, y0)), out);
    Ok(())
}

/// The edge points of the window `x0..x1 × y0..y1` (where `roi`, placed at its origin, is set).
fn collect_edge_points(
    edges: &GrayImage,
    scratch: &EdgeScratch,
    (x0, y0, x1, y1): (usize, usize, usize, usize),
    roi: Option<(&GrayImage, usize, usize)>,
    out: &mut Vec<EdgePoint>,
) {
    let w = scratch.width;
    if w == 0 || scratch.gx.len() < w * scratch.height || scratch.gy.len() < w * scratch.height {
        return;
    }
    let e = edges.as_raw();
    for y in y0..y1 {
        let row = y * w + x0..y * w + x1;
        let er = &e[row.clone()];
        let rr = roi.map(|(r, rx, ry)| {
            let rw = r.width() as usize;
            let start = (y - ry) * rw + (x0 - rx);
            &r.as_raw()[start..start + (x1 - x0)]
        });
        let gxr = &scratch.gx[row.clone()];
        let gyr = &scratch.gy[row];
        for (i, ((&ev, &dx), &dy)) in er.iter().zip(gxr).zip(gyr).enumerate() {
            if ev == 0 || rr.is_some_and(|r| r[i] == 0) {
                continue;
            }
            let (fx, fy) = (f32::from(dx), f32::from(dy));
            let n = fx.hypot(fy);
            if n == 0.0 {
                continue;
            }
            out.push(EdgePoint {
                x_px: (x0 + i) as f32,
                y_px: y as f32,
                tangent_x: -fy / n,
                tangent_y: fx / n,
            });
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Edge map p_e
// ---------------------------------------------------------------------------------------------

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

/// The 8-bit gray image of `image` into `out` (resized to it). 8-bit gray is copied; 8-bit RGB
/// gets the Rec. 709 luma `round((2126 R + 7152 G + 722 B) / 10000)` in one integer pass,
/// several times faster than the `image` crate's colour-managed `to_luma8` and within one gray
/// level of it; every other layout goes through `to_luma8`. No allocation once `out` has the
/// size, for gray and RGB input.
pub fn luma_into(image: &image::DynamicImage, out: &mut GrayImage) {
    match image {
        image::DynamicImage::ImageLuma8(gray) => out.clone_from(gray),
        image::DynamicImage::ImageRgb8(rgb) => {
            if out.dimensions() != rgb.dimensions() {
                *out = GrayImage::new(rgb.width(), rgb.height());
            }
            let dst: &mut [u8] = out;
            for (o, px) in dst.iter_mut().zip(rgb.as_raw().chunks_exact(3)) {
                let l = 2126 * u32::from(px[0]) + 7152 * u32::from(px[1]) + 722 * u32::from(px[2]);
                *o = ((l + 5_000) / 10_000) as u8;
            }
        }
        other => *out = other.to_luma8(),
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
    fn luma_matches_the_image_crate() {
        let mut rgb = image::RgbImage::new(37, 11);
        for (i, v) in rgb.iter_mut().enumerate() {
            *v = (ecpf_core::rng::splitmix64(i as u64) >> 56) as u8;
        }
        rgb.put_pixel(0, 0, image::Rgb([255, 255, 255]));
        let dynamic = image::DynamicImage::ImageRgb8(rgb);
        let mut out = GrayImage::new(1, 1);
        luma_into(&dynamic, &mut out);
        let reference = dynamic.to_luma8();
        assert_eq!(out.dimensions(), reference.dimensions());
        for (a, b) in out.iter().zip(reference.iter()) {
            assert!(a.abs_diff(*b) <= 1, "{a} vs {b}");
        }
        assert_eq!(out.get_pixel(0, 0)[0], 255);
        let gray = image::DynamicImage::ImageLuma8(out.clone());
        let mut again = GrayImage::new(2, 2);
        luma_into(&gray, &mut again);
        assert_eq!(again, out);
        let rgba = image::DynamicImage::ImageRgba8(dynamic.to_rgba8());
        luma_into(&rgba, &mut again);
        assert_eq!(again, rgba.to_luma8());
    }

    #[test]
    fn window_edge_points_equal_those_of_the_pasted_roi() {
        let (w, h) = (90u32, 70u32);
        let img = GrayImage::from_fn(w, h, |x, y| {
            let n = (ecpf_core::rng::splitmix64(u64::from(y * w + x)) >> 58) as u32;
            image::Luma([
                ((x * 7 + y * 3) % 97 + n + if (x / 11 + y / 7) % 3 == 0 { 90 } else { 0 }) as u8,
            ])
        });
        let mut scratch = EdgeScratch::new();
        let mut edges = GrayImage::new(w, h);
        canny_into(&img, &CannyParams::default(), &mut scratch, &mut edges).unwrap();
        for (x0, y0, rw, rh) in [
            (0, 0, 90, 70),
            (10, 5, 30, 40),
            (60, 50, 30, 20),
            (0, 33, 1, 1),
        ] {
            let roi = GrayImage::from_fn(rw, rh, |x, y| {
                image::Luma([if (x + y) % 5 == 0 { 0 } else { 255 }])
            });
            let mut pasted = GrayImage::new(w, h);
            image::imageops::replace(&mut pasted, &roi, i64::from(x0), i64::from(y0));
            let (mut a, mut b) = (Vec::new(), Vec::new());
            edge_points_into(&edges, &scratch, Some(&pasted), &mut a).unwrap();
            edge_points_in_window_into(&edges, &scratch, &roi, (x0, y0), &mut b).unwrap();
            assert_eq!(a, b, "window {x0},{y0} {rw}x{rh}");
            assert!(!a.is_empty() || rw * rh < 10);
        }
        let too_far = GrayImage::new(20, 20);
        assert!(
            edge_points_in_window_into(&edges, &scratch, &too_far, (80, 0), &mut Vec::new())
                .is_err()
        );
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
