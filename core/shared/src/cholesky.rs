//! The Cholesky factor of a small symmetric positive-definite matrix, A = L Lᵀ, on the lower
//! triangle only and in place on the stack (column by column, Cholesky–Crout), and its solves.
//!
//! nalgebra's `Cholesky` does the same work through a general column-oriented kernel that
//! copies the matrix and each right-hand side; on the plant's forward dynamics (7×7, eight
//! solves per 1 ms tick) this one takes about half its time. It reads only the lower triangle,
//! which is all that CRBA's M and the controller's Gram matrix ĴĴᵀ need to fill.
use crate::Real;
use nalgebra::{SMatrix, SVector};

/// L with A = L Lᵀ (the strict upper triangle of `l` is whatever A had there, and unread).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Llt<T: Real, const N: usize> {
    l: SMatrix<T, N, N>,
}

impl<T: Real, const N: usize> Llt<T, N> {
    /// The factor of A, from its lower triangle; `None` when A is not positive definite (a
    /// pivot ≤ 0 or not finite).
    #[inline]
    pub fn new(a: &SMatrix<T, N, N>) -> Option<Self> {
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
        Some(Self { l })
    }

    /// det A = ∏ Lᵢᵢ².
    #[inline]
    pub fn determinant(&self) -> T {
        let mut d = T::one();
        for i in 0..N {
            d *= self.l[(i, i)] * self.l[(i, i)];
        }
        d
    }

    /// x with A x = b: L y = b, then Lᵀ x = y.
    #[inline]
    pub fn solve(&self, b: &SVector<T, N>) -> SVector<T, N> {
        let l = &self.l;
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
        x
    }
}

/// x with A x = b, from the lower triangle of A; `None` when A is not positive definite.
#[inline]
pub fn cholesky_solve<T: Real, const N: usize>(
    a: &SMatrix<T, N, N>,
    b: &SVector<T, N>,
) -> Option<SVector<T, N>> {
    Llt::new(a).map(|c| c.solve(b))
}
