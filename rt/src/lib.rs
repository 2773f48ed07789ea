//! armloop's real-time loop engine, for Linux: the loops of the plant and the controller over
//! any transport, and what they stand on.
//!
//! - [`os`]: CLOCK_MONOTONIC, absolute sleeps, timer slack, SCHED_FIFO, mlockall, affinity,
//!   helper-thread settings, CPU time, the stop flag;
//! - [`wait`]: sleep, then spin to the slot, with a guard that adapts to the lateness seen;
//! - [`link`]: the two sides of the exchange as traits ([`link::PlantLink`],
//!   [`link::ControllerLink`]) and the [`link::Clock`];
//! - [`plant_loop`]: slots, deadline, who may command, hold / safe stop / re-arm through the
//!   safety layer, the reference clock, the log;
//! - [`controller_loop`]: the wait strategies, the states taken, the step closure;
//! - [`ring`]: the log's bounded, allocation-free SPSC ring (`heapless::spsc`);
//! - [`timing`]: preallocated latency histograms and counters;
//! - [`floor`]: the kernel's bare wake-up lateness under the loop's settings;
//! - [`alloc_count`]: the counting allocator with its start-up pool, one owner at a time;
//! - [`testing`]: a virtual clock and a scripted in-process transport, for deterministic tests
//!   of the policy.
//!
//! It knows no scenario and no transport: the `armloop` binary wires them in.
#![deny(missing_docs)]

pub mod alloc_count;
pub mod controller_loop;
pub mod floor;
pub mod link;
pub mod os;
pub mod plant_loop;
pub mod ring;
pub mod testing;
pub mod timing;
pub mod wait;
