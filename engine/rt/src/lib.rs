#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

// The engine stands on Linux's clocks, scheduler, timer slack, affinity and poll(2).
#[cfg(not(target_os = "linux"))]
compile_error!("armloop-rt runs on Linux only (its OS calls are Linux's: see src/os.rs)");

pub mod alloc_count;
pub mod controller_loop;
pub mod floor;
pub mod link;
pub mod os;
pub mod plant_loop;
pub mod ring;
/// In-process links on a virtual clock, for tests of the loops' policy (the `testing`
/// feature, or this crate's own tests).
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod timing;
pub mod wait;

/// A name given for a choice (a wait strategy, a transport) that is none of its names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownChoice {
    /// What was given.
    pub given: String,
    /// The names it may be (`event, poll or hybrid`).
    pub expected: &'static str,
}

impl UnknownChoice {
    /// `given` is none of `expected`.
    pub fn new(given: &str, expected: &'static str) -> Self {
        Self {
            given: given.to_string(),
            expected,
        }
    }
}

impl core::fmt::Display for UnknownChoice {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "`{}`: expected {}", self.given, self.expected)
    }
}

impl core::error::Error for UnknownChoice {}
