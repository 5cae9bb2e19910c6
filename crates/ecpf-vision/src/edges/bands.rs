//! Row-band parallelism: the row passes of the blur, the Sobel, the suppression and the edge map
//! run over bands of [`BAND_ROWS`] rows, in parallel with the `rayon` feature once an image is
//! large enough; every band is computed as in the serial build, so results are bit-identical.

#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Rows per parallel work item.
pub(super) const BAND_ROWS: usize = 16;
/// Buffers smaller than this (elements, about a 360x360 image) are processed serially: below
/// it the fork-join overhead of the row passes outweighs the gain.
#[cfg(feature = "rayon")]
const PAR_MIN_ELEMENTS: usize = 1 << 17;

/// Calls `f(first_row, band)` for consecutive bands of `BAND_ROWS` rows of `row_len` elements.
pub(super) fn for_bands<T, F>(buf: &mut [T], row_len: usize, f: F)
where
    T: Send,
    F: Fn(usize, &mut [T]) + Sync + Send,
{
    let chunk = row_len * BAND_ROWS;
    if chunk == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if buf.len() >= PAR_MIN_ELEMENTS {
        buf.par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(b, c)| f(b * BAND_ROWS, c));
        return;
    }
    buf.chunks_mut(chunk)
        .enumerate()
        .for_each(|(b, c)| f(b * BAND_ROWS, c));
}

/// Like [`for_bands`], handing band `i` also `extra[i]` (`extra` holds one item per band).
pub(super) fn for_bands_with<T, E, F>(buf: &mut [T], row_len: usize, extra: &mut [E], f: F)
where
    T: Send,
    E: Send,
    F: Fn(usize, &mut [T], &mut E) + Sync + Send,
{
    let chunk = row_len * BAND_ROWS;
    if chunk == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if buf.len() >= PAR_MIN_ELEMENTS {
        buf.par_chunks_mut(chunk)
            .zip(extra.par_iter_mut())
            .enumerate()
            .for_each(|(b, (c, e))| f(b * BAND_ROWS, c, e));
        return;
    }
    buf.chunks_mut(chunk)
        .zip(extra.iter_mut())
        .enumerate()
        .for_each(|(b, (c, e))| f(b * BAND_ROWS, c, e));
}

/// Calls `f(first_row, band, b_chunk)` for consecutive chunks of `a` (`a_chunk` elements,
/// `BAND_ROWS` rows) and `b` (`b_chunk` elements each, a per-band work area).
pub(super) fn for_band_pairs<A, B, F>(
    a: &mut [A],
    a_chunk: usize,
    b: &mut [B],
    b_chunk: usize,
    f: F,
) where
    A: Send,
    B: Send,
    F: Fn(usize, &mut [A], &mut [B]) + Sync + Send,
{
    if a_chunk == 0 || b_chunk == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if a.len() >= PAR_MIN_ELEMENTS {
        a.par_chunks_mut(a_chunk)
            .zip(b.par_chunks_mut(b_chunk))
            .enumerate()
            .for_each(|(i, (x, y))| f(i * BAND_ROWS, x, y));
        return;
    }
    a.chunks_mut(a_chunk)
        .zip(b.chunks_mut(b_chunk))
        .enumerate()
        .for_each(|(i, (x, y))| f(i * BAND_ROWS, x, y));
}

/// Like [`for_bands`] over three row-aligned buffers at once.
pub(super) fn for_bands3<A, B, C, F>(
    a: &mut [A],
    la: usize,
    b: &mut [B],
    lb: usize,
    c: &mut [C],
    lc: usize,
    f: F,
) where
    A: Send,
    B: Send,
    C: Send,
    F: Fn(usize, &mut [A], &mut [B], &mut [C]) + Sync + Send,
{
    if la == 0 || lb == 0 || lc == 0 {
        return;
    }
    #[cfg(feature = "rayon")]
    if a.len() >= PAR_MIN_ELEMENTS {
        a.par_chunks_mut(la * BAND_ROWS)
            .zip(b.par_chunks_mut(lb * BAND_ROWS))
            .zip(c.par_chunks_mut(lc * BAND_ROWS))
            .enumerate()
            .for_each(|(i, ((x, y), z))| f(i * BAND_ROWS, x, y, z));
        return;
    }
    a.chunks_mut(la * BAND_ROWS)
        .zip(b.chunks_mut(lb * BAND_ROWS))
        .zip(c.chunks_mut(lc * BAND_ROWS))
        .enumerate()
        .for_each(|(i, ((x, y), z))| f(i * BAND_ROWS, x, y, z));
}
