#![doc = include_str!("../README.md")]

pub mod bench;
pub mod controller;
mod error;
pub mod launcher;
pub mod plant;

pub use error::ProcError;
