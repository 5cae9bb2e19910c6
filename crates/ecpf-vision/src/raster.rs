//! The CPU cylinder rasteriser: projects the body's ten cylinders through a camera (with
//! distortion) into occluding-contour lines, end caps, a mask, a label image, a depth buffer
//! and a shaded RGB rendering.
//!
//! Filling is exact ray casting: every pixel's viewing ray (undistorted once per camera into a
//! [`RayTable`]) is intersected with each capped cylinder whose projected bounding box contains
//! it, and the nearest hit wins. Contours are the cylinder's two *contour generators*, the
//! surface lines where viewing rays graze the cylinder, computed in 3D and projected point by
//! point, so distortion bends them correctly.

use ecpf_core::{BodyModel, BodyState, Camera, Pt2, Pt3, Real, SEGMENT_COUNT, Segment, Vec3};
use image::{GrayImage, Rgb, RgbImage};

use crate::error::{Result, VisionError};

/// Label value of pixels that show no body segment.
pub const NO_SEGMENT: u8 = 255;

/// One body segment as a capped cylinder in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    /// Centre of the proximal cap, world, m.
    pub start_in_world: Pt3,
    /// Centre of the distal cap, world, m.
    pub end_in_world: Pt3,
    /// Radius, m.
    pub radius_m: Real,
}

impl Cylinder {
    /// Length, m.
    pub fn length_m(&self) -> Real {
        (self.end_in_world - self.start_in_world).norm()
    }
}

/// The ten cylinders of `model` in `state`, indexed by [`Segment::index`].
pub fn body_cylinders(model: &BodyModel, state: &BodyState) -> [Cylinder; SEGMENT_COUNT] {
    let skeleton = model.forward_kinematics(state);
    Segment::ALL.map(|segment| {
        let (a, b) = segment.joints();
        Cylinder {
            start_in_world: skeleton.joint(a),
            end_in_world: skeleton.joint(b),
            radius_m: model.shape().radius_m(segment),
        }
    })
}

/// The two contour generators of a cylinder seen from a viewpoint: surface lines parallel to
/// the axis along which viewing rays are tangent to it. `None` when the viewpoint is inside the
/// infinite cylinder or on its axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContourLines {
    /// First contour line: start and end point, world, m.
    pub first: (Pt3, Pt3),
    /// Second contour line: start and end point, world, m.
    pub second: (Pt3, Pt3),
    /// Unit vector perpendicular to the axis and to the direction of view, world: the
    /// cylinder's width direction as seen from the viewpoint.
    pub across: Vec3,
}

/// Contour generators of `cylinder` seen from `viewpoint_in_world` (the camera centre).
pub fn contour_lines(cylinder: &Cylinder, viewpoint_in_world: &Pt3) -> Option<ContourLines> {
    let axis = cylinder.end_in_world - cylinder.start_in_world;
    let length = axis.norm();
    if length <= 0.0 {
        return None;
    }
    let d = axis / length;
    let v = viewpoint_in_world - cylinder.start_in_world;
    let v_perp = v - d * v.dot(&d);
    let h = v_perp.norm();
    let r = cylinder.radius_m;
    if h <= r {
        return None;
    }
    let u = v_perp / h;
    let w = d.cross(&u);
    // Tangent points of the cross-section circle seen from distance h: cos θ = r / h.
    let c = r / h;
    let s = (1.0 - c * c).sqrt();
    let n1 = u * c + w * s;
    let n2 = u * c - w * s;
    let a = cylinder.start_in_world;
    let b = cylinder.end_in_world;
    Some(ContourLines {
        first: (a + n1 * r, b + n1 * r),
        second: (a + n2 * r, b + n2 * r),
        across: w,
    })
}

/// Per-pixel viewing rays of a camera, in camera coordinates (unit `f32` vectors), so that
/// distortion is inverted once per camera rather than once per pixel per frame.
#[derive(Debug, Clone)]
pub struct RayTable {
    width: u32,
    rays: Vec<[f32; 3]>,
}

impl RayTable {
    /// Builds the table of `camera` (one undistortion per pixel).
    pub fn new(camera: &Camera) -> Self {
        let (w, h) = (camera.width_px(), camera.height_px());
        let mut rays = Vec::with_capacity(w as usize * h as usize);
        for y in 0..h {
            for x in 0..w {
                let (nx, ny) = camera.undistort_pixel(&Pt2::new(x as Real, y as Real));
                let n = (nx * nx + ny * ny + 1.0).sqrt();
                rays.push([(nx / n) as f32, (ny / n) as f32, (1.0 / n) as f32]);
            }
        }
        Self { width: w, rays }
    }

    /// The unit ray through pixel `(x, y)`, camera coordinates.
    #[inline]
    pub fn ray(&self, x: u32, y: u32) -> Vec3 {
        let r = self.rays[(y * self.width + x) as usize];
        Vec3::new(r[0] as Real, r[1] as Real, r[2] as Real)
    }
}

/// A capped cylinder in camera coordinates, prepared for ray casting.
#[derive(Debug, Clone, Copy)]
struct CameraCylinder {
    start: Vec3,
    dir: Vec3,
    length: Real,
    radius: Real,
}

/// Where a ray hits a cylinder.
#[derive(Debug, Clone, Copy)]
struct Hit {
    /// Distance along the unit ray, m.
    t: Real,
    /// Outward unit surface normal, camera coordinates.
    normal: Vec3,
}

impl CameraCylinder {
    fn new(cylinder: &Cylinder, camera: &Camera) -> Option<Self> {
        let a = camera.to_camera(&cylinder.start_in_world).coords;
        let b = camera.to_camera(&cylinder.end_in_world).coords;
        let axis = b - a;
        let length = axis.norm();
        if length <= 0.0 || cylinder.radius_m <= 0.0 {
            return None;
        }
        Some(Self {
            start: a,
            dir: axis / length,
            length,
            radius: cylinder.radius_m,
        })
    }

    /// Nearest intersection of the ray `t · u` (t > 0) with the capped cylinder.
    #[inline]
    fn intersect(&self, u: &Vec3) -> Option<Hit> {
        let m = -self.start;
        let ud = u.dot(&self.dir);
        let md = m.dot(&self.dir);
        let u_perp = u - self.dir * ud;
        let m_perp = m - self.dir * md;
        let a = u_perp.norm_squared();
        let b = 2.0 * m_perp.dot(&u_perp);
        let c = m_perp.norm_squared() - self.radius * self.radius;
        let mut best: Option<Hit> = None;
        if a > 1e-18 {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let t = (-b - disc.sqrt()) / (2.0 * a);
                let s = md + t * ud;
                if t > 0.0 && (0.0..=self.length).contains(&s) {
                    let radial = m_perp + u_perp * t;
                    let normal = radial / self.radius;
                    best = Some(Hit { t, normal });
                }
            }
        }
        if ud.abs() > 1e-12 {
            for (s_cap, sign) in [(0.0, -1.0), (self.length, 1.0)] {
                let t = (s_cap - md) / ud;
                if t <= 0.0 || best.is_some_and(|h| h.t <= t) {
                    continue;
                }
                let p = m + u * t;
                let radial = p - self.dir * p.dot(&self.dir);
                if radial.norm_squared() <= self.radius * self.radius {
                    best = Some(Hit {
                        t,
                        normal: self.dir * sign,
                    });
                }
            }
        }
        best
    }
}

/// Pixel bounding box `[x0, x1) × [y0, y1)` of a cylinder's projection, clipped to the image;
/// `None` if it is entirely behind the camera or outside the image.
fn projected_bbox(cylinder: &Cylinder, camera: &Camera) -> Option<(u32, u32, u32, u32)> {
    let axis = cylinder.end_in_world - cylinder.start_in_world;
    let length = axis.norm();
    if length <= 0.0 {
        return None;
    }
    let d = axis / length;
    let helper = if d.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let e1 = d.cross(&helper);
    let e1 = e1 / e1.norm();
    let e2 = d.cross(&e1);
    // The bounding box of the projection of points on both cap circles (padded by a pixel and
    // a margin for the circle between samples) contains the projection.
    let (mut x0, mut y0, mut x1, mut y1) = (Real::MAX, Real::MAX, Real::MIN, Real::MIN);
    let r = cylinder.radius_m * 1.05;
    let mut any_in_front = false;
    let mut any_behind = false;
    for end in [cylinder.start_in_world, cylinder.end_in_world] {
        for k in 0..16 {
            let phi = k as Real * std::f64::consts::TAU / 16.0;
            let p = end + (e1 * phi.cos() + e2 * phi.sin()) * r;
            match camera.project(&p) {
                Some(px) => {
                    any_in_front = true;
                    x0 = x0.min(px.x);
                    y0 = y0.min(px.y);
                    x1 = x1.max(px.x);
                    y1 = y1.max(px.y);
                }
                None => any_behind = true,
            }
        }
    }
    if !any_in_front {
        return None;
    }
    let (w, h) = (camera.width_px() as Real, camera.height_px() as Real);
    if any_behind {
        // Part of it is behind the camera: its projection is unbounded; scan the whole image.
        return Some((0, 0, camera.width_px(), camera.height_px()));
    }
    let bx0 = (x0 - 1.0).floor().max(0.0);
    let by0 = (y0 - 1.0).floor().max(0.0);
    let bx1 = (x1 + 2.0).ceil().min(w);
    let by1 = (y1 + 2.0).ceil().min(h);
    if bx0 >= bx1 || by0 >= by1 {
        return None;
    }
    Some((bx0 as u32, by0 as u32, bx1 as u32, by1 as u32))
}

/// The rasteriser's outputs for one camera, caller-owned and reused across frames.
#[derive(Debug, Clone)]
pub struct RenderBuffers {
    /// 255 where the body is, 0 elsewhere.
    pub mask: GrayImage,
    /// [`Segment::index`] of the visible segment per pixel, [`NO_SEGMENT`] elsewhere.
    pub labels: GrayImage,
    /// Camera-frame depth (z) of the visible surface, m; `f32::INFINITY` where there is none.
    pub depth_m: Vec<f32>,
    /// Outward surface normal (camera frame) of the visible surface, for shading.
    normals: Vec<[f32; 3]>,
}

impl RenderBuffers {
    /// Buffers for a `width × height` image.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        Self {
            mask: GrayImage::new(width, height),
            labels: GrayImage::from_pixel(width, height, image::Luma([NO_SEGMENT])),
            depth_m: vec![f32::INFINITY; n],
            normals: vec![[0.0; 3]; n],
        }
    }

    fn clear(&mut self) {
        self.mask.fill(0);
        self.labels.fill(NO_SEGMENT);
        self.depth_m.fill(f32::INFINITY);
    }

    /// Number of body pixels.
    pub fn area_px(&self) -> usize {
        self.mask.as_raw().iter().filter(|&&v| v > 0).count()
    }
}

/// Rasterises cylinders for one camera.
#[derive(Debug, Clone)]
pub struct Rasterizer {
    camera: Camera,
    rays: RayTable,
}

impl Rasterizer {
    /// A rasteriser for `camera` (builds its [`RayTable`]).
    pub fn new(camera: Camera) -> Self {
        let rays = RayTable::new(&camera);
        Self { camera, rays }
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Fills `out` with the mask, labels and depth of `cylinders` (label = position in the
    /// slice, which must have at most 255 entries).
    pub fn render_cylinders_into(
        &self,
        cylinders: &[Cylinder],
        out: &mut RenderBuffers,
    ) -> Result<()> {
        let (w, h) = (self.camera.width_px(), self.camera.height_px());
        if out.mask.dimensions() != (w, h)
            || out.labels.dimensions() != (w, h)
            || out.depth_m.len() != w as usize * h as usize
        {
            return Err(VisionError::DimensionMismatch {
                what: "render buffers",
                expected: format!("{w}x{h}"),
                got: format!("{}x{}", out.mask.width(), out.mask.height()),
            });
        }
        if cylinders.len() >= NO_SEGMENT as usize {
            return Err(VisionError::InvalidParameter {
                name: "cylinders",
                value: cylinders.len().to_string(),
                expected: "at most 254 cylinders",
            });
        }
        out.clear();
        for (label, cylinder) in cylinders.iter().enumerate() {
            let Some(cc) = CameraCylinder::new(cylinder, &self.camera) else {
                continue;
            };
            let Some((x0, y0, x1, y1)) = projected_bbox(cylinder, &self.camera) else {
                continue;
            };
            for y in y0..y1 {
                for x in x0..x1 {
                    let u = self.rays.ray(x, y);
                    let Some(hit) = cc.intersect(&u) else {
                        continue;
                    };
                    let z = (hit.t * u.z) as f32;
                    let i = (y * w + x) as usize;
                    if z < out.depth_m[i] {
                        out.depth_m[i] = z;
                        out.labels.as_mut()[i] = label as u8;
                        out.mask.as_mut()[i] = 255;
                        out.normals[i] = [
                            hit.normal.x as f32,
                            hit.normal.y as f32,
                            hit.normal.z as f32,
                        ];
                    }
                }
            }
        }
        Ok(())
    }

    /// Renders the body of `model` in `state` into `out`.
    pub fn render_body_into(
        &self,
        model: &BodyModel,
        state: &BodyState,
        out: &mut RenderBuffers,
    ) -> Result<()> {
        self.render_cylinders_into(&body_cylinders(model, state), out)
    }

    /// Composes a shaded rendering over `background` (same size as the camera image) into
    /// `out`, from buffers filled by a `render_*_into` call: Lambertian shading with a light
    /// from above and behind the camera, one colour per label from `colors` (label modulo its
    /// length), and a faint stripe texture along the depth so clothes are not flat.
    pub fn shade_into(
        &self,
        buffers: &RenderBuffers,
        background: &RgbImage,
        colors: &[[u8; 3]],
        out: &mut RgbImage,
    ) -> Result<()> {
        let (w, h) = (self.camera.width_px(), self.camera.height_px());
        if background.dimensions() != (w, h) {
            return Err(VisionError::DimensionMismatch {
                what: "background image",
                expected: format!("{w}x{h}"),
                got: format!("{}x{}", background.width(), background.height()),
            });
        }
        if colors.is_empty() {
            return Err(VisionError::Empty {
                what: "segment colours",
            });
        }
        if out.dimensions() != (w, h) {
            *out = RgbImage::new(w, h);
        }
        // Direction towards the light, camera coordinates: up and to the left of the camera,
        // behind it (camera y points down, z forward).
        let light = Vec3::new(-0.4, -0.7, -0.6);
        let light = light / light.norm();
        // The background everywhere in one copy, then the body's pixels over it.
        out.copy_from_slice(background.as_raw());
        for ((i, &label), dst) in buffers
            .labels
            .as_raw()
            .iter()
            .enumerate()
            .zip(out.pixels_mut())
        {
            if label == NO_SEGMENT {
                continue;
            }
            let n = buffers.normals[i];
            let lambert =
                (n[0] as Real * light.x + n[1] as Real * light.y + n[2] as Real * light.z).max(0.0);
            let stripe = if ((buffers.depth_m[i] * 40.0) as i64) % 2 == 0 {
                1.0
            } else {
                0.93
            };
            let shade = (0.35 + 0.65 * lambert) * stripe;
            let c = colors[label as usize % colors.len()];
            *dst = Rgb(c.map(|v| (v as Real * shade).round().clamp(0.0, 255.0) as u8));
        }
        Ok(())
    }

    /// Projects the contour lines and cap outlines of `cylinder` as 2D polylines (pixels),
    /// sampled every `step_px` or finer, into `out` (cleared first): two contour polylines and
    /// the two cap ellipses. Points behind the camera are dropped.
    pub fn outline_into(&self, cylinder: &Cylinder, step_px: Real, out: &mut Vec<Vec<Pt2>>) {
        out.clear();
        let center = self.camera.center_in_world();
        let Some(lines) = contour_lines(cylinder, &center) else {
            return;
        };
        let f = self.camera.intrinsics().fx.max(self.camera.intrinsics().fy);
        let depth = self
            .camera
            .to_camera(&cylinder.start_in_world)
            .z
            .min(self.camera.to_camera(&cylinder.end_in_world).z)
            .max(1e-3);
        let projected_len = f * cylinder.length_m() / depth;
        let samples = ((projected_len / step_px.max(0.5)).ceil() as usize).clamp(2, 4096);
        for (a, b) in [lines.first, lines.second] {
            let line: Vec<Pt2> = (0..=samples)
                .filter_map(|k| {
                    let s = k as Real / samples as Real;
                    self.camera.project(&(a + (b - a) * s))
                })
                .collect();
            out.push(line);
        }
        let axis = cylinder.end_in_world - cylinder.start_in_world;
        let d = axis / axis.norm();
        let e1 = lines.across;
        let e2 = d.cross(&e1);
        for end in [cylinder.start_in_world, cylinder.end_in_world] {
            let ring: Vec<Pt2> = (0..=32)
                .filter_map(|k| {
                    let phi = k as Real * std::f64::consts::TAU / 32.0;
                    let p = end + (e1 * phi.cos() + e2 * phi.sin()) * cylinder.radius_m;
                    self.camera.project(&p)
                })
                .collect();
            out.push(ring);
        }
    }
}

/// Default clothing colours per [`Segment`] (skin head, shirt torso and upper arms, skin lower
/// arms, trousers legs).
pub const DEFAULT_SEGMENT_COLORS: [[u8; 3]; SEGMENT_COUNT] = [
    [60, 90, 170],
    [205, 160, 130],
    [70, 100, 180],
    [200, 155, 125],
    [70, 100, 180],
    [200, 155, 125],
    [50, 50, 60],
    [45, 45, 55],
    [50, 50, 60],
    [45, 45, 55],
];
