//! Task-space computed torque: the `naive` baseline and the `exact` oracle.
use crate::{ControlLaw, GuardedInverse, LawInput};
use armloop_shared::{Real, SVector};

/// τ = M Ĵ⁻¹ (Ẍd + Kv ė + Kp e − Ĵ̇ q̇) + h.
///
/// With an approximate Ĵ this is the `naive` law the paper argues against: nothing corrects the
/// Jacobian error. With the plant's own J it is the `exact` oracle, which makes the error obey
/// ë + Kv ė + Kp e = 0 (up to the sample-and-hold of the command).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ComputedTorque;

impl<T: Real, const N: usize> ControlLaw<T, N> for ComputedTorque {
    #[inline]
    fn acceleration(
        &self,
        input: &LawInput<'_, T, N>,
        inverse: &GuardedInverse<T>,
    ) -> (SVector<T, N>, bool) {
        let r = input.gains.command(input.meas, input.reference) - input.jdot_qdot_hat;
        inverse.solve(input.j_hat, &r)
    }
}
