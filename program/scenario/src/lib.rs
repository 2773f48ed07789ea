#![doc = include_str!("../README.md")]

pub mod build;
mod load;
pub mod plant;
pub mod point;
mod schema;
pub mod sensors;

pub use load::RecordError;
pub use plant::{PlantKind, PlantSpec};
pub use point::{Base, PointError};
pub use schema::*;
pub use sensors::SensorsSpec;
