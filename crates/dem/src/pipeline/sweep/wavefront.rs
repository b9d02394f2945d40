//! Runs a sweep's chunks on the pool's threads in order ([`wavefront`]): each chunk's pairing
//! at once, its gather once the lower chunks are paired, without deadlock for any number of
//! running threads, and where each chunk's time went ([`ChunkTimes`]).

use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Where one chunk's time went in a sweep, s.
#[derive(Debug, Clone, Copy)]
pub(in crate::pipeline) struct ChunkTimes {
    /// Its pair pass and gathers.
    pub(in crate::pipeline) busy: f64,
    /// From the end of its early step to the start of its last gather: with one chunk per
    /// thread, how long its thread waited for the lower chunks' pairings.
    pub(in crate::pipeline) pending: f64,
}

/// Sets its flag when dropped while its thread unwinds from a panic (in a pairing or a gather).
struct RaiseOnPanic<'a>(&'a AtomicBool);

impl Drop for RaiseOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Release);
        }
    }
}

/// Spins of a thread waiting for a lower chunk's pairing before it yields its core.
/// (~16 us of PAUSE on this host's Zen 4, against ~40 us for a 700-grain chunk's pairing).
const SPINS_BEFORE_YIELD: u32 = 1 << 10;

/// Runs `pair(c)`, then at once `early(c, &mut its result, whether every lower chunk is
/// paired)`, and later `gather(c, result)` for every chunk `c < nc` in `tasks` tasks on the
/// current rayon pool (one: on the calling thread), `gather(c, _)` only once `pair` has
/// returned for every chunk up to c; returns the gathers' results in chunk order, each with its chunk's [`ChunkTimes`], and the
/// seconds spent in pairings and in gathers (`early` and `gather`), summed over the threads
/// and divided by their number.
///
/// Each thread takes the next chunk from a shared counter and pairs it at once; it gathers its
/// chunks in the order it took them, each as soon as the lower chunks are paired, and pairs
/// the next chunk while its oldest must still wait. A thread waits only for chunks taken by
/// running threads, whose pairing waits for nothing: no deadlock, however many of the pool's
/// threads run (a pool shared with other work may run only some).
pub(super) fn wavefront<P: Send, G: Send>(
    nc: usize,
    tasks: usize,
    pair: impl Fn(usize) -> P + Sync,
    early: impl Fn(usize, &mut P, bool) + Sync,
    gather: impl Fn(usize, P) -> G + Sync,
) -> (Vec<(G, ChunkTimes)>, f64, f64) {
    let next = AtomicUsize::new(0);
    let paired: Vec<AtomicBool> = (0..nc).map(|_| AtomicBool::new(false)).collect();
    // chunks 0..prefix are all paired (advanced by whichever thread sees the next one paired)
    let prefix = AtomicUsize::new(0);
    let lower_paired = |c: usize| loop {
        let p = prefix.load(Ordering::Acquire);
        if p >= c {
            return true;
        }
        if !paired[p].load(Ordering::Acquire) {
            return false;
        }
        let _ = prefix.compare_exchange_weak(p, p + 1, Ordering::AcqRel, Ordering::Relaxed);
    };
    let aborted = AtomicBool::new(false);
    // `tasks` tasks (one per thread of the pool, or one), started as rayon shares out work
    // (rayon::broadcast instead waits until every thread of the pool has run its task, which a
    // pool busy with other work would hold up; measured no faster here)
    let per_thread: Vec<_> = (0..tasks.max(1))
        .into_par_iter()
        .map(|_| {
            let _on_panic = RaiseOnPanic(&aborted);
            let mut results: Vec<(usize, (G, ChunkTimes))> = Vec::new();
            // taken, paired, not gathered yet: (chunk, pairing's result, its seconds, when
            // its early step ended)
            let mut pending: VecDeque<(usize, P, f64, Instant)> = VecDeque::new();
            let (mut t_pair, mut t_gather) = (0.0, 0.0);
            let mut taking = true;
            let mut spins = 0u32;
            loop {
                // gather every chunk taken here whose lower chunks are all paired
                while pending.front().is_some_and(|&(c, ..)| lower_paired(c)) {
                    let t0 = Instant::now();
                    let (c, p, busy, since) = pending.pop_front().expect("front exists");
                    let g = gather(c, p);
                    spins = 0;
                    let dt = t0.elapsed().as_secs_f64();
                    t_gather += dt;
                    let times = ChunkTimes {
                        busy: busy + dt,
                        pending: (t0 - since).as_secs_f64(),
                    };
                    results.push((c, (g, times)));
                }
                if taking {
                    let c = next.fetch_add(1, Ordering::Relaxed);
                    if c < nc {
                        let t0 = Instant::now();
                        let mut p = pair(c);
                        paired[c].store(true, Ordering::Release);
                        let t1 = Instant::now();
                        early(c, &mut p, lower_paired(c));
                        spins = 0;
                        let t2 = Instant::now();
                        let (dp, de) = ((t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64());
                        t_pair += dp;
                        t_gather += de;
                        pending.push_back((c, p, dp + de, t2));
                        continue;
                    }
                    taking = false;
                }
                // done; or another thread panicked (its chunk will never be paired: stop
                // waiting, rayon raises the panic once every task has returned)
                if pending.is_empty() || aborted.load(Ordering::Acquire) {
                    break;
                }
                // wait: spin briefly (the lower chunk's pairing is usually microseconds
                // away), then yield, in case its thread shares this core (more threads
                // than cores) and waits for it
                spins += 1;
                if spins < SPINS_BEFORE_YIELD {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
            }
            (results, t_pair, t_gather)
        })
        .collect();
    let threads = per_thread.len().max(1) as f64;
    let mut by_chunk: Vec<Option<(G, ChunkTimes)>> = (0..nc).map(|_| None).collect();
    let (mut pair_seconds, mut gather_seconds) = (0.0, 0.0);
    for (results, tp, tg) in per_thread {
        pair_seconds += tp / threads;
        gather_seconds += tg / threads;
        for (c, g) in results {
            by_chunk[c] = Some(g);
        }
    }
    let results = by_chunk
        .into_iter()
        .map(|g| g.expect("every chunk gathered"))
        .collect();
    (results, pair_seconds, gather_seconds)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    /// Every chunk is paired once and gathered once, in chunk order, and no gather starts
    /// before every chunk up to its own is paired — also when the lowest chunk's pairing is
    /// slow, so that the other threads reach their gathers first (without the wait, chunk 1's
    /// gather would find chunk 0 unpaired); on 1 to 4 threads.
    #[test]
    fn gathers_wait_for_the_lower_pairings() {
        for threads in 1..=4 {
            let pool = pool(threads);
            let nc = 7;
            let done: Vec<AtomicBool> = (0..nc).map(|_| AtomicBool::new(false)).collect();
            let gathered: Vec<AtomicUsize> = (0..nc).map(|_| AtomicUsize::new(0)).collect();
            let (results, _, _) = pool.install(|| {
                wavefront(
                    nc,
                    threads,
                    |c| {
                        if c == 0 {
                            std::thread::sleep(Duration::from_millis(50));
                        }
                        assert!(
                            !done[c].swap(true, Ordering::SeqCst),
                            "chunk {c} paired twice"
                        );
                        10 * c
                    },
                    |c, p, lower_paired| {
                        assert_eq!(*p, 10 * c, "early step of chunk {c} before its pairing");
                        if lower_paired {
                            for (k, d) in done[..c].iter().enumerate() {
                                assert!(d.load(Ordering::SeqCst), "chunk {k} said paired");
                            }
                        }
                        *p += 1;
                    },
                    |c, p| {
                        assert_eq!(p, 10 * c + 1, "chunk {c} gathered without its early step");
                        for (k, d) in done[..=c].iter().enumerate() {
                            assert!(
                                d.load(Ordering::SeqCst),
                                "chunk {c} gathered before {k} paired"
                            );
                        }
                        gathered[c].fetch_add(1, Ordering::SeqCst);
                        c
                    },
                )
            });
            let results: Vec<usize> = results.into_iter().map(|(g, _)| g).collect();
            assert_eq!(results, (0..nc).collect::<Vec<_>>());
            assert!(gathered.iter().all(|g| g.load(Ordering::SeqCst) == 1));
        }
    }

    /// A panic in a chunk's pairing reaches the caller instead of leaving the other threads
    /// waiting for that chunk for ever; on 1 to 4 threads.
    #[test]
    fn a_panicking_pairing_is_raised_not_waited_for() {
        for threads in 1..=4 {
            let pool = pool(threads);
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pool.install(|| {
                    wavefront(
                        6,
                        threads,
                        |c| {
                            if c == 1 {
                                std::thread::sleep(Duration::from_millis(20));
                                panic!("pairing of chunk 1 fails");
                            }
                            c
                        },
                        |_, _, _| {},
                        |_, p| p,
                    )
                })
            }));
            assert!(r.is_err(), "{threads} threads: no panic raised");
        }
    }
}
