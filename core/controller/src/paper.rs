//! The paper's law, eq. 19, with a relaxation gain.
use crate::{ConfigError, ControlLaw, Field, GuardedInverse, LawInput};
use armloop_shared::{JointVector, Real};

/// τ = M [ λ Ĵ⁺ (Ẍd − Ẍ + Kv ė + Kp e) + q̈ + (I − Ĵ⁺Ĵ)(z − q̈) ] + h, with e = e(Xd, X) and
/// z the posture acceleration.
///
/// With as many joints as task dimensions the null-space term vanishes and this is eq. 19.
/// With more (N > D) the fed-back q̈ is kept in the range of Ĵ⁺Ĵ only: fed back whole, its
/// null-space part would be integrated from sample to sample, since the task error never sees
/// it.
///
/// q̈ and Ẍ are the accelerations measured at this sample, i.e. the response to the previous
/// command: in discrete time that is the only causal reading of eq. 19. With Ĵ = (1 − k) J the
/// achieved task acceleration then follows a_k = (1 − g) a_{k−1} + g u_k with g = λ / (1 − k),
/// stable only while |1 − g| < 1. The paper's literal law (λ = 1) is therefore unstable for
/// k > 0.5; λ = 1 − k_max keeps every k ≤ k_max stable (0 < g ≤ 1).
///
/// ```
/// use armloop_controller::PaperLaw;
/// let law = PaperLaw::<f64>::from_k_max(0.9).unwrap();
/// assert!((law.relaxation - 0.1).abs() < 1e-12);
/// assert!(law.is_stable_for(0.8) && !PaperLaw::<f64>::literal().is_stable_for(0.6));
/// assert!(PaperLaw::<f64>::from_k_max(1.0).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperLaw<T: Real> {
    /// The relaxation gain λ multiplying the Ĵ⁻¹ (…) term; 1 is the paper's literal law.
    pub relaxation: T,
}

impl<T: Real> PaperLaw<T> {
    /// The paper's literal law, λ = 1.
    pub fn literal() -> Self {
        Self {
            relaxation: T::one(),
        }
    }

    /// λ = 1 − k_max: stable for every scalar Jacobian error k ≤ k_max, with k_max in [0, 1).
    pub fn from_k_max(k_max: T) -> Result<Self, ConfigError> {
        if !(k_max >= T::zero() && k_max < T::one()) {
            return Err(ConfigError {
                field: Field::PaperKMax,
                reason: "must be in [0, 1)",
            });
        }
        Ok(Self {
            relaxation: T::one() - k_max,
        })
    }

    /// A given λ, which must be in (0, 2).
    pub fn with_relaxation(relaxation: T) -> Result<Self, ConfigError> {
        if !(relaxation > T::zero() && relaxation < T::lit(2.0)) {
            return Err(ConfigError {
                field: Field::PaperRelaxation,
                reason: "must be in (0, 2)",
            });
        }
        Ok(Self { relaxation })
    }

    /// The loop gain g = λ / (1 − k) of the acceleration recursion under Ĵ = (1 − k) J.
    pub fn loop_gain(&self, k: T) -> T {
        self.relaxation / (T::one() - k)
    }

    /// Whether the recursion a_k = (1 − g) a_{k−1} + g u_k is stable for this k.
    pub fn is_stable_for(&self, k: T) -> bool {
        (T::one() - self.loop_gain(k)).abs() < T::one()
    }
}

impl<T: Real, const N: usize, const D: usize> ControlLaw<T, N, D> for PaperLaw<T> {
    #[inline]
    fn acceleration(
        &self,
        input: &LawInput<'_, T, N, D>,
        inverse: &GuardedInverse<T>,
    ) -> (JointVector<T, N>, bool) {
        let residual = input.gains.command(input.meas, input.reference) - input.meas.xdd;
        let z = input.posture - input.meas.qdd;
        let (y, null, singular) = inverse.solve_with_null(input.j_hat, &residual, &z);
        let lambda = input.relaxation.unwrap_or(self.relaxation);
        (y * lambda + input.meas.qdd + null, singular)
    }
}
