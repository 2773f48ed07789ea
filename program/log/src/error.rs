//! What can be wrong with a log read back: each error is one line naming the file, and the
//! line and column where there is one.
use std::fmt;

/// A `log.csv` that cannot be read back.
#[derive(Debug)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be opened as a regular file of bounded size.
    Open(armloop_io::read::ReadError),
    /// The CSV layer failed (an I/O error, a record over the line cap, bad UTF-8).
    Csv {
        /// The file.
        path: String,
        /// What csv said.
        source: csv::Error,
    },
    /// The header has no `q1…` or no `x1…` columns.
    NotALog {
        /// The file.
        path: String,
    },
    /// A column armloop writes is missing.
    MissingColumn {
        /// The file.
        path: String,
        /// The column.
        column: String,
    },
    /// The columns are all there, in another order.
    ColumnOrder {
        /// The file.
        path: String,
    },
    /// A record has another number of fields than the header.
    FieldCount {
        /// The file.
        path: String,
        /// The line (the header is line 1).
        line: u64,
        /// Fields in the record.
        fields: usize,
        /// Fields in the header.
        header: usize,
    },
    /// A field does not parse as what its column holds.
    Field {
        /// The file.
        path: String,
        /// The line (the header is line 1).
        line: u64,
        /// The column.
        column: String,
        /// The field, at most 40 characters of it.
        value: String,
        /// What it should be ("a number", "0 or 1", …).
        want: &'static str,
    },
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Open(e) => write!(f, "{e}"),
            Self::Csv { path, source } => write!(f, "{path}: {source}"),
            Self::NotALog { path } => {
                write!(f, "{path}: not an armloop log (no columns q1… and x1…)")
            }
            Self::MissingColumn { path, column } => write!(
                f,
                "{path}: no column `{column}`: the log was written by another armloop \
                 version; record it again"
            ),
            Self::ColumnOrder { path } => {
                write!(
                    f,
                    "{path}: the columns are not in the order armloop writes them"
                )
            }
            Self::FieldCount {
                path,
                line,
                fields,
                header,
            } => write!(
                f,
                "{path} line {line}: {fields} fields, the header has {header}"
            ),
            Self::Field {
                path,
                line,
                column,
                value,
                want,
            } => write!(
                f,
                "{path} line {line}: column `{column}`: {value:?} is not {want}"
            ),
        }
    }
}

impl std::error::Error for LogError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Open(e) => Some(e),
            Self::Csv { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl From<armloop_io::read::ReadError> for LogError {
    fn from(e: armloop_io::read::ReadError) -> Self {
        Self::Open(e)
    }
}
