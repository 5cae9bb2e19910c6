//! The settings of the two edge observations, [`CannyParams`] and [`EdgeMapParams`], and the
//! argument checks that every routine of the edge module shares.

use image::GrayImage;

use crate::{Result, VisionError};

/// Largest accepted Gaussian sigma, pixels (keeps automatic kernels below 200 taps).
pub const MAX_SIGMA_PX: f32 = 32.0;
/// Largest accepted explicit Gaussian kernel size, taps.
pub const MAX_KSIZE: usize = 201;

/// Parameters of [`canny_into`].
///
/// Thresholds are in units of the 3x3 Sobel gradient magnitude computed on 0..255 intensities
/// (kernel `[-1 0 1] x [1 2 1]`, so a vertical step of height `h` gives `|gx| = 4h`), exactly as
/// `cv2.Canny(img, low, high, apertureSize=3, L2gradient=l2)` interprets them.
///
/// [`canny_into`]: crate::canny_into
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
    /// How far, px, the detector's response at a pixel depends on the image around it before
    /// hysteresis: the Gaussian's half width, one for the Sobel gradient and one for the
    /// non-maximum suppression. (Hysteresis follows edges any distance.)
    pub fn reach_px(&self) -> u32 {
        let blur = if self.sigma > 0.0 {
            super::blur::kernel_taps(self.sigma, self.ksize) / 2
        } else {
            0
        };
        u32::try_from(blur).unwrap_or(u32::MAX).saturating_add(2)
    }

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
///
/// [`edge_map_into`]: crate::edge_map_into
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
pub(super) fn check_ksize(ksize: usize) -> Result<()> {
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

pub(super) fn check_range(
    name: &'static str,
    v: f32,
    max: f32,
    expected: &'static str,
) -> Result<()> {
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
pub(super) fn check_image(what: &'static str, img: &GrayImage) -> Result<(usize, usize)> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(VisionError::Empty { what });
    }
    Ok((w, h))
}

pub(super) fn check_same_size(
    what: &'static str,
    expected: (usize, usize),
    img: &GrayImage,
) -> Result<()> {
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
