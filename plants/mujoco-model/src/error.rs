//! What is wrong with a MuJoCo plant's configuration or model text, naming the field.
use core::fmt;

/// A field of [`crate::MujocoConfig`] that is wrong (the scenario adds `plant.` before it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// The field.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl ConfigError {
    pub(crate) fn new(field: &'static str, reason: &'static str) -> Self {
        Self { field, reason }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

impl core::error::Error for ConfigError {}

/// The model's text could not be prepared for MuJoCo.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SourceError {
    /// Not well-formed XML.
    Xml(String),
    /// The root element is not the one the format has.
    Root {
        /// `mujoco` or `robot`.
        expected: &'static str,
        /// What it is.
        found: String,
    },
    /// No body (MJCF) or link (URDF) of this name.
    NoBody {
        /// The field that names it (`body`, `base`).
        field: &'static str,
        /// The name.
        name: String,
    },
    /// An MJCF without `<worldbody>`.
    NoWorldBody,
}

impl fmt::Display for SourceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Xml(e) => write!(f, "not well-formed XML: {e}"),
            Self::Root { expected, found } => {
                write!(f, "the root element is <{found}>, not <{expected}>")
            }
            Self::NoBody { name, .. } => write!(f, "the model has no body `{name}`"),
            Self::NoWorldBody => f.write_str("the model has no <worldbody>"),
        }
    }
}

impl core::error::Error for SourceError {}
