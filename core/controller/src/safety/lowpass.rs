//! A first-order low-pass on the torque (libfranka's `lowpassFilter`).
use crate::{ConfigError, Field};
use armloop_shared::{Real, SVector};

/// y ← y + α (x − y), with α = 2π·dt·f_c / (2π·dt·f_c + 1) for a cut-off f_c at sample time dt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPass<T> {
    alpha: T,
}

impl<T: Real> LowPass<T> {
    /// A filter with cut-off `cutoff_hz` at sample time `dt` s; both finite and > 0.
    ///
    /// ```
    /// use armloop_controller::safety::LowPass;
    /// let f = LowPass::<f64>::new(100.0, 1e-3).unwrap();
    /// assert!((f.alpha() - 0.3859).abs() < 1e-4);
    /// assert!(LowPass::<f64>::new(0.0, 1e-3).is_err());
    /// ```
    pub fn new(cutoff_hz: T, dt: T) -> Result<Self, ConfigError> {
        if !(cutoff_hz.is_finite() && cutoff_hz > T::zero()) {
            return Err(ConfigError {
                field: Field::LowPassCutoff,
                reason: "must be finite and > 0",
            });
        }
        if !(dt.is_finite() && dt > T::zero()) {
            return Err(ConfigError {
                field: Field::LowPassDt,
                reason: "must be finite and > 0",
            });
        }
        let w = T::two_pi() * dt * cutoff_hz;
        Ok(Self {
            alpha: w / (w + T::one()),
        })
    }

    /// The smoothing factor α in (0, 1).
    pub fn alpha(&self) -> T {
        self.alpha
    }

    /// One step from the previous output `y` towards `x`.
    #[inline]
    pub fn step<const N: usize>(&self, y: &SVector<T, N>, x: &SVector<T, N>) -> SVector<T, N> {
        y + (x - y) * self.alpha
    }
}
