//! The plant reuses the factor of M that `measure` made for the first RK4 stage of the next
//! `advance`: the state it reaches is the one `rk4_step` reaches, to the bit, with or without a
//! `measure` between the steps.
use armloop_plant::{rk4_step, JointState, Noise, Plant, PlantConfig};
use armloop_shared::{SVector, TwoLink};

fn torque(k: usize) -> SVector<f64, 2> {
    SVector::<f64, 2>::new(3.0 * (0.01 * k as f64).sin(), -1.5 + 0.002 * k as f64)
}

fn by_hand(arm: &TwoLink<f64>, mut s: JointState<f64, 2>, ticks: usize) -> JointState<f64, 2> {
    let cfg = PlantConfig::default();
    let h = cfg.dt / f64::from(cfg.substeps);
    for k in 0..ticks {
        for _ in 0..cfg.substeps {
            s = rk4_step(arm, &s, &torque(k), h).unwrap();
        }
    }
    s
}

#[test]
fn a_measured_plant_reaches_the_state_of_plain_rk4_to_the_bit() {
    let arm = TwoLink::paper();
    let q0 = SVector::<f64, 2>::new(0.4, 1.1);
    let mut p = Plant::new(arm, PlantConfig::default(), q0, Noise::default());
    for k in 0..300 {
        p.measure().unwrap();
        p.advance(&torque(k)).unwrap();
    }
    let start = JointState {
        q: q0,
        qd: SVector::zeros(),
    };
    let expected = by_hand(&arm, start, 300);
    assert_eq!(p.state(), &expected);
    assert!(expected.qd.amax() > 0.1, "the arm moved: {:?}", expected.qd);
}

#[test]
fn an_unmeasured_plant_reaches_the_same_state() {
    let arm = TwoLink::paper();
    let q0 = SVector::<f64, 2>::new(0.4, 1.1);
    let mut measured = Plant::new(arm, PlantConfig::default(), q0, Noise::default());
    let mut blind = measured.clone();
    for k in 0..300 {
        measured.measure().unwrap();
        measured.advance(&torque(k)).unwrap();
        if k % 3 == 0 {
            blind.measure().unwrap();
        }
        blind.advance(&torque(k)).unwrap();
    }
    assert_eq!(measured.state(), blind.state());
}
