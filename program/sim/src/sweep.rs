//! `armloop sweep`: a scenario's parameters over a grid (any field, by the dotted path the
//! error messages use), every point validated before anything runs, the points run in
//! parallel through `sim`, one row of metrics each (`results.csv`), a `summary.json` and a
//! map (`map.svg`). The mechanism (grid, shards, runner, resumable results, merge) is
//! `armloop-sweep`; this file is what a point of a scenario means: its columns
//! ([`SCHEMA`]: the statuses a point can have, which metrics are numbers), and how it runs.
//!
//! A sweep holds its `--out` as `sim` and `run` hold theirs (`armloop.lock`), and so does a
//! merge; a SIGINT or SIGTERM stops it between points and inside one (a point stopped mid-way
//! is not written, and runs again on a resume), and what finished is written.
use armloop_log::Summarizer;
use armloop_plant::Status;
use armloop_scenario::Base;
use armloop_scenario::{JacobianErrorSpec, LawKind, Scenario, ScenarioError};
use armloop_sweep::grid::{Grid, Shard, Value};
use armloop_sweep::results::{self, Cell, Manifest, Metric, Results, Row};
use armloop_sweep::run::RunError;
use armloop_sweep::Error;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The metric columns of `results.csv`, after the parameters.
pub const METRICS: [&str; 9] = [
    "status",
    "diverged_at",
    "overshoot",
    "overshoot_time",
    "settling_time",
    "rms_last_second",
    "max_abs_tau",
    "tau_noise",
    "simulated_s",
];

/// The statuses a point can have ([`PointResult::status`]).
pub const STATUSES: [&str; 5] = ["ok", "diverged", "safe stop", "off track", "ringing"];

/// The metric columns with what their cells hold: what a row read back (a resume, a merge)
/// is checked against.
pub const SCHEMA: [Metric; 9] = [
    Metric {
        name: "status",
        cell: Cell::OneOf(&STATUSES),
    },
    Metric {
        name: "diverged_at",
        cell: Cell::OptionalNumber,
    },
    Metric {
        name: "overshoot",
        cell: Cell::Number,
    },
    Metric {
        name: "overshoot_time",
        cell: Cell::OptionalNumber,
    },
    Metric {
        name: "settling_time",
        cell: Cell::OptionalNumber,
    },
    Metric {
        name: "rms_last_second",
        cell: Cell::Number,
    },
    Metric {
        name: "max_abs_tau",
        cell: Cell::Number,
    },
    Metric {
        name: "tau_noise",
        cell: Cell::Number,
    },
    Metric {
        name: "simulated_s",
        cell: Cell::Number,
    },
];

/// What one point gave.
#[derive(Clone, Debug, PartialEq)]
pub struct PointResult {
    /// `ok`, `diverged` or `safe stop` (the safety layer's reflex or a limit ended the run).
    pub status: &'static str,
    /// When it diverged or the safe stop began, s.
    pub diverged_at: Option<f64>,
    /// Overshoot of the position error (the `norm` axis of `summary.json`), m.
    pub overshoot: f64,
    /// When, s.
    pub overshoot_time: Option<f64>,
    /// Settling time to 2 %, s.
    pub settling_time: Option<f64>,
    /// RMS of the position error over the last second, m.
    pub rms_last_second: f64,
    /// Largest |τ| over the joints, N·m.
    pub max_abs_tau: f64,
    /// RMS of the torque's change per tick over the last second, N·m.
    pub tau_noise: f64,
    /// Simulated time run, s.
    pub simulated_s: f64,
}

impl PointResult {
    /// The CSV cells (shortest round-trip decimals; empty for none).
    pub fn cells(&self) -> Vec<String> {
        let o = |x: Option<f64>| x.map_or(String::new(), |x| x.to_string());
        vec![
            self.status.to_string(),
            o(self.diverged_at),
            self.overshoot.to_string(),
            o(self.overshoot_time),
            o(self.settling_time),
            self.rms_last_second.to_string(),
            self.max_abs_tau.to_string(),
            self.tau_noise.to_string(),
            self.simulated_s.to_string(),
        ]
    }
}

/// Runs one point (a whole `sim`, streamed: constant memory).
///
/// # Errors
/// The scenario's arms or controller cannot be built.
pub fn run_point(sc: &Scenario) -> Result<PointResult, ScenarioError> {
    // Never stopped, so never None.
    Ok(run_point_until(sc, &|| false)?.unwrap_or_else(|| unreachable!("not stopped")))
}

/// [`run_point`], asking `stop` after each tick: None if it said stop before the run ended
/// (the point is not done).
///
/// # Errors
/// The scenario's arms or controller cannot be built.
pub fn run_point_until(
    sc: &Scenario,
    stop: &dyn Fn() -> bool,
) -> Result<Option<PointResult>, ScenarioError> {
    let (n, d) = sc.dims();
    let mut s = Summarizer::new(n, d).with_bound(sc.tracking_bound());
    let mut stopped = false;
    let (status, safety) = crate::simulate_each(sc, &mut |r| {
        s.push(r);
        stopped = stop();
        !stopped
    })?;
    if stopped {
        return Ok(None);
    }
    let sum = s.finish(&sc.name, status, Some(safety));
    let latched = sum.safe_stop.as_ref().filter(|st| st.cause.is_some());
    let (status, at) = match status {
        Status::Diverged(dv) => ("diverged", Some(dv.t)),
        Status::Ok => match (latched, &sum.off_track) {
            (Some(st), _) => ("safe stop", Some(st.t)),
            (None, Some(o)) => ("off track", Some(o.t)),
            (None, None) if sum.ringing.is_some() => ("ringing", None),
            (None, None) => ("ok", None),
        },
    };
    Ok(Some(PointResult {
        status,
        diverged_at: at,
        overshoot: sum.norm.overshoot,
        overshoot_time: sum.norm.overshoot_time,
        settling_time: sum.norm.settling_time,
        rms_last_second: sum.norm.rms_last_second,
        max_abs_tau: sum.max_abs_tau.iter().cloned().fold(0.0, f64::max),
        tau_noise: sum.tau_noise,
        simulated_s: sum.duration,
    }))
}

/// What `summary.json` of a sweep holds.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSummary {
    /// The scenario's name.
    pub scenario: String,
    /// Points in the grid.
    pub points: usize,
    /// Points in this directory's results.
    pub done: usize,
    /// Points by status.
    pub by_status: std::collections::BTreeMap<String, usize>,
    /// Threads of this run (0 for a merge).
    pub threads: usize,
    /// Points run now, their wall time, points per second and simulated seconds per second
    /// per thread (None for a merge).
    pub throughput: Option<Throughput>,
    /// For a (k, λ) grid of the scalar Jacobian error and the paper's law: the points on the
    /// wrong side of the analytic boundary k = 1 − λ/2.
    pub boundary: Option<Boundary>,
    /// The files of the directory this invocation wrote or kept, by name (`map.svg` only
    /// when it was drawn: a complete grid with two numeric axes). Not in `summary.json`.
    #[serde(skip)]
    pub wrote: Vec<String>,
    /// A signal stopped the sweep before every point of its shard ran (run it again to
    /// resume). Not in `summary.json` (its `done` below `points` says as much).
    #[serde(skip)]
    pub interrupted: bool,
}

/// How fast a sweep ran.
#[derive(Clone, Debug, Serialize)]
pub struct Throughput {
    /// Points run in this invocation.
    pub points: usize,
    /// Wall time, s.
    pub wall_s: f64,
    /// Points per second.
    pub points_per_s: f64,
    /// Simulated seconds per wall second per thread.
    pub simulated_s_per_s_per_thread: f64,
}

/// The stability map against the theory.
#[derive(Clone, Debug, Serialize)]
pub struct Boundary {
    /// Points compared.
    pub points: usize,
    /// Points the theory calls stable (g = λ/(1 − k) < 2) that did not finish `ok`, or that it
    /// calls unstable that did.
    pub wrong_side: Vec<(f64, f64, String)>,
    /// Points on the boundary itself (|g − 2| < 1e-9: |1 − g| = 1, marginal), with how they
    /// ended; neither side claims them.
    pub on_boundary: Vec<(f64, f64, String)>,
}

/// The axes the analytic boundary speaks of, if the grid has them and the base scenario is
/// the scalar error under the paper's law: (index of k, index of λ).
pub fn boundary_axes(grid: &Grid, sc: &Scenario) -> Option<(usize, usize)> {
    let k = grid
        .axes
        .iter()
        .position(|a| a.path == "jacobian_error.k")?;
    let l = grid
        .axes
        .iter()
        .position(|a| a.path == "controller.relaxation")?;
    let law_swept = grid.axes.iter().any(|a| a.path == "controller.law");
    let scalar = matches!(sc.jacobian_error, JacobianErrorSpec::Scalar { .. });
    (scalar && !law_swept && sc.controller.law == LawKind::Paper).then_some((k, l))
}

/// Compares `rows` with the boundary k = 1 − λ/2.
pub fn compare(grid: &Grid, rows: &[Row], k: usize, l: usize) -> Boundary {
    let mut wrong = Vec::new();
    let mut on = Vec::new();
    let num = |c: &str| c.parse::<f64>().ok();
    let mut n = 0;
    for (_, cells) in rows {
        let (Some(kv), Some(lv)) = (num(&cells[k]), num(&cells[l])) else {
            continue;
        };
        let status = &cells[grid.axes.len()];
        n += 1;
        let g = lv / (1.0 - kv);
        if (g - 2.0).abs() < 1e-9 {
            on.push((kv, lv, status.clone()));
            continue;
        }
        let stable_theory = g < 2.0;
        if stable_theory != (status == "ok") {
            wrong.push((kv, lv, status.clone()));
        }
    }
    Boundary {
        points: n,
        wrong_side: wrong,
        on_boundary: on,
    }
}

/// Writes `summary.json`, and `map.svg` for the rows of a complete grid with two numeric
/// axes, each whole or not at all and never through a link planted at its name.
///
/// # Errors
/// A report that cannot be made or written.
pub fn finish(
    out: &Path,
    manifest: &Manifest,
    rows: &[Row],
    sc: Option<&Scenario>,
    threads: usize,
    throughput: Option<Throughput>,
    map_scale: Option<(f64, f64)>,
) -> Result<SweepSummary, Error> {
    let grid = &manifest.grid;
    let mut by_status = std::collections::BTreeMap::new();
    for (_, c) in rows {
        *by_status.entry(c[grid.axes.len()].clone()).or_insert(0) += 1;
    }
    let bk = sc.and_then(|sc| boundary_axes(grid, sc));
    let boundary = bk.map(|(k, l)| compare(grid, rows, k, l));
    let numeric: Vec<usize> = (0..grid.axes.len())
        .filter(|&i| {
            grid.axes[i]
                .values
                .iter()
                .all(|v| matches!(v, Value::Num(_)))
        })
        .collect();
    let map = numeric.len() >= 2 && rows.len() == grid.len();
    let mut wrote: Vec<String> = ["results.csv", "sweep.json", "summary.json"]
        .map(String::from)
        .to_vec();
    if map {
        wrote.push("map.svg".into());
    }
    let summary = SweepSummary {
        scenario: manifest.label.clone(),
        points: grid.len(),
        done: rows.len(),
        by_status,
        threads,
        throughput,
        boundary,
        wrote,
        interrupted: false,
    };
    let report = |what: &str, why: String| Error::Report {
        what: what.into(),
        why,
    };
    let json = serde_json::to_string_pretty(&summary)
        .map_err(|e| report("summary.json", e.to_string()))?;
    armloop_io::out::write_atomic(&out.join("summary.json"), json.as_bytes())?;
    if map {
        // Drawn into a string and written whole (`write_sweep_map` writes through
        // `armloop_io::out::write_atomic`).
        armloop_log::write_sweep_map(
            &out.join("map.svg"),
            &format!("{}: RMS error over the last second", manifest.label),
            grid,
            rows,
            (numeric[0], numeric[1]),
            bk,
            map_scale,
        )
        .map_err(|e| report("map.svg", e.to_string()))?;
    }
    Ok(summary)
}

/// `armloop sweep`: validates every point, then, holding `out` (`armloop.lock`), runs this
/// shard's points not yet in `out` on `threads` threads (0: one per CPU; at most
/// [`armloop_sweep::run::MAX_THREADS_PER_CPU`] per CPU). A SIGINT or SIGTERM stops it between
/// points and inside one: what finished is written, and the summary says `interrupted`.
///
/// # Errors
/// Bad input ([`Error::is_bad_input`]: the grid, a point, `threads`, a results directory
/// that holds another sweep or a bad row), `out` held by another run, a point that cannot
/// run, or a file that cannot be written.
pub fn sweep(
    sc: &Scenario,
    dir: &Path,
    grid: Grid,
    shard: Shard,
    threads: usize,
    out: &Path,
    map_scale: Option<(f64, f64)>,
) -> Result<SweepSummary, Error> {
    // SIGINT or SIGTERM from here on: stop between points and inside one.
    armloop_rt::os::stop_flag();
    grid.validate()?;
    let threads = armloop_sweep::run::threads(threads)?;
    let base = Base::new(sc, dir).map_err(|e| Error::Scenario(e.into()))?;
    let indices: Vec<usize> = shard.indices(grid.len()).collect();
    // Every point first: a bad path or value is one line before anything runs.
    for &i in &indices {
        base.at(&grid.axes, &grid.point(i))
            .map_err(|e| Error::Scenario(e.into()))?;
    }
    let manifest = Manifest {
        grid: grid.clone(),
        shard,
        metrics: METRICS.iter().map(|s| s.to_string()).collect(),
        label: base.name().to_string(),
    };
    let _lock = armloop_io::out::OutputLock::acquire(out)?;
    let mut results = Results::open(out, &manifest, &SCHEMA)?;
    let todo: Vec<usize> = indices
        .iter()
        .copied()
        .filter(|i| !results.done.contains(i))
        .collect();
    let stop = armloop_rt::os::stop_requested;
    let t0 = std::time::Instant::now();
    let mut simulated = 0.0;
    let ran = armloop_sweep::run::run(
        &todo,
        threads,
        |i| {
            let values = grid.point(i);
            let point = base
                .at(&grid.axes, &values)
                .map_err(|e| Error::Scenario(e.into()))
                .and_then(|sc| run_point_until(&sc, &stop).map_err(|e| Error::Point(e.into())));
            match point {
                // Stopped mid-way: not done, it runs again on a resume.
                Ok(None) => None,
                Ok(Some(r)) => {
                    let mut cells: Vec<String> = values.iter().map(|v| v.to_string()).collect();
                    cells.extend(r.cells());
                    Some(Ok((cells, r.simulated_s)))
                }
                Err(e) => Some(Err(e)),
            }
        },
        stop,
        |i, r: Result<(Vec<String>, f64), Error>| {
            let (cells, s) = r?;
            simulated += s;
            results.push(i, &cells)
        },
    )
    .map_err(|e| match e {
        RunError::Threads { asked, max } => Error::Threads {
            asked,
            max,
            cpus: armloop_sweep::run::cpus(),
        },
        RunError::Pool(e) => Error::Pool(e),
        RunError::Done(e) => e,
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let throughput = (ran.done > 0).then(|| Throughput {
        points: ran.done,
        wall_s: wall,
        points_per_s: ran.done as f64 / wall,
        simulated_s_per_s_per_thread: simulated / wall / threads as f64,
    });
    let rows = results::read_rows(out, &manifest, &SCHEMA)?;
    let mut s = finish(
        out,
        &manifest,
        &rows,
        Some(sc),
        threads,
        throughput,
        map_scale,
    )?;
    if ran.skipped > 0 {
        s.interrupted = true;
        eprintln!(
            "sweep: stopped by a signal with {} of {} points to go; run it again to resume",
            ran.skipped,
            indices.len()
        );
    }
    Ok(s)
}

/// `armloop sweep merge`: joins shard directories (`map_scale`: the map's colour range in
/// log₁₀ m, shared with another map; None: its own) into `out` (held as a sweep holds it),
/// every row of every shard checked.
///
/// # Errors
/// As [`results::merge`], `out` held by another run, or a file that cannot be written.
pub fn merge(
    dirs: &[PathBuf],
    sc_for_boundary: Option<&Scenario>,
    out: &Path,
    map_scale: Option<(f64, f64)>,
) -> Result<SweepSummary, Error> {
    let refs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
    let (manifest, rows) = results::merge(&refs, &SCHEMA)?;
    let _lock = armloop_io::out::OutputLock::acquire(out)?;
    let mut w = Results::open(out, &manifest, &SCHEMA)?;
    for (i, cells) in &rows {
        if !w.done.contains(i) {
            w.push(*i, cells)?;
        }
    }
    finish(out, &manifest, &rows, sc_for_boundary, 0, None, map_scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_names_the_metric_columns_in_order() {
        let names: Vec<&str> = SCHEMA.iter().map(|m| m.name).collect();
        assert_eq!(names, METRICS);
    }

    #[test]
    fn every_status_a_point_can_have_is_in_the_schema() {
        let p = PointResult {
            status: "ok",
            diverged_at: None,
            overshoot: 0.0,
            overshoot_time: None,
            settling_time: Some(0.5),
            rms_last_second: 1e-5,
            max_abs_tau: 3.0,
            tau_noise: 0.1,
            simulated_s: 1.0,
        };
        for status in STATUSES {
            let cells = PointResult {
                status,
                diverged_at: Some(0.25),
                ..p.clone()
            }
            .cells();
            for (m, c) in SCHEMA.iter().zip(&cells) {
                assert_eq!(m.cell.check(c), Ok(()), "{}: {c}", m.name);
            }
        }
        assert!(SCHEMA[0].cell.check("pwned").is_err());
    }
}
