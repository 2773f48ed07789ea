//! `armloop run`: spawns the plant and controller processes, pins them, reaps them and prints
//! the timing report; and `armloop floor`, the kernel's own wake-up lateness.
use super::controller_proc::{ControllerReport, WaitStrategy};
use super::plant_proc::PlantReport;
use crate::rt::{self, now_ns, sleep_until, RtOptions};
use crate::timing::{Latency, Percentiles};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// Settings of `armloop run`.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Controller wait strategy.
    pub wait: WaitStrategy,
    /// SCHED_FIFO priority for both loops.
    pub fifo_priority: Option<i32>,
    /// mlockall in both processes.
    pub mlockall: bool,
    /// Pin plant and controller to different CPUs where there are two.
    pub pin: bool,
    /// Make a refused real-time setting an error.
    pub strict: bool,
    /// Measure the kernel's floor beside the loop.
    pub floor: bool,
}

/// The kernel's floor: bare periodic wake-up lateness, like cyclictest.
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
    /// The threshold, µs (the loop's deadline when run beside it).
    pub threshold_us: f64,
    /// Share of wake-ups more than 1 ms late.
    pub over_1ms: f64,
    /// Warnings from real-time settings that were not permitted.
    pub warnings: Vec<String>,
    /// Histogram buckets (µs upper bound, count).
    pub buckets: Vec<(f64, u64)>,
}

/// Measures periodic wake-up lateness for `seconds` at `period_ns` on the calling thread.
pub fn floor(
    period_ns: u64,
    seconds: f64,
    threshold_ns: u64,
    rt_opts: &RtOptions,
) -> Result<FloorReport, String> {
    let warnings = rt::apply(rt_opts)?;
    let mut h = Latency::default();
    let n = (seconds * 1e9 / period_ns as f64) as u64;
    let mut next = now_ns() + period_ns;
    for _ in 0..n {
        if rt::stop_requested() {
            break;
        }
        sleep_until(next);
        let late = now_ns().saturating_sub(next);
        h.record(late);
        next += period_ns;
        if late >= period_ns {
            next += (late / period_ns) * period_ns;
        }
    }
    Ok(FloorReport {
        period_us: period_ns as f64 / 1e3,
        wakeups: n,
        lateness: h.percentiles(),
        over_threshold: h.fraction_above(threshold_ns),
        threshold_us: threshold_ns as f64 / 1e3,
        over_1ms: h.fraction_above(1_000_000),
        warnings,
        buckets: h.buckets(),
    })
}

/// What `armloop run` gathers.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunReport {
    /// The plant's timing.
    pub plant: PlantReport,
    /// The controller's report.
    pub controller: ControllerReport,
    /// The floor measured beside the loop, if asked.
    pub floor: Option<FloorReport>,
    /// Loop miss rate / floor's share of wake-ups past the deadline.
    pub miss_ratio_to_floor: Option<f64>,
    /// Exit codes of plant and controller.
    pub exit_codes: [i32; 2],
    /// How plant and controller ended ("exit 0", "killed by signal 9").
    pub children: [String; 2],
    /// Whether the launcher was interrupted (SIGINT or SIGTERM) and passed it on.
    pub interrupted: bool,
}

/// What `run.json` holds when a child wrote no report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunFailure {
    /// What happened, in one line.
    pub what_happened: String,
    /// How plant and controller ended.
    pub children: [String; 2],
    /// The plant's report, if it wrote one.
    pub plant: Option<PlantReport>,
    /// The controller's report, if it wrote one.
    pub controller: Option<ControllerReport>,
    /// Whether the launcher was interrupted and passed it on.
    pub interrupted: bool,
}

fn rt_args(o: &RunOptions, cpu: Option<usize>) -> Vec<String> {
    let mut a = Vec::new();
    if let Some(p) = o.fifo_priority {
        a.extend(["--fifo".to_string(), p.to_string()]);
    }
    if o.mlockall {
        a.push("--mlockall".into());
    }
    if o.strict {
        a.push("--strict".into());
    }
    if let Some(c) = cpu {
        a.extend(["--cpu".to_string(), c.to_string()]);
    }
    a
}

/// A service prefix no other run uses: the launcher's pid and the monotonic clock.
pub fn unique_prefix() -> String {
    format!("armloop/{}-{}", std::process::id(), now_ns())
}

fn spawn(args: &[String], token: u64) -> Result<Child, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    Command::new(exe)
        .args(args)
        .env(super::TOKEN_ENV, format!("{token:016x}"))
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| format!("spawn {}: {e}", args[0]))
}

/// Runs plant and controller as two processes on `scenario` and gathers their reports.
pub fn run(
    scenario: &Path,
    sc: &crate::Scenario,
    o: &RunOptions,
    out: &Path,
) -> Result<RunReport, String> {
    let removed = super::cleanup_dead_nodes();
    if removed > 0 {
        eprintln!("run: removed the resources of {removed} dead iceoryx2 node(s)");
    }
    let _lock = crate::output::OutputLock::acquire(out)?;
    // A report left by an earlier run in this directory must not pass for this run's.
    for stale in ["timing.json", "controller.json", "run.json", "summary.json"] {
        let _ = std::fs::remove_file(out.join(stale));
    }
    let prefix = unique_prefix();
    let token = super::new_run_token();
    let two = rt::cpus() >= 2 && o.pin;
    let (plant_cpu, ctl_cpu) = if two {
        (Some(0), Some(1))
    } else {
        (None, None)
    };
    let sc_path = scenario.to_string_lossy().into_owned();
    let out_s = out.to_string_lossy().into_owned();

    let mut ctl_args = vec![
        "controller".to_string(),
        sc_path.clone(),
        "--service".into(),
        prefix.clone(),
        "--out".into(),
        out_s.clone(),
        "--wait".into(),
        format!("{:?}", o.wait).to_lowercase(),
    ];
    ctl_args.extend(rt_args(o, ctl_cpu));
    // Whatever fails from here on, run.json says what happened.
    let fail = |what: String, children: [String; 2]| -> String {
        let failure = RunFailure {
            what_happened: what.clone(),
            children,
            plant: None,
            controller: None,
            interrupted: false,
        };
        if let Ok(json) = serde_json::to_string_pretty(&failure) {
            let _ = std::fs::write(out.join("run.json"), json);
        }
        what
    };
    let mut controller = spawn(&ctl_args, token).map_err(|e| {
        fail(
            format!("the controller did not start: {e}"),
            ["not started".into(), "not started".into()],
        )
    })?;
    let mut plant_args = vec![
        "plant".to_string(),
        sc_path,
        "--service".into(),
        prefix,
        "--out".into(),
        out_s,
    ];
    plant_args.extend(rt_args(o, plant_cpu));
    let mut plant = match spawn(&plant_args, token) {
        Ok(p) => p,
        Err(e) => {
            let _ = controller.kill();
            let _ = controller.wait();
            return Err(fail(
                format!("the plant did not start: {e}"),
                [
                    "not started".into(),
                    "killed: the plant did not start".into(),
                ],
            ));
        }
    };

    let floor_thread = o.floor.then(|| {
        let period = (sc.dt() * 1e9).round() as u64;
        let threshold = (sc.realtime.deadline * period as f64) as u64;
        let rt_opts = RtOptions {
            fifo_priority: o.fifo_priority,
            mlockall: false,
            cpu: plant_cpu,
            strict: false,
        };
        let seconds = sc.duration;
        std::thread::spawn(move || floor(period, seconds, threshold, &rt_opts))
    });

    // Reap both (waitpid), so that no zombie keeps a PID that iceoryx2 still sees as alive. On
    // SIGINT or SIGTERM, pass SIGTERM on to both (they stop at a tick boundary and write their
    // reports), and SIGKILL what has not exited 10 s later.
    rt::stop_flag();
    let (mut plant_status, mut ctl_status) = (None, None);
    let mut forwarded: Option<std::time::Instant> = None;
    while plant_status.is_none() || ctl_status.is_none() {
        if plant_status.is_none() {
            plant_status = plant.try_wait().map_err(|e| e.to_string())?;
        }
        if ctl_status.is_none() {
            ctl_status = controller.try_wait().map_err(|e| e.to_string())?;
        }
        if rt::stop_requested() && forwarded.is_none() {
            for c in [&plant, &controller] {
                rt::terminate(c.id());
            }
            forwarded = Some(std::time::Instant::now());
        }
        if forwarded.is_some_and(|t| t.elapsed() > std::time::Duration::from_secs(10)) {
            let _ = plant.kill();
            let _ = controller.kill();
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let (plant_status, ctl_status) = (plant_status.expect("reaped"), ctl_status.expect("reaped"));
    let what = |s: &std::process::ExitStatus| {
        use std::os::unix::process::ExitStatusExt;
        match (s.code(), s.signal()) {
            (Some(c), _) => format!("exit {c}"),
            (None, Some(sig)) => format!("killed by signal {sig}"),
            _ => "unknown".into(),
        }
    };
    let children = [what(&plant_status), what(&ctl_status)];
    let floor = match floor_thread {
        Some(t) => Some(
            t.join()
                .map_err(|_| "floor thread panicked".to_string())??,
        ),
        None => None,
    };
    let read = |name: &str| -> Result<String, String> {
        std::fs::read_to_string(out.join(name)).map_err(|e| format!("{name}: {e}"))
    };
    let plant_report = read("timing.json")
        .and_then(|t| serde_json::from_str::<PlantReport>(&t).map_err(|e| e.to_string()));
    let controller_report = read("controller.json")
        .and_then(|t| serde_json::from_str::<ControllerReport>(&t).map_err(|e| e.to_string()));
    let (plant_report, controller_report) = match (plant_report, controller_report) {
        (Ok(p), Ok(c)) => (p, c),
        (p, c) => {
            // Whatever happened to the children, run.json says it.
            let mut what = Vec::new();
            if let Err(e) = &p {
                what.push(format!("the plant ({}) wrote no report ({e})", children[0]));
            }
            if let Err(e) = &c {
                what.push(format!(
                    "the controller ({}) wrote no report ({e})",
                    children[1]
                ));
            }
            let failure = RunFailure {
                what_happened: what.join("; "),
                children: children.clone(),
                plant: p.ok(),
                controller: c.ok(),
                interrupted: forwarded.is_some(),
            };
            let json = serde_json::to_string_pretty(&failure).map_err(|e| e.to_string())?;
            std::fs::write(out.join("run.json"), json).map_err(|e| e.to_string())?;
            return Err(failure.what_happened);
        }
    };
    let miss_ratio_to_floor = floor.as_ref().map(|f| {
        if f.over_threshold > 0.0 {
            plant_report.miss_rate / f.over_threshold
        } else if plant_report.miss_rate == 0.0 {
            1.0
        } else {
            f64::INFINITY
        }
    });
    let report = RunReport {
        plant: plant_report,
        controller: controller_report,
        floor,
        miss_ratio_to_floor,
        exit_codes: [
            plant_status.code().unwrap_or(-1),
            ctl_status.code().unwrap_or(-1),
        ],
        children,
        interrupted: forwarded.is_some(),
    };
    let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    std::fs::write(out.join("run.json"), json).map_err(|e| e.to_string())?;
    let mut series: Vec<(&str, &[(f64, u64)])> = vec![
        ("wake-up lateness", &report.plant.lateness_buckets),
        ("round trip", &report.plant.round_trip_buckets),
    ];
    if let Some(f) = &report.floor {
        series.push(("floor (bare wake-up)", &f.buckets));
    }
    crate::report::write_latency_plot(
        &out.join("latency.svg"),
        &format!("{}: loop latency", report.plant.name),
        &series,
    )
    .map_err(|e| format!("latency.svg: {e}"))?;
    Ok(report)
}

fn row(name: &str, p: &Percentiles) -> String {
    format!(
        "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
        p.count, p.p50, p.p90, p.p99, p.p99_9, p.p99_99, p.max
    )
}

/// The report as a markdown table and summary lines.
pub fn format_report(r: &RunReport) -> String {
    let p = &r.plant;
    let c = &p.counts;
    let mut s = String::new();
    s.push_str(&format!(
        "{}: {} | {} ticks at {:.0} Hz, deadline {:.0} µs after each slot, controller wait = {:?}\n\n",
        p.name, p.status, c.ticks, 1e6 / p.period_us, p.deadline_us, r.controller.wait
    ));
    s.push_str("| latency (µs) | n | p50 | p90 | p99 | p99.9 | p99.99 | max |\n|---|---|---|---|---|---|---|---|\n");
    s.push_str(&row("wake-up lateness", &p.lateness));
    s.push('\n');
    s.push_str(&row("round trip", &p.round_trip));
    s.push('\n');
    s.push_str(&row("controller compute", &p.compute));
    s.push('\n');
    s.push_str(&row("plant step", &p.plant_step));
    s.push('\n');
    if let Some(f) = &r.floor {
        s.push_str(&row("floor (bare wake-up)", &f.lateness));
        s.push('\n');
    }
    s.push_str(&format!(
        "\nmisses {} ({:.4} %), longest run {}, late arrivals {}, skipped slots {}, on time {}; \
         success rate (100 ticks) min {:.2}\nsafe stops {} ({} ticks), re-arms {}; log drops {}; \
         foreign commands {}, states refused by the controller {}\n",
        c.misses,
        100.0 * p.miss_rate,
        c.longest_miss_run,
        c.late_arrivals,
        c.skipped_slots,
        c.on_time,
        p.min_success_rate,
        c.safe_stops,
        c.safe_stop_ticks,
        c.rearms,
        c.log_drops,
        c.foreign,
        r.controller.refused.foreign + r.controller.refused.stale + r.controller.refused.jumped
    ));
    if let (Some(f), Some(ratio)) = (&r.floor, r.miss_ratio_to_floor) {
        s.push_str(&format!(
            "floor: {:.4} % of bare wake-ups later than the deadline ({:.0} µs), {:.4} % over 1 ms; loop miss rate / floor = {:.2}\n",
            100.0 * f.over_threshold, f.threshold_us, 100.0 * f.over_1ms, ratio
        ));
    }
    s.push_str(&format!(
        "CPU time: plant {:.2} s user + {:.2} s sys, controller {:.2} s user + {:.2} s sys; \
         heap allocations in the loop: plant {} (pool: {}), controller {} (pool: {})\n\
         controller: {} ({} steps, {} states skipped)\n",
        p.cpu_s[0],
        p.cpu_s[1],
        r.controller.cpu_s[0],
        r.controller.cpu_s[1],
        p.loop_allocations,
        p.pool_allocations,
        r.controller.loop_allocations,
        r.controller.pool_allocations,
        r.controller.exit,
        r.controller.steps,
        r.controller.skipped_states
    ));
    s
}

/// Where `run` writes when no --out is given.
pub fn default_out(sc: &crate::Scenario) -> PathBuf {
    crate::output::default_dir(&sc.name, "-run")
}
