//! The reference's clock, paused by a safe stop and resumed without a bump.
//!
//! The reference is sampled at an integer count of ticks ([`Trajectory::time_at`]). While the
//! plant reports its safe stop the clock stops and the reference holds the measured pose, so
//! the commands the controller keeps sending agree with an arm at rest. When the plant re-arms,
//! the trajectory resumes where it paused, and the error at that instant is blended out over
//! the ramp instead of being applied at once: with e₀, ė₀, ë₀ the task error and its rates at
//! the re-arm, the reference is shifted by
//!
//! ```text
//! δ(τ) = (1 − s(τ/T)) (e₀ + ė₀ τ + ë₀ τ²/2),     s(u) = 10u³ − 15u⁴ + 6u⁵,
//! ```
//!
//! so that at τ = 0 the shifted reference equals the measured X, Ẋ and Ẍ: the law commands
//! what the arm is already doing, and the torque has no step to make. By τ = T the shift is
//! gone. (For a pose, the orientation is shifted by R̃d = exp(−δ_ω) R_d; this is exact at the
//! re-arm and first-order along the ramp.)
use crate::{ConfigError, Field, Flags, Reference, Trajectory};
use armloop_shared::spatial::Vec3;
use armloop_shared::task::{rotation_exp, rotation_log, task_error};
use armloop_shared::{Real, SVector};

/// The clock's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resume {
    dt: f64,
    ramp_ticks: u32,
}

/// The blend in progress after a re-arm.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Blend<T: Real, const D: usize> {
    e0: SVector<T, D>,
    e1: SVector<T, D>,
    e2: SVector<T, D>,
    /// The clock at the re-arm: the blend's age is reference time since, so that it follows
    /// the plant's clock even where a controller did not step on every state.
    start: u64,
}

/// The clock's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResumeState<T: Real, const D: usize> {
    /// Ticks of reference time so far (paused ticks not counted).
    pub clock: u64,
    /// True while the plant reports its safe stop.
    pub paused: bool,
    /// Safe stops seen.
    pub pauses: u64,
    blend: Option<Blend<T, D>>,
}

impl<T: Real, const D: usize> Default for ResumeState<T, D> {
    fn default() -> Self {
        Self {
            clock: 0,
            paused: false,
            pauses: 0,
            blend: None,
        }
    }
}

impl Resume {
    /// A clock of period `dt` s whose re-arm blend lasts `ramp` s (rounded to ticks, ≥ 1).
    pub fn try_new(dt: f64, ramp: f64) -> Result<Self, ConfigError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ConfigError {
                field: Field::ResumeDt,
                reason: "must be finite and > 0",
            });
        }
        if !(ramp.is_finite() && ramp > 0.0 && ramp <= 60.0) {
            return Err(ConfigError {
                field: Field::ResumeRamp,
                reason: "must be in (0, 60] s",
            });
        }
        Ok(Self {
            dt,
            ramp_ticks: ((ramp / dt + 0.5) as u32).max(1),
        })
    }

    /// The blend's length, ticks.
    pub fn ramp_ticks(&self) -> u32 {
        self.ramp_ticks
    }

    /// The reference for this sample, given the measured task state (x, ẋ, ẍ) and whether the
    /// plant reports its safe stop. Advances the clock unless paused. Flags
    /// [`Flags::PAUSED`] while paused.
    pub fn reference<const D: usize, T: Real>(
        &self,
        s: &mut ResumeState<T, D>,
        traj: &Trajectory<T, D>,
        x: &SVector<T, D>,
        xd: &SVector<T, D>,
        xdd: &SVector<T, D>,
        safe_stop: bool,
    ) -> (Reference<T, D>, Flags) {
        if safe_stop {
            if !s.paused {
                s.pauses += 1;
            }
            s.paused = true;
            s.blend = None;
            let hold = Reference {
                x: *x,
                xd: SVector::zeros(),
                xdd: SVector::zeros(),
            };
            return (hold, Flags::PAUSED);
        }
        let r = traj.sample(traj.time_at(s.clock, self.dt));
        if s.paused {
            s.paused = false;
            s.blend = Some(Blend {
                e0: task_error(&r.x, x),
                e1: r.xd - xd,
                e2: r.xdd - xdd,
                start: s.clock,
            });
        }
        s.clock += 1;
        let Some(b) = s.blend else {
            return (r, Flags::empty());
        };
        let l = T::lit;
        let big_t = self.ramp_ticks as f64 * self.dt;
        // s.clock already counts this tick.
        let age = (s.clock - 1)
            .saturating_sub(b.start)
            .min(u64::from(self.ramp_ticks)) as u32;
        let tau = l(f64::from(age) * self.dt);
        let u = l(f64::from(age) / f64::from(self.ramp_ticks));
        let (u2, u3) = (u * u, u * u * u);
        let w = T::one() - (l(10.0) * u3 - l(15.0) * u3 * u + l(6.0) * u3 * u2);
        let wd = -(l(30.0) * u2 - l(60.0) * u3 + l(30.0) * u2 * u2) / l(big_t);
        let wdd = -(l(60.0) * u - l(180.0) * u2 + l(120.0) * u3) / l(big_t * big_t);
        let p = b.e0 + b.e1 * tau + b.e2 * (tau * tau * l(0.5));
        let pd = b.e1 + b.e2 * tau;
        let delta = p * w;
        let delta_d = p * wd + pd * w;
        let delta_dd = p * wdd + pd * (wd * l(2.0)) + b.e2 * w;
        if age + 1 >= self.ramp_ticks {
            s.blend = None;
        }
        (shift(&r, &delta, &delta_d, &delta_dd), Flags::empty())
    }
}

/// The reference moved back by δ: X − δ (for a pose, the orientation by exp(−δ_ω) R), with the
/// rates reduced by δ̇ and δ̈.
fn shift<T: Real, const D: usize>(
    r: &Reference<T, D>,
    d: &SVector<T, D>,
    dd: &SVector<T, D>,
    ddd: &SVector<T, D>,
) -> Reference<T, D> {
    let mut out = Reference {
        x: r.x - d,
        xd: r.xd - dd,
        xdd: r.xdd - ddd,
    };
    if D == 6 {
        let rd = rotation_exp(&Vec3::new(r.x[3], r.x[4], r.x[5]));
        let back = rotation_exp(&Vec3::new(-d[3], -d[4], -d[5]));
        let o = rotation_log(&(back * rd));
        for i in 0..3 {
            out.x[3 + i] = o[i];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blend_follows_the_clock_not_the_steps() {
        // A controller that misses a state during the re-arm blend (the clock is set from the
        // plant's) samples the same reference at the next tick as one that stepped on it.
        let resume = Resume::try_new(1e-3, 0.05).unwrap();
        let traj = Trajectory::<f64, 2>::Line {
            from: SVector::<f64, 2>::new(0.0, 5.0),
            to: SVector::<f64, 2>::new(1.0, 5.0),
            duration: 2.0,
        };
        let x = SVector::<f64, 2>::new(0.1, 4.9);
        let z = SVector::zeros();
        let run = |skip: Option<u64>| {
            let mut s = ResumeState::<f64, 2>::default();
            let mut out = [Reference {
                x: z,
                xd: z,
                xdd: z,
            }; 80];
            for (k, o) in out.iter_mut().enumerate() {
                let k = k as u64;
                // Paused for 10 ticks (the clock stands at 10), then re-armed.
                let stop = k < 10;
                s.clock = 10 + k.saturating_sub(10);
                if Some(k) == skip {
                    continue;
                }
                *o = resume.reference(&mut s, &traj, &x, &z, &z, stop).0;
            }
            out
        };
        let all = run(None);
        let skipped = run(Some(20));
        // At the re-arm the shifted reference is the measured pose; mid-blend it moves off it.
        assert!((all[10].x - x).norm() < 1e-12);
        assert!((all[30].x - x).norm() > 1e-4);
        for k in 21..80 {
            assert_eq!(all[k], skipped[k], "tick {k}");
        }
        // After the ramp (50 ticks) the reference is the trajectory's own.
        let plain = traj.sample(traj.time_at(70, 1e-3));
        assert_eq!(all[70], plain);
    }
}
