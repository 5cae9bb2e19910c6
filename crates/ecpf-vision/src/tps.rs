//! Regularised thin-plate splines in the plane (Bookstein 1989; the regularised form of
//! Belongie, Malik & Puzicha 2002 §4.2 used by Mori & Malik 2006 to transfer joints from an
//! exemplar to a frame through shape-context correspondences).
//!
//! The map is `f(p) = a₀ + A p + Σᵢ wᵢ U(‖p − cᵢ‖)` with `U(r) = r² log r²`, fitted to
//! control points `cᵢ → dᵢ` by solving
//!
//! ```text
//! [ K + λ α² I   P ] [ w ]   [ d ]
//! [ Pᵀ           0 ] [ a ] = [ 0 ]
//! ```
//!
//! where `α` is the mean distance between control points, so the regulariser `λ` is scale
//! invariant. `λ = 0` interpolates; large `λ` tends to the least-squares affine map. Affine maps
//! are reproduced exactly for any `λ`.

use ecpf_core::{Pt2, Real};
use nalgebra::DMatrix;

use crate::error::{Result, VisionError};
use crate::simd::avx2_dispatch;

/// A fitted thin-plate spline.
#[derive(Debug, Clone, PartialEq)]
pub struct ThinPlateSpline {
    controls: Vec<Pt2>,
    /// Non-affine weights, one 2-vector per control point.
    weights: Vec<[Real; 2]>,
    /// Affine part: `[a0, ax, ay]` for x and for y.
    affine: [[Real; 3]; 2],
}

avx2_dispatch! {
    /// Solves `a x = b` in place by LU with partial pivoting, exactly as nalgebra's
    /// `a.lu().solve(&b)` does it (the same pivots, the same operations in the same order, so
    /// the same bits), for a column-major `dim × dim` matrix `a` and column-major right-hand
    /// sides `b` (`b.len()` a multiple of `dim`). `a` ends up holding the factors and `b` the
    /// solution; `pivots` is a buffer. False where the system is singular (a zero pivot), as
    /// nalgebra's `None`. Written out because nalgebra's strided column updates stay scalar: this
    /// one's run over contiguous columns, with AVX2 where the CPU has it.
    fn lu_solve_in_place(
        a: &mut [Real],
        dim: usize,
        b: &mut [Real],
        pivots: &mut Vec<(usize, usize)>,
    ) -> bool = lu_solve_kernel;
}

/// `y += (−s) x`, computed as nalgebra's `axpy(−s, x, 1)` computes it: `(−s)·xᵢ + yᵢ`.
#[inline(always)]
fn axpy_neg(y: &mut [Real], s: Real, x: &[Real]) {
    let a = -s;
    for (y, &x) in y.iter_mut().zip(x) {
        *y += a * x; // (−s)·xᵢ + yᵢ: addition commutes, so the same bits
    }
}

#[inline(always)]
fn lu_solve_kernel(
    a: &mut [Real],
    dim: usize,
    b: &mut [Real],
    pivots: &mut Vec<(usize, usize)>,
) -> bool {
    if dim == 0 || a.len() != dim * dim || !b.len().is_multiple_of(dim) {
        return false;
    }
    pivots.clear();
    // Factorisation: nalgebra's `LU::new` (`gauss_step`, `gauss_step_swap`).
    for i in 0..dim {
        let column = &a[i * dim..(i + 1) * dim];
        let mut piv = i;
        let mut largest = column[i].abs();
        for (r, v) in column.iter().enumerate().skip(i + 1) {
            if v.abs() > largest {
                largest = v.abs();
                piv = r;
            }
        }
        let diag = column[piv];
        if diag == 0.0 {
            continue;
        }
        if piv != i {
            pivots.push((i, piv));
            for c in 0..dim {
                a.swap(c * dim + i, c * dim + piv);
            }
        }
        let inv_diag = 1.0 / diag;
        for v in &mut a[i * dim + i + 1..(i + 1) * dim] {
            *v *= inv_diag;
        }
        let (left, right) = a.split_at_mut((i + 1) * dim);
        let coeffs = &left[i * dim + i + 1..];
        for column in right.chunks_exact_mut(dim) {
            let p = column[i];
            axpy_neg(&mut column[i + 1..], p, coeffs);
        }
    }
    // Solution: nalgebra's `LU::solve_mut` (rows permuted, then the unit lower and the upper
    // triangular solves, one right-hand side at a time).
    for rhs in b.chunks_exact_mut(dim) {
        for &(i, piv) in pivots.iter() {
            rhs.swap(i, piv);
        }
        for i in 0..dim - 1 {
            let coeff = rhs[i];
            axpy_neg(&mut rhs[i + 1..], coeff, &a[i * dim + i + 1..(i + 1) * dim]);
        }
    }
    for rhs in b.chunks_exact_mut(dim) {
        for i in (0..dim).rev() {
            let diag = a[i * dim + i];
            if diag == 0.0 {
                return false;
            }
            let coeff = rhs[i] / diag;
            rhs[i] = coeff;
            axpy_neg(&mut rhs[..i], coeff, &a[i * dim..i * dim + i]);
        }
    }
    true
}

#[inline]
fn kernel(r2: Real) -> Real {
    if r2 <= 1e-300 { 0.0 } else { r2 * r2.ln() }
}

impl ThinPlateSpline {
    /// Fits the spline mapping `source[i]` to `target[i]` with regulariser `lambda ≥ 0`.
    ///
    /// Needs at least three control points not all on a line (otherwise the affine part is
    /// undetermined) and finite coordinates.
    pub fn fit(source: &[Pt2], target: &[Pt2], lambda: Real) -> Result<Self> {
        if source.len() != target.len() {
            return Err(VisionError::DimensionMismatch {
                what: "thin-plate spline targets",
                expected: format!("{} points (one per source point)", source.len()),
                got: format!("{} points", target.len()),
            });
        }
        if source.len() < 3 {
            return Err(VisionError::InvalidParameter {
                name: "control points",
                value: source.len().to_string(),
                expected: "at least 3 points not on one line",
            });
        }
        if !(lambda.is_finite() && lambda >= 0.0) {
            return Err(VisionError::InvalidParameter {
                name: "lambda",
                value: lambda.to_string(),
                expected: "a finite regulariser >= 0",
            });
        }
        for (i, p) in source.iter().chain(target).enumerate() {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(VisionError::NonFinite {
                    what: "thin-plate spline control points",
                    index: i,
                });
            }
        }
        let n = source.len();
        let mut mean_dist = 0.0;
        let mut pairs = 0usize;
        for i in 0..n {
            for j in (i + 1)..n {
                mean_dist += (source[i] - source[j]).norm();
                pairs += 1;
            }
        }
        mean_dist /= pairs.max(1) as Real;
        let reg = lambda * mean_dist * mean_dist;
        let mut l = DMatrix::<Real>::zeros(n + 3, n + 3);
        for i in 0..n {
            l[(i, i)] = reg;
            // U(‖cᵢ − cⱼ‖) is symmetric to the bit (the squared norm is), so each pair's
            // kernel is computed once.
            for j in (i + 1)..n {
                let v = kernel((source[i] - source[j]).norm_squared());
                l[(i, j)] = v;
                l[(j, i)] = v;
            }
            let row = [1.0, source[i].x, source[i].y];
            for (k, &v) in row.iter().enumerate() {
                l[(i, n + k)] = v;
                l[(n + k, i)] = v;
            }
        }
        let mut solution = DMatrix::<Real>::zeros(n + 3, 2);
        for (i, t) in target.iter().enumerate() {
            solution[(i, 0)] = t.x;
            solution[(i, 1)] = t.y;
        }
        let solved = lu_solve_in_place(
            l.as_mut_slice(),
            n + 3,
            solution.as_mut_slice(),
            &mut Vec::new(),
        );
        if !solved {
            return Err(VisionError::InvalidParameter {
                name: "control points",
                value: format!("{n} points"),
                expected: "points not all on one line (the system is singular)",
            });
        }
        if solution.iter().any(|v| !v.is_finite()) {
            return Err(VisionError::InvalidParameter {
                name: "control points",
                value: format!("{n} points"),
                expected: "a well-conditioned configuration",
            });
        }
        let weights = (0..n)
            .map(|i| [solution[(i, 0)], solution[(i, 1)]])
            .collect();
        let affine = [
            [solution[(n, 0)], solution[(n + 1, 0)], solution[(n + 2, 0)]],
            [solution[(n, 1)], solution[(n + 1, 1)], solution[(n + 2, 1)]],
        ];
        Ok(Self {
            controls: source.to_vec(),
            weights,
            affine,
        })
    }

    /// Maps a point.
    pub fn apply(&self, p: &Pt2) -> Pt2 {
        let [ax, ay] = self.affine;
        let mut x = ax[0] + ax[1] * p.x + ax[2] * p.y;
        let mut y = ay[0] + ay[1] * p.x + ay[2] * p.y;
        for (c, w) in self.controls.iter().zip(&self.weights) {
            let u = kernel((p - c).norm_squared());
            x += w[0] * u;
            y += w[1] * u;
        }
        Pt2::new(x, y)
    }

    /// The scale of the affine part, `sqrt |det A|`: how much the map magnifies on average.
    pub fn affine_scale(&self) -> Real {
        let [ax, ay] = self.affine;
        (ax[1] * ay[2] - ax[2] * ay[1]).abs().sqrt()
    }

    /// Bending energy `trace(Wᵀ K W)`, a measure of how far from affine the map is (in the
    /// squared units of the targets).
    pub fn bending_energy(&self) -> Real {
        let n = self.controls.len();
        let mut e = 0.0;
        for i in 0..n {
            for j in 0..n {
                let k = kernel((self.controls[i] - self.controls[j]).norm_squared());
                e += k
                    * (self.weights[i][0] * self.weights[j][0]
                        + self.weights[i][1] * self.weights[j][1]);
            }
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The written-out LU gives nalgebra's solution to the bit, or fails where it does, on
    /// thin-plate systems, random matrices, matrices that need every row swapped and singular
    /// ones.
    #[test]
    fn the_written_out_lu_is_nalgebras_to_the_bit() {
        let mut state = 3u64;
        let mut uniform = || {
            state = ecpf_core::rng::splitmix64(state);
            (state >> 11) as Real / (1u64 << 53) as Real - 0.5
        };
        let mut cases: Vec<DMatrix<Real>> = Vec::new();
        for dim in [1usize, 2, 3, 7, 16, 53, 103] {
            cases.push(DMatrix::from_fn(dim, dim, |_, _| uniform()));
            // Small diagonal: every step pivots.
            cases.push(DMatrix::from_fn(dim, dim, |i, j| {
                if i == j {
                    1e-9
                } else {
                    1.0 + (i * 7 + j * 3) as Real % 5.0
                }
            }));
        }
        // Thin-plate systems of points in a frame.
        for n in [3usize, 20, 100] {
            let points: Vec<Pt2> = (0..n)
                .map(|_| Pt2::new(300.0 * uniform(), 400.0 * uniform()))
                .collect();
            let mut l = DMatrix::<Real>::zeros(n + 3, n + 3);
            for i in 0..n {
                for j in 0..n {
                    l[(i, j)] = if i == j {
                        25.0
                    } else {
                        kernel((points[i] - points[j]).norm_squared())
                    };
                }
                for (k, v) in [1.0, points[i].x, points[i].y].into_iter().enumerate() {
                    l[(i, n + k)] = v;
                    l[(n + k, i)] = v;
                }
            }
            cases.push(l);
        }
        // Singular: a zero column, and two equal rows.
        let mut zero_column = DMatrix::from_fn(5, 5, |_, _| uniform());
        zero_column.column_mut(2).fill(0.0);
        cases.push(zero_column);
        let mut equal_rows = DMatrix::from_fn(6, 6, |_, _| uniform());
        let row = equal_rows.row(1).clone_owned();
        equal_rows.set_row(4, &row);
        cases.push(equal_rows);
        let mut pivots = Vec::new();
        for m in cases {
            let dim = m.nrows();
            let rhs = DMatrix::from_fn(dim, 2, |_, _| uniform());
            let expected = m.clone().lu().solve(&rhs);
            let (mut a, mut b) = (m.clone(), rhs.clone());
            let solved = lu_solve_in_place(a.as_mut_slice(), dim, b.as_mut_slice(), &mut pivots);
            match expected {
                Some(x) => {
                    assert!(solved, "dim {dim}");
                    let bits =
                        |m: &DMatrix<Real>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&b), bits(&x), "dim {dim}");
                }
                None => assert!(!solved, "dim {dim}"),
            }
        }
    }
}
