//! The kernel's floor: bare periodic wake-up lateness, like cyclictest, measured on the calling
//! thread under the settings it is given (the loop's own: timer slack, scheduler, CPU), so that
//! it judges the loop under the same conditions.
use crate::os::{self, now_ns, sleep_until, RtOptions};
use crate::timing::{Latency, Percentiles};
use serde::{Deserialize, Serialize};

/// What a floor measurement found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FloorReport {
    /// Period, µs.
    pub period_us: f64,
    /// Wake-ups measured.
    pub wakeups: u64,
    /// Lateness of each wake-up.
    pub lateness: Percentiles,
    /// Share of wake-ups later than the given threshold.
    pub over_threshold: f64,
    /// The threshold, µs (the loop's deadline when run for a loop).
    pub threshold_us: f64,
    /// Share of wake-ups more than 1 ms late.
    pub over_1ms: f64,
    /// The settings it ran under, as applied (`timer slack 1 ns, SCHED_OTHER, CPU 0`).
    pub settings: String,
    /// The timer slack the thread had, ns, read back from the kernel.
    pub timer_slack_ns: u64,
    /// Warnings from real-time settings that were not permitted.
    pub warnings: Vec<String>,
    /// Histogram buckets (µs upper bound, count).
    pub buckets: Vec<(f64, u64)>,
}

/// Measures periodic wake-up lateness for `seconds` at `period_ns` on the calling thread,
/// after applying `rt` to it; stops early on SIGINT/SIGTERM ([`os::stop_requested`]).
pub fn floor(
    period_ns: u64,
    seconds: f64,
    threshold_ns: u64,
    rt: &RtOptions,
) -> Result<FloorReport, String> {
    let warnings = os::apply(rt)?;
    let mut h = Latency::default();
    let n = (seconds * 1e9 / period_ns.max(1) as f64) as u64;
    let mut next = now_ns() + period_ns;
    let mut done = 0;
    for _ in 0..n {
        if os::stop_requested() {
            break;
        }
        sleep_until(next);
        let late = now_ns().saturating_sub(next);
        h.record(late);
        done += 1;
        next += period_ns;
        if late >= period_ns {
            next += (late / period_ns) * period_ns;
        }
    }
    Ok(FloorReport {
        period_us: period_ns as f64 / 1e3,
        wakeups: done,
        lateness: h.percentiles(),
        over_threshold: h.fraction_above(threshold_ns),
        threshold_us: threshold_ns as f64 / 1e3,
        over_1ms: h.fraction_above(1_000_000),
        settings: rt.describe(),
        timer_slack_ns: os::timer_slack(),
        warnings,
        buckets: h.buckets(),
    })
}
