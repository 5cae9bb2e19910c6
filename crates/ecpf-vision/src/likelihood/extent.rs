//! The silhouette-extent term of the likelihood: the four sides of the body's projection
//! ([`PixelExtent`], gathered by [`extend_by_caps`]) against those of the foreground mask
//! ([`SilhouetteExtent`]), charged by [`ExtentParams::penalty`] per camera.
//!
//! # Silhouette extent
//!
//! The silhouette term counts the model's samples that fall off the mask, and the uncovered
//! term the share of the mask the model leaves bare; a model a few per cent too small or too
//! far barely moves either (a share of the samples along the outline). Where the silhouette
//! ends is measured to a pixel, though, and on a body of known size its height in the image is
//! its distance: at 5.5 m, 10 cm along the line of sight moves the top and the bottom of a
//! standing body by 2 px each. So, optionally ([`ExtentParams`]), each camera compares the four
//! sides of the body's projection (the outermost rows and columns of its cylinders' end caps)
//! with those of the mask ([`SilhouetteExtent`]): `extent = weight · Σ ½ min((Δ/σ)², max_z²)`
//! over top, bottom, left and right, with `Δ` the side's miss in pixels and `σ`
//! [`ExtentParams::sigma_px`]. A side of the mask on the image border may be cut off, so the
//! model is charged there only for stopping short of it; `max_z` bounds what a wrong side costs
//! (a shadow under the feet, a limb lost in a real mask). An image term, it counts per camera.
//! The tracker judges a lost track by the SSDs alone
//! ([`ImageLikelihood::penalty_besides_ssd`](super::ImageLikelihood::penalty_besides_ssd)),
//! without this term.
//!
//! It is **off by default** (weight 0; `σ` 2 px and `max_z` 6 when it is turned on). It needs
//! a mask whose sides are the body's: on our own renders with their exact masks, weight 0.3
//! took the nine held-apart synthetic takes from 1 046 / 1 037 / 1 018 to 980 / 1 017 /
//! 1 009 mm and `walk` from 120 to 113 mm, so it was on by default. On the evaluation suite
//! (`ecpf eval`: another renderer, another body, clothes that widen the outline, shadows, masks
//! from the background model) it costs: weight 0.3 gives 250 mm, 0.1 243 mm, 0 228 / 235 mm
//! (particle seeds 0 / 1), 1 268 mm; on the real `sports2d-walk` 0.3 gives 24.5 / 70.3 px
//! (median / p90) and 0 22.3 / 64.4 px. Walk's five-seed means go from 61.8 / 62.7 / 64.8 to
//! 62.3 / 64.0 / 67.6 mm without it. Turn it on (`[tracker.likelihood.extent] weight = 0.3`)
//! only for masks as exact as a renderer's; the measurements are in `docs/EXPERIMENTS.md`.

use ecpf_core::{Pt3, Real};
use image::GrayImage;

use super::pinhole::Pinhole;

/// The silhouette-extent term of the likelihood (see the module docs): the four sides of the
/// body's projection against the mask's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExtentParams {
    /// Weight of the term (0 turns it off).
    pub weight: Real,
    /// Spread of each side of the projected body about the silhouette's, px.
    pub sigma_px: Real,
    /// Largest standardised miss `|Δ|/σ` a side is charged for: a side further off costs as
    /// much as one this far (a shadow or a lost limb in a real mask moves a side by tens of
    /// pixels).
    pub max_z: Real,
}

impl Default for ExtentParams {
    /// Off (weight 0); when turned on, 2 px, capped at 6 σ.
    fn default() -> Self {
        Self {
            weight: 0.0,
            sigma_px: 2.0,
            max_z: 6.0,
        }
    }
}

impl ExtentParams {
    /// The penalty `weight · Σ ½ min((Δ/σ)², max_z²)` over the four sides of the projected
    /// body `model` against the silhouette's `observed`. A side of the silhouette that touches
    /// the image border is charged only when the model's falls inside it.
    pub fn penalty(&self, model: &PixelExtent, observed: &SilhouetteExtent) -> Real {
        let e = &observed.extent;
        let sides = [
            (model.top - e.top, observed.clipped[0], -1.0),
            (model.bottom - e.bottom, observed.clipped[1], 1.0),
            (model.left - e.left, observed.clipped[2], -1.0),
            (model.right - e.right, observed.clipped[3], 1.0),
        ];
        let cap = self.max_z * self.max_z;
        let sum: Real = sides
            .into_iter()
            .map(|(d, clipped, outwards)| {
                // A clipped side: the body may reach past the border, not stop short of it.
                let d = if clipped { (-d * outwards).max(0.0) } else { d };
                let z = d / self.sigma_px;
                0.5 * (z * z).min(cap)
            })
            .sum();
        self.weight * sum
    }
}

/// The sides of a region in the image, px (pixel centres at integers, so a region that fills
/// row 0 has `top = −0.5`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelExtent {
    /// Upper edge (smallest y).
    pub top: Real,
    /// Lower edge (largest y).
    pub bottom: Real,
    /// Left edge (smallest x).
    pub left: Real,
    /// Right edge (largest x).
    pub right: Real,
}

impl PixelExtent {
    /// The extent of no point: every side infinitely far inside, so the first
    /// [`PixelExtent::include`] sets them all.
    pub const EMPTY: Self = Self {
        top: Real::INFINITY,
        bottom: Real::NEG_INFINITY,
        left: Real::INFINITY,
        right: Real::NEG_INFINITY,
    };

    /// Widens the extent to hold the point `(x, y)`.
    pub fn include(&mut self, x: Real, y: Real) {
        self.top = self.top.min(y);
        self.bottom = self.bottom.max(y);
        self.left = self.left.min(x);
        self.right = self.right.max(x);
    }
}

/// The extent of a foreground mask: its outermost foreground rows and columns. A speck of
/// noise moves a side as far as it lies; masks from the background model are cleaned of specks
/// ([`crate::clean_mask_into`]), and [`ExtentParams::max_z`] bounds what a wrong side costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilhouetteExtent {
    /// The sides, px.
    pub extent: PixelExtent,
    /// Whether each side (top, bottom, left, right) lies on the image border, where the
    /// silhouette may be cut off.
    pub clipped: [bool; 4],
}

impl SilhouetteExtent {
    /// The extent of the pixels of `mask` above 0; `None` when it has none.
    pub fn of(mask: &GrayImage) -> Option<Self> {
        let (w, h) = (mask.width() as usize, mask.height() as usize);
        // Whether each row and each column holds a foreground pixel.
        let mut rows = vec![false; h];
        let mut cols = vec![false; w];
        for (i, row) in mask.as_raw().chunks_exact(w.max(1)).enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if v > 0 {
                    rows[i] = true;
                    cols[j] = true;
                }
            }
        }
        let (top, bottom) = (
            rows.iter().position(|&r| r)?,
            rows.iter().rposition(|&r| r)?,
        );
        let (left, right) = (
            cols.iter().position(|&c| c)?,
            cols.iter().rposition(|&c| c)?,
        );
        Some(Self {
            extent: PixelExtent {
                top: top as Real - 0.5,
                bottom: bottom as Real + 0.5,
                left: left as Real - 0.5,
                right: right as Real + 0.5,
            },
            clipped: [top == 0, bottom + 1 == h, left == 0, right + 1 == w],
        })
    }
}
/// Widens `extent` to the projections of the two end caps of a cylinder of `radius_m` between
/// `a_cam` and `b_cam` (camera frame, both in front of the camera): each cap circle's
/// extremes across the rows and the columns, taken at its centre's depth (the circle's own
/// depth changes the projection by a share `radius / depth` of its size). Through a distorting
/// lens the extremes are mapped to pixels point by point; without one `extent` stays in
/// normalised image coordinates, for [`Pinhole::undistorted_to_pixels`] to map once.
pub(super) fn extend_by_caps(
    extent: &mut PixelExtent,
    pinhole: &Pinhole,
    a_cam: &Pt3,
    b_cam: &Pt3,
    radius_m: Real,
) {
    let Some(axis) = (b_cam - a_cam).try_normalize(1e-12) else {
        return;
    };
    // The circle perpendicular to the axis reaches `r·sqrt(1 − axis_y²)` along y.
    let reach_x = radius_m * (1.0 - axis.x * axis.x).max(0.0).sqrt();
    let reach_y = radius_m * (1.0 - axis.y * axis.y).max(0.0).sqrt();
    for c in [a_cam, b_cam] {
        let inv_z = 1.0 / c.z;
        let (x, y) = (c.x * inv_z, c.y * inv_z);
        let (dx, dy) = (reach_x * inv_z, reach_y * inv_z);
        for (u, v) in [(x, y - dy), (x, y + dy), (x - dx, y), (x + dx, y)] {
            if pinhole.distortion.is_none() {
                extent.include(u, v);
            } else {
                let (px, py) = pinhole.pixel(u as f32, v as f32);
                extent.include(Real::from(px), Real::from(py));
            }
        }
    }
}
