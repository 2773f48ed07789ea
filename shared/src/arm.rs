use crate::Real;
use nalgebra::{SMatrix, SVector};

/// Everything a task-space law needs from the model at one state, evaluated together so that a
/// model can share its trigonometry between the terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmTerms<T: Real, const N: usize, const D: usize> {
    /// End-effector position X(q), m.
    pub x: SVector<T, D>,
    /// Jacobian J(q) = ∂X/∂q, m/rad.
    pub jacobian: SMatrix<T, D, N>,
    /// J̇(q, q̇) q̇, the task acceleration at q̈ = 0, m/s².
    pub jdot_qdot: SVector<T, D>,
    /// Mass matrix M(q), kg·m².
    pub mass: SMatrix<T, N, N>,
    /// Bias h(q, q̇) = V(q, q̇) + G(q) + F(q̇), N·m.
    pub bias: SVector<T, N>,
    /// Gravity torque G(q), N·m.
    pub gravity: SVector<T, N>,
}

/// A serial arm with `N` joints and a task space of `D` dimensions, with dynamics
/// M(q) q̈ + V(q, q̇) + G(q) + F(q̇) = τ.
pub trait SerialArm<T: Real, const N: usize, const D: usize> {
    /// Forward kinematics X(q), m.
    fn forward_kinematics(&self, q: &SVector<T, N>) -> SVector<T, D>;
    /// Jacobian J(q) = ∂X/∂q.
    fn jacobian(&self, q: &SVector<T, N>) -> SMatrix<T, D, N>;
    /// J̇(q, q̇) q̇.
    fn jacobian_dot_qdot(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, D>;
    /// Mass matrix M(q), symmetric positive definite.
    fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N>;
    /// Gravity torque G(q).
    fn gravity(&self, q: &SVector<T, N>) -> SVector<T, N>;
    /// Bias h(q, q̇) = V + G + F.
    fn bias(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N>;
    /// Potential energy, J, with `gravity` = ∂/∂q of it.
    fn potential_energy(&self, q: &SVector<T, N>) -> T;
    /// Signed distance of a task-space point from the edge of the reachable workspace, m:
    /// positive inside, negative outside.
    fn workspace_clearance(&self, x: &SVector<T, D>) -> T;

    /// J(q) and J̇(q, q̇) q̇ together. Models override this to share their trigonometry.
    fn kinematics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> (SMatrix<T, D, N>, SVector<T, D>) {
        (self.jacobian(q), self.jacobian_dot_qdot(q, qd))
    }

    /// All terms at once. Models override this to share work between the terms.
    fn terms(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> ArmTerms<T, N, D> {
        ArmTerms {
            x: self.forward_kinematics(q),
            jacobian: self.jacobian(q),
            jdot_qdot: self.jacobian_dot_qdot(q, qd),
            mass: self.mass_matrix(q),
            bias: self.bias(q, qd),
            gravity: self.gravity(q),
        }
    }

    /// Kinetic plus potential energy, J.
    fn energy(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> T {
        let m = self.mass_matrix(q);
        (qd.transpose() * m * qd)[(0, 0)] * T::lit(0.5) + self.potential_energy(q)
    }

    /// Forward dynamics: q̈ from M q̈ = τ − h by a Cholesky solve (M is never inverted).
    /// `None` when M is not positive definite at this state (a non-finite state, say).
    fn forward_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        tau: &SVector<T, N>,
    ) -> Option<SVector<T, N>> {
        let m = self.mass_matrix(q);
        let rhs = tau - self.bias(q, qd);
        m.cholesky().map(|c| c.solve(&rhs))
    }
}
