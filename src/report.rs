//! What a run writes: the per-tick CSV, `summary.json` and the error plot, for any arm.
use armloop_controller::Flags;
use armloop_plant::{RunResult, Status, TickRecord};
use armloop_shared::task_error;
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

/// One logged tick of any arm: the measurement, the reference, the task error and the torque.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Tick index.
    pub k: u64,
    /// Simulated time, s.
    pub t: f64,
    /// q, q̇, q̈ (N each).
    pub q: Vec<f64>,
    /// q̇.
    pub qd: Vec<f64>,
    /// q̈.
    pub qdd: Vec<f64>,
    /// X, Ẋ, Ẍ (D each).
    pub x: Vec<f64>,
    /// Ẋ.
    pub xd: Vec<f64>,
    /// Ẍ.
    pub xdd: Vec<f64>,
    /// Xd.
    pub reference: Vec<f64>,
    /// The task error e(Xd, X).
    pub e: Vec<f64>,
    /// τ (N).
    pub tau: Vec<f64>,
    /// Controller flags.
    pub flags: u16,
}

impl Row {
    /// The row of a typed record.
    pub fn of<const N: usize, const D: usize>(r: &TickRecord<f64, N, D>) -> Self {
        let v = |s: &[f64]| s.to_vec();
        let m = &r.meas;
        Self {
            k: r.k,
            t: m.t,
            q: v(m.q.as_slice()),
            qd: v(m.qd.as_slice()),
            qdd: v(m.qdd.as_slice()),
            x: v(m.x.as_slice()),
            xd: v(m.xd.as_slice()),
            xdd: v(m.xdd.as_slice()),
            reference: v(r.out.reference.as_slice()),
            e: v(task_error(&r.out.reference, &m.x).as_slice()),
            tau: v(r.out.tau.as_slice()),
            flags: r.out.flags,
        }
    }

    /// |e| of the position part (the first min(D, 3) axes), m.
    pub fn position_error(&self) -> f64 {
        self.e.iter().take(3).map(|v| v * v).sum::<f64>().sqrt()
    }

    /// The orientation error angle of a pose task, rad (0 for other tasks).
    pub fn orientation_error(&self) -> f64 {
        self.e.iter().skip(3).map(|v| v * v).sum::<f64>().sqrt()
    }
}

/// A run of any arm: its rows and how it ended.
#[derive(Clone, Debug)]
pub struct Log {
    /// Joints.
    pub n: usize,
    /// Task dimensions.
    pub d: usize,
    /// One row per completed tick.
    pub rows: Vec<Row>,
    /// Ok, or where it diverged.
    pub status: Status,
    /// What the safety layer counted, where one ran.
    pub safety: Option<SafetyReport>,
}

/// The safety layer's counters at the end of a run, and the cause of a safe stop still held.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq, Eq)]
pub struct SafetyReport {
    /// The counters.
    #[serde(flatten)]
    pub counts: SafetyCountsReport,
    /// The cause of the safe stop at the end of the run, if it was in one.
    pub stopped_by: Option<&'static str>,
}

/// [`armloop_controller::safety::SafetyCounts`], serialisable.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq, Eq)]
pub struct SafetyCountsReport {
    /// Commands rejected (non-finite or over the torque limit).
    pub rejected: u64,
    /// Samples without an acceptable command.
    pub held: u64,
    /// Longest run of them.
    pub longest_miss_run: u64,
    /// Samples the rate limit changed.
    pub rate_limited: u64,
    /// Samples the torque clip changed.
    pub clipped: u64,
    /// Entries into the safe stop.
    pub safe_stops: u64,
    /// … by the divergence reflex.
    pub reflex_trips: u64,
    /// … by a position or velocity limit.
    pub limit_trips: u64,
    /// Samples in the safe stop.
    pub safe_stop_ticks: u64,
    /// Re-arms.
    pub rearms: u64,
}

impl SafetyReport {
    /// From the layer's state.
    pub fn of<const N: usize>(s: &armloop_controller::safety::SafetyState<f64, N>) -> Self {
        use armloop_controller::safety::Mode;
        let c = s.counts;
        Self {
            counts: SafetyCountsReport {
                rejected: c.rejected,
                held: c.held,
                longest_miss_run: c.longest_miss_run,
                rate_limited: c.rate_limited,
                clipped: c.clipped,
                safe_stops: c.safe_stops,
                reflex_trips: c.reflex_trips,
                limit_trips: c.limit_trips,
                safe_stop_ticks: c.safe_stop_ticks,
                rearms: c.rearms,
            },
            stopped_by: match s.mode {
                Mode::Armed => None,
                Mode::SafeStop(cause) => Some(cause.name()),
            },
        }
    }
}

impl Log {
    /// The log of a typed run.
    pub fn of<const N: usize, const D: usize>(run: &RunResult<f64, N, D>) -> Self {
        Self {
            n: N,
            d: D,
            rows: run.records.iter().map(Row::of).collect(),
            status: run.status,
            safety: None,
        }
    }
}

/// The names of the task axes: x, y (planar); x, y, z (position); x, y, z, rx, ry, rz (pose).
pub fn axis_names(d: usize) -> &'static [&'static str] {
    match d {
        2 => &["x", "y"],
        3 => &["x", "y", "z"],
        _ => &["x", "y", "z", "rx", "ry", "rz"],
    }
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
    /// Error along each task axis, named as [`axis_names`] names them.
    pub axes: Vec<(String, AxisSummary)>,
    /// The position error as a vector (for a pose: its position part), m.
    pub norm: AxisSummary,
    /// For a pose task: the orientation error angle, rad.
    pub orientation: Option<AxisSummary>,
    /// Largest |τ| per joint, N·m.
    pub max_abs_tau: Vec<f64>,
    /// Ticks with each controller and safety flag.
    pub flagged_ticks: FlagCounts,
    /// The first safe stop, if there was one: when, why and how far the arm went after it.
    pub safe_stop: Option<SafeStopSummary>,
    /// The safety layer's counters.
    pub safety: Option<SafetyReport>,
}

/// The first safe stop of a run.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct SafeStopSummary {
    /// When it began, s.
    pub t: f64,
    /// Why, if the run ended in it (a stop for misses that re-armed has none).
    pub cause: Option<&'static str>,
    /// Largest distance of the tip's position from where it was when the stop began, while
    /// the stop held, m.
    pub moved_m: f64,
    /// Largest joint excursion from where the stop began, while it held, rad (or m).
    pub moved_joint: f64,
    /// Largest distance of the tip from where it was at t = 0 up to the end of the run, m.
    pub moved_from_start_m: f64,
}

/// How many ticks carried each flag.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct FlagCounts {
    /// Ĵ damped near a singularity.
    pub singular: u64,
    /// Torque clipped (by the controller or the safety layer).
    pub saturated: u64,
    /// Fallback output after a non-finite input or output.
    pub fallback: u64,
    /// The safety layer's rate limit changed the torque.
    pub rate_limited: u64,
    /// The safety layer rejected the command.
    pub rejected: u64,
    /// No acceptable command: the last torque was held.
    pub held: u64,
    /// The safe stop held the arm.
    pub safe_stop: u64,
    /// The reference was paused for the plant's safe stop.
    pub paused: u64,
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
pub fn summarize(name: &str, run: &Log) -> Summary {
    let t: Vec<f64> = run.rows.iter().map(|r| r.t).collect();
    let p = run.d.min(3);
    let e0: Vec<f64> = run
        .rows
        .first()
        .map(|r| r.e.clone())
        .unwrap_or(vec![0.0; run.d]);
    let n0 = e0.iter().take(p).map(|v| v * v).sum::<f64>().sqrt();
    let b = band(n0);
    let en: Vec<f64> = run.rows.iter().map(Row::position_error).collect();
    // Along the initial error direction: the vector analogue of a signed error.
    let ep: Vec<f64> = if n0 > 0.0 {
        run.rows
            .iter()
            .map(|r| r.e.iter().zip(&e0).take(p).map(|(a, b)| a * b).sum::<f64>() / n0)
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
    let orientation = (run.d == 6).then(|| {
        let eo: Vec<f64> = run.rows.iter().map(Row::orientation_error).collect();
        let o0 = eo.first().copied().unwrap_or(0.0);
        axis_summary(&t, &eo, 0.0, if o0 > 0.0 { 0.02 * o0 } else { 1e-3 })
    });
    let axes = axis_names(run.d)
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let e: Vec<f64> = run.rows.iter().map(|r| r.e[i]).collect();
            (n.to_string(), axis_summary(&t, &e, e0[i], b))
        })
        .collect();
    let mut max_abs_tau = vec![0.0f64; run.n];
    let mut flags = FlagCounts::default();
    for r in &run.rows {
        for (m, tau) in max_abs_tau.iter_mut().zip(r.tau.iter()) {
            *m = m.max(tau.abs());
        }
        let has = |f: Flags| u64::from(Flags(r.flags).contains(f));
        flags.singular += has(Flags::SINGULAR);
        flags.saturated += has(Flags::SATURATED);
        flags.fallback += has(Flags::FALLBACK);
        flags.rate_limited += has(Flags::RATE_LIMITED);
        flags.rejected += has(Flags::REJECTED);
        flags.held += has(Flags::HELD);
        flags.safe_stop += has(Flags::SAFE_STOP);
        flags.paused += has(Flags::PAUSED);
    }
    let safe_stop = safe_stop_summary(run);
    let (status, ok) = match (run.status, &safe_stop) {
        (Status::Diverged(d), _) => (d.to_string(), false),
        (Status::Ok, Some(s)) if s.cause.is_some() => (
            format!(
                "safe stop at t = {:.3} s: {}",
                s.t,
                s.cause.unwrap_or_default()
            ),
            false,
        ),
        (Status::Ok, _) => ("ok".to_string(), true),
    };
    Summary {
        name: name.into(),
        status,
        ok,
        duration: t.last().copied().unwrap_or(0.0),
        axes,
        norm,
        orientation,
        max_abs_tau,
        flagged_ticks: flags,
        safe_stop,
        safety: run.safety,
    }
}

fn safe_stop_summary(run: &Log) -> Option<SafeStopSummary> {
    let first = run
        .rows
        .iter()
        .position(|r| Flags(r.flags).contains(Flags::SAFE_STOP))?;
    let p = run.d.min(3);
    let dist = |a: &[f64], b: &[f64], n: usize| {
        a.iter()
            .zip(b)
            .take(n)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    let at = &run.rows[first];
    let start = &run.rows[0];
    let held = run.rows[first..]
        .iter()
        .take_while(|r| Flags(r.flags).contains(Flags::SAFE_STOP))
        .count();
    let after = &run.rows[first..first + held];
    Some(SafeStopSummary {
        t: at.t,
        cause: run.safety.and_then(|s| s.stopped_by),
        moved_m: after
            .iter()
            .map(|r| dist(&r.x, &at.x, p))
            .fold(0.0, f64::max),
        moved_joint: after
            .iter()
            .flat_map(|r| r.q.iter().zip(&at.q).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max),
        moved_from_start_m: run
            .rows
            .iter()
            .map(|r| dist(&r.x, &start.x, p))
            .fold(0.0, f64::max),
    })
}

/// Writes the per-tick CSV: t, q1…, qd1…, qdd1…, x1…, xd1…, xdd1…, xref1…, e1…, e_norm, tau1…,
/// flags. Floats are written as the shortest decimal that parses back to the same bits.
pub fn write_csv(path: &Path, run: &Log) -> std::io::Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    let mut head = vec!["t".to_string()];
    for (name, len) in [
        ("q", run.n),
        ("qd", run.n),
        ("qdd", run.n),
        ("x", run.d),
        ("xd", run.d),
        ("xdd", run.d),
        ("xref", run.d),
        ("e", run.d),
    ] {
        head.extend((1..=len).map(|i| format!("{name}{i}")));
    }
    head.push("e_norm".into());
    head.extend((1..=run.n).map(|i| format!("tau{i}")));
    head.push("flags".into());
    w.write_record(&head)?;
    let mut buf = ryu::Buffer::new();
    let mut rec: Vec<String> = Vec::with_capacity(head.len());
    for r in &run.rows {
        rec.clear();
        let mut put = |x: f64| {
            rec.push(if x.is_finite() {
                buf.format_finite(x).to_string()
            } else {
                x.to_string()
            })
        };
        put(r.t);
        for v in [&r.q, &r.qd, &r.qdd, &r.x, &r.xd, &r.xdd, &r.reference, &r.e] {
            v.iter().for_each(|x| put(*x));
        }
        put(r.position_error());
        r.tau.iter().for_each(|x| put(*x));
        rec.push(r.flags.to_string());
        w.write_record(&rec)?;
    }
    w.flush()
}

/// Writes `summary.json`.
pub fn write_summary(path: &Path, s: &Summary) -> std::io::Result<()> {
    let mut f = std::fs::File::create(path)?;
    serde_json::to_writer_pretty(&mut f, s).map_err(std::io::Error::other)?;
    writeln!(f)
}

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

/// Draws the position error against time (each position axis and |e|) as SVG, like the
/// paper's Figs 4–8.
pub fn write_plot(path: &Path, title: &str, run: &Log) -> std::io::Result<()> {
    use plotters::prelude::*;
    let p = run.d.min(3);
    let t_end = run.rows.last().map(|r| r.t).unwrap_or(1.0).max(1e-3);
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for r in &run.rows {
        for v in r.e.iter().take(p) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        hi = hi.max(r.position_error());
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
        let colors = [BLUE, RED, GREEN];
        for (i, name) in axis_names(run.d).iter().take(p).enumerate() {
            let color = colors[i];
            chart
                .draw_series(LineSeries::new(
                    run.rows.iter().map(|r| (r.t, r.e[i])),
                    color,
                ))?
                .label(format!("e_{name}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        }
        chart
            .draw_series(LineSeries::new(
                run.rows.iter().map(|r| (r.t, r.position_error())),
                BLACK,
            ))?
            .label("|e|")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        draw_legend(&mut chart)?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| std::io::Error::other(e.to_string()))
}

/// Writes the CSV, the summary and the plot of a run into `dir`.
pub fn write_all(dir: &Path, name: &str, run: &Log) -> std::io::Result<Summary> {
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
