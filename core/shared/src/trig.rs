//! sin and cos in f32 arithmetic only.
//!
//! `libm::sincosf` evaluates in f64, which a single-precision FPU (Cortex-M4F) leaves to
//! software: about 1 200 instructions a call on the M4F. This one stays in f32: a Cody–Waite
//! reduction by π/2 in three parts, then Cephes' minimax polynomials for sin and cos on
//! [−π/4, π/4]. It uses only +, −, × and comparisons, so every IEEE-754 target computes the
//! same bits (Rust never fuses a·b + c on its own), and the host's f32 controller stays
//! bit-identical to the MCU's.
//!
//! Accuracy against f64 sin/cos (tested in `core/shared/tests/trig.rs`): within 2.5e-7 absolute for
//! |x| ≤ 100 rad, and within 1e-6 + 6e-8·|x|/1000 up to |x| = 2¹³, where the three-part
//! reduction still holds. Beyond 2¹³ rad (a continuous joint after more than 1 300 turns) the
//! argument, which is an exact f32 value, is reduced exactly by `libm::sincos` in f64 (Payne–
//! Hanek), so sin and cos stay within one f32 rounding of the true values up to f32::MAX (at
//! 1e9 rad the fast path alone was off by more than 1e-3, and past 1.7e7 rad outside [−1, 1]).
//! That path costs about 1 200 instructions on an M4F and is taken only for such angles.
//! NaN and ±∞ give NaN.

/// Round-to-nearest of x for |x| < 2²² (adding and subtracting 1.5·2²³).
#[inline]
fn round_nearest(x: f32) -> f32 {
    const MAGIC: f32 = 12_582_912.0;
    (x + MAGIC) - MAGIC
}

/// (sin x, cos x) in f32.
#[inline]
pub fn sincos_f32(x: f32) -> (f32, f32) {
    // Large (and non-finite) arguments: exact reduction in f64, out of line.
    if x.is_nan() || x.abs() > 8192.0 {
        return sincos_large(x);
    }
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 = P1 + P2 + P3; P1 has 8 significant bits, so k·P1 is exact for |k| < 2¹⁶.
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_79e-8;
    let kf = round_nearest(x * FRAC_2_PI);
    let r = ((x - kf * P1) - kf * P2) - kf * P3;
    let z = r * r;
    let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let c = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    // NaN and ∞ give a NaN r, and so NaN results, whatever the quadrant.
    match (kf as i32) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// (sin x, cos x) for |x| > 2¹³ or non-finite x: x is exact in f64, and libm reduces it exactly.
#[inline(never)]
#[cold]
fn sincos_large(x: f32) -> (f32, f32) {
    let (s, c) = libm::sincos(f64::from(x));
    (s as f32, c as f32)
}
