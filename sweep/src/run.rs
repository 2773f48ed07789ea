//! The parallel runner: a closure over point indices on a rayon pool, results handed back in
//! completion order to the calling thread (which writes them as they come, so that a stopped
//! sweep keeps what it finished), and a progress bar (points done, rate, ETA) that stays quiet
//! when stdout is not a terminal.
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::sync::mpsc;

/// How a run went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ran {
    /// Points finished.
    pub done: usize,
    /// Points not started because `stop` said so.
    pub skipped: usize,
}

/// Runs `work(i)` for each of `indices` on `threads` threads (0: one per CPU), calling
/// `done(i, result)` on this thread as each finishes; a point whose turn comes after `stop()`
/// returned true is not started.
///
/// # Errors
/// The first error `done` returns (the points still running finish; no new one starts), or a
/// pool that cannot be built.
pub fn run<R: Send, E>(
    indices: &[usize],
    threads: usize,
    work: impl Fn(usize) -> R + Sync + Send,
    stop: impl Fn() -> bool + Sync + Send,
    mut done: impl FnMut(usize, R) -> Result<(), E>,
) -> Result<Ran, RunError<E>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RunError::Pool(e.to_string()))?;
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
                    let _ = tx.send((i, work(i)));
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
#[derive(Debug, PartialEq, Eq)]
pub enum RunError<E> {
    /// The thread pool could not be built.
    Pool(String),
    /// `done` failed.
    Done(E),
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
            |i| i * 2,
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
            |i| i,
            || started.fetch_add(1, std::sync::atomic::Ordering::Relaxed) >= 10,
            |_, _| Ok::<(), ()>(()),
        )
        .unwrap();
        assert_eq!(r.done, 10);
        assert_eq!(r.skipped, 490);
        let r = run(
            &indices,
            2,
            |i| i,
            || false,
            |i, _| if i == 7 { Err("seven") } else { Ok(()) },
        );
        assert_eq!(r, Err(RunError::Done("seven")));
    }
}
