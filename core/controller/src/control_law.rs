//! The trait every control law implements, and what a law sees at one step.
use crate::{Gains, GuardedInverse, Reference};
use armloop_shared::{Jacobian, JointVector, Measurement, Real, TaskVector};

/// What a law sees at one step.
#[derive(Clone, Copy, Debug)]
pub struct LawInput<'a, T: Real, const N: usize, const D: usize> {
    /// The measurement of this sample.
    pub meas: &'a Measurement<T, N, D>,
    /// The reference at this sample's time.
    pub reference: &'a Reference<T, D>,
    /// The task-space gains.
    pub gains: &'a Gains<T, D>,
    /// The controller's Jacobian estimate Ĵ(q).
    pub j_hat: &'a Jacobian<T, D, N>,
    /// The controller's estimate of J̇ q̇.
    pub jdot_qdot_hat: &'a TaskVector<T, D>,
    /// The null-space posture acceleration z = Kp₀ (q₀ − q) − Kv₀ q̇ (zero without one).
    pub posture: JointVector<T, N>,
    /// λ for this step from the online estimate, instead of the law's own (None: the law's).
    pub relaxation: Option<T>,
}

/// A task-space law in feedback-linearised form: it returns the joint acceleration p of
/// τ = M p + h, and whether the guarded inverse had to damp Ĵ. With more joints than task
/// dimensions (N > D) p includes the posture's projection on the null space of Ĵ.
pub trait ControlLaw<T: Real, const N: usize, const D: usize> {
    /// The commanded joint acceleration p, rad/s², and the singularity flag.
    fn acceleration(
        &self,
        input: &LawInput<'_, T, N, D>,
        inverse: &GuardedInverse<T>,
    ) -> (JointVector<T, N>, bool);
}
