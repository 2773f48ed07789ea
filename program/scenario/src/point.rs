//! A point of a sweep: the base scenario with fields set by their dotted paths (the paths
//! the errors use), parsed and validated like a file.
use crate::{Scenario, ScenarioError};
use armloop_sweep::grid::{Axis, Value};
use std::fmt;
use std::path::{Path, PathBuf};

/// A scenario and how to vary it.
pub struct Base {
    value: toml::Value,
    dir: PathBuf,
    name: String,
}

impl Base {
    /// The scenario `sc`, loaded from a file in `dir` (relative paths resolve there).
    pub fn new(sc: &Scenario, dir: &Path) -> Result<Self, PointError> {
        Ok(Self {
            value: toml::Value::try_from(sc).map_err(PointError::Toml)?,
            dir: dir.to_path_buf(),
            name: sc.name.clone(),
        })
    }

    /// The base scenario's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The scenario at one point: each path set to its value, then parsed and validated as a
    /// scenario file is, so that a bad value gets the file's own one-line error.
    pub fn at(&self, axes: &[Axis], values: &[Value]) -> Result<Scenario, PointError> {
        self.at_as("--grid", axes, values)
    }

    /// [`Base::at`], with errors that name the command-line flag `flag` the paths came from.
    pub fn at_as(
        &self,
        flag: &str,
        axes: &[Axis],
        values: &[Value],
    ) -> Result<Scenario, PointError> {
        let mut v = self.value.clone();
        for (a, x) in axes.iter().zip(values) {
            set(&mut v, &a.path, x).map_err(|Section(section)| PointError::NotASection {
                flag: flag.to_string(),
                path: a.path.clone(),
                value: x.to_string(),
                section,
            })?;
        }
        let text = toml::to_string(&v).map_err(PointError::Toml)?;
        Scenario::parse_in(&text, &self.dir).map_err(|error| PointError::Invalid {
            at: axes
                .iter()
                .zip(values)
                .map(|(a, x)| format!("{}={x}", a.path))
                .collect::<Vec<_>>()
                .join(" "),
            error,
        })
    }
}

/// Sets the dotted `path` of `root` to `x`, creating tables on the way (a section the file
/// left out); an integer where the file had one. The error is the section on the way that is
/// a value, not a table.
fn set(root: &mut toml::Value, path: &str, x: &Value) -> Result<(), Section> {
    let parts: Vec<&str> = path.split('.').collect();
    let mut at = root;
    for (i, p) in parts.iter().enumerate() {
        let table = at
            .as_table_mut()
            .ok_or_else(|| Section(parts[..i].join(".")))?;
        if i + 1 == parts.len() {
            let new = match x {
                Value::Text(s) => toml::Value::String(s.clone()),
                Value::Num(n) => match table.get(*p) {
                    Some(toml::Value::Integer(_)) if n.fract() == 0.0 && n.abs() < 9e15 => {
                        toml::Value::Integer(*n as i64)
                    }
                    _ => toml::Value::Float(*n),
                },
            };
            table.insert(p.to_string(), new);
            return Ok(());
        }
        at = table
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::map::Map::new()));
    }
    Ok(())
}

/// The part of a dotted path that is a value, not a section.
struct Section(String);

/// A point of a grid that is not a scenario.
#[derive(Debug)]
#[non_exhaustive]
pub enum PointError {
    /// The base scenario, or the point, does not serialise as TOML.
    Toml(toml::ser::Error),
    /// A path runs through a value as if it were a section.
    NotASection {
        /// The flag that gave the path (`--grid`, `--set`).
        flag: String,
        /// The dotted path.
        path: String,
        /// The value to set.
        value: String,
        /// The part of the path that is a value.
        section: String,
    },
    /// The scenario at the point does not validate.
    Invalid {
        /// The point: `path=value` for each axis.
        at: String,
        /// What is wrong with it.
        error: ScenarioError,
    },
}

impl fmt::Display for PointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Toml(e) => write!(f, "{e}"),
            Self::NotASection {
                flag,
                path,
                value,
                section,
            } => write!(f, "{flag} {path}={value}: `{section}` is not a section"),
            Self::Invalid { at, error } => write!(f, "at {at}: {error}"),
        }
    }
}

impl std::error::Error for PointError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Toml(e) => Some(e),
            Self::Invalid { error, .. } => Some(error),
            Self::NotASection { .. } => None,
        }
    }
}
