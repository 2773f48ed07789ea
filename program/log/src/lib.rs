#![doc = include_str!("../README.md")]

mod csv_log;
mod error;
#[cfg(feature = "plot")]
mod plot;
mod points;
mod report;
mod row;
mod sink;
mod summary;

pub use csv_log::{float_text, log_header, write_csv, CsvLog, LogReader, ESTIMATE_COLUMNS};
pub use error::LogError;
#[cfg(feature = "plot")]
pub use plot::*;
pub use points::{PlotPoint, PlotPoints, PLOT_FLOOR};
pub use report::{write_report, write_summary};
pub use row::*;
pub use sink::{write_all, LogSink};
pub use summary::*;
