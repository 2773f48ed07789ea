//! State estimation from what a real arm measures: q from quantised encoders, perhaps some
//! samples late; q̇ from the drive, or not at all; q̈ never.
//!
//! An [`Observer`] turns each sample's [`JointReading`] into a [`JointEstimate`] of q, q̇ and
//! q̈ at the present sample; the tracker then takes X̂ = FK(q̂), Ẋ̂ = Ĵ q̂̇ and
//! Ẍ̂ = Ĵ q̂̈ + Ĵ̇ q̂̇ from the controller's model where the arm has no task-space sensor. Three
//! designs, one per file:
//! - [`difference`]: backward differences through a first-order low-pass, the baseline a
//!   drive gives without a model (no delay compensation);
//! - [`kalman`]: a Kalman filter per joint on a constant-acceleration model driven by white
//!   jerk, fusing the encoder and, where there is one, the drive's velocity; it predicts over
//!   the measurement delay;
//! - the same filter with the model's acceleration M⁻¹(τ − h) of the commanded torque as its
//!   input, so that its third state is only the acceleration the model does not explain
//!   (an extended-state, or disturbance, observer): [`ObserverKind::Model`].
//!
//! Configuration in [`Observer`] (`&self`, validated by [`Observer::try_new`]), everything
//! that changes in [`ObserverState`] (`&mut`). No allocation, no panic; f32 and f64.
pub mod difference;
pub mod kalman;

pub use difference::{Difference, DifferenceState};
pub use kalman::{JointKalman, KalmanState};

use crate::{ConfigError, Field};
use armloop_shared::{Real, SVector};

/// What the joint sensors gave at one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointReading<T: Real, const N: usize> {
    /// The encoders' joint angles, rad (quantised, `delay` samples old).
    pub q: SVector<T, N>,
    /// The drive's joint velocities, rad/s, when the arm gives them (as old as `q`).
    pub qd: Option<SVector<T, N>>,
}

/// The joint state an observer estimates, at the present sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointEstimate<T: Real, const N: usize> {
    /// q̂, rad.
    pub q: SVector<T, N>,
    /// q̂̇, rad/s.
    pub qd: SVector<T, N>,
    /// q̂̈, rad/s².
    pub qdd: SVector<T, N>,
}

/// Which design.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObserverKind {
    /// Backward differences through a low-pass ([`difference`]).
    Difference,
    /// The kinematic Kalman filter ([`kalman`]).
    Kalman,
    /// The Kalman filter with the model's acceleration of the commanded torque as input.
    Model,
}

/// What every design is told about the sensors and the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverConfig<T: Real> {
    /// Which design.
    pub kind: ObserverKind,
    /// The sample time, s.
    pub dt: T,
    /// Samples by which the readings are late (0, 1 or 2).
    pub delay: u8,
    /// Standard deviation of an encoder reading, rad (a quantisation step q gives q/√12).
    pub q_noise: T,
    /// Standard deviation of the drive's velocity, rad/s, when it is fed in.
    pub qd_noise: T,
    /// The white jerk's amplitude spectral density, rad/s³/√Hz: how fast the filter lets the
    /// acceleration it estimates change (with [`ObserverKind::Model`], the part of it the
    /// model does not explain).
    pub jerk: T,
    /// The low-pass cut-off of [`ObserverKind::Difference`], Hz.
    pub cutoff_hz: T,
}

impl<T: Real> ObserverConfig<T> {
    /// Checks every value, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field, reason| Err(ConfigError { field, reason });
        if !(self.dt > T::zero() && self.dt.is_finite()) {
            return bad(Field::ObserverDt, "must be finite and > 0");
        }
        if self.delay > 2 {
            return bad(Field::ObserverDelay, "must be 0, 1 or 2 samples");
        }
        let positive = |x: T| x > T::zero() && x.is_finite();
        if !positive(self.q_noise) || !positive(self.qd_noise) {
            return bad(Field::ObserverNoise, "must be finite and > 0");
        }
        if !positive(self.jerk) {
            return bad(Field::ObserverJerk, "must be finite and > 0");
        }
        let nyquist = T::lit(0.5) / self.dt;
        if !(positive(self.cutoff_hz) && self.cutoff_hz < nyquist) {
            return bad(
                Field::ObserverCutoff,
                "must be > 0 and below the Nyquist frequency",
            );
        }
        Ok(())
    }
}

/// A validated observer of `N` joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observer<T: Real> {
    config: ObserverConfig<T>,
    kalman: JointKalman<T>,
    difference: Difference<T>,
}

/// What an [`Observer`] changes as it steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverState<T: Real, const N: usize> {
    /// The Kalman filters' state (both Kalman designs).
    pub kalman: KalmanState<T, N>,
    /// The differences' state.
    pub difference: DifferenceState<T, N>,
}

impl<T: Real, const N: usize> Default for ObserverState<T, N> {
    fn default() -> Self {
        Self {
            kalman: KalmanState::new(),
            difference: DifferenceState::new(),
        }
    }
}

impl<T: Real> Observer<T> {
    /// Validates `config` (see [`ObserverConfig::validate`]).
    pub fn try_new(config: ObserverConfig<T>) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            kalman: JointKalman::new(&config),
            difference: Difference::new(&config),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ObserverConfig<T> {
        &self.config
    }

    /// Whether it wants the model's acceleration of the commanded torques (`inputs` of
    /// [`Observer::process`]).
    pub fn uses_model(&self) -> bool {
        self.config.kind == ObserverKind::Model
    }

    /// One sample: the estimate at the present sample from `reading`. With
    /// [`ObserverKind::Model`], `inputs(q, q̇, i)` gives the model's joint acceleration at that
    /// state under the torque commanded `i` samples ago (0: the last command), which the filter
    /// integrates over the samples the reading is late by and the one since; the other
    /// designs never call it.
    pub fn process<const N: usize>(
        &self,
        s: &mut ObserverState<T, N>,
        reading: &JointReading<T, N>,
        inputs: impl FnMut(&SVector<T, N>, &SVector<T, N>, usize) -> SVector<T, N>,
    ) -> JointEstimate<T, N> {
        // A non-finite reading (a driver's glitch) must not poison the state for good: it is
        // not taken in, and the estimate it gives is non-finite, so that the controller falls
        // back for this sample (`Flags::NON_FINITE_INPUT`) and goes on with the next reading.
        let finite = reading.q.iter().all(|x| x.is_finite())
            && reading.qd.is_none_or(|qd| qd.iter().all(|x| x.is_finite()));
        if !finite {
            let nan = SVector::repeat(T::lit(f64::NAN));
            return JointEstimate {
                q: nan,
                qd: nan,
                qdd: nan,
            };
        }
        match self.config.kind {
            ObserverKind::Difference => self.difference.process(&mut s.difference, reading),
            ObserverKind::Kalman => {
                self.kalman
                    .process(&mut s.kalman, reading, None::<fn(&_, &_, _) -> _>)
            }
            ObserverKind::Model => self.kalman.process(&mut s.kalman, reading, Some(inputs)),
        }
    }
}
