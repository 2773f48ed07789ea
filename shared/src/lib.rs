//! Robot models shared by the armloop controller and plant.
//!
//! `#![no_std]`, no `alloc`: every shape is a type (`SVector<T, N>`, `SMatrix<T, D, N>`), every
//! value is chosen at run time. Units are SI throughout: metres, radians, seconds, kilograms,
//! newton-metres.
//!
//! - [`Real`]: the scalar (f32 or f64).
//! - [`Kinematics`] (X(q), J(q), J̇q̇ on a task of `D` dimensions) and [`Dynamics`] (M(q),
//!   h(q, q̇) = V + G + F, G(q)) of an arm with `N` joints; [`SerialArm`] is both.
//! - [`Chain`]: any serial arm as data (from a URDF, say), with FK, the geometric Jacobian,
//!   J̇q̇, RNEA, CRBA and forward dynamics, one algorithm per file; [`spatial`] documents the
//!   notation once and [`task`] the task spaces (D = 2, 3, 6).
//! - [`TwoLink`]: the paper's planar 2-link arm with point masses at the link ends, in closed
//!   form (the fast path, and the oracle a 2-link chain is tested against).
//! - [`Measurement`]: what the sensors report at one sample.
//! - [`msg`]: the wire messages of the two-process loop (`ZeroCopySend` with feature `ipc`).
//! - [`rk4_step`]: one fixed RK4 step of the dynamics under constant torque (the plant's
//!   integrator, shared so that a firmware self-test can step the arm too).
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
