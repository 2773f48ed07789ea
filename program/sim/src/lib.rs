#![doc = include_str!("../README.md")]

mod plant;
pub mod replay;
mod replay_error;
mod simulate;
pub mod sweep;

pub use plant::{check_plant, scenario_plant, ScenarioPlant};
pub use replay_error::{RangeError, ReplayError};
pub use simulate::*;
