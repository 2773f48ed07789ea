//! The paper's five simulation cases, under every law and both readings of its gains.
use armloop_log::{summarize, Summary};
use armloop_scenario::{JacobianErrorSpec, LawKind, Scenario};
use armloop_sim::simulate;
use std::fmt::Write;

/// One of the paper's cases as printed: (k, Kv, Kp).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    /// Scalar Jacobian error.
    pub k: f64,
    /// The paper's k_v.
    pub kv: f64,
    /// The paper's k_p.
    pub kp: f64,
}

/// Section 4's cases, in order (Figs 4–8).
pub const CASES: [Case; 5] = [
    Case {
        k: 0.6,
        kv: 100.0,
        kp: 7.0,
    },
    Case {
        k: 0.8,
        kv: 100.0,
        kp: 7.0,
    },
    Case {
        k: 0.6,
        kv: 100.0,
        kp: 20.0,
    },
    Case {
        k: 0.6,
        kv: 200.0,
        kp: 20.0,
    },
    Case {
        k: 0.6,
        kv: 120.0,
        kp: 20.0,
    },
];

/// How to read the paper's gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    /// As printed: Kv = k_v, Kp = k_p.
    Literal,
    /// Swapped: Kp = k_v, Kv = k_p.
    Swapped,
}

impl Reading {
    /// (Kp, Kv) of a case under this reading.
    pub fn gains(self, c: &Case) -> (f64, f64) {
        match self {
            Reading::Literal => (c.kp, c.kv),
            Reading::Swapped => (c.kv, c.kp),
        }
    }
    fn label(self) -> &'static str {
        match self {
            Reading::Literal => "as printed (Kv = k_v, Kp = k_p)",
            Reading::Swapped => "swapped (Kp = k_v, Kv = k_p)",
        }
    }
}

/// The laws compared.
pub const LAWS: [(&str, LawKind, bool); 4] = [
    ("exact", LawKind::Exact, false),
    ("naive", LawKind::Naive, false),
    ("paper λ = 1 − k_max", LawKind::Paper, false),
    ("paper λ = 1 (literal)", LawKind::Paper, true),
];

/// One run of the table.
#[derive(Clone, Debug)]
pub struct CaseRun {
    /// Index into [`CASES`].
    pub case: usize,
    /// Gain reading.
    pub reading: Reading,
    /// Index into [`LAWS`].
    pub law: usize,
    /// Its figures.
    pub summary: Summary,
}

/// The scenario of one case, law and reading, built on `base` (trajectory, start, rates).
pub fn case_scenario(base: &Scenario, case: usize, reading: Reading, law: usize) -> Scenario {
    let c = &CASES[case];
    let (kp, kv) = reading.gains(c);
    let mut sc = base.clone();
    sc.jacobian_error = JacobianErrorSpec::Scalar {
        k: c.k,
        change: None,
    };
    sc.controller.law = LAWS[law].1;
    sc.controller.literal = LAWS[law].2;
    sc.controller.relaxation = None;
    sc.controller.kp = armloop_scenario::Many::List(vec![kp; 2]);
    sc.controller.kv = armloop_scenario::Many::List(vec![kv; 2]);
    sc.name = format!(
        "case{}-{}-{}",
        case + 1,
        match reading {
            Reading::Literal => "printed",
            Reading::Swapped => "swapped",
        },
        LAWS[law].0
    );
    sc
}

/// Runs every case under every law and both readings.
pub fn run_all(base: &Scenario) -> Result<Vec<CaseRun>, armloop_scenario::ScenarioError> {
    let mut out = Vec::new();
    for reading in [Reading::Literal, Reading::Swapped] {
        for case in 0..CASES.len() {
            for law in 0..LAWS.len() {
                let sc = case_scenario(base, case, reading, law);
                sc.validate()?;
                let run = simulate(&sc)?;
                out.push(CaseRun {
                    case,
                    reading,
                    law,
                    summary: summarize(&sc.name, &run),
                });
            }
        }
    }
    Ok(out)
}

fn damping(kp: f64, kv: f64) -> f64 {
    kv / (2.0 * kp.sqrt())
}

fn cell(s: &Summary) -> String {
    if !s.ok {
        let t = s
            .status
            .split("t = ")
            .nth(1)
            .and_then(|r| r.split(' ').next());
        // The cases run with the safety layer, as every `sim` does: a loop that diverges ends
        // in the reflex's safe stop (or, past it, in a divergence).
        let what = if s.safe_stop.is_some_and(|st| st.cause.is_some()) {
            "**safe stop** (reflex)"
        } else {
            "**diverged**"
        };
        return format!("{what} at {} s", t.unwrap_or("?"));
    }
    let n = &s.norm;
    let os = match n.overshoot_time {
        Some(t) if n.overshoot > 1e-4 => format!("{:.3} m @ {:.2} s", n.overshoot, t),
        _ => "none".into(),
    };
    let ts = n
        .settling_time
        .map(|t| format!("{t:.2} s"))
        .unwrap_or_else(|| "not settled".into());
    format!("{os}; 2 %: {ts}; RMS {:.1e} m", n.rms_last_second)
}

/// The markdown tables: one per reading, a row per case, a column per law.
pub fn markdown(base: &Scenario, runs: &[CaseRun]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Reference: `{}` ({} s at {} Hz). Cells: overshoot of the error (largest excursion \
         opposite to the initial error) and when; 2 % settling time of |e|; RMS of |e| over \
         the last second.\n",
        base.name, base.duration, base.rates.control_hz
    );
    for reading in [Reading::Literal, Reading::Swapped] {
        let _ = writeln!(s, "#### Gains {}\n", reading.label());
        let _ = write!(s, "| case | k | Kp | Kv | ζ |");
        for l in LAWS {
            let _ = write!(s, " {} |", l.0);
        }
        let _ = write!(s, "\n|---|---|---|---|---|");
        for _ in LAWS {
            let _ = write!(s, "---|");
        }
        s.push('\n');
        for (i, c) in CASES.iter().enumerate() {
            let (kp, kv) = reading.gains(c);
            let _ = write!(
                s,
                "| {} | {} | {} | {} | {:.2} |",
                i + 1,
                c.k,
                kp,
                kv,
                damping(kp, kv)
            );
            for l in 0..LAWS.len() {
                let r = runs
                    .iter()
                    .find(|r| r.case == i && r.reading == reading && r.law == l);
                let _ = write!(s, " {} |", r.map(|r| cell(&r.summary)).unwrap_or_default());
            }
            s.push('\n');
        }
        s.push('\n');
    }
    s
}
