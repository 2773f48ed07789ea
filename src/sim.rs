//! The offline closed-loop simulation of a scenario: plant (f64) and controller (f32 or f64)
//! stepped in one process.
use crate::scenario::{Precision, Scenario};
use armloop_controller::{Command, Controller, ControllerState, Trajectory};
use armloop_plant::{run, Plant, RunResult, TickOutput};
use armloop_shared::{Measurement, Real, SVector, TwoLink};

/// The controller of a scenario, in its configured precision, with its state.
pub struct ScenarioController<T: Real> {
    controller: Controller<T, TwoLink<T>, 2>,
    trajectory: Trajectory<T, 2>,
    state: ControllerState<T, 2>,
}

impl<T: Real> ScenarioController<T> {
    /// Builds the controller and reference of `sc`.
    pub fn new(sc: &Scenario) -> Self {
        Self {
            controller: sc.controller(),
            trajectory: sc.trajectory(),
            state: ControllerState::new(),
        }
    }

    /// One step on an f64 measurement: cast in, step, cast out.
    #[inline]
    pub fn step(&mut self, m: &Measurement<f64, 2, 2>) -> (Command<T, 2>, TickOutput<f64, 2>) {
        let mc = m.cast::<T>();
        let r = self.trajectory.sample(mc.t);
        let cmd = self.controller.step(&mut self.state, &mc, &r);
        let back = |v: &SVector<T, 2>| v.map(|x| x.to_f64());
        let out = TickOutput {
            tau: back(&cmd.tau),
            flags: cmd.flags.bits(),
            reference: back(&r.x),
        };
        (cmd, out)
    }

    /// The controller's counters.
    pub fn state(&self) -> &ControllerState<T, 2> {
        &self.state
    }
}

/// A new plant for `sc`, at rest at its start point.
pub fn plant(sc: &Scenario) -> Result<Plant<f64, TwoLink<f64>, 2>, crate::ScenarioError> {
    Ok(Plant::new(
        sc.plant_arm(),
        sc.plant_config(),
        sc.initial_joints()?,
        sc.noise(),
    ))
}

fn run_with<T: Real>(sc: &Scenario) -> Result<RunResult<f64, 2>, crate::ScenarioError> {
    let mut p = plant(sc)?;
    let mut c = ScenarioController::<T>::new(sc);
    Ok(run(&mut p, sc.ticks(), |m| c.step(m).1))
}

/// Runs the scenario offline.
pub fn simulate(sc: &Scenario) -> Result<RunResult<f64, 2>, crate::ScenarioError> {
    match sc.controller.precision {
        Precision::F64 => run_with::<f64>(sc),
        Precision::F32 => run_with::<f32>(sc),
    }
}
