//! The kernel's floor: bare periodic wake-up lateness, like cyclictest, measured under the
//! settings it is given (the loop's own: timer slack, scheduler, CPU), so that it judges the
//! loop under the same conditions.
//!
//! A loop of two processes on two CPUs needs both to be on time in each period: [`floor_on`]
//! runs one bare sleeper per loop thread, each on its CPU with its settings, on one shared
//! grid of slots, and judges each slot by the later of the two wake-ups. On this VM the CPUs
//! stall independently, so a one-CPU floor undercounts what a two-CPU loop meets by about
//! half.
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
    /// The settings it ran under, as the kernel reported them back (`timer slack 1 ns,
    /// SCHED_OTHER, CPU 0`; one per sleeper, joined by ` + `).
    pub settings: String,
    /// Each sleeper's own lateness (one per CPU); `lateness` is the later of them per slot.
    pub per_thread: Vec<Percentiles>,
    /// The timer slack the thread had, ns, read back from the kernel.
    pub timer_slack_ns: u64,
    /// Warnings from real-time settings that were not permitted.
    pub warnings: Vec<String>,
    /// Histogram buckets (µs upper bound, count).
    pub buckets: Vec<(f64, u64)>,
}

/// Why a floor measurement failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum FloorError {
    /// A real-time setting refused under `strict`.
    Setting(os::SettingError),
    /// A sleeper thread panicked.
    Panicked,
}

impl std::fmt::Display for FloorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Setting(e) => write!(f, "{e}"),
            Self::Panicked => write!(f, "a floor thread panicked"),
        }
    }
}

impl std::error::Error for FloorError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Setting(e) => Some(e),
            Self::Panicked => None,
        }
    }
}

/// One sleeper's lateness per slot, its warnings and its timer slack.
type Sleeper = (Vec<u64>, Vec<String>, u64, String);

/// Measures periodic wake-up lateness for `seconds` at `period_ns` on the calling thread,
/// after applying `rt` to it; stops early on SIGINT/SIGTERM ([`os::stop_requested`]).
pub fn floor(
    period_ns: u64,
    seconds: f64,
    threshold_ns: u64,
    rt: &RtOptions,
) -> Result<FloorReport, FloorError> {
    floor_on(&[*rt], period_ns, seconds, threshold_ns)
}

/// One bare sleeper per entry of `threads` (each a thread of its own with those settings), on
/// one grid of slots; each slot is judged by its latest wake-up.
pub fn floor_on(
    threads: &[RtOptions],
    period_ns: u64,
    seconds: f64,
    threshold_ns: u64,
) -> Result<FloorReport, FloorError> {
    let period_ns = period_ns.max(1);
    let n = (seconds * 1e9 / period_ns as f64) as usize;
    let start = now_ns() + 20_000_000;
    let runs: Vec<Result<Sleeper, FloorError>> = std::thread::scope(|s| {
        let handles: Vec<_> = threads
            .iter()
            .map(|rt| {
                s.spawn(move || {
                    let warnings = os::apply(rt).map_err(FloorError::Setting)?;
                    let slack = os::timer_slack();
                    let applied = os::applied();
                    // u64::MAX marks a slot overslept by a wake-up later than a whole period:
                    // skipped, as the loop skips it (it is not a tick, so not a miss).
                    let mut late = vec![u64::MAX; n];
                    let mut k = 0;
                    while k < n {
                        if os::stop_requested() {
                            break;
                        }
                        let slot = start + k as u64 * period_ns;
                        sleep_until(slot);
                        let l = now_ns().saturating_sub(slot);
                        late[k] = l;
                        k += 1 + (l / period_ns) as usize;
                    }
                    Ok((late, warnings, slack, applied))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or(Err(FloorError::Panicked)))
            .collect()
    });
    let mut per = Vec::new();
    let mut warnings = Vec::new();
    let mut worst = vec![0u64; n];
    let mut slack = 0;
    let mut settings = Vec::new();
    for r in runs {
        let (late, w, s, a) = r?;
        settings.push(a);
        let mut h = Latency::default();
        for (k, l) in late.iter().enumerate() {
            if *l != u64::MAX {
                h.record(*l);
            }
            worst[k] = worst[k].max(*l);
        }
        per.push(h.percentiles());
        warnings.extend(w);
        slack = slack.max(s);
    }
    // A slot either sleeper skipped is not judged (the loop skips it too).
    let mut h = Latency::default();
    let mut judged = 0;
    for l in worst.iter().filter(|l| **l != u64::MAX) {
        h.record(*l);
        judged += 1;
    }
    Ok(FloorReport {
        period_us: period_ns as f64 / 1e3,
        wakeups: judged,
        lateness: h.percentiles(),
        over_threshold: h.fraction_above(threshold_ns),
        threshold_us: threshold_ns as f64 / 1e3,
        over_1ms: h.fraction_above(1_000_000),
        settings: settings.join(" + "),
        per_thread: per,
        timer_slack_ns: slack,
        warnings,
        buckets: h.buckets(),
    })
}
