//! Reading a scenario: TOML to the schema, every field checked, then the arms built once to
//! check what only the built value shows. The schema ([`crate::schema`]) knows nothing of
//! the build ([`crate::build`]); this file joins the two.
use crate::schema::err;
use crate::{Scenario, ScenarioError};
use std::fmt;
use std::path::Path;

impl Scenario {
    /// Reads and validates a scenario file; relative paths in it are resolved against its
    /// directory.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        // A regular file of at most 1 MiB: a FIFO or a device is refused, never waited on.
        let text = armloop_io::read::read_text(path, armloop_io::read::SCENARIO)
            .map_err(|e| err("", e.reason()))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::parse_in(&text, &dir)
    }

    /// The scenario as a file that stands on its own wherever it is put: its TOML, with the
    /// URDF path made absolute. Runs write it beside their log (`scenario.toml`), for replay.
    pub fn recorded(&self) -> Result<String, RecordError> {
        let mut sc = self.clone();
        if let Some(p) = &sc.arm.path {
            let full = self.dir.join(p);
            sc.arm.path = Some(std::fs::canonicalize(&full).unwrap_or(full));
        }
        if let Some(p) = &sc.plant.model {
            let full = self.dir.join(p);
            sc.plant.model = Some(std::fs::canonicalize(&full).unwrap_or(full));
        }
        let text = toml::to_string(&sc).map_err(RecordError::Toml)?;
        Ok(format!(
            "# The scenario this run ran, written by armloop (`armloop replay` reads it).\n{text}"
        ))
    }

    /// Writes [`Scenario::recorded`] to `dir/scenario.toml`.
    pub fn write_recorded(&self, dir: &Path) -> Result<(), RecordError> {
        let path = dir.join("scenario.toml");
        Ok(armloop_io::out::write_atomic(
            &path,
            self.recorded()?.as_bytes(),
        )?)
    }

    /// Parses and validates scenario text, with relative paths resolved against the current
    /// directory.
    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        Self::parse_in(text, Path::new(""))
    }

    /// Parses and validates scenario text, with relative paths resolved against `dir`.
    pub fn parse_in(text: &str, dir: &Path) -> Result<Self, ScenarioError> {
        let value: toml::Value = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let at = e
                .span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].lines().count().max(1);
                    format!(" (line {line})")
                })
                .unwrap_or_default();
            err("", format!("invalid TOML{at}: {msg}"))
        })?;
        let mut sc: Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner().to_string();
            err(
                if path == "." { "" } else { &path },
                inner.lines().next().unwrap_or("").trim().to_string(),
            )
        })?;
        sc.dir = dir.to_path_buf();
        sc.load_urdf()?;
        sc.load_plant()?;
        sc.validate()?;
        Ok(sc)
    }

    /// Checks the scenario: every field against its rule first, then what only the built
    /// value shows (the arms are built for its shape, the start is solved and within the
    /// limits, the controller's configuration is accepted). The first failure names its
    /// field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.validate_fields()?;
        self.mujoco()?;
        crate::build::check(self)
    }
}

/// A scenario that could not be recorded beside its run.
#[derive(Debug)]
#[non_exhaustive]
pub enum RecordError {
    /// The scenario does not serialise as TOML.
    Toml(toml::ser::Error),
    /// `scenario.toml` could not be written.
    Write(armloop_io::out::WriteError),
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Toml(e) => write!(f, "scenario.toml: {e}"),
            Self::Write(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RecordError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Toml(e) => Some(e),
            Self::Write(e) => Some(e),
        }
    }
}

impl From<armloop_io::out::WriteError> for RecordError {
    fn from(e: armloop_io::out::WriteError) -> Self {
        Self::Write(e)
    }
}
