//! `[estimator]` in a scenario: the controller learns k online and sets λ from it. Adaptive λ
//! tracks at least as well as the fixed λ = 1 − k_max, and strictly better where k is well
//! below k_max; the computed-torque law gains from the corrected Ĵ; bad values get one line.
use armloop_controller::Flags;
use armloop_log::summarize;
use armloop_scenario::Scenario;
use std::path::Path;

fn default_with(extra: &str, k: f64) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path)
        .unwrap()
        .replace("k = 0.6", &format!("k = {k}"));
    Scenario::parse(&format!("{text}\n{extra}")).unwrap()
}

/// (RMS of the position error over the last second, ticks with λ from the estimate).
fn run(sc: &Scenario) -> (f64, usize) {
    let log = armloop_sim::simulate(sc).unwrap();
    let s = summarize("t", &log);
    assert!(s.ok, "{}", s.status);
    let adapted = log
        .rows
        .iter()
        .filter(|r| Flags(r.flags).contains(Flags::ADAPTED))
        .count();
    (s.norm.rms_last_second, adapted)
}

#[test]
fn adaptive_relaxation_tracks_at_least_as_well_and_better_below_k_max() {
    for (k, strictly) in [(0.0, true), (0.3, true), (0.6, true), (0.85, false)] {
        let fixed = run(&default_with("", k));
        let adaptive = run(&default_with("[estimator]\n", k));
        println!(
            "k = {k}: RMS fixed {:.3e}, adaptive {:.3e} ({} adapted ticks)",
            fixed.0, adaptive.0, adaptive.1
        );
        assert_eq!(fixed.1, 0);
        assert!(
            adaptive.1 > 4000,
            "k = {k}: the estimate set λ on {} ticks only",
            adaptive.1
        );
        assert!(
            adaptive.0 <= fixed.0 * 1.001,
            "k = {k}: adaptive {} worse than fixed {}",
            adaptive.0,
            fixed.0
        );
        if strictly {
            assert!(
                adaptive.0 < fixed.0 * 0.9,
                "k = {k}: adaptive {} not better than fixed {}",
                adaptive.0,
                fixed.0
            );
        }
    }
}

#[test]
fn the_naive_law_gains_from_the_corrected_jacobian() {
    let naive = |extra: &str| {
        let mut sc = default_with(extra, 0.6);
        sc.controller.law = armloop_scenario::LawKind::Naive;
        sc
    };
    let (plain, _) = run(&naive(""));
    let (learned, adapted) = run(&naive("[estimator]\n"));
    println!("naive: RMS {plain:.3e} without, {learned:.3e} with the corrected Ĵ");
    assert!(adapted > 4000);
    assert!(learned < plain * 0.5, "{learned} vs {plain}");
}

#[test]
fn bad_estimator_values_name_their_field() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path).unwrap();
    for (extra, field) in [
        ("[estimator]\nforgetting = 0.0\n", "estimator.forgetting"),
        ("[estimator]\nexcitation = -1.0\n", "estimator.excitation"),
        ("[estimator]\nk0 = 1.0\n", "estimator.k0"),
        ("[estimator]\ntarget_g = 1.5\n", "estimator.target_g"),
        ("[estimator]\ncap = 0.2\n", "estimator.cap"),
        ("[estimator]\ntolerance = 0.0\n", "estimator.tolerance"),
        ("[estimator]\nkind = \"newton\"\n", "estimator.kind"),
        ("[estimator.broyden]\np0 = 1.0\n", "estimator.broyden"),
        (
            "[estimator]\nkind = \"broyden\"\n[estimator.broyden]\np0 = 0.0\n",
            "estimator.broyden.p0",
        ),
        (
            "[estimator]\nkind = \"broyden\"\n[estimator.broyden]\ntolerance = 1.0\n",
            "estimator.broyden.tolerance",
        ),
        (
            "[estimator]\nkind = \"broyden\"\n[estimator.broyden]\nmax_correction = inf\n",
            "estimator.broyden.max_correction",
        ),
        ("[estimator]\nforgeting = 0.9\n", "estimator"),
    ] {
        let e = Scenario::parse(&format!("{text}\n{extra}")).unwrap_err();
        assert!(e.field.starts_with(field), "{extra}: {e}");
        assert_eq!(e.to_string().lines().count(), 1, "{e}");
    }
}

/// The default scenario with `[estimator]` and k = 0.3 → 0.7 at t = 2 s.
fn pickup(extra: &str) -> Scenario {
    default_with(
        &format!(
            "[estimator]\nforgetting = 0.995\n[jacobian_error.change]\nat = 2.0\nk = 0.7\n{extra}"
        ),
        0.3,
    )
}

#[test]
fn the_log_carries_the_estimate_and_reads_it_back_to_the_bit() {
    let mut sc = default_with("[estimator]\n", 0.6);
    sc.duration = 0.5;
    let log = armloop_sim::simulate(&sc).unwrap();
    // Every row has the report of its step; λ moves off λ₀ exactly where ADAPTED begins.
    assert!(log.rows.iter().all(|r| r.estimate.is_some()));
    let first = log
        .rows
        .iter()
        .position(|r| Flags(r.flags).contains(Flags::ADAPTED))
        .unwrap();
    let e = |i: usize| log.rows[i].estimate.unwrap();
    assert_eq!(e(first - 1).lambda.to_bits(), (1.0f64 - 0.9).to_bits());
    assert!(e(first).lambda > 0.1);
    let last = e(log.rows.len() - 1);
    assert!((last.k_hat - 0.6).abs() < 1e-5, "{last:?}");
    assert!(last.k_lo <= 0.6 && 0.6 <= last.k_hi, "{last:?}");
    // The summary's first adapted tick is that row's time.
    let s = summarize("t", &log);
    let est = s.estimate.unwrap();
    assert_eq!(est.adapted_from, Some(log.rows[first].t));
    assert_eq!(est.adapted_ticks as usize, log.rows.len() - first);
    // Written and read back: the same bits, including −∞ ends of the interval.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.csv");
    armloop_log::write_csv(&path, &log).unwrap();
    let mut r = armloop_log::LogReader::open(&path).unwrap();
    let mut i = 0;
    while let Some(row) = r.next_row() {
        let (a, b) = (
            row.unwrap().estimate.unwrap(),
            log.rows[i].estimate.unwrap(),
        );
        for (x, y) in [
            (a.k_hat, b.k_hat),
            (a.k_lo, b.k_lo),
            (a.k_hi, b.k_hi),
            (a.lambda, b.lambda),
        ] {
            assert_eq!(x.to_bits(), y.to_bits(), "row {i}");
        }
        i += 1;
    }
    assert_eq!(i, log.rows.len());
    // Without an estimator the columns are empty, and read back as none.
    let mut plain = default_with("", 0.6);
    plain.duration = 0.1;
    let log = armloop_sim::simulate(&plain).unwrap();
    assert!(log.rows.iter().all(|r| r.estimate.is_none()));
    assert!(summarize("t", &log).estimate.is_none());
}

#[test]
fn a_tool_picked_up_mid_run_changes_k_there_and_the_estimate_follows() {
    let with = armloop_sim::simulate(&pickup("")).unwrap();
    let without =
        armloop_sim::simulate(&default_with("[estimator]\nforgetting = 0.995\n", 0.3)).unwrap();
    // Up to the change the runs are the same to the bit; from it on they differ.
    let at = with.rows.iter().position(|r| r.t >= 2.0).unwrap();
    for i in 0..at {
        assert_eq!(with.rows[i], without.rows[i], "tick {i}");
    }
    assert_ne!(with.rows[at].tau, without.rows[at].tau);
    let k_at = |t: f64| {
        with.rows
            .iter()
            .find(|r| r.t >= t)
            .unwrap()
            .estimate
            .unwrap()
    };
    assert!((k_at(1.99).k_hat - 0.3).abs() < 1e-3, "{:?}", k_at(1.99));
    // Forgetting 0.995 (a 200-sample memory): it follows within 1e-2 in 1.5 s.
    assert!((k_at(3.5).k_hat - 0.7).abs() < 1e-2, "{:?}", k_at(3.5));
    // Right after the change the estimate is unsure, and λ falls back to λ₀ = 0.1.
    let fell_back = with.rows[at..at + 500]
        .iter()
        .any(|r| !Flags(r.flags).contains(Flags::ADAPTED));
    assert!(fell_back);
    assert!(summarize("t", &with).ok);
}

#[test]
fn a_bad_change_of_k_names_its_field() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path).unwrap();
    for (change, field) in [
        ("at = -1.0\nk = 0.5", "jacobian_error.change.at"),
        ("at = inf\nk = 0.5", "jacobian_error.change.at"),
        ("at = 1.0\nk = 1.0", "jacobian_error.change.k"),
        (
            "at = 1.0\nk = 0.5\nrelaxation = 2.0",
            "jacobian_error.change.relaxation",
        ),
        ("at = 1.0", "jacobian_error"),
        ("at = 5.0\nk = 0.5", "jacobian_error.change.at"),
        ("at = 1.0\nk = 0.5\nwhen = 2", "jacobian_error"),
    ] {
        let e =
            Scenario::parse(&format!("{text}\n[jacobian_error.change]\n{change}\n")).unwrap_err();
        assert!(e.field.starts_with(field), "{change}: {e}");
        assert_eq!(e.to_string().lines().count(), 1, "{e}");
    }
    // Checked in the precision it runs in, with the change's field name: k' = 0.99999999
    // is below 1 in f64 and rounds to 1 in f32.
    let mut sc = Scenario::parse(&format!(
        "{text}\n[jacobian_error.change]\nat = 1.0\nk = 0.99999999\n"
    ))
    .unwrap();
    sc.controller.precision = armloop_scenario::Precision::F32;
    let e = sc.validate().unwrap_err();
    assert_eq!(e.field, "jacobian_error.change.k", "{e}");
}

#[test]
fn the_study_adaptive_lambda_is_never_worse_than_fixed_and_learning_helps_the_naive_law() {
    use armloop_tools::estimator_study::{cases, run, Mode, NOISE};
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let paper = Scenario::load(&root.join("paper.toml")).unwrap();
    let default = Scenario::load(&root.join("default.toml")).unwrap();
    let all = cases(&paper, &default, &root).unwrap();
    assert_eq!(all.len(), 8);
    for (ci, c) in all.iter().enumerate() {
        // Noise none and high (the study's low level lies between).
        for ni in [0, 2] {
            let rms = |m: Mode| {
                let (r, _) = run(c, ci, m, ni).unwrap();
                assert!(r.summary.ok, "{} {m:?}: {}", c.name, r.summary.status);
                r
            };
            let (fixed, adaptive) = (rms(Mode::Fixed), rms(Mode::Adaptive));
            let (f, a) = (
                fixed.summary.norm.rms_last_second,
                adaptive.summary.norm.rms_last_second,
            );
            println!(
                "{} / {}: fixed {f:.3e}, adaptive {a:.3e}",
                c.name, NOISE[ni].0
            );
            assert!(
                a <= f * 1.001,
                "{}: adaptive {a} worse than fixed {f}",
                c.name
            );
            let scalar = matches!(
                c.scenario.jacobian_error,
                armloop_scenario::JacobianErrorSpec::Scalar { .. }
            );
            if !scalar && ni == 0 {
                // The tool: found to 1e-6 m within 0.5 s, and the naive law with it tracks
                // ten times better.
                assert!(adaptive.error.unwrap() < 1e-6, "{:?}", adaptive.error);
                assert!(
                    adaptive.converged_in.unwrap() < 0.5,
                    "{:?}",
                    adaptive.converged_in
                );
                let naive = rms(Mode::Naive).summary.norm.rms_last_second;
                let learned = rms(Mode::NaiveLearned).summary.norm.rms_last_second;
                assert!(learned < naive * 0.1, "{}: {learned} vs {naive}", c.name);
            }
            if scalar {
                // Every scalar case here has k ≤ 0.8 < k_max = 0.9: strictly better, and the
                // acceleration loop's lag shorter.
                assert!(a < f * 0.9, "{}: adaptive {a} vs fixed {f}", c.name);
                assert!(adaptive.lag.unwrap() < fixed.lag.unwrap());
                if ni == 0 {
                    assert!(adaptive.error.unwrap() < 1e-6, "{:?}", adaptive.error);
                    assert!(adaptive.converged_in.unwrap() < 1.5);
                }
                // The naive law with the learned Ĵ against the naive law.
                let naive = rms(Mode::Naive).summary.norm.rms_last_second;
                let learned = rms(Mode::NaiveLearned).summary.norm.rms_last_second;
                assert!(learned < naive * 0.2, "{}: {learned} vs {naive}", c.name);
            }
        }
    }
}

/// `sc` with `[estimator]` of `kind` (forgetting 0.995) and `law`, for `duration` s.
fn learning(text: &str, dir: &Path, kind: &str, law: &str, duration: f64) -> Scenario {
    let text = text
        .replace("literal = true", "k_max = 0.5")
        .replace("law = \"paper\"", &format!("law = \"{law}\""));
    let mut sc = Scenario::parse_in(
        &format!("{text}\n[estimator]\nkind = \"{kind}\"\nforgetting = 0.995\n"),
        dir,
    )
    .unwrap();
    sc.duration = duration;
    sc
}

#[test]
fn an_unknown_tool_is_learned_on_the_panda_and_the_ur5() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for (file, truth) in [
        ("panda-tool.toml", [0.0, 0.0, 0.1]),
        ("ur5-tool.toml", [0.1, 0.0, 0.0]),
    ] {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        for law in ["paper", "naive"] {
            let log = armloop_sim::simulate(&learning(&text, &root, "tool", law, 2.0)).unwrap();
            let s = summarize("t", &log);
            assert!(s.ok, "{file} {law}: {}", s.status);
            let p = s.estimate.unwrap().last.tool.unwrap();
            let err = p
                .iter()
                .zip(truth)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-6, "{file} {law}: {p:?}");
            let learned = |r: &armloop_log::Row| Flags(r.flags).contains(Flags::LEARNED);
            if law == "naive" {
                // Once converged, every step's Ĵ carries the tool.
                let first = log.rows.iter().position(learned).unwrap();
                assert!(first < 500, "{file}: the tool entered Ĵ at tick {first}");
                assert!(log.rows[first..].iter().all(learned));
            } else {
                // The paper law keeps the model's Ĵ: its torques are those of the scalar
                // estimator alone, to the bit.
                assert!(!log.rows.iter().any(learned));
                let scalar =
                    armloop_sim::simulate(&learning(&text, &root, "scalar", law, 2.0)).unwrap();
                for (a, b) in log.rows.iter().zip(&scalar.rows) {
                    assert_eq!(a.tau, b.tau, "{file} tick {}", a.k);
                }
            }
        }
    }
}

#[test]
fn broyden_learns_the_whole_jacobian_for_computed_torque() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let text = std::fs::read_to_string(root.join("default.toml")).unwrap();
    let rms = |kind: Option<&str>, law: &str| {
        let sc = match kind {
            Some(kind) => learning(&text, &root, kind, law, 5.0),
            None => {
                let mut sc = Scenario::parse_in(&text, &root).unwrap();
                sc.controller.law = if law == "naive" {
                    armloop_scenario::LawKind::Naive
                } else {
                    armloop_scenario::LawKind::Paper
                };
                sc
            }
        };
        let log = armloop_sim::simulate(&sc).unwrap();
        let s = summarize("t", &log);
        assert!(s.ok, "{kind:?} {law}: {}", s.status);
        (log, s.norm.rms_last_second)
    };
    // k = 0.6: the naive law with the Broyden Ĵ tracks as the exact law does (7.3e-6 m),
    // against 2.96e-3 m with the model's Ĵ.
    let (_, plain) = rms(None, "naive");
    let (log, learned) = rms(Some("broyden"), "naive");
    println!("naive: {plain:.3e} m with the model's Ĵ, {learned:.3e} m with Broyden's");
    assert!(learned < plain * 0.01, "{learned} vs {plain}");
    let first = log
        .rows
        .iter()
        .position(|r| Flags(r.flags).contains(Flags::LEARNED))
        .unwrap();
    assert!(first < 500, "{first}");
    // The paper law keeps the model's Ĵ: the same torques as the scalar estimator's.
    let (a, _) = rms(Some("broyden"), "paper");
    let (b, _) = rms(Some("scalar"), "paper");
    assert!(a.rows.iter().zip(&b.rows).all(|(x, y)| x.tau == y.tau));
}

#[test]
fn a_tool_estimator_needs_a_kinematics_model_and_good_settings() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let panda = std::fs::read_to_string(root.join("panda-tool.toml")).unwrap();
    let default = std::fs::read_to_string(root.join("default.toml")).unwrap();
    for (base, extra, field) in [
        (&default, "[estimator]\nkind = \"tool\"\n", "estimator.kind"),
        (
            &panda,
            "[estimator]\nkind = \"scalar\"\n[estimator.tool]\n",
            "estimator.tool",
        ),
        (
            &panda,
            "[estimator]\nkind = \"tool\"\n[estimator.tool]\nmax_offset = 0.0\n",
            "estimator.tool.max_offset",
        ),
        (
            &panda,
            "[estimator]\nkind = \"tool\"\n[estimator.tool]\ntolerance = -1.0\n",
            "estimator.tool.tolerance",
        ),
        (
            &panda,
            "[estimator]\nkind = \"tool\"\n[estimator.tool]\nexcitation = nan\n",
            "estimator.tool.excitation",
        ),
        (
            &panda,
            "[estimator]\nkind = \"tool\"\n[estimator.tool]\nsize = 1.0\n",
            "estimator",
        ),
    ] {
        let e = Scenario::parse_in(&format!("{base}\n{extra}"), &root).unwrap_err();
        assert!(e.field.starts_with(field), "{extra}: {e}");
        assert_eq!(e.to_string().lines().count(), 1, "{e}");
    }
}
