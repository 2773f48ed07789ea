//! Why a MuJoCo plant could not be made. Construction is not the real-time path: MuJoCo's own
//! messages are kept whole. A running plant reports [`armloop_plant::Divergence`] (`Copy`).
use armloop_mujoco_model::{ConfigError, SourceError};
use core::fmt;

/// Why a MuJoCo plant could not be made.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum MujocoError {
    /// A field of the configuration.
    Config(ConfigError),
    /// The model's text.
    Source(SourceError),
    /// MuJoCo refused the model (its message).
    Compile(String),
    /// A joint the chain needs is not in the model, or not a hinge or slide.
    Joint {
        /// The joint.
        name: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// The model has degrees of freedom the chain does not (after welding).
    Dofs {
        /// The model's.
        model: usize,
        /// The chain's.
        chain: usize,
    },
}

impl fmt::Display for MujocoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Config(e) => f.write_str(e.reason),
            Self::Source(e) => write!(f, "{e}"),
            Self::Compile(m) => write!(f, "MuJoCo refused the model: {m}"),
            Self::Joint { name, reason } => write!(f, "`{name}` {reason}"),
            Self::Dofs { model, chain } => write!(
                f,
                "the model has {model} degrees of freedom after welding, the chain {chain}"
            ),
        }
    }
}

impl core::error::Error for MujocoError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Config(e) => Some(e),
            Self::Source(e) => Some(e),
            _ => None,
        }
    }
}

impl From<ConfigError> for MujocoError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<SourceError> for MujocoError {
    fn from(e: SourceError) -> Self {
        Self::Source(e)
    }
}

impl MujocoError {
    /// The configuration field the error is about (`model`, `joints`, `timestep`, …).
    pub fn field(&self) -> &'static str {
        match self {
            Self::Config(e) => e.field,
            Self::Source(SourceError::NoBody { field, .. }) => field,
            Self::Source(_) | Self::Compile(_) => "model",
            Self::Joint { .. } | Self::Dofs { .. } => "joints",
        }
    }
}
