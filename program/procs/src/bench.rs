//! `armloop bench ipc`: the real loop (`armloop run`: plant and controller processes on the
//! engine) over every transport and wait, in one run with the same pinning and settings; and
//! `armloop bench rate`: the loop's miss rate against the floor from 1 to 20 kHz, with the
//! default wait and with `poll`, each beside a floor taken under the same settings.
use crate::controller::Wait;
use crate::launcher::{self, RunOptions};
use crate::ProcError;
use armloop_ipc::socket::Transport;
use armloop_rt::timing::Percentiles;
use armloop_scenario::Scenario;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The progress of a benchmark of `steps` runs: a bar on stderr, hidden when stderr is not a
/// terminal (indicatif's stderr target), so that logs and pipes get only the table; cleared
/// when dropped, on an error too. It moves only between runs (no steady tick): no thread of
/// ours wakes while the loops are measured. The plant's and controller's own lines, which they
/// print on the shared terminal, scroll up the bar as it stood; it is drawn again below them.
fn progress(steps: u64, what: &'static str) -> ProgressBar {
    let style = ProgressStyle::with_template(
        "{prefix} {bar:30} {pos}/{len} runs, {elapsed} (ETA {eta}): {msg}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    ProgressBar::new(steps).with_style(style).with_prefix(what)
}

/// The real-time settings of a benchmark.
#[derive(Clone, Copy, Debug, Default)]
pub struct BenchSettings {
    /// SCHED_FIFO priority of both loops.
    pub fifo_priority: Option<i32>,
    /// mlockall in both processes.
    pub mlockall: bool,
}

impl BenchSettings {
    fn run_options(&self, wait: Wait, transport: Transport, floor: bool) -> RunOptions {
        RunOptions {
            wait,
            fifo_priority: self.fifo_priority,
            mlockall: self.mlockall,
            pin: true,
            strict: false,
            floor,
            default_slack: false,
            transport,
        }
    }

    /// `plain` or `SCHED_FIFO 80 + mlockall`.
    pub fn describe(&self) -> String {
        match (self.fifo_priority, self.mlockall) {
            (None, false) => "plain (SCHED_OTHER, timer slack 1 ns)".into(),
            (Some(p), true) => format!("SCHED_FIFO {p} + mlockall, timer slack 1 ns"),
            (Some(p), false) => format!("SCHED_FIFO {p}, timer slack 1 ns"),
            (None, true) => "mlockall, timer slack 1 ns".into(),
        }
    }
}

/// One row of the comparison.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchRow {
    /// Transport and wait strategy.
    pub transport: String,
    /// Round trip, state sent to command received.
    pub round_trip: Percentiles,
    /// The plant's send lateness after the slot.
    pub send_lateness: Percentiles,
    /// Ticks whose command missed the deadline.
    pub misses: u64,
    /// Ticks run.
    pub ticks: u64,
    /// CPU time of the controller process per second of run.
    pub answer_cpu: f64,
    /// CPU time of the plant process per second of run.
    pub plant_cpu: f64,
}

fn scenario_file(sc: &Scenario, dir: &Path) -> Result<std::path::PathBuf, ProcError> {
    std::fs::create_dir_all(dir).map_err(ProcError::io(dir.display()))?;
    let path = dir.join("scenario.toml");
    sc.write_recorded(dir)?;
    Ok(path)
}

/// Runs the loop over each transport and wait for `seconds` at the scenario's rate.
pub fn bench_ipc(
    sc: &Scenario,
    seconds: f64,
    settings: BenchSettings,
    out: &Path,
) -> Result<Vec<BenchRow>, ProcError> {
    let mut sc = sc.clone();
    sc.duration = seconds;
    let path = scenario_file(&sc, out)?;
    let mut rows = Vec::new();
    const TRANSPORTS: [Transport; 3] = [Transport::Iceoryx2, Transport::Udp, Transport::Unix];
    const WAITS: [Wait; 3] = [Wait::Poll, Wait::Hybrid, Wait::Event];
    let bar = progress((TRANSPORTS.len() * WAITS.len()) as u64, "bench ipc");
    for transport in TRANSPORTS {
        for wait in WAITS {
            let name = format!("{transport:?} {wait:?}").to_lowercase();
            bar.set_message(name.clone());
            let r = launcher::run(
                &path,
                &sc,
                &settings.run_options(wait, transport, false),
                &out.join(name.replace(' ', "-")),
            )?;
            rows.push(BenchRow {
                transport: name,
                round_trip: r.plant.round_trip,
                send_lateness: r.plant.send_lateness,
                misses: r.plant.counts.misses,
                ticks: r.plant.counts.ticks,
                answer_cpu: r.controller.cpu_share,
                plant_cpu: r.plant.cpu_share,
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(rows)
}

/// The comparison as a markdown table, each row's ratio to UDP with the same wait.
pub fn format_ipc(rows: &[BenchRow]) -> String {
    let find = |name: &str| {
        rows.iter()
            .find(|r| r.transport == name)
            .map(|r| r.round_trip)
    };
    let mut s = String::from(
        "| transport, controller's wait | ticks | p50 µs | p90 µs | p99 µs | p99.9 µs | max µs | p50 / UDP | p99 / UDP | misses | send lateness p50 µs | controller CPU | plant CPU |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let p = &r.round_trip;
        let wait = r.transport.rsplit(' ').next().unwrap_or("");
        let udp = find(&format!("udp {wait}"));
        let (a, b) = udp.map_or((f64::NAN, f64::NAN), |u| (p.p50 / u.p50, p.p99 / u.p99));
        s.push_str(&format!(
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {} | {:.1} | {:.1} % | {:.1} % |\n",
            r.transport,
            r.ticks,
            p.p50,
            p.p90,
            p.p99,
            p.p99_9,
            p.max,
            a,
            b,
            r.misses,
            r.send_lateness.p50,
            100.0 * r.answer_cpu,
            100.0 * r.plant_cpu
        ));
    }
    s
}

/// One rate and wait of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct RateRow {
    /// Control rate, Hz.
    pub hz: f64,
    /// The controller's wait.
    pub wait: Wait,
    /// Ticks run.
    pub ticks: u64,
    /// Loop miss rate.
    pub miss_rate: f64,
    /// The floor's share of slots with a bare wake-up later than the deadline.
    pub floor_rate: f64,
    /// miss_rate / floor_rate.
    pub ratio: Option<f64>,
    /// Round-trip p50 and p99, µs.
    pub round_trip_p50_p99: [f64; 2],
    /// The plant's send lateness p50 and p99, µs.
    pub send_p50_p99: [f64; 2],
    /// CPU share of the plant and the controller.
    pub cpu: [f64; 2],
}

/// Sweeps 1, 2, 5, 10 and 20 kHz with the default (`hybrid`) wait and with `poll`, each run
/// with a floor taken just before it under the same settings.
pub fn bench_rate(
    sc: &Scenario,
    seconds: f64,
    settings: BenchSettings,
    out: &Path,
) -> Result<Vec<RateRow>, ProcError> {
    let mut rows = Vec::new();
    const RATES: [f64; 5] = [1000.0, 2000.0, 5000.0, 10000.0, 20000.0];
    const WAITS: [Wait; 2] = [Wait::Hybrid, Wait::Poll];
    let bar = progress((RATES.len() * WAITS.len()) as u64, "bench rate");
    for hz in RATES {
        for wait in WAITS {
            bar.set_message(format!("{:.0} kHz {wait:?}", hz / 1e3).to_lowercase());
            let mut s = sc.clone();
            s.duration = seconds;
            s.rates.control_hz = hz;
            s.rates.substeps = ((10_000.0 / hz) as u32).max(1);
            let dir = out.join(format!("rate-{hz}-{wait:?}").to_lowercase());
            let path = scenario_file(&s, &dir)?;
            let r = launcher::run(
                &path,
                &s,
                &settings.run_options(wait, Transport::Iceoryx2, true),
                &dir,
            )?;
            let floor_rate = r.floor.as_ref().map_or(0.0, |f| f.over_threshold);
            rows.push(RateRow {
                hz,
                wait,
                ticks: r.plant.counts.ticks,
                miss_rate: r.plant.miss_rate,
                floor_rate,
                ratio: r.miss_ratio_to_floor,
                round_trip_p50_p99: [r.plant.round_trip.p50, r.plant.round_trip.p99],
                send_p50_p99: [r.plant.send_lateness.p50, r.plant.send_lateness.p99],
                cpu: [r.plant.cpu_share, r.controller.cpu_share],
            });
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(rows)
}

/// The sweep as a markdown table.
pub fn format_rate(rows: &[RateRow]) -> String {
    let mut s = String::from(
        "| rate | wait | ticks | loop miss rate | floor (slots with a wake-up past the deadline) | ratio | round trip p50 / p99 µs | send lateness p50 / p99 µs | CPU plant / controller |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {:.0} kHz | {:?} | {} | {:.3} % | {:.3} % | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.0} % / {:.0} % |\n",
            r.hz / 1e3,
            r.wait,
            r.ticks,
            100.0 * r.miss_rate,
            100.0 * r.floor_rate,
            r.ratio.map_or("n/a".into(), |x| format!("{x:.2}")),
            r.round_trip_p50_p99[0],
            r.round_trip_p50_p99[1],
            r.send_p50_p99[0],
            r.send_p50_p99[1],
            100.0 * r.cpu[0],
            100.0 * r.cpu[1]
        ));
    }
    s
}
