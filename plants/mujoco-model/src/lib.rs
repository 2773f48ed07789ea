#![doc = include_str!("../README.md")]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod config;
pub mod error;
pub mod source;
pub mod two_link;

pub use config::{Contact, Integrator, ModelSource, MujocoConfig, TASK_FRAME};
pub use error::{ConfigError, SourceError};
