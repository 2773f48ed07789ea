//! The configuration-chosen set of laws: one [`Law`] over every [`ControlLaw`].
use crate::{ComputedTorque, ControlLaw, GuardedInverse, LawInput, PaperLaw};
use armloop_shared::{JointVector, Real};

/// The laws a scenario can choose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law<T: Real> {
    /// The paper's eq. 19 with relaxation λ.
    Paper(PaperLaw<T>),
    /// Task-space computed torque with Ĵ: `naive` with an approximate Ĵ, `exact` with the true J.
    ComputedTorque(ComputedTorque),
}

impl<T: Real, const N: usize, const D: usize> ControlLaw<T, N, D> for Law<T> {
    #[inline]
    fn acceleration(
        &self,
        input: &LawInput<'_, T, N, D>,
        inverse: &GuardedInverse<T>,
    ) -> (JointVector<T, N>, bool) {
        match self {
            Law::Paper(l) => l.acceleration(input, inverse),
            Law::ComputedTorque(l) => l.acceleration(input, inverse),
        }
    }
}
