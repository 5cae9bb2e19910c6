//! [`Pinhole`]: a camera's projection from normalised image coordinates to pixels in `f32`, with
//! its lens distortion, for the likelihood's sampling loops.

use ecpf_core::{Camera, Pt3, Real};

use super::PixelExtent;

/// A camera's projection from normalised image coordinates to pixels, in `f32` for the
/// sampling loops.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pinhole {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    /// The lens distortion, when it is not zero.
    pub(super) distortion: Option<ecpf_core::Distortion>,
}

impl Pinhole {
    pub(super) fn of(camera: &Camera) -> Self {
        let k = camera.intrinsics();
        let d = camera.distortion();
        Self {
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            distortion: (!d.is_zero()).then_some(*d),
        }
    }

    /// Normalised image coordinates `(X/Z, Y/Z)` of camera-frame points, or `None` if one is
    /// not in front of the camera.
    #[inline]
    pub(super) fn normalise_all<const N: usize>(&self, points: &[Pt3; N]) -> Option<[[f32; 2]; N]> {
        let mut out = [[0.0f32; 2]; N];
        for (o, p) in out.iter_mut().zip(points) {
            if p.z.is_nan() || p.z <= ecpf_core::MIN_DEPTH_M {
                return None;
            }
            *o = [(p.x / p.z) as f32, (p.y / p.z) as f32];
        }
        Some(out)
    }

    /// An extent gathered in normalised image coordinates by [`extend_by_caps`] for a lens
    /// without distortion, in pixels (the map is affine and increasing, so the sides stay
    /// sides); through a distorting lens it is in pixels already and is returned as it is.
    ///
    /// [`extend_by_caps`]: super::extent::extend_by_caps
    pub(super) fn undistorted_to_pixels(&self, e: PixelExtent) -> PixelExtent {
        if self.distortion.is_some() {
            return e;
        }
        let (fx, fy, cx, cy) = (
            Real::from(self.fx),
            Real::from(self.fy),
            Real::from(self.cx),
            Real::from(self.cy),
        );
        PixelExtent {
            top: fy * e.top + cy,
            bottom: fy * e.bottom + cy,
            left: fx * e.left + cx,
            right: fx * e.right + cx,
        }
    }

    /// [`Pinhole::pixel`] of each point, in place, for the likelihood's `pixels` (which calls it
    /// through an AVX2 build). The lens test is loop-invariant, so the compiler takes it out of
    /// the loop and vectorises each branch.
    #[inline(always)]
    pub(super) fn pixels_kernel(&self, points: &mut [[f32; 2]]) {
        for p in points {
            let (x, y) = self.pixel(p[0], p[1]);
            *p = [x, y];
        }
    }

    /// The pixel of normalised image coordinates (distorted when the lens is).
    #[inline(always)]
    pub(super) fn pixel(&self, x: f32, y: f32) -> (f32, f32) {
        let (x, y) = match &self.distortion {
            None => (x, y),
            Some(d) => {
                let (xd, yd) = d.distort(Real::from(x), Real::from(y));
                (xd as f32, yd as f32)
            }
        };
        (self.fx * x + self.cx, self.fy * y + self.cy)
    }
}
