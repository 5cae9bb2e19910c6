//! Self-occlusion of the edge samples ([`LikelihoodParams::self_occlusion`]): each cylinder seen
//! from a camera as an [`Occluder`], and the test whether another one hides a sample.
//!
//! # Self-occlusion
//!
//! Eq. (14) samples every cylinder's two contours, also where a nearer cylinder hides them: a
//! far leg's outline behind the near leg, the torso's behind a swinging arm. There the image
//! shows the nearer cylinder's inside, with no edge, so the samples read misses whichever
//! limb is in front. Optionally ([`LikelihoodParams::self_occlusion`]), an edge sample is left
//! out when it falls within another cylinder's projected side band (between its contours; the
//! flat end caps are ignored) and that cylinder's near surface there is nearer the camera than
//! the sample; `SSD_e` is then the mean over the samples left. The silhouette terms are
//! unchanged (the union of the cylinders casts the same outline). Each sample is tested
//! against the other nine cylinders' bounding boxes first.
//!
//! It is off by default, as in the paper: it improves the posture and the nine held-apart takes
//! (898 / 913 / 944 against 955 / 955 / 934 mm) but puts `walk`'s distance further off (111 /
//! 112 / 112 against 106 / 108 / 109 mm); the measurements are in `docs/EXPERIMENTS.md`.
//!
//! [`LikelihoodParams::self_occlusion`]: super::LikelihoodParams::self_occlusion

use ecpf_core::Camera;

use crate::raster::Cylinder;

/// A cylinder seen from one camera, for the self-occlusion test of edge samples: its axis
/// ends in normalised image coordinates with their depths, its radius, and its projected side
/// band's bounding box. `valid` is false for a cylinder with an end at or behind the camera
/// plane (it hides nothing).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Occluder {
    valid: bool,
    a: [f32; 2],
    b: [f32; 2],
    /// Depths of the axis ends, m.
    za: f32,
    zb: f32,
    radius_m: f32,
    /// The radius in normalised image units at each end.
    ra: f32,
    rb: f32,
    /// Bounding box of the side band, normalised image units.
    lo: [f32; 2],
    hi: [f32; 2],
}

impl Occluder {
    pub(super) fn of(camera: &Camera, cylinder: &Cylinder) -> Self {
        let a = camera.to_camera(&cylinder.start_in_world);
        let b = camera.to_camera(&cylinder.end_in_world);
        if !(a.z > ecpf_core::MIN_DEPTH_M && b.z > ecpf_core::MIN_DEPTH_M) {
            return Self::default();
        }
        let r = cylinder.radius_m as f32;
        let (za, zb) = (a.z as f32, b.z as f32);
        let pa = [a.x as f32 / za, a.y as f32 / za];
        let pb = [b.x as f32 / zb, b.y as f32 / zb];
        let (ra, rb) = (r / za, r / zb);
        let reach = ra.max(rb);
        Self {
            valid: true,
            a: pa,
            b: pb,
            za,
            zb,
            radius_m: r,
            ra,
            rb,
            lo: [pa[0].min(pb[0]) - reach, pa[1].min(pb[1]) - reach],
            hi: [pa[0].max(pb[0]) + reach, pa[1].max(pb[1]) + reach],
        }
    }

    /// Whether the point `u` (normalised image coordinates) at depth `z` lies behind this
    /// cylinder's near surface: `u` falls in the band between the projected contours (the
    /// flat end caps are left out), and the surface there, at the axis's depth less the
    /// radius's share `sqrt(1 − (d/r)²)` at distance `d` from the projected axis, is nearer.
    #[inline]
    fn hides(&self, u: [f32; 2], z: f32) -> bool {
        if !self.valid
            || u[0] < self.lo[0]
            || u[1] < self.lo[1]
            || u[0] > self.hi[0]
            || u[1] > self.hi[1]
        {
            return false;
        }
        let ab = [self.b[0] - self.a[0], self.b[1] - self.a[1]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1];
        if len2 <= 0.0 {
            return false;
        }
        let ap = [u[0] - self.a[0], u[1] - self.a[1]];
        let t = (ap[0] * ab[0] + ap[1] * ab[1]) / len2;
        if !(0.0..=1.0).contains(&t) {
            return false;
        }
        let (dx, dy) = (ap[0] - ab[0] * t, ap[1] - ab[1] * t);
        let r = self.ra + (self.rb - self.ra) * t;
        let q = (dx * dx + dy * dy) / (r * r);
        q < 1.0 && self.za + (self.zb - self.za) * t - self.radius_m * (1.0 - q).sqrt() < z
    }
}

/// Whether a cylinder other than the `own` one hides the point `u` at depth `z`.
#[inline]
pub(super) fn hidden(occluders: &[Occluder], own: usize, u: [f32; 2], z: f32) -> bool {
    occluders
        .iter()
        .enumerate()
        .any(|(k, o)| k != own && o.hides(u, z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecpf_core::Pt3;

    #[test]
    fn a_cylinder_hides_what_lies_behind_its_side_band_only() {
        // A cylinder of radius 0.1 m along the camera's x axis, 5 m in front of it.
        let camera = Camera::new(
            "c",
            640,
            480,
            ecpf_core::Intrinsics {
                fx: 500.0,
                fy: 500.0,
                cx: 320.0,
                cy: 240.0,
            },
            ecpf_core::Distortion::default(),
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0, 0.0, 0.0],
        )
        .unwrap();
        let bar = Occluder::of(
            &camera,
            &Cylinder {
                start_in_world: Pt3::new(-0.5, 0.0, 5.0),
                end_in_world: Pt3::new(0.5, 0.0, 5.0),
                radius_m: 0.1,
            },
        );
        // On the axis the near surface is at 4.9 m.
        assert!(bar.hides([0.0, 0.0], 5.5));
        assert!(bar.hides([0.0, 0.0], 4.91));
        assert!(!bar.hides([0.0, 0.0], 4.89));
        // Half the radius off the axis (0.01 in normalised units) the surface is at
        // 5 − 0.1·√0.75 ≈ 4.913 m.
        assert!(bar.hides([0.05, 0.01], 4.92));
        assert!(!bar.hides([0.05, 0.01], 4.91));
        // Outside the band across, or beyond the flat ends along, nothing is hidden.
        assert!(!bar.hides([0.0, 0.021], 9.0));
        assert!(!bar.hides([0.11, 0.0], 9.0));
        // A cylinder reaching behind the camera hides nothing; nor does a point's own one.
        let through = Occluder::of(
            &camera,
            &Cylinder {
                start_in_world: Pt3::new(0.0, 0.0, -1.0),
                end_in_world: Pt3::new(0.0, 0.0, 3.0),
                radius_m: 0.1,
            },
        );
        assert!(!through.hides([0.0, 0.0], 9.0));
        assert!(hidden(&[through, bar], 0, [0.0, 0.0], 5.5));
        assert!(!hidden(&[through, bar], 1, [0.0, 0.0], 5.5));
    }
}
