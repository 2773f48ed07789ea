#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod error;
pub mod grid;
pub mod results;
pub mod run;

pub use error::Error;
