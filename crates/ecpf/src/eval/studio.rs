//! The evaluation renderer: a second renderer, written apart from the tracker's own
//! ([`ecpf_vision::Rasterizer`] and the built-in takes' room), so that the evaluation frames
//! are not the frames the likelihood and the exemplars were made to explain.
//!
//! A frame is ray-cast per pixel: the [`super::figure`] capsules over a static backdrop (a
//! plank floor and a wall with posters, its own colours and light), with textured clothes
//! (stripes or checks along each bone), Lambertian light from a direction plus ambient, a soft
//! shadow on the floor under the body, a slow exposure drift, Gaussian blur and sensor noise;
//! the frames are stored as JPEG by the suite. Nothing of it comes from the tracker's renderer
//! except the camera model, which is the calibration a user gives.

use ecpf_core::{Camera, Pt3, Real, Vec3};
use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::figure::{Capsule, Part, hit_capsule};

/// A colour, linear 0–1 per channel.
pub type Rgb = [Real; 3];

/// A repeating pattern of the clothes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// One colour.
    Plain,
    /// Bands across each bone, `period_m` long, darker by `contrast`.
    Stripes {
        /// Length of one light and one dark band, m.
        period_m: Real,
        /// Share by which the dark bands are darker.
        contrast: Real,
    },
    /// A checkerboard along and around each bone, cells `cell_m` wide.
    Checks {
        /// Cell size, m.
        cell_m: Real,
        /// Share by which the dark cells are darker.
        contrast: Real,
    },
}

/// How a take looks: the clothes, the light, the backdrop and the sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Look {
    /// Shirt or coat colour.
    pub upper: Rgb,
    /// Trousers colour.
    pub lower: Rgb,
    /// Skin colour.
    pub skin: Rgb,
    /// The clothes' pattern.
    pub pattern: Pattern,
    /// Direction towards the light, world (normalised when used).
    pub light_dir: [Real; 3],
    /// Ambient share of the light.
    pub ambient: Real,
    /// Floor colour.
    pub floor: Rgb,
    /// Wall colour.
    pub wall: Rgb,
    /// Darkness of the shadow under the body, 0–1.
    pub shadow: Real,
    /// Amplitude of the slow exposure drift over the take, a share of the brightness.
    pub exposure_drift: Real,
    /// Gaussian blur of the lens, px (0: none).
    pub blur_px: Real,
    /// Sensor noise, grey levels per channel.
    pub noise_sigma: Real,
    /// Seed of the backdrop's posters and of the noise.
    pub seed: u64,
}

/// The static backdrop of one camera: its colours, and where each pixel's ray meets the
/// floor (for the shadow).
#[derive(Debug, Clone)]
pub struct Backdrop {
    width: u32,
    height: u32,
    colour: Vec<Rgb>,
    /// The floor point of each pixel's ray, `None` where the ray meets the wall or the sky.
    floor_hit: Vec<Option<[Real; 2]>>,
}

/// The unit ray of pixel `(x, y)` of `camera` (no distortion), world, and the camera centre.
fn pixel_ray(camera: &Camera, x: Real, y: Real) -> (Pt3, Vec3) {
    let k = camera.intrinsics();
    let d_cam = Vec3::new((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0);
    let world_from_camera = camera.world_from_camera();
    // d_cam has z = 1, so it is never zero.
    let d = (world_from_camera.rotation * d_cam) / d_cam.norm();
    (camera.center_in_world(), d)
}

fn hash01(a: i64, b: i64, seed: u64) -> Real {
    let mut h = (a as u64)
        .wrapping_mul(0x9e37_79b9_7f4a_7c15)
        .wrapping_add((b as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f))
        ^ seed;
    h ^= h >> 31;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 29;
    (h >> 11) as Real / (1u64 << 53) as Real
}

impl Backdrop {
    /// The backdrop `camera` sees, with a wall `wall_distance_m` beyond `centre` (the motion's
    /// centre on the floor) on the far side from the camera.
    pub fn new(camera: &Camera, look: &Look, centre: [Real; 2], wall_distance_m: Real) -> Self {
        let (w, h) = (camera.width_px(), camera.height_px());
        let eye = camera.center_in_world();
        let away = Vec3::new(centre[0] - eye.x, centre[1] - eye.y, 0.0)
            .try_normalize(1e-9)
            .unwrap_or_else(Vec3::y);
        let wall_point = Pt3::new(centre[0], centre[1], 0.0) + away * wall_distance_m;
        let across = Vec3::new(-away.y, away.x, 0.0);
        let mut colour = Vec::with_capacity((w * h) as usize);
        let mut floor_hit = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                let (o, d) = pixel_ray(camera, Real::from(x), Real::from(y));
                let t_floor = if d.z < -1e-9 {
                    -o.z / d.z
                } else {
                    Real::INFINITY
                };
                let denom = d.dot(&away);
                let t_wall = if denom > 1e-9 {
                    (wall_point - o).dot(&away) / denom
                } else {
                    Real::INFINITY
                };
                if t_floor < t_wall && t_floor.is_finite() {
                    let p = o + d * t_floor;
                    // Planks 0.18 m wide along the wall, each a little different, with grain.
                    let along = (p - wall_point).dot(&across);
                    let plank = ((p - wall_point).dot(&away) / 0.18).floor() as i64;
                    let shade = 0.85 + 0.2 * hash01(plank, (along / 1.3).floor() as i64, look.seed);
                    let grain = 0.96 + 0.04 * (along * 37.0 + plank as Real).sin();
                    colour.push(look.floor.map(|c| c * shade * grain));
                    floor_hit.push(Some([p.x, p.y]));
                } else if t_wall.is_finite() {
                    let p = o + d * t_wall;
                    let along = (p - wall_point).dot(&across);
                    let up = p.z;
                    // Posters: cells of 1.1 m × 0.9 m, about a third of them filled.
                    let (cu, cv) = ((along / 1.1).floor() as i64, (up / 0.9).floor() as i64);
                    let r = hash01(cu, cv, look.seed ^ 0x706f_7374);
                    let (fu, fv) = (along / 1.1 - cu as Real, up / 0.9 - cv as Real);
                    let inside = (0.12..0.88).contains(&fu) && (0.1..0.9).contains(&fv);
                    let c = if r < 0.35 && inside && up > 0.3 {
                        [
                            0.2 + 0.7 * hash01(cu, cv, 1),
                            0.2 + 0.7 * hash01(cu, cv, 2),
                            0.2 + 0.7 * hash01(cu, cv, 3),
                        ]
                    } else {
                        let fade = (1.0 - 0.08 * up).clamp(0.7, 1.0);
                        look.wall.map(|c| c * fade)
                    };
                    colour.push(c);
                    floor_hit.push(None);
                } else {
                    colour.push([0.75, 0.8, 0.9]);
                    floor_hit.push(None);
                }
            }
        }
        Self {
            width: w,
            height: h,
            colour,
            floor_hit,
        }
    }
}

/// Renders one frame: the capsules `body` over `backdrop` seen by `camera`, lit and dressed
/// by `look`, at exposure `exposure` (1 = nominal), into a float image (row-major RGB).
pub fn render(
    camera: &Camera,
    backdrop: &Backdrop,
    look: &Look,
    body: &[Capsule],
    exposure: Real,
    out: &mut Vec<Rgb>,
) {
    out.clear();
    out.extend_from_slice(&backdrop.colour);
    let (w, h) = (backdrop.width, backdrop.height);
    if body.is_empty() {
        scale_all(out, exposure);
        return;
    }
    // The shadow: a soft disc on the floor round the body's centre there.
    let (mut cx, mut cy, mut n) = (0.0, 0.0, 0.0);
    for c in body {
        cx += c.a.x + c.b.x;
        cy += c.a.y + c.b.y;
        n += 2.0;
    }
    let (cx, cy) = (cx / n, cy / n);
    let lowest = body
        .iter()
        .map(|c| c.a.z.min(c.b.z) - c.radius_m)
        .fold(Real::INFINITY, Real::min);
    // Fainter as the body leaves the floor.
    let darkness = look.shadow * (-lowest.max(0.0) / 0.4).exp();
    if darkness > 0.0 {
        for (px, hit) in out.iter_mut().zip(&backdrop.floor_hit) {
            if let Some([x, y]) = hit {
                let d2 = (x - cx).powi(2) + (y - cy).powi(2);
                let f = 1.0 - darkness * (-d2 / (2.0 * 0.3 * 0.3)).exp();
                *px = px.map(|c| c * f);
            }
        }
    }
    // The body's window in the image.
    let (mut x0, mut y0, mut x1, mut y1) = (Real::INFINITY, Real::INFINITY, 0.0f64, 0.0f64);
    let k = camera.intrinsics();
    for c in body {
        for p in [c.a, c.b] {
            let depth = camera.to_camera(&p).z;
            let Some(q) = camera.project(&p).filter(|_| depth > 0.05) else {
                continue;
            };
            let r = k.fx * c.radius_m / depth + 2.0;
            x0 = x0.min(q.x - r);
            y0 = y0.min(q.y - r);
            x1 = x1.max(q.x + r);
            y1 = y1.max(q.y + r);
        }
    }
    let (x0, y0) = (x0.max(0.0) as u32, y0.max(0.0) as u32);
    let (x1, y1) = (
        (x1.ceil() as u32).min(w.saturating_sub(1)),
        (y1.ceil() as u32).min(h.saturating_sub(1)),
    );
    let light = Vec3::from(look.light_dir)
        .try_normalize(1e-9)
        .unwrap_or_else(Vec3::z);
    for y in y0..=y1.max(y0) {
        for x in x0..=x1.max(x0) {
            if x >= w || y >= h {
                continue;
            }
            let (o, d) = pixel_ray(camera, Real::from(x), Real::from(y));
            let mut best: Option<(Real, Vec3, &Capsule)> = None;
            for c in body {
                if let Some((t, normal)) = hit_capsule(&o, &d, c)
                    && best.is_none_or(|(bt, _, _)| t < bt)
                {
                    best = Some((t, normal, c));
                }
            }
            if let Some((t, normal, c)) = best {
                let p = o + d * t;
                let base = if !c.part.clothed() {
                    look.skin
                } else if c.part.upper() {
                    look.upper
                } else if c.part == Part::Foot {
                    [0.12, 0.1, 0.09]
                } else {
                    look.lower
                };
                let texture = if c.part.clothed() {
                    pattern_at(&look.pattern, c, &p)
                } else {
                    1.0
                };
                let lit = look.ambient + (1.0 - look.ambient) * normal.dot(&light).max(0.0);
                out[(y * w + x) as usize] = base.map(|v| v * texture * lit);
            }
        }
    }
    scale_all(out, exposure);
}

fn scale_all(image: &mut [Rgb], f: Real) {
    if f != 1.0 {
        for px in image {
            *px = px.map(|c| c * f);
        }
    }
}

/// The brightness factor of `pattern` at the point `p` of capsule `c`.
fn pattern_at(pattern: &Pattern, c: &Capsule, p: &Pt3) -> Real {
    let axis = c.b - c.a;
    let len = axis.norm().max(1e-9);
    let along = (p - c.a).dot(&axis) / len;
    match *pattern {
        Pattern::Plain => 1.0,
        Pattern::Stripes { period_m, contrast } => {
            if (along / period_m).rem_euclid(1.0) < 0.5 {
                1.0
            } else {
                1.0 - contrast
            }
        }
        Pattern::Checks { cell_m, contrast } => {
            let radial = (p - c.a) - axis * ((p - c.a).dot(&axis) / (len * len));
            let side = if axis.x.abs() < 0.9 {
                Vec3::x()
            } else {
                Vec3::y()
            };
            let Some(u) = axis.cross(&side).try_normalize(1e-12) else {
                return 1.0;
            };
            let angle = radial.dot(&u.cross(&(axis / len))).atan2(radial.dot(&u));
            let around = angle * c.radius_m;
            let k = (along / cell_m).floor() as i64 + (around / cell_m).floor() as i64;
            if k.rem_euclid(2) == 0 {
                1.0
            } else {
                1.0 - contrast
            }
        }
    }
}

/// The float image `image` (`width × height`, linear 0–1) as 8-bit RGB after the lens blur
/// and sensor noise of `look`, with the noise seeded by `seed`.
pub fn develop(image: &[Rgb], width: u32, height: u32, look: &Look, seed: u64) -> RgbImage {
    let mut planes: Vec<Vec<Real>> = (0..3)
        .map(|ch| image.iter().map(|px| px[ch]).collect())
        .collect();
    if look.blur_px > 0.0 {
        for plane in &mut planes {
            blur(plane, width as usize, height as usize, look.blur_px);
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = RgbImage::new(width, height);
    for (i, px) in out.pixels_mut().enumerate() {
        for ch in 0..3 {
            // A standard normal from two uniforms (Box–Muller).
            let u1: Real = rng.random::<Real>().max(1e-12);
            let u2: Real = rng.random();
            let z = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
            // Gamma 2.2 to 8 bits.
            let v = planes[ch][i].clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0 + look.noise_sigma * z;
            px[ch] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// Separable Gaussian blur of one plane, borders clamped.
fn blur(plane: &mut [Real], w: usize, h: usize, sigma: Real) {
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<Real> = (-r..=r)
        .map(|i| (-(i * i) as Real / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: Real = kernel.iter().sum();
    let kernel: Vec<Real> = kernel.iter().map(|k| k / sum).collect();
    let mut tmp = vec![0.0; plane.len()];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (j, k) in kernel.iter().enumerate() {
                let xx = (x as isize + j as isize - r).clamp(0, w as isize - 1) as usize;
                acc += k * plane[y * w + xx];
            }
            tmp[y * w + x] = acc;
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (j, k) in kernel.iter().enumerate() {
                let yy = (y as isize + j as isize - r).clamp(0, h as isize - 1) as usize;
                acc += k * tmp[yy * w + x];
            }
            plane[y * w + x] = acc;
        }
    }
}
