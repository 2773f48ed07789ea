//! A sweep's results on disk: `sweep.json` (the grid, the shard, the columns) and
//! `results.csv` (one row per point: its index, its values, its metrics), appended as points
//! finish. A stopped sweep restarted on the same directory skips the points already written;
//! [`merge`] joins shards and reports what is missing or duplicated.
//!
//! Both files are read as a hostile user may hand them over: as regular files of bounded
//! size (`armloop-io`), and every row checked before it counts: its field count, its index
//! (in the grid and in the shard, once), its values (the grid's at that index) and its
//! metrics (each as its [`Metric`] says: a finite number, or one of a set of words). A bad
//! row is one line naming the file, the line and the column. The one row forgiven is a last
//! line without its newline: a write cut short by a kill, dropped (its point runs again).
//!
//! What is written cannot be redirected by a link planted in the directory: `sweep.json`
//! through [`armloop_io::out::write_atomic`], `results.csv` rewritten into a file created
//! afresh ([`armloop_io::out::create_new`]) and renamed over the old one, then appended to
//! through that same open file.
use crate::error::{quoted, CellError, Error, MergeError, RowError};
use crate::grid::{Grid, Shard, Value, MAX_POINTS};
use armloop_io::out::{self, WriteError, WriteErrorKind};
use armloop_io::read::{self, ReadError, ReadErrorKind};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{self, Read};
use std::path::{Path, PathBuf};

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

/// What the cells of a metric column hold, for checking the rows read back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cell {
    /// A finite number.
    Number,
    /// A finite number, or empty (none).
    OptionalNumber,
    /// One of these words.
    OneOf(&'static [&'static str]),
}

impl Cell {
    /// Checks one cell.
    ///
    /// # Errors
    /// What the cell is not, naming it.
    pub fn check(&self, s: &str) -> Result<(), CellError> {
        let finite = s.parse::<f64>().is_ok_and(f64::is_finite);
        match self {
            Cell::Number | Cell::OptionalNumber if finite => Ok(()),
            Cell::OptionalNumber if s.is_empty() => Ok(()),
            Cell::Number | Cell::OptionalNumber => Err(CellError::NotFinite {
                cell: s.to_string(),
                empty_ok: *self == Cell::OptionalNumber,
            }),
            Cell::OneOf(words) if words.contains(&s) => Ok(()),
            Cell::OneOf(words) => Err(CellError::NotOneOf {
                cell: s.to_string(),
                words,
            }),
        }
    }
}

/// A metric column: its name in the header and what its cells hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Metric {
    /// The column's name.
    pub name: &'static str,
    /// What its cells hold.
    pub cell: Cell,
}

/// A result row: the point's index and its cells after the index.
pub type Row = (usize, Vec<String>);

/// The open results of a sweep: rows already there, and a writer for new ones.
pub struct Results {
    writer: csv::Writer<std::fs::File>,
    path: PathBuf,
    schema: Vec<Metric>,
    /// Indices already written (a restart skips them).
    pub done: BTreeSet<usize>,
    width: usize,
}

fn write_error(path: &Path, e: io::Error) -> Error {
    Error::Write(WriteError {
        path: path.to_path_buf(),
        kind: WriteErrorKind::Io(e),
    })
}

fn read_error(path: &Path, e: io::Error) -> Error {
    Error::Read(ReadError {
        path: path.to_path_buf(),
        kind: ReadErrorKind::Io(e),
    })
}

/// Checks that the metric columns of `manifest` are those of `schema`.
fn check_schema(manifest: &Manifest, schema: &[Metric], path: &Path) -> Result<(), Error> {
    if manifest.metrics.len() != schema.len()
        || manifest
            .metrics
            .iter()
            .zip(schema)
            .any(|(a, m)| a != m.name)
    {
        let names: Vec<&str> = schema.iter().map(|m| m.name).collect();
        return Err(Error::Manifest {
            path: path.to_path_buf(),
            why: format!(
                "its metric columns are not this sweep's ({})",
                names.join(", ")
            ),
        });
    }
    Ok(())
}

/// Reads `dir/sweep.json`: a regular file of bounded size, a manifest whose grid is valid
/// (no path twice, at most [`MAX_POINTS`] points) and whose shard is I/N with I < N ≤
/// [`MAX_POINTS`].
///
/// # Errors
/// The file cannot be read, is not a manifest, or its grid or shard is not valid.
pub fn read_manifest(dir: &Path) -> Result<Manifest, Error> {
    let path = dir.join("sweep.json");
    let text = read::read_text(&path, read::JSON)?;
    let bad = |why: String| Error::Manifest {
        path: path.clone(),
        why,
    };
    let m: Manifest =
        serde_json::from_str(&text).map_err(|e| bad(format!("not a sweep's manifest: {e}")))?;
    m.grid
        .validate()
        .map_err(|e| bad(format!("its grid: {}", e.0)))?;
    let Shard { index, count } = m.shard;
    if count == 0 || count > MAX_POINTS || index >= count {
        return Err(bad(format!(
            "its shard {index}/{count} is not I/N with I < N <= {MAX_POINTS}"
        )));
    }
    Ok(m)
}

/// A reader that remembers the last byte it read: whether a file ends with a newline.
struct LastByte<R> {
    inner: R,
    last: Option<u8>,
}

impl<R: Read> Read for LastByte<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        if n > 0 {
            self.last = Some(buf[n - 1]);
        }
        Ok(n)
    }
}

/// Checks the records of one results file, in order.
struct Checker<'a> {
    path: &'a Path,
    manifest: &'a Manifest,
    schema: &'a [Metric],
    header: Vec<String>,
    header_seen: bool,
    points: usize,
    /// Each point's line.
    lines: HashMap<usize, u64>,
    rows: Vec<Row>,
}

impl<'a> Checker<'a> {
    fn new(path: &'a Path, manifest: &'a Manifest, schema: &'a [Metric]) -> Self {
        Self {
            path,
            manifest,
            schema,
            header: manifest.header(),
            header_seen: false,
            points: manifest.grid.len(),
            lines: HashMap::new(),
            rows: Vec::new(),
        }
    }

    fn take(&mut self, rec: Result<csv::StringRecord, csv::Error>) -> Result<(), Error> {
        let path = self.path;
        let rec = rec.map_err(|e| RowError {
            path: path.to_path_buf(),
            line: e.position().map(|p| p.line()),
            column: None,
            why: e.to_string(),
        })?;
        let line = rec.position().map(|p| p.line());
        let err = |column: Option<&str>, why: String| {
            Error::Row(RowError {
                path: path.to_path_buf(),
                line,
                column: column.map(String::from),
                why,
            })
        };
        if !self.header_seen {
            self.header_seen = true;
            if rec.iter().ne(self.header.iter().map(String::as_str)) {
                return Err(err(
                    None,
                    "the header is not this sweep's columns (index, its axes, its metrics)".into(),
                ));
            }
            return Ok(());
        }
        if rec.len() != self.header.len() {
            return Err(err(
                None,
                format!("{} fields, the header has {}", rec.len(), self.header.len()),
            ));
        }
        let index = &rec[0];
        let i: usize = index.parse().map_err(|_| {
            err(
                Some("index"),
                format!("{} is not a point index", quoted(index)),
            )
        })?;
        if i >= self.points {
            return Err(err(
                Some("index"),
                format!("point {i} is not in the grid of {} points", self.points),
            ));
        }
        let Shard { index: si, count } = self.manifest.shard;
        if i % count != si {
            return Err(err(
                Some("index"),
                format!("point {i} is not in the directory's shard {si}/{count}"),
            ));
        }
        if let Some(first) = self.lines.insert(i, line.unwrap_or(0)) {
            return Err(err(
                Some("index"),
                format!("point {i} is given twice (first at line {first})"),
            ));
        }
        let axes = &self.manifest.grid.axes;
        for (j, (axis, v)) in axes.iter().zip(self.manifest.grid.point(i)).enumerate() {
            let cell = &rec[1 + j];
            let on = match &v {
                Value::Num(x) => cell.parse::<f64>().is_ok_and(|y| y == *x),
                Value::Text(t) => cell == t,
            };
            if !on {
                return Err(err(
                    Some(axis.path.as_str()),
                    format!(
                        "{} is not the grid's value at point {i} ({v})",
                        quoted(cell)
                    ),
                ));
            }
        }
        for (m, cell) in self.schema.iter().zip(rec.iter().skip(1 + axes.len())) {
            m.cell
                .check(cell)
                .map_err(|e| err(Some(m.name), e.to_string()))?;
        }
        self.rows
            .push((i, rec.iter().skip(1).map(str::to_string).collect()));
        Ok(())
    }
}

/// The rows of the results file at `path` (none if there is no file), each checked against
/// `manifest` and `schema`, in index order. A last line without its newline is a write cut
/// short by a kill: dropped, its point runs again.
fn read_checked(path: &Path, manifest: &Manifest, schema: &[Metric]) -> Result<Vec<Row>, Error> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(read_error(path, e)),
        Ok(_) => {}
    }
    let mut input = LastByte {
        inner: read::open_csv(path, read::RESULTS_CSV)?,
        last: None,
    };
    let mut checker = Checker::new(path, manifest, schema);
    let mut pending = None;
    {
        let records = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(&mut input)
            .into_records();
        for rec in records {
            // A file that cannot be read (a line over the cap) is an error wherever it is.
            let rec = match rec {
                Err(e) if e.is_io_error() => return Err(read_error(path, e.into())),
                rec => rec,
            };
            if let Some(p) = pending.replace(rec) {
                checker.take(p)?;
            }
        }
    }
    if let Some(p) = pending {
        if input.last == Some(b'\n') {
            checker.take(p)?;
        }
    }
    let mut rows = checker.rows;
    rows.sort_by_key(|r| r.0);
    Ok(rows)
}

/// The rows of `dir/results.csv`, each checked against `manifest` and `schema` (see the
/// module's documentation), in index order.
///
/// # Errors
/// The file cannot be read, or a row (or the header) is not what this sweep writes.
pub fn read_rows(dir: &Path, manifest: &Manifest, schema: &[Metric]) -> Result<Vec<Row>, Error> {
    check_schema(manifest, schema, &dir.join("sweep.json"))?;
    read_checked(&dir.join("results.csv"), manifest, schema)
}

impl Results {
    /// Opens `dir` for `manifest`, whose metric columns are `schema`'s: a new directory gets
    /// `sweep.json` and a header; an existing one must hold the same sweep, and its rows,
    /// each checked, count as done.
    ///
    /// # Errors
    /// `dir` holds another sweep (another grid, shard or columns), a file in it cannot be
    /// read or holds a bad row, a link is planted at `results.csv`, or it cannot be written.
    pub fn open(dir: &Path, manifest: &Manifest, schema: &[Metric]) -> Result<Self, Error> {
        let mpath = dir.join("sweep.json");
        check_schema(manifest, schema, &mpath)?;
        std::fs::create_dir_all(dir).map_err(|e| write_error(dir, e))?;
        let width = manifest.header().len();
        let csv_path = dir.join("results.csv");
        if std::fs::symlink_metadata(&csv_path).is_ok_and(|m| m.file_type().is_symlink()) {
            return Err(Error::Write(WriteError {
                path: csv_path,
                kind: WriteErrorKind::Symlink,
            }));
        }
        let existing = match std::fs::symlink_metadata(&mpath) {
            Ok(_) => Some(read_manifest(dir)?),
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(e) => return Err(read_error(&mpath, e)),
        };
        if existing.as_ref().is_some_and(|old| old != manifest) {
            return Err(Error::AnotherSweep {
                dir: dir.to_path_buf(),
            });
        }
        let kept = read_checked(&csv_path, manifest, schema)?;
        if existing.is_none() {
            let json = serde_json::to_string_pretty(manifest).map_err(|e| Error::Report {
                what: mpath.display().to_string(),
                why: e.to_string(),
            })?;
            out::write_atomic(&mpath, json.as_bytes())?;
        }
        // The rows already there are rewritten whole (a row cut short by a kill is dropped, so
        // the file stays a clean CSV) into a file created afresh, renamed over the old one,
        // and appended to through the same open file (never reopened by its name).
        let tmp = dir.join("results.csv.tmp");
        let file = out::create_new(&tmp)?;
        let rewrite = || -> io::Result<std::fs::File> {
            let mut w = csv::Writer::from_writer(file);
            w.write_record(manifest.header())?;
            for (i, cells) in &kept {
                w.write_record(std::iter::once(i.to_string()).chain(cells.iter().cloned()))?;
            }
            w.flush()?;
            w.into_inner()
                .map_err(|e| io::Error::new(e.error().kind(), e.error().to_string()))
        };
        let file = match rewrite() {
            Ok(f) => f,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(write_error(&tmp, e));
            }
        };
        if let Err(e) = std::fs::rename(&tmp, &csv_path) {
            let _ = std::fs::remove_file(&tmp);
            return Err(write_error(&csv_path, e));
        }
        Ok(Self {
            writer: csv::WriterBuilder::new().from_writer(file),
            path: csv_path,
            schema: schema.to_vec(),
            done: kept.iter().map(|r| r.0).collect(),
            width,
        })
    }

    /// Appends one row (`cells`: the values, then the metrics) and flushes it (a kill loses
    /// at most the row being written). A metric its column refuses is not written: a resume
    /// would refuse the row.
    ///
    /// # Errors
    /// A metric its column refuses, or the file cannot be written.
    pub fn push(&mut self, index: usize, cells: &[String]) -> Result<(), Error> {
        debug_assert_eq!(cells.len() + 1, self.width);
        let metrics = &cells[cells.len().saturating_sub(self.schema.len())..];
        for (m, cell) in self.schema.iter().zip(metrics) {
            m.cell
                .check(cell)
                .map_err(|e| Error::Point(format!("point {index}: `{}`: {e}", m.name).into()))?;
        }
        let rec = std::iter::once(index.to_string()).chain(cells.iter().cloned());
        self.writer
            .write_record(rec)
            .map_err(|e| write_error(&self.path, e.into()))?;
        self.writer
            .flush()
            .map_err(|e| write_error(&self.path, e))?;
        self.done.insert(index);
        Ok(())
    }
}

/// Joins the results of `dirs` (shards of one sweep, whose metric columns are `schema`'s)
/// into one manifest and rows in index order; every row of every shard is checked as a
/// resume checks it.
///
/// # Errors
/// A file that cannot be read, a bad row (named by file, line and column), directories of
/// different sweeps, shards missing or given twice, or points missing.
pub fn merge(dirs: &[&Path], schema: &[Metric]) -> Result<(Manifest, Vec<Row>), Error> {
    let first = dirs.first().ok_or(MergeError::NoDirectories)?;
    let m0 = read_manifest(first)?;
    check_schema(&m0, schema, &first.join("sweep.json"))?;
    let count = m0.shard.count;
    let mut shards: BTreeMap<usize, &Path> = BTreeMap::new();
    let mut rows: BTreeMap<usize, Vec<String>> = BTreeMap::new();
    for d in dirs {
        let m = read_manifest(d)?;
        if m.grid != m0.grid || m.metrics != m0.metrics || m.shard.count != count {
            return Err(MergeError::AnotherSweep {
                dir: d.to_path_buf(),
                first: first.to_path_buf(),
            }
            .into());
        }
        if let Some(other) = shards.get(&m.shard.index) {
            return Err(MergeError::ShardTwice {
                index: m.shard.index,
                count,
                first: other.to_path_buf(),
                second: d.to_path_buf(),
            }
            .into());
        }
        shards.insert(m.shard.index, *d);
        for (i, cells) in read_checked(&d.join("results.csv"), &m, schema)? {
            if rows.insert(i, cells).is_some() {
                return Err(MergeError::PointTwice {
                    point: i,
                    dir: d.to_path_buf(),
                }
                .into());
            }
        }
    }
    let absent: Vec<usize> = (0..count).filter(|i| !shards.contains_key(i)).collect();
    if !absent.is_empty() {
        return Err(MergeError::ShardsMissing {
            count,
            missing: absent.len(),
            first: absent.into_iter().take(10).collect(),
        }
        .into());
    }
    let missing: Vec<usize> = (0..m0.grid.len())
        .filter(|i| !rows.contains_key(i))
        .collect();
    if !missing.is_empty() {
        return Err(MergeError::PointsMissing {
            missing: missing.len(),
            first: missing.into_iter().take(10).collect(),
        }
        .into());
    }
    let manifest = Manifest {
        shard: Shard::ALL,
        ..m0
    };
    Ok((manifest, rows.into_iter().collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Axis;

    const SCHEMA: [Metric; 3] = [
        Metric {
            name: "status",
            cell: Cell::OneOf(&["ok", "diverged"]),
        },
        Metric {
            name: "at",
            cell: Cell::OptionalNumber,
        },
        Metric {
            name: "rms",
            cell: Cell::Number,
        },
    ];

    fn manifest(shard: Shard) -> Manifest {
        Manifest {
            grid: Grid::new(vec![
                Axis::parse("a.k=0:0.2:0.1").unwrap(),
                Axis::parse("a.law=p,q").unwrap(),
            ]),
            shard,
            metrics: SCHEMA.iter().map(|m| m.name.to_string()).collect(),
            label: "t".into(),
        }
    }

    /// A results directory of `manifest(Shard::ALL)` holding `body` after the header.
    fn dir_with(body: &str) -> tempfile::TempDir {
        let d = tempfile::tempdir().unwrap();
        let m = manifest(Shard::ALL);
        std::fs::write(
            d.path().join("sweep.json"),
            serde_json::to_string(&m).unwrap(),
        )
        .unwrap();
        std::fs::write(
            d.path().join("results.csv"),
            format!("{}\n{body}", m.header().join(",")),
        )
        .unwrap();
        d
    }

    fn refusal(body: &str) -> String {
        let d = dir_with(body);
        let e = read_rows(d.path(), &manifest(Shard::ALL), &SCHEMA).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        let e = e.to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        e
    }

    #[test]
    fn rows_as_a_sweep_writes_them_read_back_in_index_order() {
        let d = dir_with("1,0,q,ok,,1e-3\n0,0,p,diverged,0.5,2\n");
        let rows = read_rows(d.path(), &manifest(Shard::ALL), &SCHEMA).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            rows[0],
            (
                0,
                ["0", "p", "diverged", "0.5", "2"]
                    .map(String::from)
                    .to_vec()
            )
        );
        assert_eq!(rows[1].0, 1);
    }

    #[test]
    fn a_status_not_in_its_set_is_refused_naming_file_line_and_column() {
        let e = refusal("0,0,p,ok,,1\n1,0,q,pwned,,1\n");
        assert!(
            e.contains("results.csv line 3: column `status`: \"pwned\" is not one of ok, diverged"),
            "{e}"
        );
    }

    #[test]
    fn a_value_that_is_not_the_grids_at_the_rows_index_is_refused() {
        // Point 1 is (0, q): 0.1 is on the grid, but not at point 1; p is point 0's law.
        let e = refusal("1,0.1,q,ok,,1\n");
        assert!(e.contains("line 2: column `a.k`"), "{e}");
        let e = refusal("1,0,p,ok,,1\n");
        assert!(e.contains("line 2: column `a.law`"), "{e}");
        assert!(e.contains("point 1 (q)"), "{e}");
    }

    #[test]
    fn a_metric_that_is_not_a_finite_number_is_refused() {
        for bad in ["NaN", "inf", "-inf", "1e999", "x", ""] {
            let e = refusal(&format!("0,0,p,ok,,{bad}\n1,0,q,ok,,1\n"));
            assert!(e.contains("line 2: column `rms`"), "{bad}: {e}");
            assert!(e.contains("is not a finite number"), "{bad}: {e}");
        }
        // An optional number may be empty, not anything else.
        let e = refusal("0,0,p,ok,NaN,1\n1,0,q,ok,,1\n");
        assert!(e.contains("column `at`"), "{e}");
    }

    #[test]
    fn an_index_off_the_grid_out_of_the_shard_twice_or_not_a_number_is_refused() {
        for (body, needle) in [
            (
                "6,0,p,ok,,1\n0,0,p,ok,,1\n",
                "point 6 is not in the grid of 6 points",
            ),
            (
                "0,0,p,ok,,1\n0,0,p,ok,,1\n",
                "point 0 is given twice (first at line 2)",
            ),
            ("x,0,p,ok,,1\n0,0,p,ok,,1\n", "\"x\" is not a point index"),
            ("-1,0,p,ok,,1\n0,0,p,ok,,1\n", "\"-1\" is not a point index"),
        ] {
            let e = refusal(body);
            assert!(e.contains("column `index`") && e.contains(needle), "{e}");
        }
        let d = dir_with("1,0,q,ok,,1\n");
        let m = manifest(Shard { index: 0, count: 2 });
        std::fs::write(
            d.path().join("sweep.json"),
            serde_json::to_string(&m).unwrap(),
        )
        .unwrap();
        let e = read_rows(d.path(), &m, &SCHEMA).unwrap_err().to_string();
        assert!(e.contains("not in the directory's shard 0/2"), "{e}");
    }

    #[test]
    fn a_field_count_other_than_the_headers_is_refused_but_a_torn_last_line_is_dropped() {
        let e = refusal("0,0,p,ok,,1,7\n1,0,q,ok,,1\n");
        assert!(e.contains("line 2: 7 fields, the header has 6"), "{e}");
        let e = refusal("0,0,p,ok\n1,0,q,ok,,1\n");
        assert!(e.contains("line 2: 4 fields"), "{e}");
        // The last line without its newline: a write cut short by a kill, whatever it holds.
        for torn in ["1,0,q,o", "1,0,q,ok,,1", "1,0,q,pwned"] {
            let d = dir_with(&format!("0,0,p,ok,,1\n{torn}"));
            let rows = read_rows(d.path(), &manifest(Shard::ALL), &SCHEMA).unwrap();
            assert_eq!(rows.len(), 1, "{torn}");
        }
    }

    #[test]
    fn a_header_of_other_columns_is_refused() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(
            d.path().join("results.csv"),
            "index,a.k,a.law,status,at,rmz\n",
        )
        .unwrap();
        let e = read_rows(d.path(), &manifest(Shard::ALL), &SCHEMA)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 1: the header is not this sweep's columns"),
            "{e}"
        );
    }

    #[test]
    fn a_resume_keeps_good_rows_and_refuses_a_directory_with_a_bad_one() {
        let d = dir_with("0,0,p,ok,,1\n1,0,q,ok,,2\n2,0.1,p,ok,,1\n3,0.1,q,ok,,1");
        let m = manifest(Shard::ALL);
        let mut r = Results::open(d.path(), &m, &SCHEMA).unwrap();
        assert_eq!(r.done, BTreeSet::from([0, 1, 2]));
        r.push(3, &["0.1", "q", "ok", "", "4"].map(String::from))
            .unwrap();
        assert!(r
            .push(4, &["0.2", "p", "fine", "", "4"].map(String::from))
            .is_err());
        drop(r);
        let text = std::fs::read_to_string(d.path().join("results.csv")).unwrap();
        assert!(text.ends_with("3,0.1,q,ok,,4\n"), "{text}");
        let bad = dir_with("0,0,p,ok,,1\n1,0,q,pwned,,2\n");
        let e = Results::open(bad.path(), &m, &SCHEMA).err().unwrap();
        assert!(matches!(e, Error::Row(_)), "{e}");
    }

    #[test]
    fn a_link_at_results_csv_is_refused_and_its_target_left_alone() {
        let d = tempfile::tempdir().unwrap();
        let victim = d.path().join("victim");
        std::fs::write(&victim, "precious").unwrap();
        let out = d.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::os::unix::fs::symlink(&victim, out.join("results.csv")).unwrap();
        let e = Results::open(&out, &manifest(Shard::ALL), &SCHEMA)
            .err()
            .unwrap();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    }

    #[test]
    fn a_manifest_with_a_shard_or_grid_no_sweep_has_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("sweep.json");
        let mut m = serde_json::to_value(manifest(Shard::ALL)).unwrap();
        m["shard"] = serde_json::json!({"index": 0, "count": 0});
        std::fs::write(&p, m.to_string()).unwrap();
        let e = read_manifest(d.path()).unwrap_err().to_string();
        assert!(e.contains("its shard 0/0"), "{e}");
        let e = merge(&[d.path()], &SCHEMA).unwrap_err().to_string();
        assert!(e.contains("its shard 0/0"), "{e}");
        std::fs::create_dir(d.path().join("dir")).unwrap();
        let e = read_manifest(&d.path().join("dir")).unwrap_err();
        assert!(e.is_bad_input());
    }

    #[test]
    fn merge_refuses_a_bad_row_of_any_shard_naming_its_file() {
        let a = dir_with("0,0,p,ok,,1\n1,0,q,ok,,1\n2,0.1,p,ok,,1\n3,0.1,q,ok,,1\n4,0.2,p,ok,,1\n5,0.2,q,ok,,nan\n");
        let e = merge(&[a.path()], &SCHEMA).unwrap_err().to_string();
        assert!(
            e.contains("results.csv line 7: column `rms`: \"nan\""),
            "{e}"
        );
    }
}
