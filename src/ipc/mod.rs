//! The loop processes and their launcher: the plant and controller processes (the engine of
//! `armloop_rt` wired to a scenario and a transport of `armloop_ipc`), `armloop run`, and the
//! benchmarks.
pub mod bench;
pub mod controller_proc;
pub mod launcher;
pub mod plant_proc;

pub use armloop_ipc::*;
