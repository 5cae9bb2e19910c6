//! The per-pixel Gaussian-mixture background model ([`BackgroundModel`]) and the frames it
//! learns from and classifies; the arithmetic of one pixel is in the sibling `kernel.rs`.

use super::kernel::Kernel;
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
    /// `τ`: the darkest a cast shadow may make the background, as a fraction of its
    /// brightness, in `(0, 1]`. A colour pixel that is foreground by the mixture but is one of
    /// its background colours darkened by a factor in `[τ, 1]`, with the same chromaticity, is
    /// background (the shadow test of OpenCV's `BackgroundSubtractorMOG2`, which uses 0.5).
    /// 1 turns the test off; gray frames never use it. Default 1 (off): at 0.5 it also takes
    /// clothing that is a darker shade of what lies behind it (a grey shirt before a grey
    /// wall) and tore holes in the silhouettes, on the real walk and on the evaluation suite
    /// (docs/EXPERIMENTS.md, "Cast shadows").
    pub shadow_brightness: f32,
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
            shadow_brightness: 1.0,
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
        check_rate("shadow_brightness", self.shadow_brightness)?;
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
/// Cast shadows: with [`shadow_brightness`](BackgroundParams::shadow_brightness) `τ` below 1,
/// a colour pixel that is foreground by the mixture but is one of its background colours
/// darkened by a factor in `[τ, 1]` with the same chromaticity is background (MOG2's test).
/// Otherwise (the default), and always in gray frames, a shadow that darkens the background
/// beyond the model's spread is foreground.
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
