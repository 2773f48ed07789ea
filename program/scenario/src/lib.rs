#![doc = include_str!("../README.md")]

pub mod build;
mod load;
pub mod point;
mod schema;

pub use load::RecordError;
pub use point::{Base, PointError};
pub use schema::*;
