//! A Broyden-type rank-one update of the whole Jacobian.
//!
//! When the error of Ĵ has no structure the model knows (not a scalar, not a tool), learn the
//! whole map as a task-space correction of the model, Ĵ_B = (I + C) Ĵ(q), C a D × D matrix.
//! Each sample, v = Ĵ q̇ the model's prediction, moves C by a rank-one step that makes Ĵ_B
//! explain the sample, in the metric P of the directions seen so far (the exponentially
//! weighted Broyden update of Hosoda and Asada, 1994; recursive least squares on the rows of
//! C with a common gain):
//!
//! ```text
//! m = Ẋ − (I + C) v,   C ← C + m (P v)ᵀ / (μ + vᵀ P v),   P ← (P − P v vᵀ P / (μ + vᵀ P v)) / μ.
//! ```
//!
//! With P = I/|v|²-like this is Broyden's "good" update (the least change of C that fits the
//! sample); P remembers the directions already taught, so that a direction of motion that
//! turns slowly (a circle) does not wash out what was learned along the last one. A sample
//! updates only when |v|² > ε (the excitation test): an arm at rest leaves C where it is. P
//! is kept symmetric with each axis' variance at most P₀ (no wind-up of the unexcited
//! directions, no rescaling of the excited ones), and each entry of C within
//! `max_correction`, so that bad samples cannot make Ĵ_B arbitrary.
//!
//! Why C on the left and not an additive D × N correction E (Ĵ + E, the textbook form): the
//! model's Ĵ(q) carries the configuration dependence, and a correction of the task map is the
//! same at every q for a scalar or scale error (C = θ − 1 times I), so what the motion teaches
//! at one q still holds when q has moved on. Two variants we measured on the default circle at
//! k = 0.6 and dropped (README, "Learning the Jacobian online"): an additive E with the plain
//! Broyden step made the `naive` law worse (5.5e-3 to 1.4e-2 m RMS against 2.96e-3 m
//! without), and C with the plain step (no P) drifted: only C v̂ is seen, and as v̂ turns the
//! error's null space turns with it instead of shrinking.
//!
//! Confidence: the miss variance σ̂² = ⟨|m|²⟩ / D, averaged with the forgetting factor before
//! each update (a prediction, not a fit), gives each column j of C a standard error
//! √(P_jj σ̂²); converged once [`BroydenConfig::min_updates`] updates are in and every column's
//! standard error, and the prior's remaining pull toward C = 0 (about (P_jj μⁿ / P₀) |C_j|
//! after n updates: forgetting forgets the prior too), are below
//! [`BroydenConfig::tolerance`]: C known to that fraction of Ĵ.
//! Sensor noise enters σ̂² but averages out of C, so the test is on C, not on the miss. The
//! relative prediction error √(⟨|m|²⟩ / ⟨|Ẋ|²⟩) is reported beside it.
use crate::{ConfigError, Field};
use armloop_shared::{Real, SMatrix, SVector};

/// The Broyden estimator's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BroydenConfig<T: Real> {
    /// Forgetting factor μ ∈ (0, 1].
    pub forgetting: T,
    /// Excitation threshold ε > 0 on |Ĵ q̇|², (m/s)².
    pub excitation: T,
    /// Initial gain P₀ > 0, (m/s)⁻².
    pub p0: T,
    /// The largest |C_ij| (dimensionless), > 0.
    pub max_correction: T,
    /// Updates before the estimate may count as converged.
    pub min_updates: u32,
    /// Standard error of C (a fraction of Ĵ) below which it is converged, in (0, 1).
    pub tolerance: T,
}

impl<T: Real> BroydenConfig<T> {
    /// μ = 0.999, ε = 10⁻⁴ (m/s)², P₀ = 10³, |C_ij| ≤ 10, 100 updates, 2 %.
    pub fn new() -> Self {
        Self {
            forgetting: T::lit(0.999),
            excitation: T::lit(1e-4),
            p0: T::lit(1e3),
            max_correction: T::lit(10.0),
            min_updates: 100,
            tolerance: T::lit(0.02),
        }
    }
}

impl<T: Real> Default for BroydenConfig<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The Broyden estimator: its settings, validated once.
///
/// ```
/// use armloop_controller::estimate::{Broyden, BroydenConfig, BroydenState};
/// use armloop_shared::{SMatrix, SVector};
/// let b = Broyden::try_new(BroydenConfig::<f64>::new()).unwrap();
/// let mut s = BroydenState::<f64, 2>::new(&b);
/// // The truth is a miscalibrated task map of the model's Ĵ: (I + C) Ĵ.
/// let c = SMatrix::<f64, 2, 2>::new(0.3, -0.1, 0.05, -0.2);
/// for i in 0..2000 {
///     let v = SVector::<f64, 2>::new((i as f64 * 0.01).sin(), (i as f64 * 0.013).cos());
///     b.update(&mut s, &v, &(v + c * v)); // v = Ĵ q̇, Ẋ = (I + C) v
/// }
/// assert!((s.correction - c).amax() < 1e-6 && b.converged(&s));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Broyden<T: Real> {
    config: BroydenConfig<T>,
}

/// The Broyden estimator's state: the correction C (D × D), its metric P and its confidence.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BroydenState<T: Real, const D: usize> {
    /// C: Ĵ_B = (I + C) Ĵ(q).
    pub correction: SMatrix<T, D, D>,
    /// The gain P (D × D).
    pub gain: SMatrix<T, D, D>,
    /// What is left of the prior's weight, μⁿ after n updates.
    pub prior: T,
    /// ⟨|Ẋ − Ĵ_B q̇|²⟩ before each update, (m/s)².
    pub miss: T,
    /// ⟨|Ẋ|²⟩, (m/s)².
    pub signal: T,
    /// Samples that updated E.
    pub updates: u64,
    /// Samples refused as not informative (or not finite).
    pub refused: u64,
}

impl<T: Real, const D: usize> BroydenState<T, D> {
    /// No correction yet: Ĵ_B = Ĵ, P = P₀ I.
    pub fn new(b: &Broyden<T>) -> Self {
        Self {
            correction: SMatrix::zeros(),
            gain: SMatrix::identity() * b.config.p0,
            prior: T::one(),
            miss: T::zero(),
            signal: T::zero(),
            updates: 0,
            refused: 0,
        }
    }
}

impl<T: Real> Broyden<T> {
    /// Checks every setting; the error names the `[estimator.broyden]` field.
    pub fn try_new(config: BroydenConfig<T>) -> Result<Self, ConfigError> {
        let c = &config;
        let err = |field, reason| Err(ConfigError { field, reason });
        if !(c.forgetting > T::zero() && c.forgetting <= T::one()) {
            return err(Field::BroydenForgetting, "must be in (0, 1]");
        }
        if !(c.excitation.is_finite() && c.excitation > T::zero()) {
            return err(Field::BroydenExcitation, "must be finite and > 0");
        }
        if !(c.p0.is_finite() && c.p0 > T::zero()) {
            return err(Field::BroydenP0, "must be finite and > 0");
        }
        if !(c.max_correction.is_finite() && c.max_correction > T::zero()) {
            return err(Field::BroydenMaxCorrection, "must be finite and > 0");
        }
        if !(c.tolerance > T::zero() && c.tolerance < T::one()) {
            return err(Field::BroydenTolerance, "must be in (0, 1)");
        }
        Ok(Self { config })
    }

    /// The settings.
    pub fn config(&self) -> &BroydenConfig<T> {
        &self.config
    }

    /// One sample: the model's prediction v = Ĵ q̇ and the measured Ẋ. Returns whether C
    /// moved. Constant time, no allocation.
    #[inline]
    pub fn update<const D: usize>(
        &self,
        s: &mut BroydenState<T, D>,
        v: &SVector<T, D>,
        xd: &SVector<T, D>,
    ) -> bool {
        let c = &self.config;
        let v2 = v.norm_squared();
        let finite = v2.is_finite() && xd.iter().all(|x| x.is_finite());
        if !(finite && v2 > c.excitation) {
            s.refused += 1;
            return false;
        }
        let miss = xd - v - s.correction * v;
        let pv = s.gain * v;
        let den = c.forgetting + v.dot(&pv);
        let bound = c.max_correction;
        let e = (s.correction + miss * (pv.transpose() / den)).map(|x| x.max(-bound).min(bound));
        let p = super::bound_gain(
            (s.gain - pv * (pv.transpose() / den)) / c.forgetting,
            c.p0,
            c.p0 * T::lit(1e-12),
        );
        if !(e.iter().all(|x| x.is_finite()) && p.iter().all(|x| x.is_finite())) {
            s.refused += 1;
            return false;
        }
        s.correction = e;
        s.gain = p;
        s.prior *= c.forgetting;
        // The averages, forgotten at the estimate's rate (a running mean at first).
        let alpha = (T::one() / T::lit((s.updates + 1) as f64)).max(T::one() - c.forgetting);
        s.miss += (miss.norm_squared() - s.miss) * alpha;
        s.signal += (xd.norm_squared() - s.signal) * alpha;
        s.updates += 1;
        true
    }

    /// √ρ, the relative prediction error (1 before any signal).
    pub fn relative_error<const D: usize>(&self, s: &BroydenState<T, D>) -> T {
        if s.signal > T::zero() {
            (s.miss / s.signal).sqrt()
        } else {
            T::one()
        }
    }

    /// The standard error of each column of C.
    pub fn standard_error<const D: usize>(&self, s: &BroydenState<T, D>) -> SVector<T, D> {
        let var = s.miss / T::lit(D as f64);
        SVector::from_fn(|j, _| (s.gain[(j, j)] * var).max(T::zero()).sqrt())
    }

    /// Enough updates, and every column of C known to the tolerance (its standard error and
    /// the prior's pull).
    pub fn converged<const D: usize>(&self, s: &BroydenState<T, D>) -> bool {
        let c = &self.config;
        let se = self.standard_error(s);
        // The prior C = 0 pulls column j toward it by about (P_jj μⁿ / P₀) |C_j|.
        let pull = |j: usize| s.gain[(j, j)] * s.prior / c.p0 * s.correction.column(j).amax();
        s.updates >= u64::from(c.min_updates)
            && (0..D).all(|j| se[j] < c.tolerance && pull(j) < c.tolerance)
    }
}
