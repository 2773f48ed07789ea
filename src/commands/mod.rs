//! The commands of the `armloop` command line: each one's arguments and body, and the shared
//! helpers (the scenario loader, the duration parser, the real-time and transport flags).
use crate::Command;
use armloop_rt::os::RtOptions;
use armloop_scenario::Scenario;
use clap::Args;
use std::path::Path;

pub mod bench;
pub mod floor;
pub mod golden;
pub mod model;
pub mod procs;
pub mod replay;
pub mod run;
pub mod sim;
pub mod sweep;

/// Runs the parsed command.
pub(crate) fn run(command: Command) -> Result<(), CliError> {
    match command {
        Command::Sim(a) => sim::run(a),
        Command::Run(a) => run::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Plant(a) => procs::plant(a),
        Command::Controller(a) => procs::controller(a),
        Command::Floor(a) => floor::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Model(a) => model::run(a),
        Command::Golden(a) => golden::run(a),
    }
}

/// Exit code of a command that ran and did not do what was asked (a safe stop, a divergence,
/// the arm off track, the host not holding the rate), or that failed while running. 0 is only
/// for "ok"; 2 is bad input; 130 a run stopped by SIGINT.
pub(crate) const NOT_OK: u8 = 1;

/// Exit code of bad input: a flag, a file, a scenario or a grid that is refused.
pub(crate) const BAD_INPUT: u8 = 2;

/// Exit code of a run stopped by SIGINT or SIGTERM, as a shell reports one.
pub(crate) const INTERRUPTED: u8 = 130;

/// Why a command did not succeed; [`CliError::exit_code`] is the one mapping to exit codes,
/// and [`CliError::report`] prints its one line on stderr.
#[derive(Debug)]
pub(crate) enum CliError {
    /// Bad input, refused before anything ran (exit code 2).
    Input(Box<dyn std::error::Error + Send + Sync>),
    /// The command failed while it ran (exit code 1); the process it names, if any (`plant`,
    /// `controller`), prefixes the line.
    Failed(
        Option<&'static str>,
        Box<dyn std::error::Error + Send + Sync>,
    ),
    /// The command ran and has said what happened; it ends with this code (1: not ok, 130:
    /// interrupted, or the controller's own codes).
    Exit(u8),
}

impl CliError {
    /// Bad input (exit code 2).
    pub(crate) fn input(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        Self::Input(e.into())
    }

    /// A failure while running (exit code 1).
    pub(crate) fn failed(e: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        Self::Failed(None, e.into())
    }

    /// The exit code.
    pub(crate) fn exit_code(&self) -> u8 {
        match self {
            Self::Input(_) => BAD_INPUT,
            Self::Failed(..) => NOT_OK,
            Self::Exit(code) => *code,
        }
    }

    /// Prints the error's one line on stderr (nothing for [`CliError::Exit`]: the command
    /// has said what happened).
    pub(crate) fn report(&self) {
        match self {
            Self::Input(e) | Self::Failed(None, e) => eprintln!("error: {e}"),
            Self::Failed(Some(who), e) => eprintln!("{who}: error: {e}"),
            Self::Exit(_) => {}
        }
    }
}

/// The outcome of a run that has reported itself: Ok for "ok", else its exit code.
pub(crate) fn outcome(ok: bool) -> Result<(), CliError> {
    if armloop_rt::os::stop_requested() {
        Err(CliError::Exit(INTERRUPTED))
    } else if ok {
        Ok(())
    } else {
        Err(CliError::Exit(NOT_OK))
    }
}

/// Real-time settings of a loop process.
#[derive(Args, Clone, Debug)]
pub(crate) struct RtArgs {
    /// SCHED_FIFO priority (1-99) for the loop thread.
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    fifo: Option<i32>,
    /// Lock all pages in memory (mlockall).
    #[arg(long)]
    mlockall: bool,
    /// Pin the loop thread to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Fail, instead of warning, when a real-time setting is not permitted.
    #[arg(long)]
    strict: bool,
    /// Keep the kernel's default timer slack (50 µs) instead of 1 ns.
    #[arg(long)]
    default_slack: bool,
}

/// Real-time settings of a benchmark's loops.
#[derive(Args, Clone, Debug)]
pub(crate) struct BenchRt {
    /// SCHED_FIFO priority for both loops.
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub(crate) fifo: Option<i32>,
    /// mlockall in both processes.
    #[arg(long)]
    pub(crate) mlockall: bool,
}

/// The transport of a loop process.
#[derive(Args, Clone, Debug)]
pub(crate) struct LinkArgs {
    /// Transport.
    #[arg(long, default_value = "iceoryx2")]
    pub(crate) transport: armloop_ipc::socket::Transport,
    /// Socket transports: this process's address (UDP host:port, or a Unix socket path).
    #[arg(long, default_value = "")]
    pub(crate) bind: String,
    /// Socket transports: the other process's address.
    #[arg(long, default_value = "")]
    pub(crate) peer: String,
}

impl RtArgs {
    pub(crate) fn options(&self) -> RtOptions {
        RtOptions {
            fifo_priority: self.fifo,
            mlockall: self.mlockall,
            cpu: self.cpu,
            strict: self.strict,
            timer_slack_ns: (!self.default_slack).then_some(1),
        }
    }
}

/// A duration flag, s: finite, > 0 and at most an hour (a typo like `1e9` is refused, not
/// slept on).
pub(crate) fn seconds(text: &str) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    if v.is_finite() && v > 0.0 && v <= 3600.0 {
        Ok(v)
    } else {
        Err(format!("must be finite, > 0 and <= 3600 s, got {text}"))
    }
}

/// Loads a scenario; its error, naming the file, is bad input.
pub(crate) fn load(path: &Path) -> Result<Scenario, CliError> {
    Scenario::load(path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))
}
