//! Benchmarks of the hot path, per arm and precision: FK + J, RNEA (τ and h), CRBA (M), one
//! controller step for each law, and one plant step (one control period: the scenario's RK4
//! substeps and a sensor reading).
//!
//! `cargo bench -p armloop-bench --bench step`
#![allow(missing_docs)]
use armloop_scenario::build::{self, ArmModel, Arms, Visit};
use armloop_scenario::Scenario;
use armloop_scenario::{LawKind, Precision};
use armloop_shared::{Dynamics, Kinematics, Measurement, Real, SerialArm};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use std::hint::black_box;
use std::path::Path;

const ARMS: [(&str, &str); 4] = [
    ("two_link", "scenarios/default.toml"),
    ("ur5", "scenarios/ur5-position.toml"),
    ("panda", "scenarios/panda-circle.toml"),
    ("ur5_pose", "scenarios/ur5-pose.toml"),
];

fn load(path: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)).unwrap()
}

struct Bench<'a>(&'a mut Criterion, &'a str);

/// Measurements from the first 500 ms of a closed-loop run, so the inputs are realistic.
fn inputs<A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
) -> Vec<Measurement<f64, N, D>> {
    let mut p = armloop_sim::plant(sc, arms);
    let mut c = armloop_sim::tracking::<f64, A, N, D>(sc, arms).unwrap();
    let mut out = Vec::new();
    for _ in 0..500 {
        let m = p.measure().unwrap();
        let (_, o) = c.step(&m, false);
        out.push(m);
        p.advance(&o.tau).unwrap();
    }
    out
}

/// "f64" or "f32", for the benchmark names.
fn precision<T: Real>() -> &'static str {
    if T::lit(0.1).to_f64() == 0.1 {
        "f64"
    } else {
        "f32"
    }
}

fn controller<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
    c: &mut Criterion,
    name: &str,
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    meas: &[Measurement<f64, N, D>],
) {
    let precision = precision::<T>();
    let meas: Vec<Measurement<T, N, D>> = meas.iter().map(|m| m.cast::<T>()).collect();
    for (law, kind) in [
        ("paper", LawKind::Paper),
        ("naive", LawKind::Naive),
        ("exact", LawKind::Exact),
    ] {
        let mut s = sc.clone();
        s.controller.law = kind;
        s.controller.precision = if precision == "f64" {
            Precision::F64
        } else {
            Precision::F32
        };
        // `exact` linearises with the plant's own model.
        let a = if kind == LawKind::Exact {
            Arms {
                model: arms.plant,
                ..*arms
            }
        } else {
            *arms
        };
        let ctl = build::controller::<T, A, N, D>(&s, &a).unwrap();
        let traj = build::trajectory::<T, D>(&s);
        let refs: Vec<_> = meas.iter().map(|m| traj.sample(m.t)).collect();
        let mut state = armloop_controller::ControllerState::new();
        let mut i = 0usize;
        c.bench_function(&format!("controller_step/{name}/{law}/{precision}"), |b| {
            b.iter(|| {
                i = (i + 1) % meas.len();
                black_box(ctl.step(&mut state, black_box(&meas[i]), black_box(&refs[i])))
            })
        });
    }
}

/// FK + J + J̇q̇, RNEA (h), CRBA (M) and all terms of the model, in scalar `T`.
fn model<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
    c: &mut Criterion,
    name: &str,
    arm: &A::Cast<T>,
    meas: &[Measurement<f64, N, D>],
) {
    let precision = precision::<T>();
    let meas: Vec<Measurement<T, N, D>> = meas.iter().map(|m| m.cast::<T>()).collect();
    let mut i = 0usize;
    c.bench_function(&format!("kinematics/{name}/{precision}"), |b| {
        b.iter(|| {
            i = (i + 1) % meas.len();
            let m = &meas[i];
            black_box(Kinematics::<T, N, D>::kinematics(
                arm,
                black_box(&m.q),
                black_box(&m.qd),
            ))
        })
    });
    c.bench_function(&format!("rnea/{name}/{precision}"), |b| {
        b.iter(|| {
            i = (i + 1) % meas.len();
            let m = &meas[i];
            black_box(arm.inverse_dynamics(black_box(&m.q), black_box(&m.qd), black_box(&m.qdd)))
        })
    });
    c.bench_function(&format!("rnea_bias/{name}/{precision}"), |b| {
        b.iter(|| {
            i = (i + 1) % meas.len();
            let m = &meas[i];
            black_box(arm.bias(black_box(&m.q), black_box(&m.qd)))
        })
    });
    c.bench_function(&format!("crba_mass/{name}/{precision}"), |b| {
        b.iter(|| {
            i = (i + 1) % meas.len();
            black_box(arm.mass_matrix(black_box(&meas[i].q)))
        })
    });
    c.bench_function(&format!("forward_dynamics/{name}/{precision}"), |b| {
        b.iter(|| {
            i = (i + 1) % meas.len();
            let m = &meas[i];
            black_box(arm.forward_dynamics(black_box(&m.q), black_box(&m.qd), black_box(&m.tau)))
        })
    });
    c.bench_function(&format!("terms/{name}/{precision}"), |b| {
        b.iter(|| {
            i = (i + 1) % meas.len();
            let m = &meas[i];
            black_box(SerialArm::<T, N, D>::terms(
                arm,
                black_box(&m.q),
                black_box(&m.qd),
            ))
        })
    });
}

/// One observer sample per design (`[sensors]` with 17-bit encoders and a sample of delay),
/// on the encoders' readings of the closed loop, the model's inputs from the controller's
/// model: what the controller adds per step with sensors on.
fn observer<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
    c: &mut Criterion,
    name: &str,
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    meas: &[Measurement<f64, N, D>],
) {
    use armloop_controller::observe::{JointReading, ObserverState};
    use armloop_shared::SVector;
    let precision = precision::<T>();
    let model = arms.model.cast_to::<T>();
    for design in ["model", "kalman", "difference"] {
        let mut sc = sc.clone();
        sc.sensors = Some(
            toml::from_str(&format!(
                "encoder = \"smartabs\"\ndelay = 1\nobserver = \"{design}\""
            ))
            .unwrap(),
        );
        let o = sc.observing::<T, N>().unwrap().unwrap();
        let step = 2.0 * std::f64::consts::PI / 131_072.0;
        let readings: Vec<SVector<T, N>> = meas
            .iter()
            .map(|m| m.q.map(|q| T::lit((q / step).round() * step)))
            .collect();
        let tau = [model.gravity(&readings[0]); 3];
        let mut st = ObserverState::<T, N>::default();
        let mut i = 0usize;
        c.bench_function(&format!("observer/{design}/{name}/{precision}"), |b| {
            b.iter(|| {
                i = (i + 1) % readings.len();
                let reading = JointReading {
                    q: readings[i],
                    qd: None,
                };
                black_box(
                    o.observer
                        .process(&mut st, black_box(&reading), |q, qd, k| {
                            model
                                .forward_dynamics(q, qd, &tau[k])
                                .unwrap_or_else(SVector::zeros)
                        }),
                )
            })
        });
    }
}

impl Visit for Bench<'_> {
    type Out = ();
    fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
        self,
        sc: &Scenario,
        arms: Arms<A, N, D>,
    ) {
        let (c, name) = (self.0, self.1);
        let meas = inputs(sc, &arms);
        model::<f64, A, N, D>(c, name, &arms.plant.cast_to::<f64>(), &meas);
        model::<f32, A, N, D>(c, name, &arms.plant.cast_to::<f32>(), &meas);
        controller::<f64, A, N, D>(c, name, sc, &arms, &meas);
        controller::<f32, A, N, D>(c, name, sc, &arms, &meas);
        observer::<f64, A, N, D>(c, name, sc, &arms, &meas);
        observer::<f32, A, N, D>(c, name, sc, &arms, &meas);
        let mut ctl = armloop_sim::tracking::<f64, A, N, D>(sc, &arms).unwrap();
        let mut plant = armloop_sim::plant(sc, &arms);
        let m = plant.measure().unwrap();
        let (_, out) = ctl.step(&m, false);
        // The safety layer on the plant's side: G(q) plus the checks and the shaping.
        let mut guard = armloop_sim::guard(sc, &arms).unwrap();
        let mut i = 0usize;
        c.bench_function(&format!("safety_step/{name}/f64"), |b| {
            b.iter(|| {
                i = (i + 1) % meas.len();
                black_box(guard.apply(black_box(&meas[i]), Some(black_box(&out.tau))))
            })
        });
        c.bench_function(&format!("plant_step/{name}/f64"), |b| {
            b.iter_batched_ref(
                || plant.clone(),
                |p| {
                    p.advance(black_box(&out.tau)).unwrap();
                    black_box(p.measure().unwrap())
                },
                BatchSize::SmallInput,
            )
        });
        // The same step as the plant process takes it: after a 1 ms sleep, with its caches and
        // branch predictors cooled by whatever ran meanwhile (docs/benchmarks.md). Criterion
        // counts only the step; the sleeps make this group take about 10 s per arm.
        let mut g = c.benchmark_group("plant_step_after_sleep");
        g.warm_up_time(std::time::Duration::from_millis(100));
        g.measurement_time(std::time::Duration::from_millis(300));
        g.sample_size(10);
        g.bench_function(format!("{name}/f64"), |b| {
            b.iter_custom(|iters| {
                let mut p = plant.clone();
                let mut spent = std::time::Duration::ZERO;
                for _ in 0..iters {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                    let t = std::time::Instant::now();
                    p.advance(black_box(&out.tau)).unwrap();
                    black_box(p.measure().unwrap());
                    spent += t.elapsed();
                }
                spent
            })
        });
        g.finish();
    }
}

fn baseline(c: &mut Criterion) {
    // Baseline measured in the same run: the two sin/cos pairs every 2-link step needs, so the
    // report can separate the trig floor from the rest of the step on this noisy machine.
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
}

fn per_arm(c: &mut Criterion) {
    for (name, path) in ARMS {
        let sc = load(path);
        build::dispatch(&sc, Bench(c, name)).unwrap();
    }
}

criterion_group!(benches, baseline, per_arm);
criterion_main!(benches);
