//! The estimator study (`armloop sim --estimator-study`): fixed λ against adaptive λ against
//! the oracle, on the paper's five cases, a tool picked up at t = 2 s and the two tool
//! scenarios, at three sensor-noise levels; the table README shows and the plot of the
//! estimate converging.
use crate::ToolError;
use armloop_log::{EstimateRow, Summarizer, Summary};
use armloop_scenario::{
    EstimatorKind, EstimatorSpec, JacobianErrorSpec, KChange, LawKind, NoiseSpec, Scenario,
};
use armloop_sim::simulate_each;
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// The three sensor-noise levels (standard deviations of q, q̇, q̈, X, Ẋ, Ẍ in rad, rad/s,
/// rad/s², m, m/s, m/s²): none; an encoder and a differentiated velocity (low); ten times
/// that (high).
pub const NOISE: [(&str, [f64; 6]); 3] = [
    ("none", [0.0; 6]),
    ("low", [1e-5, 1e-3, 0.1, 1e-5, 1e-3, 0.1]),
    ("high", [1e-4, 1e-2, 1.0, 1e-4, 1e-2, 1.0]),
];

/// How λ (or Ĵ) is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Mode {
    /// λ = 1 − k_max, no estimator.
    Fixed,
    /// `[estimator]`: λ follows the estimate inside its band.
    Adaptive,
    /// Knows the truth: λ = 1 − k for a scalar error (deadbeat), the `exact` law (Ĵ = J) for
    /// a tool.
    Oracle,
    /// The `naive` law (computed torque with Ĵ), no estimator.
    Naive,
    /// The `naive` law with Ĵ corrected by the estimate (θ̂ Ĵ for a scalar error, the learned
    /// tool for a tool): what learning alone buys.
    NaiveLearned,
    /// The `naive` law with Broyden's Ĵ, (I + C) Ĵ: learning without the error's structure.
    NaiveBroyden,
}

/// The modes, in the table's order.
pub const MODES: [Mode; 6] = [
    Mode::Naive,
    Mode::NaiveLearned,
    Mode::NaiveBroyden,
    Mode::Fixed,
    Mode::Adaptive,
    Mode::Oracle,
];

/// What the true Jacobian error is, where it is scalar.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Truth {
    /// k, and its change (at, k') if it has one.
    Scalar {
        /// k.
        k: f64,
        /// (at, k').
        change: Option<(f64, f64)>,
    },
    /// An unknown tool: the offset of the plant's task point from the controller's, in the
    /// tip frame, m (None: not a plain offset).
    Tool(Option<[f64; 3]>),
}

impl Truth {
    /// The true k at time t.
    pub fn k_at(&self, t: f64) -> Option<f64> {
        match *self {
            Truth::Scalar {
                change: Some((at, k)),
                ..
            } if t >= at => Some(k),
            Truth::Scalar { k, .. } => Some(k),
            Truth::Tool(_) => None,
        }
    }

    /// How far a report is from the truth at time t: |k̂ − k| for a scalar error, |p̂ − p|
    /// (m) for a tool; and the threshold of "within" (0.01, 1 mm).
    pub fn error(&self, e: &EstimateRow, t: f64) -> Option<(f64, f64)> {
        match (self, e.tool) {
            (Truth::Tool(Some(p)), Some(q)) => Some((
                p.iter()
                    .zip(q)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
                    .sqrt(),
                1e-3,
            )),
            (Truth::Tool(_), _) => None,
            _ => self.k_at(t).map(|k| ((e.k_hat - k).abs(), 0.01)),
        }
    }

    fn of(sc: &Scenario) -> Self {
        match &sc.jacobian_error {
            JacobianErrorSpec::Scalar { k, change } => Truth::Scalar {
                k: *k,
                change: change.map(|c| (c.at, c.k)),
            },
            _ => {
                // The plant's tool against the one the controller believes in (a plain offset
                // when the believed one, if any, has no rotation).
                let plant = sc.arm.tool.map_or([0.0; 3], |t| t.xyz);
                let believed = match &sc.jacobian_error {
                    JacobianErrorSpec::Parametric { tool, .. } => *tool,
                    _ => None,
                };
                Truth::Tool(match believed {
                    None => Some(plant),
                    Some(b) if b.rpy == [0.0; 3] => Some([
                        plant[0] - b.xyz[0],
                        plant[1] - b.xyz[1],
                        plant[2] - b.xyz[2],
                    ]),
                    Some(_) => None,
                })
            }
        }
    }
}

/// One case of the study: a scenario without an estimator, with its λ prior k_max.
#[derive(Clone, Debug)]
pub struct Case {
    /// Its name in the table.
    pub name: String,
    /// The scenario (its `[estimator]` and relaxation are set per mode).
    pub scenario: Scenario,
}

/// The study's cases: the paper's five (gains swapped, as `scenarios/paper.toml` reads them), a
/// tool picked up at t = 2 s on the default circle (k = 0.3 → 0.7), and `panda-tool`,
/// `ur5-tool` from `dir` (with k_max = 0.5: the prior that the tool changes the Jacobian by
/// less than half).
pub fn cases(paper: &Scenario, default: &Scenario, dir: &Path) -> Result<Vec<Case>, ToolError> {
    use crate::paper_cases::{case_scenario, Reading, CASES};
    let mut out = Vec::new();
    for (i, c) in CASES.iter().enumerate() {
        let sc = case_scenario(paper, i, Reading::Swapped, 2);
        let (kp, kv) = Reading::Swapped.gains(c);
        out.push(Case {
            name: format!("paper {} (k = {}, Kp = {kp}, Kv = {kv})", i + 1, c.k),
            scenario: sc,
        });
    }
    let mut pick = default.clone();
    pick.name = "tool-pickup".into();
    pick.jacobian_error = JacobianErrorSpec::Scalar {
        k: 0.3,
        change: Some(KChange {
            at: 2.0,
            k: 0.7,
            relaxation: None,
        }),
    };
    out.push(Case {
        name: "tool picked up at 2 s (k = 0.3 → 0.7)".into(),
        scenario: pick,
    });
    for name in ["panda-tool", "ur5-tool"] {
        let path = dir.join(format!("{name}.toml"));
        let mut sc = Scenario::load(&path).map_err(|error| ToolError::ScenarioIn {
            name: path.display().to_string(),
            error,
        })?;
        sc.controller.k_max = 0.5;
        out.push(Case {
            name: format!("{name} (unknown 10 cm tool)"),
            scenario: sc,
        });
    }
    Ok(out)
}

/// The scenario of a case in a mode at a noise level.
pub fn variant(case: &Case, mode: Mode, noise: usize) -> Scenario {
    let mut sc = case.scenario.clone();
    let n = NOISE[noise].1;
    sc.noise = NoiseSpec {
        seed: 7,
        q: n[0],
        qd: n[1],
        qdd: n[2],
        x: n[3],
        xd: n[4],
        xdd: n[5],
    };
    sc.controller.law = LawKind::Paper;
    sc.controller.literal = false;
    sc.controller.relaxation = None;
    sc.estimator = None;
    let truth = Truth::of(&sc);
    match mode {
        Mode::Fixed => {}
        Mode::Naive => sc.controller.law = LawKind::Naive,
        Mode::NaiveLearned | Mode::NaiveBroyden | Mode::Adaptive => {
            if mode != Mode::Adaptive {
                sc.controller.law = LawKind::Naive;
            }
            sc.estimator = Some(EstimatorSpec {
                // Forgets within about a second, so that a change of tool is followed.
                forgetting: 0.995,
                // An unknown tool: learn its offset.
                kind: match (mode, truth) {
                    (Mode::NaiveBroyden, _) => EstimatorKind::Broyden,
                    (_, Truth::Tool(_)) => EstimatorKind::Tool,
                    (_, Truth::Scalar { .. }) => EstimatorKind::Scalar,
                },
                ..EstimatorSpec::default()
            })
        }
        Mode::Oracle => match (truth, &mut sc.jacobian_error) {
            (Truth::Scalar { k, .. }, JacobianErrorSpec::Scalar { change, .. }) => {
                sc.controller.relaxation = Some(1.0 - k);
                if let Some(c) = change {
                    c.relaxation = Some(1.0 - c.k);
                }
            }
            _ => sc.controller.law = LawKind::Exact,
        },
    }
    sc.name = format!("{}-{:?}-{}", case.scenario.name, mode, NOISE[noise].0).to_lowercase();
    sc
}

/// The figures of one run.
#[derive(Clone, Debug, Serialize)]
pub struct Run {
    /// Case index.
    pub case: usize,
    /// Mode.
    pub mode: Mode,
    /// Noise level index into [`NOISE`].
    pub noise: usize,
    /// The run's summary.
    pub summary: Summary,
    /// The loop gain g = λ / (1 − k) over the last second (None: no scalar truth).
    pub loop_gain: Option<f64>,
    /// The acceleration loop's lag (1 − g)/g, samples.
    pub lag: Option<f64>,
    /// When the estimate came within 0.01 of the true k (1 mm of the true tool) for good, s
    /// after the start (or after the change of k, where there is one); None: it did not, or
    /// there is no estimate.
    pub converged_in: Option<f64>,
    /// |k̂ − k| (|p̂ − p|, m, for a tool) at the end.
    pub error: Option<f64>,
    /// k̂ at the end.
    pub k_hat: Option<f64>,
}

/// The estimate's trace: (t, true k, k̂, k_lo, k_hi, λ), every 5th tick.
pub type Trace = Vec<(f64, Option<f64>, EstimateRow)>;

/// Runs one variant; returns its figures and the estimate's trace.
pub fn run(case: &Case, idx: usize, mode: Mode, noise: usize) -> Result<(Run, Trace), ToolError> {
    let sc = variant(case, mode, noise);
    sc.validate().map_err(|error| ToolError::ScenarioIn {
        name: sc.name.clone(),
        error,
    })?;
    let truth = Truth::of(&sc);
    let from = match truth {
        Truth::Scalar {
            change: Some((at, _)),
            ..
        } => at,
        _ => 0.0,
    };
    let (n, d) = sc.dims();
    let mut acc = Summarizer::new(n, d);
    let mut trace = Trace::new();
    // The last time the estimate was off by more than 0.01 (after `from`).
    let mut last_off: Option<f64> = None;
    let mut seen_after = false;
    let mut tick = 0u64;
    let mut end_error = None;
    let (status, safety) = simulate_each(&sc, &mut |r| {
        acc.push(r);
        if let Some(e) = &r.estimate {
            if tick % 5 == 0 {
                trace.push((r.t, truth.k_at(r.t), *e));
            }
            if let Some((err, within)) = truth.error(e, r.t) {
                end_error = Some((err, within));
                if r.t >= from {
                    seen_after = true;
                    if err.is_nan() || err > within {
                        last_off = Some(r.t);
                    }
                }
            }
        }
        tick += 1;
        true
    })?;
    let summary = acc.finish(&sc.name, status, Some(safety));
    let k_end = truth.k_at(summary.duration);
    let lambda = match (mode, &summary.estimate) {
        (Mode::Adaptive, Some(e)) => Some(e.lambda_last_second),
        (Mode::Adaptive, None) => None,
        (Mode::Naive | Mode::NaiveLearned | Mode::NaiveBroyden, _) => None,
        _ if sc.controller.law == LawKind::Exact => None,
        _ => Some(match sc.after_change() {
            Some((_, after)) => after.relaxation(),
            None => sc.relaxation(),
        }),
    };
    let loop_gain = match (k_end, lambda) {
        (Some(k), Some(l)) => Some(l / (1.0 - k)),
        _ => None,
    };
    let est = summary.estimate.filter(|_| mode == Mode::Adaptive);
    let end_error = end_error.filter(|_| est.is_some());
    let converged_in = match (end_error, seen_after) {
        (Some((err, within)), true) if err <= within => {
            Some(last_off.map_or(0.0, |t| t + sc.dt()) - from)
        }
        _ => None,
    };
    Ok((
        Run {
            case: idx,
            mode,
            noise,
            loop_gain,
            lag: loop_gain.map(|g| (1.0 - g) / g),
            converged_in,
            error: end_error.map(|e| e.0),
            k_hat: est.map(|e| e.last.k_hat),
            summary,
        },
        trace,
    ))
}

fn rms(r: &Run) -> String {
    if r.summary.ok {
        format!("{:.2e}", r.summary.norm.rms_last_second)
    } else {
        format!("**{}**", r.summary.status)
    }
}

fn opt(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map(f).unwrap_or_else(|| "—".into())
}

/// The markdown table: a row per case and noise level; RMS, settling and lag per mode, the
/// estimate's convergence time and error.
pub fn markdown(cases: &[Case], runs: &[Run]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| case | noise | RMS last 1 s, m: naive | naive, learned Ĵ | naive, Broyden Ĵ | \
         paper, fixed λ | adaptive λ | oracle | 2 % settling, s: fixed / adaptive / oracle | \
         lag, samples: fixed / adaptive / oracle | estimate within 0.01 (1 mm) after | \
         estimate error |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for (ci, c) in cases.iter().enumerate() {
        for (ni, (noise, _)) in NOISE.iter().enumerate() {
            let get = |m: Mode| {
                runs.iter()
                    .find(|r| r.case == ci && r.noise == ni && r.mode == m)
            };
            let (Some(nv), Some(nl), Some(nb), Some(f), Some(a), Some(o)) = (
                get(Mode::Naive),
                get(Mode::NaiveLearned),
                get(Mode::NaiveBroyden),
                get(Mode::Fixed),
                get(Mode::Adaptive),
                get(Mode::Oracle),
            ) else {
                continue;
            };
            let settle = |r: &Run| opt(r.summary.norm.settling_time, |t| format!("{t:.3}"));
            let lag = |r: &Run| opt(r.lag, |l| format!("{l:.2}"));
            let _ = writeln!(
                s,
                "| {} | {noise} | {} | {} | {} | {} | {} | {} | {} / {} / {} | {} / {} / {} | {} | {} |",
                c.name,
                rms(nv),
                rms(nl),
                rms(nb),
                rms(f),
                rms(a),
                rms(o),
                settle(f),
                settle(a),
                settle(o),
                lag(f),
                lag(a),
                lag(o),
                opt(a.converged_in, |t| format!("{t:.3} s")),
                match (a.error, &c.scenario.jacobian_error) {
                    (Some(e), JacobianErrorSpec::Scalar { .. }) => format!("{e:.1e}"),
                    (Some(e), _) => format!("{e:.1e} m (tool)"),
                    _ => "—".into(),
                },
            );
        }
    }
    s
}

/// Draws the estimate converging: k̂ with its two-sigma interval against the true k, and the
/// λ it chose, over time.
pub fn write_convergence_plot(path: &Path, title: &str, trace: &Trace) -> std::io::Result<()> {
    use plotters::prelude::*;
    let t_end = trace.last().map_or(1.0, |p| p.0).max(1e-3);
    let mut svg = String::new();
    let root = SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area();
    let clamp = |x: f64| x.clamp(-0.05, 1.0);
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, -0.05..1.0)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("k, λ")
            .draw()?;
        let band: Vec<(f64, f64)> = trace
            .iter()
            .map(|p| (p.0, clamp(p.2.k_hi)))
            .chain(trace.iter().rev().map(|p| (p.0, clamp(p.2.k_lo))))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, BLUE.mix(0.2))))?
            .label("k̂ ± 2σ")
            .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 20, y + 4)], BLUE.mix(0.2)));
        chart
            .draw_series(LineSeries::new(
                trace.iter().filter_map(|p| p.1.map(|k| (p.0, k))),
                BLACK.stroke_width(2),
            ))?
            .label("true k")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        chart
            .draw_series(LineSeries::new(
                trace.iter().map(|p| (p.0, clamp(p.2.k_hat))),
                BLUE,
            ))?
            .label("k̂")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(
                trace.iter().map(|p| (p.0, p.2.lambda)),
                RED,
            ))?
            .label("λ (adaptive)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| std::io::Error::other(e.to_string()))?;
    drop(root);
    armloop_log::write_report(path, svg.as_bytes())
}

/// Runs the whole study; writes `estimator.md`, `estimator.json` and `convergence.svg` (the
/// tool pick-up at the low noise level) into `out`, and returns the table.
pub fn run_all(cases: &[Case], out: &Path) -> Result<String, ToolError> {
    let mut runs = Vec::new();
    let mut plot = None;
    for (ci, c) in cases.iter().enumerate() {
        for (ni, (noise, _)) in NOISE.iter().enumerate() {
            for mode in MODES {
                let (r, trace) = run(c, ci, mode, ni)?;
                let pickup = matches!(
                    c.scenario.jacobian_error,
                    JacobianErrorSpec::Scalar {
                        change: Some(_),
                        ..
                    }
                );
                if pickup && mode == Mode::Adaptive && *noise == "low" {
                    plot = Some((c.name.clone(), trace));
                }
                runs.push(r);
            }
        }
    }
    let table = markdown(cases, &runs);
    let io = ToolError::io(out);
    std::fs::create_dir_all(out).map_err(&io)?;
    armloop_log::write_report(out.join("estimator.md"), &table).map_err(&io)?;
    let json = serde_json::to_string_pretty(&runs).map_err(|e| io(e.into()))?;
    armloop_log::write_report(out.join("estimator.json"), json).map_err(&io)?;
    if let Some((name, trace)) = plot {
        write_convergence_plot(
            &out.join("convergence.svg"),
            &format!("{name}, low noise: the estimate and λ"),
            &trace,
        )
        .map_err(io)?;
    }
    Ok(table)
}
