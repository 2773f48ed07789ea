//! The sensor chain: encoders count, the drive differentiates them through its low-pass, a
//! tachometer is noisy but seeded, every reading is as late as the delay, and bad values name
//! their field.
use armloop_plant::{SensorChain, SensorChainConfig, Velocity};
use armloop_shared::{Measurement, SVector};

const DT: f64 = 1e-3;

fn cfg(counts: Option<[f64; 2]>, velocity: Velocity, delay: u8) -> SensorChainConfig<2> {
    SensorChainConfig {
        counts,
        velocity,
        delay,
        dt: DT,
        seed: 11,
    }
}

/// The plant's measurement at tick k of a smooth motion.
fn truth(k: usize) -> Measurement<f64, 2, 2> {
    let t = k as f64 * DT;
    let mut m = Measurement::zeros();
    m.t = t;
    m.q = SVector::from([0.3 + 0.5 * t.sin(), -1.0 + 0.2 * t]);
    m.qd = SVector::from([0.5 * t.cos(), 0.2]);
    m.qdd = SVector::from([-0.5 * t.sin(), 0.0]);
    m.x = SVector::from([t, 2.0 * t]);
    m
}

#[test]
fn encoders_read_whole_counts_and_the_rest_passes_unchanged() {
    let counts = [131_072.0, 16_384.0];
    let mut c = SensorChain::<2, 2>::new(cfg(Some(counts), Velocity::Exact, 0)).unwrap();
    for k in 0..1000 {
        let (m, s) = (truth(k), c.sense(&truth(k)));
        for (i, c) in counts.iter().enumerate() {
            let step = 2.0 * std::f64::consts::PI / c;
            let n = s.q[i] / step;
            assert!(
                (n - n.round()).abs() < 1e-6,
                "tick {k}: joint {i} reads {n} counts"
            );
            assert!((s.q[i] - m.q[i]).abs() <= step / 2.0 + 1e-15);
        }
        assert_eq!((s.qd, s.qdd, s.x, s.t), (m.qd, m.qdd, m.x, m.t));
    }
}

#[test]
fn the_drive_differentiates_the_counts_through_its_low_pass() {
    let counts = Some([131_072.0; 2]);
    let mut c =
        SensorChain::<2, 2>::new(cfg(counts, Velocity::Drive { cutoff_hz: 100.0 }, 0)).unwrap();
    let alpha = 1.0 - (-2.0 * std::f64::consts::PI * 100.0 * DT).exp();
    let (mut last, mut qd) = (None::<SVector<f64, 2>>, SVector::<f64, 2>::zeros());
    let mut worst: f64 = 0.0;
    for k in 0..2000 {
        let s = c.sense(&truth(k));
        if let Some(l) = last {
            qd += ((s.q - l) / DT - qd) * alpha;
        }
        last = Some(s.q);
        assert_eq!(s.qd, qd, "tick {k}");
        if k > 200 {
            worst = worst.max((s.qd - truth(k).qd).norm());
        }
    }
    // Quantisation through the filter (4.8e-5 rad / 1 ms, cut by α ≈ 0.47) and its lag.
    assert!(worst < 0.05, "{worst}");
}

#[test]
fn a_tachometer_is_noisy_and_the_same_seed_gives_the_same_noise() {
    let run = |seed| {
        let mut k = cfg(None, Velocity::Tachometer { noise: 1e-2 }, 0);
        k.seed = seed;
        let mut c = SensorChain::<2, 2>::new(k).unwrap();
        (0..500).map(|i| c.sense(&truth(i)).qd).collect::<Vec<_>>()
    };
    let (a, b, other) = (run(3), run(3), run(4));
    assert_eq!(a, b);
    assert_ne!(a, other);
    let rms = (a
        .iter()
        .enumerate()
        .map(|(i, v)| (v - truth(i).qd).norm_squared())
        .sum::<f64>()
        / (2.0 * a.len() as f64))
        .sqrt();
    assert!((rms - 1e-2).abs() < 1.5e-3, "{rms}");
}

#[test]
fn every_reading_is_as_late_as_the_delay() {
    for delay in 0..=2u8 {
        let mut c = SensorChain::<2, 2>::new(cfg(None, Velocity::Exact, delay)).unwrap();
        for k in 0..50 {
            let s = c.sense(&truth(k));
            let mut late = truth(k.saturating_sub(delay as usize));
            // The readings are late; the sample's time is the loop's.
            late.t = truth(k).t;
            assert_eq!(s, late, "delay {delay}, tick {k}");
        }
    }
}

#[test]
fn bad_values_name_their_field() {
    let bad = |c: SensorChainConfig<2>| SensorChain::<2, 2>::new(c).unwrap_err().field;
    assert_eq!(bad(cfg(Some([8.0, 16.0]), Velocity::Exact, 0)), "counts");
    assert_eq!(bad(cfg(Some([100.5, 16.0]), Velocity::Exact, 0)), "counts");
    assert_eq!(bad(cfg(None, Velocity::Exact, 3)), "delay");
    assert_eq!(
        bad(cfg(None, Velocity::Drive { cutoff_hz: 500.0 }, 0)),
        "velocity"
    );
    assert_eq!(
        bad(cfg(None, Velocity::Tachometer { noise: f64::NAN }, 0)),
        "velocity"
    );
    let mut c = cfg(None, Velocity::Exact, 0);
    c.dt = 0.0;
    assert_eq!(bad(c), "dt");
}
