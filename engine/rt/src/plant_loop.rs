//! The plant's loop: on an absolute period grid, send the state on its slot, wait for the
//! answering command until the deadline, let the safety layer decide what is applied, advance
//! the arm one period, and log.
//!
//! It knows no transport (a [`PlantLink`]), no clock (a [`Clock`]), no arm (an [`Arm`]) and no
//! scenario (a [`PlantLoopConfig`] of numbers and `no_std` parts). The policy it owns:
//! - **Slots**: sleep until the adaptive guard before slot k, spin to it, send (so the state
//!   leaves on time even when the kernel wakes the thread late); a wake-up later than a whole
//!   period skips the missed slots, and counts them.
//! - **Deadline**: counted from the nominal slot, so a late wake-up eats into it.
//! - **Who may command**: the run's token, the arm's identity and joint count, a sequence not
//!   ahead of the tick; the first sender of the run, and another only while the safe stop holds the arm (a
//!   restarted controller). Anything else is counted as foreign and never applied.
//! - **Hold, safe stop, re-arm**: the safety layer (`armloop_controller::safety`, the same code
//!   as `sim` and the firmware) holds the last torque on a miss, enters its safe stop after
//!   `max_misses` and re-arms after `rearm_ticks` accepted commands; the loop publishes
//!   `SAFE_STOP` with each state meanwhile, and keeps the reference clock (it stops during the
//!   safe stop), which it publishes too.
//! - **Log**: every tick into a [`LogProducer`], which drops and counts when full.
use crate::alloc_count;
use crate::link::{Clock, LinkError, PlantLink};
use crate::ring::LogProducer;
use crate::timing::{Counts, Latency, SuccessRate};
use crate::wait::{Guard, GuardConfig};
use armloop_controller::safety::{Mode, Safety, SafetyState};
use armloop_controller::{Resume, ResumeState, Trajectory};
use armloop_shared::msg::{PlantState, TorqueCommand};
use armloop_shared::{Measurement, ReplayInput, SVector};
use serde::Serialize;

/// What the loop needs from the arm: the one place a plant plugs in, whether armloop's own
/// simulator (`armloop-plant`), MuJoCo (`armloop-mujoco`) or a real robot's driver
/// (`examples/udp_driver/`).
///
/// The loop calls, once per period and in this order, [`measure`](Arm::measure), then
/// [`gravity`](Arm::gravity) at the measured q, then [`advance`](Arm::advance) with the torque
/// the safety layer let through. At 1 kHz the three together have well under a millisecond
/// (the loop's deadline is a fraction of the period, `realtime.deadline`).
///
/// What a driver must provide:
/// - **measure**: the state at this sample: q and q̇ (encoders, the drive's velocity); q̈,
///   X, Ẋ, Ẍ as the arm gives them or as the driver makes them (differenced, or from the
///   model: FK, J, J̇q̇); `t` on the loop's clock. Noise and delay are the measurement's.
/// - **gravity**: G(q) for the safe stop (the arm's own model where it has one, as libfranka's;
///   else the URDF's).
/// - **advance**: send τ to the arm and return; the torque holds for the period.
///
/// What the controller does with them: every law reads q, q̇, X and Ẋ; the paper law (eq. 19)
/// also feeds back q̈ and Ẍ, the response to the previous command, so their quality and delay
/// set its error (README, "MuJoCo"). An arm that measures neither can leave them to the
/// controller's observers (`armloop_controller::observe`: q̂, q̂̇, q̂̈ from the encoders, X̂, Ẋ̂, Ẍ̂
/// through the model), or make them in the driver, as `examples/udp_driver/` does.
///
/// What it must never do on this path: allocate (the loop is checked to make no heap call
/// after start-up), block past its own short timeout (a few periods), take a lock another thread may hold, or
/// panic. A fault (a silent robot, a state out of sequence, a drive error, a diverged
/// simulation) is returned as [`Arm::Error`], a `Copy` value made without allocating: the loop
/// then ends the run with [`PlantEnd::Arm`], which the plant process reports and maps to exit
/// code 1.
pub trait Arm<const N: usize, const D: usize> {
    /// Why the arm cannot go on (a diverged simulation, a driver fault).
    type Error: Copy + core::fmt::Debug;
    /// The measurement now.
    fn measure(&mut self) -> Result<Measurement<f64, N, D>, Self::Error>;
    /// The gravity torque at `q`, for the safe stop.
    fn gravity(&self, q: &SVector<f64, N>) -> SVector<f64, N>;
    /// Applies `tau` for one period.
    fn advance(&mut self, tau: &SVector<f64, N>) -> Result<(), Self::Error>;
}

/// An invalid [`PlantLoopConfig`], naming the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError(pub &'static str);

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.0)
    }
}

impl std::error::Error for ConfigError {}

/// The plant loop's configuration.
#[derive(Clone, Debug)]
pub struct PlantLoopConfig<const N: usize, const D: usize> {
    /// Period, ns.
    pub period_ns: u64,
    /// Deadline after each nominal slot, ns (0 < deadline ≤ period).
    pub deadline_ns: u64,
    /// Ticks to run.
    pub ticks: u64,
    /// The run's token.
    pub token: u64,
    /// The arm's identity, carried in each state and required in each command.
    pub arm_id: u64,
    /// The safety layer.
    pub safety: Safety<f64, N>,
    /// The reference clock's pause and blend.
    pub resume: Resume,
    /// The reference, for the log (the controller tracks the same one).
    pub trajectory: Trajectory<f64, D>,
    /// The sleep-then-spin guard before each slot.
    pub guard: GuardConfig,
}

/// The plant loop, validated.
#[derive(Clone, Debug)]
pub struct PlantLoop<const N: usize, const D: usize> {
    cfg: PlantLoopConfig<N, D>,
}

/// Timing of one tick, for `ticks.csv`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TickTiming {
    /// Tick index.
    pub tick: u64,
    /// The sleep's wake-up after its target (slot − guard), ns: the kernel's lateness.
    pub wake_late_ns: u64,
    /// The state's send after the nominal slot, ns.
    pub send_late_ns: u64,
    /// State sent → command received, ns (0: none).
    pub round_trip_ns: u64,
    /// The controller's step as it reported it, ns.
    pub compute_ns: u64,
    /// The arm's advance, ns.
    pub step_ns: u64,
    /// The guard in force, ns.
    pub guard_ns: u64,
    /// No command in time.
    pub miss: bool,
    /// The safe stop held the arm after this tick.
    pub safe_stop: bool,
}

/// One tick as logged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickLog<const N: usize, const D: usize> {
    /// Tick index.
    pub k: u64,
    /// What was measured and sent.
    pub meas: Measurement<f64, N, D>,
    /// What was applied.
    pub tau: SVector<f64, N>,
    /// The controller's flags | the safety layer's.
    pub flags: u16,
    /// The reference position at this tick.
    pub reference: SVector<f64, D>,
    /// The reference clock and safe stop sent with the state, and the command that answered
    /// it in time: what a replay feeds the controller again.
    pub replay: ReplayInput<f64, N>,
    /// Timing.
    pub timing: TickTiming,
}

/// The plant loop's statistics.
#[derive(Clone, Debug, Default)]
pub struct PlantStats {
    /// Deadline accounting.
    pub counts: Counts,
    /// The sleeps' wake-up lateness (after slot − guard), for the ticks that slept.
    pub wake: Latency,
    /// The states' send lateness after the slot.
    pub send: Latency,
    /// State sent → command received.
    pub round_trip: Latency,
    /// The controller's compute time, as it reported it.
    pub compute: Latency,
    /// The arm's advance.
    pub step: Latency,
    /// The guard in force at each tick.
    pub guard: Latency,
    /// Success rate over 100 ticks.
    pub success: SuccessRate,
    /// Ticks with a miss (the first 1 000).
    pub miss_ticks: heapless::Vec<u64, 1000>,
    /// Time spent spinning to the slots, ns.
    pub spin_ns: u64,
    /// Calls into the system heap on the loop thread after tick 0.
    pub loop_allocations: u64,
    /// Allocations served from the start-up pool after tick 0.
    pub pool_allocations: u64,
}

/// The plant loop's state.
#[derive(Clone, Debug)]
pub struct PlantLoopState<const N: usize, const D: usize> {
    /// Statistics.
    pub stats: PlantStats,
    /// The safety layer's state.
    pub safety: SafetyState<f64, N>,
    /// The reference clock.
    pub clock: ResumeState<f64, D>,
    guard: Guard,
    sender: Option<u128>,
    miss_run: u64,
}

/// How a plant loop ended.
#[derive(Clone, Debug, PartialEq)]
pub enum PlantEnd<E> {
    /// Every tick ran.
    Done,
    /// The arm stopped the run at this tick.
    Arm(u64, E),
    /// `stop` asked for the end after this tick.
    Interrupted(u64),
    /// The transport failed.
    Link(LinkError),
}

impl<const N: usize, const D: usize> PlantLoop<N, D> {
    /// Validates `cfg`.
    ///
    /// # Errors
    /// A zero period, a deadline of 0 or beyond the period.
    pub fn try_new(cfg: PlantLoopConfig<N, D>) -> Result<Self, ConfigError> {
        if cfg.period_ns == 0 {
            return Err(ConfigError("period_ns: must be positive"));
        }
        if cfg.deadline_ns == 0 || cfg.deadline_ns > cfg.period_ns {
            return Err(ConfigError("deadline_ns: must be in (0, period]"));
        }
        Ok(Self { cfg })
    }

    /// The configuration.
    pub fn config(&self) -> &PlantLoopConfig<N, D> {
        &self.cfg
    }

    /// A fresh state (allocates the histograms: call it at start-up).
    pub fn state(&self) -> PlantLoopState<N, D> {
        PlantLoopState {
            stats: PlantStats::default(),
            safety: SafetyState::new(),
            clock: ResumeState::default(),
            guard: Guard::new(&self.cfg.guard),
            sender: None,
            miss_run: 0,
        }
    }

    /// Runs the ticks from now, until done, the arm fails, the link fails or `stop()`.
    /// Allocation-free after tick 0 (counted, on the calling thread).
    pub fn run<L: PlantLink, C: Clock, A: Arm<N, D>>(
        &self,
        s: &mut PlantLoopState<N, D>,
        link: &mut L,
        clock: &mut C,
        arm: &mut A,
        log: &mut LogProducer<'_, TickLog<N, D>>,
        stop: &dyn Fn() -> bool,
    ) -> PlantEnd<A::Error> {
        self.run_sensed(s, link, clock, arm, log, stop, &mut |m| *m)
    }

    /// [`run`](Self::run), with `sense` between the arm's measurement and what is published
    /// and what the safety layer sees: a simulated arm's sensors (`armloop_plant::SensorChain`).
    /// The log keeps the arm's measurement. `sense` is called once per tick, in order, and must
    /// not allocate.
    #[allow(clippy::too_many_lines, clippy::too_many_arguments)]
    pub fn run_sensed<L: PlantLink, C: Clock, A: Arm<N, D>>(
        &self,
        s: &mut PlantLoopState<N, D>,
        link: &mut L,
        clock: &mut C,
        arm: &mut A,
        log: &mut LogProducer<'_, TickLog<N, D>>,
        stop: &dyn Fn() -> bool,
        sense: &mut dyn FnMut(&Measurement<f64, N, D>) -> Measurement<f64, N, D>,
    ) -> PlantEnd<A::Error> {
        let cfg = &self.cfg;
        let period = cfg.period_ns;
        let mut allocs_before = None;
        let mut pool_before = 0;
        let mut next = clock.now() + period;
        let mut end = PlantEnd::Done;
        for k in 0..cfg.ticks {
            let slot = next;
            let waited = s.guard.wait(&cfg.guard, clock, slot, || false);
            let st = &mut s.stats;
            if waited.slept {
                st.wake.record(waited.wake_late_ns);
            }
            st.spin_ns += waited.spun_ns;
            st.guard.record(s.guard.guard_ns());
            if waited.late_ns >= period {
                let behind = waited.late_ns / period;
                st.counts.skipped_slots += behind;
                next += behind * period;
            }

            let meas = match arm.measure() {
                Ok(m) => m,
                Err(e) => {
                    end = PlantEnd::Arm(k, e);
                    break;
                }
            };
            let sensed = sense(&meas);
            let safe_stop = s.safety.mode != Mode::Armed;
            let state_flags = if safe_stop { PlantState::SAFE_STOP } else { 0 };
            let sent = clock.now();
            let send_late = sent.saturating_sub(slot);
            st.send.record(send_late);
            let mut state = PlantState::new(k, sent, cfg.arm_id, cfg.token, &sensed, state_flags);
            state.ref_tick = s.clock.clock;
            if let Err(e) = link.publish(&state) {
                end = PlantEnd::Link(e);
                break;
            }
            let (reference, _) = cfg.resume.reference(
                &mut s.clock,
                &cfg.trajectory,
                &sensed.x,
                &sensed.xd,
                &sensed.xdd,
                safe_stop,
            );

            // The answer to k, until the deadline; older answers are counted and discarded.
            let due = slot + cfg.deadline_ns;
            let mut answer: Option<(TorqueCommand, u64)> = None;
            loop {
                loop {
                    let incoming = match link.receive() {
                        Ok(Some(i)) => i,
                        Ok(None) => break,
                        Err(e) => {
                            end = PlantEnd::Link(e);
                            break;
                        }
                    };
                    let c = incoming.command;
                    let known = s.sender.is_none_or(|p| p == incoming.sender);
                    let ours = c.token == cfg.token
                        && c.arm_id == cfg.arm_id
                        && usize::from(c.joints) == N
                        && c.seq <= k;
                    if !ours || (!known && !safe_stop) {
                        st.counts.foreign += 1;
                    } else if c.seq == k {
                        s.sender = Some(incoming.sender);
                        answer = Some((c, clock.now()));
                    } else {
                        st.counts.late_arrivals += 1;
                    }
                }
                if !matches!(end, PlantEnd::Done) {
                    break;
                }
                if answer.is_some() || clock.now() >= due {
                    break;
                }
                clock.relax();
            }
            if !matches!(end, PlantEnd::Done) {
                break;
            }

            let on_time = answer.is_some();
            st.success.push(on_time);
            let (mut rt_ns, mut cmp_ns) = (0, 0);
            if let Some((c, at)) = answer {
                st.counts.on_time += 1;
                s.miss_run = 0;
                rt_ns = at - sent;
                cmp_ns = c.compute_ns;
                st.round_trip.record(rt_ns);
                st.compute.record(cmp_ns);
            } else {
                st.counts.misses += 1;
                s.miss_run += 1;
                st.counts.longest_miss_run = st.counts.longest_miss_run.max(s.miss_run);
                let _ = st.miss_ticks.push(k);
            }
            // The safety layer decides what is applied: the command if it passes, else the
            // held torque or the safe stop.
            let command = answer.and_then(|(c, _)| c.torque::<N>());
            let g = arm.gravity(&meas.q);
            let out =
                cfg.safety
                    .process(&mut s.safety, &sensed.q, &sensed.qd, &g, command.as_ref());
            let flags = answer.map_or(0, |(c, _)| c.flags) | out.flags.bits();

            let t0 = clock.now();
            let advanced = arm.advance(&out.tau);
            let step_ns = clock.now() - t0;
            st.step.record(step_ns);
            log.push(TickLog {
                k,
                meas,
                tau: out.tau,
                flags,
                reference: reference.x,
                replay: ReplayInput {
                    ref_tick: state.ref_tick,
                    safe_stop,
                    command: answer.and_then(|(c, _)| Some((c.torque::<N>()?, c.flags))),
                },
                timing: TickTiming {
                    tick: k,
                    wake_late_ns: waited.wake_late_ns,
                    send_late_ns: send_late,
                    round_trip_ns: rt_ns,
                    compute_ns: cmp_ns,
                    step_ns,
                    guard_ns: s.guard.guard_ns(),
                    miss: !on_time,
                    safe_stop: s.safety.mode != Mode::Armed,
                },
            });
            st.counts.ticks += 1;
            if k == 0 {
                // Counted from the end of tick 0: the first send and receive set up a
                // transport's connections, which is start-up.
                allocs_before = Some(alloc_count::this_thread());
                pool_before = alloc_count::pool_allocations();
            }
            if let Err(e) = advanced {
                end = PlantEnd::Arm(k, e);
                break;
            }
            next += period;
            if stop() {
                end = PlantEnd::Interrupted(k);
                break;
            }
        }
        let st = &mut s.stats;
        let c = s.safety.counts;
        st.counts.safe_stops = c.safe_stops;
        st.counts.rearms = c.rearms;
        st.counts.safe_stop_ticks = c.safe_stop_ticks;
        st.counts.log_drops = log.dropped();
        if let Some(b) = allocs_before {
            st.loop_allocations = alloc_count::this_thread().saturating_sub(b);
            st.pool_allocations = alloc_count::pool_allocations().saturating_sub(pool_before);
        }
        end
    }

    /// Tells the controller that the run is over: the END state, three times 2 ms apart (one
    /// can be missed while it exits).
    pub fn finish<L: PlantLink, C: Clock>(
        &self,
        s: &PlantLoopState<N, D>,
        link: &mut L,
        clock: &mut C,
        last: &Measurement<f64, N, D>,
    ) {
        let end = PlantState::new(
            s.stats.counts.ticks,
            clock.now(),
            self.cfg.arm_id,
            self.cfg.token,
            last,
            PlantState::END,
        );
        for _ in 0..3 {
            let _ = link.publish(&end);
            let t = clock.now() + 2_000_000;
            clock.sleep_until(t);
        }
    }
}

#[cfg(test)]
mod tests {
    //! The re-arm after a paused controller (the rest of the policy: `engine/rt/tests/policy.rs`).
    use super::*;
    use crate::ring::LogRing;
    use crate::testing::{Reply, ScriptedLink, VirtualClock};
    use armloop_controller::safety::{JointLimits, SafetyConfig};

    const PERIOD: u64 = 1_000_000;
    const TOKEN: u64 = 0xfeed;
    const ARM: u64 = 42;

    /// An arm that stays where it is.
    struct Still;

    impl Arm<2, 2> for Still {
        type Error = ();
        fn measure(&mut self) -> Result<Measurement<f64, 2, 2>, ()> {
            Ok(Measurement::zeros())
        }
        fn gravity(&self, _: &SVector<f64, 2>) -> SVector<f64, 2> {
            SVector::zeros()
        }
        fn advance(&mut self, _: &SVector<f64, 2>) -> Result<(), ()> {
            Ok(())
        }
    }

    fn command(seq: u64) -> TorqueCommand {
        TorqueCommand::new(seq, ARM, TOKEN, &SVector::<f64, 2>::repeat(1.0), 0, 0, 0)
    }

    #[test]
    fn a_plant_re_arms_when_a_controller_paused_for_two_seconds_answers_again() {
        let limits = JointLimits {
            lower: SVector::repeat(-1e3),
            upper: SVector::repeat(1e3),
            velocity: SVector::repeat(1e3),
            torque: SVector::repeat(10.0),
            torque_rate: SVector::repeat(1e6),
        };
        let mut safety = SafetyConfig::new(limits, 1e-3, SVector::repeat(1.0));
        safety.reflex = None;
        let e = PlantLoop::try_new(PlantLoopConfig {
            period_ns: PERIOD,
            deadline_ns: PERIOD / 2,
            ticks: 3000,
            token: TOKEN,
            arm_id: ARM,
            safety: Safety::try_new(safety).unwrap(),
            resume: Resume::try_new(1e-3, 0.1).unwrap(),
            trajectory: Trajectory::Hold {
                point: SVector::zeros(),
            },
            guard: GuardConfig::for_period(PERIOD),
        })
        .unwrap();
        // The controller stops for 2 s from tick 100; resumed, it first answers the newest
        // state it found waiting (tick 2090, too late), then every state on time.
        let mut clock = VirtualClock::new(0);
        let mut link = ScriptedLink::new(&clock, |st| match st.seq {
            100..=2099 => Reply::Never,
            2100 => Reply::After(10_000, command(2090)),
            k => Reply::After(10_000, command(k)),
        });
        let mut s = e.state();
        let mut ring = LogRing::<TickLog<2, 2>, 64>::new();
        let (mut tx, _rx) = ring.split();
        let end = e.run(&mut s, &mut link, &mut clock, &mut Still, &mut tx, &|| {
            false
        });
        assert_eq!(end, PlantEnd::Done);
        let c = s.stats.counts;
        assert_eq!((c.safe_stops, c.rearms), (1, 1));
        assert_eq!((c.late_arrivals, c.foreign), (1, 0));
        assert_eq!(s.safety.mode, Mode::Armed);
    }
}
