//! A fused force evaluation as one sweep over the grains, chunk by chunk: a chunk's pair pass,
//! then its gather pass while the chunk's grains and pair forces are still in the core's cache,
//! on every thread at once.
//!
//! Valid because a pair's owner is its lower index (asserted by `build_indices`): the reverse
//! pairs of a chunk's grains are owned in that chunk or in lower ones, so its gather needs the
//! pair passes of the chunks up to it and no others; and because a fused gather writes neither
//! v and omega (read by the pair passes of other chunks) nor anything outside its chunk.
//! Threads take chunks in order from a shared counter and run their pair passes at once; a
//! chunk's gather runs as soon as every lower chunk has had its pair pass (a thread whose next
//! gather must wait takes another chunk's pair pass meanwhile). A thread only ever waits for
//! the pair pass of a chunk some running thread has taken, which waits for nothing: no
//! deadlock, for any number of threads that run. The same operations in the same order per
//! pair and per grain as the two passes of `forces`, the counters and worst contacts merged in
//! chunk order: the same bits for any thread count and any chunk length.
//!
//! Why: two passes over the whole bed, one after the other, left the gather reading pair forces
//! written long before (one thread: 18 % of a settled 15 700-grain mixture's samples), and on
//! two threads each core reading, every step, grains and pairs the other core had written
//! (rayon shares out the pair blocks and the gather blocks independently): a 1400-grain bed
//! spent ~1.7x the single thread's CPU time per pass on two threads. One chunk per thread,
//! the same grains on the same core in both passes, was 12-29 % faster there (benchmarks/
//! README, session 16).

use super::gather_pass::{self, GatherPass, GatherResult, GATHER_BLOCK};
use super::pair_pass::{self, BlockResult, PairForce, PairPass};
use super::split_front;
use crate::contact::ContactHistory;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Grains per chunk on one thread: its grains and pair data
/// (~1 kB a grain in a dense bed) stay within a core's L2 (1 MB).
const CHUNK_ONE_THREAD: usize = 8 * GATHER_BLOCK;
/// Most grains per thread for a sweep on several threads: one chunk per thread, cut by work,
/// so that each thread keeps the same grains (and their pair data) in its own cache step after
/// step and only the grains at the seams are read by both cores. Beyond this a thread's grains
/// no longer fit its L2 and the two passes (pair blocks balanced by work, shared out by work
/// stealing) are as fast.
const GRAINS_PER_THREAD_MAX: usize = 2 * CHUNK_ONE_THREAD;

/// Cuts the sweep's chunks (grains `starts[c]..starts[c + 1]`) for `n` grains on `threads`
/// threads, from the list's row `offsets`; false (and `starts` empty) where the two passes are
/// used instead. Depends on the thread count; the results do not depend on the chunks at all.
pub(super) fn cut_chunks(
    offsets: &[usize],
    rows: usize,
    n: usize,
    threads: usize,
    starts: &mut Vec<usize>,
) -> bool {
    starts.clear();
    if n == 0 || (threads > 1 && n > threads * GRAINS_PER_THREAD_MAX) {
        return false;
    }
    starts.push(0);
    if threads <= 1 {
        starts.extend((CHUNK_ONE_THREAD..n).step_by(CHUNK_ONE_THREAD));
    } else {
        // the work of owners 0..i: rows + pairs (as the pair-pass blocks)
        let work = |i: usize| i + offsets[i.min(rows)];
        let total = work(n);
        for t in 1..threads {
            let want = total * t / threads;
            // first owner whose work reaches `want`
            let (mut i, mut hi) = (0, n);
            while i < hi {
                let mid = i + (hi - i) / 2;
                if work(mid) < want {
                    i = mid + 1;
                } else {
                    hi = mid;
                }
            }
            if i > *starts.last().expect("starts at 0") && i < n {
                starts.push(i);
            }
        }
    }
    starts.push(n);
    true
}

/// What one evaluation writes, each buffer whole (indexed by grain, pair or grain x wall).
pub(super) struct Buffers<'a> {
    pub(super) f: &'a mut [[f64; 3]],
    pub(super) torque: &'a mut [[f64; 3]],
    /// The zero slot, then one per pair (`Simulation::pair_out`).
    pub(super) pair_out: &'a mut [PairForce],
    pub(super) pair_touch: &'a mut [u8],
    pub(super) shear: &'a mut [[f64; 3]],
    /// epsd rolling histories per pair; empty for the other rolling models.
    pub(super) roll: &'a mut [[f64; 3]],
    pub(super) wall_hist: &'a mut [ContactHistory],
    pub(super) wall_mask: &'a mut [u8],
    pub(super) x_next: &'a mut [[f64; 3]],
    pub(super) v_next: &'a mut [[f64; 3]],
    pub(super) w_next: &'a mut [[f64; 3]],
}

/// One chunk's share of the buffers other than the pair forces and touch flags (those are
/// read beyond the chunk by the gathers of higher chunks: [`PairBuffers`]).
struct Chunk<'a> {
    f: &'a mut [[f64; 3]],
    torque: &'a mut [[f64; 3]],
    shear: &'a mut [[f64; 3]],
    roll: &'a mut [[f64; 3]],
    wall_hist: &'a mut [ContactHistory],
    wall_mask: &'a mut [u8],
    x_next: &'a mut [[f64; 3]],
    v_next: &'a mut [[f64; 3]],
    w_next: &'a mut [[f64; 3]],
}

/// `Simulation::pair_out` and `pair_touch` as raw parts, shared by the threads: a chunk's pair
/// pass writes its own pairs' range (disjoint from every other chunk's), the gathers of that
/// chunk and higher ones read it only after that pair pass is done (its flag, acquired).
#[derive(Clone, Copy)]
struct PairBuffers {
    out: *mut PairForce,
    touch: *mut u8,
}
// SAFETY: see the type's doc: no element is written by two threads, none is read while it may
// be written (the flags order every read after the write it needs).
unsafe impl Send for PairBuffers {}
unsafe impl Sync for PairBuffers {}

impl PairBuffers {
    /// The pair pass's share of chunk pairs `o0..o1`: (forces, touch flags).
    ///
    /// # Safety
    /// `o1 <= np` (the pairs), called once per chunk, by the thread that took it.
    /// The slices' lifetime is the caller's to bound: the pass over the chunk.
    unsafe fn chunk<'a>(self, o0: usize, o1: usize) -> (&'a mut [PairForce], &'a mut [u8]) {
        unsafe {
            (
                std::slice::from_raw_parts_mut(self.out.add(o0 + 1), o1 - o0),
                std::slice::from_raw_parts_mut(self.touch.add(o0), o1 - o0),
            )
        }
    }

    /// The pairs `0..owned` (and the zero slot) for a gather: (forces, touch flags).
    ///
    /// # Safety
    /// `owned <= np`, and the pair passes of all chunks owning pairs below `owned` are done
    /// (their flags acquired); none of those ranges is written while the slices live.
    unsafe fn prefix<'a>(self, owned: usize) -> (&'a [PairForce], &'a [u8]) {
        unsafe {
            (
                std::slice::from_raw_parts(self.out, owned + 1),
                std::slice::from_raw_parts(self.touch, owned),
            )
        }
    }
}

/// What the sweep returns: the pair and gather results merged in chunk order, and the seconds
/// spent in each pass, summed over the threads and divided by their number.
pub(super) struct Swept {
    pub(super) pairs: BlockResult,
    pub(super) gathered: GatherResult,
    pub(super) pair_seconds: f64,
    pub(super) gather_seconds: f64,
}

/// One fused evaluation: the pair pass `pass` and the gather pass `gather` (its pair buffers
/// are set here) over the chunks `starts` ([`cut_chunks`]) on the current rayon pool's
/// threads; `v`, `omega` are this step's (read by both passes).
pub(super) fn run(
    pass: &PairPass<'_>,
    gather: &GatherPass<'_>,
    v: &[[f64; 3]],
    omega: &[[f64; 3]],
    b: Buffers<'_>,
    starts: &[usize],
) -> Swept {
    let (n, rows, offsets) = (pass.n, pass.rows, pass.offsets);
    let np = offsets[rows];
    let nwb = gather.nwb;
    // what the unchecked pair-buffer slices rely on
    assert!(b.pair_out.len() == np + 1 && b.pair_touch.len() == np);
    assert!(b.f.len() == n && b.wall_hist.len() >= n * nwb && v.len() == n && omega.len() == n);
    let epsd_roll = !b.roll.is_empty();
    assert!(starts.first() == Some(&0) && starts.last() == Some(&n));
    assert!(starts.windows(2).all(|w| w[0] < w[1]));
    let nc = starts.len() - 1;
    let span = |c: usize| (starts[c], starts[c + 1]);
    let pairs_of = |lo: usize, hi: usize| (offsets[lo.min(rows)], offsets[hi.min(rows)]);
    let mut slots = Vec::with_capacity(nc);
    {
        let Buffers {
            mut f,
            mut torque,
            mut shear,
            mut roll,
            mut wall_hist,
            mut wall_mask,
            mut x_next,
            mut v_next,
            mut w_next,
            ..
        } = b;
        for c in 0..nc {
            let (lo, hi) = span(c);
            let (o0, o1) = pairs_of(lo, hi);
            let m = hi - lo;
            slots.push(Mutex::new(Some(Chunk {
                f: split_front(&mut f, m),
                torque: split_front(&mut torque, m),
                shear: split_front(&mut shear, o1 - o0),
                roll: split_front(&mut roll, if epsd_roll { o1 - o0 } else { 0 }),
                wall_hist: split_front(&mut wall_hist, m * nwb),
                wall_mask: split_front(&mut wall_mask, m),
                x_next: split_front(&mut x_next, m),
                v_next: split_front(&mut v_next, m),
                w_next: split_front(&mut w_next, m),
            })));
        }
    }
    let bufs = PairBuffers {
        out: b.pair_out.as_mut_ptr(),
        touch: b.pair_touch.as_mut_ptr(),
    };
    let pair_chunk = |c: usize| {
        let ch = slots[c]
            .lock()
            .expect("no thread panics holding a chunk")
            .take()
            .expect("each chunk is taken once");
        let (lo, hi) = span(c);
        let (o0, o1) = pairs_of(lo, hi);
        // SAFETY: o1 <= np (asserted above); chunk c is paired once (wavefront).
        let (outs, tf) = unsafe { bufs.chunk(o0, o1) };
        let pr = pass.block(
            lo,
            hi,
            &mut *ch.f,
            &mut *ch.torque,
            outs,
            tf,
            &mut *ch.shear,
            &mut *ch.roll,
        );
        (ch, pr)
    };
    let gather_chunk = |c: usize, (ch, pr): (Chunk<'_>, BlockResult)| {
        let (lo, hi) = span(c);
        // SAFETY: the pairs below offsets[hi] are owned by chunks 0..=c, all paired (the
        // wavefront, acquired); higher chunks write only beyond it.
        let (pair_out, pair_touch) = unsafe { bufs.prefix(pairs_of(lo, hi).1) };
        let gp = GatherPass {
            pair_out,
            pair_touch,
            ..*gather
        };
        let mut gr = gather_pass::NO_BLOCK;
        for blo in (lo..hi).step_by(GATHER_BLOCK) {
            let bhi = (blo + GATHER_BLOCK).min(hi);
            let (a, z) = (blo - lo, bhi - lo);
            let r = gp.block(
                blo,
                &mut ch.f[a..z],
                &mut ch.torque[a..z],
                &mut ch.wall_hist[a * nwb..z * nwb],
                &mut ch.wall_mask[a..z],
                &v[blo..bhi],
                &omega[blo..bhi],
                (
                    &mut ch.x_next[a..z],
                    &mut ch.v_next[a..z],
                    &mut ch.w_next[a..z],
                ),
            );
            gr = gather_pass::merge_blocks(gr, r);
        }
        (pr, gr)
    };
    let (results, pair_seconds, gather_seconds) = wavefront(nc, pair_chunk, gather_chunk);
    let (mut pairs, mut gathered) = (pair_pass::NO_BLOCK, gather_pass::NO_BLOCK);
    for (pr, gr) in results {
        pairs = pair_pass::merge_blocks(pairs, pr);
        gathered = gather_pass::merge_blocks(gathered, gr);
    }
    Swept {
        pairs,
        gathered,
        pair_seconds,
        gather_seconds,
    }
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

/// Runs `pair(c)` and then `gather(c, pair's result)` for every chunk `c < nc` on the current
/// rayon pool's threads, `gather(c, _)` only once `pair` has returned for every chunk up to c;
/// returns the gathers' results in chunk order and the seconds spent in each, summed over the
/// threads and divided by their number.
///
/// Each thread takes the next chunk from a shared counter and pairs it at once; it gathers its
/// chunks in the order it took them, each as soon as the lower chunks are paired, and pairs
/// the next chunk while its oldest must still wait. A thread waits only for chunks taken by
/// running threads, whose pairing waits for nothing: no deadlock, however many of the pool's
/// threads run (a pool shared with other work may run only some).
fn wavefront<P: Send, G: Send>(
    nc: usize,
    pair: impl Fn(usize) -> P + Sync,
    gather: impl Fn(usize, P) -> G + Sync,
) -> (Vec<G>, f64, f64) {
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
    // one task per thread of the pool, started as rayon shares out work (rayon::broadcast
    // instead waits until every thread of the pool has run its task, which a pool busy with
    // other work would hold up; measured no faster here)
    let per_thread: Vec<_> = (0..rayon::current_num_threads())
        .into_par_iter()
        .map(|_| {
            let _on_panic = RaiseOnPanic(&aborted);
            let mut results: Vec<(usize, G)> = Vec::new();
            let mut pending: VecDeque<(usize, P)> = VecDeque::new();
            let (mut t_pair, mut t_gather) = (0.0, 0.0);
            let mut taking = true;
            let mut spins = 0u32;
            loop {
                // gather every chunk taken here whose lower chunks are all paired
                while pending.front().is_some_and(|&(c, _)| lower_paired(c)) {
                    let t0 = Instant::now();
                    let (c, p) = pending.pop_front().expect("front exists");
                    results.push((c, gather(c, p)));
                    spins = 0;
                    t_gather += t0.elapsed().as_secs_f64();
                }
                if taking {
                    let c = next.fetch_add(1, Ordering::Relaxed);
                    if c < nc {
                        let t0 = Instant::now();
                        let p = pair(c);
                        paired[c].store(true, Ordering::Release);
                        pending.push_back((c, p));
                        spins = 0;
                        t_pair += t0.elapsed().as_secs_f64();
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
    let mut by_chunk: Vec<Option<G>> = (0..nc).map(|_| None).collect();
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
                    |c, p| {
                        assert_eq!(p, 10 * c);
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
                        |c| {
                            if c == 1 {
                                std::thread::sleep(Duration::from_millis(20));
                                panic!("pairing of chunk 1 fails");
                            }
                            c
                        },
                        |_, p| p,
                    )
                })
            }));
            assert!(r.is_err(), "{threads} threads: no panic raised");
        }
    }
}
