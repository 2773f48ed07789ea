//! The guarded inverse of Ĵ.
use crate::ConfigError;
use armloop_shared::{Real, SMatrix, SVector};

/// Solves Ĵ y = r, switching to a damped least-squares inverse near a singularity.
///
/// Nearness to a singularity is measured by the Hadamard ratio
/// h = |det Ĵ| / ∏ᵢ ‖ĵᵢ‖ ∈ [0, 1] (ĵᵢ the columns): dimensionless and unchanged when Ĵ is
/// scaled, so the paper's Ĵ = (1 − k) J is judged by its shape, not by k. For the planar 2-link
/// arm h = l1 |sin q2| / |X|. Away from a singularity (h ≥ `ratio_min`) the solve is exact.
/// Below, y = Ĵᵀ (Ĵ Ĵᵀ + μ² I)⁻¹ r with μ = `damping` · s · (1 − h / `ratio_min`), s the RMS
/// column norm of Ĵ (Nakamura and Hanafusa's schedule, made scale-free): the damping grows
/// from zero at the switch (no jump in the command) to `damping` · s at h = 0, where the result
/// stays finite.
///
/// ```
/// use armloop_controller::GuardedInverse;
/// use armloop_shared::{SMatrix, SVector};
/// let inv = GuardedInverse::<f64>::default();
/// let singular = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 4.0);
/// let (y, damped) = inv.solve(&singular, &SVector::<f64, 2>::new(1.0, 0.0));
/// assert!(damped && y.iter().all(|v| v.is_finite()));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardedInverse<T: Real> {
    /// Hadamard ratio below which the damped inverse is used, in (0, 1).
    pub ratio_min: T,
    /// The damping at h = 0, relative to the RMS column norm of Ĵ.
    pub damping: T,
}

impl<T: Real> Default for GuardedInverse<T> {
    /// `ratio_min` = 0.05, `damping` = 0.1: for the paper's arm at |X| = 5 m the damped inverse
    /// takes over within about 14° of q2 = 0 or π.
    fn default() -> Self {
        Self {
            ratio_min: T::lit(0.05),
            damping: T::lit(0.1),
        }
    }
}

impl<T: Real> GuardedInverse<T> {
    /// `ratio_min` must be in (0, 1), `damping` finite and > 0.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.ratio_min > T::zero() && self.ratio_min < T::one()) {
            return Err(ConfigError {
                field: "ratio_min",
                reason: "must be in (0, 1)",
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

    /// The Hadamard ratio h = |det J| / ∏ ‖jᵢ‖ (0 for a zero column).
    pub fn ratio<const N: usize>(j: &SMatrix<T, N, N>) -> T {
        let (_, det) = eliminate(j, &SVector::zeros());
        Self::ratio_of(j, det)
    }

    #[inline]
    fn ratio_of<const N: usize>(j: &SMatrix<T, N, N>, det: T) -> T {
        let mut prod = T::one();
        for c in j.column_iter() {
            prod *= c.norm();
        }
        if prod > T::zero() {
            (det / prod).abs()
        } else {
            T::zero()
        }
    }

    /// y with Ĵ y ≈ r, and whether the damped inverse was used.
    #[inline]
    pub fn solve<const N: usize>(
        &self,
        j: &SMatrix<T, N, N>,
        r: &SVector<T, N>,
    ) -> (SVector<T, N>, bool) {
        let (y, det) = eliminate(j, r);
        // h ≥ ratio_min, compared squared so that the common, regular case takes no sqrt.
        let mut cols2 = T::one();
        for c in j.column_iter() {
            cols2 *= c.norm_squared();
        }
        let regular = cols2 > T::zero() && det * det >= self.ratio_min * self.ratio_min * cols2;
        if regular && y.iter().all(|v| v.is_finite()) {
            return (y, false);
        }
        let h = Self::ratio_of(j, det);
        let fade = T::one() - (h / self.ratio_min).min(T::one());
        let s2 = j.norm_squared() / T::lit(N as f64);
        let mu2 = self.damping * self.damping * s2 * fade * fade;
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
