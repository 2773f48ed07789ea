//! The scalar estimator of the Jacobian error and the adaptive relaxation: convergence on an
//! exciting motion, no drift at rest, tracking a change of k, f32 against f64, and the loop
//! gain inside (0, 2) under adversarial estimates.
use armloop_controller::estimate::{
    AdaptiveRelaxation, Confidence, Relaxation, ScalarRls, ScalarRlsConfig, ScalarRlsState,
};
use armloop_controller::Field;
use armloop_shared::{Kinematics, Real, SVector, TwoLink};

/// A deterministic noise source (splitmix64 → uniform in [−1, 1)).
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// The 2-link arm swinging through q(t) = q₀ + 0.3 sin(2π f t) per joint at 1 kHz: each
/// sample's (Ẋ measured with noise σ, Ĵ q̇) for the scalar error k(t).
fn samples(
    ticks: usize,
    k: impl Fn(usize) -> f64,
    sigma: f64,
    moving: bool,
) -> Vec<(SVector<f64, 2>, SVector<f64, 2>)> {
    let arm = TwoLink::<f64>::paper();
    let mut noise = Noise(7);
    (0..ticks)
        .map(|i| {
            let t = i as f64 * 1e-3;
            let (w1, w2) = (
                2.0 * std::f64::consts::PI * 0.5,
                2.0 * std::f64::consts::PI * 0.7,
            );
            let a = if moving { 0.3 } else { 0.0 };
            let q = SVector::<f64, 2>::new(0.3 + a * (w1 * t).sin(), 1.2 + a * (w2 * t).sin());
            let qd = SVector::<f64, 2>::new(a * w1 * (w1 * t).cos(), a * w2 * (w2 * t).cos());
            let j = arm.jacobian(&q);
            let xd = j * qd + SVector::<f64, 2>::new(noise.next(), noise.next()) * sigma;
            (xd, j * qd * (1.0 - k(i)))
        })
        .collect()
}

fn run<T: Real>(
    rls: &ScalarRls<T>,
    data: &[(SVector<f64, 2>, SVector<f64, 2>)],
    mut each: impl FnMut(usize, &ScalarRlsState<T>),
) -> ScalarRlsState<T> {
    let mut s = ScalarRlsState::new(rls);
    for (i, (xd, jq)) in data.iter().enumerate() {
        rls.update(&mut s, &xd.map(T::lit), &jq.map(T::lit));
        each(i, &s);
    }
    s
}

#[test]
fn the_estimate_converges_to_the_true_k_on_an_exciting_motion() {
    // From k₀ = 0 to the true k, with sensor noise of 1 mm/s: within 1e-3 in 0.5 s, and the
    // two-standard-error interval holds the truth.
    let rls = ScalarRls::try_new(ScalarRlsConfig::<f64>::new()).unwrap();
    for k in [0.0, 0.3, 0.6, 0.9] {
        let data = samples(3000, |_| k, 1e-3, true);
        let mut at = None;
        let s = run(&rls, &data, |i, s| {
            if at.is_none() && (rls.k_hat(s) - k).abs() < 1e-3 && rls.confidence(s).converged {
                at = Some(i);
            }
        });
        let c = rls.confidence(&s);
        let at = at.unwrap_or_else(|| panic!("k = {k}: never within 1e-3 ({})", rls.k_hat(&s)));
        assert!(at < 500, "k = {k}: converged only at tick {at}");
        assert!(
            (rls.k_hat(&s) - k).abs() < 1e-3,
            "k = {k}: {}",
            rls.k_hat(&s)
        );
        assert!(
            c.converged && c.k_interval[0] <= k && k <= c.k_interval[1],
            "k = {k}: {c:?}"
        );
        // Only where both joints turn at once (and Ĵ q̇ is smallest, at k = 0.9) is a
        // sample not informative.
        assert!(s.refused < 300, "k = {k}: {} of 3000 refused", s.refused);
    }
}

#[test]
fn the_estimate_does_not_move_on_an_arm_at_rest() {
    let rls = ScalarRls::try_new(ScalarRlsConfig {
        k0: 0.2,
        ..ScalarRlsConfig::<f64>::new()
    })
    .unwrap();
    // At rest with sensor noise: Ĵ q̇ = 0, not informative, whatever the sensor says.
    let data = samples(5000, |_| 0.6, 1e-2, false);
    let s = run(&rls, &data, |_, _| {});
    assert_eq!((s.updates, s.refused), (0, 5000));
    assert_eq!(rls.k_hat(&s), 1.0 - 1.0 / (1.0 / (1.0 - 0.2)));
    assert!(!rls.confidence(&s).converged);
    // Non-finite input is refused, not absorbed.
    let mut s = ScalarRlsState::new(&rls);
    let bad = SVector::<f64, 2>::new(f64::NAN, 1.0);
    assert!(!rls.update(&mut s, &bad, &SVector::<f64, 2>::new(1.0, 0.0)));
    assert!(!rls.update(&mut s, &SVector::<f64, 2>::new(1.0, 0.0), &bad));
    assert_eq!((s.updates, s.refused), (0, 2));
}

#[test]
fn at_rest_with_a_noisy_joint_velocity_the_excitation_threshold_decides() {
    // The regressor Ĵ q̇ is itself measured: at rest with σ(q̇) = 1e-2 rad/s its noise floor
    // |Ĵ σ|² is about 9e-4 (m/s)² on the paper's arm at this pose. Below the threshold nothing moves; the
    // default ε = 1e-4 sits under that floor, and the estimate learns from noise (README:
    // set `excitation` above the noise floor of Ĵ q̇).
    let arm = TwoLink::<f64>::paper();
    let q = SVector::<f64, 2>::new(0.3, 1.2);
    let j = arm.jacobian(&q) * 0.4;
    let mut noise = Noise(21);
    let data: Vec<_> = (0..5000)
        .map(|_| {
            let qd = SVector::<f64, 2>::new(noise.next(), noise.next()) * 1e-2 * 3f64.sqrt();
            let xd = SVector::<f64, 2>::new(noise.next(), noise.next()) * 1e-2 * 3f64.sqrt();
            (xd, j * qd)
        })
        .collect();
    let above = ScalarRls::try_new(ScalarRlsConfig {
        excitation: 1e-2,
        ..ScalarRlsConfig::<f64>::new()
    })
    .unwrap();
    let s = run(&above, &data, |_, _| {});
    assert_eq!(s.updates, 0);
    let default = ScalarRls::try_new(ScalarRlsConfig::<f64>::new()).unwrap();
    let s = run(&default, &data, |_, _| {});
    assert!(s.updates > 1000, "{} updates", s.updates);
}

#[test]
fn with_forgetting_the_estimate_follows_a_tool_picked_up() {
    // k goes from 0.2 to 0.6 at t = 2 s; with μ = 0.99 (~100 updates of memory) the estimate
    // is back within 1e-2 of the new k 1 s later; with μ = 1 it is not.
    let data = samples(4000, |i| if i < 2000 { 0.2 } else { 0.6 }, 1e-3, true);
    let fast = ScalarRls::try_new(ScalarRlsConfig {
        forgetting: 0.99,
        ..ScalarRlsConfig::<f64>::new()
    })
    .unwrap();
    let mut at_3 = 0.0;
    let s = run(&fast, &data, |i, s| {
        if i == 3000 {
            at_3 = fast.k_hat(s);
        }
    });
    assert!((at_3 - 0.6).abs() < 1e-2, "{at_3}");
    assert!((fast.k_hat(&s) - 0.6).abs() < 1e-3);
    let slow = ScalarRls::try_new(ScalarRlsConfig {
        forgetting: 1.0,
        ..ScalarRlsConfig::<f64>::new()
    })
    .unwrap();
    let s = run(&slow, &data, |_, _| {});
    assert!((slow.k_hat(&s) - 0.6).abs() > 5e-2, "{}", slow.k_hat(&s));
}

#[test]
fn f32_agrees_with_f64() {
    // The same samples in f32: k̂ within 1e-4 of the f64 estimate at every tick after 100.
    let data = samples(3000, |_| 0.6, 1e-3, true);
    let r64 = ScalarRls::try_new(ScalarRlsConfig::<f64>::new()).unwrap();
    let r32 = ScalarRls::try_new(ScalarRlsConfig::<f32>::new()).unwrap();
    let mut k64 = Vec::new();
    run(&r64, &data, |_, s| k64.push(r64.k_hat(s)));
    let mut worst = 0.0f64;
    run(&r32, &data, |i, s| {
        if i >= 100 {
            worst = worst.max((f64::from(r32.k_hat(s)) - k64[i]).abs());
        }
    });
    assert!(worst < 1e-4, "f32 differs from f64 by {worst}");
}

#[test]
fn bad_settings_name_their_field() {
    let c = ScalarRlsConfig::<f64>::new();
    for (bad, field) in [
        (
            ScalarRlsConfig {
                forgetting: 0.0,
                ..c
            },
            Field::RlsForgetting,
        ),
        (
            ScalarRlsConfig {
                forgetting: 1.5,
                ..c
            },
            Field::RlsForgetting,
        ),
        (
            ScalarRlsConfig {
                excitation: f64::NAN,
                ..c
            },
            Field::RlsExcitation,
        ),
        (ScalarRlsConfig { k0: 1.0, ..c }, Field::RlsK0),
        (ScalarRlsConfig { p0: 0.0, ..c }, Field::RlsP0),
        (
            ScalarRlsConfig {
                tolerance: 1.0,
                ..c
            },
            Field::RlsTolerance,
        ),
    ] {
        assert_eq!(ScalarRls::try_new(bad).unwrap_err().field, field);
    }
    assert_eq!(
        AdaptiveRelaxation::try_new(1.2, 0.9, 0.9)
            .unwrap_err()
            .field,
        Field::RelaxationTargetG
    );
    assert_eq!(
        AdaptiveRelaxation::try_new(1.0, 0.9, 0.4)
            .unwrap_err()
            .field,
        Field::RelaxationCap
    );
}

#[test]
fn the_loop_gain_stays_in_0_2_under_adversarial_estimates() {
    // Any estimate (random, extreme, NaN, infinite, a confident wrong interval) against every
    // true k in [0, k_max]: g = λ / (1 − k) in (0, 2).
    let mut noise = Noise(11);
    let specials = [
        f64::NAN,
        f64::INFINITY,
        -f64::INFINITY,
        -1.0,
        0.0,
        0.999_999,
        1.0,
        2.0,
    ];
    let pick = |noise: &mut Noise| {
        let u = noise.next();
        if u < -0.6 {
            specials[((u + 1.0) * 20.0) as usize % specials.len()]
        } else {
            u.abs()
        }
    };
    let mut adaptive = 0;
    for k_max in [0.0, 0.5, 0.9, 0.99] {
        for cap in [0.5, 0.9, 0.999] {
            let a = AdaptiveRelaxation::try_new(1.0, k_max, cap).unwrap();
            for _ in 0..20_000 {
                let est = pick(&mut noise);
                let c = Confidence {
                    theta_se: pick(&mut noise),
                    k_interval: [pick(&mut noise), pick(&mut noise)],
                    converged: noise.next() > -0.5,
                };
                let (lambda, how) = a.lambda(est, &c);
                adaptive += usize::from(how == Relaxation::Adaptive);
                for i in 0..=20 {
                    let k = k_max * i as f64 / 20.0;
                    let g = lambda / (1.0 - k);
                    assert!(
                        g > 0.0 && g < 2.0,
                        "k̂ {est}, {c:?}, k {k}: λ {lambda}, g {g}"
                    );
                }
            }
        }
    }
    assert!(
        adaptive > 10_000,
        "the adversary never reached the adaptive branch"
    );
    // And where the estimate is right, g is the target (deadbeat) near k_max.
    let a = AdaptiveRelaxation::try_new(1.0, 0.9, 0.9).unwrap();
    let c = Confidence {
        theta_se: 0.0,
        k_interval: [0.85, 0.85],
        converged: true,
    };
    let (l, how) = a.lambda(0.85, &c);
    assert_eq!(how, Relaxation::Adaptive);
    assert!((l / (1.0 - 0.85) - 1.0f64).abs() < 1e-12);
    // Below 1 − 2c (1 − k_max) = 0.82 the band's top holds it: g = 0.18 / 0.2 = 0.9 at 0.8.
    let c = Confidence {
        k_interval: [0.8, 0.8],
        ..c
    };
    let (l, _) = a.lambda(0.8, &c);
    assert!((l - a.ceiling()).abs() < 1e-15 && (l / 0.2 - 0.9f64).abs() < 1e-12);
}

mod tool {
    //! The tool estimator: the 2-link arm with a forearm extension, and a turning tip frame.
    use super::Noise;
    use armloop_controller::estimate::{ToolRls, ToolRlsConfig, ToolRlsState};
    use armloop_controller::Field;
    use armloop_shared::{Kinematics, Real, SMatrix, SVector, ToolKinematics, TwoLink};

    /// The paper's arm with a tool 0.3 m beyond its 5 m forearm that its model lacks: each
    /// sample's (Φ, Ẋ − Ĵ q̇), Ẋ with noise σ.
    fn samples(
        ticks: usize,
        sigma: f64,
        moving: bool,
    ) -> Vec<(SMatrix<f64, 2, 3>, SVector<f64, 2>)> {
        let model = TwoLink::<f64>::paper();
        let plant = model.with_tool(&SVector::<f64, 3>::new(0.3, 0.0, 0.0));
        let mut noise = Noise(11);
        (0..ticks)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let a = if moving { 0.3 } else { 0.0 };
                let (w1, w2) = (3.1, 4.4);
                let q = SVector::<f64, 2>::new(0.3 + a * (w1 * t).sin(), 1.2 + a * (w2 * t).sin());
                let qd = SVector::<f64, 2>::new(a * w1 * (w1 * t).cos(), a * w2 * (w2 * t).cos());
                let xd = plant.jacobian(&q) * qd
                    + SVector::<f64, 2>::new(noise.next(), noise.next()) * sigma;
                (model.tool_regressor(&q, &qd), xd - model.jacobian(&q) * qd)
            })
            .collect()
    }

    fn run<T: Real>(
        rls: &ToolRls<T>,
        data: &[(SMatrix<f64, 2, 3>, SVector<f64, 2>)],
        mut each: impl FnMut(usize, &ToolRlsState<T>),
    ) -> ToolRlsState<T> {
        let mut s = ToolRlsState::new(rls);
        for (i, (phi, miss)) in data.iter().enumerate() {
            rls.update(&mut s, &phi.map(T::lit), &miss.map(T::lit));
            each(i, &s);
        }
        s
    }

    #[test]
    fn the_offset_converges_on_an_exciting_motion() {
        let rls = ToolRls::try_new(ToolRlsConfig::<f64>::new()).unwrap();
        // Without noise: to 1e-6 m (the prior's pull); with 1 mm/s: to 1 mm in under 0.5 s,
        // the truth within three standard errors at the end.
        for (sigma, bound) in [(0.0, 1e-6f64), (1e-3, 1e-3)] {
            let data = samples(3000, sigma, true);
            let mut at = None;
            let s = run(&rls, &data, |i, s| {
                if at.is_none() && (s.offset[0] - 0.3).abs() < bound.max(1e-3) {
                    at = Some(i);
                }
            });
            let c = rls.confidence(&s);
            let err = (s.offset[0] - 0.3).abs();
            assert!(err < bound, "σ = {sigma}: {:?}", s.offset);
            assert!(at.unwrap() < 500, "σ = {sigma}: within 1 mm at tick {at:?}");
            assert!(c.converged && c.informed == [true, false, false], "{c:?}");
            assert!(
                err <= 3.0 * c.se[0] + 1e-12,
                "σ = {sigma}: {err} vs se {:?}",
                c.se
            );
            // The axes the 2-link model cannot carry stay at the prior.
            assert_eq!((s.offset[1], s.offset[2]), (0.0, 0.0));
        }
    }

    #[test]
    fn the_offset_does_not_move_at_rest_and_refuses_bad_samples() {
        let rls = ToolRls::try_new(ToolRlsConfig::<f64>::new()).unwrap();
        let s = run(&rls, &samples(2000, 1e-2, false), |_, _| {});
        assert_eq!((s.updates, s.refused), (0, 2000));
        assert_eq!(s.offset, SVector::<f64, 3>::zeros());
        assert!(!rls.confidence(&s).converged);
        let mut s = ToolRlsState::new(&rls);
        let phi = SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        assert!(!rls.update(&mut s, &phi, &SVector::<f64, 2>::new(f64::NAN, 0.0)));
        assert!(!rls.update(&mut s, &(phi * f64::INFINITY), &SVector::<f64, 2>::zeros()));
        // A wild sample cannot throw the estimate past its bound.
        assert!(rls.update(&mut s, &phi, &SVector::<f64, 2>::new(1e9, -1e9)));
        assert!(s.offset.norm() <= 0.5 + 1e-12, "{:?}", s.offset);
        assert!(s.gain.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn a_turning_tip_frame_recovers_a_3d_offset() {
        // Φ = [ω]× R on a tip that turns about changing axes: all three axes informed.
        let rls = ToolRls::try_new(ToolRlsConfig::<f64>::new()).unwrap();
        let mut s = ToolRlsState::new(&rls);
        let p = SVector::<f64, 3>::new(0.05, -0.02, 0.12);
        let mut noise = Noise(5);
        for i in 0..2000 {
            let t = i as f64 * 1e-3;
            let w = SVector::<f64, 3>::new((2.0 * t).sin(), (3.0 * t).cos(), 0.7 * (t).sin());
            let r = nalgebra::Rotation3::from_euler_angles(t, 0.5 * t, -0.3 * t).into_inner();
            let phi: SMatrix<f64, 3, 3> = w.cross_matrix() * r;
            let y = phi * p + SVector::<f64, 3>::from_fn(|_, _| noise.next() * 1e-4);
            rls.update(&mut s, &phi, &y);
        }
        let c = rls.confidence(&s);
        assert!((s.offset - p).amax() < 1e-4, "{:?}", s.offset);
        assert!(c.converged && c.informed == [true; 3], "{c:?}");
    }

    #[test]
    fn f32_agrees_with_f64() {
        let data = samples(3000, 1e-3, true);
        let a = run(
            &ToolRls::try_new(ToolRlsConfig::<f64>::new()).unwrap(),
            &data,
            |_, _| {},
        );
        let b = run(
            &ToolRls::try_new(ToolRlsConfig::<f32>::new()).unwrap(),
            &data,
            |_, _| {},
        );
        let d = (a.offset[0] - f64::from(b.offset[0])).abs();
        println!("tool offset, f32 against f64: {d:.2e} m");
        assert!(d < 1e-4, "{d}");
    }

    #[test]
    fn bad_settings_name_their_field() {
        let base = ToolRlsConfig::<f64>::new();
        for (c, field) in [
            (
                ToolRlsConfig {
                    forgetting: 0.0,
                    ..base
                },
                Field::ToolForgetting,
            ),
            (
                ToolRlsConfig {
                    excitation: 0.0,
                    ..base
                },
                Field::ToolExcitation,
            ),
            (
                ToolRlsConfig {
                    p0: f64::NAN,
                    ..base
                },
                Field::ToolP0,
            ),
            (
                ToolRlsConfig {
                    max_offset: -1.0,
                    ..base
                },
                Field::ToolMaxOffset,
            ),
            (
                ToolRlsConfig {
                    tolerance: 0.0,
                    ..base
                },
                Field::ToolTolerance,
            ),
        ] {
            assert_eq!(ToolRls::try_new(c).unwrap_err().field, field);
        }
    }
}

mod broyden {
    //! The Broyden estimator of the task-space correction C (Ĵ_B = (I + C) Ĵ).
    use super::Noise;
    use armloop_controller::estimate::{Broyden, BroydenConfig, BroydenState};
    use armloop_controller::Field;
    use armloop_shared::{Real, SMatrix, SVector};

    /// v = Ĵ q̇ turning slowly, one turn in 6.3 s (the default circle's), |v| = 0.2 m/s;
    /// Ẋ = (I + C) v with noise σ.
    fn samples(
        ticks: usize,
        c: SMatrix<f64, 2, 2>,
        sigma: f64,
    ) -> Vec<(SVector<f64, 2>, SVector<f64, 2>)> {
        let mut noise = Noise(3);
        (0..ticks)
            .map(|i| {
                let t = i as f64 * 1e-3;
                let v = SVector::<f64, 2>::new(t.cos(), t.sin()) * 0.2;
                let xd = v + c * v + SVector::<f64, 2>::new(noise.next(), noise.next()) * sigma;
                (v, xd)
            })
            .collect()
    }

    fn run<T: Real>(
        b: &Broyden<T>,
        data: &[(SVector<f64, 2>, SVector<f64, 2>)],
    ) -> BroydenState<T, 2> {
        let mut s = BroydenState::new(b);
        for (v, xd) in data {
            b.update(&mut s, &v.map(T::lit), &xd.map(T::lit));
        }
        s
    }

    #[test]
    fn the_correction_converges_on_a_slowly_turning_motion() {
        // A scalar error (k = 0.6: C = 1.5 I) and a general miscalibration.
        let b = Broyden::try_new(BroydenConfig::<f64>::new()).unwrap();
        for c in [
            SMatrix::<f64, 2, 2>::identity() * 1.5,
            SMatrix::<f64, 2, 2>::new(0.3, -0.2, 0.1, -0.4),
        ] {
            let s = run(&b, &samples(3000, c, 0.0));
            assert!((s.correction - c).amax() < 1e-4, "{:?}", s.correction);
            assert!(b.converged(&s) && b.relative_error(&s) < 1e-2);
            // With 1 mm/s of noise: to 1e-2.
            let s = run(&b, &samples(3000, c, 1e-3));
            assert!((s.correction - c).amax() < 1e-2, "{:?}", s.correction);
        }
    }

    #[test]
    fn the_correction_does_not_move_at_rest_and_refuses_bad_samples() {
        let b = Broyden::try_new(BroydenConfig::<f64>::new()).unwrap();
        let mut s = BroydenState::<f64, 2>::new(&b);
        let mut noise = Noise(9);
        for _ in 0..1000 {
            // At rest: v = 0 whatever the sensor says.
            let xd = SVector::<f64, 2>::new(noise.next(), noise.next()) * 1e-2;
            assert!(!b.update(&mut s, &SVector::zeros(), &xd));
        }
        assert_eq!((s.updates, s.refused), (0, 1000));
        assert_eq!(s.correction, SMatrix::<f64, 2, 2>::zeros());
        assert!(!b.converged(&s));
        let v = SVector::<f64, 2>::new(0.1, 0.0);
        assert!(!b.update(&mut s, &v, &SVector::<f64, 2>::new(f64::NAN, 0.0)));
        // A wild sample is bounded.
        assert!(b.update(&mut s, &v, &SVector::<f64, 2>::new(1e12, -1e12)));
        assert!(s.correction.amax() <= 10.0);
    }

    #[test]
    fn f32_agrees_with_f64() {
        let data = samples(3000, SMatrix::<f64, 2, 2>::new(0.3, -0.2, 0.1, -0.4), 1e-3);
        let a = run(
            &Broyden::try_new(BroydenConfig::<f64>::new()).unwrap(),
            &data,
        );
        let b = run(
            &Broyden::try_new(BroydenConfig::<f32>::new()).unwrap(),
            &data,
        );
        let d = (a.correction - b.correction.map(f64::from)).amax();
        println!("Broyden correction, f32 against f64: {d:.2e}");
        assert!(d < 1e-3, "{d}");
    }

    #[test]
    fn bad_settings_name_their_field() {
        let base = BroydenConfig::<f64>::new();
        for (c, field) in [
            (
                BroydenConfig {
                    forgetting: 1.5,
                    ..base
                },
                Field::BroydenForgetting,
            ),
            (
                BroydenConfig {
                    excitation: -1.0,
                    ..base
                },
                Field::BroydenExcitation,
            ),
            (BroydenConfig { p0: 0.0, ..base }, Field::BroydenP0),
            (
                BroydenConfig {
                    max_correction: f64::INFINITY,
                    ..base
                },
                Field::BroydenMaxCorrection,
            ),
            (
                BroydenConfig {
                    tolerance: 1.0,
                    ..base
                },
                Field::BroydenTolerance,
            ),
        ] {
            assert_eq!(Broyden::try_new(c).unwrap_err().field, field);
        }
    }
}
