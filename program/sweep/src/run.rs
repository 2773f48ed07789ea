//! The parallel runner: a closure over point indices on a rayon pool of a bounded number of
//! threads, results handed back in completion order to the calling thread (which writes them
//! as they come, so that a stopped sweep keeps what it finished), and a progress bar (points
//! done, rate, ETA) that stays quiet when stdout is not a terminal.
use crate::error::Error;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::sync::mpsc;

/// How a run went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ran {
    /// Points finished.
    pub done: usize,
    /// Points not finished because `stop` said so: not started, or stopped mid-way.
    pub skipped: usize,
}

/// The most threads a run may have per CPU: more than this many times the CPUs available is
/// refused ([`Error::Threads`]), for a typo like `--threads 100000` would start that many
/// threads, and a sweep on them that neither finishes nor stops.
pub const MAX_THREADS_PER_CPU: usize = 4;

/// The CPUs this process may use (1 if the system cannot say).
pub fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The threads of a run asked for `asked` threads: `asked`, or one per CPU for 0.
///
/// # Errors
/// [`Error::Threads`] for more than [`MAX_THREADS_PER_CPU`] × [`cpus`].
pub fn threads(asked: usize) -> Result<usize, Error> {
    let cpus = cpus();
    let max = cpus.saturating_mul(MAX_THREADS_PER_CPU);
    match asked {
        0 => Ok(cpus),
        n if n <= max => Ok(n),
        n => Err(Error::Threads {
            asked: n,
            max,
            cpus,
        }),
    }
}

/// Runs `work(i)` for each of `indices` on `threads` threads (0: one per CPU; at most
/// [`MAX_THREADS_PER_CPU`] per CPU), calling `done(i, result)` on this thread as each
/// finishes; a point whose turn comes after `stop()` returned true is not started, and a
/// point for which `work` returns None (it saw `stop()` mid-way) is not handed to `done`:
/// both count as skipped.
///
/// # Errors
/// The first error `done` returns (the points still running finish; no new one starts), too
/// many threads, or a pool that cannot be built.
pub fn run<R: Send, E>(
    indices: &[usize],
    threads: usize,
    work: impl Fn(usize) -> Option<R> + Sync + Send,
    stop: impl Fn() -> bool + Sync + Send,
    mut done: impl FnMut(usize, R) -> Result<(), E>,
) -> Result<Ran, RunError<E>> {
    let threads = match self::threads(threads) {
        Ok(n) => n,
        Err(Error::Threads { asked, max, .. }) => return Err(RunError::Threads { asked, max }),
        // `threads` refuses nothing but too many threads.
        Err(_) => {
            return Err(RunError::Threads {
                asked: threads,
                max: 0,
            })
        }
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(RunError::Pool)?;
    let bar = if std::io::stdout().is_terminal() {
        let b = ProgressBar::new(indices.len() as u64);
        b.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} points, {per_sec}, ETA {eta} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let failed = std::sync::atomic::AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<(usize, R)>();
    let mut first_error = None;
    let mut finished = 0;
    std::thread::scope(|s| {
        let work = &work;
        let stop = &stop;
        let failed = &failed;
        s.spawn(move || {
            pool.install(|| {
                indices.par_iter().for_each_with(tx, |tx, &i| {
                    if stop() || failed.load(std::sync::atomic::Ordering::Relaxed) {
                        return;
                    }
                    if let Some(r) = work(i) {
                        let _ = tx.send((i, r));
                    }
                });
            });
        });
        for (i, r) in rx {
            if first_error.is_some() {
                continue;
            }
            match done(i, r) {
                Ok(()) => {
                    finished += 1;
                    bar.inc(1);
                }
                Err(e) => {
                    failed.store(true, std::sync::atomic::Ordering::Relaxed);
                    first_error = Some(e);
                }
            }
        }
    });
    bar.finish_and_clear();
    match first_error {
        Some(e) => Err(RunError::Done(e)),
        None => Ok(Ran {
            done: finished,
            skipped: indices.len() - finished,
        }),
    }
}

/// Why a run failed.
#[derive(Debug)]
pub enum RunError<E> {
    /// More threads than [`MAX_THREADS_PER_CPU`] × the CPUs.
    Threads {
        /// Threads asked for.
        asked: usize,
        /// The most allowed.
        max: usize,
    },
    /// The thread pool could not be built.
    Pool(rayon::ThreadPoolBuildError),
    /// `done` failed.
    Done(E),
}

impl<E: std::fmt::Display> std::fmt::Display for RunError<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Threads { asked, max } => write!(f, "--threads {asked}: at most {max}"),
            Self::Pool(e) => write!(f, "the thread pool: {e}"),
            Self::Done(e) => write!(f, "{e}"),
        }
    }
}

impl<E: std::error::Error + 'static> std::error::Error for RunError<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Threads { .. } => None,
            Self::Pool(e) => Some(e),
            Self::Done(e) => Some(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_index_once_in_parallel_and_stop_skips_the_rest() {
        let indices: Vec<usize> = (0..500).collect();
        let mut seen = vec![0u32; 500];
        let r = run(
            &indices,
            2,
            |i| Some(i * 2),
            || false,
            |i, x| {
                assert_eq!(x, i * 2);
                seen[i] += 1;
                Ok::<(), ()>(())
            },
        )
        .unwrap();
        assert_eq!(
            r,
            Ran {
                done: 500,
                skipped: 0
            }
        );
        assert!(seen.iter().all(|&c| c == 1));
        let started = std::sync::atomic::AtomicUsize::new(0);
        let r = run(
            &indices,
            1,
            Some,
            || started.fetch_add(1, std::sync::atomic::Ordering::Relaxed) >= 10,
            |_, _| Ok::<(), ()>(()),
        )
        .unwrap();
        assert_eq!(r.done, 10);
        assert_eq!(r.skipped, 490);
        let r = run(
            &indices,
            2,
            Some,
            || false,
            |i, _| if i == 7 { Err("seven") } else { Ok(()) },
        );
        assert!(matches!(r, Err(RunError::Done("seven"))), "{r:?}");
    }

    #[test]
    fn a_point_stopped_mid_way_is_not_handed_over_and_counts_as_skipped() {
        let indices: Vec<usize> = (0..20).collect();
        let mut seen = Vec::new();
        let r = run(
            &indices,
            2,
            |i| (i % 3 != 0).then_some(i),
            || false,
            |i, _| {
                seen.push(i);
                Ok::<(), ()>(())
            },
        )
        .unwrap();
        assert!(seen.iter().all(|i| i % 3 != 0), "{seen:?}");
        assert_eq!(r.done + r.skipped, 20);
        assert_eq!(r.skipped, 7);
    }

    #[test]
    fn more_threads_than_the_bound_are_refused_before_any_is_started() {
        let max = cpus() * MAX_THREADS_PER_CPU;
        assert_eq!(threads(0).unwrap(), cpus());
        assert_eq!(threads(max).unwrap(), max);
        let e = threads(max + 1).unwrap_err();
        assert!(e.is_bad_input());
        assert!(e.to_string().contains(&format!("at most {max}")), "{e}");
        assert_eq!(e.to_string().lines().count(), 1);
        let r = run(
            &[0, 1],
            100_000,
            |_| -> Option<()> { panic!("no point runs") },
            || false,
            |_, _| Ok::<(), ()>(()),
        );
        assert!(
            matches!(r, Err(RunError::Threads { asked: 100_000, .. })),
            "{r:?}"
        );
    }
}
