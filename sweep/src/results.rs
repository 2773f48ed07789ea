//! A sweep's results on disk: `sweep.json` (the grid, the shard, the columns) and
//! `results.csv` (one row per point: its index, its values, its metrics), appended as points
//! finish. A stopped sweep restarted on the same directory skips the points already written;
//! [`merge`] joins shards and reports what is missing or duplicated.
use crate::grid::{Grid, Shard};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// What a results directory holds, besides the rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The grid.
    pub grid: Grid,
    /// The slice of it this directory covers.
    pub shard: Shard,
    /// The metric columns after the parameters.
    pub metrics: Vec<String>,
    /// A free label (the scenario's name).
    pub label: String,
}

impl Manifest {
    /// The CSV header: `index`, the axes' paths, the metrics.
    pub fn header(&self) -> Vec<String> {
        let mut h = vec!["index".to_string()];
        h.extend(self.grid.axes.iter().map(|a| a.path.clone()));
        h.extend(self.metrics.iter().cloned());
        h
    }
}

/// A result row: the point's index and its cells after the index.
pub type Row = (usize, Vec<String>);

/// The open results of a sweep: rows already there, and a writer for new ones.
pub struct Results {
    writer: csv::Writer<std::fs::File>,
    /// Indices already written (a restart skips them).
    pub done: std::collections::BTreeSet<usize>,
    width: usize,
}

fn io<E: std::fmt::Display>(what: &Path) -> impl Fn(E) -> String + '_ {
    move |e| format!("{}: {e}", what.display())
}

/// The rows of `dir/results.csv` whose width is the header's (a row cut short by a kill is
/// dropped: its point runs again).
pub fn read_rows(dir: &Path, width: usize) -> Result<Vec<Row>, String> {
    let path = dir.join("results.csv");
    let mut rows = Vec::new();
    if !path.exists() {
        return Ok(rows);
    }
    let mut r = csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(&path)
        .map_err(io(&path))?;
    for rec in r.records() {
        let Ok(rec) = rec else { continue };
        if rec.len() != width {
            continue;
        }
        let Ok(i) = rec[0].parse::<usize>() else {
            continue;
        };
        rows.push((i, rec.iter().skip(1).map(str::to_string).collect()));
    }
    Ok(rows)
}

/// The complete records of a results file (as they are), without its header.
fn results_rows_raw(path: &Path, width: usize) -> Result<Vec<csv::StringRecord>, String> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let mut r = csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(path)
        .map_err(io(path))?;
    Ok(r.records()
        .filter_map(Result::ok)
        .filter(|rec| rec.len() == width && rec[0].parse::<usize>().is_ok())
        .collect())
}

/// Reads `dir/sweep.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, String> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(io(&path))
}

impl Results {
    /// Opens `dir` for `manifest`: a new directory gets `sweep.json` and a header; an existing
    /// one must hold the same sweep, and its rows count as done.
    ///
    /// # Errors
    /// `dir` holds another sweep (another grid, shard or columns), or cannot be written.
    pub fn open(dir: &Path, manifest: &Manifest) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mpath = dir.join("sweep.json");
        let width = manifest.header().len();
        let csv_path = dir.join("results.csv");
        let mut done = std::collections::BTreeSet::new();
        if mpath.exists() {
            let old = read_manifest(dir)?;
            if &old != manifest {
                return Err(format!(
                    "{}: holds another sweep (another grid, shard or columns); use a new --out",
                    dir.display()
                ));
            }
            for (i, _) in read_rows(dir, width)? {
                done.insert(i);
            }
        } else {
            let json = serde_json::to_string_pretty(manifest).map_err(|e| e.to_string())?;
            std::fs::write(&mpath, json).map_err(io(&mpath))?;
        }
        // The rows already there are rewritten whole (a row cut short by a kill is dropped, so
        // the file stays a clean CSV), through a temporary file and a rename.
        let kept = results_rows_raw(&csv_path, width)?;
        let tmp = dir.join("results.csv.tmp");
        {
            let mut w = csv::Writer::from_path(&tmp).map_err(io(&tmp))?;
            w.write_record(manifest.header()).map_err(io(&tmp))?;
            for r in &kept {
                w.write_record(r).map_err(io(&tmp))?;
            }
            w.flush().map_err(io(&tmp))?;
        }
        std::fs::rename(&tmp, &csv_path).map_err(io(&csv_path))?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(io(&csv_path))?;
        let mut writer = csv::WriterBuilder::new().from_writer(file);
        writer.flush().map_err(io(&csv_path))?;
        Ok(Self {
            writer,
            done,
            width,
        })
    }

    /// Appends one row and flushes it (a kill loses at most the row being written).
    pub fn push(&mut self, index: usize, cells: &[String]) -> Result<(), String> {
        debug_assert_eq!(cells.len() + 1, self.width);
        let mut rec = Vec::with_capacity(cells.len() + 1);
        rec.push(index.to_string());
        rec.extend(cells.iter().cloned());
        self.writer.write_record(&rec).map_err(|e| e.to_string())?;
        self.writer.flush().map_err(|e| e.to_string())?;
        self.done.insert(index);
        Ok(())
    }
}

/// Joins the results of `dirs` (shards of one sweep) into one manifest and rows in index
/// order.
///
/// # Errors
/// Directories of different sweeps, shards missing or given twice, points missing from a
/// shard, or a point given twice.
pub fn merge(dirs: &[&Path]) -> Result<(Manifest, Vec<Row>), String> {
    let first = dirs.first().ok_or("merge: no directories")?;
    let m0 = read_manifest(first)?;
    let count = m0.shard.count;
    let mut shards = vec![None::<&Path>; count];
    let mut rows: BTreeMap<usize, Vec<String>> = BTreeMap::new();
    let width = m0.header().len();
    for d in dirs {
        let m = read_manifest(d)?;
        if m.grid != m0.grid || m.metrics != m0.metrics || m.shard.count != count {
            return Err(format!(
                "merge: {} is another sweep than {} (grid, columns or shard count differ)",
                d.display(),
                first.display()
            ));
        }
        if let Some(other) = shards[m.shard.index] {
            return Err(format!(
                "merge: shard {}/{count} is given twice ({} and {})",
                m.shard.index,
                other.display(),
                d.display()
            ));
        }
        shards[m.shard.index] = Some(d);
        for (i, cells) in read_rows(d, width)? {
            if i >= m0.grid.len() || i % count != m.shard.index {
                return Err(format!(
                    "merge: {} holds point {i}, which is not in its shard",
                    d.display()
                ));
            }
            if rows.insert(i, cells).is_some() {
                return Err(format!(
                    "merge: point {i} is given twice in {}",
                    d.display()
                ));
            }
        }
    }
    let absent: Vec<String> = (0..count)
        .filter(|i| shards[*i].is_none())
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !absent.is_empty() {
        return Err(format!("merge: shards missing: {}", absent.join(", ")));
    }
    let missing: Vec<usize> = (0..m0.grid.len())
        .filter(|i| !rows.contains_key(i))
        .collect();
    if !missing.is_empty() {
        let show: Vec<String> = missing.iter().take(10).map(|i| i.to_string()).collect();
        return Err(format!(
            "merge: {} point(s) missing (not yet run?): {}{}",
            missing.len(),
            show.join(", "),
            if missing.len() > 10 { ", …" } else { "" }
        ));
    }
    let manifest = Manifest {
        shard: Shard::ALL,
        ..m0
    };
    Ok((manifest, rows.into_iter().collect()))
}
