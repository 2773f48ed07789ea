//! The integration tests in one binary (one link instead of eleven): the CLI end to end, the
//! scenario arms, the laws, faults, replay, sweeps, the two-process loop (`#[ignore]`d: run
//! with `--ignored`), the docs and the plots. The tests that install a counting allocator
//! (`alloc`, `engine`, `fuzz`, `pool`) are binaries of their own.
#[path = "../common/mod.rs"]
mod common;

mod arms;
mod cli;
mod docs;
mod estimator;
mod faults;
mod ipc;
mod laws;
mod plots;
mod replay;
mod scenario_arms;
mod sensors;
mod sweep;
