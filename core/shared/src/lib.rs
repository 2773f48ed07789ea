#![doc = include_str!("../README.md")]
#![no_std]
#![deny(unsafe_code)]
#![deny(missing_docs)]

mod arm;
pub mod chain;
mod cholesky;
mod integrator;
mod measurement;
pub mod msg;
mod real;
pub mod schedule;
pub mod spatial;
pub mod task;
mod trig;
mod two_link;

pub use arm::{
    ArmTerms, Dynamics, Kinematics, SerialArm, StateDynamics, TaskKinematics, ToolKinematics,
    ToolTerms,
};
pub use chain::{Chain, ChainData, ChainError, FrameSpec, JointKind, JointSpec, Limits};
pub use cholesky::{cholesky_solve, Llt};
pub use integrator::{rk4_step, rk4_step_from, JointState};
pub use measurement::{Measurement, ReplayInput};
pub use real::Real;
pub use task::task_error;
pub use trig::sincos_f32;
pub use two_link::{Elbow, JointFriction, TwoLink};

pub use nalgebra::{SMatrix, SVector};

/// A vector over the `N` joints (q, q̇, q̈, τ).
pub type JointVector<T, const N: usize> = SVector<T, N>;
/// A vector over the `D` task axes (X, Ẋ, Ẍ, e).
pub type TaskVector<T, const D: usize> = SVector<T, D>;
/// A task Jacobian, `D` × `N`: Ẋ = J q̇.
pub type Jacobian<T, const D: usize, const N: usize> = SMatrix<T, D, N>;
