//! Where a run writes: a directory derived from a sanitised scenario name, held by a lock file
//! so that two runs cannot write into the same place at once.
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The scenario name as a single, safe path component: every character outside
/// `[A-Za-z0-9._-]` becomes `_`, leading dots are dropped (no `..`, no hidden directory), and
/// it is cut at 100 characters; an empty result is `scenario`.
///
/// ```
/// use armloop::output::sanitised;
/// assert_eq!(sanitised("../../x"), "_.._x");
/// assert_eq!(sanitised("/etc/passwd"), "_etc_passwd");
/// assert_eq!(sanitised("panda circle"), "panda_circle");
/// assert_eq!(sanitised(".."), "scenario");
/// ```
pub fn sanitised(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let s: String = s.trim_start_matches('.').chars().take(100).collect();
    if s.is_empty() {
        "scenario".into()
    } else {
        s
    }
}

/// The default output directory of a command: `out/<sanitised name><suffix>`.
pub fn default_dir(name: &str, suffix: &str) -> PathBuf {
    PathBuf::from("out").join(format!("{}{suffix}", sanitised(name)))
}

/// An output directory held by this process: `armloop.lock` in it, created exclusively, with
/// our pid. Dropping it removes the file.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
}

/// The lock file's name.
pub const LOCK_FILE: &str = "armloop.lock";

impl OutputLock {
    /// Creates `dir` and takes its lock. A lock left by a process that no longer exists is
    /// taken over; one held by a live process is an error naming it.
    pub fn acquire(dir: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let path = dir.join(LOCK_FILE);
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    let _ = writeln!(f, "{}", std::process::id());
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path).unwrap_or_default();
                    let pid: Option<u32> = holder.trim().parse().ok();
                    // A lock without a pid yet is being taken right now (the pid follows the
                    // exclusive create): held, unless it is old.
                    let fresh = std::fs::metadata(&path)
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|t| t.elapsed().ok())
                        .is_some_and(|age| age < std::time::Duration::from_secs(5));
                    let alive = match pid {
                        Some(p) => Path::new(&format!("/proc/{p}")).exists(),
                        None => fresh,
                    };
                    if alive {
                        return Err(format!(
                            "{} is in use by another run (pid {}); choose another --out",
                            dir.display(),
                            holder.trim()
                        ));
                    }
                    // Stale: its holder is gone.
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(format!("{}: {e}", path.display())),
            }
        }
        Err(format!("{}: could not take the lock", dir.display()))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
