//! The controller's loop: wait for each state, take only the run's states in order, run the
//! step closure on the newest, send its command.
//!
//! Wait strategies ([`Wait`]):
//! - `event`: block in the transport ([`ControllerLink::block`]: an iceoryx2 event, a blocking
//!   socket read), then drain;
//! - `poll`: busy-poll the transport (lowest latency, one core);
//! - `hybrid`: sleep until the adaptive guard before the expected state (the last one's send
//!   time plus a period), then poll: polling's latency at a fraction of the CPU. The guard is
//!   the same sleep-then-spin guard as the plant's ([`crate::wait`]).
//!
//! **When the plant is gone** is judged on the time the controller spent looking, not on the
//! clock alone: a controller that was stopped (SIGSTOP), preempted or slow in its step finds
//! its clock far ahead, but the plant may have gone on publishing all along. So the link is
//! always read before anything is judged; each look that finds nothing adds the time since
//! the previous look, but at most [`ControllerLoopConfig::look_gap_ns`] (a longer gap is a
//! stall of the controller itself, counted in [`ControllerLoopState::stalls`], and says
//! nothing about the plant); and the plant is gone when those looks add up to the timeout. A
//! stalled controller also finds the plant further ahead than a period a state: the states
//! it may take run ahead of the last one by the time since it was taken, plus the margin.
use crate::alloc_count;
use crate::link::{Clock, ControllerLink, LinkError};
use crate::timing::Latency;
use crate::wait::{Guard, GuardConfig};
use armloop_shared::msg::{PlantState, TorqueCommand};
use serde::{Deserialize, Serialize};

/// How the controller waits for the next state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Wait {
    /// Block in the transport.
    Event,
    /// Busy-poll.
    Poll,
    /// Sleep until just before the expected state, then poll.
    Hybrid,
}

impl core::str::FromStr for Wait {
    type Err = crate::UnknownChoice;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "event" => Ok(Self::Event),
            "poll" => Ok(Self::Poll),
            "hybrid" => Ok(Self::Hybrid),
            _ => Err(crate::UnknownChoice::new(s, "event, poll or hybrid")),
        }
    }
}

/// A state of another arm than the controller's: the plant's shape and id, and the
/// controller's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArmMismatch {
    /// The plant's joints, task dimensions and arm id.
    pub plant: (u32, u32, u64),
    /// The controller's.
    pub controller: (u32, u32, u64),
}

impl core::fmt::Display for ArmMismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let ((pn, pd, pid), (cn, cd, cid)) = (self.plant, self.controller);
        write!(
            f,
            "the plant runs another arm (N = {pn}, D = {pd}, arm id {pid:016x}) than this \
             controller (N = {cn}, D = {cd}, arm id {cid:016x}): refusing to control it"
        )
    }
}

impl core::error::Error for ArmMismatch {}

/// States the controller dropped.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct Refused {
    /// Without the run's token.
    pub foreign: u64,
    /// With a sequence number not after the last one taken.
    pub stale: u64,
    /// With a sequence number further ahead than a live plant can be.
    pub jumped: u64,
}

impl Refused {
    /// Whether the controller takes state `s`: it carries the run's `token`, and its
    /// sequence comes after `last` (the last state taken) by at most `max_jump` + 1. The first
    /// state may have any sequence (a restarted controller joins mid-run). A refusal is
    /// counted.
    pub fn accept(&mut self, s: &PlantState, token: u64, last: Option<u64>, max_jump: u64) -> bool {
        if s.token != token {
            self.foreign += 1;
            false
        } else if last.is_some_and(|l| s.seq <= l) {
            self.stale += 1;
            false
        } else if last.is_some_and(|l| s.seq > l.saturating_add(1).saturating_add(max_jump)) {
            self.jumped += 1;
            false
        } else {
            true
        }
    }

    /// All refusals.
    pub fn total(&self) -> u64 {
        self.foreign + self.stale + self.jumped
    }
}

/// The controller loop's configuration.
#[derive(Clone, Copy, Debug)]
pub struct ControllerLoopConfig {
    /// The plant's period, ns.
    pub period_ns: u64,
    /// The run's token.
    pub token: u64,
    /// The controller's idea of the arm, put in each command.
    pub arm_id: u64,
    /// How to wait.
    pub wait: Wait,
    /// The hybrid wait's guard.
    pub guard: GuardConfig,
    /// The plant is gone when the controller looked for this long without finding a state
    /// after the last one, ns. Time in which the controller did not run (a stall) counts as
    /// at most one [`look gap`](Self::look_gap_ns).
    pub plant_timeout_ns: u64,
    /// Before the first state, look this long for the plant's start-up (at least the
    /// `plant_timeout_ns`), ns.
    pub first_state_timeout_ns: u64,
}

/// How long the `event` wait blocks in the transport at a time, ns.
pub const EVENT_BLOCK_NS: u64 = 50_000_000;

/// The controller loop's statistics and state.
#[derive(Clone, Debug)]
pub struct ControllerLoopState {
    /// Steps run.
    pub steps: u64,
    /// States skipped because a newer one was already waiting.
    pub skipped: u64,
    /// States dropped.
    pub refused: Refused,
    /// The step, ns.
    pub compute: Latency,
    /// State sent → the controller took it.
    pub pickup: Latency,
    /// The hybrid sleep's wake-up lateness.
    pub wake: Latency,
    /// Calls into the system heap on the loop thread after the first step.
    pub loop_allocations: u64,
    /// Allocations served from the start-up pool after the first step.
    pub pool_allocations: u64,
    /// The sequence of the last state taken.
    pub last_seq: Option<u64>,
    /// The states between two steps that were not stepped on (skipped for a newer one, or
    /// never received), as inclusive ranges of sequence numbers: what a replay must leave out
    /// to step the controller as the run did. The first [`UNSTEPPED_RANGES`].
    pub unstepped: heapless::Vec<[u64; 2], UNSTEPPED_RANGES>,
    /// Ranges that did not fit in `unstepped`.
    pub unstepped_overflow: u64,
    /// Stalls of the controller itself: gaps between two looks at the link longer than the
    /// [`look gap`](ControllerLoopConfig::look_gap_ns) (a stopped or preempted process, a slow
    /// step).
    pub stalls: u64,
    /// The longest of those gaps, ns (0: none).
    pub longest_stall_ns: u64,
    guard: Guard,
}

/// The most ranges of unstepped states a controller loop keeps.
pub const UNSTEPPED_RANGES: usize = 1000;

/// How a controller loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerEnd {
    /// The plant sent its END state.
    PlantEnded,
    /// The controller looked for the timeout and found no state after the one with this
    /// sequence (None: none ever came, there is no plant).
    PlantGone(Option<u64>),
    /// `stop()` asked for the end.
    Interrupted,
    /// The step refused a state of another arm.
    Refused(ArmMismatch),
    /// The transport failed.
    Link(LinkError),
}

impl ControllerLoopConfig {
    /// A fresh state (allocates the histograms: call it at start-up).
    pub fn state(&self) -> ControllerLoopState {
        ControllerLoopState {
            steps: 0,
            skipped: 0,
            unstepped: heapless::Vec::new(),
            unstepped_overflow: 0,
            refused: Refused::default(),
            compute: Latency::default(),
            pickup: Latency::default(),
            wake: Latency::default(),
            loop_allocations: 0,
            pool_allocations: 0,
            last_seq: None,
            stalls: 0,
            longest_stall_ns: 0,
            guard: Guard::new(&self.guard),
        }
    }

    /// The longest gap between two looks at the link that counts in full towards the
    /// timeout, ns: two periods, or the `event` wait's block ([`EVENT_BLOCK_NS`]) and a
    /// period, whichever is longer. A longer gap is a stall of the controller: it counts as
    /// this much.
    pub fn look_gap_ns(&self) -> u64 {
        self.period_ns
            .saturating_mul(2)
            .max(EVENT_BLOCK_NS.saturating_add(self.period_ns))
    }

    /// Runs until the plant ends the run, disappears, `stop()`, or the step refuses a state.
    /// `step` turns a state into a command; the loop fills in its sequence, token, arm and
    /// compute time. The plant is gone only when the link was read and found empty for the
    /// timeout's worth of looking (see the module's documentation): a stall of the
    /// controller itself is never taken for the plant's end.
    pub fn run<L: ControllerLink, C: Clock>(
        &self,
        s: &mut ControllerLoopState,
        link: &mut L,
        clock: &mut C,
        mut step: impl FnMut(&PlantState) -> Result<TorqueCommand, ArmMismatch>,
        stop: &dyn Fn() -> bool,
    ) -> ControllerEnd {
        // A live plant sends one state a period: more than a timeout's worth ahead of the last
        // one, beyond the periods since it was taken, is not a state of this run.
        let max_jump = (self.plant_timeout_ns / self.period_ns.max(1)).max(1000);
        let period = self.period_ns.max(1);
        let look_gap = self.look_gap_ns();
        let mut last_publish = 0u64;
        let start = clock.now();
        // When the controller last looked at the link, and when it last took a state.
        let mut last_look = start;
        let mut last_taken = start;
        // The time spent looking, without finding a state, since the last one was taken.
        let mut looked_in_vain = 0u64;
        let mut allocs_before = None;
        let mut pool_before = 0;
        let end = 'run: loop {
            if stop() {
                break ControllerEnd::Interrupted;
            }
            if self.wait == Wait::Hybrid && s.last_seq.is_some() {
                let w = s
                    .guard
                    .wait(&self.guard, clock, last_publish + self.period_ns, || true);
                if w.slept {
                    s.wake.record(w.wake_late_ns);
                }
            }
            // The state, and when the look that found it began (a stall inside that look, after
            // the state was read, must not count as time the plant had to run ahead in).
            let (state, looked_at) = loop {
                let t = clock.now();
                let gap = t.saturating_sub(last_look);
                last_look = t;
                if gap > look_gap {
                    // The controller did not run: that time says nothing about the plant.
                    s.stalls += 1;
                    s.longest_stall_ns = s.longest_stall_ns.max(gap);
                }
                // After a stall the plant is as far ahead as the time it ran on.
                let jump = max_jump.saturating_add(t.saturating_sub(last_taken) / period);
                // Only the run's states, in order; the newest of those waiting.
                let mut newest: Option<PlantState> = None;
                loop {
                    match link.receive() {
                        Ok(Some(st)) => {
                            if !s.refused.accept(&st, self.token, s.last_seq, jump) {
                                continue;
                            }
                            if newest.is_some() {
                                s.skipped += 1;
                            }
                            newest = Some(st);
                        }
                        Ok(None) => break,
                        Err(e) => break 'run ControllerEnd::Link(e),
                    }
                }
                if let Some(st) = newest {
                    break (st, t);
                }
                // Judged only after this look found nothing, on the time spent looking.
                looked_in_vain = looked_in_vain.saturating_add(gap.min(look_gap));
                let limit = if s.last_seq.is_some() {
                    self.plant_timeout_ns
                } else {
                    self.plant_timeout_ns.max(self.first_state_timeout_ns)
                };
                if looked_in_vain > limit {
                    break 'run ControllerEnd::PlantGone(s.last_seq);
                }
                if stop() {
                    break 'run ControllerEnd::Interrupted;
                }
                match self.wait {
                    Wait::Event => {
                        if let Err(e) = link.block(EVENT_BLOCK_NS) {
                            break 'run ControllerEnd::Link(e);
                        }
                    }
                    Wait::Poll | Wait::Hybrid => clock.relax(),
                }
            };
            let seen = clock.now();
            last_taken = looked_at;
            looked_in_vain = 0;
            if state.flags & PlantState::END != 0 {
                break ControllerEnd::PlantEnded;
            }
            s.pickup.record(seen.saturating_sub(state.publish_ns));
            if let Some(last) = s.last_seq {
                if state.seq > last + 1 && s.unstepped.push([last + 1, state.seq - 1]).is_err() {
                    s.unstepped_overflow += 1;
                }
            }
            s.last_seq = Some(state.seq);
            last_publish = state.publish_ns;
            let t0 = clock.now();
            let mut cmd = match step(&state) {
                Ok(c) => c,
                Err(e) => break ControllerEnd::Refused(e),
            };
            let dt = clock.now() - t0;
            cmd.seq = state.seq;
            cmd.token = self.token;
            cmd.arm_id = self.arm_id;
            cmd.compute_ns = dt;
            if let Err(e) = link.publish(&cmd) {
                break ControllerEnd::Link(e);
            }
            s.compute.record(dt);
            s.steps += 1;
            if allocs_before.is_none() {
                allocs_before = Some(alloc_count::this_thread());
                pool_before = alloc_count::pool_allocations();
            }
        };
        if let Some(b) = allocs_before {
            s.loop_allocations = alloc_count::this_thread().saturating_sub(b);
            s.pool_allocations = alloc_count::pool_allocations().saturating_sub(pool_before);
        }
        end
    }
}

#[cfg(test)]
mod tests {
    //! The plant-gone timeout on the virtual clock: a stall of the controller itself (its
    //! clock jumps) is not the plant's end; a plant that is really gone is, after the
    //! controller looked for the timeout.
    use super::*;
    use crate::testing::{LivePlant, VirtualClock};

    const PERIOD: u64 = 1_000_000;
    const TIMEOUT: u64 = 1_000_000_000;
    const STALL: u64 = 2_000_000_000;
    const TOKEN: u64 = 0xfeed;
    const ARM: u64 = 42;
    const WAITS: [Wait; 3] = [Wait::Poll, Wait::Hybrid, Wait::Event];

    fn config(wait: Wait) -> ControllerLoopConfig {
        ControllerLoopConfig {
            period_ns: PERIOD,
            token: TOKEN,
            arm_id: ARM,
            wait,
            guard: GuardConfig::for_period(PERIOD),
            plant_timeout_ns: TIMEOUT,
            first_state_timeout_ns: TIMEOUT,
        }
    }

    fn clock() -> VirtualClock {
        let mut c = VirtualClock::new(0);
        c.quantum_ns = 10_000;
        c
    }

    fn plant(clock: &VirtualClock, ticks: u64) -> LivePlant {
        LivePlant::new(clock, 0, PERIOD, ticks, 16, TOKEN, ARM)
    }

    /// Runs the loop with a step that answers every state; returns how it ended.
    fn run(
        cfg: &ControllerLoopConfig,
        s: &mut ControllerLoopState,
        link: &mut LivePlant,
        clock: &mut VirtualClock,
    ) -> ControllerEnd {
        cfg.run(s, link, clock, |_| Ok(TorqueCommand::default()), &|| false)
    }

    #[test]
    fn a_controller_paused_past_its_timeout_resumes_when_states_are_waiting() {
        // Stopped for 2 s (twice the timeout) right after a look that found nothing, at 0.5 s
        // of a 3 s run: the plant published on, its newest 16 states wait.
        for wait in WAITS {
            let cfg = config(wait);
            let mut clock = clock();
            let mut link = plant(&clock, 3000).with_stall(500 * PERIOD + PERIOD / 2, STALL);
            let mut s = cfg.state();
            // The first state stepped on after the stall, and the steps from there.
            let (mut resumed, mut after) = (None, 0u64);
            let end = cfg.run(
                &mut s,
                &mut link,
                &mut clock,
                |st| {
                    if st.seq >= 2000 {
                        if resumed.is_none() {
                            resumed = Some(st.seq);
                        }
                        after += 1;
                    }
                    Ok(TorqueCommand::default())
                },
                &|| false,
            );
            assert_eq!(end, ControllerEnd::PlantEnded, "{wait:?}: {:?}", s.refused);
            // It took the newest waiting state (of the 16 the buffer kept), and stepped on
            // every state after it, to the last.
            assert!(resumed.is_some_and(|k| k >= 2485), "{wait:?}: {resumed:?}");
            assert_eq!(Some(after), resumed.map(|k| 3000 - k), "{wait:?}");
            assert_eq!(link.last_command.map(|c| c.seq), Some(2999), "{wait:?}");
            assert!(link.lost > 1900, "{wait:?}: {} lost", link.lost);
            assert_eq!(s.refused, Refused::default(), "{wait:?}");
            assert_eq!(s.stalls, 1, "{wait:?}");
            assert!(s.longest_stall_ns >= STALL, "{wait:?}");
        }
    }

    #[test]
    fn a_controller_slow_in_its_step_past_the_timeout_takes_the_plant_far_ahead() {
        // The step on state 500 takes 2 s: the states waiting then are 2 000 ahead, more than
        // the 1 000 a timeout allows, but no more than the plant ran on meanwhile.
        for wait in WAITS {
            let cfg = config(wait);
            let mut clock = clock();
            let mut link = plant(&clock, 3000);
            let mut s = cfg.state();
            let time = clock.handle();
            let end = cfg.run(
                &mut s,
                &mut link,
                &mut clock,
                |st| {
                    if st.seq == 500 {
                        time.set(time.get() + STALL);
                    }
                    Ok(TorqueCommand::default())
                },
                &|| false,
            );
            assert_eq!(end, ControllerEnd::PlantEnded, "{wait:?}");
            assert_eq!(link.last_command.map(|c| c.seq), Some(2999), "{wait:?}");
            assert_eq!(s.refused.jumped, 0, "{wait:?}");
            assert_eq!(s.stalls, 1, "{wait:?}");
            // What a replay leaves out: the states the plant sent during the step.
            assert!(
                s.unstepped.iter().any(|r| r[0] == 501 && r[1] >= 2400),
                "{wait:?}: {:?}",
                s.unstepped
            );
        }
    }

    #[test]
    fn a_controller_with_no_plant_ends_plant_gone_after_looking_for_the_timeout() {
        for wait in WAITS {
            let cfg = config(wait);
            let mut clock = clock();
            let mut link = plant(&clock, 0).vanishing();
            let mut s = cfg.state();
            let end = run(&cfg, &mut s, &mut link, &mut clock);
            assert_eq!(end, ControllerEnd::PlantGone(None), "{wait:?}");
            assert_eq!((s.steps, link.commands), (0, 0), "{wait:?}");
            // On the virtual clock: after the timeout, and within one look of it.
            let t = clock.now();
            assert!(
                t > TIMEOUT && t <= TIMEOUT + cfg.look_gap_ns(),
                "{wait:?}: {t}"
            );
        }
    }

    #[test]
    fn a_plant_that_stops_mid_run_is_gone_one_timeout_after_its_last_state() {
        for wait in WAITS {
            let cfg = config(wait);
            let mut clock = clock();
            let mut link = plant(&clock, 500).vanishing();
            let mut s = cfg.state();
            let end = run(&cfg, &mut s, &mut link, &mut clock);
            assert_eq!(end, ControllerEnd::PlantGone(Some(499)), "{wait:?}");
            assert_eq!(s.stalls, 0, "{wait:?}");
            let since = clock.now() - link.publish_ns(499);
            assert!(
                since > TIMEOUT && since <= TIMEOUT + cfg.look_gap_ns() + PERIOD,
                "{wait:?}: {since}"
            );
        }
    }

    #[test]
    fn a_stalled_controller_judges_a_dead_plant_by_the_time_it_spent_looking() {
        // The plant dies at 0.5 s; the controller stops for 2 s at 0.6 s, having looked for
        // 0.1 s. It must look on after the stall, not give up at once: the stall counts one
        // look gap at most.
        for wait in WAITS {
            let cfg = config(wait);
            let mut clock = clock();
            let mut link = plant(&clock, 500)
                .vanishing()
                .with_stall(600 * PERIOD, STALL);
            let mut s = cfg.state();
            let end = run(&cfg, &mut s, &mut link, &mut clock);
            assert_eq!(end, ControllerEnd::PlantGone(Some(499)), "{wait:?}");
            assert_eq!(s.stalls, 1, "{wait:?}");
            let resumed = 600 * PERIOD + STALL;
            let looked_before = 600 * PERIOD - link.publish_ns(499);
            let after = clock.now() - resumed;
            assert!(
                after >= TIMEOUT - looked_before - cfg.look_gap_ns() - cfg.look_gap_ns(),
                "{wait:?}: gave up {after} ns after the stall"
            );
            assert!(after <= TIMEOUT, "{wait:?}: {after}");
        }
    }
}
