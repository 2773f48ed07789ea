//! The divergence reflex: it sees the acceleration loop going unstable from the commands alone.
//!
//! The paper's law closes a loop on the measured acceleration, one sample late. With
//! g = λ/(1 − k) its error obeys eₖ = (1 − g) eₖ₋₁: for g > 2 (the literal law, λ = 1, at
//! k > 0.5) the command oscillates at the Nyquist rate and grows by |1 − g| a sample. The
//! reflex estimates that ratio from the command increments Δτₖ (each joint scaled by its
//! torque limit) by least squares with forgetting,
//!
//! ```text
//! ρ̂ₖ = −Σ βⁱ Δτₖ₋ᵢ·Δτₖ₋ᵢ₋₁ / Σ βⁱ |Δτₖ₋ᵢ₋₁|²,
//! ```
//!
//! which is g − 1 for a loop that oscillates, negative for smooth motion (successive
//! increments point the same way) and about ½ for white measurement noise. It trips when
//! ρ̂ ≥ `ratio` for `ticks` samples in a row while the increments are above `floor` (RMS, as a
//! fraction of the torque limit per sample). A stable loop with g in (1, 2) gives ρ̂ = g − 1 < 1
//! and an unstable one ρ̂ > 1; once the rate limit or the torque clip bounds the applied torque,
//! the unstable loop settles into a square wave whose ρ̂ hovers about 1. The default ratio 0.9
//! therefore trips on anything that rings at the Nyquist rate and decays by less than 10 % a
//! sample (the literal law at k = 0.6 trips 26 ms into the default scenario), while a
//! well-tuned loop (g ≤ 1: ρ̂ ≤ 0) stays far below it. White noise has ρ̂ ≈ ½ on average but
//! a short window sometimes sees more, so the floor (default: increments of 5 % of the torque
//! limit a sample) keeps the reflex for violent oscillation: a diverging loop passes it within
//! a few samples, measurement noise on a healthy loop stays under it (tested with white noise
//! of 2–3 % of the limit over 10⁵ samples).
//!
//! The same estimate at lags 2 and 3 (Δτₖ·Δτₖ₋₂, Δτₖ·Δτₖ₋₃, [`LAGS`]) catches a loop whose
//! fed-back accelerations arrive 1 or 2 samples late: its unstable roots of z^{d+1} = 1 − g
//! ring at a quarter or a sixth of the rate, whose lag-1 correlation is about 0. ρ̂ is the
//! largest over the lags (a growth per 1, 2 or 3 samples).
//! For white noise the correlations of the increments at lags ≥ 2 are 0 on average, so they
//! add no false trips there; a smooth motion keeps them negative (docs/sensors.md has the
//! sweep that found the gap).
use crate::{ConfigError, Field};
use armloop_shared::{Real, SVector};

/// The reflex's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reflex<T> {
    /// Trip when the estimated growth ratio per sample reaches this, in (0, ∞).
    pub ratio: T,
    /// Forgetting factor β of the estimate, in (0, 1).
    pub forgetting: T,
    /// Samples in a row at or above `ratio` that trip it, ≥ 1.
    pub ticks: u32,
    /// RMS increment below which it never trips, as a fraction of the torque limit per sample.
    pub floor: T,
}

impl<T: Real> Default for Reflex<T> {
    /// ratio 0.9, forgetting 0.8, 5 samples, floor 0.05 (5 % of the torque limit a sample).
    fn default() -> Self {
        Self {
            ratio: T::lit(0.9),
            forgetting: T::lit(0.8),
            ticks: 5,
            floor: T::lit(0.05),
        }
    }
}

/// The lags the reflex correlates the increments at, 1 to 3: 1 for a loop that rings at the
/// Nyquist rate; 2 and 3 for one whose fed-back accelerations are 1 or 2 samples late (its
/// unstable roots of z^{d+1} = 1 − g sit at ±90° and at ±60°, 180°: their increments flip sign
/// every d + 1 samples, where the lag-1 correlation sees nothing). Not more: the torque rate
/// limit stretches such a ringing into a triangle wave of 7 to 8 samples, which lags up to 10
/// would catch, but they also trip the estimator study's high-noise adaptive case, whose
/// torque swings by 50–100 N·m a tick (docs/sensors.md).
pub const LAGS: usize = 3;

/// The reflex's memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReflexState<T: Real, const N: usize> {
    last: Option<SVector<T, N>>,
    /// The last increments, the newest first.
    deltas: [Option<SVector<T, N>>; LAGS],
    num: [T; LAGS],
    den: [T; LAGS],
    weight: T,
    run: u32,
    /// The latest estimate ρ̂, the largest over the lags (0 before there are two increments).
    pub estimate: T,
}

impl<T: Real, const N: usize> Default for ReflexState<T, N> {
    fn default() -> Self {
        Self {
            last: None,
            deltas: [None; LAGS],
            num: [T::zero(); LAGS],
            den: [T::zero(); LAGS],
            weight: T::zero(),
            run: 0,
            estimate: T::zero(),
        }
    }
}

impl<T: Real> Reflex<T> {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(self.ratio.is_finite() && self.ratio > T::zero()) {
            return Err(ConfigError {
                field: Field::ReflexRatio,
                reason: "must be finite and > 0",
            });
        }
        if !(self.forgetting > T::zero() && self.forgetting < T::one()) {
            return Err(ConfigError {
                field: Field::ReflexForgetting,
                reason: "must be in (0, 1)",
            });
        }
        if self.ticks == 0 {
            return Err(ConfigError {
                field: Field::ReflexTicks,
                reason: "must be >= 1",
            });
        }
        if !(self.floor.is_finite() && self.floor >= T::zero()) {
            return Err(ConfigError {
                field: Field::ReflexFloor,
                reason: "must be finite and >= 0",
            });
        }
        Ok(())
    }

    /// Observes one (finite) command, `scale` being the torque limits; true when it trips.
    #[inline]
    pub fn observe<const N: usize>(
        &self,
        s: &mut ReflexState<T, N>,
        tau: &SVector<T, N>,
        scale: &SVector<T, N>,
    ) -> bool {
        let x = tau.component_div(scale);
        let delta = s.last.map(|l| x - l);
        s.last = Some(x);
        let Some(d) = delta else {
            return false;
        };
        let b = self.forgetting;
        let mut best = None::<(T, T)>;
        for lag in 0..LAGS {
            if let Some(p) = s.deltas[lag] {
                s.num[lag] = b * s.num[lag] - d.dot(&p);
                s.den[lag] = b * s.den[lag] + p.norm_squared();
                let rho = if s.den[lag] > T::zero() {
                    s.num[lag] / s.den[lag]
                } else {
                    T::zero()
                };
                if best.is_none_or(|(r, _)| rho > r) {
                    best = Some((rho, s.den[lag]));
                }
            }
        }
        s.deltas.copy_within(0..LAGS - 1, 1);
        s.deltas[0] = Some(d);
        let Some((rho, den)) = best else {
            return false;
        };
        s.weight = b * s.weight + T::one();
        s.estimate = rho;
        let rms = (den / (s.weight * T::lit(N as f64))).sqrt();
        if s.estimate >= self.ratio && rms >= self.floor {
            s.run = s.run.saturating_add(1);
        } else {
            s.run = 0;
        }
        s.run >= self.ticks
    }
}
