//! Allocation-free task-space controllers for a serial arm whose Jacobian is only approximately
//! known, after "Reducing the Error of Manipulator Jacobian in the Control System".
//!
//! `#![no_std]` without `alloc`. Shapes live in types (`N` joints, `D` task dimensions, `SVector`/`SMatrix`), values at
//! run time; configuration is `&self`, mutable state is a separate `&mut State`.
//!
//! - [`trajectory`]: hold, circle, line and quintic references with analytic Xd, Ẋd, Ẍd.
//! - [`inverse`]: the guarded inverse of Ĵ (damped least squares near a singularity).
//! - [`jacobian_error`]: what the controller believes Ĵ is: exact, (1 − k) J, or another model.
//! - [`paper`]: eq. 19 with a relaxation gain λ; [`computed_torque`]: the `naive` baseline and the
//!   `exact` oracle; [`law`]: the trait they share.
//! - [`controller`]: feedback linearisation τ = M p + h around a law, with input guards, torque
//!   limits and flags; its configuration is validated in `try_new` and private after.
//! - [`safety`]: the layer between any torque source and the actuators: limits, torque rate,
//!   low-pass, divergence reflex, safe stop and re-arm.
//! - [`estimate`]: online estimation of the Jacobian error (recursive least squares on the
//!   scalar k) and the adaptive relaxation that follows it.
//! - [`resume`]: the reference clock in integer ticks, paused by a safe stop and resumed
//!   without a bump.
//!
//! ```
//! use armloop_controller::{
//!     Controller, ControllerConfig, ControllerState, Gains, GuardedInverse, JacobianModel, Law,
//!     PaperLaw,
//!     trajectory::Trajectory,
//! };
//! use armloop_shared::{Dynamics, Kinematics, Measurement, TwoLink, SVector};
//!
//! let arm = TwoLink::<f64>::paper();
//! let ctl: Controller<f64, TwoLink<f64>, 2, 2> = Controller::try_new(ControllerConfig::new(
//!     arm,
//!     JacobianModel::Scalar { k: 0.6 },
//!     Law::Paper(PaperLaw::from_k_max(0.9).unwrap()),
//!     Gains::uniform(100.0, 20.0),
//! ))
//! .unwrap();
//! let mut state = ControllerState::new();
//! let q = SVector::<f64, 2>::new(0.3, 1.2);
//! let mut m = Measurement::zeros();
//! m.q = q;
//! m.x = arm.forward_kinematics(&q);
//! let reference = Trajectory::Hold { point: m.x }.sample(0.0);
//! let cmd = ctl.step(&mut state, &m, &reference);
//! // At rest on the reference, with q̈ = 0 measured, the command is gravity compensation.
//! assert!((cmd.tau - arm.gravity(&q)).norm() < 1e-9);
//! assert!(cmd.flags.is_empty());
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod computed_torque;
pub mod controller;
pub mod estimate;
pub mod flags;
pub mod gains;
pub mod inverse;
pub mod jacobian_error;
pub mod law;
pub mod paper;
pub mod resume;
pub mod safety;
pub mod trajectory;

pub use computed_torque::ComputedTorque;
pub use controller::{Command, Controller, ControllerConfig, ControllerState, Posture};
pub use flags::{ConfigError, Flags, StepError};
pub use gains::Gains;
pub use inverse::GuardedInverse;
pub use jacobian_error::JacobianModel;
pub use law::{ControlLaw, Law, LawInput};
pub use paper::PaperLaw;
pub use resume::{Resume, ResumeState};
pub use trajectory::{Reference, Trajectory};
