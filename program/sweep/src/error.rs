//! What can go wrong in a sweep, typed: each error is one line naming what is wrong, and
//! [`Error::is_bad_input`] tells bad input (exit code 2: a bad flag, grid, point, results
//! file or shard) from a failure (exit code 1: a disk that cannot be written, a point that
//! cannot run).
use crate::grid::GridError;
use armloop_io::out::WriteError;
use armloop_io::read::ReadError;
use std::fmt;
use std::path::{Path, PathBuf};

/// A cell as an escaped, quoted string of at most 40 characters: one line whatever it holds.
pub(crate) fn quoted(s: &str) -> String {
    let cut: String = s.chars().take(40).collect();
    if cut.len() < s.len() {
        format!("{cut:?}…")
    } else {
        format!("{cut:?}")
    }
}

/// A path for a one-line message: escaped as `armloop-io` escapes it (a newline in a name
/// cannot split the line).
fn shown(p: &Path) -> String {
    p.display().to_string().escape_debug().to_string()
}

/// Why a sweep, a resume or a merge failed.
#[derive(Debug)]
pub enum Error {
    /// A bad grid or shard.
    Grid(GridError),
    /// `--threads` above the bound.
    Threads {
        /// Threads asked for.
        asked: usize,
        /// The most allowed (`MAX_THREADS_PER_CPU` of the runner × `cpus`).
        max: usize,
        /// CPUs available.
        cpus: usize,
    },
    /// A point's scenario is refused (a bad path or value): the scenario's own one-line
    /// error.
    Scenario(Box<dyn std::error::Error + Send + Sync>),
    /// A file that cannot be read as what it should be (not a regular file, too large, not
    /// text).
    Read(ReadError),
    /// A `sweep.json` that is not a sweep's.
    Manifest {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// A row (or the header) of a `results.csv` that is not what a sweep writes.
    Row(RowError),
    /// The output directory holds another sweep.
    AnotherSweep {
        /// The directory.
        dir: PathBuf,
    },
    /// Shards that do not join into one sweep.
    Merge(MergeError),
    /// A file that cannot be written (or a directory another run holds).
    Write(WriteError),
    /// A point that cannot run, or whose metric its column refuses.
    Point(Box<dyn std::error::Error + Send + Sync>),
    /// A report that cannot be made or written (`summary.json`, `map.svg`).
    Report {
        /// What (`summary.json`, `map.svg`).
        what: String,
        /// Why.
        why: String,
    },
    /// The thread pool cannot be built.
    Pool(rayon::ThreadPoolBuildError),
}

impl Error {
    /// Whether this is bad input (a flag, grid, point, results file or shard: exit code 2)
    /// rather than a failure to write or to run (exit code 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Grid(_)
            | Error::Threads { .. }
            | Error::Scenario(_)
            | Error::Read(_)
            | Error::Manifest { .. }
            | Error::Row(_)
            | Error::AnotherSweep { .. }
            | Error::Merge(_) => true,
            Error::Write(_) | Error::Point(_) | Error::Report { .. } | Error::Pool(_) => false,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Grid(e) => write!(f, "{e}"),
            Error::Threads { asked, max, cpus } => write!(
                f,
                "--threads {asked}: at most {max} ({} per CPU, {cpus} CPUs here)",
                max / (*cpus).max(1)
            ),
            Error::Scenario(e) | Error::Point(e) => write!(f, "{e}"),
            Error::Read(e) => write!(f, "{e}"),
            Error::Manifest { path, why } => write!(f, "{}: {why}", shown(path)),
            Error::Row(e) => write!(f, "{e}"),
            Error::AnotherSweep { dir } => write!(
                f,
                "{}: holds another sweep (another grid, shard or columns); use a new --out",
                shown(dir)
            ),
            Error::Merge(e) => write!(f, "{e}"),
            Error::Write(e) => write!(f, "{e}"),
            Error::Report { what, why } => write!(f, "{what}: {why}"),
            Error::Pool(e) => write!(f, "the thread pool: {e}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Grid(e) => Some(e),
            Error::Read(e) => Some(e),
            Error::Write(e) => Some(e),
            Error::Row(e) => Some(e),
            Error::Merge(e) => Some(e),
            _ => None,
        }
    }
}

impl From<GridError> for Error {
    fn from(e: GridError) -> Self {
        Error::Grid(e)
    }
}

impl From<ReadError> for Error {
    fn from(e: ReadError) -> Self {
        Error::Read(e)
    }
}

impl From<WriteError> for Error {
    fn from(e: WriteError) -> Self {
        Error::Write(e)
    }
}

impl From<RowError> for Error {
    fn from(e: RowError) -> Self {
        Error::Row(e)
    }
}

impl From<MergeError> for Error {
    fn from(e: MergeError) -> Self {
        Error::Merge(e)
    }
}

/// A row of a `results.csv` that is refused: the file, its line, the column, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RowError {
    /// The file.
    pub path: PathBuf,
    /// The line (1: the header); None where the CSV reader could not say.
    pub line: Option<u64>,
    /// The column, by its header name (None: the row as a whole, e.g. its field count).
    pub column: Option<String>,
    /// What is wrong.
    pub why: String,
}

impl fmt::Display for RowError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", shown(&self.path))?;
        if let Some(l) = self.line {
            write!(f, " line {l}")?;
        }
        if let Some(c) = &self.column {
            write!(f, ": column `{c}`")?;
        }
        write!(f, ": {}", self.why)
    }
}

impl std::error::Error for RowError {}

/// Why shards do not join into one sweep.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MergeError {
    /// No directory given.
    NoDirectories,
    /// A directory of another sweep than the first.
    AnotherSweep {
        /// The directory.
        dir: PathBuf,
        /// The first directory.
        first: PathBuf,
    },
    /// A shard given twice.
    ShardTwice {
        /// I.
        index: usize,
        /// N.
        count: usize,
        /// The first directory holding it.
        first: PathBuf,
        /// The second.
        second: PathBuf,
    },
    /// A point in two directories.
    PointTwice {
        /// The point.
        point: usize,
        /// The directory where it is seen the second time.
        dir: PathBuf,
    },
    /// Shards not given.
    ShardsMissing {
        /// N.
        count: usize,
        /// How many are missing.
        missing: usize,
        /// The first few (at most 10).
        first: Vec<usize>,
    },
    /// Points not in any shard's results.
    PointsMissing {
        /// How many.
        missing: usize,
        /// The first few (at most 10).
        first: Vec<usize>,
    },
}

fn list(first: &[String], total: usize) -> String {
    format!(
        "{}{}",
        first.join(", "),
        if total > first.len() { ", …" } else { "" }
    )
}

impl fmt::Display for MergeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MergeError::NoDirectories => f.write_str("merge: no directories"),
            MergeError::AnotherSweep { dir, first } => write!(
                f,
                "merge: {} is another sweep than {} (grid, columns or shard count differ)",
                shown(dir),
                shown(first)
            ),
            MergeError::ShardTwice {
                index,
                count,
                first,
                second,
            } => write!(
                f,
                "merge: shard {index}/{count} is given twice ({} and {})",
                shown(first),
                shown(second)
            ),
            MergeError::PointTwice { point, dir } => {
                write!(f, "merge: point {point} is given twice in {}", shown(dir))
            }
            MergeError::ShardsMissing {
                count,
                missing,
                first,
            } => {
                let shown: Vec<String> = first.iter().map(|i| format!("{i}/{count}")).collect();
                write!(f, "merge: shards missing: {}", list(&shown, *missing))
            }
            MergeError::PointsMissing { missing, first } => {
                let shown: Vec<String> = first.iter().map(|i| i.to_string()).collect();
                write!(
                    f,
                    "merge: {missing} point(s) missing (not yet run?): {}",
                    list(&shown, *missing)
                )
            }
        }
    }
}

impl std::error::Error for MergeError {}

/// Why a metric cell is refused ([`crate::results::Cell::check`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CellError {
    /// Not a finite number (NaN, an infinity, text).
    NotFinite {
        /// The cell.
        cell: String,
        /// Whether the column allows it empty.
        empty_ok: bool,
    },
    /// Not one of the column's words.
    NotOneOf {
        /// The cell.
        cell: String,
        /// The words.
        words: &'static [&'static str],
    },
}

impl fmt::Display for CellError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CellError::NotFinite { cell, empty_ok } => write!(
                f,
                "{} is not a finite number{}",
                quoted(cell),
                if *empty_ok { " (nor empty)" } else { "" }
            ),
            CellError::NotOneOf { cell, words } => {
                write!(f, "{} is not one of {}", quoted(cell), words.join(", "))
            }
        }
    }
}

impl std::error::Error for CellError {}
