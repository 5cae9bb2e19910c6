//! The 3x3 Sobel gradient with `BORDER_REPLICATE`, row by row: the `i16` derivatives that Canny
//! suppresses and keeps, and the thresholded magnitude mask that the edge map spreads.

/// 3x3 Sobel `(gx, gy)` at column `x` of the rows `a` (above), `b`, `c` (below), with the
/// neighbouring columns `xm`, `xp` (replicated at the image border by the caller).
#[inline(always)]
fn sobel_px(a: &[u8], b: &[u8], c: &[u8], xm: usize, x: usize, xp: usize) -> (i16, i16) {
    let (am, a0, ap) = (i16::from(a[xm]), i16::from(a[x]), i16::from(a[xp]));
    let (bm, bp) = (i16::from(b[xm]), i16::from(b[xp]));
    let (cm, c0, cp) = (i16::from(c[xm]), i16::from(c[x]), i16::from(c[xp]));
    let gx = (ap - am) + 2 * (bp - bm) + (cp - cm);
    let gy = (cm - am) + 2 * (c0 - a0) + (cp - ap);
    (gx, gy)
}

/// Sobel derivatives of one row (`BORDER_REPLICATE` at the left and right ends).
pub(super) fn sobel_row(a: &[u8], b: &[u8], c: &[u8], gx: &mut [i16], gy: &mut [i16]) {
    let w = gx.len();
    if w == 0 || a.len() < w || b.len() < w || c.len() < w || gy.len() < w {
        return;
    }
    let (g0x, g0y) = sobel_px(a, b, c, 0, 0, 1.min(w - 1));
    gx[0] = g0x;
    gy[0] = g0y;
    if w == 1 {
        return;
    }
    let (glx, gly) = sobel_px(a, b, c, w - 2, w - 1, w - 1);
    gx[w - 1] = glx;
    gy[w - 1] = gly;
    let n = w - 2;
    let (a0, a1, a2) = (&a[..n], &a[1..n + 1], &a[2..n + 2]);
    let (b0, b2) = (&b[..n], &b[2..n + 2]);
    let (c0, c1, c2) = (&c[..n], &c[1..n + 1], &c[2..n + 2]);
    let gxo = &mut gx[1..n + 1];
    let gyo = &mut gy[1..n + 1];
    for i in 0..n {
        let (am, a_, ap) = (i16::from(a0[i]), i16::from(a1[i]), i16::from(a2[i]));
        let (bm, bp) = (i16::from(b0[i]), i16::from(b2[i]));
        let (cm, c_, cp) = (i16::from(c0[i]), i16::from(c1[i]), i16::from(c2[i]));
        gxo[i] = (ap - am) + 2 * (bp - bm) + (cp - cm);
        gyo[i] = (cm - am) + 2 * (c_ - a_) + (cp - ap);
    }
}

/// Binary mask row: 1 where `gx² + gy² > t2` (Sobel, `BORDER_REPLICATE`), else 0.
pub(super) fn sobel_mask_row(a: &[u8], b: &[u8], c: &[u8], t2: i32, out: &mut [u8]) {
    let w = out.len();
    if w == 0 || a.len() < w || b.len() < w || c.len() < w {
        return;
    }
    let sq = |(gx, gy): (i16, i16)| i32::from(gx) * i32::from(gx) + i32::from(gy) * i32::from(gy);
    out[0] = u8::from(sq(sobel_px(a, b, c, 0, 0, 1.min(w - 1))) > t2);
    if w == 1 {
        return;
    }
    out[w - 1] = u8::from(sq(sobel_px(a, b, c, w - 2, w - 1, w - 1)) > t2);
    let n = w - 2;
    let (a0, a1, a2) = (&a[..n], &a[1..n + 1], &a[2..n + 2]);
    let (b0, b2) = (&b[..n], &b[2..n + 2]);
    let (c0, c1, c2) = (&c[..n], &c[1..n + 1], &c[2..n + 2]);
    let o = &mut out[1..n + 1];
    for i in 0..n {
        let (am, a_, ap) = (i16::from(a0[i]), i16::from(a1[i]), i16::from(a2[i]));
        let (bm, bp) = (i16::from(b0[i]), i16::from(b2[i]));
        let (cm, c_, cp) = (i16::from(c0[i]), i16::from(c1[i]), i16::from(c2[i]));
        let gx = (ap - am) + 2 * (bp - bm) + (cp - cm);
        let gy = (cm - am) + 2 * (c_ - a_) + (cp - ap);
        o[i] = u8::from(sq((gx, gy)) > t2);
    }
}

/// The three source rows around `y` with `BORDER_REPLICATE` at the top and bottom.
#[inline]
pub(super) fn rows3(src: &[u8], w: usize, h: usize, y: usize) -> (&[u8], &[u8], &[u8]) {
    let ya = y.saturating_sub(1);
    let yc = (y + 1).min(h - 1);
    (
        &src[ya * w..ya * w + w],
        &src[y * w..y * w + w],
        &src[yc * w..yc * w + w],
    )
}
