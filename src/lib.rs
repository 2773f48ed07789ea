//! armloop: task-space control of a robot arm whose Jacobian is only approximately known.
//!
//! This crate is the command-line shell around the `no_std` core: scenario files, the offline
//! simulation, reports, and the paper's case table. See README for the architecture.
#![deny(missing_docs)]

pub mod arms;
pub mod estimator_study;
pub mod fuzz;
pub mod golden;
pub mod ipc;
pub mod output;
pub mod paper_cases;
pub mod replay;
pub mod report;
pub mod scenario;
pub mod sim;
pub mod sweep;

pub use scenario::{Scenario, ScenarioError};
