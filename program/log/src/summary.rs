//! The figures of a run, computed row by row in bounded memory.
use crate::{axis_names, EstimateRow, Log, Row, SafetyReport};
use armloop_controller::Flags;
use armloop_plant::Status;
use serde::Serialize;
use std::collections::VecDeque;

/// Step-response figures of one error signal.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct AxisSummary {
    /// e at t = 0, m (for `norm`: |e(0)|).
    pub initial: f64,
    /// Peak excursion opposite to the initial error, m: max of −sign(e0)·e (for `norm`: of
    /// −e·e0/|e0|); 0 when the error never crosses to the other side.
    pub overshoot: f64,
    /// When the overshoot peak occurs, s (None without overshoot).
    pub overshoot_time: Option<f64>,
    /// First time after which |e| stays within 2 % of |e(0)| (norm of the vector error), s;
    /// None if it has not settled by the end of the run.
    pub settling_time: Option<f64>,
    /// RMS of e over the last second of the run, m.
    pub rms_last_second: f64,
    /// Largest |e| over the run, m.
    pub max_abs: f64,
}

/// The figures of a run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// "ok", or "diverged at t = …: reason".
    pub status: String,
    /// Whether the run completed.
    pub ok: bool,
    /// Simulated time covered by the records, s.
    pub duration: f64,
    /// Error along each task axis, named as [`axis_names`] names them.
    pub axes: Vec<(String, AxisSummary)>,
    /// The position error as a vector (for a pose: its position part), m.
    pub norm: AxisSummary,
    /// For a pose task: the orientation error angle, rad.
    pub orientation: Option<AxisSummary>,
    /// Largest |τ| per joint, N·m.
    pub max_abs_tau: Vec<f64>,
    /// Torque noise: the RMS over the joints of the applied torque's change per tick, over
    /// the last second, N·m (what the motors feel of sensor noise and of a ringing loop).
    #[serde(default)]
    pub tau_noise: f64,
    /// Ticks with each controller and safety flag.
    pub flagged_ticks: FlagCounts,
    /// The first safe stop, if there was one: when, why and how far the arm went after it.
    pub safe_stop: Option<SafeStopSummary>,
    /// The safety layer's counters.
    pub safety: Option<SafetyReport>,
    /// Why the run stopped before its end, if it was interrupted (a signal).
    pub interrupted: Option<String>,
    /// Ticks the loop ran but could not log (its log ring was full): missing from log.csv
    /// (their `k` are absent) and from this summary's statistics.
    #[serde(default)]
    pub log_drops: u64,
    /// What the online estimator did, where the rows carried its reports.
    pub estimate: Option<EstimateSummary>,
    /// The first tick whose position error exceeded the tracking bound, if one did.
    pub off_track: Option<OffTrack>,
    /// Whether the torque rang over the last second: held at the safety layer's rate limit on
    /// more than half its ticks while changing a tick by more than [`RINGING_RATIO`] of its
    /// own RMS. Such a run is not ok.
    #[serde(default)]
    pub ringing: Option<Ringing>,
}

/// Where a run left its tracking bound ([`TrackingBound`]).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct OffTrack {
    /// When, s.
    pub t: f64,
    /// The position error then, m.
    pub error: f64,
    /// The bound, m.
    pub bound: f64,
}

/// A torque that changes each tick by a large part of itself: a loop ringing at the rate
/// limit, which the divergence reflex does not always see (docs/sensors.md).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Ringing {
    /// RMS of Δτ per tick over the last second, N·m.
    pub tau_noise: f64,
    /// RMS of τ over the last second, N·m.
    pub tau_rms: f64,
    /// Share of the last second's ticks the safety layer held to the rate limit.
    pub rate_limited: f64,
}

/// A run rings when, over its last second, the safety layer held its torque to the rate limit
/// on more than half the ticks and the torque noise exceeded this share of the torque's RMS: a
/// loop oscillating as fast as the motors are let follow. Healthy runs are rate-limited only
/// while a large start error is taken up; the ringing runs of the delayed k-λ maps
/// (docs/sensors.md) are rate-limited on nearly every tick, with a torque noise of 80–90 % of
/// the torque's RMS.
pub const RINGING_RATIO: f64 = 0.3;

/// The online estimator over a run.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct EstimateSummary {
    /// The first tick whose step used the estimate (flag `ADAPTED`), s; None: none did.
    pub adapted_from: Option<f64>,
    /// Ticks whose step used it.
    pub adapted_ticks: u64,
    /// The last report.
    pub last: EstimateRow,
    /// The mean λ over the last second.
    pub lambda_last_second: f64,
}

/// The first safe stop of a run.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct SafeStopSummary {
    /// When it began, s.
    pub t: f64,
    /// Why, if the run ended in it (a stop for misses that re-armed has none).
    pub cause: Option<&'static str>,
    /// Largest distance of the tip's position from where it was when the stop began, while
    /// the stop held, m.
    pub moved_m: f64,
    /// Largest joint excursion from where the stop began, while it held, rad (or m).
    pub moved_joint: f64,
    /// Largest distance of the tip from where it was at t = 0 up to the end of the run, m.
    pub moved_from_start_m: f64,
}

/// How many ticks carried each flag.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct FlagCounts {
    /// Ĵ damped near a singularity.
    pub singular: u64,
    /// Torque clipped (by the controller or the safety layer).
    pub saturated: u64,
    /// Fallback output after a non-finite input or output.
    pub fallback: u64,
    /// The safety layer's rate limit changed the torque.
    pub rate_limited: u64,
    /// The safety layer rejected the command.
    pub rejected: u64,
    /// No acceptable command: the last torque was held.
    pub held: u64,
    /// The safe stop held the arm.
    pub safe_stop: u64,
    /// The reference was paused for the plant's safe stop.
    pub paused: u64,
}

/// Settling band: 2 % of the initial error norm, or 1 mm when the run starts on the reference.
fn band(e0: f64) -> f64 {
    if e0 > 0.0 {
        0.02 * e0
    } else {
        1e-3
    }
}

/// The figures of one error signal, accumulated sample by sample in bounded memory (the
/// last second of samples for the RMS).
#[derive(Clone, Debug)]
struct AxisAcc {
    band: f64,
    sign: f64,
    initial: Option<f64>,
    overshoot: f64,
    overshoot_time: Option<f64>,
    ever_out: bool,
    last_out: bool,
    settle: Option<f64>,
    max_abs: f64,
    tail: VecDeque<(f64, f64)>,
}

impl AxisAcc {
    /// `signed_ref`: the sign of the initial error that an overshoot is measured against (0:
    /// no overshoot); `band`: the settling band.
    fn new(signed_ref: f64, band: f64) -> Self {
        Self {
            band,
            sign: if signed_ref != 0.0 {
                signed_ref.signum()
            } else {
                0.0
            },
            initial: None,
            overshoot: 0.0,
            overshoot_time: None,
            ever_out: false,
            last_out: false,
            settle: None,
            max_abs: 0.0,
            tail: VecDeque::new(),
        }
    }

    fn push(&mut self, t: f64, e: f64) {
        self.initial.get_or_insert(e);
        if self.sign != 0.0 {
            let opp = -e * self.sign;
            if opp > self.overshoot {
                self.overshoot = opp;
                self.overshoot_time = Some(t);
            }
        }
        if e.abs() > self.band {
            self.ever_out = true;
            self.last_out = true;
            self.settle = None;
        } else if self.last_out {
            self.last_out = false;
            self.settle = Some(t);
        }
        self.max_abs = self.max_abs.max(e.abs());
        self.tail.push_back((t, e));
        while self.tail.front().is_some_and(|(t0, _)| *t0 < t - 1.0) {
            self.tail.pop_front();
        }
    }

    fn finish(&self) -> AxisSummary {
        let settling_time = if !self.ever_out {
            Some(0.0)
        } else if self.last_out {
            None
        } else {
            self.settle
        };
        let rms = if self.tail.is_empty() {
            0.0
        } else {
            (self.tail.iter().map(|(_, v)| v * v).sum::<f64>() / self.tail.len() as f64).sqrt()
        };
        AxisSummary {
            initial: self.initial.unwrap_or(0.0),
            overshoot: self.overshoot,
            overshoot_time: self.overshoot_time,
            settling_time,
            rms_last_second: rms,
            max_abs: self.max_abs,
        }
    }
}

/// The accumulators that need the first row.
#[derive(Clone, Debug)]
struct Started {
    e0: Vec<f64>,
    n0: f64,
    x0: Vec<f64>,
    norm: AxisAcc,
    norm_abs: AxisAcc,
    orientation: Option<AxisAcc>,
    axes: Vec<AxisAcc>,
}

/// The first safe stop, as it unfolds.
#[derive(Clone, Debug)]
struct StopAcc {
    t: f64,
    x: Vec<f64>,
    q: Vec<f64>,
    moved_m: f64,
    moved_joint: f64,
    holding: bool,
}

/// How far the arm may stray from the reference before a run is not "ok": the position
/// error's norm may never exceed the bound (a scenario's `[tracking] max_error`, or twice the
/// initial error plus a margin of a tenth of the arm's reach).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingBound {
    /// A fixed bound, m.
    pub max_error: Option<f64>,
    /// Added to twice the initial error when there is no fixed bound, m.
    pub margin: f64,
}

impl TrackingBound {
    /// The bound for a run whose initial position error is `e0`, m.
    pub fn resolve(&self, e0: f64) -> f64 {
        self.max_error.unwrap_or(2.0 * e0 + self.margin)
    }
}

/// A run's [`Summary`], accumulated row by row in bounded memory: what [`summarize`] computes
/// from a whole [`Log`], and what a log streamed to disk keeps instead of its rows.
#[derive(Clone, Debug)]
pub struct Summarizer {
    n: usize,
    d: usize,
    bound: Option<TrackingBound>,
    /// The first row beyond the bound: (t, |e|, the bound).
    exceeded: Option<(f64, f64, f64)>,
    started: Option<Started>,
    last_t: f64,
    max_abs_tau: Vec<f64>,
    /// The last row's τ, and (t, Σ Δτ², Σ τ², rate-limited) of each row over the last second.
    last_tau: Option<Vec<f64>>,
    tau_steps: VecDeque<(f64, f64, f64, bool)>,
    flags: FlagCounts,
    stop: Option<StopAcc>,
    moved_from_start: f64,
    estimate: Option<EstimateAcc>,
}

#[derive(Clone, Debug)]
struct EstimateAcc {
    adapted_from: Option<f64>,
    adapted_ticks: u64,
    last: EstimateRow,
    lambdas: VecDeque<(f64, f64)>,
}

fn distance(a: &[f64], b: &[f64], n: usize) -> f64 {
    a.iter()
        .zip(b)
        .take(n)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

impl Summarizer {
    /// For an arm of `n` joints and a task of `d` dimensions.
    pub fn new(n: usize, d: usize) -> Self {
        Self {
            n,
            d,
            bound: None,
            exceeded: None,
            started: None,
            last_t: 0.0,
            max_abs_tau: vec![0.0; n],
            last_tau: None,
            tau_steps: VecDeque::new(),
            flags: FlagCounts::default(),
            stop: None,
            moved_from_start: 0.0,
            estimate: None,
        }
    }

    /// With a tracking bound: a run whose position error exceeds it is not ok.
    pub fn with_bound(mut self, bound: TrackingBound) -> Self {
        self.bound = Some(bound);
        self
    }

    /// Takes one row.
    pub fn push(&mut self, r: &Row) {
        let p = self.d.min(3);
        let st = self.started.get_or_insert_with(|| {
            let e0 = r.e.clone();
            let n0 = e0.iter().take(p).map(|v| v * v).sum::<f64>().sqrt();
            let b = band(n0);
            let o0 = r.orientation_error();
            Started {
                n0,
                x0: r.x.clone(),
                norm: AxisAcc::new(if n0 > 0.0 { 1.0 } else { 0.0 }, b),
                norm_abs: AxisAcc::new(0.0, b),
                orientation: (r.e.len() == 6)
                    .then(|| AxisAcc::new(0.0, if o0 > 0.0 { 0.02 * o0 } else { 1e-3 })),
                axes: e0.iter().map(|e| AxisAcc::new(*e, b)).collect(),
                e0,
            }
        });
        let en = r.position_error();
        if let (Some(b), None) = (&self.bound, &self.exceeded) {
            let limit = b.resolve(st.n0);
            // NaN is beyond any bound.
            if en.is_nan() || en > limit {
                self.exceeded = Some((r.t, en, limit));
            }
        }
        // Along the initial error direction: the vector analogue of a signed error.
        let ep = if st.n0 > 0.0 {
            r.e.iter()
                .zip(&st.e0)
                .take(p)
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / st.n0
        } else {
            en
        };
        st.norm.push(r.t, ep);
        st.norm_abs.push(r.t, en);
        if let Some(o) = &mut st.orientation {
            o.push(r.t, r.orientation_error());
        }
        for (acc, e) in st.axes.iter_mut().zip(&r.e) {
            acc.push(r.t, *e);
        }
        self.moved_from_start = self.moved_from_start.max(distance(&r.x, &st.x0, p));
        self.last_t = r.t;
        for (m, tau) in self.max_abs_tau.iter_mut().zip(r.tau.iter()) {
            *m = m.max(tau.abs());
        }
        if let Some(last) = &self.last_tau {
            let sq = last
                .iter()
                .zip(&r.tau)
                .map(|(a, b)| (b - a) * (b - a))
                .sum::<f64>();
            let tau_sq = r.tau.iter().map(|t| t * t).sum::<f64>();
            let limited = Flags(r.flags).contains(Flags::RATE_LIMITED);
            self.tau_steps.push_back((r.t, sq, tau_sq, limited));
            while self
                .tau_steps
                .front()
                .is_some_and(|(t, ..)| *t < r.t - 1.0 + 1e-9)
            {
                self.tau_steps.pop_front();
            }
        }
        self.last_tau = Some(r.tau.clone());
        let has = |f: Flags| Flags(r.flags).contains(f);
        let flags = &mut self.flags;
        flags.singular += u64::from(has(Flags::SINGULAR));
        flags.saturated += u64::from(has(Flags::SATURATED));
        flags.fallback += u64::from(has(Flags::FALLBACK));
        flags.rate_limited += u64::from(has(Flags::RATE_LIMITED));
        flags.rejected += u64::from(has(Flags::REJECTED));
        flags.held += u64::from(has(Flags::HELD));
        flags.safe_stop += u64::from(has(Flags::SAFE_STOP));
        flags.paused += u64::from(has(Flags::PAUSED));
        if let Some(e) = &r.estimate {
            let acc = self.estimate.get_or_insert_with(|| EstimateAcc {
                adapted_from: None,
                adapted_ticks: 0,
                last: *e,
                lambdas: VecDeque::new(),
            });
            acc.last = *e;
            if has(Flags::ADAPTED) {
                acc.adapted_from.get_or_insert(r.t);
                acc.adapted_ticks += 1;
            }
            acc.lambdas.push_back((r.t, e.lambda));
            while acc.lambdas.front().is_some_and(|(t, _)| *t < r.t - 1.0) {
                acc.lambdas.pop_front();
            }
        }
        let stopped = has(Flags::SAFE_STOP);
        match &mut self.stop {
            None if stopped => {
                self.stop = Some(StopAcc {
                    t: r.t,
                    x: r.x.clone(),
                    q: r.q.clone(),
                    moved_m: 0.0,
                    moved_joint: 0.0,
                    holding: true,
                })
            }
            Some(s) if s.holding && stopped => {
                s.moved_m = s.moved_m.max(distance(&r.x, &s.x, p));
                s.moved_joint =
                    r.q.iter()
                        .zip(&s.q)
                        .map(|(a, b)| (a - b).abs())
                        .fold(s.moved_joint, f64::max);
            }
            Some(s) if s.holding => s.holding = false,
            _ => {}
        }
    }

    /// The summary of the rows taken, for a run that ended with `status`.
    pub fn finish(&self, name: &str, status: Status, safety: Option<SafetyReport>) -> Summary {
        let empty = || AxisAcc::new(0.0, 1e-3);
        let (mut norm, ns, orientation, axes) = match &self.started {
            Some(st) => (
                st.norm.finish(),
                st.norm_abs.finish(),
                st.orientation.as_ref().map(AxisAcc::finish),
                st.axes.iter().map(AxisAcc::finish).collect::<Vec<_>>(),
            ),
            None => (
                empty().finish(),
                empty().finish(),
                (self.d == 6).then(|| empty().finish()),
                vec![empty().finish(); self.d],
            ),
        };
        norm.initial = self.started.as_ref().map_or(0.0, |s| s.n0);
        norm.settling_time = ns.settling_time;
        norm.rms_last_second = ns.rms_last_second;
        norm.max_abs = ns.max_abs;
        let safe_stop = self.stop.as_ref().map(|s| SafeStopSummary {
            t: s.t,
            cause: safety.and_then(|s| s.stopped_by),
            moved_m: s.moved_m,
            moved_joint: s.moved_joint,
            moved_from_start_m: self.moved_from_start,
        });
        let samples = (self.tau_steps.len() * self.n).max(1) as f64;
        let tau_noise = (self.tau_steps.iter().map(|(_, sq, ..)| sq).sum::<f64>() / samples).sqrt();
        let tau_rms = (self.tau_steps.iter().map(|(_, _, t, _)| t).sum::<f64>() / samples).sqrt();
        let rate_limited = self.tau_steps.iter().filter(|(.., l)| *l).count() as f64
            / self.tau_steps.len().max(1) as f64;
        let ringing =
            (rate_limited > 0.5 && tau_noise > RINGING_RATIO * tau_rms).then_some(Ringing {
                tau_noise,
                tau_rms,
                rate_limited,
            });
        let (status, ok) = match (status, &safe_stop) {
            (Status::Diverged(d), _) => (d.to_string(), false),
            (Status::Ok, Some(s)) if s.cause.is_some() => (
                format!(
                    "safe stop at t = {:.3} s: {}",
                    s.t,
                    s.cause.unwrap_or_default()
                ),
                false,
            ),
            (Status::Ok, _) => match self.exceeded {
                Some((t, e, b)) => (
                    format!(
                        "off track at t = {t:.3} s: the position error {e:.4} m exceeds the \
                         bound {b:.4} m (tracking.max_error)"
                    ),
                    false,
                ),
                None => match &ringing {
                    Some(r) => (
                        format!(
                            "ringing: over the last second the torque changed by {:.3} N·m a \
                             tick, {:.0} % of its RMS, held to the rate limit on {:.0} % of the ticks",
                            r.tau_noise,
                            100.0 * r.tau_noise / r.tau_rms.max(f64::MIN_POSITIVE),
                            100.0 * r.rate_limited
                        ),
                        false,
                    ),
                    None => ("ok".to_string(), true),
                },
            },
        };
        Summary {
            name: name.into(),
            status,
            ok,
            duration: self.last_t,
            axes: axis_names(self.d)
                .iter()
                .map(|n| n.to_string())
                .zip(axes)
                .collect(),
            norm,
            orientation,
            max_abs_tau: self.max_abs_tau.clone(),
            tau_noise,
            flagged_ticks: self.flags,
            safe_stop,
            safety,
            interrupted: None,
            log_drops: 0,
            ringing,
            off_track: self
                .exceeded
                .map(|(t, error, bound)| OffTrack { t, error, bound }),
            estimate: self.estimate.as_ref().map(|e| EstimateSummary {
                adapted_from: e.adapted_from,
                adapted_ticks: e.adapted_ticks,
                last: e.last,
                lambda_last_second: e.lambdas.iter().map(|(_, l)| l).sum::<f64>()
                    / e.lambdas.len().max(1) as f64,
            }),
        }
    }

    /// Joints.
    pub fn joints(&self) -> usize {
        self.n
    }
}

/// Computes the summary of a run.
pub fn summarize(name: &str, run: &Log) -> Summary {
    let mut s = Summarizer::new(run.n, run.d);
    run.rows.iter().for_each(|r| s.push(r));
    s.finish(name, run.status, run.safety)
}
