//! Adaptive relaxation: λ follows the estimate of k, inside a band that is stable whatever the
//! estimate.
//!
//! Under Ĵ = (1 − k) J the causal law's acceleration loop has the gain g = λ / (1 − k)
//! (`PaperLaw`), stable while g ∈ (0, 2) and deadbeat at g = 1. With an estimate k̂ the
//! wanted relaxation is λ = (1 − k̂) g*, for a target g* ∈ (0, 1]. It is used only when the
//! estimate has converged and is plausible (the upper end k̂_hi of its interval in
//! [0, k_max], and k̂ ≤ k̂_hi); it is computed from k̂_hi, the cautious side (a larger k̂
//! gives a smaller λ); otherwise λ falls back to the conservative λ₀ = 1 − k_max.
//!
//! # Why g stays in (0, 2) whatever the estimate
//!
//! Whatever the estimator says (wrong, adversarial, NaN), the relaxation is clamped to the
//! band
//!
//! ```text
//! λ₀ = 1 − k_max  ≤  λ  ≤  2 c (1 − k_max),      c ∈ [1/2, 1),
//! ```
//!
//! and the true k is assumed in [0, k_max], the same assumption λ₀ itself rests on. Then
//! g = λ / (1 − k) ≥ (1 − k_max) / 1 > 0, and g ≤ 2 c (1 − k_max) / (1 − k_max) = 2c < 2.
//! (c ≥ 1/2 makes the band non-empty.) The price is that learning can raise λ at most by the
//! factor 2c over λ₀: deadbeat (g = 1) is reached for every k ≥ 1 − 2c (1 − k_max), and below
//! that the loop still runs 2c times faster than with λ₀.
use super::Confidence;
use crate::{ConfigError, Field};
use armloop_shared::Real;

/// The adaptive relaxation's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveRelaxation<T: Real> {
    target_g: T,
    k_max: T,
    cap: T,
}

/// Which λ is in force.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relaxation {
    /// λ₀ = 1 − k_max: the estimate is not converged or not plausible.
    Fallback,
    /// λ from the estimate.
    Adaptive,
}

impl<T: Real> AdaptiveRelaxation<T> {
    /// Target g* ∈ (0, 1], the prior bound k_max ∈ [0, 1) on the true k, and the band's cap
    /// c ∈ [1/2, 1) (g ≤ 2c whatever the estimate).
    pub fn try_new(target_g: T, k_max: T, cap: T) -> Result<Self, ConfigError> {
        let err = |field, reason| Err(ConfigError { field, reason });
        if !(target_g > T::zero() && target_g <= T::one()) {
            return err(Field::RelaxationTargetG, "must be in (0, 1]");
        }
        if !(k_max >= T::zero() && k_max < T::one()) {
            return err(Field::RelaxationKMax, "must be in [0, 1)");
        }
        if !(cap >= T::lit(0.5) && cap < T::one()) {
            return err(Field::RelaxationCap, "must be in [0.5, 1)");
        }
        Ok(Self {
            target_g,
            k_max,
            cap,
        })
    }

    /// The target g*.
    pub fn target_g(&self) -> T {
        self.target_g
    }

    /// The prior bound k_max.
    pub fn k_max(&self) -> T {
        self.k_max
    }

    /// The band's cap c.
    pub fn cap(&self) -> T {
        self.cap
    }

    /// The conservative λ₀ = 1 − k_max.
    pub fn fallback(&self) -> T {
        T::one() - self.k_max
    }

    /// The band's top, 2c (1 − k_max).
    pub fn ceiling(&self) -> T {
        T::lit(2.0) * self.cap * (T::one() - self.k_max)
    }

    /// λ for the estimate k̂ with its confidence, and which rule gave it.
    ///
    /// ```
    /// use armloop_controller::estimate::{AdaptiveRelaxation, Confidence, Relaxation};
    /// let a = AdaptiveRelaxation::try_new(1.0, 0.9, 0.9).unwrap();
    /// let sure = Confidence { theta_se: 1e-4, k_interval: [0.849, 0.851], converged: true };
    /// let (l, how) = a.lambda(0.85, &sure);
    /// assert_eq!(how, Relaxation::Adaptive);
    /// assert!((l - 0.149f64).abs() < 1e-12); // g = 0.149 / 0.15 ≈ 1: deadbeat
    /// let lost = Confidence { converged: false, ..sure };
    /// assert_eq!(a.lambda(0.85, &lost), (a.fallback(), Relaxation::Fallback));
    /// ```
    pub fn lambda(&self, k_hat: T, c: &Confidence<T>) -> (T, Relaxation) {
        let k_hi = c.k_interval[1];
        // k̂ itself may sit a little below 0 (noise at k = 0); the interval's top may not.
        let plausible = c.converged && k_hat <= k_hi && k_hi >= T::zero() && k_hi <= self.k_max;
        if !plausible {
            return (self.fallback(), Relaxation::Fallback);
        }
        let wanted = (T::one() - k_hi) * self.target_g;
        (
            wanted.max(self.fallback()).min(self.ceiling()),
            Relaxation::Adaptive,
        )
    }
}
