//! Energy is conserved with τ = 0 and no friction; friction dissipates it.
use armloop_plant::{rk4_step, JointState};
use armloop_shared::{Dynamics, JointFriction, SVector, TwoLink};

fn drift_over(arm: &TwoLink<f64>, seconds: f64, h: f64) -> (f64, f64) {
    let mut s = JointState {
        q: SVector::<f64, 2>::new(0.3, 1.2),
        qd: SVector::<f64, 2>::new(1.0, -0.5),
    };
    let tau = SVector::zeros();
    let e0 = arm.energy(&s.q, &s.qd);
    let steps = (seconds / h).round() as usize;
    let mut worst = 0.0f64;
    for _ in 0..steps {
        s = rk4_step(arm, &s, &tau, h).expect("finite");
        worst = worst.max((arm.energy(&s.q, &s.qd) - e0).abs());
    }
    (e0, worst)
}

#[test]
fn energy_is_conserved_without_torque_or_friction() {
    // The plant's default step: 1 kHz control with 2 RK4 substeps, h = 0.5 ms.
    let h = 1e-3 / f64::from(armloop_plant::PlantConfig::default().substeps);
    let (e0, worst) = drift_over(&TwoLink::paper(), 10.0, h);
    let rel = worst / e0.abs();
    println!("energy drift over 10 s: {worst:.3e} J of {e0:.3} J ({rel:.3e} relative)");
    assert!(rel < 1e-9, "energy drift {worst:e} J ({rel:e} relative)");
}

#[test]
fn a_coarser_step_drifts_more_so_the_check_can_see_integration_error() {
    let (_, fine) = drift_over(&TwoLink::paper(), 2.0, 5e-4);
    let (_, coarse) = drift_over(&TwoLink::paper(), 2.0, 1e-2);
    assert!(coarse > 100.0 * fine, "coarse {coarse:e} vs fine {fine:e}");
}

#[test]
fn viscous_friction_dissipates_energy() {
    let mut arm = TwoLink::paper();
    arm.friction = [JointFriction {
        viscous: 2.0,
        ..JointFriction::none()
    }; 2];
    let mut s = JointState {
        q: SVector::<f64, 2>::new(0.3, 1.2),
        qd: SVector::<f64, 2>::new(1.0, -0.5),
    };
    let e0 = arm.energy(&s.q, &s.qd);
    let mut last = e0;
    for _ in 0..10_000 {
        s = rk4_step(&arm, &s, &SVector::zeros(), 1e-4).unwrap();
        let e = arm.energy(&s.q, &s.qd);
        assert!(e <= last + 1e-9, "energy rose from {last} to {e}");
        last = e;
    }
    assert!(last < e0 - 1.0);
}
