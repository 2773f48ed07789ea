use nalgebra::RealField;

/// The scalar every model and law is generic over: `f32` or `f64`.
///
/// It is nalgebra's [`RealField`] (backed by `libm` in `no_std` builds) plus the few helpers the
/// models need. The trigonometry goes through [`Real::sincos`] so that every model evaluates
/// its angles through one place: `libm::sincos` for f64, and for f32 the f32-only
/// [`sincos_f32`](crate::sincos_f32), which a single-precision FPU runs in hardware.
pub trait Real: RealField + Copy {
    /// Converts an `f64` constant (a literal, a parameter) to this scalar.
    fn lit(x: f64) -> Self;
    /// Converts this scalar to `f64` (for logging and comparison).
    fn to_f64(self) -> f64;
    /// `(sin x, cos x)`.
    fn sincos(self) -> (Self, Self);
}

impl Real for f64 {
    #[inline]
    fn lit(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn sincos(self) -> (Self, Self) {
        libm::sincos(self)
    }
}

impl Real for f32 {
    #[inline]
    fn lit(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn sincos(self) -> (Self, Self) {
        crate::trig::sincos_f32(self)
    }
}
