//! The f32-only sin/cos against f64.
use armloop_shared::sincos_f32;

fn worst_error(lo: f64, hi: f64, n: usize) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..=n {
        let x = (lo + (hi - lo) * i as f64 / n as f64) as f32;
        let (s, c) = sincos_f32(x);
        let xd = f64::from(x);
        worst = worst
            .max((f64::from(s) - xd.sin()).abs())
            .max((f64::from(c) - xd.cos()).abs());
    }
    worst
}

#[test]
fn accurate_over_joint_angles() {
    let w = worst_error(-100.0, 100.0, 2_000_000);
    println!("sincos_f32 worst absolute error on [-100, 100] rad: {w:.3e}");
    assert!(w < 2.5e-7, "worst error {w:e}");
}

#[test]
fn bounded_for_many_turns() {
    let w = worst_error(-32768.0, 32768.0, 1_000_000);
    println!("sincos_f32 worst absolute error on [-2^15, 2^15] rad: {w:.3e}");
    assert!(w < 1e-6 + 6e-8 * 32.768, "worst error {w:e}");
}

#[test]
fn huge_angles_stay_exact_up_to_1e9_rad_and_beyond() {
    // Issue 8: the fast path left [−1, 1] beyond ~1.7e7 rad and was off by 1e-3 from ~1.3e5.
    for (lo, hi) in [(8192.0, 2e5), (1e7, 2e7), (9.9e8, 1.0e9), (-1.0e9, -9.9e8)] {
        let w = worst_error(lo, hi, 200_000);
        println!("sincos_f32 worst absolute error on [{lo:e}, {hi:e}] rad: {w:.3e}");
        assert!(w < 6e-8, "[{lo}, {hi}]: worst error {w:e}");
    }
    for x in [1e9f32, 3.0e38, -3.0e38, f32::MAX] {
        let (s, c) = sincos_f32(x);
        let xd = f64::from(x);
        assert!((f64::from(s) - xd.sin()).abs() < 6e-8, "{x}");
        assert!((f64::from(c) - xd.cos()).abs() < 6e-8, "{x}");
    }
}

#[test]
fn exact_at_quadrant_points_and_signs() {
    use std::f32::consts::{FRAC_PI_2, PI};
    assert_eq!(sincos_f32(0.0), (0.0, 1.0));
    let (s, c) = sincos_f32(FRAC_PI_2);
    assert!((s - 1.0).abs() < 1e-7 && c.abs() < 1e-7);
    let (s, c) = sincos_f32(-PI);
    assert!(s.abs() < 1e-6 && (c + 1.0).abs() < 1e-7);
    let (s, c) = sincos_f32(-3.0 * FRAC_PI_2 + 0.1);
    assert!(s > 0.0 && c < 0.0, "quadrant of -3π/2 + 0.1: ({s}, {c})");
}

#[test]
fn non_finite_gives_nan() {
    for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let (s, c) = sincos_f32(x);
        assert!(s.is_nan() && c.is_nan(), "{x}: ({s}, {c})");
    }
}
