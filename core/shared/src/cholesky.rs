//! The Cholesky solve of a small symmetric positive-definite system, A x = b, on the lower
//! triangle only and in place on the stack: A = L Lᵀ column by column (Cholesky–Crout),
//! then the two triangular solves.
//!
//! nalgebra's `Cholesky` does the same work through a general column-oriented kernel that
//! copies the matrix and the right-hand side; on the plant's forward dynamics (7×7, nine
//! solves per 1 ms tick) this one takes about half its time. It reads only the lower triangle,
//! which is all the composite-rigid-body algorithm needs to fill.
use crate::Real;
use nalgebra::{SMatrix, SVector};

/// x with A x = b, from the lower triangle of A; `None` when A is not positive definite
/// (a pivot ≤ 0 or not finite).
#[inline]
pub fn cholesky_solve<T: Real, const N: usize>(
    a: &SMatrix<T, N, N>,
    b: &SVector<T, N>,
) -> Option<SVector<T, N>> {
    let mut l = *a;
    for j in 0..N {
        let mut d = l[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d.is_finite() && d > T::zero()) {
            return None;
        }
        let djj = d.sqrt();
        l[(j, j)] = djj;
        let inv = T::one() / djj;
        for i in j + 1..N {
            let mut s = l[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s * inv;
        }
    }
    // L y = b, then Lᵀ x = y.
    let mut x = *b;
    for i in 0..N {
        let mut s = x[i];
        for k in 0..i {
            s -= l[(i, k)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    for i in (0..N).rev() {
        let mut s = x[i];
        for k in i + 1..N {
            s -= l[(k, i)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    Some(x)
}
