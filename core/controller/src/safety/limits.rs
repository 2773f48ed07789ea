//! Per-joint limits and the two operations on them: the rate limit and the clip.
use crate::{ConfigError, Field};
use armloop_shared::{Real, SVector};
use core::cmp::Ordering;

/// What one joint may do: position range, speed, torque and torque rate (±∞ where there is no
/// limit, except torque and torque rate, which must be finite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits<T: Real, const N: usize> {
    /// Lowest position, rad or m.
    pub lower: SVector<T, N>,
    /// Highest position, rad or m.
    pub upper: SVector<T, N>,
    /// Speed limit |q̇ᵢ|, rad/s or m/s.
    pub velocity: SVector<T, N>,
    /// Torque limit |τᵢ|, N·m or N.
    pub torque: SVector<T, N>,
    /// Torque-rate limit |τ̇ᵢ|, N·m/s or N/s (libfranka's `kMaxTorqueRate` is 1 000 N·m/s).
    pub torque_rate: SVector<T, N>,
}

impl<T: Real, const N: usize> JointLimits<T, N> {
    /// lower ≤ upper (not NaN), velocity > 0 (may be ∞), torque and torque rate finite and > 0.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for i in 0..N {
            let (lo, hi) = (self.lower[i], self.upper[i]);
            if matches!(lo.partial_cmp(&hi), None | Some(Ordering::Greater)) {
                return Err(ConfigError {
                    field: Field::LimitsPosition,
                    reason: "needs lower <= upper for every joint",
                });
            }
            if self.velocity[i].partial_cmp(&T::zero()) != Some(Ordering::Greater) {
                return Err(ConfigError {
                    field: Field::LimitsVelocity,
                    reason: "must be > 0 (inf for no limit)",
                });
            }
            if !(self.torque[i].is_finite() && self.torque[i] > T::zero()) {
                return Err(ConfigError {
                    field: Field::LimitsTorque,
                    reason: "must be finite and > 0",
                });
            }
            if !(self.torque_rate[i].is_finite() && self.torque_rate[i] > T::zero()) {
                return Err(ConfigError {
                    field: Field::LimitsTorqueRate,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(())
    }

    /// The first joint outside its position range, if any (a NaN position counts as outside).
    pub fn position_violation(&self, q: &SVector<T, N>) -> Option<usize> {
        (0..N).find(|&i| !(q[i] >= self.lower[i] && q[i] <= self.upper[i]))
    }

    /// The first joint over its speed limit, if any (a NaN speed counts as over).
    pub fn velocity_violation(&self, qd: &SVector<T, N>) -> Option<usize> {
        (0..N).find(|&i| {
            matches!(
                qd[i].abs().partial_cmp(&self.velocity[i]),
                None | Some(Ordering::Greater)
            )
        })
    }

    /// True when every torque is finite and within its limit.
    pub fn torque_admissible(&self, tau: &SVector<T, N>) -> bool {
        (0..N).all(|i| tau[i].is_finite() && tau[i].abs() <= self.torque[i])
    }
}

/// Moves `last` towards `target` by at most `max_step` per joint (libfranka's `limitRate` for
/// torques). Returns the result and whether any joint was limited.
///
/// ```
/// use armloop_controller::safety::rate_limit;
/// use armloop_shared::SVector;
/// type V = SVector<f64, 2>;
/// let (t, limited) = rate_limit(&V::new(0.0, 0.0), &V::new(5.0, -0.5), &V::new(1.0, 1.0));
/// assert_eq!(t, V::new(1.0, -0.5));
/// assert!(limited);
/// ```
#[inline]
pub fn rate_limit<T: Real, const N: usize>(
    last: &SVector<T, N>,
    target: &SVector<T, N>,
    max_step: &SVector<T, N>,
) -> (SVector<T, N>, bool) {
    let mut limited = false;
    let out = SVector::<T, N>::from_fn(|i, _| {
        let d = target[i] - last[i];
        if d > max_step[i] {
            limited = true;
            last[i] + max_step[i]
        } else if d < -max_step[i] {
            limited = true;
            last[i] - max_step[i]
        } else {
            target[i]
        }
    });
    (out, limited)
}

/// Clips each torque to ±limit. Returns the result and whether any joint was clipped.
#[inline]
pub fn clip<T: Real, const N: usize>(
    tau: &SVector<T, N>,
    limit: &SVector<T, N>,
) -> (SVector<T, N>, bool) {
    let out = tau.zip_map(limit, |t, l| t.max(-l).min(l));
    (out, out != *tau)
}
