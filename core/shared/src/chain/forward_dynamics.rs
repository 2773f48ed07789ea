//! Forward dynamics for the plant: q̈ = M⁻¹ (τ − h) by a Cholesky solve
//! ([`cholesky_solve`](crate::cholesky_solve)) of M from CRBA, with h from RNEA. For the arms armloop targets (N ≤ 8) this costs about as much as ABA and reuses
//! the two algorithms that the controller already needs; M is never inverted.
use super::Chain;
use crate::Real;
use nalgebra::SVector;

impl<T: Real, const N: usize> Chain<T, N> {
    /// q̈ with M q̈ + h = τ; `None` when M is not positive definite (a non-finite state).
    pub fn forward_dynamics_chol(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        tau: &SVector<T, N>,
    ) -> Option<SVector<T, N>> {
        let local = self.local_placements(q);
        let m = self.crba_on(&local);
        let h = self.rnea_on(&local, qd, &SVector::zeros(), true).tau;
        crate::cholesky_solve(&m, &(tau - h))
    }
}
