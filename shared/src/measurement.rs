use crate::Real;
use nalgebra::SVector;

/// What the sensors report at one control sample `k`.
///
/// Joint quantities come from the joint encoders and an acceleration sensor; task-space
/// quantities from an external sensor (a camera or tracker) that sees the true end effector.
/// The accelerations are read just before the new command applies, so they are the response to
/// the command of the previous sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<T: Real, const N: usize, const D: usize> {
    /// Simulated time of the sample, s.
    pub t: T,
    /// Joint angles q, rad.
    pub q: SVector<T, N>,
    /// Joint velocities q̇, rad/s.
    pub qd: SVector<T, N>,
    /// Joint accelerations q̈ under the previous command, rad/s².
    pub qdd: SVector<T, N>,
    /// End-effector position X, m.
    pub x: SVector<T, D>,
    /// End-effector velocity Ẋ, m/s.
    pub xd: SVector<T, D>,
    /// End-effector acceleration Ẍ under the previous command, m/s².
    pub xdd: SVector<T, D>,
}

impl<T: Real, const N: usize, const D: usize> Measurement<T, N, D> {
    /// All zeros.
    pub fn zeros() -> Self {
        Self {
            t: T::zero(),
            q: SVector::zeros(),
            qd: SVector::zeros(),
            qdd: SVector::zeros(),
            x: SVector::zeros(),
            xd: SVector::zeros(),
            xdd: SVector::zeros(),
        }
    }

    /// The name of the first field holding a NaN or an infinity, if any.
    pub fn first_non_finite(&self) -> Option<&'static str> {
        let finite = |v: &[T]| v.iter().all(|x| x.is_finite());
        if !self.t.is_finite() {
            Some("t")
        } else if !finite(self.q.as_slice()) {
            Some("q")
        } else if !finite(self.qd.as_slice()) {
            Some("qd")
        } else if !finite(self.qdd.as_slice()) {
            Some("qdd")
        } else if !finite(self.x.as_slice()) {
            Some("x")
        } else if !finite(self.xd.as_slice()) {
            Some("xd")
        } else if !finite(self.xdd.as_slice()) {
            Some("xdd")
        } else {
            None
        }
    }

    /// Converts every field to another scalar (f64 plant → f32 controller, say).
    pub fn cast<U: Real>(&self) -> Measurement<U, N, D> {
        let c = |v: &SVector<T, N>| v.map(|x| U::lit(x.to_f64()));
        let cd = |v: &SVector<T, D>| v.map(|x| U::lit(x.to_f64()));
        Measurement {
            t: U::lit(self.t.to_f64()),
            q: c(&self.q),
            qd: c(&self.qd),
            qdd: c(&self.qdd),
            x: cd(&self.x),
            xd: cd(&self.xd),
            xdd: cd(&self.xdd),
        }
    }
}

/// The controller's side of one sample, as a replay feeds it again: the reference clock it
/// sampled its trajectory at, whether the plant reported its safe stop, and the command that
/// reached the plant in time (None: none did, the plant held or stopped).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayInput<T: Real, const N: usize> {
    /// The reference clock, in ticks of reference time.
    pub ref_tick: u64,
    /// The plant reported its safe stop with this sample's state.
    pub safe_stop: bool,
    /// The command in time: its torque and the controller's flags.
    pub command: Option<(SVector<T, N>, u16)>,
}

impl<T: Real, const N: usize> ReplayInput<T, N> {
    /// No clock, no safe stop, no command.
    pub const NONE: Self = Self {
        ref_tick: 0,
        safe_stop: false,
        command: None,
    };
}
