//! Deterministic loops without real time: a virtual clock and an in-process transport whose
//! controller answers by script (on time, late, never, from a stranger). The plant loop's
//! policy (deadline, hold, safe stop, re-arm, who may command) is tested on them in
//! `engine/rt/tests/policy.rs`, tick for tick. For the controller's loop, a scripted plant
//! ([`ScriptedPlant`]) and one that publishes a state a period whether or not it is read, and
//! can stall the controller's process ([`LivePlant`]: the timeout's tests in
//! `controller_loop`).
use crate::link::{Clock, ControllerLink, Incoming, LinkError, LinkOp, PlantLink};
use armloop_shared::msg::{PlantState, TorqueCommand};
use std::cell::Cell;
use std::rc::Rc;

/// A clock that moves only when the loop sleeps or spins.
pub struct VirtualClock {
    now: Rc<Cell<u64>>,
    /// How far one turn of a busy-wait moves the clock, ns.
    pub quantum_ns: u64,
    sleeps: u64,
    lateness: Box<dyn FnMut(u64) -> u64>,
}

impl VirtualClock {
    /// A clock at `start_ns` whose sleeps wake on time.
    pub fn new(start_ns: u64) -> Self {
        Self {
            now: Rc::new(Cell::new(start_ns)),
            quantum_ns: 1_000,
            sleeps: 0,
            lateness: Box::new(|_| 0),
        }
    }

    /// The n-th sleep (from 0) wakes `lateness(n)` ns late.
    pub fn with_lateness(mut self, lateness: impl FnMut(u64) -> u64 + 'static) -> Self {
        self.lateness = Box::new(lateness);
        self
    }

    /// A handle on the time, for a transport that schedules arrivals.
    pub fn handle(&self) -> Rc<Cell<u64>> {
        Rc::clone(&self.now)
    }
}

impl Clock for VirtualClock {
    fn now(&mut self) -> u64 {
        self.now.get()
    }
    fn sleep_until(&mut self, t_ns: u64) {
        let late = (self.lateness)(self.sleeps);
        self.sleeps += 1;
        self.now.set(self.now.get().max(t_ns) + late);
    }
    fn relax(&mut self) {
        self.now.set(self.now.get() + self.quantum_ns);
    }
}

/// What the scripted controller does with one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reply {
    /// Answers with this command after this many ns.
    After(u64, TorqueCommand),
    /// Sends this command after this many ns from another sender (id 2; the run's is 1).
    Stranger(u64, TorqueCommand),
    /// Does not answer.
    Never,
}

/// The plant's side of an in-process transport whose other end is a script.
pub struct ScriptedLink {
    now: Rc<Cell<u64>>,
    script: Box<dyn FnMut(&PlantState) -> Reply>,
    pending: heapless::Deque<(u64, Incoming), 64>,
    /// States published.
    pub published: u64,
    /// The last state published.
    pub last: Option<PlantState>,
}

impl ScriptedLink {
    /// A link on `clock`'s time whose controller answers each state by `script`.
    pub fn new(clock: &VirtualClock, script: impl FnMut(&PlantState) -> Reply + 'static) -> Self {
        Self {
            now: clock.handle(),
            script: Box::new(script),
            pending: heapless::Deque::new(),
            published: 0,
            last: None,
        }
    }
}

impl PlantLink for ScriptedLink {
    fn publish(&mut self, state: &PlantState) -> Result<(), LinkError> {
        self.published += 1;
        self.last = Some(*state);
        let now = self.now.get();
        let (at, sender, command) = match (self.script)(state) {
            Reply::Never => return Ok(()),
            Reply::After(d, c) => (now + d, 1, c),
            Reply::Stranger(d, c) => (now + d, 2, c),
        };
        self.pending
            .push_back((at, Incoming { command, sender }))
            .map_err(|_| LinkError::Transport {
                op: LinkOp::Publish,
                cause: "scripted link: more than 64 commands in flight",
            })
    }

    fn receive(&mut self) -> Result<Option<Incoming>, LinkError> {
        let now = self.now.get();
        // Arrivals in time order (the script may schedule a later one first).
        let mut first: Option<(usize, u64)> = None;
        for (i, (at, _)) in self.pending.iter().enumerate() {
            if *at <= now && first.is_none_or(|(_, t)| *at < t) {
                first = Some((i, *at));
            }
        }
        let Some((i, _)) = first else {
            return Ok(None);
        };
        // Rotate the chosen one to the front and take it (order of the rest kept).
        let mut taken = None;
        for j in 0..self.pending.len() {
            let item = self.pending.pop_front().expect("len checked");
            if j == i {
                taken = Some(item.1);
            } else {
                let _ = self.pending.push_back(item);
            }
        }
        Ok(taken)
    }
}

/// The controller's side of an in-process transport fed by a script of states.
pub struct ScriptedPlant {
    now: Rc<Cell<u64>>,
    states: heapless::Deque<(u64, PlantState), 64>,
    /// Commands the controller sent.
    pub commands: heapless::Vec<TorqueCommand, 1024>,
}

impl ScriptedPlant {
    /// A plant side on `clock`'s time that delivers `states` at their times (ns).
    pub fn new(clock: &VirtualClock, states: &[(u64, PlantState)]) -> Self {
        let mut q = heapless::Deque::new();
        for s in states {
            let _ = q.push_back(*s);
        }
        Self {
            now: clock.handle(),
            states: q,
            commands: heapless::Vec::new(),
        }
    }
}

impl ControllerLink for ScriptedPlant {
    fn receive(&mut self) -> Result<Option<PlantState>, LinkError> {
        match self.states.front() {
            Some((at, _)) if *at <= self.now.get() => Ok(self.states.pop_front().map(|s| s.1)),
            _ => Ok(None),
        }
    }
    fn publish(&mut self, command: &TorqueCommand) -> Result<(), LinkError> {
        self.commands
            .push(*command)
            .map_err(|_| LinkError::Transport {
                op: LinkOp::Publish,
                cause: "scripted plant: more than 1024 commands",
            })
    }
}

/// The controller's side of a plant that goes on publishing whether or not the controller
/// reads: state k (token, arm and publish time filled in) leaves at `start + k·period` on the
/// virtual clock, the newest `depth` unread states wait (a subscriber's buffer: iceoryx2's
/// holds 16) and older unread ones are lost. After `ticks` states it sends END, or, made
/// [`vanishing`](Self::vanishing), just stops. [`with_stall`](Self::with_stall) stops the
/// controller's process for a while, as SIGSTOP does.
pub struct LivePlant {
    now: Rc<Cell<u64>>,
    start_ns: u64,
    period_ns: u64,
    ticks: u64,
    depth: u64,
    token: u64,
    arm_id: u64,
    end: bool,
    next: u64,
    stall: Option<(u64, u64)>,
    /// Commands the controller sent.
    pub commands: u64,
    /// The last command the controller sent.
    pub last_command: Option<TorqueCommand>,
    /// States lost unread (more than `depth` were waiting).
    pub lost: u64,
}

impl LivePlant {
    /// A plant on `clock`'s time that publishes `ticks` states of the run `token` and arm
    /// `arm_id`, one every `period_ns` from `start_ns`, then END; `depth` unread states wait
    /// (at least 1).
    pub fn new(
        clock: &VirtualClock,
        start_ns: u64,
        period_ns: u64,
        ticks: u64,
        depth: u64,
        token: u64,
        arm_id: u64,
    ) -> Self {
        Self {
            now: clock.handle(),
            start_ns,
            period_ns: period_ns.max(1),
            ticks,
            depth: depth.max(1),
            token,
            arm_id,
            end: true,
            next: 0,
            stall: None,
            commands: 0,
            last_command: None,
            lost: 0,
        }
    }

    /// The plant stops after its last state without sending END (it died).
    pub fn vanishing(mut self) -> Self {
        self.end = false;
        self
    }

    /// The first look at or after `at_ns` that finds nothing waiting is followed by a stall of
    /// the controller's process for `for_ns` (stopped right after it looked: the worst moment
    /// for a timeout kept on the clock alone); the plant runs on meanwhile.
    pub fn with_stall(mut self, at_ns: u64, for_ns: u64) -> Self {
        self.stall = Some((at_ns, for_ns));
        self
    }

    /// When state `seq` leaves, ns.
    pub fn publish_ns(&self, seq: u64) -> u64 {
        self.start_ns + seq * self.period_ns
    }

    /// Messages the plant sends in all: its states, and END.
    fn total(&self) -> u64 {
        self.ticks + u64::from(self.end)
    }

    /// Messages sent by `now`.
    fn published(&self, now: u64) -> u64 {
        if now < self.start_ns {
            0
        } else {
            ((now - self.start_ns) / self.period_ns + 1).min(self.total())
        }
    }
}

impl ControllerLink for LivePlant {
    fn receive(&mut self) -> Result<Option<PlantState>, LinkError> {
        let now = self.now.get();
        let published = self.published(now);
        let oldest = published.saturating_sub(self.depth);
        if self.next < oldest {
            self.lost += oldest - self.next;
            self.next = oldest;
        }
        if self.next < published {
            let seq = self.next;
            self.next += 1;
            let end = self.end && seq == self.ticks;
            return Ok(Some(PlantState {
                seq,
                publish_ns: self.publish_ns(seq),
                arm_id: self.arm_id,
                token: self.token,
                flags: if end { PlantState::END } else { 0 },
                ..PlantState::default()
            }));
        }
        if let Some((at, d)) = self.stall {
            if now >= at {
                self.stall = None;
                self.now.set(now + d);
            }
        }
        Ok(None)
    }

    fn publish(&mut self, command: &TorqueCommand) -> Result<(), LinkError> {
        self.commands += 1;
        self.last_command = Some(*command);
        Ok(())
    }

    /// Moves the clock on to the next state's time, by `timeout_ns` at most.
    fn block(&mut self, timeout_ns: u64) -> Result<(), LinkError> {
        let now = self.now.get();
        let published = self.published(now);
        if self.next < published {
            return Ok(());
        }
        let next_at = if published < self.total() {
            self.publish_ns(published)
        } else {
            u64::MAX
        };
        self.now.set(next_at.min(now.saturating_add(timeout_ns)));
        Ok(())
    }
}
