//! The offline closed-loop simulation of a scenario: plant (f64) and controller (f32 or f64)
//! stepped in one process, for any arm.
use crate::arms::{self, ArmModel, Arms, Visit};
use crate::report::Log;
use crate::scenario::{Precision, Scenario, ScenarioError};
use armloop_controller::{Command, Controller, ControllerState, Trajectory};
use armloop_plant::{run, Plant, TickOutput};
use armloop_shared::{Measurement, Real, SerialArm};

/// The controller of a scenario, in its configured precision, with its reference and state.
pub struct ScenarioController<T: Real, A, const N: usize, const D: usize> {
    controller: Controller<T, A, N, D>,
    trajectory: Trajectory<T, D>,
    state: ControllerState<T, N>,
}

impl<T: Real, A: SerialArm<T, N, D>, const N: usize, const D: usize>
    ScenarioController<T, A, N, D>
{
    /// Builds it from a controller and the scenario's reference.
    pub fn new(controller: Controller<T, A, N, D>, trajectory: Trajectory<T, D>) -> Self {
        Self {
            controller,
            trajectory,
            state: ControllerState::new(),
        }
    }

    /// One step on an f64 measurement: cast in, step, cast out.
    #[inline]
    pub fn step(&mut self, m: &Measurement<f64, N, D>) -> (Command<T, N>, TickOutput<f64, N, D>) {
        let mc = m.cast::<T>();
        let r = self.trajectory.sample(mc.t);
        let cmd = self.controller.step(&mut self.state, &mc, &r);
        let out = TickOutput {
            tau: cmd.tau.map(|x| x.to_f64()),
            flags: cmd.flags.bits(),
            reference: r.x.map(|x| x.to_f64()),
        };
        (cmd, out)
    }

    /// The controller's counters.
    pub fn state(&self) -> &ControllerState<T, N> {
        &self.state
    }

    /// The controller.
    pub fn controller(&self) -> &Controller<T, A, N, D> {
        &self.controller
    }
}

/// The scenario controller in scalar `T` on the scenario's arms.
pub fn scenario_controller<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
) -> ScenarioController<T, A::Cast<T>, N, D> {
    ScenarioController::new(
        arms::controller::<T, A, N, D>(sc, arms),
        arms::trajectory(sc),
    )
}

/// A new plant for `sc`, at rest at its start point.
pub fn plant<A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
) -> Plant<f64, A, N, D> {
    Plant::new(arms.plant, sc.plant_config(), arms.q0, sc.noise())
}

fn run_typed<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
) -> Log {
    let mut p = plant(sc, arms);
    let mut c = scenario_controller::<T, A, N, D>(sc, arms);
    Log::of(&run(&mut p, sc.ticks(), |m| c.step(m).1))
}

struct Simulate;

impl Visit for Simulate {
    type Out = Log;
    fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
        self,
        sc: &Scenario,
        arms: Arms<A, N, D>,
    ) -> Log {
        match sc.controller.precision {
            Precision::F64 => run_typed::<f64, A, N, D>(sc, &arms),
            Precision::F32 => run_typed::<f32, A, N, D>(sc, &arms),
        }
    }
}

/// Runs the scenario offline.
pub fn simulate(sc: &Scenario) -> Result<Log, ScenarioError> {
    arms::dispatch(sc, Simulate)
}

/// The joint angles at rest where the scenario starts.
pub fn start_joints(sc: &Scenario) -> Result<Vec<f64>, ScenarioError> {
    struct Start;
    impl Visit for Start {
        type Out = Vec<f64>;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            _: &Scenario,
            arms: Arms<A, N, D>,
        ) -> Vec<f64> {
            arms.q0.as_slice().to_vec()
        }
    }
    arms::dispatch(sc, Start)
}
