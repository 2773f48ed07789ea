//! Benchmarks of the hot path: one controller step (each law, f32 and f64) and one plant step
//! (one 1 ms control period: 10 RK4 substeps and a sensor reading).
//!
//! `cargo bench --bench step`
#![allow(missing_docs)]
use armloop::sim::ScenarioController;
use armloop::Scenario;
use armloop_shared::Real;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;

fn scenario(law: &str, precision: &str) -> Scenario {
    Scenario::parse(&format!(
        "duration = 2.0\n[jacobian_error]\nkind = \"scalar\"\nk = 0.6\n[controller]\nlaw = \"{law}\"\n\
         kp = [100.0, 100.0]\nkv = [20.0, 20.0]\nprecision = \"{precision}\"\n\
         [trajectory]\nkind = \"circle\"\ncenter = [0.0, 5.0]\nradius = 0.5\nperiod = 6.28\n\
         [start]\noffset = [0.3, -0.3]\n"
    ))
    .unwrap()
}

/// Measurements from the first 500 ms of a closed-loop run, so the inputs are realistic.
fn inputs(sc: &Scenario) -> Vec<armloop_shared::Measurement<f64, 2, 2>> {
    armloop::sim::simulate(sc)
        .unwrap()
        .records
        .iter()
        .take(500)
        .map(|r| r.meas)
        .collect()
}

fn bench_controller<T: Real>(c: &mut Criterion, precision: &str) {
    for law in ["paper", "naive", "exact"] {
        let sc = scenario(law, precision);
        let meas: Vec<_> = inputs(&sc).iter().map(|m| m.cast::<T>()).collect();
        let ctl = sc.controller::<T>();
        let traj = sc.trajectory::<T>();
        let refs: Vec<_> = meas.iter().map(|m| traj.sample(m.t)).collect();
        let mut state = armloop_controller::ControllerState::new();
        let mut i = 0usize;
        c.bench_function(&format!("controller_step/{law}/{precision}"), |b| {
            b.iter(|| {
                i = (i + 1) % meas.len();
                black_box(ctl.step(&mut state, black_box(&meas[i]), black_box(&refs[i])))
            })
        });
    }
}

fn controller_step(c: &mut Criterion) {
    // Baseline measured in the same run: the two sin/cos pairs every step needs (q1 and q2;
    // q1 + q2 comes from the angle-sum identities), so the report can separate the trig floor
    // from the rest of the step on this noisy, shared machine.
    let angles: Vec<(f64, f64)> = (0..500)
        .map(|k| (0.001 * k as f64, 1.9 - 0.001 * k as f64))
        .collect();
    let mut i = 0usize;
    c.bench_function("baseline/2x_sincos/f64", |b| {
        b.iter(|| {
            i = (i + 1) % angles.len();
            let (a, q) = black_box(angles[i]);
            black_box((a.sincos(), q.sincos()))
        })
    });
    bench_controller::<f64>(c, "f64");
    bench_controller::<f32>(c, "f32");
}

fn plant_step(c: &mut Criterion) {
    let sc = scenario("paper", "f64");
    let mut ctl = ScenarioController::<f64>::new(&sc);
    let mut plant = armloop::sim::plant(&sc).unwrap();
    let m = plant.measure().unwrap();
    let (_, out) = ctl.step(&m);
    c.bench_function("plant_step/rk4x10+sensor/f64", |b| {
        b.iter_batched_ref(
            || plant.clone(),
            |p| {
                p.advance(black_box(&out.tau)).unwrap();
                black_box(p.measure().unwrap())
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, controller_step, plant_step);
criterion_main!(benches);
