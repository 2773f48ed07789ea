//! `armloop run`: spawns the plant and controller processes, pins them, reaps them and prints
//! the timing report; and `armloop floor`, the kernel's own wake-up lateness.
use crate::controller::{ControllerReport, Wait};
use crate::plant::PlantReport;
use crate::ProcError;
use armloop_rt::os::{self as rt, now_ns, RtOptions};
use armloop_rt::timing::Percentiles;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// Settings of `armloop run`.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Controller wait strategy.
    pub wait: Wait,
    /// SCHED_FIFO priority for both loops.
    pub fifo_priority: Option<i32>,
    /// mlockall in both processes.
    pub mlockall: bool,
    /// Pin plant and controller to different CPUs where there are two.
    pub pin: bool,
    /// Make a refused real-time setting an error.
    pub strict: bool,
    /// Measure the kernel's floor before the loop, under the plant loop's settings.
    pub floor: bool,
    /// Keep the kernel's default timer slack (50 µs) instead of 1 ns.
    pub default_slack: bool,
    /// The transport between the two processes.
    pub transport: armloop_ipc::socket::Transport,
}

impl RunOptions {
    /// The real-time settings of a loop thread on `cpu`.
    pub fn rt(&self, cpu: Option<usize>) -> RtOptions {
        RtOptions {
            fifo_priority: self.fifo_priority,
            mlockall: self.mlockall,
            cpu,
            strict: self.strict,
            timer_slack_ns: (!self.default_slack).then_some(1),
        }
    }
}

pub use armloop_rt::floor::{floor, floor_on, FloorReport};

/// What `armloop run` gathers.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunReport {
    /// The plant's timing.
    pub plant: PlantReport,
    /// The controller's report.
    pub controller: ControllerReport,
    /// The floor, measured just before the loop on the plant's CPU under the plant loop's
    /// settings (timer slack, scheduler, pinning), if asked.
    pub floor: Option<FloorReport>,
    /// Loop miss rate / the floor's share of slots with a wake-up past the deadline (1 when
    /// both are 0; None without a floor, or when the floor saw no late slot but the loop missed).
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
    if o.default_slack {
        a.push("--default-slack".into());
    }
    a
}

/// The transport arguments of the plant and the controller: for a socket, an address each
/// (UDP: two free loopback ports; Unix: two paths in the temporary directory).
fn link_args(
    t: armloop_ipc::socket::Transport,
    prefix: &str,
) -> Result<[Vec<String>; 2], ProcError> {
    use armloop_ipc::socket::Transport;
    let (a, b) = match t {
        Transport::Iceoryx2 => return Ok([Vec::new(), Vec::new()]),
        Transport::Udp => {
            let free = || -> Result<String, ProcError> {
                let io = || ProcError::io("a free UDP port on 127.0.0.1");
                let s = std::net::UdpSocket::bind("127.0.0.1:0").map_err(io())?;
                Ok(s.local_addr().map_err(io())?.to_string())
            };
            (free()?, free()?)
        }
        Transport::Unix => {
            let tag = prefix.replace('/', "-");
            let d = std::env::temp_dir();
            let p = |who: &str| {
                d.join(format!("{tag}-{who}.sock"))
                    .to_string_lossy()
                    .into_owned()
            };
            (p("plant"), p("controller"))
        }
    };
    let name = format!("{t:?}").to_lowercase();
    let args = |me: &str, peer: &str| {
        vec![
            "--transport".to_string(),
            name.clone(),
            "--bind".into(),
            me.to_string(),
            "--peer".into(),
            peer.to_string(),
        ]
    };
    Ok([args(&a, &b), args(&b, &a)])
}

/// A service prefix no other run uses: the launcher's pid and the monotonic clock.
pub fn unique_prefix() -> String {
    format!("armloop/{}-{}", std::process::id(), now_ns())
}

fn spawn(args: &[String], token: u64) -> std::io::Result<Child> {
    Command::new(std::env::current_exe()?)
        .args(args)
        .env(armloop_ipc::TOKEN_ENV, format!("{token:016x}"))
        .stdin(Stdio::null())
        .spawn()
}

/// Runs plant and controller as two processes on `scenario` and gathers their reports.
pub fn run(
    scenario: &Path,
    sc: &armloop_scenario::Scenario,
    o: &RunOptions,
    out: &Path,
) -> Result<RunReport, ProcError> {
    let removed = armloop_ipc::cleanup_dead_nodes();
    if removed > 0 {
        eprintln!("run: removed the resources of {removed} dead iceoryx2 node(s)");
    }
    let _lock = armloop_io::out::OutputLock::acquire(out)?;
    // A report left by an earlier run in this directory must not pass for this run's.
    for stale in ["timing.json", "controller.json", "run.json", "summary.json"] {
        let _ = std::fs::remove_file(out.join(stale));
    }
    let prefix = unique_prefix();
    let token = armloop_ipc::new_run_token();
    let two = rt::cpus() >= 2 && o.pin;
    let (plant_cpu, ctl_cpu) = if two {
        (Some(0), Some(1))
    } else {
        (None, None)
    };
    let sc_path = scenario.to_string_lossy().into_owned();
    let [plant_link, ctl_link] = link_args(o.transport, &prefix)?;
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
    ctl_args.extend(ctl_link);
    // Whatever fails from here on, run.json says what happened.
    let fail = |what: String, children: [String; 2]| -> ProcError {
        let failure = RunFailure {
            what_happened: what.clone(),
            children,
            plant: None,
            controller: None,
            interrupted: false,
        };
        if let Ok(json) = serde_json::to_string_pretty(&failure) {
            let _ = armloop_log::write_report(out.join("run.json"), json);
        }
        ProcError::Run {
            what_happened: what,
        }
    };
    // The floor first: one bare sleeper on each loop's CPU under that loop's settings, on one
    // grid (a slot is late when either is), in threads of their own; then the loop runs alone
    // on its CPUs. Up to 10 s.
    let floor = if o.floor {
        let period = (sc.dt() * 1e9).round() as u64;
        let threshold = (sc.realtime.deadline * period as f64) as u64;
        let threads = [plant_cpu, ctl_cpu].map(|cpu| RtOptions {
            mlockall: false,
            ..o.rt(cpu)
        });
        let f = floor_on(&threads, period, sc.duration.min(10.0), threshold).map_err(|e| {
            fail(
                format!("floor: {e}"),
                ["not started".into(), "not started".into()],
            )
        })?;
        Some(f)
    } else {
        None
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
    plant_args.extend(plant_link);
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

    // Reap both (waitpid), so that no zombie keeps a PID that iceoryx2 still sees as alive. On
    // SIGINT or SIGTERM, pass SIGTERM on to both (they stop at a tick boundary and write their
    // reports), and SIGKILL what has not exited 10 s later.
    rt::stop_flag();
    let (mut plant_status, mut ctl_status) = (None, None);
    let mut forwarded: Option<std::time::Instant> = None;
    while plant_status.is_none() || ctl_status.is_none() {
        if plant_status.is_none() {
            plant_status = plant
                .try_wait()
                .map_err(ProcError::io("waiting for the plant"))?;
        }
        if ctl_status.is_none() {
            ctl_status = controller
                .try_wait()
                .map_err(ProcError::io("waiting for the controller"))?;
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
    // A report that is missing or not what its process writes: why, for run.json.
    fn report<R: serde::de::DeserializeOwned>(out: &Path, name: &str) -> Result<R, ProcError> {
        let path = out.join(name);
        let why = |why: String| ProcError::Report {
            path: name.to_string(),
            why,
        };
        let text = armloop_io::read::read_text(&path, armloop_io::read::JSON)
            .map_err(|e| why(e.reason().to_string()))?;
        serde_json::from_str(&text).map_err(|e| why(e.to_string()))
    }
    let plant_report = report::<PlantReport>(out, "timing.json");
    let controller_report = report::<ControllerReport>(out, "controller.json");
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
            write_json(&out.join("run.json"), &failure)?;
            return Err(ProcError::Run {
                what_happened: failure.what_happened,
            });
        }
    };
    // Undefined (None) when the floor saw no late slot but the loop missed: a ratio to zero.
    let miss_ratio_to_floor = floor.as_ref().and_then(|f| {
        if f.over_threshold > 0.0 {
            Some(plant_report.miss_rate / f.over_threshold)
        } else if plant_report.miss_rate == 0.0 {
            Some(1.0)
        } else {
            None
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
    write_json(&out.join("run.json"), &report)?;
    let mut series: Vec<(&str, &[(f64, u64)])> = vec![
        ("wake-up lateness", &report.plant.lateness_buckets),
        ("round trip", &report.plant.round_trip_buckets),
    ];
    if let Some(f) = &report.floor {
        series.push(("floor (bare wake-up, before the loop)", &f.buckets));
    }
    armloop_log::write_latency_plot(
        &out.join("latency.svg"),
        &format!("{}: loop latency", report.plant.name),
        &series,
        Some(report.plant.deadline_us),
    )
    .map_err(ProcError::io("latency.svg"))?;
    Ok(report)
}

/// Writes `value` as pretty JSON to `path`, whole or not at all.
pub(crate) fn write_json(path: &Path, value: &impl Serialize) -> Result<(), ProcError> {
    let json =
        serde_json::to_string_pretty(value).map_err(|e| ProcError::io(path.display())(e.into()))?;
    armloop_log::write_report(path, json).map_err(ProcError::io(path.display()))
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
        "{}: {} | {} ticks at {:.0} Hz, deadline {:.0} µs after each slot, controller wait = {:?}\n\
         plant loop: {}; controller loop: {}\n\n",
        p.name,
        p.status,
        c.ticks,
        1e6 / p.period_us,
        p.deadline_us,
        r.controller.wait,
        p.settings,
        r.controller.settings
    ));
    s.push_str("| latency (µs) | n | p50 | p90 | p99 | p99.9 | p99.99 | max |\n|---|---|---|---|---|---|---|---|\n");
    s.push_str(&row("plant wake-up lateness (sleep)", &p.lateness));
    s.push('\n');
    s.push_str(&row(
        "plant send lateness (after the slot)",
        &p.send_lateness,
    ));
    s.push('\n');
    s.push_str(&row("plant guard (sleep-then-spin)", &p.guard));
    s.push('\n');
    s.push_str(&row("round trip", &p.round_trip));
    s.push('\n');
    s.push_str(&row("controller compute", &p.compute));
    s.push('\n');
    s.push_str(&row("plant step", &p.plant_step));
    s.push('\n');
    if let Some(f) = &r.floor {
        s.push_str(&row(
            "floor (bare wake-up, later of the two CPUs)",
            &f.lateness,
        ));
        for (i, p) in f.per_thread.iter().enumerate() {
            s.push('\n');
            s.push_str(&row(&format!("floor, sleeper {i} alone"), p));
        }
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
    if let Some(f) = &r.floor {
        let ratio = r.miss_ratio_to_floor.map_or(
            "n/a (the floor saw no late slot; the loop missed)".to_string(),
            |x| format!("{x:.2}"),
        );
        s.push_str(&format!(
            "floor ({}): {:.4} % of bare wake-ups later than the deadline ({:.0} µs), {:.4} % over 1 ms; loop miss rate / floor = {ratio}\n",
            f.settings, 100.0 * f.over_threshold, f.threshold_us, 100.0 * f.over_1ms
        ));
    }
    s.push_str(&format!(
        "CPU: plant {:.1} % of a core ({:.1} % spinning to slots), controller {:.1} %; plant loop \
         thread {:.2} voluntary + {:.3} involuntary context switches a tick; \
         heap allocations in the loop: plant {} (pool: {}), controller {} (pool: {})\n\
         controller: {} ({} steps, {} states skipped)\n",
        100.0 * p.cpu_share,
        100.0 * p.spin_share,
        100.0 * r.controller.cpu_share,
        p.switches_per_tick[0],
        p.switches_per_tick[1],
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
pub fn default_out(sc: &armloop_scenario::Scenario) -> PathBuf {
    armloop_io::out::default_dir(&sc.name, "-run")
}
