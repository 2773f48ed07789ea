//! Sleep, then spin to the slot: an absolute sleep to a guard before the instant that matters,
//! then a busy-wait to it, so that the instant is met to a clock read even when the kernel wakes
//! the thread late. The guard adapts to the lateness the thread observes.
//!
//! The plant uses it to send each state on its slot; the controller's `hybrid` wait uses it to
//! be polling when the state arrives. One implementation serves both.
use crate::link::Clock;

/// Recent wake-ups the guard looks at.
const WINDOW: usize = 256;
/// The guard is recomputed every this many wake-ups (a selection over the window).
const EVERY: u32 = 16;

/// The guard's bounds and target, validated on construction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardConfig {
    min_ns: u64,
    max_ns: u64,
    margin_ns: u64,
    quantile: f64,
}

/// A bad [`GuardConfig`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GuardError(pub &'static str);

impl core::fmt::Display for GuardError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.0)
    }
}

impl std::error::Error for GuardError {}

impl GuardConfig {
    /// A guard between `min_ns` and `max_ns` that sits `margin_ns` above the `quantile` of the
    /// last 256 wake-up latenesses (e.g. 0.99).
    ///
    /// # Errors
    /// When `min_ns > max_ns` or `quantile` is not in [0.5, 1].
    pub fn new(
        min_ns: u64,
        max_ns: u64,
        margin_ns: u64,
        quantile: f64,
    ) -> Result<Self, GuardError> {
        if min_ns > max_ns {
            return Err(GuardError("guard: min above max"));
        }
        if !(0.5..=1.0).contains(&quantile) {
            return Err(GuardError("guard: quantile outside [0.5, 1]"));
        }
        Ok(Self {
            min_ns,
            max_ns,
            margin_ns,
            quantile,
        })
    }

    /// The default for a loop of period `period_ns`: the 99th percentile plus 5 µs, at least
    /// 5 µs and at most half a period (so the thread sleeps at least half of each period).
    pub fn for_period(period_ns: u64) -> Self {
        let max = (period_ns / 2).max(5_000);
        Self {
            min_ns: 5_000.min(max),
            max_ns: max,
            margin_ns: 5_000,
            quantile: 0.99,
        }
    }

    /// The smallest guard, ns.
    pub fn min_ns(&self) -> u64 {
        self.min_ns
    }

    /// The largest guard, ns.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }
}

/// The guard's state: the recent wake-up latenesses and the current guard.
#[derive(Clone, Debug)]
pub struct Guard {
    window: [u32; WINDOW],
    filled: usize,
    next: usize,
    since: u32,
    guard_ns: u64,
}

/// One wait: when the thread woke and when the instant was reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Waited {
    /// How late the sleep's wake-up was after its target (slot − guard), ns; 0 when there was
    /// no sleep.
    pub wake_late_ns: u64,
    /// Whether the thread slept (it does not when it reaches the wait after its target).
    pub slept: bool,
    /// How late the wait ended after the slot, ns (0 unless the wake-up came after the slot).
    pub late_ns: u64,
    /// The time the wait ended, ns.
    pub at_ns: u64,
    /// Time spent spinning, ns.
    pub spun_ns: u64,
}

impl Guard {
    /// A guard starting at `cfg`'s maximum (the safe side until it has seen wake-ups).
    pub fn new(cfg: &GuardConfig) -> Self {
        Self {
            window: [0; WINDOW],
            filled: 0,
            next: 0,
            since: 0,
            guard_ns: cfg.max_ns,
        }
    }

    /// The current guard, ns.
    pub fn guard_ns(&self) -> u64 {
        self.guard_ns
    }

    /// Records one wake-up lateness and, every 16, recomputes the guard (constant time: a
    /// selection over 256 values on the stack).
    pub fn observe(&mut self, cfg: &GuardConfig, late_ns: u64) {
        self.window[self.next] = late_ns.min(u64::from(u32::MAX)) as u32;
        self.next = (self.next + 1) % WINDOW;
        self.filled = (self.filled + 1).min(WINDOW);
        self.since += 1;
        if self.since >= EVERY {
            self.since = 0;
            let mut w = self.window;
            let v = &mut w[..self.filled];
            let i = ((v.len() - 1) as f64 * cfg.quantile).round() as usize;
            let (_, q, _) = v.select_nth_unstable(i);
            self.guard_ns = (u64::from(*q) + cfg.margin_ns).clamp(cfg.min_ns, cfg.max_ns);
        }
    }

    /// Sleeps until `guard` before `slot_ns`, then spins to `slot_ns`, and learns from the
    /// wake-up. With `until` the spin also ends early when it returns true (the controller
    /// polls its link in it).
    pub fn wait<C: Clock>(
        &mut self,
        cfg: &GuardConfig,
        clock: &mut C,
        slot_ns: u64,
        mut until: impl FnMut() -> bool,
    ) -> Waited {
        let target = slot_ns.saturating_sub(self.guard_ns);
        let mut wake_late_ns = 0;
        let slept = clock.now() < target;
        if slept {
            clock.sleep_until(target);
            wake_late_ns = clock.now().saturating_sub(target);
            self.observe(cfg, wake_late_ns);
        }
        let woke = clock.now();
        let mut now = woke;
        while now < slot_ns {
            if until() {
                break;
            }
            clock.relax();
            now = clock.now();
        }
        Waited {
            wake_late_ns,
            slept,
            late_ns: now.saturating_sub(slot_ns),
            at_ns: now,
            spun_ns: now - woke,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_guard_follows_a_high_percentile_within_its_bounds() {
        let cfg = GuardConfig::new(5_000, 200_000, 5_000, 0.99).unwrap();
        let mut g = Guard::new(&cfg);
        assert_eq!(g.guard_ns(), 200_000);
        // 256 wake-ups: 250 at 20 µs, 6 at 90 µs: the 99th percentile is 90 µs.
        for i in 0..256 {
            g.observe(&cfg, if i % 43 == 0 { 90_000 } else { 20_000 });
        }
        assert_eq!(g.guard_ns(), 95_000);
        // Quiet wake-ups bring it down to the floor plus the margin...
        for _ in 0..256 {
            g.observe(&cfg, 1_000);
        }
        assert_eq!(g.guard_ns(), 6_000);
        // ...and a storm cannot push it past the bound.
        for _ in 0..256 {
            g.observe(&cfg, 5_000_000);
        }
        assert_eq!(g.guard_ns(), 200_000);
    }

    #[test]
    fn bad_guards_are_refused() {
        assert!(GuardConfig::new(10, 5, 0, 0.99).is_err());
        assert!(GuardConfig::new(1, 5, 0, 0.2).is_err());
        assert!(GuardConfig::new(1, 5, 0, f64::NAN).is_err());
    }
}
