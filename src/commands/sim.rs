//! `armloop sim`: a scenario offline, the paper's cases, the estimator study or the sensor
//! study.
use super::{outcome, CliError};
use armloop_log as report;
use armloop_scenario::Scenario;
use armloop_sim as sim;
use armloop_tools::paper_cases;
use clap::Args;
use std::path::{Path, PathBuf};

/// Arguments of `armloop sim`.
#[derive(Args)]
pub(crate) struct SimArgs {
    /// Scenario file (TOML). With --paper: the base scenario (reference, start, rates).
    scenario: Option<PathBuf>,
    /// Output directory (default: out/NAME, the scenario's name).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run the paper's five cases under every law and both gain readings.
    #[arg(long)]
    paper: bool,
    /// Run the estimator study: fixed, adaptive and oracle λ on the paper's cases, a tool
    /// picked up at 2 s and the tool scenarios, at three noise levels (needs `scenarios/`
    /// of the repository in the current directory; default output out/estimator).
    #[arg(long, conflicts_with_all = ["paper", "scenario"])]
    estimator_study: bool,
    /// Run the sensor study: encoder bits × delay × observer × law on the 2-link arm, the
    /// Panda and the UR5 with an unknown tool (needs `scenarios/` of the repository in the
    /// current directory; default output out/sensors; docs/sensors.md).
    #[arg(long, conflicts_with_all = ["paper", "scenario", "estimator_study"])]
    sensor_study: bool,
    /// With --sensor-study: each case on MuJoCo as well (a build with the `mujoco` feature).
    #[arg(long, requires = "sensor_study")]
    mujoco: bool,
}

const PAPER_BASE: &str = include_str!("../../scenarios/paper.toml");

/// `armloop sim`.
pub(crate) fn run(a: SimArgs) -> Result<(), CliError> {
    let SimArgs {
        scenario,
        out,
        paper,
        estimator_study: study,
        sensor_study,
        mujoco,
    } = a;
    if study {
        return estimator_study(out.as_deref());
    }
    if sensor_study {
        return sensor_study_run(out.as_deref(), mujoco);
    }
    let sc = match (&scenario, paper) {
        (Some(p), _) => super::load(p)?,
        (None, true) => {
            Scenario::parse(PAPER_BASE).map_err(|e| CliError::input(format!("paper.toml: {e}")))?
        }
        (None, false) => return Err(CliError::input("give a scenario file, or --paper")),
    };
    if paper {
        run_paper(&sc, out.as_deref())?;
        outcome(true)
    } else {
        // Ran, and the arm did not do what was asked: the status line says why.
        let ok = run_one(&sc, out.as_deref())?;
        outcome(ok)
    }
}
/// `armloop sim` of one scenario: Ok(whether the run was "ok").
fn run_one(sc: &Scenario, out: Option<&Path>) -> Result<bool, CliError> {
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| armloop_io::out::default_dir(&sc.name, ""));
    let _lock = armloop_io::out::OutputLock::acquire(&dir).map_err(CliError::failed)?;
    // Streamed: rows go to disk as they are made, the summary is accumulated, and the run
    // needs constant memory whatever its duration.
    let (n, d) = sc.dims();
    let mut sink = report::LogSink::create(&dir, &sc.name, n, d, sc.log_every)
        .map_err(|e| CliError::failed(format!("{}: {e}", dir.display())))?
        .with_bound(sc.tracking_bound());
    sc.write_recorded(&dir).map_err(CliError::failed)?;
    let mut io_error = None;
    // SIGINT or SIGTERM: stop after the tick, and write what ran.
    armloop_rt::os::stop_flag();
    let bar = sim_progress(sc);
    let mut rows = 0u64;
    let ran = sim::simulate_each(sc, &mut |r| {
        if let Err(e) = sink.push(r) {
            io_error.get_or_insert(e);
        }
        rows += 1;
        if rows % 1000 == 0 {
            bar.set_position(rows);
        }
        !armloop_rt::os::stop_requested()
    });
    // Cleared before anything else is printed.
    bar.finish_and_clear();
    let (status, safety) = ran.map_err(CliError::input)?;
    if armloop_rt::os::stop_requested() {
        sink.interrupted(format!(
            "by a signal after t = {:.3} s",
            sink.rows() as f64 * sc.dt()
        ));
    }
    if let Some(e) = io_error {
        return Err(CliError::failed(format!("writing {}: {e}", dir.display())));
    }
    let s = sink
        .finish(status, Some(safety))
        .map_err(|e| CliError::failed(format!("writing {}: {e}", dir.display())))?;
    let n = &s.norm;
    println!("{}: {}", sc.name, s.status);
    if s.ok {
        println!(
            "  |e(0)| = {:.4} m, overshoot {:.4} m{}, 2 % settling {}, RMS(last 1 s) {:.3e} m, max|tau| = {:.1?} N·m",
            n.initial,
            n.overshoot,
            n.overshoot_time.map(|t| format!(" at {t:.3} s")).unwrap_or_default(),
            n.settling_time.map(|t| format!("{t:.3} s")).unwrap_or_else(|| "not reached".into()),
            n.rms_last_second,
            s.max_abs_tau,
        );
    } else {
        // No settling time or RMS: the arm did not track, and figures of its error would
        // read as if it had.
        println!(
            "  not ok: |e(0)| = {:.4} m, largest |e| {:.4} m, max|tau| = {:.1?} N·m (see summary.json)",
            n.initial, n.max_abs, s.max_abs_tau,
        );
    }
    if let Some(kib) = armloop_rt::os::peak_rss_kib() {
        println!("  peak resident memory {kib} KiB");
    }
    println!(
        "  wrote {0}/log.csv, {0}/summary.json, {0}/error.svg, {0}/scenario.toml",
        dir.display()
    );
    if let Some(note) = sc.plant_note() {
        println!("  {note}");
    }
    Ok(s.ok)
}

/// Simulated seconds above which `sim` shows a progress bar.
const SIM_BAR_SECONDS: f64 = 10.0;

/// The progress bar of a `sim` longer than [`SIM_BAR_SECONDS`], in ticks: on stderr, and hidden
/// (as for a shorter run) when stderr is not a terminal, so that logs and pipes get only the
/// report.
fn sim_progress(sc: &Scenario) -> indicatif::ProgressBar {
    if sc.duration <= SIM_BAR_SECONDS {
        return indicatif::ProgressBar::hidden();
    }
    let style = indicatif::ProgressStyle::with_template(
        "{prefix} {bar:40} {percent} % of {len} ticks, {per_sec}, ETA {eta}",
    )
    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    indicatif::ProgressBar::new(sc.ticks())
        .with_style(style)
        .with_prefix(sc.name.clone())
}

fn estimator_study(out: Option<&Path>) -> Result<(), CliError> {
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("out").join("estimator"));
    let scenarios = Path::new("scenarios");
    let paper =
        Scenario::parse(PAPER_BASE).map_err(|e| CliError::input(format!("paper.toml: {e}")))?;
    let default = super::load(&scenarios.join("default.toml"))?;
    let cases = armloop_tools::estimator_study::cases(&paper, &default, scenarios)
        .map_err(CliError::input)?;
    let table = armloop_tools::estimator_study::run_all(&cases, &dir).map_err(CliError::failed)?;
    print!("{table}");
    println!(
        "wrote {0}/estimator.md, {0}/estimator.json, {0}/convergence.svg",
        dir.display()
    );
    Ok(())
}

fn sensor_study_run(out: Option<&Path>, mujoco: bool) -> Result<(), CliError> {
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("out").join("sensors"));
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let table = armloop_tools::sensor_study::run_all(Path::new("scenarios"), &dir, threads, mujoco)
        .map_err(|e| match e {
            // A scenario the study cannot run (a build without MuJoCo, say) is bad input.
            armloop_tools::ToolError::Scenario(_) | armloop_tools::ToolError::ScenarioIn { .. } => {
                CliError::input(e)
            }
            e => CliError::failed(e),
        })?;
    print!("{table}");
    println!(
        "wrote {0}/sensors.md, {0}/sensors.json, {0}/sensors.svg",
        dir.display()
    );
    Ok(())
}

fn run_paper(base: &Scenario, out: Option<&Path>) -> Result<(), CliError> {
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("out").join("paper"));
    let runs = paper_cases::run_all(base).map_err(CliError::input)?;
    let table = paper_cases::markdown(base, &runs);
    let io = |e: std::io::Error| CliError::failed(format!("{}: {e}", dir.display()));
    std::fs::create_dir_all(&dir).map_err(io)?;
    let path = dir.join("paper.md");
    armloop_log::write_report(&path, &table).map_err(io)?;
    let summaries: Vec<_> = runs.iter().map(|r| &r.summary).collect();
    let json = serde_json::to_string_pretty(&summaries).map_err(CliError::failed)?;
    armloop_log::write_report(dir.join("paper.json"), json).map_err(io)?;
    print!("{table}");
    println!("wrote {} and paper.json", path.display());
    Ok(())
}
