//! Deadline statistics of the two-process loop, from preallocated HdrHistograms: recording a
//! value never allocates (values beyond the range saturate at its top, 10 s).
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// A latency histogram in ns, 1 ns to 10 s at 3 significant digits, allocated once.
#[derive(Clone, Debug)]
pub struct Latency(Histogram<u64>);

impl Default for Latency {
    fn default() -> Self {
        Self(Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("static bounds are valid"))
    }
}

/// Percentiles of one latency, µs.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Percentiles {
    /// Samples recorded.
    pub count: u64,
    /// Median, µs.
    pub p50: f64,
    /// µs.
    pub p90: f64,
    /// µs.
    pub p99: f64,
    /// µs.
    pub p99_9: f64,
    /// µs.
    pub p99_99: f64,
    /// Largest value, µs.
    pub max: f64,
}

impl Latency {
    /// Records one value, ns (no allocation).
    #[inline]
    pub fn record(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    /// The percentiles, µs.
    pub fn percentiles(&self) -> Percentiles {
        let h = &self.0;
        let q = |p: f64| h.value_at_quantile(p) as f64 / 1e3;
        Percentiles {
            count: h.len(),
            p50: q(0.5),
            p90: q(0.9),
            p99: q(0.99),
            p99_9: q(0.999),
            p99_99: q(0.9999),
            max: h.max() as f64 / 1e3,
        }
    }

    /// Fraction of values above `ns`.
    pub fn fraction_above(&self, ns: u64) -> f64 {
        let h = &self.0;
        if h.is_empty() {
            return 0.0;
        }
        let below = h.count_between(0, ns);
        (h.len() - below) as f64 / h.len() as f64
    }

    /// (upper bound µs, count) for every non-empty log bucket, for the histogram plot.
    pub fn buckets(&self) -> Vec<(f64, u64)> {
        self.0
            .iter_log(1000, 1.25)
            .filter(|v| v.count_since_last_iteration() > 0)
            .map(|v| {
                (
                    v.value_iterated_to() as f64 / 1e3,
                    v.count_since_last_iteration(),
                )
            })
            .collect()
    }
}

/// libfranka's `control_command_success_rate`: the share of on-time commands over the last 100
/// ticks, kept in a fixed ring.
#[derive(Clone, Debug)]
pub struct SuccessRate {
    ring: [bool; 100],
    filled: usize,
    next: usize,
    ok: usize,
    /// Lowest rate over the run, once the window first filled.
    pub min: f64,
}

impl Default for SuccessRate {
    fn default() -> Self {
        Self {
            ring: [false; 100],
            filled: 0,
            next: 0,
            ok: 0,
            min: 1.0,
        }
    }
}

impl SuccessRate {
    /// Adds one tick; returns the current rate.
    #[inline]
    pub fn push(&mut self, on_time: bool) -> f64 {
        if self.filled == self.ring.len() {
            self.ok -= usize::from(self.ring[self.next]);
        } else {
            self.filled += 1;
        }
        self.ring[self.next] = on_time;
        self.ok += usize::from(on_time);
        self.next = (self.next + 1) % self.ring.len();
        let rate = self.ok as f64 / self.filled as f64;
        if self.filled == self.ring.len() {
            self.min = self.min.min(rate);
        }
        rate
    }
}

/// Counters of the plant's deadline accounting.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Counts {
    /// Ticks run.
    pub ticks: u64,
    /// Commands that answered their tick before its deadline.
    pub on_time: u64,
    /// Ticks whose command missed the deadline (torque held).
    pub misses: u64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Commands that arrived after their deadline (counted and discarded).
    pub late_arrivals: u64,
    /// Periods skipped because a wake-up was later than a whole period.
    pub skipped_slots: u64,
    /// Times the safe stop was entered.
    pub safe_stops: u64,
    /// Ticks spent in the safe stop.
    pub safe_stop_ticks: u64,
    /// Times the loop was re-armed after a safe stop.
    pub rearms: u64,
    /// Log records dropped because the log queue was full.
    pub log_drops: u64,
    /// Commands not from this run's controller for this arm (another token, arm id, or a
    /// sequence number ahead of the tick): counted, never applied.
    pub foreign: u64,
}
