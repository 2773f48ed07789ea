//! The scenario's plant behind one [`Arm`]: armloop's own simulator, or MuJoCo (the `mujoco`
//! feature). `sim`, `sweep` and the plant process of `run` all take it from
//! [`scenario_plant`], so the same scenario runs on the same physics everywhere.
use crate::plant as builtin;
use armloop_plant::{Divergence, Plant};
use armloop_rt::plant_loop::Arm;
use armloop_scenario::build::{ArmModel, Arms};
use armloop_scenario::{Scenario, ScenarioError};
use armloop_shared::{Measurement, SVector, SerialArm};

/// The plant a scenario runs on.
pub enum ScenarioPlant<A, const N: usize, const D: usize> {
    /// armloop's RK4 on the chain's dynamics.
    Builtin(Plant<f64, A, N, D>),
    /// MuJoCo.
    #[cfg(feature = "mujoco")]
    Mujoco(Box<armloop_mujoco::MujocoArm<N, D>>),
}

impl<A: SerialArm<f64, N, D>, const N: usize, const D: usize> Arm<N, D> for ScenarioPlant<A, N, D> {
    type Error = Divergence;
    #[inline]
    fn measure(&mut self) -> Result<Measurement<f64, N, D>, Divergence> {
        match self {
            Self::Builtin(p) => Arm::measure(p),
            #[cfg(feature = "mujoco")]
            Self::Mujoco(p) => p.measure(),
        }
    }
    #[inline]
    fn gravity(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        match self {
            Self::Builtin(p) => Arm::gravity(p, q),
            #[cfg(feature = "mujoco")]
            Self::Mujoco(p) => p.gravity(q),
        }
    }
    #[inline]
    fn advance(&mut self, tau: &SVector<f64, N>) -> Result<(), Divergence> {
        match self {
            Self::Builtin(p) => Arm::advance(p, tau),
            #[cfg(feature = "mujoco")]
            Self::Mujoco(p) => p.advance(tau),
        }
    }
}

/// The plant of `sc` (`[plant]`), at rest at its start point. A MuJoCo model that MuJoCo
/// refuses, or a MuJoCo plant in a build without the `mujoco` feature, is an error naming its
/// `plant.` field.
pub fn scenario_plant<A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
) -> Result<ScenarioPlant<A, N, D>, ScenarioError> {
    match sc.mujoco()? {
        None => Ok(ScenarioPlant::Builtin(builtin(sc, arms))),
        Some(config) => mujoco(sc, &config, &arms.q0),
    }
}

/// Builds the scenario's plant once and drops it: what `run` checks before it starts any
/// process, so that a model MuJoCo refuses (or a build without MuJoCo) is bad input there too.
pub fn check_plant(sc: &Scenario) -> Result<(), ScenarioError> {
    struct Check;
    impl armloop_scenario::build::Visit for Check {
        type Out = Result<(), ScenarioError>;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> Self::Out {
            scenario_plant(sc, &arms).map(drop)
        }
    }
    armloop_scenario::build::dispatch(sc, Check)?
}

#[cfg(feature = "mujoco")]
fn mujoco<A, const N: usize, const D: usize>(
    sc: &Scenario,
    config: &armloop_mujoco::MujocoConfig,
    q0: &SVector<f64, N>,
) -> Result<ScenarioPlant<A, N, D>, ScenarioError> {
    armloop_mujoco::MujocoArm::new(config, sc.dt(), q0, sc.noise())
        .map(|a| ScenarioPlant::Mujoco(Box::new(a)))
        .map_err(|e| ScenarioError {
            field: format!("plant.{}", e.field()),
            message: e.to_string(),
        })
}

#[cfg(not(feature = "mujoco"))]
fn mujoco<A, const N: usize, const D: usize>(
    _: &Scenario,
    _: &armloop_mujoco_model::MujocoConfig,
    _: &SVector<f64, N>,
) -> Result<ScenarioPlant<A, N, D>, ScenarioError> {
    Err(ScenarioError {
        field: "plant.kind".into(),
        message: "this armloop was built without MuJoCo: build it with `--features mujoco` \
                  (README, \"MuJoCo\")"
            .into(),
    })
}
