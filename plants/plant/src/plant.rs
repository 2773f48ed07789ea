//! The simulated arm: state, held torque, integrator and sensor.
use crate::{rk4_step, Divergence, JointState, Noise, Sensor};
use armloop_rt::plant_loop::Arm;
use armloop_shared::{rk4_step_from, StateDynamics};
use armloop_shared::{Measurement, Real, SVector, SerialArm};
use core::marker::PhantomData;

/// Rates and limits of the simulation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantConfig {
    /// Control period, s (the torque is held over it).
    pub dt: f64,
    /// RK4 steps per control period.
    pub substeps: u32,
    /// A joint speed above this is reported as divergence, rad/s.
    pub qd_limit: f64,
}

impl Default for PlantConfig {
    /// 1 kHz control, 2 RK4 substeps of 0.5 ms, divergence above 1 000 rad/s.
    fn default() -> Self {
        Self {
            dt: 1e-3,
            substeps: 2,
            qd_limit: 1e3,
        }
    }
}

/// The simulated arm.
#[derive(Clone, Debug)]
pub struct Plant<T: Real, A, const N: usize, const D: usize> {
    arm: A,
    task: PhantomData<[(); D]>,
    config: PlantConfig,
    state: JointState<T, N>,
    tau: SVector<T, N>,
    tick: u64,
    sensor: Sensor,
    /// M's factor and h at `state`, left by `measure` for the first RK4 stage of the next
    /// `advance`, which starts from the same state under the new torque.
    at_state: Option<StateDynamics<T, N>>,
}

impl<T: Real, A: SerialArm<T, N, D>, const N: usize, const D: usize> Plant<T, A, N, D> {
    /// An arm at rest at `q0`, with zero torque held.
    pub fn new(arm: A, config: PlantConfig, q0: SVector<T, N>, noise: Noise) -> Self {
        Self {
            arm,
            task: PhantomData,
            config,
            state: JointState {
                q: q0,
                qd: SVector::zeros(),
            },
            tau: SVector::zeros(),
            tick: 0,
            sensor: Sensor::new(noise),
            at_state: None,
        }
    }

    /// Simulated time of the current sample, s (tick × dt, so it does not drift).
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.config.dt
    }

    /// The sample index.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The true joint state.
    pub fn state(&self) -> &JointState<T, N> {
        &self.state
    }

    /// The torque currently held, N·m.
    pub fn held_torque(&self) -> &SVector<T, N> {
        &self.tau
    }

    /// The arm model.
    pub fn arm(&self) -> &A {
        &self.arm
    }

    /// The reading at the current sample; q̈ is the response to the torque still held (the
    /// previous command), read just before the new command applies, and τ_J is that torque
    /// (the arm has no losses between its drives and its links).
    pub fn measure(&mut self) -> Result<Measurement<T, N, D>, Divergence> {
        let s = self.state;
        let dynamics = self
            .arm
            .state_dynamics(&s.q, &s.qd)
            .ok_or_else(|| self.diverged("mass matrix not positive definite", f64::NAN))?;
        let qdd = dynamics.acceleration(&self.tau);
        self.at_state = Some(dynamics);
        Ok(self
            .sensor
            .read(&self.arm, T::lit(self.time()), &s.q, &s.qd, &qdd, &self.tau))
    }

    /// Applies `tau`, holds it for one control period and advances to the next sample.
    pub fn advance(&mut self, tau: &SVector<T, N>) -> Result<(), Divergence> {
        if !tau.iter().all(|x| x.is_finite()) {
            return Err(self.diverged("non-finite torque command", f64::NAN));
        }
        self.tau = *tau;
        let h = T::lit(self.config.dt / f64::from(self.config.substeps.max(1)));
        let mut s = self.state;
        // The first stage at this state reuses what `measure` factored here (the same
        // arithmetic as `rk4_step`, one solve fewer).
        let mut first = self.at_state.take().map(|d| d.acceleration(&self.tau));
        for _ in 0..self.config.substeps.max(1) {
            let next = match first.take() {
                Some(a1) => rk4_step_from(&self.arm, &s, &self.tau, h, &a1),
                None => rk4_step(&self.arm, &s, &self.tau, h),
            };
            s = next.ok_or_else(|| self.diverged("mass matrix not positive definite", f64::NAN))?;
        }
        self.tick += 1;
        let finite = s.q.iter().chain(s.qd.iter()).all(|x| x.is_finite());
        if !finite {
            return Err(self.diverged("non-finite joint state", f64::NAN));
        }
        let speed = s.qd.amax().to_f64();
        self.state = s;
        if speed > self.config.qd_limit {
            return Err(self.diverged("joint speed above the limit, rad/s", speed));
        }
        Ok(())
    }

    fn diverged(&self, reason: &'static str, value: f64) -> Divergence {
        Divergence {
            t: self.time(),
            reason,
            value,
        }
    }
}

/// The simulator as the loop engine (and `sim`) drives any arm: the gravity of the safe stop
/// is its own model's.
impl<A: SerialArm<f64, N, D>, const N: usize, const D: usize> Arm<N, D> for Plant<f64, A, N, D> {
    type Error = Divergence;
    #[inline]
    fn measure(&mut self) -> Result<Measurement<f64, N, D>, Divergence> {
        Plant::measure(self)
    }
    #[inline]
    fn gravity(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        self.arm.gravity(q)
    }
    #[inline]
    fn advance(&mut self, tau: &SVector<f64, N>) -> Result<(), Divergence> {
        Plant::advance(self, tau)
    }
}
