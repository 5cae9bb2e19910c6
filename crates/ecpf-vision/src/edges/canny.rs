//! The Canny detector ([`canny_into`]) after `cv::Canny`: Sobel magnitudes, non-maximum
//! suppression, the double threshold and hysteresis (the rules are listed in the edge module's
//! docs).

use image::GrayImage;

use super::ACC_BLOCK;
use super::bands::{BAND_ROWS, for_bands, for_bands_with, for_bands3};
use super::blur::pre_blur;
use super::params::{CannyParams, check_image, check_same_size};
use super::scratch::EdgeScratch;
use super::sobel::{rows3, sobel_row};
use crate::Result;

/// `tan(22.5°) · 2¹⁵`, rounded: OpenCV's integer sector boundary.
const TG22: i32 = 13573;
/// Map states during non-maximum suppression and hysteresis (OpenCV's 0/1/2, plus "done").
const MAP_WEAK: u8 = 0;
const MAP_NONE: u8 = 1;
const MAP_STRONG: u8 = 2;
const MAP_DONE: u8 = 3;

/// Non-maximum suppression and double threshold of image row `y`, OpenCV's rules.
///
/// `mag`: the padded magnitudes (`stride = w + 2` per row, zero frame), so the neighbours of
/// the pixel at flat index `p` along the quantised gradient are `p - d` and `p + d` with
/// `d = 1` (0°), `stride` (90°), `stride + 1` or `stride - 1` (the diagonals). `out`: the padded
/// map row (`stride`). Strong pixels' flat map indices are appended to `seeds`.
#[allow(clippy::too_many_arguments)]
fn nms_row(
    mag: &[i32],
    stride: usize,
    y: usize,
    gx: &[i16],
    gy: &[i16],
    out: &mut [u8],
    low: i32,
    high: i32,
    seeds: &mut Vec<usize>,
) {
    let w = gx.len();
    let row0 = (y + 1) * stride;
    if stride != w + 2 || gy.len() < w || out.len() < stride || mag.len() < row0 + 2 * stride {
        return;
    }
    out[0] = MAP_NONE;
    out[w + 1] = MAP_NONE;
    let o = &mut out[1..w + 1];
    o.fill(MAP_NONE);
    // As OpenCV's SIMD path: find the candidates (`m > low`, about 10 % of the pixels) with a
    // vectorised compare, then run the sector test, branch-free, on those only.
    // Neighbour offsets by sector code: 0 diagonal (equal gradient signs), 1 anti-diagonal,
    // 2 vertical (90°), 3 horizontal (0°); codes 2 and 3 compare `>=` with the next neighbour.
    let dtab = [stride + 1, stride - 1, stride, 1];
    for (blk, chunk) in mag[row0 + 1..row0 + 1 + w].chunks(ACC_BLOCK).enumerate() {
        let mut cand = [0u8; ACC_BLOCK];
        for (c, &m) in cand.iter_mut().zip(chunk) {
            *c = u8::from(m > low);
        }
        // One bit per pixel: gather the low bit of each byte of a word (the product puts bit
        // `8i` at `56 + i`, all partial products on distinct bits).
        let (words, _) = cand.as_chunks::<8>();
        let mut bits = 0u64;
        for (wi, word) in words.iter().enumerate() {
            let packed = u64::from_le_bytes(*word).wrapping_mul(0x0102_0408_1020_4080) >> 56;
            bits |= packed << (8 * wi);
        }
        while bits != 0 {
            let x = blk * ACC_BLOCK + bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let p = row0 + 1 + x;
            let m = mag[p];
            let xs = i32::from(gx[x]);
            let ys = i32::from(gy[x]);
            let ax = xs.abs();
            let ay = ys.abs() << 15;
            let tg22x = ax * TG22;
            let tg67x = tg22x + (ax << 16);
            // Sector code without branches (they would mispredict about half the time).
            let hor = usize::from(ay < tg22x);
            let straight = hor | usize::from(ay > tg67x);
            let opp = usize::from((xs ^ ys) < 0);
            let code = 2 * straight + (hor | ((1 - straight) & opp));
            let d = dtab[code & 3];
            let e = straight as i32;
            // 0° and 90°: `m > prev && m >= next`; diagonals: `m > prev && m > next`.
            let keep = (m > mag[p - d]) & (m > mag[p + d] - e);
            let strong = keep & (m > high);
            o[x] = u8::from(!keep) + 2 * u8::from(strong);
            if strong {
                seeds.push(p);
            }
        }
    }
}

/// Hysteresis: every weak pixel 8-connected to a strong one becomes an edge (`MAP_DONE`),
/// flooding from the strong pixels in `seeds`. The map's frame holds `MAP_NONE`, so neighbour
/// offsets never leave the buffer.
fn hysteresis(map: &mut [u8], stride: usize, seeds: &[Vec<usize>], stack: &mut Vec<usize>) {
    stack.clear();
    // Each offset is applied both ways: the 8 neighbours.
    let offsets = [stride + 1, stride, stride - 1, 1];
    for &start in seeds.iter().flatten() {
        if map.get(start) != Some(&MAP_STRONG) || start <= stride || start + stride + 1 >= map.len()
        {
            continue;
        }
        map[start] = MAP_DONE;
        stack.push(start);
        while let Some(p) = stack.pop() {
            for off in offsets {
                let q = p - off;
                if map[q] == MAP_WEAK {
                    map[q] = MAP_DONE;
                    stack.push(q);
                }
                let q = p + off;
                if map[q] == MAP_WEAK {
                    map[q] = MAP_DONE;
                    stack.push(q);
                }
            }
        }
    }
}

/// Canny edges of `src` into `dst` (255 = edge, 0 = not), agreeing with `cv2.Canny` on the
/// (optionally pre-smoothed) image; see the edge module's docs for the exact rules.
///
/// `dst` must have the size of `src`. The one-pixel frame of `dst` is always 0. OpenCV may mark
/// frame pixels: on the golden 644x484 frame its L1 output has one, the only pixel where we
/// differ; frame pixels still take part in suppression and hysteresis, so nothing else
/// changes. The Sobel gradients of the processed image stay in `scratch`
/// ([`EdgeScratch::gradient_x`]).
///
/// Errors: empty `src`, `dst` of another size, invalid `params` ([`CannyParams::validate`]).
pub fn canny_into(
    src: &GrayImage,
    params: &CannyParams,
    scratch: &mut EdgeScratch,
    dst: &mut GrayImage,
) -> Result<()> {
    let (w, h) = check_image("src", src)?;
    check_same_size("dst", (w, h), dst)?;
    params.validate()?;

    let EdgeScratch {
        width,
        height,
        kernel_q8,
        smoothed,
        tmp16,
        gx,
        gy,
        mag,
        map,
        stack,
        seeds,
        ..
    } = scratch;
    *width = w;
    *height = h;

    let input = pre_blur(src, params.sigma, params.ksize, kernel_q8, tmp16, smoothed);

    // Thresholds as OpenCV forms them (`cvFloor`, squared for L2).
    let (low, high) = if params.l2 {
        let sq = |t: f32| {
            let t = f64::from(t).min(32767.0);
            (t * t).floor() as i32
        };
        (sq(params.low), sq(params.high))
    } else {
        (
            f64::from(params.low).floor().min(f64::from(i32::MAX)) as i32,
            f64::from(params.high).floor().min(f64::from(i32::MAX)) as i32,
        )
    };

    // Gradients and magnitudes (magnitude rows padded with zeros: `(w + 2) x (h + 2)`).
    let stride = w + 2;
    gx.resize(w * h, 0);
    gy.resize(w * h, 0);
    mag.resize(stride * (h + 2), 0);
    mag[..stride].fill(0);
    mag[stride * (h + 1)..].fill(0);
    let l2 = params.l2;
    for_bands3(
        gx,
        w,
        gy,
        w,
        &mut mag[stride..stride * (h + 1)],
        stride,
        |y0, bx, by, bm| {
            for (k, ((rx, ry), rm)) in bx
                .chunks_mut(w)
                .zip(by.chunks_mut(w))
                .zip(bm.chunks_mut(stride))
                .enumerate()
            {
                let (a, b, c) = rows3(input, w, h, y0 + k);
                sobel_row(a, b, c, rx, ry);
                rm[0] = 0;
                rm[w + 1] = 0;
                let inner = &mut rm[1..w + 1];
                if l2 {
                    for ((m, &dx), &dy) in inner.iter_mut().zip(rx.iter()).zip(ry.iter()) {
                        *m = i32::from(dx) * i32::from(dx) + i32::from(dy) * i32::from(dy);
                    }
                } else {
                    for ((m, &dx), &dy) in inner.iter_mut().zip(rx.iter()).zip(ry.iter()) {
                        *m = i32::from(dx).abs() + i32::from(dy).abs();
                    }
                }
            }
        },
    );

    // Non-maximum suppression into the padded map (frame = MAP_NONE).
    map.resize(stride * (h + 2), MAP_NONE);
    map[..stride].fill(MAP_NONE);
    map[stride * (h + 1)..].fill(MAP_NONE);
    {
        let (gx, gy, mag) = (&*gx, &*gy, &*mag);
        seeds.resize_with(h.div_ceil(BAND_ROWS), Vec::new);
        for_bands_with(
            &mut map[stride..stride * (h + 1)],
            stride,
            seeds,
            |y0, band, band_seeds| {
                band_seeds.clear();
                for (k, out) in band.chunks_mut(stride).enumerate() {
                    let y = y0 + k;
                    nms_row(
                        mag,
                        stride,
                        y,
                        &gx[y * w..(y + 1) * w],
                        &gy[y * w..(y + 1) * w],
                        out,
                        low,
                        high,
                        band_seeds,
                    );
                }
            },
        );
    }

    hysteresis(map, stride, seeds, stack);

    // Final pass: 255 where the map says edge; the image frame is cleared.
    let map = &*map;
    let d: &mut [u8] = dst;
    for_bands(d, w, |y0, band| {
        for (k, out) in band.chunks_mut(w).enumerate() {
            let y = y0 + k;
            if y == 0 || y + 1 >= h {
                out.fill(0);
                continue;
            }
            let mrow = &map[(y + 1) * stride + 1..(y + 1) * stride + 1 + w];
            for (o, &m) in out.iter_mut().zip(mrow) {
                *o = if m >= MAP_STRONG { 255 } else { 0 };
            }
            out[0] = 0;
            out[w - 1] = 0;
        }
    });
    Ok(())
}

/// Allocating convenience wrapper of [`canny_into`].
pub fn canny(src: &GrayImage, params: &CannyParams) -> Result<GrayImage> {
    let mut scratch = EdgeScratch::new();
    let mut dst = GrayImage::new(src.width(), src.height());
    canny_into(src, params, &mut scratch, &mut dst)?;
    Ok(dst)
}
