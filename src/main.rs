//! The `armloop` command line.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod commands;

#[global_allocator]
static ALLOCATOR: armloop_rt::alloc_count::Counting = armloop_rt::alloc_count::Counting;

// `armloop` alone prints the help (its subcommands) on stderr with exit code 2: clap reports it
// as the error DisplayHelpOnMissingArgumentOrSubcommand, which `main` prints whole.
#[derive(Parser)]
#[command(
    name = "armloop",
    version,
    about = "Task-space arm control with an approximate Jacobian",
    arg_required_else_help = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario offline (plant and controller in one process).
    Sim(commands::sim::SimArgs),
    /// Run plant and controller as two processes (over iceoryx2, UDP or a Unix socket) and
    /// print the timing report.
    Run(commands::run::RunArgs),
    /// Sweep scenario fields over a grid in parallel (`sweep merge DIR...` joins shards).
    #[command(args_conflicts_with_subcommands = true)]
    Sweep(commands::sweep::SweepArgs),
    /// Feed a recorded `sim` or `run` through a controller again, tick by tick, and compare
    /// its torques with the recorded ones (replay.csv, replay.json).
    Replay(commands::replay::ReplayArgs),
    /// The plant process (started by `run`).
    Plant(commands::procs::PlantArgs),
    /// The controller process (started by `run`).
    Controller(commands::procs::ControllerArgs),
    /// Measure the kernel's periodic wake-up lateness (like cyclictest).
    Floor(commands::floor::FloorArgs),
    /// Benchmarks of the loop's transport and rate.
    Bench(commands::bench::BenchArgs),
    /// Read a serial arm from a URDF and print what was read (joints, axes, masses, limits,
    /// M at q = 0), or with --rust the chain as Rust consts for firmware.
    Model(commands::model::ModelArgs),
    /// Write the firmware's golden vectors (host f32 controller inputs and outputs).
    Golden(commands::golden::GoldenArgs),
}

/// Clap's message for a refused command line, whole: the arguments it names, its tips ("a
/// similar subcommand exists"), the usage, or for `armloop` alone the help; only its closing
/// "For more information, try '--help'." is left out, so that a refused value stays one line.
fn clap_message(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let text = text.trim_end();
    let body = match text.rsplit_once('\n') {
        Some((body, last)) if last.starts_with("For more information, try ") => body.trim_end(),
        _ => text,
    };
    format!("{body}\n")
}

fn main() -> ExitCode {
    // First: a reader that goes (`armloop model … | head -1`) ends the process quietly, as it
    // ends `cat`, instead of println!'s panic on the broken pipe.
    armloop_rt::os::default_sigpipe();
    // A refused command line: clap's message on stderr and exit code 2; --help and --version
    // print on stdout with exit code 0.
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprint!("{}", clap_message(&e));
            return ExitCode::from(commands::BAD_INPUT);
        }
    };
    match commands::run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            e.report();
            ExitCode::from(e.exit_code())
        }
    }
}
