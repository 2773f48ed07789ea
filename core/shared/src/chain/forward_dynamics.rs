//! Forward dynamics for the plant: q̈ = M⁻¹ (τ − h) by a Cholesky solve
//! ([`cholesky_solve`](crate::cholesky_solve)) of M from CRBA, with h from RNEA. For the arms armloop targets (N ≤ 8) this costs about as much as ABA and reuses
//! the two algorithms that the controller already needs; M is never inverted.
use super::Chain;
use crate::{Llt, Real, StateDynamics};
use nalgebra::SVector;

impl<T: Real, const N: usize> Chain<T, N> {
    /// M's factor and h at (q, q̇), on one set of placements.
    pub fn state_dynamics_on(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> Option<StateDynamics<T, N>> {
        let local = self.local_placements(q);
        let m = self.crba_on(&local);
        let bias = self.rnea_on(&local, qd, &SVector::zeros(), true).tau;
        Some(StateDynamics {
            factor: Llt::new(&m)?,
            bias,
        })
    }

    /// q̈ with M q̈ + h = τ; `None` when M is not positive definite (a non-finite state).
    pub fn forward_dynamics_chol(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        tau: &SVector<T, N>,
    ) -> Option<SVector<T, N>> {
        self.state_dynamics_on(q, qd).map(|s| s.acceleration(tau))
    }
}
