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
    let a1 = arm.forward_dynamics(&s.q, &s.qd, tau)?;
    rk4_step_from(arm, s, tau, h, &a1)
}

/// [`rk4_step`] with the first stage's q̈ at `s` under `tau` already known (a plant that has
/// just reported it, [`Dynamics::state_dynamics`]); the same arithmetic, one solve fewer.
pub fn rk4_step_from<T: Real, A: Dynamics<T, N>, const N: usize>(
    arm: &A,
    s: &JointState<T, N>,
    tau: &SVector<T, N>,
    h: T,
    a1: &SVector<T, N>,
) -> Option<JointState<T, N>> {
    let f = |q: &SVector<T, N>, qd: &SVector<T, N>| arm.forward_dynamics(q, qd, tau);
    let half = h * T::lit(0.5);
    let a1 = *a1;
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
