//! Calibrated pinhole cameras with OpenCV's `[k1 k2 p1 p2 k3]` distortion, world-to-camera
//! extrinsics exactly as the sequence format stores them (`X_cam = R · X_world + t`, metres;
//! camera axes x right, y down, z forward). A multi-camera rig is a slice of [`Camera`]s.

use nalgebra::{Matrix3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::math::{Iso3, Pt2, Pt3, Real, Rot3, Vec3};

/// Points closer to the image plane than this (in metres, along the optical axis) do not
/// project.
pub const MIN_DEPTH_M: Real = 1e-6;

/// Pinhole intrinsics in pixels, OpenCV convention (pixel centres at integer coordinates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along x, px.
    pub fx: Real,
    /// Focal length along y, px.
    pub fy: Real,
    /// Principal point x, px.
    pub cx: Real,
    /// Principal point y, px.
    pub cy: Real,
}

/// OpenCV's distortion coefficients `[k1, k2, p1, p2, k3]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion(pub [Real; 5]);

impl Distortion {
    /// Whether all coefficients are zero (projection then skips the polynomial).
    pub fn is_zero(&self) -> bool {
        self.0.iter().all(|&k| k == 0.0)
    }

    /// Applies the distortion to normalised image coordinates `(x, y) = (X/Z, Y/Z)`.
    #[inline]
    pub fn distort(&self, x: Real, y: Real) -> (Real, Real) {
        let [k1, k2, p1, p2, k3] = self.0;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (xd, yd)
    }

    /// Inverts [`Distortion::distort`] by fixed-point iteration, as OpenCV's
    /// `undistortPoints` does, until the step is below 1e-12 or 50 iterations.
    pub fn undistort(&self, xd: Real, yd: Real) -> (Real, Real) {
        if self.is_zero() {
            return (xd, yd);
        }
        let [k1, k2, p1, p2, k3] = self.0;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..50 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            if radial.abs() < 1e-12 {
                break;
            }
            let nx = (xd - dx) / radial;
            let ny = (yd - dy) / radial;
            let step = (nx - x).abs().max((ny - y).abs());
            x = nx;
            y = ny;
            if step < 1e-12 {
                break;
            }
        }
        (x, y)
    }
}

/// A calibrated camera: image size, intrinsics, distortion and `camera_from_world`.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    name: String,
    width_px: u32,
    height_px: u32,
    intrinsics: Intrinsics,
    distortion: Distortion,
    camera_from_world: Iso3,
    rotation_error: Real,
}

/// Largest deviation from orthonormality accepted for a rotation matrix (after the file's
/// rounding).
pub const ROTATION_TOLERANCE: Real = 1e-6;

impl Camera {
    /// Builds and validates a camera. `rotation` and `translation_m` are the format's
    /// world-to-camera `R` and `t`.
    ///
    /// Every number must be finite, the size and focal lengths positive, and `R` a rotation:
    /// `‖RᵀR − I‖∞ ≤ 1e-6` and `det R > 0`. A matrix within that tolerance is
    /// re-orthonormalised; [`Camera::rotation_error`] tells how far it was, so a reader can warn
    /// beyond 1e-9. Errors name the field as `camera.<field>` (prefix it with the camera's place
    /// in the file).
    pub fn new(
        name: impl Into<String>,
        width_px: u32,
        height_px: u32,
        intrinsics: Intrinsics,
        distortion: Distortion,
        rotation: [[Real; 3]; 3],
        translation_m: [Real; 3],
    ) -> Result<Self> {
        let finite = |field: &str, v: Real| -> Result<()> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(CoreError::NonFinite {
                    field: field.to_string(),
                    value: v,
                })
            }
        };
        if width_px == 0 || height_px == 0 {
            return Err(CoreError::OutOfRange {
                field: if width_px == 0 { "width" } else { "height" }.to_string(),
                value: 0.0,
                expected: "a positive number of pixels".to_string(),
            });
        }
        for (field, v) in [
            ("fx", intrinsics.fx),
            ("fy", intrinsics.fy),
            ("cx", intrinsics.cx),
            ("cy", intrinsics.cy),
        ] {
            finite(field, v)?;
        }
        for (field, v) in [("fx", intrinsics.fx), ("fy", intrinsics.fy)] {
            if v <= 0.0 {
                return Err(CoreError::OutOfRange {
                    field: field.to_string(),
                    value: v,
                    expected: "a focal length > 0 px".to_string(),
                });
            }
        }
        for (i, &k) in distortion.0.iter().enumerate() {
            finite(&format!("distortion[{i}]"), k)?;
        }
        for (r, row) in rotation.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                finite(&format!("rotation[{r}][{c}]"), v)?;
            }
        }
        for (i, &v) in translation_m.iter().enumerate() {
            finite(&format!("translation[{i}]"), v)?;
        }
        let m = Matrix3::from_fn(|r, c| rotation[r][c]);
        let rotation_error = (m.transpose() * m - Matrix3::identity()).abs().max();
        let det = m.determinant();
        if rotation_error > ROTATION_TOLERANCE || det <= 0.0 {
            return Err(CoreError::NotARotation {
                field: "rotation".to_string(),
                reason: format!(
                    "max |RᵀR − I| = {rotation_error:.3e} (tolerance {ROTATION_TOLERANCE:.0e}), det = {det:.6}"
                ),
            });
        }
        let rot = Rot3::from_matrix(&m);
        let camera_from_world = Iso3::from_parts(
            Translation3::new(translation_m[0], translation_m[1], translation_m[2]),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        Ok(Self {
            name: name.into(),
            width_px,
            height_px,
            intrinsics,
            distortion,
            camera_from_world,
            rotation_error,
        })
    }

    /// A distortion-free camera at `camera_from_world`, for synthetic scenes and tests.
    pub fn ideal(
        name: impl Into<String>,
        width_px: u32,
        height_px: u32,
        intrinsics: Intrinsics,
        camera_from_world: Iso3,
    ) -> Result<Self> {
        let m = camera_from_world.rotation.to_rotation_matrix();
        let r = m.matrix();
        let t = camera_from_world.translation.vector;
        Self::new(
            name,
            width_px,
            height_px,
            intrinsics,
            Distortion::default(),
            [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
            [t.x, t.y, t.z],
        )
    }

    /// A distortion-free camera at `eye_in_world` looking at `target_in_world`, with the image's
    /// "up" towards world +z.
    pub fn look_at(
        name: impl Into<String>,
        width_px: u32,
        height_px: u32,
        intrinsics: Intrinsics,
        eye_in_world: Pt3,
        target_in_world: Pt3,
    ) -> Result<Self> {
        let forward = (target_in_world - eye_in_world)
            .try_normalize(1e-12)
            .ok_or_else(|| CoreError::OutOfRange {
                field: "look_at.target".to_string(),
                value: 0.0,
                expected: "a target distinct from the eye".to_string(),
            })?;
        let right = forward
            .cross(&Vec3::z())
            .try_normalize(1e-9)
            .ok_or_else(|| CoreError::OutOfRange {
                field: "look_at.target".to_string(),
                value: forward.z,
                expected: "a viewing direction that is not vertical".to_string(),
            })?;
        let down = forward.cross(&right);
        // Rows of camera_from_world's rotation are the camera axes in world coordinates.
        let r = Matrix3::from_rows(&[right.transpose(), down.transpose(), forward.transpose()]);
        let t = -(r * eye_in_world.coords);
        Self::new(
            name,
            width_px,
            height_px,
            intrinsics,
            Distortion::default(),
            [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
            [t.x, t.y, t.z],
        )
    }

    /// The camera of a window of this camera's image, `width_px × height_px` with its top-left
    /// corner at pixel `(x0_px, y0_px)`: the same pose, focal lengths and distortion, the
    /// principal point moved by the corner, so that every point projects to its pixel in the
    /// full image minus the corner. A window of no pixels is an error.
    pub fn cropped(&self, x0_px: u32, y0_px: u32, width_px: u32, height_px: u32) -> Result<Self> {
        if width_px == 0 || height_px == 0 {
            return Err(CoreError::OutOfRange {
                field: if width_px == 0 { "width" } else { "height" }.to_string(),
                value: 0.0,
                expected: "a window of at least one pixel".to_string(),
            });
        }
        let mut window = self.clone();
        window.width_px = width_px;
        window.height_px = height_px;
        window.intrinsics.cx -= Real::from(x0_px);
        window.intrinsics.cy -= Real::from(y0_px);
        Ok(window)
    }

    /// The camera's name (the format's `name`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Image width, px.
    pub fn width_px(&self) -> u32 {
        self.width_px
    }

    /// Image height, px.
    pub fn height_px(&self) -> u32 {
        self.height_px
    }

    /// Pinhole intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Distortion coefficients.
    pub fn distortion(&self) -> &Distortion {
        &self.distortion
    }

    /// World-to-camera transform.
    pub fn camera_from_world(&self) -> &Iso3 {
        &self.camera_from_world
    }

    /// Camera-to-world transform.
    pub fn world_from_camera(&self) -> Iso3 {
        self.camera_from_world.inverse()
    }

    /// Optical centre in the world, m.
    pub fn center_in_world(&self) -> Pt3 {
        self.world_from_camera() * Pt3::origin()
    }

    /// `max |RᵀR − I|` of the rotation as given, before re-orthonormalisation.
    pub fn rotation_error(&self) -> Real {
        self.rotation_error
    }

    /// World point to camera coordinates, m.
    #[inline]
    pub fn to_camera(&self, point_in_world: &Pt3) -> Pt3 {
        self.camera_from_world * point_in_world
    }

    /// Projects a point in camera coordinates to pixels (with distortion). `None` when it is
    /// not in front of the camera (depth below [`MIN_DEPTH_M`]).
    #[inline]
    pub fn project_camera_point(&self, point_in_camera: &Pt3) -> Option<Pt2> {
        let z = point_in_camera.z;
        if z.is_nan() || z <= MIN_DEPTH_M {
            return None;
        }
        let x = point_in_camera.x / z;
        let y = point_in_camera.y / z;
        let (xd, yd) = if self.distortion.is_zero() {
            (x, y)
        } else {
            self.distortion.distort(x, y)
        };
        let k = &self.intrinsics;
        Some(Pt2::new(k.fx * xd + k.cx, k.fy * yd + k.cy))
    }

    /// Projects a world point to pixels. `None` when it is behind the camera.
    #[inline]
    pub fn project(&self, point_in_world: &Pt3) -> Option<Pt2> {
        self.project_camera_point(&self.to_camera(point_in_world))
    }

    /// Whether a pixel position lies inside the image (pixel centres at integer coordinates,
    /// so the image spans `[-0.5, width - 0.5)`).
    #[inline]
    pub fn in_image(&self, pixel: &Pt2) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x < self.width_px as Real - 0.5
            && pixel.y < self.height_px as Real - 0.5
    }

    /// Removes the distortion of a pixel: the normalised image coordinates `(X/Z, Y/Z)` of the
    /// ray through it.
    pub fn undistort_pixel(&self, pixel: &Pt2) -> (Real, Real) {
        let k = &self.intrinsics;
        let xd = (pixel.x - k.cx) / k.fx;
        let yd = (pixel.y - k.cy) / k.fy;
        self.distortion.undistort(xd, yd)
    }

    /// The unit viewing ray through a pixel, in world coordinates.
    pub fn ray_in_world(&self, pixel: &Pt2) -> Vec3 {
        let (x, y) = self.undistort_pixel(pixel);
        // The vector has z = 1, so its norm is at least 1.
        let v = Vec3::new(x, y, 1.0);
        let ray_in_camera = v / v.norm();
        self.camera_from_world.rotation.inverse() * ray_in_camera
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intrinsics() -> Intrinsics {
        Intrinsics {
            fx: 760.0,
            fy: 760.0,
            cx: 322.0,
            cy: 242.0,
        }
    }

    const FORMAT_R: [[Real; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];

    #[test]
    fn format_example_camera_projects_the_origin_below_centre() {
        // The format's example: camera 5 m in front, 1 m up, looking along world +y.
        let cam = Camera::new(
            "cam1",
            644,
            484,
            intrinsics(),
            Distortion::default(),
            FORMAT_R,
            [0.0, 1.0, 5.0],
        )
        .unwrap();
        let p = cam.project(&Pt3::new(0.0, 0.0, 0.0)).unwrap();
        // X_cam = (0, 1, 5): 1 m below the axis at 5 m.
        assert!((p.x - 322.0).abs() < 1e-9);
        assert!((p.y - (242.0 + 760.0 / 5.0)).abs() < 1e-9);
        assert!(cam.project(&Pt3::new(0.0, -10.0, 0.0)).is_none());
    }

    #[test]
    fn invalid_calibration_is_refused_with_the_field() {
        let mut k = intrinsics();
        k.fx = 0.0;
        let err =
            Camera::new("c", 10, 10, k, Distortion::default(), FORMAT_R, [0.0; 3]).unwrap_err();
        assert!(err.to_string().contains("fx"), "{err}");
        let bad_r = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        let err = Camera::new(
            "c",
            10,
            10,
            intrinsics(),
            Distortion::default(),
            bad_r,
            [0.0; 3],
        )
        .unwrap_err();
        assert!(matches!(err, CoreError::NotARotation { .. }), "{err}");
        let scaled = [[1.01, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
        assert!(
            Camera::new(
                "c",
                10,
                10,
                intrinsics(),
                Distortion::default(),
                scaled,
                [0.0; 3]
            )
            .is_err()
        );
        let err = Camera::new(
            "c",
            10,
            10,
            intrinsics(),
            Distortion([0.0, Real::NAN, 0.0, 0.0, 0.0]),
            FORMAT_R,
            [0.0; 3],
        )
        .unwrap_err();
        assert!(err.to_string().contains("distortion[1]"), "{err}");
    }

    #[test]
    fn undistort_inverts_distort() {
        let d = Distortion([-0.3172978596, 0.1387289551, 0.001, -0.002, 0.01]);
        for &(x, y) in &[(0.1, -0.2), (0.3, 0.25), (-0.4, 0.1), (0.0, 0.0)] {
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = d.undistort(xd, yd);
            assert!((xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9, "{x} {y}");
        }
    }

    #[test]
    fn look_at_centres_the_target() {
        let cam = Camera::look_at(
            "c",
            644,
            484,
            intrinsics(),
            Pt3::new(3.0, -4.0, 1.5),
            Pt3::new(0.0, 0.0, 1.0),
        )
        .unwrap();
        let p = cam.project(&Pt3::new(0.0, 0.0, 1.0)).unwrap();
        assert!((p.x - 322.0).abs() < 1e-9 && (p.y - 242.0).abs() < 1e-9);
        // World up projects upwards in the image (smaller y).
        let above = cam.project(&Pt3::new(0.0, 0.0, 2.0)).unwrap();
        assert!(above.y < p.y);
        let ray = cam.ray_in_world(&p);
        let expected = (Pt3::new(0.0, 0.0, 1.0) - cam.center_in_world())
            .try_normalize(1e-12)
            .unwrap();
        assert!((ray - expected).norm() < 1e-9);
    }
}
