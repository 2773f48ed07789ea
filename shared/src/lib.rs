//! Robot models shared by the armloop controller and plant.
//!
//! `#![no_std]`, no `alloc`: every shape is a type (`SVector<T, N>`, `SMatrix<T, D, N>`), every
//! value is chosen at run time. Units are SI throughout: metres, radians, seconds, kilograms,
//! newton-metres.
//!
//! - [`Real`]: the scalar (f32 or f64).
//! - [`SerialArm`]: a serial arm with `N` joints and a task space of `D` dimensions: forward
//!   kinematics X(q), Jacobian J(q), J̇(q, q̇) q̇, mass matrix M(q) and bias h(q, q̇) = V + G + F.
//! - [`TwoLink`]: the paper's planar 2-link arm with point masses at the link ends.
//! - [`Measurement`]: what the sensors report at one sample.
//! - [`msg`]: the wire messages of the two-process loop (`ZeroCopySend` with feature `ipc`).
//! - [`rk4_step`]: one fixed RK4 step of the dynamics under constant torque (the plant's
//!   integrator, shared so that a firmware self-test can step the arm too).
#![no_std]
#![deny(unsafe_code)]
#![deny(missing_docs)]

mod arm;
mod integrator;
mod measurement;
pub mod msg;
mod real;
mod trig;
mod two_link;

pub use arm::{ArmTerms, SerialArm};
pub use integrator::{rk4_step, JointState};
pub use measurement::Measurement;
pub use real::Real;
pub use trig::sincos_f32;
pub use two_link::{Elbow, JointFriction, TwoLink};

pub use nalgebra::{SMatrix, SVector};
