//! `armloop replay`: a recorded run fed through a controller again.
use super::CliError;
use armloop_scenario::Scenario;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `armloop replay`.
#[derive(Args)]
pub(crate) struct ReplayArgs {
    /// A directory written by `sim` or `run` (its log.csv and scenario.toml).
    dir: PathBuf,
    /// The scenario whose controller to replay (default: the directory's scenario.toml).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The law instead of the scenario's: paper, naive or exact (as --set controller.law=…).
    #[arg(long)]
    law: Option<String>,
    /// Change one scenario field: `path=value` (paths as the scenario's errors name them, e.g.
    /// controller.kp=120). Repeatable.
    #[arg(long = "set")]
    set: Vec<String>,
    /// Output directory (replay.csv, replay.json; default: out/NAME-replay, NAME the scenario's name).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The scenario of a replay: `--scenario` or the recorded one, with `--law` and `--set`
/// applied (each checked as a scenario file is).
fn replay_scenario(a: &ReplayArgs) -> Result<Scenario, CliError> {
    let path = a
        .scenario
        .clone()
        .unwrap_or_else(|| a.dir.join("scenario.toml"));
    let sc = super::load(&path)?;
    let mut sets: Vec<(&str, String)> = a.set.iter().map(|s| ("--set", s.clone())).collect();
    if let Some(law) = &a.law {
        sets.push(("--law", format!("controller.law={law}")));
    }
    if sets.is_empty() {
        return Ok(sc);
    }
    // One change at a time, each checked as a scenario file is, its errors naming its flag.
    let mut sc = sc;
    for (flag, spec) in &sets {
        let axis = armloop_sweep::grid::Axis::parse_as(flag, spec).map_err(CliError::input)?;
        if axis.values.len() != 1 {
            return Err(CliError::input(format!(
                "{flag} `{spec}`: one value, not a range or a list"
            )));
        }
        let base = armloop_scenario::Base::new(&sc, &sc.dir).map_err(CliError::input)?;
        sc = base
            .at_as(flag, std::slice::from_ref(&axis), &axis.values)
            .map_err(CliError::input)?;
    }
    Ok(sc)
}

/// `armloop replay`.
pub(crate) fn run(a: ReplayArgs) -> Result<(), CliError> {
    let sc = replay_scenario(&a)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| armloop_io::out::default_dir(&sc.name, "-replay"));
    let _lock = armloop_io::out::OutputLock::acquire(&out).map_err(CliError::failed)?;
    // A log or directory that cannot be read is bad input; an output not written, a failure.
    let r = armloop_sim::replay::replay_dir(&sc, &a.dir, &out).map_err(|e| {
        if e.is_bad_input() {
            CliError::input(e)
        } else {
            CliError::failed(e)
        }
    })?;
    println!("{}", armloop_sim::replay::describe(&r));
    println!("  wrote {0}/replay.csv, {0}/replay.json", out.display());
    Ok(())
}
