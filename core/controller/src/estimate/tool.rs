//! Recursive least squares on an unknown tool offset.
//!
//! A tool the model does not know moves the task point by R p (p in the tip frame, R the
//! tip's orientation), so the sensor's task velocity exceeds the model's by a term linear in
//! p ([`armloop_shared::ToolKinematics`]):
//!
//! ```text
//! Ẋ − Ĵ q̇ = ω × (R p) = Φ(q, q̇) p,      Φ = [ω]× R   (D × 3; zero orientation rows).
//! ```
//!
//! Three unknowns, D equations a sample: RLS with a forgetting factor μ, one row at a time
//! (μ applied once a sample), a 3 × 3 gain P. A sample updates only when it is informative,
//! |Φ|²_F > ε (the tip turns: a translation alone says nothing about a tool); P is kept
//! symmetric, each axis' variance at most P₀ (no wind-up of the directions the motion does
//! not excite, and no rescaling of the ones it does) and |p̂| at most the configured
//! bound. The residual variance σ̂² gives each axis a standard
//! error √(P_ii σ̂²); the estimate is converged once it has had
//! [`ToolRlsConfig::min_updates`] updates and every axis the motion has informed (P_ii < P₀/2) is
//! known to [`ToolRlsConfig::tolerance`]: its standard error, and the prior's remaining pull toward
//! 0, (P_ii μⁿ / P₀) × the largest offset after n updates, both below it. An axis the motion never excites (along a
//! 2-link forearm's normal, say) stays at its prior, 0.
use crate::{ConfigError, Field};
use armloop_shared::{Real, SMatrix, SVector};

/// The tool estimator's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolRlsConfig<T: Real> {
    /// Forgetting factor μ ∈ (0, 1].
    pub forgetting: T,
    /// Excitation threshold ε > 0 on |Φ|²_F, 1/s² (about |ω|²).
    pub excitation: T,
    /// Initial gain P₀ > 0 (each axis' prior variance, relative to σ²).
    pub p0: T,
    /// The largest tool offset believed, m: p̂ is kept within it.
    pub max_offset: T,
    /// Updates before the estimate may count as converged.
    pub min_updates: u32,
    /// Standard error of each informed axis below which it is converged, m.
    pub tolerance: T,
}

impl<T: Real> ToolRlsConfig<T> {
    /// μ = 0.999, ε = 10⁻⁴ s⁻², P₀ = 10³, |p| ≤ 0.5 m, 50 updates, 1 mm.
    pub fn new() -> Self {
        Self {
            forgetting: T::lit(0.999),
            excitation: T::lit(1e-4),
            p0: T::lit(1e3),
            max_offset: T::lit(0.5),
            min_updates: 50,
            tolerance: T::lit(1e-3),
        }
    }
}

impl<T: Real> Default for ToolRlsConfig<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The tool estimator: its settings, validated once.
///
/// ```
/// use armloop_controller::estimate::{ToolRls, ToolRlsConfig, ToolRlsState};
/// use armloop_shared::{SMatrix, SVector};
/// let rls = ToolRls::try_new(ToolRlsConfig::<f64>::new()).unwrap();
/// let mut s = ToolRlsState::new(&rls);
/// let tool = SVector::<f64, 3>::new(0.0, 0.02, 0.1);
/// for i in 0..300 {
///     let t = i as f64 * 0.01;
///     // A turning tip: Φ = [ω]× R for a slowly varying ω and R.
///     let w = SVector::<f64, 3>::new(t.sin(), (2.0 * t).cos(), 0.5);
///     let r = nalgebra::Rotation3::from_euler_angles(t, 0.3 * t, -t).into_inner();
///     let phi: SMatrix<f64, 3, 3> = w.cross_matrix() * r;
///     rls.update(&mut s, &phi, &(phi * tool));
/// }
/// assert!((s.offset - tool).amax() < 1e-6 && rls.confidence(&s).converged);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolRls<T: Real> {
    config: ToolRlsConfig<T>,
}

/// The tool estimator's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolRlsState<T: Real> {
    /// p̂, m, in the tip frame.
    pub offset: SVector<T, 3>,
    /// The gain P.
    pub gain: SMatrix<T, 3, 3>,
    /// What is left of the prior's weight, μⁿ after n updates.
    pub prior: T,
    /// The residual variance σ̂² per task axis, (m/s)².
    pub residual: T,
    /// Samples that updated the estimate.
    pub updates: u64,
    /// Samples refused as not informative (or not finite).
    pub refused: u64,
}

impl<T: Real> ToolRlsState<T> {
    /// The prior: no tool, P = P₀ I.
    pub fn new(rls: &ToolRls<T>) -> Self {
        Self {
            offset: SVector::zeros(),
            gain: SMatrix::identity() * rls.config.p0,
            prior: T::one(),
            residual: T::zero(),
            updates: 0,
            refused: 0,
        }
    }
}

/// How far the tool estimate can be trusted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolConfidence<T: Real> {
    /// The standard error of each axis of p̂, m.
    pub se: [T; 3],
    /// Whether the axis has been informed by the motion (P_ii < P₀/2).
    pub informed: [bool; 3],
    /// Enough updates, at least one informed axis, and each informed one within tolerance.
    pub converged: bool,
}

/// The smallest diagonal of P, relative to P₀.
const P_FLOOR: f64 = 1e-12;

impl<T: Real> ToolRls<T> {
    /// Checks every setting; the error names the `[estimator.tool]` field.
    pub fn try_new(config: ToolRlsConfig<T>) -> Result<Self, ConfigError> {
        let c = &config;
        let err = |field, reason| Err(ConfigError { field, reason });
        if !(c.forgetting > T::zero() && c.forgetting <= T::one()) {
            return err(Field::ToolForgetting, "must be in (0, 1]");
        }
        if !(c.excitation.is_finite() && c.excitation > T::zero()) {
            return err(Field::ToolExcitation, "must be finite and > 0");
        }
        if !(c.p0.is_finite() && c.p0 > T::zero()) {
            return err(Field::ToolP0, "must be finite and > 0");
        }
        if !(c.max_offset.is_finite() && c.max_offset > T::zero()) {
            return err(Field::ToolMaxOffset, "must be finite and > 0");
        }
        if !(c.tolerance.is_finite() && c.tolerance > T::zero()) {
            return err(Field::ToolTolerance, "must be finite and > 0");
        }
        Ok(Self { config })
    }

    /// The settings.
    pub fn config(&self) -> &ToolRlsConfig<T> {
        &self.config
    }

    /// One sample: the regressor Φ (D × 3) and the velocity the model misses, Ẋ − Ĵ q̇.
    /// Returns whether it updated the estimate. Constant time, no allocation.
    #[inline]
    pub fn update<const D: usize>(
        &self,
        s: &mut ToolRlsState<T>,
        phi: &SMatrix<T, D, 3>,
        miss: &SVector<T, D>,
    ) -> bool {
        let c = &self.config;
        let excitation = phi.norm_squared();
        let finite = excitation.is_finite() && miss.iter().all(|x| x.is_finite());
        if !(finite && excitation > c.excitation) {
            s.refused += 1;
            return false;
        }
        let mut p = s.gain;
        let mut x = s.offset;
        let mut mu = c.forgetting;
        for r in 0..D {
            let f: SVector<T, 3> = phi.row(r).transpose();
            if f.norm_squared() == T::zero() {
                continue;
            }
            let pf = p * f;
            let den = mu + f.dot(&pf);
            let k = pf / den;
            x += k * (miss[r] - f.dot(&x));
            p = (p - k * pf.transpose()) / mu;
            mu = T::one();
        }
        // Each direction's variance within [floor, P₀] (no wind-up of the unexcited ones);
        // the offset within its bound.
        p = super::bound_gain(p, c.p0, c.p0 * T::lit(P_FLOOR));
        let n = x.norm();
        if n > c.max_offset {
            x *= c.max_offset / n;
        }
        if !(x.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite())) {
            s.refused += 1;
            return false;
        }
        s.offset = x;
        s.gain = p;
        s.prior *= c.forgetting;
        let after = (miss - phi * x).norm_squared() / T::lit(D as f64);
        let alpha = (T::one() / T::lit((s.updates + 1) as f64)).max(T::one() - c.forgetting);
        s.residual += (after - s.residual) * alpha;
        s.updates += 1;
        true
    }

    /// Each axis' standard error, which axes are informed, and whether it has converged.
    pub fn confidence(&self, s: &ToolRlsState<T>) -> ToolConfidence<T> {
        let c = &self.config;
        let p = s.gain;
        let half = c.p0 * T::lit(0.5);
        let mut se = [T::zero(); 3];
        let mut informed = [false; 3];
        let mut ok = true;
        for i in 0..3 {
            se[i] = (p[(i, i)] * s.residual).max(T::zero()).sqrt();
            informed[i] = p[(i, i)] < half;
            // The prior p = 0 still pulls p̂ toward it by about (P_ii μⁿ / P₀) p, which the
            // residual does not show (a slow start fits its few samples well): bound it by
            // the largest offset believed.
            let pull = p[(i, i)] * s.prior / c.p0 * c.max_offset;
            ok &= !informed[i] || (se[i] < c.tolerance && pull < c.tolerance);
        }
        ToolConfidence {
            se,
            informed,
            converged: ok && informed.iter().any(|b| *b) && s.updates >= u64::from(c.min_updates),
        }
    }
}
