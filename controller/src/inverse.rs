//! The guarded inverse of Ĵ.
use crate::ConfigError;
use armloop_shared::{Real, SMatrix, SVector};

/// Solves Ĵ y = r, switching to a damped least-squares inverse near a singularity.
///
/// Away from a singularity (|det Ĵ| ≥ `det_min`) it is the exact solve. Below, it is
/// y = Ĵᵀ (Ĵ Ĵᵀ + μ² I)⁻¹ r with μ² = `damping`² (1 − |det Ĵ| / `det_min`)² (Nakamura and
/// Hanafusa's schedule), so the damping grows from zero at the switch (no jump in the command) to `damping`² at det Ĵ = 0, where the
/// result stays finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardedInverse<T: Real> {
    /// |det Ĵ| below which the damped inverse is used, in the Jacobian's units (m² for a planar
    /// arm).
    pub det_min: T,
    /// The damping μ at det Ĵ = 0, in the Jacobian's units (m).
    pub damping: T,
}

impl<T: Real> Default for GuardedInverse<T> {
    /// `det_min` = 0.25 m², `damping` = 0.5 m: for the paper's arm (det J = 5 sin q2 m²) the
    /// damped inverse takes over within about 3° of q2 = 0 or π.
    fn default() -> Self {
        Self {
            det_min: T::lit(0.25),
            damping: T::lit(0.5),
        }
    }
}

impl<T: Real> GuardedInverse<T> {
    /// Both values must be finite and positive.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.det_min.is_finite() && self.det_min > T::zero()) {
            return Err(ConfigError {
                field: "det_min",
                reason: "must be finite and > 0",
            });
        }
        if !(self.damping.is_finite() && self.damping > T::zero()) {
            return Err(ConfigError {
                field: "damping",
                reason: "must be finite and > 0",
            });
        }
        Ok(())
    }

    /// y with Ĵ y ≈ r, and whether the damped inverse was used.
    #[inline]
    pub fn solve<const N: usize>(
        &self,
        j: &SMatrix<T, N, N>,
        r: &SVector<T, N>,
    ) -> (SVector<T, N>, bool) {
        let (y, det) = eliminate(j, r);
        let det = det.abs();
        if det >= self.det_min && y.iter().all(|v| v.is_finite()) {
            return (y, false);
        }
        let ratio = (det / self.det_min).min(T::one());
        let mu2 = self.damping * self.damping * (T::one() - ratio) * (T::one() - ratio);
        let jt = j.transpose();
        let a = j * jt + SMatrix::<T, N, N>::identity() * mu2;
        match a.cholesky() {
            Some(c) => (jt * c.solve(r), true),
            None => (SVector::zeros(), true),
        }
    }
}

/// Gaussian elimination with partial pivoting: (y with J y = r, det J), for any fixed N.
///
/// nalgebra's LU and `determinant` need `DimMin` bounds that a generic `const N` cannot state
/// cleanly, so this small loop stands in. When J is exactly singular the returned det is 0 and
/// y is not used.
#[inline]
fn eliminate<T: Real, const N: usize>(
    j: &SMatrix<T, N, N>,
    r: &SVector<T, N>,
) -> (SVector<T, N>, T) {
    if N == 2 {
        // Cramer's rule: the common planar case, branch-free.
        let (a, b, c, d) = (j[(0, 0)], j[(0, 1)], j[(1, 0)], j[(1, 1)]);
        let det = a * d - b * c;
        let mut y = SVector::zeros();
        if det != T::zero() {
            y[0] = (d * r[0] - b * r[1]) / det;
            y[1] = (a * r[1] - c * r[0]) / det;
        }
        return (y, det);
    }
    let mut a = *j;
    let mut b = *r;
    let mut det = T::one();
    for col in 0..N {
        let mut pivot = col;
        for row in col + 1..N {
            if a[(row, col)].abs() > a[(pivot, col)].abs() {
                pivot = row;
            }
        }
        if a[(pivot, col)] == T::zero() {
            return (SVector::zeros(), T::zero());
        }
        if pivot != col {
            a.swap_rows(pivot, col);
            b.swap_rows(pivot, col);
            det = -det;
        }
        let p = a[(col, col)];
        det *= p;
        for row in col + 1..N {
            let f = a[(row, col)] / p;
            for c in col..N {
                let v = a[(col, c)];
                a[(row, c)] -= f * v;
            }
            let v = b[col];
            b[row] -= f * v;
        }
    }
    for col in (0..N).rev() {
        let mut acc = b[col];
        for c in col + 1..N {
            acc -= a[(col, c)] * b[c];
        }
        b[col] = acc / a[(col, col)];
    }
    (b, det)
}
