//! The controller of a run: a [`Controller`] tracking a [`Trajectory`] on a reference clock
//! that pauses through a safe stop and resumes without a bump ([`Resume`]), and that may
//! switch to another controller at a time (a change of the world mid-run).
//!
//! Configuration in [`Tracker`] (`&self`), everything that changes in [`TrackerState`]
//! (`&mut`): the same tracker can step any number of runs.
use crate::estimate::EstimateReport;
use crate::{Command, Controller, ControllerState, Reference, Resume, ResumeState, Trajectory};
use armloop_shared::{Measurement, Real, SerialArm};

/// A controller, its reference and its clock's policy; `T` is the controller's scalar, the
/// measurements come in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tracker<T: Real, A, const N: usize, const D: usize> {
    controller: Controller<T, A, N, D>,
    /// The controller from a measurement time on, s: the same state steps through it.
    after: Option<(f64, Controller<T, A, N, D>)>,
    trajectory: Trajectory<T, D>,
    resume: Resume,
}

/// What a [`Tracker`] changes as it steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerState<T: Real, const N: usize, const D: usize> {
    /// The reference clock (ticks of reference time, paused through safe stops).
    pub clock: ResumeState<T, D>,
    /// The controller's state.
    pub controller: ControllerState<T, N, D>,
    /// The reference the last step tracked (None before the first).
    pub last_reference: Option<Reference<T, D>>,
    /// The reference clock at which the last step sampled its reference.
    pub last_ref_tick: u64,
}

impl<T: Real, const N: usize, const D: usize> Default for TrackerState<T, N, D> {
    fn default() -> Self {
        Self {
            clock: ResumeState::default(),
            controller: ControllerState::new(),
            last_reference: None,
            last_ref_tick: 0,
        }
    }
}

impl<T: Real, const N: usize, const D: usize> TrackerState<T, N, D> {
    /// Sets the reference clock to `ticks`: the plant process's clock from its state, or a
    /// time-compressed test of a 24 h run.
    pub fn set_clock(&mut self, ticks: u64) {
        self.clock.clock = ticks;
    }
}

impl<T: Real, A: SerialArm<T, N, D>, const N: usize, const D: usize> Tracker<T, A, N, D> {
    /// A tracker of `trajectory` by `controller`, its clock resuming by `resume`.
    pub fn new(
        controller: Controller<T, A, N, D>,
        trajectory: Trajectory<T, D>,
        resume: Resume,
    ) -> Self {
        Self {
            controller,
            after: None,
            trajectory,
            resume,
        }
    }

    /// From measurement time `at` (s) on, steps through `controller` instead.
    pub fn then(mut self, at: f64, controller: Controller<T, A, N, D>) -> Self {
        self.after = Some((at, controller));
        self
    }

    /// The controller it starts with.
    pub fn controller(&self) -> &Controller<T, A, N, D> {
        &self.controller
    }

    /// One step on an f64 measurement, cast to `T`: the reference at the clock (paused while
    /// the plant reports its safe stop, `safe_stop`), then the controller in force at `m.t`.
    /// The command's flags include the clock's pause.
    #[inline]
    pub fn step(
        &self,
        s: &mut TrackerState<T, N, D>,
        m: &Measurement<f64, N, D>,
        safe_stop: bool,
    ) -> Command<T, N> {
        let mc = m.cast::<T>();
        s.last_ref_tick = s.clock.clock;
        let (r, paused) = self.resume.reference(
            &mut s.clock,
            &self.trajectory,
            &mc.x,
            &mc.xd,
            &mc.xdd,
            safe_stop,
        );
        let ctl = match &self.after {
            Some((at, c)) if m.t >= *at => c,
            _ => &self.controller,
        };
        let mut cmd = ctl.step(&mut s.controller, &mc, &r);
        cmd.flags.insert(paused);
        s.last_reference = Some(r);
        cmd
    }

    /// What its online estimator reported after the last step (None: it has none, or has
    /// not stepped).
    pub fn estimate(&self, s: &TrackerState<T, N, D>) -> Option<EstimateReport<T>> {
        let e = self.controller.config().estimator.as_ref()?;
        Some(e.report(s.controller.estimate.as_ref()?))
    }
}
