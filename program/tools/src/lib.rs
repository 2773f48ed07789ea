#![doc = include_str!("../README.md")]

mod error;
pub mod estimator_study;
pub mod golden;
pub mod paper_cases;
pub mod sensor_study;

pub use error::ToolError;
