//! The laws on URDF arms: the unknown tool under `naive`, `paper` and `exact`, and the discrete
//! stability analysis in its matrix form, checked on the Panda.
use armloop_controller::GuardedInverse;
use armloop_log::Log;
use armloop_plant::Status;
use armloop_scenario::build::{self, ArmModel, Arms, Visit};
use armloop_scenario::Scenario;
use armloop_scenario::{JacobianErrorSpec, LawKind};
use armloop_shared::SMatrix;
use armloop_sim::simulate;
use std::path::Path;

fn load(name: &str) -> Scenario {
    Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name),
    )
    .unwrap()
}

/// RMS of the position error (m) and of the orientation error angle (rad) for t ≥ t0.
fn tail_rms(log: &Log, t0: f64) -> (f64, f64) {
    let tail: Vec<_> = log.rows.iter().filter(|r| r.t >= t0).collect();
    let rms = |f: &dyn Fn(&armloop_log::Row) -> f64| {
        (tail.iter().map(|r| f(r).powi(2)).sum::<f64>() / tail.len() as f64).sqrt()
    };
    (
        rms(&|r| r.position_error()),
        rms(&|r| r.orientation_error()),
    )
}

#[test]
fn an_unknown_tool_leaves_naive_with_an_error_that_paper_removes() {
    for file in ["panda-tool.toml", "ur5-tool.toml"] {
        let mut rms = Vec::new();
        for law in [LawKind::Naive, LawKind::Paper, LawKind::Exact] {
            let mut sc = load(file);
            sc.controller.law = law;
            let log = simulate(&sc).unwrap();
            assert_eq!(log.status, Status::Ok, "{file} {law:?}");
            let (p, _) = tail_rms(&log, 2.0);
            println!("{file} {law:?}: position RMS {p:.3e} m (t >= 2 s)");
            rms.push(p);
        }
        let (naive, paper, exact) = (rms[0], rms[1], rms[2]);
        assert!(
            naive > 10.0 * paper,
            "{file}: naive {naive:e} vs paper {paper:e}"
        );
        assert!(
            paper < 10.0 * exact.max(1e-6),
            "{file}: paper {paper:e} vs exact {exact:e}"
        );
    }
}

/// The spectral radius of the acceleration loop's matrix I − λ J Ĵ⁺ (D × D) at the scenario's
/// start, by the growth of repeated powers.
fn loop_radius(sc: &Scenario) -> f64 {
    struct Radius;
    impl Visit for Radius {
        type Out = f64;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> f64 {
            let ctl = build::controller::<f64, A, N, D>(sc, &arms).unwrap();
            let ctl = ctl.config();
            let q = arms.q0;
            let z = armloop_shared::SVector::<f64, N>::zeros();
            let terms = armloop_shared::SerialArm::<f64, N, D>::terms(&ctl.model, &q, &z);
            let (j_hat, _) = ctl.jacobian.estimate(&terms, &q, &z);
            let j: SMatrix<f64, D, N> = arms.plant.jacobian(&q);
            let inv = GuardedInverse::<f64>::default();
            let mut jp = SMatrix::<f64, N, D>::zeros();
            for c in 0..D {
                let e = armloop_shared::SVector::<f64, D>::from_fn(
                    |r, _| if r == c { 1.0 } else { 0.0 },
                );
                jp.set_column(c, &inv.solve(&j_hat, &e).0);
            }
            let lambda = sc.relaxation();
            let a = SMatrix::<f64, D, D>::identity() - (j * jp) * lambda;
            // Start from a unit-norm matrix, so the first step's growth is A's alone.
            let mut p = SMatrix::<f64, D, D>::identity() / (D as f64).sqrt();
            let mut log_norm = 0.0;
            let k = 400;
            for _ in 0..k {
                p = a * p;
                let n = p.norm();
                log_norm += n.ln();
                p /= n;
            }
            (log_norm / k as f64).exp()
        }
    }
    build::dispatch(sc, Radius).unwrap()
}

#[test]
fn the_matrix_stability_test_predicts_the_panda() {
    // Scalar k = 0.6: J Ĵ⁺ = I / (1 − k), so ρ(I − λ J Ĵ⁺) = |1 − λ / 0.4|.
    let scalar = |literal: bool| {
        let mut sc = load("panda-circle.toml");
        sc.duration = 2.0;
        sc.jacobian_error = JacobianErrorSpec::Scalar {
            k: 0.6,
            change: None,
        };
        sc.controller.literal = literal;
        sc
    };
    let mut tool = load("panda-tool.toml");
    tool.duration = 2.0;
    let cases = [
        (
            "pose, scalar k = 0.6, literal λ = 1",
            scalar(true),
            Some(1.5),
        ),
        ("pose, scalar k = 0.6, λ = 0.1", scalar(false), Some(0.75)),
        ("position, unknown 10 cm tool, λ = 1", tool, None),
    ];
    for (name, sc, expected) in cases {
        let rho = loop_radius(&sc);
        let log = simulate(&sc).unwrap();
        let (p, _) = tail_rms(&log, 1.0);
        println!(
            "{name}: spectral radius {rho:.4}, status {}, position RMS (t >= 1 s) {p:.2e} m",
            match log.status {
                Status::Ok => "ok".to_string(),
                Status::Diverged(d) => d.to_string(),
            }
        );
        if let Some(e) = expected {
            assert!((rho - e).abs() < 1e-9, "{name}: ρ = {rho}");
        }
        let stable = rho < 1.0;
        let summary = armloop_log::summarize(name, &log);
        let ok = summary.ok && p < 1e-2;
        if !stable {
            // The unstable loop ends in the safety layer's safe stop, not in a divergence.
            assert_eq!(log.status, Status::Ok, "{name}");
            let stop = summary.safe_stop.expect("a safe stop");
            assert_eq!(stop.cause, Some("divergence reflex"), "{name}");
            println!(
                "{name}: {}, tip moved {:.3} m after it",
                summary.status, stop.moved_m
            );
        }
        assert_eq!(
            stable, ok,
            "{name}: ρ = {rho}, but the run is {:?} with RMS {p:e}",
            log.status
        );
    }
}

#[test]
fn an_unknown_payload_is_a_dynamics_error_that_eq_19_does_not_remove() {
    // 2 kg at the Panda's task frame that the controller's M̂, ĥ do not have, Ĵ exact. With
    // Ĵ = J and λ = 1, eq. 19's task part is λĴ⁺(u − Ẍ) + Ĵ⁺Ĵ q̈ = J⁺(u − J̇q̇): computed
    // torque, the same as naive, so the payload's error stays. The law cancels a Jacobian
    // error, not a dynamics error; only the oracle, which knows the payload, removes it.
    let mut rms = Vec::new();
    for (law, payload) in [
        (LawKind::Naive, 0.0),
        (LawKind::Naive, 2.0),
        (LawKind::Paper, 2.0),
        (LawKind::Exact, 2.0),
    ] {
        let mut sc = load("panda-circle.toml");
        sc.jacobian_error = JacobianErrorSpec::None;
        sc.controller.law = law;
        sc.controller.literal = true;
        sc.dynamics_error = Some(armloop_scenario::ArmOverride {
            payload: Some(payload),
            ..Default::default()
        });
        let log = simulate(&sc).unwrap();
        assert_eq!(log.status, Status::Ok, "{law:?} {payload}");
        let (p, o) = tail_rms(&log, 2.0);
        println!("panda-circle, payload {payload} kg unknown, {law:?}: position RMS {p:.3e} m, orientation RMS {o:.3e} rad (t >= 2 s)");
        rms.push(p);
    }
    let (clean, naive, paper, exact) = (rms[0], rms[1], rms[2], rms[3]);
    assert!(
        naive > 100.0 * clean,
        "the payload must disturb naive: {naive:e} vs {clean:e}"
    );
    assert!(
        (paper - naive).abs() <= 1e-9 * naive,
        "paper {paper:e} vs naive {naive:e}"
    );
    assert!(
        exact < naive / 100.0,
        "exact knows the payload: {exact:e} vs naive {naive:e}"
    );
}

#[test]
fn a_joint_offset_is_a_jacobian_error_that_paper_compensates() {
    // The controller's model has joint 2 off by 0.05 rad (a calibration error); position task.
    let mut rms = Vec::new();
    for (law, offset) in [
        (LawKind::Naive, 0.0),
        (LawKind::Naive, 0.05),
        (LawKind::Paper, 0.05),
    ] {
        let mut sc = load("panda-tool.toml");
        sc.arm.tool = None;
        sc.urdf = None;
        sc.jacobian_error = JacobianErrorSpec::Parametric {
            l1: None,
            l2: None,
            tool: None,
            joint_offset: Some(vec![0.0, offset, 0.0, 0.0, 0.0, 0.0, 0.0]),
        };
        sc.controller.law = law;
        let text = toml::to_string(&sc).unwrap();
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
        let sc = Scenario::parse_in(&text, &dir).unwrap();
        let log = simulate(&sc).unwrap();
        assert_eq!(log.status, Status::Ok);
        let (p, _) = tail_rms(&log, 2.0);
        println!("panda joint-2 offset {offset} rad, {law:?}: position RMS {p:.3e} m (t >= 2 s)");
        rms.push(p);
    }
    assert!(
        rms[1] > 3.0 * rms[0],
        "the offset must disturb naive: {rms:?}"
    );
    assert!(rms[2] < rms[1] / 3.0, "paper must compensate: {rms:?}");
}
