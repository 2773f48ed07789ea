//! What a run writes: the per-tick CSV, `summary.json` and the error plot.
use armloop_plant::{RunResult, Status, TickRecord};
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// Step-response figures of one error signal.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct AxisSummary {
    /// e at t = 0, m (for `norm`: |e(0)|).
    pub initial: f64,
    /// Peak excursion opposite to the initial error, m: max of −sign(e0)·e (for `norm`: of
    /// −e·e0/|e0|); 0 when the error never crosses to the other side.
    pub overshoot: f64,
    /// When the overshoot peak occurs, s (None without overshoot).
    pub overshoot_time: Option<f64>,
    /// First time after which |e| stays within 2 % of |e(0)| (norm of the vector error), s;
    /// None if it has not settled by the end of the run.
    pub settling_time: Option<f64>,
    /// RMS of e over the last second of the run, m.
    pub rms_last_second: f64,
    /// Largest |e| over the run, m.
    pub max_abs: f64,
}

/// The figures of a run.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub name: String,
    /// "ok", or "diverged at t = …: reason".
    pub status: String,
    /// Whether the run completed.
    pub ok: bool,
    /// Simulated time covered by the records, s.
    pub duration: f64,
    /// Error along x.
    pub x: AxisSummary,
    /// Error along y.
    pub y: AxisSummary,
    /// The vector error.
    pub norm: AxisSummary,
    /// Largest |τ| per joint, N·m.
    pub max_abs_tau: [f64; 2],
    /// Ticks with each controller flag: singular, saturated, fallback.
    pub flagged_ticks: FlagCounts,
}

/// How many ticks carried each flag.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct FlagCounts {
    /// Ĵ damped near a singularity.
    pub singular: u64,
    /// Torque clipped.
    pub saturated: u64,
    /// Fallback output after a non-finite input or output.
    pub fallback: u64,
}

fn error_of(r: &TickRecord<f64, 2>) -> [f64; 2] {
    [
        r.out.reference[0] - r.meas.x[0],
        r.out.reference[1] - r.meas.x[1],
    ]
}

/// Settling band: 2 % of the initial error norm, or 1 mm when the run starts on the reference.
fn band(e0: f64) -> f64 {
    if e0 > 0.0 {
        0.02 * e0
    } else {
        1e-3
    }
}

fn axis_summary(t: &[f64], e: &[f64], signed_ref: f64, band: f64) -> AxisSummary {
    let end = t.last().copied().unwrap_or(0.0);
    let initial = e.first().copied().unwrap_or(0.0);
    let mut overshoot = 0.0;
    let mut overshoot_time = None;
    if signed_ref != 0.0 {
        for (ti, ei) in t.iter().zip(e) {
            let opp = -ei * signed_ref.signum();
            if opp > overshoot {
                overshoot = opp;
                overshoot_time = Some(*ti);
            }
        }
    }
    let last_out = e.iter().rposition(|v| v.abs() > band);
    let settling_time = match last_out {
        None => Some(0.0),
        Some(i) if i + 1 < t.len() => Some(t[i + 1]),
        Some(_) => None,
    };
    let tail: Vec<f64> = t
        .iter()
        .zip(e)
        .filter(|(ti, _)| **ti >= end - 1.0)
        .map(|(_, v)| *v)
        .collect();
    let rms = if tail.is_empty() {
        0.0
    } else {
        (tail.iter().map(|v| v * v).sum::<f64>() / tail.len() as f64).sqrt()
    };
    AxisSummary {
        initial,
        overshoot,
        overshoot_time,
        settling_time,
        rms_last_second: rms,
        max_abs: e.iter().fold(0.0, |m, v| m.max(v.abs())),
    }
}

/// Computes the summary of a run.
pub fn summarize(name: &str, run: &RunResult<f64, 2>) -> Summary {
    let t: Vec<f64> = run.records.iter().map(|r| r.meas.t).collect();
    let e: Vec<[f64; 2]> = run.records.iter().map(error_of).collect();
    let e0 = e.first().copied().unwrap_or([0.0; 2]);
    let n0 = (e0[0] * e0[0] + e0[1] * e0[1]).sqrt();
    let b = band(n0);
    let ex: Vec<f64> = e.iter().map(|v| v[0]).collect();
    let ey: Vec<f64> = e.iter().map(|v| v[1]).collect();
    let en: Vec<f64> = e
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
        .collect();
    // Along the initial error direction: the vector analogue of a signed error.
    let ep: Vec<f64> = if n0 > 0.0 {
        e.iter()
            .map(|v| (v[0] * e0[0] + v[1] * e0[1]) / n0)
            .collect()
    } else {
        en.clone()
    };
    let mut norm = axis_summary(&t, &ep, if n0 > 0.0 { 1.0 } else { 0.0 }, b);
    let ns = axis_summary(&t, &en, 0.0, b);
    norm.initial = n0;
    norm.settling_time = ns.settling_time;
    norm.rms_last_second = ns.rms_last_second;
    norm.max_abs = ns.max_abs;
    let mut max_abs_tau = [0.0f64; 2];
    let mut flags = FlagCounts::default();
    for r in &run.records {
        for (m, tau) in max_abs_tau.iter_mut().zip(r.out.tau.iter()) {
            *m = m.max(tau.abs());
        }
        flags.singular += u64::from(r.out.flags & 1 != 0);
        flags.saturated += u64::from(r.out.flags & 2 != 0);
        flags.fallback += u64::from(r.out.flags & 16 != 0);
    }
    let (status, ok) = match run.status {
        Status::Ok => ("ok".to_string(), true),
        Status::Diverged(d) => (d.to_string(), false),
    };
    Summary {
        name: name.into(),
        status,
        ok,
        duration: t.last().copied().unwrap_or(0.0),
        x: axis_summary(&t, &ex, e0[0], b),
        y: axis_summary(&t, &ey, e0[1], b),
        norm,
        max_abs_tau,
        flagged_ticks: flags,
    }
}

/// One CSV row: every logged quantity of a tick, flat.
#[derive(Serialize)]
struct Row {
    t: f64,
    q1: f64,
    q2: f64,
    qd1: f64,
    qd2: f64,
    qdd1: f64,
    qdd2: f64,
    x1: f64,
    x2: f64,
    xd1: f64,
    xd2: f64,
    xdd1: f64,
    xdd2: f64,
    xref1: f64,
    xref2: f64,
    e1: f64,
    e2: f64,
    e_norm: f64,
    tau1: f64,
    tau2: f64,
    flags: u16,
}

/// Writes the per-tick CSV.
pub fn write_csv(path: &Path, run: &RunResult<f64, 2>) -> std::io::Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    for r in &run.records {
        let m = &r.meas;
        let e = error_of(r);
        w.serialize(Row {
            t: m.t,
            q1: m.q[0],
            q2: m.q[1],
            qd1: m.qd[0],
            qd2: m.qd[1],
            qdd1: m.qdd[0],
            qdd2: m.qdd[1],
            x1: m.x[0],
            x2: m.x[1],
            xd1: m.xd[0],
            xd2: m.xd[1],
            xdd1: m.xdd[0],
            xdd2: m.xdd[1],
            xref1: r.out.reference[0],
            xref2: r.out.reference[1],
            e1: e[0],
            e2: e[1],
            e_norm: (e[0] * e[0] + e[1] * e[1]).sqrt(),
            tau1: r.out.tau[0],
            tau2: r.out.tau[1],
            flags: r.out.flags,
        })
        .map_err(std::io::Error::other)?;
    }
    w.flush()
}

/// Writes `summary.json`.
pub fn write_summary(path: &Path, s: &Summary) -> std::io::Result<()> {
    let mut f = std::fs::File::create(path)?;
    serde_json::to_writer_pretty(&mut f, s).map_err(std::io::Error::other)?;
    writeln!(f)
}

/// A plotted curve: its label, colour and what it takes from the error vector.
type Series = (
    &'static str,
    plotters::style::RGBColor,
    fn(&[f64; 2]) -> f64,
);

/// The legend box both plots use.
fn draw_legend<'a, DB, CT>(
    chart: &mut plotters::chart::ChartContext<'a, DB, CT>,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB: plotters::prelude::DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
{
    use plotters::prelude::*;
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()?;
    Ok(())
}

/// Draws the error against time (x, y and |e|) as SVG, like the paper's Figs 4–8.
pub fn write_plot(path: &Path, title: &str, run: &RunResult<f64, 2>) -> std::io::Result<()> {
    use plotters::prelude::*;
    let pts: Vec<(f64, [f64; 2])> = run
        .records
        .iter()
        .map(|r| (r.meas.t, error_of(r)))
        .collect();
    let t_end = pts.last().map(|p| p.0).unwrap_or(1.0).max(1e-3);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for (_, e) in &pts {
        let n = (e[0] * e[0] + e[1] * e[1]).sqrt();
        lo = lo.min(e[0]).min(e[1]);
        hi = hi.max(e[0]).max(e[1]).max(n);
    }
    let pad = 0.05 * (hi - lo).max(1e-6);
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("position error [m]")
            .draw()?;
        let series: [Series; 3] = [
            ("e_x", BLUE, |e| e[0]),
            ("e_y", RED, |e| e[1]),
            ("|e|", BLACK, |e| (e[0] * e[0] + e[1] * e[1]).sqrt()),
        ];
        for (name, color, f) in series {
            chart
                .draw_series(LineSeries::new(pts.iter().map(|(t, e)| (*t, f(e))), color))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        draw_legend(&mut chart)?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| std::io::Error::other(e.to_string()))
}

/// Writes the CSV, the summary and the plot of a run into `dir`.
pub fn write_all(dir: &Path, name: &str, run: &RunResult<f64, 2>) -> std::io::Result<Summary> {
    std::fs::create_dir_all(dir)?;
    let s = summarize(name, run);
    write_csv(&dir.join("log.csv"), run)?;
    write_summary(&dir.join("summary.json"), &s)?;
    write_plot(
        &dir.join("error.svg"),
        &format!("{name}: task-space error"),
        run,
    )?;
    Ok(s)
}

/// Draws latency histograms (log-spaced buckets, µs on a log axis) as SVG: one series per
/// named histogram, counts on a log axis so the tail stays visible.
pub fn write_latency_plot(
    path: &Path,
    title: &str,
    series: &[(&str, &[(f64, u64)])],
) -> std::io::Result<()> {
    use plotters::prelude::*;
    let (mut lo, mut hi, mut top) = (f64::MAX, 1.0f64, 1u64);
    for (_, b) in series {
        for (x, c) in b.iter() {
            lo = lo.min(*x);
            hi = hi.max(*x);
            top = top.max(*c);
        }
    }
    if lo == f64::MAX {
        lo = 0.1;
    }
    let colors = [BLUE, RED, BLACK, GREEN, MAGENTA];
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(
                (lo.max(0.01) * 0.8..hi * 1.25).log_scale(),
                (0.8..top as f64 * 2.0).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc("latency [µs]")
            .y_desc("count")
            .draw()?;
        for (i, (name, b)) in series.iter().enumerate() {
            let color = colors[i % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    b.iter().map(|(x, c)| (*x, *c as f64)),
                    color,
                ))?
                .label(*name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        draw_legend(&mut chart)?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| std::io::Error::other(e.to_string()))
}
