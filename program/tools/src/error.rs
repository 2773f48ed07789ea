//! The tools' one error type.
use armloop_scenario::ScenarioError;
use armloop_sim::ReplayError;
use std::path::Path;

/// Why a tool could not do its work.
#[derive(Debug)]
#[non_exhaustive]
pub enum ToolError {
    /// A scenario does not load or build.
    Scenario(ScenarioError),
    /// A named scenario (a file, a case) does not load or build.
    ScenarioIn {
        /// The file or case.
        name: String,
        /// What is wrong.
        error: ScenarioError,
    },
    /// The f32 controller or safety layer refuses its configuration.
    Config(armloop_controller::ConfigError),
    /// The plant diverged.
    Plant(armloop_plant::Divergence),
    /// A recording does not replay.
    Replay(ReplayError),
    /// The sim and its replay disagree.
    Mismatch {
        /// The vector set.
        name: String,
        /// What differs.
        what: String,
    },
    /// A file or directory could not be written.
    Io {
        /// Which.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
}

impl ToolError {
    pub(crate) fn io(path: &Path) -> impl Fn(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

impl std::fmt::Display for ToolError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Scenario(e) => write!(f, "{e}"),
            Self::ScenarioIn { name, error } => write!(f, "{name}: {error}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::Plant(e) => write!(f, "{e}"),
            Self::Replay(e) => write!(f, "{e}"),
            Self::Mismatch { name, what } => write!(f, "{name}: {what}"),
            Self::Io { path, source } => write!(f, "{path}: {source}"),
        }
    }
}

impl std::error::Error for ToolError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Scenario(e) => Some(e),
            Self::ScenarioIn { error, .. } => Some(error),
            Self::Config(e) => Some(e),
            Self::Plant(e) => Some(e),
            Self::Replay(e) => Some(e),
            Self::Io { source, .. } => Some(source),
            Self::Mismatch { .. } => None,
        }
    }
}

impl From<ScenarioError> for ToolError {
    fn from(e: ScenarioError) -> Self {
        Self::Scenario(e)
    }
}

impl From<armloop_controller::ConfigError> for ToolError {
    fn from(e: armloop_controller::ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<armloop_plant::Divergence> for ToolError {
    fn from(e: armloop_plant::Divergence) -> Self {
        Self::Plant(e)
    }
}

impl From<ReplayError> for ToolError {
    fn from(e: ReplayError) -> Self {
        Self::Replay(e)
    }
}

impl From<armloop_log::LogError> for ToolError {
    fn from(e: armloop_log::LogError) -> Self {
        Self::Replay(e.into())
    }
}
