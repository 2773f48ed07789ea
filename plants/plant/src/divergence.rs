//! How a run reports that the state blew up.

/// Why the simulation stopped: the state blew up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Divergence {
    /// Simulated time at which it was detected, s.
    pub t: f64,
    /// What was wrong.
    pub reason: &'static str,
    /// The offending value (NaN where the state itself was not finite).
    pub value: f64,
}

impl core::fmt::Display for Divergence {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "diverged at t = {:.3} s: {} ({:.4e})",
            self.t, self.reason, self.value
        )
    }
}

impl core::error::Error for Divergence {}
