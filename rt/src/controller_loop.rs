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
use crate::alloc_count;
use crate::link::{Clock, ControllerLink};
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
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "event" => Ok(Self::Event),
            "poll" => Ok(Self::Poll),
            "hybrid" => Ok(Self::Hybrid),
            _ => Err(format!("`{s}`: expected event, poll or hybrid")),
        }
    }
}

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
    /// No state for this long after the last: the plant is gone, ns.
    pub plant_timeout_ns: u64,
    /// Before the first state, wait this long for the plant's start-up, ns.
    pub first_state_timeout_ns: u64,
}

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
    guard: Guard,
}

/// The most ranges of unstepped states a controller loop keeps.
pub const UNSTEPPED_RANGES: usize = 1000;

/// How a controller loop ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ControllerEnd {
    /// The plant sent its END state.
    PlantEnded,
    /// No state for the timeout after the state with this sequence (None: none ever came).
    PlantGone(Option<u64>),
    /// `stop()` asked for the end.
    Interrupted,
    /// The step refused a state (another arm): the reason.
    Refused(String),
    /// The transport failed.
    Link(String),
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
            guard: Guard::new(&self.guard),
        }
    }

    /// Runs until the plant ends the run, disappears, `stop()`, or the step refuses a state.
    /// `step` turns a state into a command; the loop fills in its sequence, token, arm and
    /// compute time.
    pub fn run<L: ControllerLink, C: Clock>(
        &self,
        s: &mut ControllerLoopState,
        link: &mut L,
        clock: &mut C,
        mut step: impl FnMut(&PlantState) -> Result<TorqueCommand, String>,
        stop: &dyn Fn() -> bool,
    ) -> ControllerEnd {
        // A live plant sends one state a period: more than a timeout's worth ahead of the last
        // one is not a state of this run.
        let max_jump = (self.plant_timeout_ns / self.period_ns.max(1)).max(1000);
        let mut last_publish = 0u64;
        let mut last_seen = clock.now();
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
            let state = loop {
                // Only the run's states, in order; the newest of those waiting.
                let mut newest: Option<PlantState> = None;
                loop {
                    match link.receive() {
                        Ok(Some(st)) => {
                            if !s.refused.accept(&st, self.token, s.last_seq, max_jump) {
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
                    break st;
                }
                let limit = if s.last_seq.is_some() {
                    self.plant_timeout_ns
                } else {
                    self.plant_timeout_ns.max(self.first_state_timeout_ns)
                };
                if clock.now().saturating_sub(last_seen) > limit {
                    break 'run ControllerEnd::PlantGone(s.last_seq);
                }
                if stop() {
                    break 'run ControllerEnd::Interrupted;
                }
                match self.wait {
                    Wait::Event => {
                        if let Err(e) = link.block(50_000_000) {
                            break 'run ControllerEnd::Link(e);
                        }
                    }
                    Wait::Poll | Wait::Hybrid => clock.relax(),
                }
            };
            let seen = clock.now();
            last_seen = seen;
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
