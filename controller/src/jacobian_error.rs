//! What the controller believes the Jacobian is.
use crate::ConfigError;
use armloop_shared::{ArmTerms, Real, SMatrix, SVector, SerialArm};

/// The controller's estimate Ĵ, given the terms of its dynamics model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JacobianModel<T: Real, A> {
    /// Ĵ = J of the dynamics model (the `exact` oracle when that model is the plant's).
    Exact,
    /// The paper's error model: Ĵ = (1 − k) J with 0 ≤ k < 1.
    Scalar {
        /// The relative error k.
        k: T,
    },
    /// Ĵ from another arm model: other link lengths than the plant's (a tool, say).
    Parametric(A),
}

impl<T: Real, A> JacobianModel<T, A> {
    /// k must be in [0, 1).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let JacobianModel::Scalar { k } = self {
            if !(*k >= T::zero() && *k < T::one()) {
                return Err(ConfigError {
                    field: "k",
                    reason: "must be in [0, 1)",
                });
            }
        }
        Ok(())
    }

    /// (Ĵ, Ĵ̇ q̇) at (q, q̇), given the dynamics model's terms there.
    #[inline]
    pub fn estimate<const N: usize>(
        &self,
        terms: &ArmTerms<T, N, N>,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> (SMatrix<T, N, N>, SVector<T, N>)
    where
        A: SerialArm<T, N, N>,
    {
        match self {
            JacobianModel::Exact => (terms.jacobian, terms.jdot_qdot),
            JacobianModel::Scalar { k } => {
                let s = T::one() - *k;
                (terms.jacobian * s, terms.jdot_qdot * s)
            }
            JacobianModel::Parametric(model) => model.kinematics(q, qd),
        }
    }
}
