//! [`ShapeContextParams`]: the log-polar bin geometry of the descriptors, and its checks.

use crate::{Result, VisionError};

/// Largest accepted `radial_bins × angular_bins` of a [`ShapeContextParams`].
pub const MAX_SHAPE_CONTEXT_BINS: usize = 4096;
/// Geometry of the log-polar histogram of a shape context.
///
/// Radii are in units of the mean pairwise distance of the point set. The radial bin edges are
/// `radial_bins` log-spaced radii from `r_inner` to `r_outer` (Belongie's convention): bin 0 is
/// the disc `[0, r_inner)`, bin `b ≥ 1` the ring `[e_{b-1}, e_b)` with
/// `e_b = r_inner · (r_outer / r_inner)^(b / (radial_bins − 1))`, so the defaults give the
/// edges 0.125, 0.25, 0.5, 1, 2. Points at distance ≥ `r_outer` (or at distance 0) fall in no
/// bin. Angular bin `a` covers image-frame directions `[a, a + 1) · 2π / angular_bins`,
/// measured from +x towards +y (with y pointing down, that is clockwise on screen).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShapeContextParams {
    /// Number of log-spaced radial bins (default 5), ≥ 1.
    pub radial_bins: usize,
    /// Number of angular bins (default 12), ≥ 1.
    pub angular_bins: usize,
    /// Outer radius of the innermost bin, in mean pairwise distances (default 0.125).
    pub r_inner: f32,
    /// Outer radius of the outermost bin, in mean pairwise distances (default 2.0).
    pub r_outer: f32,
}

impl Default for ShapeContextParams {
    fn default() -> Self {
        Self {
            radial_bins: 5,
            angular_bins: 12,
            r_inner: 0.125,
            r_outer: 2.0,
        }
    }
}

impl ShapeContextParams {
    /// Number of histogram bins, `radial_bins × angular_bins` (60 by default).
    pub fn bins(&self) -> usize {
        self.radial_bins.saturating_mul(self.angular_bins)
    }

    /// Checks `radial_bins, angular_bins ≥ 1`, `bins() ≤` [`MAX_SHAPE_CONTEXT_BINS`] and
    /// `0 < r_inner < r_outer`, both finite; returns [`VisionError::InvalidParameter`]
    /// otherwise.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value: String, expected| {
            Err(VisionError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if self.radial_bins == 0 {
            return bad("radial_bins", self.radial_bins.to_string(), "at least 1");
        }
        if self.angular_bins == 0 {
            return bad("angular_bins", self.angular_bins.to_string(), "at least 1");
        }
        if self.bins() > MAX_SHAPE_CONTEXT_BINS {
            return bad(
                "radial_bins × angular_bins",
                self.bins().to_string(),
                "at most 4096 bins",
            );
        }
        if !(self.r_inner.is_finite() && self.r_inner > 0.0) {
            return bad("r_inner", self.r_inner.to_string(), "finite and > 0");
        }
        if !(self.r_outer.is_finite() && self.r_outer > self.r_inner) {
            return bad("r_outer", self.r_outer.to_string(), "finite and > r_inner");
        }
        Ok(())
    }
}
