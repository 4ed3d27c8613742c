//! Independent jobs on a few threads (calibration passes, grid settings).

use std::sync::atomic::{AtomicUsize, Ordering};

/// Runs `job(i)` for every `i` in `0..count` on up to `threads` threads, each thread taking
/// the next job not yet started (jobs may differ in length), and calls `done(finished,
/// count)` as they finish. The results are in job order; a job whose thread panicked (a bug)
/// is `None`, so that callers report an error instead of crashing.
pub fn run_jobs<T: Send>(
    count: usize,
    threads: usize,
    job: impl Fn(usize) -> T + Sync,
    done: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Option<T>> {
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let mut out: Vec<Option<T>> = (0..count).map(|_| None).collect();
    let (job, next, finished) = (&job, &next, &finished);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads.clamp(1, count.max(1)))
            .map(|_| {
                s.spawn(move || {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= count {
                            break;
                        }
                        mine.push((i, job(i)));
                        done(finished.fetch_add(1, Ordering::Relaxed) + 1, count);
                    }
                    mine
                })
            })
            .collect();
        for v in handles.into_iter().filter_map(|h| h.join().ok()) {
            for (i, r) in v {
                out[i] = Some(r);
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::run_jobs;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_job_runs_once_in_order_and_progress_counts_to_the_end() {
        let last = AtomicUsize::new(0);
        let out = run_jobs(37, 3, |i| i * i, &|d, t| {
            assert_eq!(t, 37);
            last.fetch_max(d, Ordering::Relaxed);
        });
        assert_eq!(out, (0..37).map(|i| Some(i * i)).collect::<Vec<_>>());
        assert_eq!(last.load(Ordering::Relaxed), 37);
        assert!(run_jobs(0, 2, |i| i, &|_, _| {}).is_empty());
    }
}
