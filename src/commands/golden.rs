//! `armloop golden`: the firmware's golden vectors.
use super::CliError;
use clap::Args;
use std::path::PathBuf;

/// Arguments of `armloop golden`.
#[derive(Args)]
pub(crate) struct GoldenArgs {
    /// The Rust source file to write.
    out: PathBuf,
}

/// `armloop golden`.
pub(crate) fn run(a: GoldenArgs) -> Result<(), CliError> {
    let GoldenArgs { out } = a;
    // The recordings the vectors replay go to a temporary directory, removed again: OUT (and
    // its parent directory, when missing) is all this writes, and only once the vectors are
    // made.
    // The scenarios and robots the vectors come from are the repository's.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let failed = |e: &dyn std::fmt::Display| CliError::failed(format!("{}: {e}", out.display()));
    let text = armloop_tools::golden::generate_clean(root).map_err(|e| failed(&e))?;
    out.parent()
        .map_or(Ok(()), std::fs::create_dir_all)
        .and_then(|()| armloop_log::write_report(&out, text))
        .map_err(|e| failed(&e))?;
    println!("wrote {}", out.display());
    Ok(())
}
