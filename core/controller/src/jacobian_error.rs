//! What the controller believes the Jacobian is.
use crate::{ConfigError, Field};
use armloop_shared::{ArmTerms, Jacobian, JointVector, Kinematics, Real, TaskVector};

/// The controller's estimate Ĵ, given the terms of its dynamics model.
///
/// `K` is a kinematics model only: a Jacobian estimate needs no masses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JacobianModel<T: Real, K> {
    /// Ĵ = J of the dynamics model (the `exact` oracle when that model is the plant's).
    Exact,
    /// The paper's error model: Ĵ = (1 − k) J with 0 ≤ k < 1.
    Scalar {
        /// The relative error k.
        k: T,
    },
    /// Ĵ from another kinematics model: other link lengths, a joint offset, a tool that the
    /// controller does not know about.
    Parametric(K),
}

impl<T: Real, K> JacobianModel<T, K> {
    /// k must be in [0, 1).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let JacobianModel::Scalar { k } = self {
            if !(*k >= T::zero() && *k < T::one()) {
                return Err(ConfigError {
                    field: Field::JacobianK,
                    reason: "must be in [0, 1)",
                });
            }
        }
        Ok(())
    }

    /// (Ĵ, Ĵ̇ q̇) at (q, q̇), given the dynamics model's terms there.
    #[inline]
    pub fn estimate<const N: usize, const D: usize>(
        &self,
        terms: &ArmTerms<T, N, D>,
        q: &JointVector<T, N>,
        qd: &JointVector<T, N>,
    ) -> (Jacobian<T, D, N>, TaskVector<T, D>)
    where
        K: Kinematics<T, N, D>,
    {
        match self {
            JacobianModel::Exact => (terms.jacobian, terms.jdot_qdot),
            JacobianModel::Scalar { k } => {
                let s = T::one() - *k;
                (terms.jacobian * s, terms.jdot_qdot * s)
            }
            JacobianModel::Parametric(model) => {
                let k = model.kinematics(q, qd);
                (k.jacobian, k.jdot_qdot)
            }
        }
    }
}
