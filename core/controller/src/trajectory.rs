//! Reference trajectories with analytic position, velocity and acceleration.
use armloop_shared::spatial::Vec3;
use armloop_shared::task::{rotation_exp, rotation_log};
use armloop_shared::{Real, SVector};

/// The reference at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T: Real, const D: usize> {
    /// Xd, m.
    pub x: SVector<T, D>,
    /// Ẋd, m/s.
    pub xd: SVector<T, D>,
    /// Ẍd, m/s².
    pub xdd: SVector<T, D>,
}

impl<T: Real, const D: usize> Reference<T, D> {
    /// The same reference in scalar `U`.
    pub fn cast<U: Real>(&self) -> Reference<U, D> {
        let c = |v: &SVector<T, D>| v.map(|x| U::lit(x.to_f64()));
        Reference {
            x: c(&self.x),
            xd: c(&self.xd),
            xdd: c(&self.xdd),
        }
    }

    /// The name of the first non-finite field, if any.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        let finite = |v: &SVector<T, D>| v.iter().all(|x| x.is_finite());
        if !finite(&self.x) {
            Some("xd_ref")
        } else if !finite(&self.xd) {
            Some("xd_dot_ref")
        } else if !finite(&self.xdd) {
            Some("xd_ddot_ref")
        } else {
            None
        }
    }
}

/// A task-space reference.
///
/// For a pose (D = 6, see [`armloop_shared::task`]) the last three coordinates of a point are
/// a rotation vector: a circle keeps the orientation of its centre (u and v have no
/// orientation part), and a line or a quintic moves the orientation along the geodesic
/// R(s) = exp(s φ) R₀, φ = log(R₁ R₀ᵀ), with the same timing s(t) as the position, so that
/// ω = ṡ φ and α = s̈ φ.
///
/// ```
/// use armloop_controller::Trajectory;
/// use armloop_shared::SVector;
/// let t = Trajectory::Quintic {
///     from: SVector::<f64, 2>::new(0.0, 5.0),
///     to: SVector::<f64, 2>::new(1.0, 5.0),
///     duration: 2.0,
/// };
/// let mid = t.sample(1.0);
/// assert!((mid.x[0] - 0.5).abs() < 1e-12 && mid.xdd.norm() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Trajectory<T: Real, const D: usize> {
    /// Stay at a point.
    Hold {
        /// The point, m.
        point: SVector<T, D>,
    },
    /// X = c + r (cos(ωt + φ) u + sin(ωt + φ) v), for orthonormal u, v.
    Circle {
        /// Centre c, m.
        center: SVector<T, D>,
        /// First in-plane unit axis u.
        u: SVector<T, D>,
        /// Second in-plane unit axis v.
        v: SVector<T, D>,
        /// Radius r, m.
        radius: T,
        /// Angular rate ω, rad/s.
        omega: T,
        /// Phase φ at t = 0, rad.
        phase: T,
    },
    /// From `from` to `to` at constant speed over `duration`, then hold at `to`.
    Line {
        /// Start point, m.
        from: SVector<T, D>,
        /// End point, m.
        to: SVector<T, D>,
        /// Travel time, s.
        duration: T,
    },
    /// From `from` to `to` with the quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (zero velocity and
    /// acceleration at both ends), then hold at `to`.
    Quintic {
        /// Start point, m.
        from: SVector<T, D>,
        /// End point, m.
        to: SVector<T, D>,
        /// Travel time, s.
        duration: T,
    },
}

impl<T: Real, const D: usize> Trajectory<T, D> {
    /// The time to sample after `ticks` periods of `dt` s, reduced so that it stays small: a
    /// circle's time modulo its period, a line's or quintic's clamped past its end, a hold's 0.
    ///
    /// Time is kept outside the controller as an integer count of ticks and reduced here in
    /// f64, so that an f32 controller samples a 24 h run as accurately as its first minute (in
    /// f32, t = 86 400 s has an ulp of 7.8 ms, more than the control period).
    ///
    /// ```
    /// use armloop_controller::Trajectory;
    /// use armloop_shared::SVector;
    /// let c = Trajectory::<f32, 2>::Circle {
    ///     center: SVector::zeros(), u: SVector::x(), v: SVector::y(),
    ///     radius: 1.0, omega: 1.0, phase: 0.0,
    /// };
    /// let t = c.time_at(86_400_000, 1e-3); // 24 h at 1 kHz
    /// assert!(t >= 0.0 && t < 6.3);
    /// ```
    pub fn time_at(&self, ticks: u64, dt: f64) -> T {
        let t = ticks as f64 * dt;
        match *self {
            Trajectory::Hold { .. } => T::zero(),
            Trajectory::Circle { omega, .. } => {
                let w = omega.to_f64();
                if w == 0.0 {
                    T::zero()
                } else {
                    let period = core::f64::consts::TAU / w.abs();
                    let turns = (t / period) as u64; // t >= 0: truncation is floor
                    T::lit(t - turns as f64 * period)
                }
            }
            Trajectory::Line { duration, .. } | Trajectory::Quintic { duration, .. } => {
                T::lit(t.min(duration.to_f64() + 1.0))
            }
        }
    }

    /// Xd, Ẋd, Ẍd at time `t` (s).
    pub fn sample(&self, t: T) -> Reference<T, D> {
        let zero = SVector::zeros();
        match *self {
            Trajectory::Hold { point } => Reference {
                x: point,
                xd: zero,
                xdd: zero,
            },
            Trajectory::Circle {
                center,
                u,
                v,
                radius,
                omega,
                phase,
            } => {
                let (s, c) = (omega * t + phase).sincos();
                let (rw, rw2) = (radius * omega, radius * omega * omega);
                Reference {
                    x: center + (u * c + v * s) * radius,
                    xd: (v * c - u * s) * rw,
                    xdd: -(u * c + v * s) * rw2,
                }
            }
            Trajectory::Line { from, to, duration } => {
                if t <= T::zero() {
                    Self::Hold { point: from }.sample(t)
                } else if t >= duration {
                    Self::Hold { point: to }.sample(t)
                } else {
                    let d = to - from;
                    let mut r = Reference {
                        x: from + d * (t / duration),
                        xd: d / duration,
                        xdd: zero,
                    };
                    if D == 6 {
                        slerp(
                            &mut r,
                            &from,
                            &to,
                            t / duration,
                            T::one() / duration,
                            T::zero(),
                        );
                    }
                    r
                }
            }
            Trajectory::Quintic { from, to, duration } => {
                if t <= T::zero() {
                    return Self::Hold { point: from }.sample(t);
                }
                if t >= duration {
                    return Self::Hold { point: to }.sample(t);
                }
                let tau = t / duration;
                let (t2, t3) = (tau * tau, tau * tau * tau);
                let l = T::lit;
                let s = l(10.0) * t3 - l(15.0) * t3 * tau + l(6.0) * t3 * t2;
                let sd = (l(30.0) * t2 - l(60.0) * t3 + l(30.0) * t2 * t2) / duration;
                let sdd = (l(60.0) * tau - l(180.0) * t2 + l(120.0) * t3) / (duration * duration);
                let d = to - from;
                let mut r = Reference {
                    x: from + d * s,
                    xd: d * sd,
                    xdd: d * sdd,
                };
                if D == 6 {
                    slerp(&mut r, &from, &to, s, sd, sdd);
                }
                r
            }
        }
    }
}

/// The orientation part of a pose reference on the geodesic from `from` to `to` at s(t).
fn slerp<T: Real, const D: usize>(
    r: &mut Reference<T, D>,
    from: &SVector<T, D>,
    to: &SVector<T, D>,
    s: T,
    sd: T,
    sdd: T,
) {
    let r0 = rotation_exp(&Vec3::new(from[3], from[4], from[5]));
    let r1 = rotation_exp(&Vec3::new(to[3], to[4], to[5]));
    let phi = rotation_log(&(r1 * r0.transpose()));
    let at = rotation_log(&(rotation_exp(&(phi * s)) * r0));
    for i in 0..3 {
        r.x[3 + i] = at[i];
        r.xd[3 + i] = phi[i] * sd;
        r.xdd[3 + i] = phi[i] * sdd;
    }
}
