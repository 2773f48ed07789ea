//! The armloop arm simulator: a fixed-step RK4 integrator, a sensor model and a closed-loop
//! runner that steps the plant and a controller in one process.
//!
//! The plant holds each torque over one control period and integrates it in `substeps` RK4
//! steps, solving M q̈ = τ − h by a Cholesky solve. At each sample it reports q, q̇, the q̈ that
//! the previous torque produced at this state, and X, Ẋ, Ẍ from the true kinematics, with
//! optional seeded Gaussian noise.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod closed_loop;
pub mod divergence;
pub mod plant;
pub mod sensor;

pub use armloop_shared::{rk4_step, JointState};
pub use closed_loop::{run, run_each, RunResult, Status, TickOutput, TickRecord};
pub use divergence::Divergence;
pub use plant::{Plant, PlantConfig};
pub use sensor::{Noise, Sensor};
