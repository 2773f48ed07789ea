//! The reports' writers: whole or not at all, never through a link planted at their name.
use crate::Summary;
use std::path::Path;

/// Writes a report whole or not at all, refusing a symlink at its name
/// ([`armloop_io::out::write_atomic`]).
pub fn write_report(path: impl AsRef<Path>, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    armloop_io::out::write_atomic(path.as_ref(), bytes.as_ref())
        .map_err(|e| std::io::Error::other(e.to_string()))
}

/// Writes `summary.json`.
pub fn write_summary(path: &Path, s: &Summary) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(s).map_err(std::io::Error::other)?;
    text.push('\n');
    write_report(path, text.as_bytes())
}
