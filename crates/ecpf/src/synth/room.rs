//! The room the built-in takes are rendered in: a tiled floor and decorated walls, ray-cast per
//! pixel behind the body.

use ecpf_core::{Camera, Pt2, Pt3, Real, Vec3};
use image::RgbImage;
use rayon::prelude::*;

use super::ROOM_HEIGHT_M;
use crate::gait::mix_seed;

pub(super) type Color = [Real; 3];

/// How a wall decoration is painted.
#[derive(Debug, Clone, Copy)]
pub(super) enum Paint {
    /// One colour.
    Solid(Color),
    /// A checkerboard of square cells.
    Checker { cell: Real, a: Color, b: Color },
    /// Shelves of books (the seed picks the books).
    Books(u64),
    /// Vertical stripes.
    Stripes { period: Real, a: Color, b: Color },
    /// The disc inscribed in the rectangle (outside it, the layers below show).
    Disc(Color),
    /// A window's view: sky over a skyline.
    Sky,
}

/// A rectangle on a wall: `u` along the wall (m from its middle), `v` the height (m).
#[derive(Debug, Clone, Copy)]
pub(super) struct Deco {
    u0: Real,
    v0: Real,
    u1: Real,
    v1: Real,
    paint: Paint,
}

pub(super) const fn deco(u0: Real, v0: Real, u1: Real, v1: Real, paint: Paint) -> Deco {
    Deco {
        u0,
        v0,
        u1,
        v1,
        paint,
    }
}

/// An axis-aligned box of furniture.
#[derive(Debug, Clone, Copy)]
pub(super) struct SceneBox {
    min: [Real; 3],
    max: [Real; 3],
    color: Color,
}

/// The room: floor, four walls with decorations, ceiling and furniture.
#[derive(Debug, Clone)]
pub(super) struct Scene {
    centre: [Real; 2],
    half: Real,
    height: Real,
    walls: [Vec<Deco>; 4],
    wall_colors: [Color; 4],
    boxes: Vec<SceneBox>,
}

/// What a ray hit.
#[derive(Debug, Clone, Copy)]
pub(super) enum Surface {
    Floor,
    Ceiling,
    Wall(usize),
    Box(usize),
}

pub(super) fn hash_unit(a: i64, b: i64, c: u64) -> Real {
    let h = mix_seed(mix_seed(a as u64, b as u64 ^ 0x5bd1_e995), c);
    (h >> 11) as Real / (1u64 << 53) as Real
}

pub(super) fn scale(c: Color, f: Real) -> Color {
    c.map(|v| v * f)
}

impl Scene {
    /// The room round `centre` (x, y) with walls at `±half` m.
    pub(super) fn new(centre: [Real; 2], half: Real) -> Self {
        let wood_dark = [75.0, 52.0, 36.0];
        let door = [150.0, 108.0, 68.0];
        let door_inset = [132.0, 94.0, 58.0];
        let black = [18.0, 18.0, 20.0];
        let white = [240.0, 240.0, 236.0];
        let alu = [160.0, 162.0, 168.0];
        // Wall 0 (y = +half): a door, a light switch, a poster, a whiteboard.
        let wall0 = vec![
            deco(-3.05, 0.0, -1.95, 2.16, Paint::Solid(wood_dark)),
            deco(-2.99, 0.0, -2.01, 2.10, Paint::Solid(door)),
            deco(-2.85, 1.20, -2.15, 1.95, Paint::Solid(door_inset)),
            deco(-2.85, 0.20, -2.15, 1.00, Paint::Solid(door_inset)),
            deco(-2.22, 0.98, -2.12, 1.04, Paint::Solid([40.0, 40.0, 42.0])),
            deco(-1.80, 1.15, -1.72, 1.27, Paint::Solid(white)),
            deco(-0.40, 1.15, 0.40, 2.25, Paint::Solid(black)),
            deco(-0.36, 1.19, 0.36, 1.50, Paint::Solid([40.0, 70.0, 150.0])),
            deco(-0.36, 1.50, 0.36, 1.85, Paint::Solid([220.0, 190.0, 60.0])),
            deco(-0.36, 1.85, 0.36, 2.21, Paint::Solid([190.0, 40.0, 40.0])),
            deco(-0.15, 1.78, 0.15, 2.08, Paint::Disc(white)),
            deco(1.20, 0.88, 3.20, 2.00, Paint::Solid(alu)),
            deco(1.23, 0.93, 3.17, 1.97, Paint::Solid([236.0, 236.0, 232.0])),
            deco(1.40, 1.60, 2.30, 1.63, Paint::Solid([30.0, 40.0, 120.0])),
            deco(1.40, 1.45, 2.00, 1.48, Paint::Solid([30.0, 40.0, 120.0])),
            deco(1.40, 1.30, 2.15, 1.33, Paint::Solid([30.0, 40.0, 120.0])),
            deco(2.45, 1.15, 2.95, 1.75, Paint::Disc([170.0, 30.0, 30.0])),
            deco(2.50, 1.20, 2.90, 1.70, Paint::Disc([236.0, 236.0, 232.0])),
        ];
        // Wall 1 (x = +half): a bookshelf, a window over a radiator, an exit sign.
        let wall1 = vec![
            deco(-2.40, 0.0, -0.80, 2.00, Paint::Books(7)),
            deco(1.20, 0.95, 2.80, 2.20, Paint::Solid(white)),
            deco(1.25, 1.00, 1.98, 2.15, Paint::Sky),
            deco(2.02, 1.00, 2.75, 2.15, Paint::Sky),
            deco(
                1.30,
                0.20,
                2.70,
                0.75,
                Paint::Stripes {
                    period: 0.07,
                    a: [222.0, 222.0, 218.0],
                    b: [180.0, 180.0, 176.0],
                },
            ),
            deco(3.50, 2.20, 3.90, 2.40, Paint::Solid([30.0, 150.0, 70.0])),
            deco(3.54, 2.24, 3.86, 2.36, Paint::Solid(white)),
        ];
        // Wall 2 (y = −half): a checkerboard, three posters, a clock, a door, a fire sign.
        let wall2 = vec![
            deco(-1.06, 0.94, -0.22, 1.60, Paint::Solid(white)),
            deco(
                -1.00,
                1.00,
                -0.28,
                1.54,
                Paint::Checker {
                    cell: 0.06,
                    a: black,
                    b: white,
                },
            ),
            deco(0.30, 1.30, 0.80, 2.00, Paint::Solid([40.0, 130.0, 60.0])),
            deco(0.35, 1.35, 0.75, 1.70, Paint::Solid([235.0, 140.0, 40.0])),
            deco(1.00, 1.30, 1.50, 2.00, Paint::Solid([100.0, 50.0, 130.0])),
            deco(
                1.05,
                1.35,
                1.45,
                1.95,
                Paint::Stripes {
                    period: 0.08,
                    a: [100.0, 50.0, 130.0],
                    b: [230.0, 220.0, 240.0],
                },
            ),
            deco(1.70, 1.30, 2.20, 2.00, Paint::Solid(black)),
            deco(1.74, 1.34, 2.16, 1.70, Paint::Solid([90.0, 140.0, 200.0])),
            deco(1.74, 1.70, 2.16, 1.96, Paint::Solid([230.0, 230.0, 220.0])),
            deco(2.80, 2.20, 3.20, 2.60, Paint::Disc(black)),
            deco(2.83, 2.23, 3.17, 2.57, Paint::Disc(white)),
            deco(2.99, 2.40, 3.01, 2.55, Paint::Solid(black)),
            deco(2.99, 2.39, 3.12, 2.41, Paint::Solid(black)),
            deco(-3.60, 0.0, -2.50, 2.16, Paint::Solid(wood_dark)),
            deco(-3.54, 0.0, -2.56, 2.10, Paint::Solid([110.0, 120.0, 130.0])),
            deco(-2.72, 0.98, -2.62, 1.04, Paint::Solid([30.0, 30.0, 30.0])),
            deco(-2.20, 1.40, -1.90, 1.70, Paint::Solid([200.0, 30.0, 30.0])),
            deco(-2.15, 1.45, -1.95, 1.65, Paint::Solid(white)),
        ];
        // Wall 3 (x = −half): a television, a cork board with notes, a door.
        let wall3 = vec![
            deco(-1.00, 1.10, 0.60, 2.00, Paint::Solid([30.0, 30.0, 32.0])),
            deco(-0.97, 1.13, 0.57, 1.97, Paint::Solid([14.0, 20.0, 32.0])),
            deco(1.20, 1.00, 2.40, 1.80, Paint::Solid([165.0, 122.0, 80.0])),
            deco(1.30, 1.50, 1.55, 1.72, Paint::Solid([240.0, 230.0, 90.0])),
            deco(1.65, 1.40, 1.95, 1.70, Paint::Solid(white)),
            deco(2.05, 1.48, 2.30, 1.74, Paint::Solid([240.0, 160.0, 190.0])),
            deco(1.35, 1.08, 1.70, 1.35, Paint::Solid([150.0, 200.0, 240.0])),
            deco(1.85, 1.10, 2.25, 1.38, Paint::Solid(white)),
            deco(3.00, 0.0, 4.10, 2.16, Paint::Solid(wood_dark)),
            deco(3.06, 0.0, 4.04, 2.10, Paint::Solid(door)),
            deco(3.88, 0.98, 3.98, 1.04, Paint::Solid([40.0, 40.0, 42.0])),
        ];
        let h = half;
        let (cx, cy) = (centre[0], centre[1]);
        let b =
            |x0: Real, y0: Real, z0: Real, x1: Real, y1: Real, z1: Real, color: Color| SceneBox {
                min: [cx + x0, cy + y0, z0],
                max: [cx + x1, cy + y1, z1],
                color,
            };
        let table = [120.0, 90.0, 60.0];
        let boxes = vec![
            // A cabinet against wall 3.
            b(-h, -3.5, 0.0, -h + 0.5, -2.7, 1.3, [120.0, 126.0, 138.0]),
            // A table against wall 1 (top and four legs), a box on it.
            b(h - 0.55, 3.0, 0.72, h, 4.4, 0.77, table),
            b(h - 0.52, 3.03, 0.0, h - 0.47, 3.08, 0.72, table),
            b(h - 0.52, 4.32, 0.0, h - 0.47, 4.37, 0.72, table),
            b(h - 0.08, 3.03, 0.0, h - 0.03, 3.08, 0.72, table),
            b(h - 0.08, 4.32, 0.0, h - 0.03, 4.37, 0.72, table),
            b(
                h - 0.45,
                3.4,
                0.77,
                h - 0.1,
                3.9,
                1.05,
                [200.0, 200.0, 205.0],
            ),
            // Crates against wall 0.
            b(3.6, h - 0.5, 0.0, 4.2, h, 0.45, [170.0, 128.0, 82.0]),
            b(
                3.66,
                h - 0.47,
                0.45,
                4.14,
                h - 0.03,
                0.85,
                [150.0, 110.0, 68.0],
            ),
            // A bin against wall 2.
            b(-2.0, -h, 0.0, -1.65, -h + 0.35, 0.5, [40.0, 90.0, 50.0]),
        ];
        Self {
            centre,
            half,
            height: ROOM_HEIGHT_M,
            walls: [wall0, wall1, wall2, wall3],
            wall_colors: [
                [205.0, 200.0, 185.0],
                [178.0, 192.0, 204.0],
                [212.0, 196.0, 170.0],
                [188.0, 200.0, 178.0],
            ],
            boxes,
        }
    }

    /// Ray-casts the background of `camera`: 2×2 samples per pixel, slight vignetting.
    pub(super) fn render(&self, camera: &Camera) -> RgbImage {
        let (w, h) = (camera.width_px(), camera.height_px());
        let origin = camera.center_in_world();
        let k = camera.intrinsics();
        let corner2 = k.cx * k.cx + k.cy * k.cy;
        let mut image = RgbImage::new(w, h);
        let raw: &mut [u8] = &mut image;
        raw.par_chunks_mut(3 * w as usize)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, px) in row.chunks_mut(3).enumerate() {
                    let mut sum = [0.0; 3];
                    for (ox, oy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                        let pixel = Pt2::new(x as Real + ox, y as Real + oy);
                        let c = self.trace(&origin, &camera.ray_in_world(&pixel));
                        for (s, v) in sum.iter_mut().zip(c) {
                            *s += 0.25 * v;
                        }
                    }
                    let dx = x as Real - k.cx;
                    let dy = y as Real - k.cy;
                    let vignette = 1.0 - 0.22 * (dx * dx + dy * dy) / corner2;
                    for (p, s) in px.iter_mut().zip(sum) {
                        *p = (s * vignette).round().clamp(0.0, 255.0) as u8;
                    }
                }
            });
        image
    }

    /// The colour seen along the ray `origin + t·dir`.
    fn trace(&self, origin: &Pt3, dir: &Vec3) -> Color {
        let (cx, cy, l) = (self.centre[0], self.centre[1], self.half);
        let mut best = (Real::INFINITY, Surface::Floor);
        let mut consider = |t: Real, s: Surface| {
            if t > 1e-9 && t < best.0 {
                best = (t, s);
            }
        };
        if dir.z < -1e-12 {
            consider(-origin.z / dir.z, Surface::Floor);
        }
        if dir.z > 1e-12 {
            consider((self.height - origin.z) / dir.z, Surface::Ceiling);
        }
        if dir.y > 1e-12 {
            consider((cy + l - origin.y) / dir.y, Surface::Wall(0));
        }
        if dir.x > 1e-12 {
            consider((cx + l - origin.x) / dir.x, Surface::Wall(1));
        }
        if dir.y < -1e-12 {
            consider((cy - l - origin.y) / dir.y, Surface::Wall(2));
        }
        if dir.x < -1e-12 {
            consider((cx - l - origin.x) / dir.x, Surface::Wall(3));
        }
        for (i, b) in self.boxes.iter().enumerate() {
            if let Some(t) = ray_box(origin, dir, b) {
                consider(t, Surface::Box(i));
            }
        }
        let (t, surface) = best;
        if !t.is_finite() {
            return [0.0; 3];
        }
        let p = origin + dir * t;
        let (rx, ry) = (p.x - cx, p.y - cy);
        match surface {
            Surface::Floor => self.floor(rx, ry),
            Surface::Ceiling => self.ceiling(rx, ry),
            Surface::Wall(w) => {
                let u = match w {
                    0 => rx,
                    1 => ry,
                    2 => -rx,
                    _ => -ry,
                };
                self.wall(w, u, p.z)
            }
            Surface::Box(i) => self.box_color(i, &p),
        }
    }

    fn floor(&self, rx: Real, ry: Real) -> Color {
        const TILE: Real = 0.5;
        const GROUT: Real = 0.012 / TILE;
        let (u, v) = (rx / TILE, ry / TILE);
        let (i, j) = (u.floor(), v.floor());
        let (fu, fv) = (u - i, v - j);
        let light = 0.7 + 0.35 * (-(rx * rx + ry * ry) / (2.0 * 3.0 * 3.0)).exp();
        let base = if fu < GROUT || fv < GROUT || fu > 1.0 - GROUT || fv > 1.0 - GROUT {
            [72.0, 70.0, 68.0]
        } else {
            let tone = if (i as i64 + j as i64).rem_euclid(2) == 0 {
                [178.0, 170.0, 152.0]
            } else {
                [146.0, 139.0, 126.0]
            };
            let jitter = 1.0 + 0.08 * (hash_unit(i as i64, j as i64, 11) - 0.5);
            scale(tone, jitter)
        };
        scale(base, light)
    }

    fn ceiling(&self, rx: Real, ry: Real) -> Color {
        const GRID: Real = 2.4;
        let fu = (rx.rem_euclid(GRID) - 0.5 * GRID).abs();
        let fv = (ry.rem_euclid(GRID) - 0.5 * GRID).abs();
        if fu < 0.6 && fv < 0.3 {
            if fu > 0.57 || fv > 0.27 {
                [175.0, 175.0, 178.0]
            } else {
                [252.0, 252.0, 246.0]
            }
        } else {
            [218.0, 218.0, 214.0]
        }
    }

    fn wall(&self, w: usize, u: Real, v: Real) -> Color {
        let base = self.wall_colors[w];
        let mut color = if v < 0.1 {
            [68.0, 54.0, 44.0]
        } else if !w.is_multiple_of(2) && (0.95..1.0).contains(&v) {
            [120.0, 88.0, 60.0]
        } else if w.is_multiple_of(2) && v < 1.0 {
            scale(base, 0.82)
        } else {
            base
        };
        for d in self.walls[w].iter().rev() {
            if !(d.u0..d.u1).contains(&u) || !(d.v0..d.v1).contains(&v) {
                continue;
            }
            if let Some(c) = paint(d, u, v) {
                color = c;
                break;
            }
        }
        let light = 0.8 + 0.15 * (v / self.height) - 0.1 * (u / self.half).powi(2);
        scale(color, light)
    }

    fn box_color(&self, i: usize, p: &Pt3) -> Color {
        let b = &self.boxes[i];
        // The face is the axis along which the hit point is closest to a bound.
        let mut face = 0;
        let mut best = Real::INFINITY;
        for a in 0..3 {
            let d = (p[a] - b.min[a]).abs().min((p[a] - b.max[a]).abs());
            if d < best {
                best = d;
                face = a;
            }
        }
        let shade = match face {
            0 => 0.82,
            1 => 0.68,
            _ => 1.0,
        };
        // Dark lines along the box's edges.
        let edge = (0..3)
            .filter(|&a| a != face)
            .any(|a| (p[a] - b.min[a]).abs().min((p[a] - b.max[a]).abs()) < 0.012);
        scale(b.color, if edge { shade * 0.55 } else { shade })
    }
}

/// The colour of decoration `d` at wall point (u, v), or `None` where it is transparent.
pub(super) fn paint(d: &Deco, u: Real, v: Real) -> Option<Color> {
    let (lu, lv) = (u - d.u0, v - d.v0);
    let (w, h) = (d.u1 - d.u0, d.v1 - d.v0);
    match d.paint {
        Paint::Solid(c) => Some(c),
        Paint::Checker { cell, a, b } => {
            let k = (lu / cell).floor() as i64 + (lv / cell).floor() as i64;
            Some(if k.rem_euclid(2) == 0 { a } else { b })
        }
        Paint::Stripes { period, a, b } => Some(if (lu / period).fract() < 0.5 { a } else { b }),
        Paint::Disc(c) => {
            let (du, dv) = (lu - 0.5 * w, lv - 0.5 * h);
            let r = 0.5 * w.min(h);
            (du * du + dv * dv <= r * r).then_some(c)
        }
        Paint::Sky => {
            let t = lv / h;
            let skyline = 0.22 + 0.12 * ((u * 9.0).sin() * (u * 3.7).cos()).abs();
            Some(if t < skyline {
                [150.0, 150.0, 158.0]
            } else {
                [170.0 + 45.0 * (1.0 - t), 200.0 + 25.0 * (1.0 - t), 236.0]
            })
        }
        Paint::Books(seed) => {
            const SHELF: Real = 0.4;
            const BOARD: Real = 0.03;
            const BOOK: Real = 0.045;
            let wood = [95.0, 65.0, 40.0];
            if lu < BOARD || lu > w - BOARD || lv.rem_euclid(SHELF) < BOARD || lv > h - BOARD {
                return Some(wood);
            }
            let shelf = (lv / SHELF).floor() as i64;
            let book = (lu / BOOK).floor() as i64;
            let r = hash_unit(shelf, book, seed);
            let height = BOARD + (SHELF - BOARD) * (0.55 + 0.4 * hash_unit(shelf, book, seed + 1));
            if lv.rem_euclid(SHELF) > height || r < 0.08 {
                return Some([45.0, 35.0, 30.0]);
            }
            const SPINES: [Color; 7] = [
                [150.0, 30.0, 30.0],
                [30.0, 60.0, 130.0],
                [40.0, 110.0, 60.0],
                [210.0, 180.0, 80.0],
                [230.0, 225.0, 210.0],
                [70.0, 40.0, 90.0],
                [20.0, 20.0, 22.0],
            ];
            let c = SPINES[((r * 7.0) as usize).min(6)];
            Some(if (lu / BOOK).fract() < 0.1 {
                scale(c, 0.6)
            } else {
                c
            })
        }
    }
}

/// Nearest positive hit distance of the ray with an axis-aligned box (slab test).
pub(super) fn ray_box(origin: &Pt3, dir: &Vec3, b: &SceneBox) -> Option<Real> {
    let mut t0: Real = 0.0;
    let mut t1 = Real::INFINITY;
    for a in 0..3 {
        if dir[a].abs() < 1e-12 {
            if origin[a] < b.min[a] || origin[a] > b.max[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / dir[a];
        let (mut ta, mut tb) = ((b.min[a] - origin[a]) * inv, (b.max[a] - origin[a]) * inv);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    (t0 > 1e-9).then_some(t0)
}
