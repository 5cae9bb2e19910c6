//! Cleaning a raw foreground mask into a silhouette ([`clean_mask_into`]: opening, closing,
//! small components dropped, holes filled), and precomputed masks read as silhouettes.

use image::GrayImage;

use crate::{Result, VisionError};

/// Parameters of [`clean_mask_into`]. Radii in pixels of the L1 (diamond) structuring element;
/// 0 disables the step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CleanupParams {
    /// Opening radius, pixels (`0..=64`): removes speckle thinner than `2r + 1`. Default 1.
    pub open_radius_px: u32,
    /// Closing radius, pixels (`0..=64`): joins limbs and bridges gaps up to `2r` wide.
    /// Default 2.
    pub close_radius_px: u32,
    /// Connected components (8-connectivity) with fewer pixels are dropped; 0 keeps all.
    /// Default 150 px.
    pub min_component_area_px: u32,
    /// A component none of whose pixels lies within this share of the largest component's
    /// height of it (Chebyshev distance, px) is dropped: a lighting change, a shadow or a
    /// reflection away from the person, which the likelihood would otherwise stretch a limb
    /// to cover (and which would move the silhouette's extent). Parts of the person that the
    /// subtraction splits off (a foot, a hand) lie within a few pixels and are kept. 0 keeps
    /// every component. Default 0.05.
    pub max_gap_to_largest: f32,
    /// Fill background regions not connected (4-connectivity) to the image border.
    /// Default true.
    pub fill_holes: bool,
}

impl CleanupParams {
    /// Checks the settings: radii of at most 64 px, a finite gap share of at least 0.
    pub fn validate(&self) -> Result<()> {
        for (name, r) in [
            ("open_radius_px", self.open_radius_px),
            ("close_radius_px", self.close_radius_px),
        ] {
            if r > MAX_MORPH_RADIUS {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: r.to_string(),
                    expected: "0..=64",
                });
            }
        }
        if !(self.max_gap_to_largest.is_finite() && self.max_gap_to_largest >= 0.0) {
            return Err(VisionError::InvalidParameter {
                name: "max_gap_to_largest",
                value: self.max_gap_to_largest.to_string(),
                expected: "a finite share >= 0 of the largest component's height",
            });
        }
        Ok(())
    }
}

impl Default for CleanupParams {
    fn default() -> Self {
        Self {
            open_radius_px: 1,
            close_radius_px: 2,
            min_component_area_px: 150,
            max_gap_to_largest: 0.05,
            fill_holes: true,
        }
    }
}

/// Reusable work memory of [`clean_mask_into`] (a pixel queue, a mask-sized byte buffer and the
/// list of components); grows to the largest mask seen and is then reused without allocating.
#[derive(Debug, Clone, Default)]
pub struct CleanupScratch {
    queue: Vec<u32>,
    frontier: Vec<u32>,
    next_frontier: Vec<u32>,
    tmp: Vec<u8>,
    components: Vec<Component>,
}

/// One kept connected component: a pixel of it, its size and its height.
#[derive(Debug, Clone, Copy)]
struct Component {
    seed: usize,
    area: usize,
    height: usize,
}

impl CleanupScratch {
    /// Empty scratch (allocates on first use).
    pub fn new() -> Self {
        Self::default()
    }
}

const MAX_MORPH_RADIUS: u32 = 64;

/// Cleans a binary mask (any value > 0 = foreground) into `out` (0/255): opening (speckle),
/// closing (joins limbs), removal of 8-connected components smaller than
/// `min_component_area_px` and of those farther than `max_gap_to_largest` from the largest,
/// then optional hole filling, in that order. Erosion and dilation by
/// the L1 ball (diamond) of radius `r` are `r` iterations of the 4-neighbour cross, each a
/// vectorisable min/max over rows, O(pixels · r); pixels outside the image count neither as
/// foreground nor as background (the result equals `imageproc::morphology::open`/`close` with
/// `Norm::L1`). Hole filling only floods the bounding box of the foreground.
///
/// # Errors
/// [`VisionError::DimensionMismatch`] if `out` differs in size from `mask`;
/// [`VisionError::InvalidParameter`] for a radius above 64 or a negative or non-finite
/// `max_gap_to_largest`.
pub fn clean_mask_into(
    mask: &GrayImage,
    params: &CleanupParams,
    scratch: &mut CleanupScratch,
    out: &mut GrayImage,
) -> Result<()> {
    check_same_size("cleaned mask size", mask, out)?;
    params.validate()?;
    for (o, m) in out.iter_mut().zip(mask.iter()) {
        *o = if *m > 0 { 255 } else { 0 };
    }
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    if w == 0 || h == 0 {
        return Ok(());
    }
    let buf: &mut [u8] = out;
    let (r_open, r_close) = (params.open_radius_px, params.close_radius_px);
    morph(buf, &mut scratch.tmp, w, h, r_open, Morph::Erode);
    morph(buf, &mut scratch.tmp, w, h, r_open, Morph::Dilate);
    morph(buf, &mut scratch.tmp, w, h, r_close, Morph::Dilate);
    morph(buf, &mut scratch.tmp, w, h, r_close, Morph::Erode);
    if params.min_component_area_px > 1 || params.max_gap_to_largest > 0.0 {
        filter_components(
            buf,
            w,
            h,
            params.min_component_area_px as usize,
            params.max_gap_to_largest,
            scratch,
        );
    }
    if params.fill_holes {
        fill_holes(buf, w, h, scratch);
    }
    Ok(())
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Morph {
    Erode,
    Dilate,
}

/// `r` steps of erosion or dilation of a 0/255 buffer by the 4-neighbour cross.
fn morph(buf: &mut [u8], tmp: &mut Vec<u8>, w: usize, h: usize, r: u32, op: Morph) {
    if r == 0 {
        return;
    }
    tmp.clear();
    tmp.resize(buf.len(), 0);
    for i in 0..r {
        if i % 2 == 0 {
            cross_step(buf, tmp, w, h, op);
        } else {
            cross_step(tmp, buf, w, h, op);
        }
    }
    if r % 2 == 1 {
        buf.copy_from_slice(tmp);
    }
}

/// `dst = min` (erode) or `max` (dilate) of `src` over each pixel and its in-image 4-neighbours.
fn cross_step(src: &[u8], dst: &mut [u8], w: usize, h: usize, op: Morph) {
    // One instance per operation, so that `f` is always a direct, inlined call: through a
    // function pointer (a `match` yielding `u8::min` or `u8::max`) it was a call per pixel
    // whenever this function happened not to be inlined: 30 % of a folder take's CPU time in
    // one build, nothing in the next.
    match op {
        Morph::Erode => cross_step_with(src, dst, w, h, u8::min),
        Morph::Dilate => cross_step_with(src, dst, w, h, u8::max),
    }
}

/// [`cross_step`] with the operation `f`.
fn cross_step_with(src: &[u8], dst: &mut [u8], w: usize, h: usize, f: impl Fn(u8, u8) -> u8) {
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        let up = if y > 0 { &src[(y - 1) * w..y * w] } else { row };
        let down = if y + 1 < h {
            &src[(y + 1) * w..(y + 2) * w]
        } else {
            row
        };
        let out = &mut dst[y * w..(y + 1) * w];
        for (((o, a), b), c) in out.iter_mut().zip(row).zip(up).zip(down) {
            *o = f(f(*a, *b), *c);
        }
        if w > 1 {
            for ((o, l), r) in out[1..w - 1].iter_mut().zip(&row[..w - 2]).zip(&row[2..]) {
                *o = f(*o, f(*l, *r));
            }
            out[0] = f(out[0], row[1]);
            out[w - 1] = f(out[w - 1], row[w - 2]);
        }
    }
}

fn check_same_size(what: &'static str, a: &GrayImage, b: &GrayImage) -> Result<()> {
    if a.dimensions() != b.dimensions() {
        return Err(VisionError::DimensionMismatch {
            what,
            expected: format!("{}x{}", a.width(), a.height()),
            got: format!("{}x{}", b.width(), b.height()),
        });
    }
    Ok(())
}

/// Marks used by the flood fills in a 0/255 buffer.
const UNSEEN_FG: u8 = 255;
const KEPT_FG: u8 = 254;
const NEAR_FG: u8 = 253;
const REACHED_BG: u8 = 1;

/// Breadth-first 8-connected labelling using the buffer itself as the visited map: each
/// component's pixels are the queue it filled, so small ones are erased in place; then, with
/// `max_gap_to_largest > 0`, the components too far from the largest are erased too.
fn filter_components(
    buf: &mut [u8],
    w: usize,
    h: usize,
    min_area: usize,
    max_gap_to_largest: f32,
    scratch: &mut CleanupScratch,
) {
    let CleanupScratch {
        queue,
        frontier,
        next_frontier: next,
        tmp: reached,
        components,
    } = scratch;
    components.clear();
    for seed in 0..buf.len() {
        if buf[seed] != UNSEEN_FG {
            continue;
        }
        let c = flood(buf, w, h, seed, UNSEEN_FG, KEPT_FG, queue);
        if c.area < min_area {
            for &i in queue.iter() {
                buf[i as usize] = 0;
            }
        } else {
            components.push(c);
        }
    }
    let largest = components.iter().copied().max_by_key(|c| c.area);
    if let (true, Some(largest)) = (max_gap_to_largest > 0.0 && components.len() > 1, largest) {
        // Rings of 8-neighbours grown out of the largest component, one pixel of Chebyshev
        // distance each: a component that a ring reaches is kept whole (it does not grow
        // rings itself), the others are dropped.
        let rings = (max_gap_to_largest * largest.height as f32).ceil() as usize;
        flood(buf, w, h, largest.seed, KEPT_FG, NEAR_FG, queue);
        reached.clear();
        reached.resize(buf.len(), 0);
        frontier.clear();
        for &i in queue.iter() {
            reached[i as usize] = 1;
            frontier.push(i);
        }
        for _ in 0..rings {
            next.clear();
            for &i in frontier.iter() {
                for_each_neighbour(i as usize, w, h, |j| {
                    if reached[j] != 0 {
                        return;
                    }
                    reached[j] = 1;
                    if buf[j] == KEPT_FG {
                        flood(buf, w, h, j, KEPT_FG, NEAR_FG, queue);
                        for &k in queue.iter() {
                            reached[k as usize] = 1;
                        }
                    } else {
                        next.push(j as u32);
                    }
                });
            }
            std::mem::swap(frontier, next);
            if frontier.is_empty() {
                break;
            }
        }
        for p in buf.iter_mut() {
            if *p == KEPT_FG {
                *p = 0;
            }
        }
    }
    for p in buf.iter_mut() {
        if *p == KEPT_FG || *p == NEAR_FG {
            *p = 255;
        }
    }
}

/// Calls `f` with the index of every 8-neighbour of pixel `i` inside the `w × h` image.
fn for_each_neighbour(i: usize, w: usize, h: usize, mut f: impl FnMut(usize)) {
    let (x, y) = (i % w, i / w);
    let (x0, x1) = (x.saturating_sub(1), (x + 1).min(w - 1));
    let (y0, y1) = (y.saturating_sub(1), (y + 1).min(h - 1));
    for ny in y0..=y1 {
        for nx in x0..=x1 {
            let j = ny * w + nx;
            if j != i {
                f(j);
            }
        }
    }
}

/// Sets the 8-connected region of pixels equal to `from` around `seed` (one of them) to `to`;
/// leaves the region's pixels in `queue` and returns its size and height.
fn flood(
    buf: &mut [u8],
    w: usize,
    h: usize,
    seed: usize,
    from: u8,
    to: u8,
    queue: &mut Vec<u32>,
) -> Component {
    queue.clear();
    buf[seed] = to;
    queue.push(seed as u32);
    let (mut y0, mut y1) = (seed / w, seed / w);
    let mut head = 0;
    while head < queue.len() {
        let i = queue[head] as usize;
        head += 1;
        let y = i / w;
        (y0, y1) = (y0.min(y), y1.max(y));
        for_each_neighbour(i, w, h, |j| {
            if buf[j] == from {
                buf[j] = to;
                queue.push(j as u32);
            }
        });
    }
    Component {
        seed,
        area: queue.len(),
        height: y1 - y0 + 1,
    }
}

/// Inclusive bounding box `(x0, y0, x1, y1)` of the non-zero pixels of the first `h` rows of a
/// `w`-wide buffer; `None` when there are none.
pub(crate) fn foreground_bounds(
    buf: &[u8],
    w: usize,
    h: usize,
) -> Option<(usize, usize, usize, usize)> {
    let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
    for (y, row) in buf.chunks_exact(w.max(1)).take(h).enumerate() {
        if let Some(first) = row.iter().position(|p| *p != 0) {
            let last = row.iter().rposition(|p| *p != 0).unwrap_or(first);
            x0 = x0.min(first);
            x1 = x1.max(last);
            y0 = y0.min(y);
            y1 = y;
        }
    }
    (x0 != usize::MAX).then_some((x0, y0, x1, y1))
}

/// Floods the background from the border (4-connectivity, the dual of 8-connected foreground);
/// background not reached is a hole and becomes foreground.
fn fill_holes(buf: &mut [u8], w: usize, h: usize, scratch: &mut CleanupScratch) {
    // Bounding box of the foreground: background outside it reaches the border trivially, and
    // background on its boundary is next to such pixels (or on the border), so seeding the
    // flood there and staying inside the box is exact.
    let Some((x0, y0, x1, y1)) = foreground_bounds(buf, w, h) else {
        return;
    };
    debug_assert!(y1 < h);
    let q = &mut scratch.queue;
    q.clear();
    let seed = |i: usize, buf: &mut [u8], q: &mut Vec<u32>| {
        if buf[i] == 0 {
            buf[i] = REACHED_BG;
            q.push(i as u32);
        }
    };
    for x in x0..=x1 {
        seed(y0 * w + x, buf, q);
        seed(y1 * w + x, buf, q);
    }
    for y in y0..=y1 {
        seed(y * w + x0, buf, q);
        seed(y * w + x1, buf, q);
    }
    let mut head = 0;
    while head < q.len() {
        let i = q[head] as usize;
        head += 1;
        let (x, y) = (i % w, i / w);
        if x > x0 {
            seed(i - 1, buf, q);
        }
        if x < x1 {
            seed(i + 1, buf, q);
        }
        if y > y0 {
            seed(i - w, buf, q);
        }
        if y < y1 {
            seed(i + w, buf, q);
        }
    }
    for row in buf.chunks_exact_mut(w).take(y1 + 1).skip(y0) {
        for p in &mut row[x0..=x1] {
            *p = match *p {
                0 => 255,
                REACHED_BG => 0,
                v => v,
            };
        }
    }
}

/// Converts a precomputed mask of the sequence format (0 = background, > 0 = person) into a
/// 0/255 mask in `out`.
///
/// # Errors
/// [`VisionError::DimensionMismatch`] if `out` differs in size from `src`.
pub fn mask_from_precomputed_into(src: &GrayImage, out: &mut GrayImage) -> Result<()> {
    check_same_size("mask size", src, out)?;
    for (o, s) in out.iter_mut().zip(src.iter()) {
        *o = if *s > 0 { 255 } else { 0 };
    }
    Ok(())
}

/// Fraction of the mask's pixels that are foreground (> 0), in `[0, 1]`; 0 for an empty mask.
pub fn mask_foreground_fraction(mask: &GrayImage) -> f64 {
    let n = mask.as_raw().len();
    if n == 0 {
        return 0.0;
    }
    mask.iter().filter(|p| **p > 0).count() as f64 / n as f64
}
