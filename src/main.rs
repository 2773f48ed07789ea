//! The `armloop` command line.
use armloop::{paper_cases, report, sim, Scenario};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "armloop",
    version,
    about = "Task-space arm control with an approximate Jacobian"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario offline (plant and controller in one process).
    Sim {
        /// Scenario file (TOML). With --paper: the base scenario (reference, start, rates).
        scenario: Option<PathBuf>,
        /// Output directory (default: out/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run the paper's five cases under every law and both gain readings.
        #[arg(long)]
        paper: bool,
    },
    /// Write the firmware's golden vectors (host f32 controller inputs and outputs).
    Golden {
        /// The Rust source file to write.
        out: PathBuf,
    },
}

const PAPER_BASE: &str = include_str!("../scenarios/paper.toml");

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Golden { out } => match out
            .parent()
            .map_or(Ok(()), std::fs::create_dir_all)
            .and_then(|()| std::fs::write(&out, armloop::golden::generate()))
        {
            Ok(()) => {
                println!("wrote {}", out.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {}: {e}", out.display());
                ExitCode::from(1)
            }
        },
        Command::Sim {
            scenario,
            out,
            paper,
        } => {
            let loaded = match (&scenario, paper) {
                (Some(p), _) => Scenario::load(p).map_err(|e| format!("{}: {e}", p.display())),
                (None, true) => Scenario::parse(PAPER_BASE).map_err(|e| format!("paper.toml: {e}")),
                (None, false) => Err("give a scenario file, or --paper".to_string()),
            };
            let sc = match loaded {
                Ok(sc) => sc,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let result = if paper {
                run_paper(&sc, out.as_deref())
            } else {
                run_one(&sc, out.as_deref())
            };
            match result {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(1)
                }
            }
        }
    }
}

fn run_one(sc: &Scenario, out: Option<&Path>) -> Result<(), String> {
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("out").join(&sc.name));
    let run = sim::simulate(sc).map_err(|e| e.to_string())?;
    let s = report::write_all(&dir, &sc.name, &run).map_err(|e| e.to_string())?;
    let n = &s.norm;
    println!("{}: {}", sc.name, s.status);
    println!(
        "  |e(0)| = {:.4} m, overshoot {:.4} m{}, 2 % settling {}, RMS(last 1 s) {:.3e} m, max|tau| = [{:.1}, {:.1}] N·m",
        n.initial,
        n.overshoot,
        n.overshoot_time.map(|t| format!(" at {t:.3} s")).unwrap_or_default(),
        n.settling_time.map(|t| format!("{t:.3} s")).unwrap_or_else(|| "not reached".into()),
        n.rms_last_second,
        s.max_abs_tau[0],
        s.max_abs_tau[1],
    );
    println!(
        "  wrote {0}/log.csv, {0}/summary.json, {0}/error.svg",
        dir.display()
    );
    Ok(())
}

fn run_paper(base: &Scenario, out: Option<&Path>) -> Result<(), String> {
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("out").join("paper"));
    let runs = paper_cases::run_all(base).map_err(|e| e.to_string())?;
    let table = paper_cases::markdown(base, &runs);
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let path = dir.join("paper.md");
    std::fs::write(&path, &table).map_err(|e| e.to_string())?;
    let summaries: Vec<_> = runs.iter().map(|r| &r.summary).collect();
    let json = serde_json::to_string_pretty(&summaries).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("paper.json"), json).map_err(|e| e.to_string())?;
    print!("{table}");
    println!("wrote {} and paper.json", path.display());
    Ok(())
}
