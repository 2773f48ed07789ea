//! The guarded inverse of Ĵ.
use crate::{ConfigError, Field};
use armloop_shared::{Llt, Real, SMatrix, SVector};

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
/// A wide Ĵ (N joints > D task dimensions, a redundant arm), and a square pose Jacobian (whose
/// columns mix metres and radians), is judged by
/// h = √det(G) / ∏_b (tr G_b / n_b)^(n_b / 2), G = ĴĴᵀ, over the task's unit blocks b (all D
/// rows; for a pose the 3 position rows and the 3 orientation rows): the ratio of the
/// geometric to the arithmetic mean of the eigenvalues of the block-normalised G, in [0, 1].
/// It is unchanged when Ĵ is scaled, or when the position rows or the orientation rows are
/// scaled together (metres against radians), and it falls to 0 when any task direction is
/// lost, a row shrinking to zero included (an arm at full stretch). Its solve is the minimum-norm Ĵ⁺ r = Ĵᵀ (ĴĴᵀ + μ² I)⁻¹ r, μ = 0 when regular, with μ
/// scheduled as above (s the RMS row norm), and [`solve_with_null`](Self::solve_with_null)
/// also projects a joint-space vector on the null space of Ĵ with the same factorisation.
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
                field: Field::InverseRatioMin,
                reason: "must be in (0, 1)",
            });
        }
        if !(self.damping.is_finite() && self.damping > T::zero()) {
            return Err(ConfigError {
                field: Field::InverseDamping,
                reason: "must be finite and > 0",
            });
        }
        Ok(())
    }

    /// The singularity ratio of Ĵ: the Hadamard ratio |det Ĵ| / ∏ ‖ĵᵢ‖ over the columns when Ĵ
    /// is square with D ≤ 3, the block-normalised ratio of the type docs when it is wide
    /// (N > D) or a square pose Jacobian.
    pub fn ratio<const N: usize, const D: usize>(j: &SMatrix<T, D, N>) -> T {
        if Self::by_columns::<N, D>() {
            let sq = square(j);
            let (_, det) = eliminate(&sq, &SVector::zeros());
            Self::ratio_of(&sq, det)
        } else {
            let g = j * j.transpose();
            let (_, det) = eliminate(&g, &SVector::zeros());
            let scale = block_scale(&g);
            if scale > T::zero() && det > T::zero() {
                (det / scale).sqrt()
            } else {
                T::zero()
            }
        }
    }

    /// A square Ĵ of one unit (D ≤ 3: positions) is judged by its columns and solved by
    /// elimination; a wide one, or a square pose Jacobian (metres and radians), by the
    /// block-normalised ratio and the Gram solve, which for N = D is Ĵ⁻¹ r.
    #[inline]
    const fn by_columns<const N: usize, const D: usize>() -> bool {
        N == D && D != 6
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

    /// y with Ĵ y ≈ r, and whether the damped inverse was used: Ĵ⁻¹ r for a square Ĵ, the
    /// minimum-norm Ĵ⁺ r = Ĵᵀ (ĴĴᵀ)⁻¹ r for a wide one, damped near a singularity.
    #[inline]
    pub fn solve<const N: usize, const D: usize>(
        &self,
        j: &SMatrix<T, D, N>,
        r: &SVector<T, D>,
    ) -> (SVector<T, N>, bool) {
        let (y, _, damped) = self.solve_inner(j, r, None);
        (y, damped)
    }

    /// As [`solve`](Self::solve), and the projection (I − Ĵ⁺Ĵ) z of z on the null space of Ĵ,
    /// with the same factorisation (zero when Ĵ is square).
    #[inline]
    pub fn solve_with_null<const N: usize, const D: usize>(
        &self,
        j: &SMatrix<T, D, N>,
        r: &SVector<T, D>,
        z: &SVector<T, N>,
    ) -> (SVector<T, N>, SVector<T, N>, bool) {
        self.solve_inner(j, r, Some(z))
    }

    #[inline]
    fn solve_inner<const N: usize, const D: usize>(
        &self,
        j: &SMatrix<T, D, N>,
        r: &SVector<T, D>,
        z: Option<&SVector<T, N>>,
    ) -> (SVector<T, N>, SVector<T, N>, bool) {
        if Self::by_columns::<N, D>() {
            let (y, damped) = self.solve_square(&square(j), &SVector::from_fn(|i, _| r[i]));
            return (y, SVector::zeros(), damped);
        }
        // Wide: G = ĴĴᵀ (D × D). h² = det G / (block scale), compared squared (no sqrt when
        // regular).
        let jt = j.transpose();
        let g = j * jt;
        let diag = block_scale(&g);
        let chol = Llt::new(&g);
        let det = chol.as_ref().map_or(T::zero(), Llt::determinant);
        let r2 = self.ratio_min * self.ratio_min;
        let regular = diag > T::zero() && det >= r2 * diag;
        let factor = if regular {
            chol
        } else {
            let h = if diag > T::zero() && det > T::zero() {
                (det / diag).sqrt()
            } else {
                T::zero()
            };
            let fade = T::one() - (h / self.ratio_min).min(T::one());
            let s2 = j.norm_squared() / T::lit(D as f64);
            let mu2 = self.damping * self.damping * s2 * fade * fade;
            Llt::new(&(g + SMatrix::<T, D, D>::identity() * mu2))
        };
        match factor {
            Some(c) => {
                let y = jt * c.solve(r);
                let null = match z {
                    Some(z) => z - jt * c.solve(&(j * z)),
                    None => SVector::zeros(),
                };
                if y.iter().chain(null.iter()).all(|v| v.is_finite()) {
                    (y, null, !regular)
                } else {
                    (SVector::zeros(), SVector::zeros(), true)
                }
            }
            None => (SVector::zeros(), SVector::zeros(), true),
        }
    }

    /// The square case: exact solve when regular, damped least squares below `ratio_min`.
    #[inline]
    fn solve_square<const N: usize>(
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
        match Llt::new(&a) {
            Some(c) => (jt * c.solve(r), true),
            None => (SVector::zeros(), true),
        }
    }
}

/// ∏ over the task's unit blocks b of (tr G_b / n_b)^n_b: one block of D rows, or for a pose
/// (D = 6) the position rows and the orientation rows. √det G divided by its square root is
/// the wide Hadamard-type ratio, in [0, 1] by the AM–GM inequality on the block-normalised G.
#[inline]
fn block_scale<T: Real, const D: usize>(g: &SMatrix<T, D, D>) -> T {
    let mut scale = T::one();
    let mut block = |from: usize, to: usize| {
        let mut tr = T::zero();
        for i in from..to {
            tr += g[(i, i)];
        }
        let mean = tr / T::lit((to - from) as f64);
        for _ in from..to {
            scale *= mean;
        }
    };
    if D == 6 {
        block(0, 3);
        block(3, 6);
    } else {
        block(0, D);
    }
    scale
}

/// The square matrix of a D × N matrix with D = N (a copy; the compiler removes it).
#[inline]
fn square<T: Real, const N: usize, const D: usize>(j: &SMatrix<T, D, N>) -> SMatrix<T, N, N> {
    SMatrix::from_fn(|r, c| j[(r, c)])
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
