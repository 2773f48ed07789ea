//! Why a loop process stopped before its report: each error is one line.
use std::fmt;

/// Why a plant or controller process, or `armloop run`, failed.
#[derive(Debug)]
#[non_exhaustive]
pub enum ProcError {
    /// The scenario's arms or controller cannot be built.
    Scenario(armloop_scenario::ScenarioError),
    /// The scenario cannot be recorded beside the run.
    Record(armloop_scenario::RecordError),
    /// The loop engine refuses the scenario's rates (`[realtime]`).
    Loop(armloop_rt::plant_loop::ConfigError),
    /// A real-time setting refused under `--strict`.
    Setting(armloop_rt::os::SettingError),
    /// The transport could not be set up.
    Ipc(armloop_ipc::IpcError),
    /// The transport failed during the run.
    Link(armloop_rt::link::LinkError),
    /// The plant runs another arm than the controller.
    Refused(armloop_rt::controller_loop::ArmMismatch),
    /// The start-up allocation pool is in use by another thread.
    Pool(armloop_rt::alloc_count::PoolBusy),
    /// No controller connected to the service in time.
    NoController {
        /// The service.
        service: String,
        /// How long, s.
        waited_s: f64,
    },
    /// A signal stopped the process before the run began.
    Interrupted {
        /// What was waited for.
        before: &'static str,
    },
    /// A file or directory could not be written, or a process not spawned.
    Io {
        /// Which (a path, or what was spawned).
        what: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// An output could not be written safely (a link planted at its name, the lock held).
    Write(armloop_io::out::WriteError),
    /// A report of a process could not be read back.
    Report {
        /// The file.
        path: String,
        /// What is wrong.
        why: String,
    },
    /// A helper thread panicked.
    Panicked(&'static str),
    /// `armloop run` failed: what happened to each process, as `run.json` says it.
    Run {
        /// One line.
        what_happened: String,
    },
}

impl ProcError {
    pub(crate) fn io(what: impl fmt::Display) -> impl FnOnce(std::io::Error) -> Self {
        let what = what.to_string();
        move |source| Self::Io { what, source }
    }
}

impl fmt::Display for ProcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Record(e) => write!(f, "{e}"),
            Self::Loop(e) => write!(f, "realtime: {e}"),
            Self::Setting(e) => write!(f, "{e}"),
            Self::Ipc(e) => write!(f, "{e}"),
            Self::Link(e) => write!(f, "the transport failed: {e}"),
            Self::Refused(e) => write!(f, "{e}"),
            Self::Pool(e) => write!(f, "{e}"),
            Self::NoController { service, waited_s } => write!(
                f,
                "no controller connected to `{service}` within {waited_s} s"
            ),
            Self::Interrupted { before } => write!(f, "interrupted by a signal before {before}"),
            Self::Io { what, source } => write!(f, "{what}: {source}"),
            Self::Write(e) => write!(f, "{e}"),
            Self::Report { path, why } => write!(f, "{path}: {why}"),
            Self::Panicked(what) => write!(f, "the {what} thread panicked"),
            Self::Run { what_happened } => write!(f, "{what_happened}"),
        }
    }
}

impl std::error::Error for ProcError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Scenario(e) => Some(e),
            Self::Record(e) => Some(e),
            Self::Loop(e) => Some(e),
            Self::Setting(e) => Some(e),
            Self::Ipc(e) => Some(e),
            Self::Link(e) => Some(e),
            Self::Refused(e) => Some(e),
            Self::Pool(e) => Some(e),
            Self::Io { source, .. } => Some(source),
            Self::Write(e) => Some(e),
            _ => None,
        }
    }
}

macro_rules! from {
    ($($t:ty => $v:ident),* $(,)?) => {
        $(impl From<$t> for ProcError {
            fn from(e: $t) -> Self {
                Self::$v(e)
            }
        })*
    };
}

from!(
    armloop_scenario::ScenarioError => Scenario,
    armloop_scenario::RecordError => Record,
    armloop_rt::plant_loop::ConfigError => Loop,
    armloop_rt::os::SettingError => Setting,
    armloop_ipc::IpcError => Ipc,
    armloop_rt::link::LinkError => Link,
    armloop_rt::controller_loop::ArmMismatch => Refused,
    armloop_rt::alloc_count::PoolBusy => Pool,
    armloop_io::out::WriteError => Write,
);
