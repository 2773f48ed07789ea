//! A Kalman filter per joint on a constant-acceleration model driven by white jerk.
//!
//! State x = (q, q̇, a) per joint, with
//!
//! ```text
//! x⁺ = F x + B u,   F = | 1  dt  dt²/2 |   B = | dt²/2 |
//!                       | 0  1   dt    |       | dt    |
//!                       | 0  0   1     |       | 0     |
//! Q = j² | dt⁵/20  dt⁴/8  dt³/6 |
//!        | dt⁴/8   dt³/3  dt²/2 |   (j: the white jerk's amplitude spectral density)
//!        | dt³/6   dt²/2  dt    |
//! ```
//!
//! Without an input (u = 0), a is the joint's acceleration and q̂̈ = â. With the model's
//! acceleration u = M⁻¹(τ − h) of the commanded torque as input, a is only what the model does
//! not explain (an unknown tool, friction) and q̂̈ = u + â: a disturbance observer, which can
//! follow a fast-changing acceleration with a small j because the model carries most of it.
//!
//! Each sample: predict, then a scalar update with the encoder (H = (1 0 0), variance
//! `q_noise²`) and, where the drive gives one, a second with its velocity (H = (0 1 0)) —
//! sequential scalar updates, exact for independent noises, with no matrix inverse. The
//! readings are `delay` samples late: the filter runs on their time and its output is
//! predicted over the delay (with the inputs of the torques commanded meanwhile).
use super::{JointEstimate, JointReading, ObserverConfig};
use armloop_shared::{Real, SMatrix, SVector};

type M3<T> = SMatrix<T, 3, 3>;
type V3<T> = SVector<T, 3>;

/// The filter's constants, made once from an [`ObserverConfig`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointKalman<T: Real> {
    f: M3<T>,
    b: V3<T>,
    q: M3<T>,
    r_q: T,
    r_qd: T,
    delay: usize,
}

/// Each joint's estimate and covariance, on the readings' time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KalmanState<T: Real, const N: usize> {
    x: [V3<T>; N],
    p: [M3<T>; N],
    started: bool,
}

impl<T: Real, const N: usize> KalmanState<T, N> {
    /// Before the first reading.
    pub fn new() -> Self {
        Self {
            x: [V3::zeros(); N],
            p: [M3::zeros(); N],
            started: false,
        }
    }
}

impl<T: Real, const N: usize> Default for KalmanState<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> JointKalman<T> {
    /// The constants for `c` (validated by the caller).
    pub fn new(c: &ObserverConfig<T>) -> Self {
        let (dt, z, one) = (c.dt, T::zero(), T::one());
        let dt2 = dt * dt;
        let half = T::lit(0.5);
        let f = M3::new(one, dt, dt2 * half, z, one, dt, z, z, one);
        let b = V3::new(dt2 * half, dt, z);
        let j2 = c.jerk * c.jerk;
        let (d3, d4, d5) = (dt2 * dt, dt2 * dt2, dt2 * dt2 * dt);
        let q = M3::new(
            d5 / T::lit(20.0),
            d4 / T::lit(8.0),
            d3 / T::lit(6.0),
            d4 / T::lit(8.0),
            d3 / T::lit(3.0),
            dt2 * half,
            d3 / T::lit(6.0),
            dt2 * half,
            dt,
        ) * j2;
        Self {
            f,
            b,
            q,
            r_q: c.q_noise * c.q_noise,
            r_qd: c.qd_noise * c.qd_noise,
            delay: usize::from(c.delay),
        }
    }

    /// One sample; `inputs`, when given, is the model's acceleration (see
    /// [`Observer::process`](super::Observer::process)).
    pub fn process<const N: usize, F>(
        &self,
        s: &mut KalmanState<T, N>,
        reading: &JointReading<T, N>,
        mut inputs: Option<F>,
    ) -> JointEstimate<T, N>
    where
        F: FnMut(&SVector<T, N>, &SVector<T, N>, usize) -> SVector<T, N>,
    {
        if !s.started {
            self.start(s, reading);
        } else {
            // The reading is of sample k − d; the filter was at k − d − 1, and the torque that
            // acted between them was commanded d samples before the last command.
            let u = match inputs.as_mut() {
                Some(f) => f(&joint(&s.x, 0), &joint(&s.x, 1), self.delay),
                None => SVector::zeros(),
            };
            for i in 0..N {
                s.x[i] = self.f * s.x[i] + self.b * u[i];
                s.p[i] = self.f * s.p[i] * self.f.transpose() + self.q;
                update(&mut s.x[i], &mut s.p[i], 0, reading.q[i], self.r_q);
                if let Some(qd) = &reading.qd {
                    update(&mut s.x[i], &mut s.p[i], 1, qd[i], self.r_qd);
                }
            }
        }
        // Over the delay to the present sample, with the inputs of the torques commanded
        // meanwhile; then the acceleration now, the model's under the last command plus what it
        // does not explain.
        let mut x = s.x;
        for step in 0..self.delay {
            let u = match inputs.as_mut() {
                Some(f) => f(&joint(&x, 0), &joint(&x, 1), self.delay - 1 - step),
                None => SVector::zeros(),
            };
            for i in 0..N {
                x[i] = self.f * x[i] + self.b * u[i];
            }
        }
        let (q, qd) = (joint(&x, 0), joint(&x, 1));
        let u = match inputs.as_mut() {
            Some(f) => f(&q, &qd, 0),
            None => SVector::zeros(),
        };
        JointEstimate {
            q,
            qd,
            qdd: joint(&x, 2) + u,
        }
    }

    fn start<const N: usize>(&self, s: &mut KalmanState<T, N>, reading: &JointReading<T, N>) {
        // Velocity and acceleration unknown, the arm taken to start near rest: 0.1 rad/s and
        // 1 rad/s² of prior spread. A wider prior lets the first samples' quantisation through
        // as accelerations of tens of rad/s², which a law feeding q̈ back turns into torque.
        let (pv, pa) = match &reading.qd {
            Some(_) => (self.r_qd, T::one()),
            None => (T::lit(0.01), T::one()),
        };
        for i in 0..N {
            let v = reading.qd.as_ref().map_or(T::zero(), |qd| qd[i]);
            s.x[i] = V3::new(reading.q[i], v, T::zero());
            s.p[i] = M3::from_diagonal(&V3::new(self.r_q, pv, pa));
        }
        s.started = true;
    }
}

/// Component `c` of every joint's state.
fn joint<T: Real, const N: usize>(x: &[V3<T>; N], c: usize) -> SVector<T, N> {
    SVector::from_fn(|i, _| x[i][c])
}

/// The scalar update with a reading `z` of component `c`, variance `r`: Joseph-free, with P
/// kept symmetric by updating it as P − k (P h)ᵀ with k = P h / s.
fn update<T: Real>(x: &mut V3<T>, p: &mut M3<T>, c: usize, z: T, r: T) {
    let ph = p.column(c).into_owned();
    let s = ph[c] + r;
    let k = ph / s;
    *x += k * (z - x[c]);
    *p -= k * ph.transpose();
    *p = (*p + p.transpose()) * T::lit(0.5);
}
