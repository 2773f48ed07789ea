//! Diagonal task-space PD gains.
use crate::{trajectory::Reference, ConfigError, Field};
use armloop_shared::{task_error, Measurement, Real, SVector};

/// Diagonal gains of the task-space law Ẍd + Kv (Ẋd − Ẋ) + Kp (Xd − X).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains<T: Real, const D: usize> {
    /// Position gain per axis, 1/s².
    pub kp: SVector<T, D>,
    /// Velocity gain per axis, 1/s.
    pub kv: SVector<T, D>,
}

impl<T: Real, const D: usize> Gains<T, D> {
    /// The same gains on every axis.
    pub fn uniform(kp: T, kv: T) -> Self {
        Self {
            kp: SVector::repeat(kp),
            kv: SVector::repeat(kv),
        }
    }

    /// Gains must be finite and non-negative.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let ok = |v: &SVector<T, D>| v.iter().all(|g| g.is_finite() && *g >= T::zero());
        if !ok(&self.kp) {
            return Err(ConfigError {
                field: Field::GainsKp,
                reason: "gains must be finite and >= 0",
            });
        }
        if !ok(&self.kv) {
            return Err(ConfigError {
                field: Field::GainsKv,
                reason: "gains must be finite and >= 0",
            });
        }
        Ok(())
    }

    /// The commanded task acceleration u = Ẍd + Kv (Ẋd − Ẋ) + Kp e(Xd, X), with the task
    /// error e of [`task_error`] (Xd − X, or the rotation's logarithm for a pose).
    #[inline]
    pub fn command<const N: usize>(
        &self,
        m: &Measurement<T, N, D>,
        r: &Reference<T, D>,
    ) -> SVector<T, D> {
        r.xdd
            + self.kv.component_mul(&(r.xd - m.xd))
            + self.kp.component_mul(&task_error(&r.x, &m.x))
    }
}
