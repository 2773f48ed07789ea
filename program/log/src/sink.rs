//! A run's log written as it goes, in bounded memory.
use crate::{
    write_summary, CsvLog, Log, PlotPoints, Row, SafetyReport, Summarizer, Summary, TrackingBound,
};
use armloop_plant::Status;
use std::path::Path;

/// A run's log written as the run goes: the CSV rows to disk (every `every`-th row), and the
/// summary and the plot's points in bounded memory; [`LogSink::finish`] writes
/// `summary.json` and `error.svg`. A run of any length needs constant memory.
pub struct LogSink {
    dir: std::path::PathBuf,
    name: String,
    csv: CsvLog,
    summary: Summarizer,
    plot: PlotPoints,
    #[cfg_attr(not(feature = "plot"), allow(dead_code))]
    d: usize,
    every: u64,
    seen: u64,
    interrupted: Option<String>,
    not_ok: Option<String>,
    drops: u64,
}

impl LogSink {
    /// Marks the run as stopped early, `why`; the summary says so.
    pub fn interrupted(&mut self, why: String) {
        self.interrupted = Some(why);
    }

    /// Marks the run as not ok for a reason the rows do not show (the host did not hold the
    /// rate); the summary's status says so first.
    pub fn not_ok(&mut self, why: String) {
        self.not_ok = Some(why);
    }

    /// Records that the loop dropped `n` rows before they reached this sink; the summary says
    /// so.
    pub fn dropped(&mut self, n: u64) {
        self.drops = n;
    }

    /// Creates `dir` and `dir/log.csv`.
    pub fn create(dir: &Path, name: &str, n: usize, d: usize, every: u64) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            name: name.to_string(),
            csv: CsvLog::create(&dir.join("log.csv"), n, d)?,
            summary: Summarizer::new(n, d),
            plot: PlotPoints::default(),
            d,
            every: every.max(1),
            seen: 0,
            interrupted: None,
            not_ok: None,
            drops: 0,
        })
    }

    /// Takes one row: into the summary and the plot, and onto disk if it is an `every`-th.
    pub fn push(&mut self, r: &Row) -> std::io::Result<()> {
        self.summary.push(r);
        self.plot.push(r);
        if self.seen % self.every == 0 {
            self.csv.write(r)?;
        }
        self.seen += 1;
        Ok(())
    }

    /// Pushes the rows written so far to the file.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.csv.flush()
    }

    /// Rows taken.
    pub fn rows(&self) -> u64 {
        self.seen
    }

    /// With a tracking bound ([`Summarizer::with_bound`]).
    pub fn with_bound(mut self, bound: TrackingBound) -> Self {
        self.summary = self.summary.with_bound(bound);
        self
    }

    /// Flushes the CSV and writes `summary.json` and `error.svg`.
    pub fn finish(
        mut self,
        status: Status,
        safety: Option<SafetyReport>,
    ) -> std::io::Result<Summary> {
        self.csv.flush()?;
        let mut s = self.summary.finish(&self.name, status, safety);
        s.log_drops = self.drops;
        if let Some(why) = self.not_ok.take() {
            s.status = format!("{why}; {}", s.status);
            s.ok = false;
        }
        if let Some(why) = self.interrupted.take() {
            s.status = format!("interrupted {why}; {}", s.status);
            s.ok = false;
            s.interrupted = Some(why);
        }
        write_summary(&self.dir.join("summary.json"), &s)?;
        #[cfg(feature = "plot")]
        crate::write_plot(
            &self.dir.join("error.svg"),
            &format!("{}: task-space error", self.name),
            self.d,
            &self.plot,
        )?;
        Ok(s)
    }
}

/// Writes the CSV, the summary and the plot of a run into `dir`.
pub fn write_all(dir: &Path, name: &str, run: &Log) -> std::io::Result<Summary> {
    let mut sink = LogSink::create(dir, name, run.n, run.d, 1)?;
    for r in &run.rows {
        sink.push(r)?;
    }
    sink.finish(run.status, run.safety)
}
