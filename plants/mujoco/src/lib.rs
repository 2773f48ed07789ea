#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

#[cfg(feature = "mujoco")]
mod arm;
mod error;

#[cfg(feature = "mujoco")]
pub use arm::MujocoArm;
pub use armloop_mujoco_model as model;
pub use armloop_mujoco_model::{Contact, Integrator, ModelSource, MujocoConfig};
pub use error::MujocoError;
