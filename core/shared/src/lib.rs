#![doc = include_str!("../README.md")]
#![no_std]
#![deny(unsafe_code)]
#![deny(missing_docs)]

mod arm;
pub mod chain;
mod integrator;
mod measurement;
pub mod msg;
mod real;
pub mod spatial;
pub mod task;
mod trig;
mod two_link;

pub use arm::{ArmTerms, Dynamics, Kinematics, SerialArm, TaskKinematics, ToolKinematics};
pub use chain::{Chain, ChainError, FrameSpec, JointKind, JointSpec, Limits};
pub use integrator::{rk4_step, JointState};
pub use measurement::{Measurement, ReplayInput};
pub use real::Real;
pub use task::task_error;
pub use trig::sincos_f32;
pub use two_link::{Elbow, JointFriction, TwoLink};

pub use nalgebra::{SMatrix, SVector};
