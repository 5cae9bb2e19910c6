//! The pixel arithmetic of the background model: one pixel's Stauffer & Grimson update and its
//! classification against the sorted mixture, row by row, with the constants of a frame
//! ([`Kernel`]). [`BackgroundModel`](super::model::BackgroundModel) runs it over the rows of a
//! frame, in parallel with the `rayon` feature.

use super::model::BackgroundParams;

/// Per-frame constants of the pixel kernels.
#[derive(Clone, Copy)]
pub(super) struct Kernel {
    k: usize,
    c: usize,
    alpha: f32,
    /// `λ² · C`.
    match2: f32,
    min_var: f32,
    max_var: f32,
    init_var: f32,
    new_weight: f32,
    ratio: f32,
    /// `P_fg · 256^−C / (1 − P_fg)`, the threshold on `p(x | bg)`.
    fg_level: f32,
    /// `(2π)^(−C/2)`.
    norm: f32,
    inv_c: f32,
    /// `τ` of the shadow test; 1 or more turns it off.
    shadow_tau: f32,
}

impl Kernel {
    pub(super) fn new(p: &BackgroundParams, c: usize, alpha: f32) -> Self {
        let cf = c as f32;
        let u = 256f32.powi(-(c as i32));
        Self {
            k: p.components,
            c,
            alpha,
            match2: p.match_sigmas * p.match_sigmas * cf,
            min_var: p.min_variance,
            max_var: p.max_variance,
            init_var: p.initial_variance,
            new_weight: p.initial_weight.max(alpha),
            ratio: p.background_ratio,
            fg_level: p.foreground_prior * u / (1.0 - p.foreground_prior),
            norm: (2.0 * std::f32::consts::PI).powf(-0.5 * cf),
            inv_c: 1.0 / cf,
            shadow_tau: p.shadow_brightness,
        }
    }

    #[inline]
    fn dist2<const C: usize>(x: &[u8], mean: &[f32]) -> f32 {
        let mut d2 = 0.0;
        for (xc, mc) in x[..C].iter().zip(&mean[..C]) {
            let d = f32::from(*xc) - mc;
            d2 += d * d;
        }
        d2
    }

    /// True if `x` is foreground under the (sorted) mixture `w, m, v` of one pixel.
    #[inline]
    fn classify<const C: usize>(&self, x: &[u8], w: &[f32], m: &[f32], v: &[f32]) -> bool {
        let mut wsum = 0.0f32;
        let mut p = 0.0f32;
        for j in 0..self.k {
            let wj = w[j];
            if wj <= 0.0 {
                break;
            }
            let inv_v = 1.0 / v[j];
            let d2 = Self::dist2::<C>(x, &m[j * C..(j + 1) * C]);
            // σ^−C for C = 1 or 3.
            let scale = if C == 1 {
                inv_v.sqrt()
            } else {
                inv_v * inv_v.sqrt()
            };
            p += wj * scale * (-0.5 * d2 * inv_v).exp();
            wsum += wj;
            if wsum > self.ratio {
                break;
            }
        }
        if wsum <= 0.0 {
            return true;
        }
        // P_fg u > (1 − P_fg) p / wsum, with p lacking the (2π)^(−C/2) factor.
        self.fg_level * wsum > self.norm * p && !(C == 3 && self.shadow::<C>(x, w, m, v))
    }

    /// True if `x` is a cast shadow on one of the background components of the pixel: the
    /// component's colour darkened by a factor `a` in `[τ, 1]` and otherwise within the match
    /// threshold (`|x − a μ|² < λ² C σ² a²`), the test of OpenCV's `BackgroundSubtractorMOG2`
    /// (Prati et al., "Detecting moving shadows", PAMI 2003). Colour frames only: in gray every
    /// darker value passes.
    #[inline]
    fn shadow<const C: usize>(&self, x: &[u8], w: &[f32], m: &[f32], v: &[f32]) -> bool {
        if self.shadow_tau >= 1.0 {
            return false;
        }
        let mut wsum = 0.0f32;
        for j in 0..self.k {
            if w[j] <= 0.0 {
                break;
            }
            let mean = &m[j * C..(j + 1) * C];
            let (mut dot, mut norm2) = (0.0f32, 0.0f32);
            for (xc, mc) in x[..C].iter().zip(mean) {
                dot += f32::from(*xc) * mc;
                norm2 += mc * mc;
            }
            if norm2 > 0.0 && dot <= norm2 && dot >= self.shadow_tau * norm2 {
                let a = dot / norm2;
                let mut d2 = 0.0f32;
                for (xc, mc) in x[..C].iter().zip(mean) {
                    let d = a * mc - f32::from(*xc);
                    d2 += d * d;
                }
                if d2 < self.match2 * v[j] * a * a {
                    return true;
                }
            }
            wsum += w[j];
            if wsum > self.ratio {
                break;
            }
        }
        false
    }

    /// Classifies one row: `x` holds `W·C` bytes, `w, m, v` the row's mixtures, `out` `W` bytes.
    pub(super) fn classify_row(&self, x: &[u8], w: &[f32], m: &[f32], v: &[f32], out: &mut [u8]) {
        if self.c == 1 {
            self.classify_row_c::<1>(x, w, m, v, out);
        } else {
            self.classify_row_c::<3>(x, w, m, v, out);
        }
    }

    fn classify_row_c<const C: usize>(
        &self,
        x: &[u8],
        w: &[f32],
        m: &[f32],
        v: &[f32],
        out: &mut [u8],
    ) {
        let (k, c) = (self.k, C);
        for ((((xs, ws), ms), vs), o) in x
            .chunks_exact(c)
            .zip(w.chunks_exact(k))
            .zip(m.chunks_exact(k * c))
            .zip(v.chunks_exact(k))
            .zip(out.iter_mut())
        {
            *o = if self.classify::<C>(xs, ws, ms, vs) {
                255
            } else {
                0
            };
        }
    }

    /// Updates one row, classifying each pixel first (pre-update model) when `out` is given.
    pub(super) fn update_row(
        &self,
        x: &[u8],
        w: &mut [f32],
        m: &mut [f32],
        v: &mut [f32],
        out: Option<&mut [u8]>,
    ) {
        if self.c == 1 {
            self.update_row_c::<1>(x, w, m, v, out);
        } else {
            self.update_row_c::<3>(x, w, m, v, out);
        }
    }

    fn update_row_c<const C: usize>(
        &self,
        x: &[u8],
        w: &mut [f32],
        m: &mut [f32],
        v: &mut [f32],
        out: Option<&mut [u8]>,
    ) {
        let (k, c) = (self.k, C);
        let pixels = x
            .chunks_exact(c)
            .zip(w.chunks_exact_mut(k))
            .zip(m.chunks_exact_mut(k * c))
            .zip(v.chunks_exact_mut(k));
        match out {
            Some(out) => {
                for ((((xs, ws), ms), vs), o) in pixels.zip(out.iter_mut()) {
                    *o = if self.classify::<C>(xs, ws, ms, vs) {
                        255
                    } else {
                        0
                    };
                    self.update::<C>(xs, ws, ms, vs);
                }
            }
            None => {
                for (((xs, ws), ms), vs) in pixels {
                    self.update::<C>(xs, ws, ms, vs);
                }
            }
        }
    }

    /// One online update of the mixture `w, m, v` of one pixel with value `x`.
    #[inline]
    fn update<const C: usize>(&self, x: &[u8], w: &mut [f32], m: &mut [f32], v: &mut [f32]) {
        let (k, c, alpha) = (self.k, C, self.alpha);
        let mut matched = None;
        for j in 0..k {
            if w[j] <= 0.0 {
                break;
            }
            let d2 = Self::dist2::<C>(x, &m[j * c..(j + 1) * c]);
            if d2 < self.match2 * v[j] {
                matched = Some(j);
                break;
            }
        }
        let decay = 1.0 - alpha;
        for wj in w.iter_mut() {
            *wj *= decay;
        }
        let moved = match matched {
            Some(j) => {
                w[j] += alpha;
                let rho = (alpha / w[j]).min(1.0);
                let mut d2 = 0.0;
                for (mc, xc) in m[j * c..(j + 1) * c].iter_mut().zip(x) {
                    let xf = f32::from(*xc);
                    *mc += rho * (xf - *mc);
                    let d = xf - *mc;
                    d2 += d * d;
                }
                let var = v[j] + rho * (d2 * self.inv_c - v[j]);
                v[j] = var.clamp(self.min_var, self.max_var);
                j
            }
            None => {
                let j = k - 1;
                w[j] = self.new_weight;
                for (mc, xc) in m[j * c..(j + 1) * c].iter_mut().zip(x) {
                    *mc = f32::from(*xc);
                }
                v[j] = self.init_var;
                j
            }
        };
        let total: f32 = w.iter().sum();
        if total > 0.0 {
            let inv = 1.0 / total;
            for wj in w.iter_mut() {
                *wj *= inv;
            }
        }
        // Only component `moved` changed its key ω/σ relative to the others (the rest were scaled
        // by the same factor), so one pass of insertion towards either end restores the order.
        // ω_a/σ_a > ω_b/σ_b ⟺ ω_a² σ_b² > ω_b² σ_a² (no division).
        let before =
            |w: &[f32], v: &[f32], a: usize, b: usize| w[a] * w[a] * v[b] > w[b] * w[b] * v[a];
        let mut i = moved;
        while i > 0 && before(w, v, i, i - 1) {
            swap_components(w, m, v, c, i, i - 1);
            i -= 1;
        }
        while i + 1 < k && before(w, v, i + 1, i) {
            swap_components(w, m, v, c, i, i + 1);
            i += 1;
        }
    }
}

#[inline]
fn swap_components(w: &mut [f32], m: &mut [f32], v: &mut [f32], c: usize, a: usize, b: usize) {
    w.swap(a, b);
    v.swap(a, b);
    for ch in 0..c {
        m.swap(a * c + ch, b * c + ch);
    }
}
