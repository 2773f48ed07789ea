//! `armloop bench`: benchmarks of the loop's transport and rate.
use super::{load, seconds, BenchRt, CliError};
use clap::{Args, Subcommand};
use std::path::PathBuf;

/// Arguments of `armloop bench`.
#[derive(Args)]
pub(crate) struct BenchArgs {
    #[command(subcommand)]
    what: BenchCommand,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The loop over iceoryx2, UDP loopback and a Unix datagram socket, each wait strategy.
    Ipc {
        /// Scenario (rate, deadline, controller).
        #[arg(default_value = "scenarios/default.toml")]
        scenario: PathBuf,
        /// Seconds per transport (0 < s <= 3600).
        #[arg(long, default_value_t = 5.0, value_parser = seconds, allow_negative_numbers = true)]
        seconds: f64,
        /// Output directory.
        #[arg(long, default_value = "out/bench-ipc")]
        out: PathBuf,
        #[command(flatten)]
        rt: BenchRt,
    },
    /// Miss rate against the floor at 1, 2, 5, 10 and 20 kHz, hybrid and poll.
    Rate {
        /// Scenario (controller, trajectory).
        #[arg(default_value = "scenarios/default.toml")]
        scenario: PathBuf,
        /// Seconds per rate (0 < s <= 3600).
        #[arg(long, default_value_t = 3.0, value_parser = seconds, allow_negative_numbers = true)]
        seconds: f64,
        /// Output directory.
        #[arg(long, default_value = "out/bench-rate")]
        out: PathBuf,
        #[command(flatten)]
        rt: BenchRt,
    },
}

/// `armloop bench`.
pub(crate) fn run(a: BenchArgs) -> Result<(), CliError> {
    use armloop_procs::bench;
    let BenchArgs { what } = a;
    let (path, out, ipc, seconds, b) = match &what {
        BenchCommand::Ipc {
            scenario,
            seconds,
            out,
            rt,
        } => (scenario, out, true, *seconds, rt),
        BenchCommand::Rate {
            scenario,
            seconds,
            out,
            rt,
        } => (scenario, out, false, *seconds, rt),
    };
    let settings = bench::BenchSettings {
        fifo_priority: b.fifo,
        mlockall: b.mlockall,
    };
    println!("{}\n", settings.describe());
    let sc = load(path)?;
    let (name, json, table) = if ipc {
        let rows = bench::bench_ipc(&sc, seconds, settings, out).map_err(CliError::failed)?;
        let json = serde_json::to_string_pretty(&rows).map_err(CliError::failed)?;
        ("bench-ipc.json", json, bench::format_ipc(&rows))
    } else {
        let rows = bench::bench_rate(&sc, seconds, settings, out).map_err(CliError::failed)?;
        let json = serde_json::to_string_pretty(&rows).map_err(CliError::failed)?;
        ("bench-rate.json", json, bench::format_rate(&rows))
    };
    let path = out.join(name);
    armloop_log::write_report(&path, json)
        .map_err(|e| CliError::failed(format!("{}: {e}", path.display())))?;
    print!("{table}");
    Ok(())
}
