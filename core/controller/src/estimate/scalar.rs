//! Recursive least squares on the paper's scalar Jacobian error.
//!
//! With Ĵ = (1 − k) J, every sample gives D equations in one unknown:
//!
//! ```text
//! Ẋ = J q̇ = θ φ,      φ = Ĵ q̇,      θ = 1 / (1 − k),
//! ```
//!
//! with Ẋ from the task-space sensor and φ from the controller's own model. RLS with a
//! forgetting factor μ ∈ (0, 1] keeps one gain P and the estimate θ̂; for a vector regressor φ
//! and a scalar parameter the update is closed-form:
//!
//! ```text
//! θ̂ ← θ̂ + P φᵀ (Ẋ − θ̂ φ) / (μ + P |φ|²),      P ← P / (μ + P |φ|²).
//! ```
//!
//! A sample updates only when it is informative, |φ|² > ε (the excitation threshold, in
//! (m/s)²): an arm at rest leaves the estimate where it is. P is kept within [P_min, P₀] so
//! that it neither winds up while the arm rests (μ < 1 divides it by μ only on updates) nor
//! collapses to zero. The residual variance σ̂² (per task axis) is tracked with the same
//! forgetting, so that the standard error of θ̂ is √(P σ̂²); the estimate is converged once
//! it has had [`ScalarRlsConfig::min_updates`] updates and its relative standard error is
//! below [`ScalarRlsConfig::tolerance`].
use crate::{ConfigError, Field};
use armloop_shared::{Real, SVector};

/// The estimator's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScalarRlsConfig<T: Real> {
    /// Forgetting factor μ ∈ (0, 1]: 1 remembers everything; 0.999 forgets over ~1 000
    /// updates.
    pub forgetting: T,
    /// Excitation threshold ε > 0 on |Ĵ q̇|², (m/s)².
    pub excitation: T,
    /// Initial guess of k, in [0, 1).
    pub k0: T,
    /// Initial gain P₀ > 0 (the prior's variance of θ, relative to σ²).
    pub p0: T,
    /// Updates before the estimate may count as converged.
    pub min_updates: u32,
    /// Relative standard error of θ̂ below which it is converged, in (0, 1).
    pub tolerance: T,
}

impl<T: Real> ScalarRlsConfig<T> {
    /// μ = 0.999, ε = 10⁻⁴ (m/s)², k₀ = 0, P₀ = 10³, 50 updates, 1 %.
    pub fn new() -> Self {
        Self {
            forgetting: T::lit(0.999),
            excitation: T::lit(1e-4),
            k0: T::zero(),
            p0: T::lit(1e3),
            min_updates: 50,
            tolerance: T::lit(0.01),
        }
    }
}

impl<T: Real> Default for ScalarRlsConfig<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The estimator: its settings, validated once.
///
/// ```
/// use armloop_controller::estimate::{ScalarRls, ScalarRlsConfig, ScalarRlsState};
/// use armloop_shared::SVector;
/// let rls = ScalarRls::try_new(ScalarRlsConfig::<f64>::new()).unwrap();
/// let mut s = ScalarRlsState::new(&rls);
/// // Ĵ = 0.4 J (k = 0.6): the sensor sees 2.5 × what the model predicts.
/// for i in 0..200 {
///     let phi = SVector::<f64, 2>::new((i as f64 * 0.1).sin(), (i as f64 * 0.1).cos());
///     rls.update(&mut s, &(phi * 2.5), &phi);
/// }
/// // Within the prior's pull (P₀ = 10³ against 200 samples of |φ|² = 1): 10⁻⁵.
/// assert!((rls.k_hat(&s) - 0.6).abs() < 1e-5 && rls.confidence(&s).converged);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScalarRls<T: Real> {
    config: ScalarRlsConfig<T>,
}

/// The estimator's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScalarRlsState<T: Real> {
    /// θ̂ = 1 / (1 − k̂).
    pub theta: T,
    /// The gain P.
    pub p: T,
    /// The residual variance σ̂² per task axis, (m/s)².
    pub residual: T,
    /// Samples that updated the estimate.
    pub updates: u64,
    /// Samples refused as not informative (or not finite).
    pub refused: u64,
}

impl<T: Real> ScalarRlsState<T> {
    /// The prior: θ̂ = 1 / (1 − k₀), P = P₀.
    pub fn new(rls: &ScalarRls<T>) -> Self {
        Self {
            theta: T::one() / (T::one() - rls.config.k0),
            p: rls.config.p0,
            residual: T::zero(),
            updates: 0,
            refused: 0,
        }
    }
}

/// How far an estimate can be trusted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Confidence<T: Real> {
    /// The standard error of θ̂.
    pub theta_se: T,
    /// A two-standard-error interval of k, [k_lo, k_hi] (k_lo = −∞ where θ̂ − 2 se ≤ 0).
    pub k_interval: [T; 2],
    /// Enough updates and a small relative error (whether k̂ is plausible is for its user to
    /// judge: `AdaptiveRelaxation` wants it in [0, k_max]).
    pub converged: bool,
}

/// The smallest P, relative to P₀: keeps the gain from vanishing (μ = 1 over a long run).
const P_FLOOR: f64 = 1e-12;

impl<T: Real> ScalarRls<T> {
    /// Checks every setting; the error names the `[estimator]` field.
    pub fn try_new(config: ScalarRlsConfig<T>) -> Result<Self, ConfigError> {
        let c = &config;
        let err = |field, reason| Err(ConfigError { field, reason });
        if !(c.forgetting > T::zero() && c.forgetting <= T::one()) {
            return err(Field::RlsForgetting, "must be in (0, 1]");
        }
        if !(c.excitation.is_finite() && c.excitation > T::zero()) {
            return err(Field::RlsExcitation, "must be finite and > 0");
        }
        if !(c.k0 >= T::zero() && c.k0 < T::one()) {
            return err(Field::RlsK0, "must be in [0, 1)");
        }
        if !(c.p0.is_finite() && c.p0 > T::zero()) {
            return err(Field::RlsP0, "must be finite and > 0");
        }
        if !(c.tolerance > T::zero() && c.tolerance < T::one()) {
            return err(Field::RlsTolerance, "must be in (0, 1)");
        }
        Ok(Self { config })
    }

    /// The settings.
    pub fn config(&self) -> &ScalarRlsConfig<T> {
        &self.config
    }

    /// One sample: the measured task velocity `xd` and the model's prediction `jq` = Ĵ q̇.
    /// Returns whether it updated the estimate (false: not informative, or not finite).
    /// Constant time, no allocation.
    #[inline]
    pub fn update<const D: usize>(
        &self,
        s: &mut ScalarRlsState<T>,
        xd: &SVector<T, D>,
        jq: &SVector<T, D>,
    ) -> bool {
        let c = &self.config;
        let phi2 = jq.norm_squared();
        let finite = phi2.is_finite() && xd.iter().all(|x| x.is_finite());
        if !(finite && phi2 > c.excitation) {
            s.refused += 1;
            return false;
        }
        let e = xd - jq * s.theta;
        let denom = c.forgetting + s.p * phi2;
        let theta = s.theta + s.p * jq.dot(&e) / denom;
        if !theta.is_finite() {
            s.refused += 1;
            return false;
        }
        s.theta = theta;
        let floor = c.p0 * T::lit(P_FLOOR);
        s.p = (s.p / denom).max(floor).min(c.p0);
        // The residual after the update, per axis: a running mean at first, then forgotten
        // at the estimate's rate.
        let after = (xd - jq * s.theta).norm_squared() / T::lit(D as f64);
        let alpha = (T::one() / T::lit((s.updates + 1) as f64)).max(T::one() - c.forgetting);
        s.residual += (after - s.residual) * alpha;
        s.updates += 1;
        true
    }

    /// k̂ = 1 − 1 / θ̂.
    pub fn k_hat(&self, s: &ScalarRlsState<T>) -> T {
        T::one() - T::one() / s.theta
    }

    /// The estimate's standard error, interval and whether it has converged.
    pub fn confidence(&self, s: &ScalarRlsState<T>) -> Confidence<T> {
        let se = (s.p * s.residual).max(T::zero()).sqrt();
        let two = se * T::lit(2.0);
        // k = 1 − 1/θ is increasing in θ > 0; an interval end at θ ≤ 0 is unbounded.
        let k_of = |theta: T| {
            if theta > T::zero() {
                T::one() - T::one() / theta
            } else {
                -T::lit(f64::INFINITY)
            }
        };
        let k_lo = k_of(s.theta - two);
        let k_hi = if s.theta + two > T::zero() {
            k_of(s.theta + two)
        } else {
            T::one()
        };
        let converged = s.updates >= u64::from(self.config.min_updates)
            && s.theta > T::zero()
            && se < self.config.tolerance * s.theta;
        Confidence {
            theta_se: se,
            k_interval: [k_lo, k_hi],
            converged,
        }
    }
}
