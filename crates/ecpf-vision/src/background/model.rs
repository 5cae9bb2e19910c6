//! The per-pixel Gaussian-mixture background model ([`BackgroundModel`]) and the frames it
//! learns from and classifies.

use crate::{Result, VisionError};
use image::{DynamicImage, GrayImage, RgbImage};

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Largest number of mixture components per pixel.
pub const MAX_BACKGROUND_COMPONENTS: usize = 5;

/// Parameters of the per-pixel Gaussian-mixture background model ([`BackgroundModel`]).
///
/// Intensities are in 8-bit levels (0–255); variances in levels².
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BackgroundParams {
    /// `K`: Gaussian components per pixel, `1..=5`. Default 3.
    pub components: usize,
    /// `α`: learning rate of the online update, in `(0, 1]`, per frame. Default 0.01
    /// (a time constant of ~100 frames).
    pub learning_rate: f32,
    /// `T`: the fraction of the data that the background accounts for, in `(0, 1]`. The first
    /// `B` components (sorted by `ω/σ`) whose cumulative weight exceeds `T` are background.
    /// Default 0.7.
    pub background_ratio: f32,
    /// `λ`: match threshold in standard deviations (`d² < λ² C σ²`), `> 0`. Default 2.5.
    pub match_sigmas: f32,
    /// Variance of a newly created component, levels², `≥ min_variance`. Default 100 (σ = 10).
    pub initial_variance: f32,
    /// Lower bound of a component variance, levels², `> 0`; keeps a component from collapsing
    /// on a noiseless pixel (sensor and JPEG noise are ≥ 1–2 levels). Default 9 (σ = 3).
    pub min_variance: f32,
    /// Upper bound of a component variance, levels², `≥ initial_variance`. Default 900
    /// (σ = 30).
    pub max_variance: f32,
    /// Weight of a newly created component, in `(0, 1)`. Default 0.05.
    pub initial_weight: f32,
    /// `P_fg`: prior probability that a pixel is foreground, in `(0, 1)`; the classifier's
    /// operating point (larger = more foreground). Default 0.5.
    pub foreground_prior: f32,
}

impl Default for BackgroundParams {
    fn default() -> Self {
        Self {
            components: 3,
            learning_rate: 0.01,
            background_ratio: 0.7,
            match_sigmas: 2.5,
            initial_variance: 100.0,
            min_variance: 9.0,
            max_variance: 900.0,
            initial_weight: 0.05,
            foreground_prior: 0.5,
        }
    }
}

fn invalid(name: &'static str, value: f32, expected: &'static str) -> VisionError {
    VisionError::InvalidParameter {
        name,
        value: value.to_string(),
        expected,
    }
}

fn check_rate(name: &'static str, v: f32) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(invalid(name, v, "a finite number in (0, 1]"))
    }
}

impl BackgroundParams {
    /// Checks every field against its documented range.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] naming the first offending field (NaN included).
    pub fn validate(&self) -> Result<()> {
        if self.components == 0 || self.components > MAX_BACKGROUND_COMPONENTS {
            return Err(VisionError::InvalidParameter {
                name: "components",
                value: self.components.to_string(),
                expected: "1..=5",
            });
        }
        check_rate("learning_rate", self.learning_rate)?;
        check_rate("background_ratio", self.background_ratio)?;
        if !(self.match_sigmas.is_finite() && self.match_sigmas > 0.0) {
            return Err(invalid(
                "match_sigmas",
                self.match_sigmas,
                "a finite number > 0",
            ));
        }
        if !(self.min_variance.is_finite() && self.min_variance > 0.0) {
            return Err(invalid(
                "min_variance",
                self.min_variance,
                "a finite number > 0",
            ));
        }
        if !(self.initial_variance.is_finite() && self.initial_variance >= self.min_variance) {
            return Err(invalid(
                "initial_variance",
                self.initial_variance,
                "a finite number >= min_variance",
            ));
        }
        if !(self.max_variance.is_finite() && self.max_variance >= self.initial_variance) {
            return Err(invalid(
                "max_variance",
                self.max_variance,
                "a finite number >= initial_variance",
            ));
        }
        if !(self.initial_weight.is_finite()
            && self.initial_weight > 0.0
            && self.initial_weight < 1.0)
        {
            return Err(invalid(
                "initial_weight",
                self.initial_weight,
                "a finite number in (0, 1)",
            ));
        }
        if !(self.foreground_prior.is_finite()
            && self.foreground_prior > 0.0
            && self.foreground_prior < 1.0)
        {
            return Err(invalid(
                "foreground_prior",
                self.foreground_prior,
                "a finite number in (0, 1)",
            ));
        }
        Ok(())
    }
}

/// A borrowed 8-bit frame: `width × height` pixels of `channels` interleaved bytes, row-major
/// without padding (the layout of `image::GrayImage` / `image::RgbImage`).
#[derive(Debug, Clone, Copy)]
pub struct BackgroundFrame<'a> {
    data: &'a [u8],
    width: u32,
    height: u32,
    channels: usize,
}

impl<'a> BackgroundFrame<'a> {
    /// Wraps raw bytes; `channels` is 1 (gray) or 3 (RGB).
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] for another channel count,
    /// [`VisionError::DimensionMismatch`] if `data.len() != width · height · channels`.
    pub fn new(data: &'a [u8], width: u32, height: u32, channels: usize) -> Result<Self> {
        check_channels(channels)?;
        let expected = (width as usize)
            .checked_mul(height as usize)
            .and_then(|n| n.checked_mul(channels));
        if expected != Some(data.len()) {
            return Err(VisionError::DimensionMismatch {
                what: "frame bytes",
                expected: format!("{width}x{height}x{channels}"),
                got: data.len().to_string(),
            });
        }
        Ok(Self {
            data,
            width,
            height,
            channels,
        })
    }

    /// Views a gray image (1 channel).
    pub fn from_gray(image: &'a GrayImage) -> Self {
        Self {
            data: image.as_raw(),
            width: image.width(),
            height: image.height(),
            channels: 1,
        }
    }

    /// Views an RGB image (3 channels).
    pub fn from_rgb(image: &'a RgbImage) -> Self {
        Self {
            data: image.as_raw(),
            width: image.width(),
            height: image.height(),
            channels: 3,
        }
    }

    /// Views a `DynamicImage` that is already `Luma8` or `Rgb8` (no conversion, no copy).
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] for any other colour type; convert with
    /// `to_luma8()` / `to_rgb8()` first.
    pub fn from_image(image: &'a DynamicImage) -> Result<Self> {
        match image {
            DynamicImage::ImageLuma8(b) => Ok(Self::from_gray(b)),
            DynamicImage::ImageRgb8(b) => Ok(Self::from_rgb(b)),
            other => Err(VisionError::InvalidParameter {
                name: "image colour type",
                value: format!("{:?}", other.color()),
                expected: "L8 or Rgb8",
            }),
        }
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Channels per pixel (1 or 3).
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The interleaved bytes.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }
}

fn check_channels(channels: usize) -> Result<()> {
    if channels == 1 || channels == 3 {
        Ok(())
    } else {
        Err(VisionError::InvalidParameter {
            name: "channels",
            value: channels.to_string(),
            expected: "1 (gray) or 3 (RGB)",
        })
    }
}

/// Per-frame constants of the pixel kernels.
#[derive(Clone, Copy)]
struct Kernel {
    k: usize,
    c: usize,
    alpha: f32,
    /// `λ² · C`.
    match2: f32,
    min_var: f32,
    max_var: f32,
    init_var: f32,
    new_weight: f32,
    ratio: f32,
    /// `P_fg · 256^−C / (1 − P_fg)`, the threshold on `p(x | bg)`.
    fg_level: f32,
    /// `(2π)^(−C/2)`.
    norm: f32,
    inv_c: f32,
}

impl Kernel {
    fn new(p: &BackgroundParams, c: usize, alpha: f32) -> Self {
        let cf = c as f32;
        let u = 256f32.powi(-(c as i32));
        Self {
            k: p.components,
            c,
            alpha,
            match2: p.match_sigmas * p.match_sigmas * cf,
            min_var: p.min_variance,
            max_var: p.max_variance,
            init_var: p.initial_variance,
            new_weight: p.initial_weight.max(alpha),
            ratio: p.background_ratio,
            fg_level: p.foreground_prior * u / (1.0 - p.foreground_prior),
            norm: (2.0 * std::f32::consts::PI).powf(-0.5 * cf),
            inv_c: 1.0 / cf,
        }
    }

    #[inline]
    fn dist2<const C: usize>(x: &[u8], mean: &[f32]) -> f32 {
        let mut d2 = 0.0;
        for (xc, mc) in x[..C].iter().zip(&mean[..C]) {
            let d = f32::from(*xc) - mc;
            d2 += d * d;
        }
        d2
    }

    /// True if `x` is foreground under the (sorted) mixture `w, m, v` of one pixel.
    #[inline]
    fn classify<const C: usize>(&self, x: &[u8], w: &[f32], m: &[f32], v: &[f32]) -> bool {
        let mut wsum = 0.0f32;
        let mut p = 0.0f32;
        for j in 0..self.k {
            let wj = w[j];
            if wj <= 0.0 {
                break;
            }
            let inv_v = 1.0 / v[j];
            let d2 = Self::dist2::<C>(x, &m[j * C..(j + 1) * C]);
            // σ^−C for C = 1 or 3.
            let scale = if C == 1 {
                inv_v.sqrt()
            } else {
                inv_v * inv_v.sqrt()
            };
            p += wj * scale * (-0.5 * d2 * inv_v).exp();
            wsum += wj;
            if wsum > self.ratio {
                break;
            }
        }
        if wsum <= 0.0 {
            return true;
        }
        // P_fg u > (1 − P_fg) p / wsum, with p lacking the (2π)^(−C/2) factor.
        self.fg_level * wsum > self.norm * p
    }

    /// Classifies one row: `x` holds `W·C` bytes, `w, m, v` the row's mixtures, `out` `W` bytes.
    fn classify_row(&self, x: &[u8], w: &[f32], m: &[f32], v: &[f32], out: &mut [u8]) {
        if self.c == 1 {
            self.classify_row_c::<1>(x, w, m, v, out);
        } else {
            self.classify_row_c::<3>(x, w, m, v, out);
        }
    }

    fn classify_row_c<const C: usize>(
        &self,
        x: &[u8],
        w: &[f32],
        m: &[f32],
        v: &[f32],
        out: &mut [u8],
    ) {
        let (k, c) = (self.k, C);
        for ((((xs, ws), ms), vs), o) in x
            .chunks_exact(c)
            .zip(w.chunks_exact(k))
            .zip(m.chunks_exact(k * c))
            .zip(v.chunks_exact(k))
            .zip(out.iter_mut())
        {
            *o = if self.classify::<C>(xs, ws, ms, vs) {
                255
            } else {
                0
            };
        }
    }

    /// Updates one row, classifying each pixel first (pre-update model) when `out` is given.
    fn update_row(
        &self,
        x: &[u8],
        w: &mut [f32],
        m: &mut [f32],
        v: &mut [f32],
        out: Option<&mut [u8]>,
    ) {
        if self.c == 1 {
            self.update_row_c::<1>(x, w, m, v, out);
        } else {
            self.update_row_c::<3>(x, w, m, v, out);
        }
    }

    fn update_row_c<const C: usize>(
        &self,
        x: &[u8],
        w: &mut [f32],
        m: &mut [f32],
        v: &mut [f32],
        out: Option<&mut [u8]>,
    ) {
        let (k, c) = (self.k, C);
        let pixels = x
            .chunks_exact(c)
            .zip(w.chunks_exact_mut(k))
            .zip(m.chunks_exact_mut(k * c))
            .zip(v.chunks_exact_mut(k));
        match out {
            Some(out) => {
                for ((((xs, ws), ms), vs), o) in pixels.zip(out.iter_mut()) {
                    *o = if self.classify::<C>(xs, ws, ms, vs) {
                        255
                    } else {
                        0
                    };
                    self.update::<C>(xs, ws, ms, vs);
                }
            }
            None => {
                for (((xs, ws), ms), vs) in pixels {
                    self.update::<C>(xs, ws, ms, vs);
                }
            }
        }
    }

    /// One online update of the mixture `w, m, v` of one pixel with value `x`.
    #[inline]
    fn update<const C: usize>(&self, x: &[u8], w: &mut [f32], m: &mut [f32], v: &mut [f32]) {
        let (k, c, alpha) = (self.k, C, self.alpha);
        let mut matched = None;
        for j in 0..k {
            if w[j] <= 0.0 {
                break;
            }
            let d2 = Self::dist2::<C>(x, &m[j * c..(j + 1) * c]);
            if d2 < self.match2 * v[j] {
                matched = Some(j);
                break;
            }
        }
        let decay = 1.0 - alpha;
        for wj in w.iter_mut() {
            *wj *= decay;
        }
        let moved = match matched {
            Some(j) => {
                w[j] += alpha;
                let rho = (alpha / w[j]).min(1.0);
                let mut d2 = 0.0;
                for (mc, xc) in m[j * c..(j + 1) * c].iter_mut().zip(x) {
                    let xf = f32::from(*xc);
                    *mc += rho * (xf - *mc);
                    let d = xf - *mc;
                    d2 += d * d;
                }
                let var = v[j] + rho * (d2 * self.inv_c - v[j]);
                v[j] = var.clamp(self.min_var, self.max_var);
                j
            }
            None => {
                let j = k - 1;
                w[j] = self.new_weight;
                for (mc, xc) in m[j * c..(j + 1) * c].iter_mut().zip(x) {
                    *mc = f32::from(*xc);
                }
                v[j] = self.init_var;
                j
            }
        };
        let total: f32 = w.iter().sum();
        if total > 0.0 {
            let inv = 1.0 / total;
            for wj in w.iter_mut() {
                *wj *= inv;
            }
        }
        // Only component `moved` changed its key ω/σ relative to the others (the rest were scaled
        // by the same factor), so one pass of insertion towards either end restores the order.
        // ω_a/σ_a > ω_b/σ_b ⟺ ω_a² σ_b² > ω_b² σ_a² (no division).
        let before =
            |w: &[f32], v: &[f32], a: usize, b: usize| w[a] * w[a] * v[b] > w[b] * w[b] * v[a];
        let mut i = moved;
        while i > 0 && before(w, v, i, i - 1) {
            swap_components(w, m, v, c, i, i - 1);
            i -= 1;
        }
        while i + 1 < k && before(w, v, i + 1, i) {
            swap_components(w, m, v, c, i, i + 1);
            i += 1;
        }
    }
}

#[inline]
fn swap_components(w: &mut [f32], m: &mut [f32], v: &mut [f32], c: usize, a: usize, b: usize) {
    w.swap(a, b);
    v.swap(a, b);
    for ch in 0..c {
        m.swap(a * c + ch, b * c + ch);
    }
}

/// Per-pixel Gaussian-mixture background model (Stauffer & Grimson 1999).
///
/// Silhouettes by background subtraction (paper §4.3): a per-pixel Gaussian-mixture background
/// model after Stauffer & Grimson (CVPR 1999), classification against a uniform foreground
/// density, morphological clean-up of the binary mask, and import of precomputed masks.
///
/// # Model
///
/// Every pixel holds `K` Gaussian components (default 3, at most 5), each with a weight `ω`, a
/// per-channel mean `μ` (intensity levels, 0–255) and **one variance `σ²` shared by all channels
/// of the component** (intensity levels², the isotropic covariance `σ² I` of Stauffer & Grimson).
/// Frames are 8-bit gray (`C = 1`) or 8-bit RGB (`C = 3`).
///
/// Online update of one pixel value `x` (see [`BackgroundModel::update`]):
///
/// * `x` matches a component when its squared distance `d² = |x − μ|²` (summed over channels) is
///   below `λ² · C · σ²`, `λ` = [`BackgroundParams::match_sigmas`] (2.5): for a gray frame this is
///   "within 2.5 σ"; for colour it is OpenCV's original `BackgroundSubtractorMOG` test
///   (`d² < λ² Σ_c σ_c²`). The first match in the sorted order wins.
/// * Weights: `ω_k ← (1 − α) ω_k + α M_k` (`M_k` = 1 for the matched component, else 0).
/// * Matched component: `ρ = α / ω_k` (the common simplification of Stauffer & Grimson's
///   `ρ = α η(x; μ, σ)`, used e.g. by KaewTraKulPong & Bowden; clamped to ≤ 1),
///   `μ ← μ + ρ (x − μ)`, `σ² ← (1 − ρ) σ² + ρ |x − μ_new|² / C`, clamped to
///   [[`min_variance`](BackgroundParams::min_variance),
///   [`max_variance`](BackgroundParams::max_variance)].
/// * No match: the least probable component (last in the order) is replaced by one with mean
///   `x`, variance [`initial_variance`](BackgroundParams::initial_variance) and weight
///   `max(initial_weight, α)`.
/// * Weights are renormalised to sum 1 and components sorted by `ω / σ`, descending; the first
///   `B` components whose cumulative weight exceeds `T` =
///   [`background_ratio`](BackgroundParams::background_ratio) model the background.
///
/// # Classification (paper §4.3)
///
/// `p(x | bg) = Σ_{b ≤ B} ω_b N(x; μ_b, σ_b² I) / Σ_{b ≤ B} ω_b` is compared with the uniform
/// foreground density `u = 256^−C` weighted by the prior `P_fg` =
/// [`foreground_prior`](BackgroundParams::foreground_prior): a pixel is foreground when
/// `P_fg · u > (1 − P_fg) · p(x | bg)`. An untrained pixel (no component yet) is foreground.
/// Cast shadows are **not** modelled: a shadow that darkens the background beyond the model's
/// spread is foreground.
///
/// # Learning
///
/// * From empty-scene background frames: call [`BackgroundModel::update`] on each, or better
///   [`BackgroundModel::learn_from_frames`], whose learning rate starts at `1/(t+1)` so that the
///   first frames are averaged (≈ sample mean and variance) instead of being absorbed at `α`.
/// * From the sequence itself: the same online update on the frames as they stream
///   ([`BackgroundModel::classify_and_update_into`]). A person who stands still is absorbed
///   slowly: once the scene component's weight `(1 − ω_init)(1 − α)^t` drops below `T`, her
///   component joins the background set, after about `ln(T / (1 − ω_init)) / ln(1 − α)` frames
///   (≈ 30 frames, 1 s at 30 fps, with the defaults; lower `α` to keep her longer). A person who
///   keeps moving stays foreground. With [`learn_from_frames`] over a whole sequence of up to
///   `1/α` frames, the weights are the fractions of frames in which each value was seen, so the
///   walker stays foreground wherever the scene was visible in more than `T` of the frames.
///
/// Storage is structure-of-arrays `f32` (weights `W·H·K`, means `W·H·K·C`, variances `W·H·K`),
/// allocated once in [`BackgroundModel::new`]; no per-pixel or per-frame allocation follows.
/// With the `rayon` feature rows are processed in parallel; results are bit-identical to the
/// serial path because every pixel is independent.
///
/// [`learn_from_frames`]: BackgroundModel::learn_from_frames
#[derive(Debug, Clone)]
pub struct BackgroundModel {
    params: BackgroundParams,
    width: u32,
    height: u32,
    channels: usize,
    frames_seen: u64,
    /// `W·H·K` weights, pixel-major, components sorted by `ω/σ` descending.
    weights: Vec<f32>,
    /// `W·H·K·C` means, levels.
    means: Vec<f32>,
    /// `W·H·K` variances, levels².
    variances: Vec<f32>,
}

impl BackgroundModel {
    /// An empty (untrained) model for `width × height` frames of `channels` (1 or 3) channels.
    /// Allocates all buffers.
    ///
    /// # Errors
    /// [`VisionError::InvalidParameter`] for invalid `params`, a channel count other than 1 or 3,
    /// or a zero / too large size.
    pub fn new(width: u32, height: u32, channels: usize, params: BackgroundParams) -> Result<Self> {
        params.validate()?;
        check_channels(channels)?;
        if width == 0 || height == 0 {
            return Err(VisionError::InvalidParameter {
                name: "frame size",
                value: format!("{width}x{height}"),
                expected: "width and height > 0",
            });
        }
        let k = params.components;
        let n = (width as usize)
            .checked_mul(height as usize)
            .and_then(|n| n.checked_mul(k))
            .and_then(|n| n.checked_mul(channels).map(|nm| (n, nm)));
        let Some((nk, nkc)) = n else {
            return Err(VisionError::InvalidParameter {
                name: "frame size",
                value: format!("{width}x{height}"),
                expected: "a size whose model fits in memory",
            });
        };
        // Fallible allocation: a size that does not fit in memory is an error, not an abort.
        let alloc = |n: usize, value: f32| -> Result<Vec<f32>> {
            let mut v = Vec::new();
            v.try_reserve_exact(n)
                .map_err(|_| VisionError::InvalidParameter {
                    name: "frame size",
                    value: format!("{width}x{height}"),
                    expected: "a size whose model fits in memory",
                })?;
            v.resize(n, value);
            Ok(v)
        };
        Ok(Self {
            params,
            width,
            height,
            channels,
            frames_seen: 0,
            weights: alloc(nk, 0.0)?,
            means: alloc(nkc, 0.0)?,
            variances: alloc(nk, params.initial_variance)?,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &BackgroundParams {
        &self.params
    }

    /// Frame width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Frame height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Channels per pixel (1 or 3).
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Number of frames the model has been updated with.
    pub fn frames_seen(&self) -> u64 {
        self.frames_seen
    }

    /// Forgets everything learned (keeps the buffers).
    pub fn reset(&mut self) {
        self.weights.fill(0.0);
        self.means.fill(0.0);
        self.variances.fill(self.params.initial_variance);
        self.frames_seen = 0;
    }

    /// The warm-up learning rate `max(α, 1/(t+1))`, `t` = [`frames_seen`](Self::frames_seen):
    /// with it the first `1/α` frames are averaged with equal weight. Pass it to
    /// [`update_with_rate`](Self::update_with_rate) /
    /// [`classify_and_update_with_rate_into`](Self::classify_and_update_with_rate_into) to
    /// learn from a stream with the same schedule as [`learn_from_frames`](Self::learn_from_frames).
    pub fn warmup_rate(&self) -> f32 {
        let t = self.frames_seen as f64;
        (1.0 / (t + 1.0)).max(f64::from(self.params.learning_rate)) as f32
    }

    /// Number of background components `B` of pixel `(x, y)` (0 while untrained), or `None`
    /// outside the frame. For inspection and tests.
    pub fn background_components(&self, x: u32, y: u32) -> Option<usize> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let k = self.params.components;
        let i = (y as usize * self.width as usize + x as usize) * k;
        let mut cum = 0.0;
        for (b, w) in self.weights[i..i + k].iter().enumerate() {
            if *w <= 0.0 {
                return Some(b);
            }
            cum += w;
            if cum > self.params.background_ratio {
                return Some(b + 1);
            }
        }
        Some(k)
    }

    fn check_frame(&self, frame: &BackgroundFrame<'_>) -> Result<()> {
        if frame.channels != self.channels {
            return Err(VisionError::DimensionMismatch {
                what: "frame channels",
                expected: self.channels.to_string(),
                got: frame.channels.to_string(),
            });
        }
        if frame.width != self.width || frame.height != self.height {
            return Err(VisionError::DimensionMismatch {
                what: "frame size",
                expected: format!("{}x{}", self.width, self.height),
                got: format!("{}x{}", frame.width, frame.height),
            });
        }
        Ok(())
    }

    fn check_mask(&self, out: &GrayImage) -> Result<()> {
        if out.width() != self.width || out.height() != self.height {
            return Err(VisionError::DimensionMismatch {
                what: "output mask size",
                expected: format!("{}x{}", self.width, self.height),
                got: format!("{}x{}", out.width(), out.height()),
            });
        }
        Ok(())
    }

    /// One online update at the learning rate `α` of the parameters.
    ///
    /// # Errors
    /// [`VisionError::DimensionMismatch`] if the frame's size or channel count differs from the
    /// model's.
    pub fn update(&mut self, frame: BackgroundFrame<'_>) -> Result<()> {
        let alpha = self.params.learning_rate;
        self.update_with_rate(frame, alpha)
    }

    /// One online update at learning rate `rate` (in `(0, 1]`) instead of `α`.
    ///
    /// # Errors
    /// [`VisionError::DimensionMismatch`] for a frame of another size or channel count,
    /// [`VisionError::InvalidParameter`] for a rate outside `(0, 1]`.
    pub fn update_with_rate(&mut self, frame: BackgroundFrame<'_>, rate: f32) -> Result<()> {
        self.check_frame(&frame)?;
        check_rate("rate", rate)?;
        self.run_update(frame.data, rate, None);
        Ok(())
    }

    /// Learns from a batch of frames with the warm-up schedule `α_t = max(α, 1/(t+1))`
    /// (see [`warmup_rate`](Self::warmup_rate); `t` continues from
    /// [`frames_seen`](Self::frames_seen)). With `ρ = α/ω` this makes the first `1/α` frames an
    /// equal-weight average (each component's mean and variance ≈ the sample statistics of the
    /// values it matched), so ~30 empty-scene frames give a sound model. Applied to a sequence
    /// with a moving person, a pixel ends up background if it showed the scene more than
    /// `T` of the time. Returns the number of frames used.
    ///
    /// # Errors
    /// As [`update`](Self::update), for the first offending frame (the frames before it have
    /// been learned).
    pub fn learn_from_frames<'f, I>(&mut self, frames: I) -> Result<usize>
    where
        I: IntoIterator<Item = BackgroundFrame<'f>>,
    {
        let mut n = 0;
        for frame in frames {
            let rate = self.warmup_rate();
            self.update_with_rate(frame, rate)?;
            n += 1;
        }
        Ok(n)
    }

    /// Classifies `frame` into `out` (255 = foreground, 0 = background) without changing the
    /// model.
    ///
    /// # Errors
    /// [`VisionError::DimensionMismatch`] if the frame or `out` differs in size from the model,
    /// or the channel count differs.
    pub fn classify_into(&self, frame: BackgroundFrame<'_>, out: &mut GrayImage) -> Result<()> {
        self.check_frame(&frame)?;
        self.check_mask(out)?;
        let kern = Kernel::new(&self.params, self.channels, self.params.learning_rate);
        let (w, c, k) = (self.width as usize, self.channels, self.params.components);
        let row = |x: &[u8], wr: &[f32], mr: &[f32], vr: &[f32], or: &mut [u8]| {
            kern.classify_row(x, wr, mr, vr, or)
        };
        let out: &mut [u8] = out;
        #[cfg(feature = "rayon")]
        {
            frame
                .data
                .par_chunks(w * c)
                .zip(self.weights.par_chunks(w * k))
                .zip(self.means.par_chunks(w * k * c))
                .zip(self.variances.par_chunks(w * k).zip(out.par_chunks_mut(w)))
                .for_each(|(((x, wr), mr), (vr, or))| row(x, wr, mr, vr, or));
        }
        #[cfg(not(feature = "rayon"))]
        {
            frame
                .data
                .chunks(w * c)
                .zip(self.weights.chunks(w * k))
                .zip(self.means.chunks(w * k * c))
                .zip(self.variances.chunks(w * k).zip(out.chunks_mut(w)))
                .for_each(|(((x, wr), mr), (vr, or))| row(x, wr, mr, vr, or));
        }
        Ok(())
    }

    /// Classifies `frame` into `out` with the current model, then updates the model with it at
    /// rate `α`, in one pass over the pixels (the streaming use of Stauffer & Grimson).
    ///
    /// # Errors
    /// As [`classify_into`](Self::classify_into).
    pub fn classify_and_update_into(
        &mut self,
        frame: BackgroundFrame<'_>,
        out: &mut GrayImage,
    ) -> Result<()> {
        let alpha = self.params.learning_rate;
        self.classify_and_update_with_rate_into(frame, alpha, out)
    }

    /// As [`classify_and_update_into`](Self::classify_and_update_into) at learning rate `rate`
    /// (e.g. [`warmup_rate`](Self::warmup_rate)).
    ///
    /// # Errors
    /// As [`classify_into`](Self::classify_into); [`VisionError::InvalidParameter`] for a rate
    /// outside `(0, 1]`.
    pub fn classify_and_update_with_rate_into(
        &mut self,
        frame: BackgroundFrame<'_>,
        rate: f32,
        out: &mut GrayImage,
    ) -> Result<()> {
        self.check_frame(&frame)?;
        self.check_mask(out)?;
        check_rate("rate", rate)?;
        self.run_update(frame.data, rate, Some(out));
        Ok(())
    }

    fn run_update(&mut self, data: &[u8], rate: f32, out: Option<&mut GrayImage>) {
        let kern = Kernel::new(&self.params, self.channels, rate);
        let (w, c, k) = (self.width as usize, self.channels, self.params.components);
        let row = |x: &[u8], wr: &mut [f32], mr: &mut [f32], vr: &mut [f32], or| {
            kern.update_row(x, wr, mr, vr, or)
        };
        #[cfg(feature = "rayon")]
        {
            let rows = data
                .par_chunks(w * c)
                .zip(self.weights.par_chunks_mut(w * k))
                .zip(self.means.par_chunks_mut(w * k * c))
                .zip(self.variances.par_chunks_mut(w * k));
            match out {
                Some(out) => {
                    let out: &mut [u8] = out;
                    rows.zip(out.par_chunks_mut(w))
                        .for_each(|((((x, wr), mr), vr), or)| row(x, wr, mr, vr, Some(or)));
                }
                None => rows.for_each(|(((x, wr), mr), vr)| row(x, wr, mr, vr, None)),
            }
        }
        #[cfg(not(feature = "rayon"))]
        {
            let rows = data
                .chunks(w * c)
                .zip(self.weights.chunks_mut(w * k))
                .zip(self.means.chunks_mut(w * k * c))
                .zip(self.variances.chunks_mut(w * k));
            match out {
                Some(out) => {
                    let out: &mut [u8] = out;
                    rows.zip(out.chunks_mut(w))
                        .for_each(|((((x, wr), mr), vr), or)| row(x, wr, mr, vr, Some(or)));
                }
                None => rows.for_each(|(((x, wr), mr), vr)| row(x, wr, mr, vr, None)),
            }
        }
        self.frames_seen += 1;
    }
}
