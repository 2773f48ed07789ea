//! Task-space computed torque: the `naive` baseline and the `exact` oracle.
use crate::{ControlLaw, GuardedInverse, LawInput};
use armloop_shared::{JointVector, Real};

/// τ = M [Ĵ⁺ (Ẍd + Kv ė + Kp e − Ĵ̇ q̇) + (I − Ĵ⁺Ĵ) z] + h, z the posture acceleration.
///
/// With an approximate Ĵ this is the `naive` law the paper argues against: nothing corrects the
/// Jacobian error. With the plant's own J it is the `exact` oracle, which makes the error obey
/// ë + Kv ė + Kp e = 0 (up to the sample-and-hold of the command).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ComputedTorque;

impl<T: Real, const N: usize, const D: usize> ControlLaw<T, N, D> for ComputedTorque {
    #[inline]
    fn acceleration(
        &self,
        input: &LawInput<'_, T, N, D>,
        inverse: &GuardedInverse<T>,
    ) -> (JointVector<T, N>, bool) {
        let r = input.gains.command(input.meas, input.reference) - input.jdot_qdot_hat;
        let (y, null, singular) = inverse.solve_with_null(input.j_hat, &r, &input.posture);
        (y + null, singular)
    }
}
