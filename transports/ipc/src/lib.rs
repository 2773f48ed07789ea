#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

pub mod socket;

use armloop_rt::link::{ControllerLink, Incoming, LinkError, LinkOp, PlantLink};
use armloop_shared::msg::{PlantState, TorqueCommand};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// The environment variable that carries the run's token to the plant and the controller.
pub const TOKEN_ENV: &str = "ARMLOOP_RUN_TOKEN";

/// The run's token from [`TOKEN_ENV`], hexadecimal (0 when unset: a plant and a controller
/// started by hand without it still match each other); a value that is not hexadecimal is an
/// error.
pub fn run_token_from_env() -> Result<u64, IpcError> {
    match std::env::var(TOKEN_ENV) {
        Err(_) => Ok(0),
        Ok(v) => u64::from_str_radix(v.trim(), 16).map_err(|_| IpcError::Token(v)),
    }
}

/// A fresh token: 64 bits from the kernel's random source, or, failing that, a hash of the
/// time and pid.
pub fn new_run_token() -> u64 {
    let mut b = [0u8; 8];
    if std::fs::File::open("/dev/urandom")
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut b))
        .is_ok()
    {
        return u64::from_le_bytes(b) | 1;
    }
    let x = armloop_rt::os::now_ns() ^ (u64::from(std::process::id()) << 32);
    x.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1
}

/// Why a transport could not be set up.
#[derive(Debug)]
#[non_exhaustive]
pub enum IpcError {
    /// [`TOKEN_ENV`] holds this, which is not a 64-bit hexadecimal token.
    Token(String),
    /// An iceoryx2 call failed: what it was making, and iceoryx2's error.
    Iceoryx2 {
        /// What it was making (`state service`, `command publisher`).
        what: &'static str,
        /// iceoryx2's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A socket call failed.
    Socket {
        /// What it was doing (`bind`, `connect`, `recv`).
        what: &'static str,
        /// The address or path.
        addr: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// No peer came: `no controller said hello`, `no plant answered`.
    NoPeer {
        /// Who did not come.
        what: &'static str,
        /// Where it was looked for.
        addr: String,
        /// How long, s.
        waited_s: f64,
    },
    /// A signal stopped the wait for the peer.
    Interrupted {
        /// What was waited for (`a controller connected`, `the plant started`).
        before: &'static str,
    },
    /// A socket was asked for the iceoryx2 transport.
    NotASocket,
}

impl std::fmt::Display for IpcError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Token(v) => write!(
                f,
                "{TOKEN_ENV}: {:?} is not a 64-bit hexadecimal token",
                v.chars().take(40).collect::<String>()
            ),
            Self::Iceoryx2 { what, source } => write!(f, "{what}: {source}"),
            Self::Socket { what, addr, source } => write!(f, "{what} {addr}: {source}"),
            Self::NoPeer {
                what,
                addr,
                waited_s,
            } => write!(f, "{what} on {addr} within {waited_s} s"),
            Self::Interrupted { before } => {
                write!(f, "interrupted by a signal before {before}")
            }
            Self::NotASocket => write!(f, "iceoryx2 is not a socket"),
        }
    }
}

impl std::error::Error for IpcError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Iceoryx2 { source, .. } => Some(source.as_ref()),
            Self::Socket { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn e<E: std::error::Error + Send + Sync + 'static>(
    what: &'static str,
) -> impl FnOnce(E) -> IpcError {
    move |err| IpcError::Iceoryx2 {
        what,
        source: Box::new(err),
    }
}

/// iceoryx2's errors on the loop's path, named without allocating.
fn loan_cause(e: iceoryx2::port::LoanError) -> &'static str {
    use iceoryx2::port::LoanError::*;
    match e {
        OutOfMemory => "iceoryx2 LoanError::OutOfMemory",
        ExceedsMaxLoans => "iceoryx2 LoanError::ExceedsMaxLoans",
        ExceedsMaxLoanSize => "iceoryx2 LoanError::ExceedsMaxLoanSize",
        InternalFailure => "iceoryx2 LoanError::InternalFailure",
    }
}

fn send_cause(e: iceoryx2::port::SendError) -> &'static str {
    use iceoryx2::port::SendError::*;
    match e {
        ConnectionBrokenSinceSenderNoLongerExists => {
            "iceoryx2 SendError::ConnectionBrokenSinceSenderNoLongerExists"
        }
        ConnectionCorrupted => "iceoryx2 SendError::ConnectionCorrupted",
        LoanError(l) => loan_cause(l),
        ConnectionError(_) => "iceoryx2 SendError::ConnectionError",
        UnableToDeliver => "iceoryx2 SendError::UnableToDeliver",
        InternalError => "iceoryx2 SendError::InternalError",
    }
}

fn receive_cause(e: iceoryx2::port::ReceiveError) -> &'static str {
    use iceoryx2::port::ReceiveError::*;
    match e {
        ExceedsMaxBorrows => "iceoryx2 ReceiveError::ExceedsMaxBorrows",
        ConnectionFailure(_) => "iceoryx2 ReceiveError::ConnectionFailure",
    }
}

fn wait_cause(e: iceoryx2::port::listener::ListenerWaitError) -> &'static str {
    use iceoryx2::port::listener::ListenerWaitError::*;
    match e {
        ContractViolation => "iceoryx2 ListenerWaitError::ContractViolation",
        InternalFailure => "iceoryx2 ListenerWaitError::InternalFailure",
        InterruptSignal => "iceoryx2 ListenerWaitError::InterruptSignal",
    }
}

fn link(op: LinkOp, cause: &'static str) -> LinkError {
    LinkError::Transport { op, cause }
}

/// Removes the resources of nodes whose process died without cleaning up; returns how many.
pub fn cleanup_dead_nodes() -> usize {
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    let mut removed = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        CallbackProgression::Continue
    });
    removed
}

/// A process's place in a run over iceoryx2: its node and the run's three services. iceoryx2's
/// own types stay inside; what leaves is the ports, as the engine's links.
pub struct Session {
    // Dropped before the node that made them (fields drop in order).
    services: Services,
    _node: Node<ipc::Service>,
}

impl Session {
    /// What a loop process opens at start: the resources of dead nodes removed, then its
    /// node (`armloop-{who}`) and the services of `prefix`. Real-time settings are applied
    /// later, by the loop thread itself, once its helper threads exist (so that they do not
    /// inherit them).
    pub fn start(who: &str, prefix: &str) -> Result<Self, IpcError> {
        cleanup_dead_nodes();
        Self::join(who, prefix)
    }

    /// The node and the services of `prefix`, leaving dead nodes alone (an observer's view).
    pub fn join(who: &str, prefix: &str) -> Result<Self, IpcError> {
        let node = node(&format!("armloop-{who}"))?;
        let services = Services::open(&node, prefix)?;
        Ok(Self {
            services,
            _node: node,
        })
    }

    /// The plant's ports.
    pub fn plant_ports(&self) -> Result<PlantPorts, IpcError> {
        self.services.plant_ports()
    }

    /// The controller's ports, retried for up to `patience` while the ports of a dead
    /// controller still hold the one place each service has.
    pub fn controller_ports_within(
        &self,
        patience: std::time::Duration,
        listen: bool,
    ) -> Result<ControllerPorts, IpcError> {
        self.services.controller_ports_within(patience, listen)
    }

    /// The controller's ports; the wake-up listener only for the `event` wait (`listen`).
    pub fn controller_ports(&self, listen: bool) -> Result<ControllerPorts, IpcError> {
        self.services.controller_ports(listen)
    }

    /// Whether a plant is connected.
    pub fn plant_connected(&self) -> bool {
        self.services.plant_connected()
    }

    /// Whether a controller is connected.
    pub fn controller_connected(&self) -> bool {
        self.services.controller_connected()
    }

    /// The plant's link over `ports`, once the controller has connected ([`IoxPlant`]).
    pub fn plant_link(&self, ports: PlantPorts) -> IoxPlant {
        IoxPlant::new(ports, &self.services)
    }
}

fn node(name: &str) -> Result<Node<ipc::Service>, IpcError> {
    iceoryx2::prelude::set_log_level(LogLevel::Error);
    let name = NodeName::new(name).map_err(e("node name"))?;
    NodeBuilder::new()
        .name(&name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(e("create node"))
}

fn service_name(prefix: &str, leaf: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(&format!("{prefix}/{leaf}")).map_err(e("service name"))
}

type StateService = PubSubFactory<ipc::Service, PlantState, ()>;
type CommandService = PubSubFactory<ipc::Service, TorqueCommand, ()>;

/// The three services of a run, opened or created with the same settings by both sides.
struct Services {
    /// Plant → controller states.
    state: StateService,
    /// Controller → plant commands.
    command: CommandService,
    /// The plant's wake-up event.
    wake: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
}

impl Services {
    /// Opens or creates the services of `prefix`.
    fn open(node: &Node<ipc::Service>, prefix: &str) -> Result<Self, IpcError> {
        // One publisher per direction: a second process cannot publish into a run (its
        // publisher is refused), and dead nodes' ports are removed before a run starts.
        let state = node
            .service_builder(&service_name(prefix, "state")?)
            .publish_subscribe::<PlantState>()
            .max_publishers(1)
            .max_subscribers(1)
            .subscriber_max_buffer_size(16)
            .history_size(0)
            .open_or_create()
            .map_err(e("state service"))?;
        let command = node
            .service_builder(&service_name(prefix, "command")?)
            .publish_subscribe::<TorqueCommand>()
            .max_publishers(1)
            .max_subscribers(1)
            .subscriber_max_buffer_size(16)
            .history_size(0)
            .open_or_create()
            .map_err(e("command service"))?;
        let wake = node
            .service_builder(&service_name(prefix, "wake")?)
            .event()
            .max_notifiers(1)
            .max_listeners(1)
            .open_or_create()
            .map_err(e("wake event"))?;
        Ok(Self {
            state,
            command,
            wake,
        })
    }

    /// The plant's ports.
    fn plant_ports(&self) -> Result<PlantPorts, IpcError> {
        Ok(PlantPorts {
            state: self
                .state
                .publisher_builder()
                .create()
                .map_err(e("state publisher"))?,
            command: self
                .command
                .subscriber_builder()
                .create()
                .map_err(e("command subscriber"))?,
            wake: self
                .wake
                .notifier_builder()
                .create()
                .map_err(e("wake notifier"))?,
        })
    }

    /// The controller's ports, retried for up to `patience` while the ports of a dead
    /// controller still hold the one place each service has (they are removed by
    /// [`cleanup_dead_nodes`], which each retry calls).
    fn controller_ports_within(
        &self,
        patience: std::time::Duration,
        listen: bool,
    ) -> Result<ControllerPorts, IpcError> {
        let start = std::time::Instant::now();
        loop {
            match self.controller_ports(listen) {
                Ok(p) => return Ok(p),
                Err(e) if start.elapsed() >= patience => return Err(e),
                Err(_) => {
                    cleanup_dead_nodes();
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
            }
        }
    }

    /// The controller's ports; the wake-up listener only for the `event` wait (`listen`), and
    /// first, so that a plant that sees the controller connected also sees its listener.
    fn controller_ports(&self, listen: bool) -> Result<ControllerPorts, IpcError> {
        let wake = if listen {
            Some(
                self.wake
                    .listener_builder()
                    .create()
                    .map_err(e("wake listener"))?,
            )
        } else {
            None
        };
        Ok(ControllerPorts {
            state: self
                .state
                .subscriber_builder()
                .create()
                .map_err(e("state subscriber"))?,
            command: self
                .command
                .publisher_builder()
                .create()
                .map_err(e("command publisher"))?,
            wake,
        })
    }

    /// Whether a plant is connected: a state publisher exists.
    fn plant_connected(&self) -> bool {
        self.state.dynamic_config().number_of_publishers() > 0
    }

    /// Whether a controller is connected: a state subscriber and a command publisher exist.
    fn controller_connected(&self) -> bool {
        self.state.dynamic_config().number_of_subscribers() > 0
            && self.command.dynamic_config().number_of_publishers() > 0
    }
}

/// What the plant holds.
pub struct PlantPorts {
    /// Publishes states.
    state: Publisher<ipc::Service, PlantState, ()>,
    /// Receives commands.
    command: Subscriber<ipc::Service, TorqueCommand, ()>,
    /// Wakes the controller.
    wake: Notifier<ipc::Service>,
}

/// The plant's side of the loop over iceoryx2 ([`PlantLink`]): states through a loan
/// (written in place, no copy), commands with their publisher's id as the sender. The wake-up
/// event is notified only when the controller listens (its `event` wait): the notification is
/// a system call (a Unix datagram), and the loop makes none it does not need. Whether it
/// listens is read once, when it has connected (it creates its listener before its other
/// ports), so that a stray listener later cannot make the loop notify.
pub struct IoxPlant {
    ports: PlantPorts,
    notify: bool,
}

impl IoxPlant {
    /// The link over `ports` of `services`, once the controller has connected.
    fn new(ports: PlantPorts, services: &Services) -> Self {
        Self {
            ports,
            notify: services.wake.dynamic_config().number_of_listeners() > 0,
        }
    }
}

impl PlantLink for IoxPlant {
    #[inline]
    fn publish(&mut self, s: &PlantState) -> Result<(), LinkError> {
        let sample = self
            .ports
            .state
            .loan_uninit()
            .map_err(|e| link(LinkOp::Publish, loan_cause(e)))?;
        sample
            .write_payload(*s)
            .send()
            .map_err(|e| link(LinkOp::Publish, send_cause(e)))?;
        if self.notify {
            // A dropped notification is harmless: the controller drains by sequence number.
            let _ = self.ports.wake.notify();
        }
        Ok(())
    }

    #[inline]
    fn receive(&mut self) -> Result<Option<Incoming>, LinkError> {
        Ok(self
            .ports
            .command
            .receive()
            .map_err(|e| link(LinkOp::Receive, receive_cause(e)))?
            .map(|c| Incoming {
                command: *c,
                sender: c.header().publisher_id().value(),
            }))
    }
}

/// What the controller holds: its link ([`ControllerLink`]).
pub struct ControllerPorts {
    /// Receives states.
    state: Subscriber<ipc::Service, PlantState, ()>,
    /// Publishes commands.
    command: Publisher<ipc::Service, TorqueCommand, ()>,
    /// Woken by the plant (the `event` wait only).
    wake: Option<Listener<ipc::Service>>,
}

impl ControllerLink for ControllerPorts {
    #[inline]
    fn receive(&mut self) -> Result<Option<PlantState>, LinkError> {
        Ok(self
            .state
            .receive()
            .map_err(|e| link(LinkOp::Receive, receive_cause(e)))?
            .map(|s| *s))
    }

    #[inline]
    fn publish(&mut self, c: &TorqueCommand) -> Result<(), LinkError> {
        let sample = self
            .command
            .loan_uninit()
            .map_err(|e| link(LinkOp::Publish, loan_cause(e)))?;
        sample
            .write_payload(*c)
            .send()
            .map_err(|e| link(LinkOp::Publish, send_cause(e)))?;
        Ok(())
    }

    fn block(&mut self, timeout_ns: u64) -> Result<(), LinkError> {
        if let Some(w) = &self.wake {
            w.timed_wait(|_| {}, std::time::Duration::from_nanos(timeout_ns))
                .map_err(|e| link(LinkOp::Block, wait_cause(e)))?;
        }
        Ok(())
    }
}
