//! Reading what a user hands over: a regular file of bounded size, never a FIFO, a device or
//! a directory, and CSV whose lines have a bounded length.
//!
//! A file is opened with `O_NONBLOCK`, so that opening a FIFO with no writer returns at once
//! instead of blocking; the open file (not the path, which could be swapped in between) is
//! then checked to be a regular file no larger than its kind's cap, and read through a
//! [`Read::take`] of one byte more than the cap, so that a file that grows while it is read
//! (or a `/proc` file, whose size is reported as 0) still cannot make the read unbounded.
use std::fmt;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Read};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// A kind of file armloop reads, with its size cap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kind {
    /// What the file is, for errors (`URDF`, `scenario`, …).
    pub what: &'static str,
    /// The largest accepted size, bytes.
    pub cap: u64,
}

const MIB: u64 = 1 << 20;

/// A URDF: 16 MiB (the Panda's is 30 KB; the reader is linear, and 16 MiB loads in well under
/// a second).
pub const URDF: Kind = Kind {
    what: "URDF",
    cap: 16 * MIB,
};
/// A MuJoCo model (MJCF): 16 MiB, as a URDF.
pub const MJCF: Kind = Kind {
    what: "MuJoCo model",
    cap: 16 * MIB,
};
/// A scenario file (TOML): 1 MiB.
pub const SCENARIO: Kind = Kind {
    what: "scenario",
    cap: MIB,
};
/// A JSON report read back (`controller.json`, `sweep.json`, `summary.json`): 16 MiB.
pub const JSON: Kind = Kind {
    what: "JSON report",
    cap: 16 * MIB,
};
/// A sweep's `results.csv`: 256 MiB (a million points).
pub const RESULTS_CSV: Kind = Kind {
    what: "results.csv",
    cap: 256 * MIB,
};
/// A run's `log.csv`, read as a stream: 64 GiB (a 24 h run at 1 kHz, every tick logged, writes
/// about 26 GB); memory stays bounded by [`CSV_LINE_CAP`] whatever the size.
pub const LOG_CSV: Kind = Kind {
    what: "log.csv",
    cap: 64 * 1024 * MIB,
};
/// The longest CSV line accepted, bytes (a Panda pose row is about 1.5 KB).
pub const CSV_LINE_CAP: usize = 64 * 1024;

/// Why a file could not be read.
#[derive(Debug)]
pub struct ReadError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub kind: ReadErrorKind,
}

/// What went wrong reading a file.
#[derive(Debug)]
pub enum ReadErrorKind {
    /// It could not be opened or read.
    Io(io::Error),
    /// It is not a regular file: a directory, a FIFO, a device, a socket.
    NotRegular(&'static str),
    /// It is larger than its kind's cap.
    TooLarge {
        /// What the file is.
        what: &'static str,
        /// The cap, bytes.
        cap: u64,
    },
    /// It is not UTF-8 text.
    NotText,
}

impl ReadError {
    /// What went wrong, without the path (for an error that names the file its own way).
    pub fn reason(&self) -> String {
        match &self.kind {
            ReadErrorKind::Io(e) => format!("cannot read: {e}"),
            ReadErrorKind::NotRegular(what) => format!("is {what}, not a regular file"),
            ReadErrorKind::TooLarge { what, cap } => {
                format!("larger than a {what} may be ({cap} bytes)")
            }
            ReadErrorKind::NotText => "is not UTF-8 text".into(),
        }
    }
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display().to_string();
        write!(f, "{}: {}", p.escape_debug(), self.reason())
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            ReadErrorKind::Io(e) => Some(e),
            _ => None,
        }
    }
}

fn error(path: &Path, kind: ReadErrorKind) -> ReadError {
    ReadError {
        path: path.to_path_buf(),
        kind,
    }
}

/// What a file type is, for an error.
fn describe(t: std::fs::FileType) -> &'static str {
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a file"
    }
}

/// Opens `path` as a regular file of at most `kind.cap` bytes, as a reader that stops one byte
/// past the cap (see [`read_text`] for the check).
///
/// # Errors
/// The path cannot be opened, is not a regular file, or is larger than the cap.
pub fn open(path: &Path, kind: Kind) -> Result<io::Take<File>, ReadError> {
    // Looked at before it is opened (opening some devices has effects of its own), and
    // checked again on the open file (the path could be swapped in between).
    if let Ok(meta) = std::fs::metadata(path) {
        if !meta.file_type().is_file() {
            return Err(error(
                path,
                ReadErrorKind::NotRegular(describe(meta.file_type())),
            ));
        }
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| error(path, ReadErrorKind::Io(e)))?;
    let meta = file
        .metadata()
        .map_err(|e| error(path, ReadErrorKind::Io(e)))?;
    if !meta.file_type().is_file() {
        return Err(error(
            path,
            ReadErrorKind::NotRegular(describe(meta.file_type())),
        ));
    }
    if meta.len() > kind.cap {
        return Err(error(
            path,
            ReadErrorKind::TooLarge {
                what: kind.what,
                cap: kind.cap,
            },
        ));
    }
    Ok(file.take(kind.cap + 1))
}

/// Reads `path`, a regular file of at most `kind.cap` bytes, as UTF-8 text.
///
/// # Errors
/// [`open`]'s, a read error, more than the cap read (a file that grew), or text that is not
/// UTF-8.
pub fn read_text(path: &Path, kind: Kind) -> Result<String, ReadError> {
    let mut r = open(path, kind)?;
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)
        .map_err(|e| error(path, ReadErrorKind::Io(e)))?;
    if bytes.len() as u64 > kind.cap {
        return Err(error(
            path,
            ReadErrorKind::TooLarge {
                what: kind.what,
                cap: kind.cap,
            },
        ));
    }
    String::from_utf8(bytes).map_err(|_| error(path, ReadErrorKind::NotText))
}

/// A reader that fails, instead of buffering without end, on a CSV record longer than its
/// cap: CSV readers keep a whole record in memory, so a file of one endless line (`/dev/zero`
/// copied into a regular file), or one quoted field running over many lines, would otherwise
/// take all of it. A record ends at a newline outside double quotes.
#[derive(Debug)]
pub struct LineCapped<R> {
    inner: R,
    cap: usize,
    run: usize,
    line: u64,
    quoted: bool,
}

impl<R: Read> LineCapped<R> {
    /// `inner`, with lines of at most `cap` bytes (the newline not counted).
    pub fn new(inner: R, cap: usize) -> Self {
        Self {
            inner,
            cap,
            run: 0,
            line: 1,
            quoted: false,
        }
    }
}

impl<R: Read> Read for LineCapped<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            if b == b'"' {
                // `""` inside a quoted field toggles twice: still quoted.
                self.quoted = !self.quoted;
            }
            if b == b'\n' {
                self.line += 1;
            }
            if b == b'\n' && !self.quoted {
                self.run = 0;
            } else {
                self.run += 1;
                if self.run > self.cap {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        format!("line {} is longer than {} bytes", self.line, self.cap),
                    ));
                }
            }
        }
        Ok(n)
    }
}

/// Opens a CSV file of `kind` for streaming: a regular file within the cap, buffered, its lines
/// at most [`CSV_LINE_CAP`] bytes.
///
/// # Errors
/// [`open`]'s.
pub fn open_csv(
    path: &Path,
    kind: Kind,
) -> Result<BufReader<LineCapped<io::Take<File>>>, ReadError> {
    Ok(BufReader::with_capacity(
        1 << 16,
        LineCapped::new(open(path, kind)?, CSV_LINE_CAP),
    ))
}

/// Whether a buffered reader is at its end (for a reader that must not stop early).
pub fn at_end(r: &mut impl BufRead) -> io::Result<bool> {
    Ok(r.fill_buf()?.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_is_refused_as_not_a_regular_file() {
        let e = read_text(Path::new("/"), SCENARIO).unwrap_err();
        assert!(
            matches!(e.kind, ReadErrorKind::NotRegular("a directory")),
            "{e}"
        );
        assert_eq!(e.to_string(), "/: is a directory, not a regular file");
    }

    #[test]
    fn dev_zero_is_refused_before_a_byte_is_read() {
        let e = read_text(Path::new("/dev/zero"), URDF).unwrap_err();
        assert!(
            matches!(e.kind, ReadErrorKind::NotRegular("a character device")),
            "{e}"
        );
    }

    #[test]
    fn a_fifo_without_a_writer_is_refused_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("fifo");
        let made = std::process::Command::new("mkfifo")
            .arg(&p)
            .status()
            .unwrap();
        assert!(made.success());
        let e = read_text(&p, SCENARIO).unwrap_err();
        assert!(matches!(e.kind, ReadErrorKind::NotRegular("a FIFO")), "{e}");
    }

    #[test]
    fn a_file_over_its_cap_is_refused_and_one_at_the_cap_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f");
        let kind = Kind {
            what: "test",
            cap: 10,
        };
        std::fs::write(&p, "0123456789").unwrap();
        assert_eq!(read_text(&p, kind).unwrap(), "0123456789");
        std::fs::write(&p, "0123456789A").unwrap();
        let e = read_text(&p, kind).unwrap_err();
        assert!(
            matches!(e.kind, ReadErrorKind::TooLarge { cap: 10, .. }),
            "{e}"
        );
    }

    #[test]
    fn a_proc_file_that_reports_size_zero_is_still_bounded_by_the_cap() {
        let kind = Kind {
            what: "test",
            cap: 8,
        };
        let e = read_text(Path::new("/proc/self/status"), kind).unwrap_err();
        assert!(matches!(e.kind, ReadErrorKind::TooLarge { .. }), "{e}");
    }

    #[test]
    fn a_line_over_the_cap_is_an_error_naming_the_line() {
        let text = b"ab\ncdefgh\n".to_vec();
        let mut r = LineCapped::new(&text[..], 3);
        let mut out = Vec::new();
        let e = r.read_to_end(&mut out).unwrap_err();
        assert_eq!(e.to_string(), "line 2 is longer than 3 bytes");
        let mut ok = LineCapped::new(&b"abc\ndef\n"[..], 3);
        out.clear();
        ok.read_to_end(&mut out).unwrap();
        assert_eq!(out, b"abc\ndef\n");
        // A quoted field over many short lines is one record: capped as a whole.
        let long = format!("h\n\"{}\"\n", "a\n".repeat(100));
        let mut r = LineCapped::new(long.as_bytes(), 64);
        out.clear();
        assert!(r.read_to_end(&mut out).is_err());
        let mut r = LineCapped::new(&b"\"a\"\"b\n\"\nxy\n"[..], 8);
        out.clear();
        r.read_to_end(&mut out).unwrap();
    }

    #[test]
    fn text_that_is_not_utf8_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f");
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(matches!(
            read_text(&p, SCENARIO).unwrap_err().kind,
            ReadErrorKind::NotText
        ));
    }
}
