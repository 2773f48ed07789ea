//! The two sides of the exchange, as traits a transport implements, and the clock the loops
//! run on.
//!
//! A transport carries [`PlantState`] from the plant to the controller and [`TorqueCommand`]
//! back. It does not judge what it carries: the loops check the token, the arm, the sequence
//! and the sender. Implementations: iceoryx2 shared memory, UDP and Unix datagram sockets in
//! `armloop-ipc`, and `testing::ScriptedLink` / `testing::ScriptedPlant` (the `testing`
//! feature), in-process transports on a virtual clock for deterministic tests of the loops' policy.
//! The same test body runs on every real transport (`tests/it/ipc.rs`).
use armloop_shared::msg::{PlantState, TorqueCommand};

/// What a link was doing when it failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkOp {
    /// Sending a state or a command.
    Publish,
    /// Taking the next message.
    Receive,
    /// Waiting for a message (the `event` wait).
    Block,
}

impl LinkOp {
    /// The operation's name: `publish`, `receive`, `block`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Publish => "publish",
            Self::Receive => "receive",
            Self::Block => "block",
        }
    }
}

/// A transport's error. `Copy`, made without allocating: the loops return it from the
/// real-time path, and the report prints it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum LinkError {
    /// A system call failed with this `errno`.
    Os {
        /// What the link was doing.
        op: LinkOp,
        /// The error number.
        errno: i32,
    },
    /// The transport refused: its error, by the name the transport gives it
    /// (`iceoryx2 LoanError::ExceedsMaxLoans`).
    Transport {
        /// What the link was doing.
        op: LinkOp,
        /// The transport's error.
        cause: &'static str,
    },
    /// The other side is gone (a closed channel).
    Closed {
        /// What the link was doing.
        op: LinkOp,
    },
}

impl LinkError {
    /// The error of an I/O call (its `errno`; 0 where it has none).
    pub fn os(op: LinkOp, e: &std::io::Error) -> Self {
        Self::Os {
            op,
            errno: e.raw_os_error().unwrap_or(0),
        }
    }
}

impl core::fmt::Display for LinkError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::Os { op, errno } => write!(
                f,
                "{}: {}",
                op.name(),
                std::io::Error::from_raw_os_error(errno)
            ),
            Self::Transport { op, cause } => write!(f, "{}: {cause}", op.name()),
            Self::Closed { op } => write!(f, "{}: the other side is gone", op.name()),
        }
    }
}

impl core::error::Error for LinkError {}

/// A command as it arrived, with the identity of its sender.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Incoming {
    /// The command.
    pub command: TorqueCommand,
    /// Who sent it, as the transport knows it (iceoryx2's publisher id, a socket's peer
    /// address): the plant holds to the first sender of the run, and takes another only while
    /// its safe stop holds the arm.
    pub sender: u128,
}

/// The plant's side: publish a state, receive commands. Neither call may block or allocate
/// on the system heap after start-up.
pub trait PlantLink {
    /// Sends one state.
    fn publish(&mut self, state: &PlantState) -> Result<(), LinkError>;
    /// The next command waiting, if any.
    fn receive(&mut self) -> Result<Option<Incoming>, LinkError>;
}

/// The controller's side: receive states, publish commands.
pub trait ControllerLink {
    /// The next state waiting, if any.
    fn receive(&mut self) -> Result<Option<PlantState>, LinkError>;
    /// Sends one command.
    fn publish(&mut self, command: &TorqueCommand) -> Result<(), LinkError>;
    /// Blocks until a state may be waiting or `timeout_ns` passed (the `event` wait: an
    /// iceoryx2 event, a blocking socket read). The default returns at once (polling).
    fn block(&mut self, timeout_ns: u64) -> Result<(), LinkError> {
        let _ = timeout_ns;
        Ok(())
    }
}

/// The clock a loop runs on: CLOCK_MONOTONIC in a process, virtual in the tests.
pub trait Clock {
    /// Now, ns.
    fn now(&mut self) -> u64;
    /// Sleeps until `t_ns` (absolute).
    fn sleep_until(&mut self, t_ns: u64);
    /// One turn of a busy-wait.
    fn relax(&mut self) {
        std::hint::spin_loop();
    }
}

/// CLOCK_MONOTONIC, with absolute `clock_nanosleep`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Monotonic;

impl Clock for Monotonic {
    #[inline]
    fn now(&mut self) -> u64 {
        crate::os::now_ns()
    }
    #[inline]
    fn sleep_until(&mut self, t_ns: u64) {
        crate::os::sleep_until(t_ns)
    }
}
