//! `[estimator]` in a scenario: the controller learns k online and sets λ from it. Adaptive λ
//! tracks at least as well as the fixed λ = 1 − k_max, and strictly better where k is well
//! below k_max; the computed-torque law gains from the corrected Ĵ; bad values get one line.
use armloop::report::summarize;
use armloop::Scenario;
use armloop_controller::Flags;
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
    let log = armloop::sim::simulate(sc).unwrap();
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
        sc.controller.law = armloop::scenario::LawKind::Naive;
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
        ("[estimator]\nkind = \"broyden\"\n", "estimator.kind"),
        ("[estimator]\nforgeting = 0.9\n", "estimator"),
    ] {
        let e = Scenario::parse(&format!("{text}\n{extra}")).unwrap_err();
        assert!(e.field.starts_with(field), "{extra}: {e}");
        assert_eq!(e.to_string().lines().count(), 1, "{e}");
    }
}
