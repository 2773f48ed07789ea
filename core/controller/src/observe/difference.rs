//! Backward differences through a first-order low-pass: what a drive does without a model.
//!
//! q̂ is the encoder reading; q̂̇ the low-passed difference (q_k − q_{k−1}) / dt (or the
//! drive's own velocity, where it gives one, low-passed too); q̂̈ the low-passed difference of
//! q̂̇. The low-pass is y ← y + α (x − y) with α = 1 − exp(−2π f_c dt). Nothing is predicted
//! over the delay: the estimate is as late as the readings, and the low-pass adds its own lag
//! of about 1 / (2π f_c).
use super::{JointEstimate, JointReading, ObserverConfig};
use armloop_shared::{Real, SVector};

/// The low-pass gain and the sample time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Difference<T: Real> {
    alpha: T,
    dt: T,
}

/// The last reading and the filtered derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DifferenceState<T: Real, const N: usize> {
    q: SVector<T, N>,
    qd: SVector<T, N>,
    qdd: SVector<T, N>,
    started: bool,
}

impl<T: Real, const N: usize> DifferenceState<T, N> {
    /// Before the first reading.
    pub fn new() -> Self {
        Self {
            q: SVector::zeros(),
            qd: SVector::zeros(),
            qdd: SVector::zeros(),
            started: false,
        }
    }
}

impl<T: Real, const N: usize> Default for DifferenceState<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> Difference<T> {
    /// The gain for `c` (validated by the caller).
    pub fn new(c: &ObserverConfig<T>) -> Self {
        let alpha = T::one() - (-(T::two_pi() * c.cutoff_hz * c.dt)).exp();
        Self { alpha, dt: c.dt }
    }

    /// One sample.
    pub fn process<const N: usize>(
        &self,
        s: &mut DifferenceState<T, N>,
        reading: &JointReading<T, N>,
    ) -> JointEstimate<T, N> {
        if !s.started {
            s.q = reading.q;
            s.qd = reading.qd.unwrap_or_else(SVector::zeros);
            s.started = true;
        } else {
            let raw = reading.qd.unwrap_or_else(|| (reading.q - s.q) / self.dt);
            let qd = s.qd + (raw - s.qd) * self.alpha;
            s.qdd += ((qd - s.qd) / self.dt - s.qdd) * self.alpha;
            s.qd = qd;
            s.q = reading.q;
        }
        JointEstimate {
            q: s.q,
            qd: s.qd,
            qdd: s.qdd,
        }
    }
}
