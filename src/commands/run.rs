//! `armloop run`: plant and controller as two processes.
use super::{load, CliError, INTERRUPTED, NOT_OK};
use armloop_ipc::socket::Transport;
use armloop_procs::controller::Wait;
use armloop_procs::launcher::{self, RunOptions};
use clap::Args;
use std::path::PathBuf;

/// Arguments of `armloop run`.
#[derive(Args)]
pub(crate) struct RunArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output directory (default: out/NAME-run, NAME the scenario's name).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Controller wait strategy.
    #[arg(long, default_value = "hybrid")]
    wait: Wait,
    /// SCHED_FIFO priority for both loops.
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    fifo: Option<i32>,
    /// mlockall in both processes.
    #[arg(long)]
    mlockall: bool,
    /// Do not pin the processes to CPUs.
    #[arg(long)]
    no_pin: bool,
    /// Fail, instead of warning, when a real-time setting is not permitted.
    #[arg(long)]
    strict: bool,
    /// Do not measure the kernel's floor before the loop.
    #[arg(long)]
    no_floor: bool,
    /// Keep the kernel's default timer slack (50 µs) in both loops and the floor.
    #[arg(long)]
    default_slack: bool,
    /// Transport between the two processes.
    #[arg(long, default_value = "iceoryx2")]
    transport: Transport,
}

/// `armloop run`.
pub(crate) fn run(a: RunArgs) -> Result<(), CliError> {
    let RunArgs {
        scenario,
        out,
        wait,
        fifo,
        mlockall,
        no_pin,
        strict,
        no_floor,
        default_slack,
        transport,
    } = a;
    let sc = load(&scenario)?;
    // The plant is built in its own process: build it here first, so that a model MuJoCo
    // refuses is one line and exit 2 before anything starts.
    armloop_sim::check_plant(&sc)
        .map_err(|e| CliError::input(format!("{}: {e}", scenario.display())))?;
    let out = out.unwrap_or_else(|| launcher::default_out(&sc));
    let opts = RunOptions {
        wait,
        fifo_priority: fifo,
        mlockall,
        pin: !no_pin,
        strict,
        floor: !no_floor,
        default_slack,
        transport,
    };
    let r = launcher::run(&scenario, &sc, &opts, &out).map_err(CliError::failed)?;
    print!("{}", launcher::format_report(&r));
    println!("wrote {}/{{log.csv,ticks.csv,summary.json,timing.json,controller.json,run.json,error.svg,latency.svg}}", out.display());
    if let Some(note) = sc.plant_note() {
        println!("{note}");
    }
    if r.interrupted {
        Err(CliError::Exit(INTERRUPTED))
    } else if r.exit_codes == [0, 0] && r.plant.status == "ok" {
        Ok(())
    } else {
        Err(CliError::Exit(NOT_OK))
    }
}
