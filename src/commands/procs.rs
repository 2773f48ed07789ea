//! `armloop plant` and `armloop controller`: the two loop processes `run` starts.
use super::{load, seconds, CliError, LinkArgs, RtArgs, NOT_OK};
use armloop_procs::controller::{self, ControllerOptions, Wait};
use armloop_procs::plant::{self, PlantOptions};
use armloop_scenario::Scenario;
use clap::Args;
use std::path::{Path, PathBuf};

/// Arguments of `armloop plant`.
#[derive(Args)]
pub(crate) struct PlantArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Service prefix shared with the controller.
    #[arg(long)]
    service: String,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Seconds to wait for a controller to connect (0 < s <= 3600).
    #[arg(long, default_value_t = 10.0, value_parser = seconds, allow_negative_numbers = true)]
    connect_timeout: f64,
    #[command(flatten)]
    rt: RtArgs,
    #[command(flatten)]
    link: LinkArgs,
}

/// Arguments of `armloop controller`.
#[derive(Args)]
pub(crate) struct ControllerArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Service prefix shared with the plant.
    #[arg(long)]
    service: String,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Wait strategy.
    #[arg(long, default_value = "hybrid")]
    wait: Wait,
    /// Hybrid: wake at least this many µs before the expected sample (the guard adapts
    /// above it to the wake-ups' 99th percentile, up to half a period; at most 1 s).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    guard_us: u64,
    /// Exit (code 1) when the controller has looked this many seconds without finding a
    /// state; time it did not run itself (SIGSTOP, a stall) is not counted (0 < s <= 3600).
    #[arg(long, default_value_t = 1.0, value_parser = seconds, allow_negative_numbers = true)]
    plant_timeout: f64,
    /// Exit (code 1) when the plant's first state (over a socket, its connection) has not come
    /// within this many seconds of the start (0 < s <= 3600).
    #[arg(long, default_value_t = 10.0, value_parser = seconds, allow_negative_numbers = true)]
    start_timeout: f64,
    #[command(flatten)]
    rt: RtArgs,
    #[command(flatten)]
    link: LinkArgs,
}

/// A loop process's scenario and the run's token (from the environment); either refused is
/// bad input.
fn loop_inputs(scenario: &Path) -> Result<(Scenario, u64), CliError> {
    let sc = load(scenario)?;
    let token = armloop_ipc::run_token_from_env().map_err(CliError::input)?;
    Ok((sc, token))
}

/// `armloop plant`.
pub(crate) fn plant(a: PlantArgs) -> Result<(), CliError> {
    let PlantArgs {
        scenario,
        service,
        out,
        connect_timeout,
        rt,
        link,
    } = a;
    let (sc, token) = loop_inputs(&scenario)?;
    let opts = PlantOptions {
        token,
        service,
        rt: rt.options(),
        connect_timeout,
        transport: link.transport,
        bind: link.bind,
        peer: link.peer,
    };
    let r = plant::run(&sc, &opts, &out).map_err(|e| CliError::Failed(Some("plant"), e.into()))?;
    println!(
        "plant: {}; {} ticks, {} misses, {} safe stops, {} re-arms",
        r.status, r.counts.ticks, r.counts.misses, r.counts.safe_stops, r.counts.rearms
    );
    // 0 only when the arm did what was asked (a signal's stop is the launcher's 130).
    if r.status == "ok" || r.status.starts_with("interrupted by a signal") {
        Ok(())
    } else {
        Err(CliError::Exit(NOT_OK))
    }
}

/// `armloop controller`.
pub(crate) fn controller(a: ControllerArgs) -> Result<(), CliError> {
    let ControllerArgs {
        scenario,
        service,
        out,
        wait,
        guard_us,
        plant_timeout,
        start_timeout,
        rt,
        link,
    } = a;
    let (sc, token) = loop_inputs(&scenario)?;
    let opts = ControllerOptions {
        token,
        service,
        wait,
        guard_us,
        plant_timeout,
        start_timeout,
        rt: rt.options(),
        transport: link.transport,
        bind: link.bind,
        peer: link.peer,
    };
    let r = controller::run(&sc, &opts, &out)
        .map_err(|e| CliError::Failed(Some("controller"), e.into()))?;
    if r.end == controller::ControllerExit::NoPlant {
        eprintln!("controller: error: {}", r.exit);
    } else {
        println!("controller: {} after {} steps", r.exit, r.steps);
    }
    // 0 only when the plant finished the run.
    match r.end.code() {
        0 => Ok(()),
        code => Err(CliError::Exit(code)),
    }
}
