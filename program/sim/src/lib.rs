#![doc = include_str!("../README.md")]

pub mod replay;
mod replay_error;
mod simulate;
pub mod sweep;

pub use replay_error::{RangeError, ReplayError};
pub use simulate::*;
