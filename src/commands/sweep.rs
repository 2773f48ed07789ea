//! `armloop sweep`: scenario fields over a grid, and `sweep merge` of its shards.
use super::{load, CliError, INTERRUPTED};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

/// Arguments of `armloop sweep`.
#[derive(Args)]
pub(crate) struct SweepArgs {
    #[command(subcommand)]
    merge: Option<SweepCommand>,
    /// Scenario file (TOML): the base every point changes.
    scenario: Option<PathBuf>,
    /// An axis: `path=start:stop:step` or `path=a,b,c` (paths as the scenario's errors name
    /// them, e.g. jacobian_error.k, controller.relaxation, controller.law). Repeatable.
    #[arg(long)]
    grid: Vec<String>,
    /// Output directory (results.csv, sweep.json, summary.json, map.svg); a stopped sweep run
    /// again on it resumes.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only shard I of N (0 ≤ I < N: points whose index is I mod N).
    #[arg(long)]
    shard: Option<String>,
    /// Threads (default: one per CPU; at most 4 per CPU, more is refused with exit code 2).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// The map's colour range, log₁₀ of the RMS error in m, `LO:HI` (e.g. -5.2:-3.5): give two
    /// maps the same to compare them (default: each map its own range).
    #[arg(long, value_parser = map_scale, allow_hyphen_values = true)]
    map_scale: Option<(f64, f64)>,
}

/// `--map-scale LO:HI`: finite, LO < HI.
fn map_scale(text: &str) -> Result<(f64, f64), String> {
    let (lo, hi) = text
        .split_once(':')
        .ok_or_else(|| format!("`{text}`: give LO:HI, log10 of the RMS error in m"))?;
    let (lo, hi): (f64, f64) = match (lo.trim().parse(), hi.trim().parse()) {
        (Ok(l), Ok(h)) => (l, h),
        _ => return Err(format!("`{text}`: LO and HI must be numbers")),
    };
    if lo.is_finite() && hi.is_finite() && lo < hi {
        Ok((lo, hi))
    } else {
        Err(format!("`{text}`: needs finite LO < HI"))
    }
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Join the shards of one sweep; reports what is missing or given twice.
    Merge {
        /// The shards' output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// The base scenario, for the stability boundary in the summary and map.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// The map's colour range, log₁₀ of the RMS error in m, `LO:HI`.
        #[arg(long, value_parser = map_scale, allow_hyphen_values = true)]
        map_scale: Option<(f64, f64)>,
    },
}

/// `armloop sweep`.
pub(crate) fn run(a: SweepArgs) -> Result<(), CliError> {
    use armloop_sweep::grid::{Axis, Grid, Shard};
    let print = |s: &armloop_sim::sweep::SweepSummary, out: &Path| {
        println!(
            "{}: {} of {} points; {}",
            s.scenario,
            s.done,
            s.points,
            s.by_status
                .iter()
                .map(|(k, v)| format!("{v} {k}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(t) = &s.throughput {
            println!(
                "{} points in {:.1} s on {} thread(s): {:.1} points/s, {:.0} simulated s/s per thread",
                t.points, t.wall_s, s.threads, t.points_per_s, t.simulated_s_per_s_per_thread
            );
        }
        if let Some(b) = &s.boundary {
            println!(
                "against k = 1 − λ/2: {} of {} points on the wrong side, {} on the boundary itself",
                b.wrong_side.len(),
                b.points,
                b.on_boundary.len()
            );
        }
        println!("wrote {}/{{{}}}", out.display(), s.wrote.join(","));
    };
    // A shard, row, grid, point or manifest that is refused is bad input (found before
    // anything runs); a directory held by another run, a point that cannot run or a disk
    // that cannot be written is a failure.
    let refused = |e: armloop_sweep::Error| {
        if e.is_bad_input() {
            CliError::input(e)
        } else {
            CliError::failed(e)
        }
    };
    if let Some(SweepCommand::Merge {
        dirs,
        out,
        scenario,
        map_scale,
    }) = a.merge
    {
        let sc = scenario.as_deref().map(load).transpose()?;
        let s = armloop_sim::sweep::merge(&dirs, sc.as_ref(), &out, map_scale).map_err(refused)?;
        print(&s, &out);
        return Ok(());
    }
    let scenario = a
        .scenario
        .ok_or_else(|| CliError::input("sweep needs a scenario file (or `sweep merge DIR...`)"))?;
    let sc = load(&scenario)?;
    let axes = a
        .grid
        .iter()
        .map(|g| Axis::parse(g).map_err(CliError::input))
        .collect::<Result<Vec<_>, _>>()?;
    if axes.is_empty() {
        return Err(CliError::input(
            "--grid: at least one axis (path=start:stop:step or path=a,b,c)",
        ));
    }
    let shard = match a.shard.as_deref().map(Shard::parse) {
        None => Shard::ALL,
        Some(s) => s.map_err(CliError::input)?,
    };
    let out = a
        .out
        .unwrap_or_else(|| armloop_io::out::default_dir(&sc.name, "-sweep"));
    let dir = scenario.parent().map(Path::to_path_buf).unwrap_or_default();
    let s = armloop_sim::sweep::sweep(
        &sc,
        &dir,
        Grid::new(axes),
        shard,
        a.threads,
        &out,
        a.map_scale,
    )
    .map_err(refused)?;
    print(&s, &out);
    if s.interrupted {
        Err(CliError::Exit(INTERRUPTED))
    } else {
        Ok(())
    }
}
