//! Edge pixels as [`EdgePoint`]s with their unit tangents, from a Canny result and the gradients
//! it left in the [`EdgeScratch`]: the points the shape contexts are computed from.

use image::GrayImage;

use super::params::check_same_size;
use super::scratch::EdgeScratch;
use crate::{EdgePoint, Result, VisionError};

/// Collects every edge pixel of `edges` (value > 0), optionally only where `roi > 0`, with its
/// unit tangent: the Sobel gradient `(gx, gy)` left in `scratch` by the [`canny_into`] call that
/// produced `edges`, rotated by +90° (`t = (-gy, gx) / |g|`). Pixels whose gradient is zero have
/// no direction and are skipped (never the case for Canny edges, whose magnitude is `> low`).
/// `out` is cleared first; points come in row-major order, coordinates in pixels.
///
/// Errors: `edges` or `roi` of another size than the image `scratch` holds gradients for.
///
/// [`canny_into`]: crate::canny_into
pub fn edge_points_into(
    edges: &GrayImage,
    scratch: &EdgeScratch,
    roi: Option<&GrayImage>,
    out: &mut Vec<EdgePoint>,
) -> Result<()> {
    out.clear();
    let (w, h) = (scratch.width, scratch.height);
    check_same_size("edges", (w, h), edges)?;
    if let Some(r) = roi {
        check_same_size("roi", (w, h), r)?;
    }
    let window = roi.map(|r| (r, 0, 0));
    collect_edge_points(edges, scratch, (0, 0, w, h), window, out);
    Ok(())
}

/// [`edge_points_into`] restricted to a window of the image: only pixels where `roi`, which
/// covers the window `x0 .. x0 + roi.width()` × `y0 .. y0 + roi.height()`, is set. The same
/// points, in the same order, as [`edge_points_into`] with `roi` pasted at `(x0, y0)` into an
/// otherwise empty image, without touching the rest of the image.
///
/// Errors: `edges` of another size than the image `scratch` holds gradients for, or a window
/// that does not fit in it.
pub fn edge_points_in_window_into(
    edges: &GrayImage,
    scratch: &EdgeScratch,
    roi: &GrayImage,
    (x0, y0): (u32, u32),
    out: &mut Vec<EdgePoint>,
) -> Result<()> {
    out.clear();
    let (w, h) = (scratch.width, scratch.height);
    check_same_size("edges", (w, h), edges)?;
    let (x0, y0) = (x0 as usize, y0 as usize);
    let (x1, y1) = (x0 + roi.width() as usize, y0 + roi.height() as usize);
    if x1 > w || y1 > h {
        return Err(VisionError::DimensionMismatch {
            what: "roi window",
            expected: format!("inside the {w}x{h} image"),
            got: format!("{}x{} at ({x0}, {y0})", roi.width(), roi.height()),
        });
    }
    collect_edge_points(edges, scratch, (x0, y0, x1, y1), Some((roi, x0, y0)), out);
    Ok(())
}

/// The edge points of the window `x0..x1 × y0..y1` (where `roi`, placed at its origin, is set).
fn collect_edge_points(
    edges: &GrayImage,
    scratch: &EdgeScratch,
    (x0, y0, x1, y1): (usize, usize, usize, usize),
    roi: Option<(&GrayImage, usize, usize)>,
    out: &mut Vec<EdgePoint>,
) {
    let w = scratch.width;
    if w == 0 || scratch.gx.len() < w * scratch.height || scratch.gy.len() < w * scratch.height {
        return;
    }
    let e = edges.as_raw();
    for y in y0..y1 {
        let row = y * w + x0..y * w + x1;
        let er = &e[row.clone()];
        let rr = roi.map(|(r, rx, ry)| {
            let rw = r.width() as usize;
            let start = (y - ry) * rw + (x0 - rx);
            &r.as_raw()[start..start + (x1 - x0)]
        });
        let gxr = &scratch.gx[row.clone()];
        let gyr = &scratch.gy[row];
        for (i, ((&ev, &dx), &dy)) in er.iter().zip(gxr).zip(gyr).enumerate() {
            if ev == 0 || rr.is_some_and(|r| r[i] == 0) {
                continue;
            }
            let (fx, fy) = (f32::from(dx), f32::from(dy));
            let n = fx.hypot(fy);
            if n == 0.0 {
                continue;
            }
            out.push(EdgePoint {
                x_px: (x0 + i) as f32,
                y_px: y as f32,
                tangent_x: -fy / n,
                tangent_y: fx / n,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edges::{CannyParams, canny_into};

    #[test]
    fn window_edge_points_equal_those_of_the_pasted_roi() {
        let (w, h) = (90u32, 70u32);
        let img = GrayImage::from_fn(w, h, |x, y| {
            let n = (ecpf_core::rng::splitmix64(u64::from(y * w + x)) >> 58) as u32;
            image::Luma([
                ((x * 7 + y * 3) % 97 + n + if (x / 11 + y / 7) % 3 == 0 { 90 } else { 0 }) as u8,
            ])
        });
        let mut scratch = EdgeScratch::new();
        let mut edges = GrayImage::new(w, h);
        canny_into(&img, &CannyParams::default(), &mut scratch, &mut edges).unwrap();
        for (x0, y0, rw, rh) in [
            (0, 0, 90, 70),
            (10, 5, 30, 40),
            (60, 50, 30, 20),
            (0, 33, 1, 1),
        ] {
            let roi = GrayImage::from_fn(rw, rh, |x, y| {
                image::Luma([if (x + y) % 5 == 0 { 0 } else { 255 }])
            });
            let mut pasted = GrayImage::new(w, h);
            image::imageops::replace(&mut pasted, &roi, i64::from(x0), i64::from(y0));
            let (mut a, mut b) = (Vec::new(), Vec::new());
            edge_points_into(&edges, &scratch, Some(&pasted), &mut a).unwrap();
            edge_points_in_window_into(&edges, &scratch, &roi, (x0, y0), &mut b).unwrap();
            assert_eq!(a, b, "window {x0},{y0} {rw}x{rh}");
            assert!(!a.is_empty() || rw * rh < 10);
        }
        let too_far = GrayImage::new(20, 20);
        assert!(
            edge_points_in_window_into(&edges, &scratch, &too_far, (80, 0), &mut Vec::new())
                .is_err()
        );
    }
}
