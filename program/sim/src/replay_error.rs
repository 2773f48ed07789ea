//! What can stop a replay: each error is one line naming the file, and the line, range or
//! field where there is one.
use armloop_log::LogError;
use armloop_scenario::ScenarioError;
use std::fmt;

/// A replay that could not be made.
#[derive(Debug)]
#[non_exhaustive]
pub enum ReplayError {
    /// The scenario's controller cannot be built.
    Scenario(ScenarioError),
    /// A row of the log does not read.
    Log(LogError),
    /// The log is of an arm of another shape than the scenario's.
    Shape {
        /// The log, or None for rows handed over by a caller.
        path: Option<String>,
        /// Its joints and task dimensions.
        log: (usize, usize),
        /// The scenario's name and its joints and task dimensions.
        scenario: (String, usize, usize),
    },
    /// A tick that repeats or goes back from the row before's (a log edited or spliced).
    Tick {
        /// The log.
        path: String,
        /// The line (the header is line 1).
        line: u64,
        /// The row's tick.
        tick: u64,
        /// The tick of the row before.
        before: u64,
    },
    /// `controller.json` does not read as JSON.
    Json {
        /// The file.
        path: String,
        /// What serde_json said.
        source: serde_json::Error,
    },
    /// A field of `controller.json` is not what armloop writes.
    Field {
        /// The file.
        path: String,
        /// The field.
        field: &'static str,
    },
    /// An `unstepped` range that no controller records.
    Range {
        /// `controller.json`.
        path: String,
        /// What is wrong with it.
        what: RangeError,
    },
    /// A file could not be read.
    Read(armloop_io::read::ReadError),
    /// An output could not be written.
    Write {
        /// The file or directory.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The caller's handler of a tick stopped the replay.
    Each(String),
}

/// An `unstepped` range that no controller records.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RangeError {
    /// Range `i`, `[a, b]`, starts after it ends.
    Inverted(usize, u64, u64),
    /// Range `i`, `[a, b]`, reaches 2^62: beyond any tick a log holds.
    Beyond(usize, u64, u64),
    /// Two ranges overlap.
    Overlap([u64; 2], [u64; 2]),
    /// The ranges cover every tick of the log (its rows).
    Everything(u64),
}

impl fmt::Display for RangeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Inverted(i, a, b) => write!(
                f,
                "`unstepped` range {i}, [{a}, {b}], is inverted (its first tick is after its last)"
            ),
            Self::Beyond(i, a, b) => write!(
                f,
                "`unstepped` range {i}, [{a}, {b}], reaches beyond any tick a log holds (2^62): \
                 it would leave nothing to replay"
            ),
            Self::Overlap(x, y) => write!(
                f,
                "`unstepped` ranges [{}, {}] and [{}, {}] overlap (a controller records each \
                 skipped state once)",
                x[0], x[1], y[0], y[1]
            ),
            Self::Everything(rows) => write!(
                f,
                "its `unstepped` ranges cover every tick of the log ({rows} rows): there is \
                 nothing to replay"
            ),
        }
    }
}

impl std::error::Error for RangeError {}

impl fmt::Display for ReplayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Log(e) => write!(f, "{e}"),
            Self::Shape {
                path,
                log: (n, d),
                scenario: (name, sn, sd),
            } => {
                if let Some(p) = path {
                    write!(f, "{p}: ")?;
                }
                write!(
                    f,
                    "the log is of an arm with {n} joints and {d} task dimensions, the scenario \
                     `{name}` has {sn} and {sd}"
                )
            }
            Self::Tick {
                path,
                line,
                tick,
                before,
            } if tick == before => write!(
                f,
                "{path} line {line}: column `tick`: tick {tick} repeats the row before's (a \
                 log's ticks increase)"
            ),
            Self::Tick {
                path,
                line,
                tick,
                before,
            } => write!(
                f,
                "{path} line {line}: column `tick`: tick {tick} goes back from the row before's \
                 {before} (a log's ticks increase)"
            ),
            Self::Json { path, source } => write!(f, "{path}: {source}"),
            Self::Field { path, field } => {
                write!(f, "{path}: `{field}` is not what armloop writes")
            }
            Self::Range { path, what } => write!(f, "{path}: {what}"),
            Self::Read(e) => write!(f, "{e}"),
            Self::Write { path, source } => write!(f, "{path}: {source}"),
            Self::Each(why) => write!(f, "{why}"),
        }
    }
}

impl std::error::Error for ReplayError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Scenario(e) => Some(e),
            Self::Log(e) => Some(e),
            Self::Json { source, .. } => Some(source),
            Self::Read(e) => Some(e),
            Self::Write { source, .. } => Some(source),
            Self::Range { what, .. } => Some(what),
            _ => None,
        }
    }
}

impl ReplayError {
    /// True when what was handed over is at fault (a log, a scenario, a `controller.json`),
    /// not the system (an output that cannot be written).
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Self::Write { .. })
    }

    pub(crate) fn write(path: &std::path::Path) -> impl Fn(std::io::Error) -> Self + '_ {
        move |source| Self::Write {
            path: path.display().to_string(),
            source,
        }
    }
}

impl From<ScenarioError> for ReplayError {
    fn from(e: ScenarioError) -> Self {
        Self::Scenario(e)
    }
}

impl From<LogError> for ReplayError {
    fn from(e: LogError) -> Self {
        Self::Log(e)
    }
}

impl From<armloop_io::read::ReadError> for ReplayError {
    fn from(e: armloop_io::read::ReadError) -> Self {
        Self::Read(e)
    }
}
