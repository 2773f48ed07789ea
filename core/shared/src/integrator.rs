//! Fixed-step fourth-order Runge–Kutta on (q, q̇).
use crate::{Dynamics, Real};
use nalgebra::SVector;

/// Joint positions and velocities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState<T: Real, const N: usize> {
    /// q, rad.
    pub q: SVector<T, N>,
    /// q̇, rad/s.
    pub qd: SVector<T, N>,
}

/// One RK4 step of length `h` under constant torque `tau`. `None` when the mass matrix stops
/// being positive definite (a non-finite state).
pub fn rk4_step<T: Real, A: Dynamics<T, N>, const N: usize>(
    arm: &A,
    s: &JointState<T, N>,
    tau: &SVector<T, N>,
    h: T,
) -> Option<JointState<T, N>> {
    let f = |q: &SVector<T, N>, qd: &SVector<T, N>| arm.forward_dynamics(q, qd, tau);
    let half = h * T::lit(0.5);
    let a1 = f(&s.q, &s.qd)?;
    let (q2, v2) = (s.q + s.qd * half, s.qd + a1 * half);
    let a2 = f(&q2, &v2)?;
    let (q3, v3) = (s.q + v2 * half, s.qd + a2 * half);
    let a3 = f(&q3, &v3)?;
    let (q4, v4) = (s.q + v3 * h, s.qd + a3 * h);
    let a4 = f(&q4, &v4)?;
    let sixth = h / T::lit(6.0);
    let two = T::lit(2.0);
    Some(JointState {
        q: s.q + (s.qd + v2 * two + v3 * two + v4) * sixth,
        qd: s.qd + (a1 + a2 * two + a3 * two + a4) * sixth,
    })
}
