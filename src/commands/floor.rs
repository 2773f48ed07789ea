//! `armloop floor`: the kernel's periodic wake-up lateness.
use super::{seconds, CliError, RtArgs};
use clap::Args;

/// Arguments of `armloop floor`.
#[derive(Args)]
pub(crate) struct FloorArgs {
    /// Period, µs (1 to 1 000 000).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    period_us: u64,
    /// Duration, s (0 < s <= 3600).
    #[arg(long, default_value_t = 5.0, value_parser = seconds, allow_negative_numbers = true)]
    seconds: f64,
    /// Report the share of wake-ups later than this, µs (1 to 10 000 000).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    threshold_us: u64,
    #[command(flatten)]
    rt: RtArgs,
}

/// `armloop floor`.
pub(crate) fn run(a: FloorArgs) -> Result<(), CliError> {
    let FloorArgs {
        period_us,
        seconds,
        threshold_us,
        rt,
    } = a;
    let f = armloop_rt::floor::floor(
        period_us * 1000,
        seconds,
        threshold_us * 1000,
        &rt.options(),
    )
    .map_err(|e| CliError::Failed(Some("floor"), e.into()))?;
    for w in &f.warnings {
        eprintln!("floor: {w}");
    }
    let p = &f.lateness;
    println!(
        "floor at {:.0} µs for {seconds} s ({}): {} wake-ups; lateness µs p50 {:.1} p90 {:.1} p99 {:.1} p99.9 {:.1} p99.99 {:.1} max {:.1}; {:.4} % over {} µs, {:.4} % over 1 ms",
        f.period_us, f.settings, f.wakeups, p.p50, p.p90, p.p99, p.p99_9, p.p99_99, p.max,
        100.0 * f.over_threshold, threshold_us, 100.0 * f.over_1ms
    );
    Ok(())
}
