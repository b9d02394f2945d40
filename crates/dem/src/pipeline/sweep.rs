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
//! gather must wait takes another chunk's pair pass meanwhile; before it waits, it gathers the
//! chunk's blocks whose pairs are all the chunk's own). A thread only ever waits for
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
//! README, session 16). Chunk 0 of two owns the pairs across the seam, whose partners the other
//! core wrote, and paired ~15 us (of ~75) slower than chunk 1 in a settled 1400-grain bed: the
//! other thread waited that long before its gather, and cutting by rows + pairs left the
//! threads' times ~5-10 us apart. Hence the chunk's own blocks (all their pairs owned in the
//! chunk: two thirds of chunk 1's there) gathered before the wait, and the cuts learnt from
//! the measured times ([`Balance`]): two threads took 0.90 of the time there, 0.78 in the first
//! 6000 steps of a 1400-grain pour (benchmarks/README, session 17).

use super::gather_pass::{self, GatherPass, GatherResult, PairShares, GATHER_BLOCK};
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
/// Most grains per thread for a sweep on several threads: one chunk per thread ([`Balance`]),
/// so that each thread keeps the same grains (and their pair data) in its own cache step after
/// step and only the grains at the seams are read by both cores. Beyond this a thread's grains
/// no longer fit its L2 and the two passes (pair blocks balanced by work, shared out by work
/// stealing) are as fast or faster (session 17: one chunk per thread 1.00-1.02, chunks of 1024
/// 1.32-1.35, a part per thread swept in chunks of 1024 1.03-1.27 of the two passes on the
/// 15 718-grain mixture).
const GRAINS_PER_THREAD_MAX: usize = 2 * CHUNK_ONE_THREAD;

/// The work of owners `0..i` (rows + pairs, as the pair-pass blocks): the coordinate the
/// chunks are cut in.
fn work_below(offsets: &[usize], rows: usize, i: usize) -> usize {
    i + offsets[i.min(rows)]
}

/// Cuts the sweep's chunks (grains `starts[c]..starts[c + 1]`) for `n` grains on a pool of
/// `threads` threads, from the list's row `offsets`: as for one thread where `spread` says one
/// is faster, else one chunk per thread at the `balance`'s cuts; returns the number of tasks
/// to run the sweep on, or None (and `starts` empty) where the two passes are used instead.
/// Depends on the thread count and on measured times; the results do not depend on the chunks
/// at all.
pub(super) fn cut_chunks(
    offsets: &[usize],
    rows: usize,
    n: usize,
    threads: usize,
    balance: &mut Balance,
    spread: &Spread,
    starts: &mut Vec<usize>,
) -> Option<usize> {
    starts.clear();
    if n == 0 || (threads > 1 && n > threads * GRAINS_PER_THREAD_MAX) {
        return None;
    }
    let threads = if spread.solo { 1 } else { threads };
    starts.push(0);
    if threads <= 1 {
        starts.extend((CHUNK_ONE_THREAD..n).step_by(CHUNK_ONE_THREAD));
    } else {
        let work = |i: usize| work_below(offsets, rows, i);
        let total = work(n);
        for &cut in balance.cuts(threads) {
            let want = (cut * total as f64) as usize;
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
    Some(threads)
}

/// Whether a sweep on several threads beats one thread on this machine now, learnt from the
/// sweeps' measured times: a virtual machine's host may put the cores far apart (a cache line
/// between them ~4x slower), and then one thread was faster than two on a settled 1400-grain
/// bed (81 against 77-84 ns per particle-step, against 50 ns with the cores near: session 17).
/// A trial of both ways every [`SPREAD_STAY`] sweeps keeps the choice current. Only speed: the
/// results do not depend on it.
#[derive(Debug, Clone)]
pub(super) struct Spread {
    /// The next sweep runs on one thread.
    solo: bool,
    /// Sweeps left in the current stage.
    left: u32,
    /// 0: staying with the choice; 1: trying the way in use; 2: trying the other way.
    stage: u8,
    /// The trial's seconds per work of each sweep, in the way in use and in the other (their
    /// medians are compared: a sweep the host preempts must not decide).
    cost: [[f64; SPREAD_TRIAL as usize]; 2],
}

/// Sweeps timed in each way of a trial.
const SPREAD_TRIAL: u32 = 16;
/// Sweeps not timed at the start of each way of a trial (and before the first trial): the
/// first sweeps after a switch move the grains' data between the cores' caches (the first 16
/// on two threads after a start took 1.7x the later ones).
const SPREAD_SETTLE: u32 = 8;
/// Sweeps between trials (~0.3 s of a 1400-grain bed on two threads; the host moved the cores
/// every ~10 s in session 17): a trial costs ~24 sweeps the slower way, ~0.4 % here.
const SPREAD_STAY: u32 = 4096;
/// Sweeps before the first trial: the first few dozen on two threads after a start ran at the
/// one-thread speed (the pool's second thread not yet at work).
const SPREAD_FIRST: u32 = 64;
/// The other way is taken only when its median is below this fraction of the way in use's
/// (timer noise must not flip the choice).
const SPREAD_MARGIN: f64 = 0.97;

impl Default for Spread {
    /// All threads, a trial after SPREAD_FIRST sweeps.
    fn default() -> Self {
        Spread {
            solo: false,
            left: SPREAD_FIRST,
            stage: 0,
            cost: [[0.0; SPREAD_TRIAL as usize]; 2],
        }
    }
}

impl Spread {
    /// After a sweep over `work` (rows + pairs) that took `seconds` in the way chosen for it:
    /// counts it towards the stage, and at the end of a trial takes the other way only if its
    /// median seconds per work is lower by [`SPREAD_MARGIN`].
    pub(super) fn learn(&mut self, seconds: f64, work: f64) {
        if !(seconds.is_finite() && seconds >= 0.0 && work > 0.0) {
            return;
        }
        self.left = self.left.saturating_sub(1);
        if self.stage > 0 && self.left < SPREAD_TRIAL {
            self.cost[usize::from(self.stage - 1)][self.left as usize] = seconds / work;
        }
        if self.left > 0 {
            return;
        }
        let half = SPREAD_SETTLE + SPREAD_TRIAL;
        match self.stage {
            0 => (self.stage, self.left) = (1, half),
            1 => (self.stage, self.left, self.solo) = (2, half, !self.solo),
            _ => {
                let median = |mut v: [f64; SPREAD_TRIAL as usize]| {
                    v.sort_by(f64::total_cmp);
                    v[v.len() / 2]
                };
                if median(self.cost[1]) >= SPREAD_MARGIN * median(self.cost[0]) {
                    self.solo = !self.solo; // back to the way in use
                }
                (self.stage, self.left) = (0, SPREAD_STAY);
            }
        }
    }
}

/// Where a sweep on several threads cuts the bed: one fraction of the work (rows + pairs) per
/// seam, learnt from the chunks' measured times so that the threads finish together. Rows and
/// pairs are not all the cost: touching pairs, wall contacts and the pairs across a seam (the
/// lower chunk owns them and reads partners the other core wrote) weigh more. Only speed:
/// the results do not depend on the cuts.
#[derive(Debug, Clone, Default)]
pub(super) struct Balance {
    /// Increasing fractions in (0, 1), one per seam; empty until a sweep on several threads.
    cuts: Vec<f64>,
}

/// Share of the way to the measured balance each evaluation moves a cut: averages the timer
/// noise (a step the host preempts) over a few evaluations.
const BALANCE_RATE: f64 = 0.25;
/// Most a cut moves in one evaluation, as a fraction of the work.
const BALANCE_STEP_MAX: f64 = 0.01;
/// Farthest a cut moves from an equal share of the work, in shares (keeps every chunk at
/// least a fifth of a share, so the chunks stay as many as the threads).
const BALANCE_REACH: f64 = 0.4;

impl Balance {
    /// The cuts for `threads` threads (equal shares of the work when the count changed).
    fn cuts(&mut self, threads: usize) -> &[f64] {
        if self.cuts.len() + 1 != threads {
            self.cuts = (1..threads).map(|k| k as f64 / threads as f64).collect();
        }
        &self.cuts
    }

    /// Moves the cuts toward equal times after a sweep over the chunks `starts` with these
    /// `times`: each chunk's cost is its pair pass and gathers plus the time the next chunk's
    /// thread waited for it (a lower chunk paired too slowly holds the upper one's gather up:
    /// the cut moves down until that wait is gone), taken as spread evenly over the chunk's
    /// work. Nothing when the chunks were not cut at these cuts (one thread, or fewer chunks
    /// than threads).
    pub(super) fn learn(
        &mut self,
        offsets: &[usize],
        rows: usize,
        starts: &[usize],
        times: &[ChunkTimes],
    ) {
        let nc = times.len();
        let seconds: Vec<f64> = (0..nc)
            .map(|c| times[c].busy + times.get(c + 1).map_or(0.0, |t| t.pending))
            .collect();
        let total: f64 = seconds.iter().sum();
        let timed = total > 0.0 && total.is_finite();
        if nc < 2 || self.cuts.len() + 1 != nc || starts.len() != nc + 1 || !timed {
            return;
        }
        let work = |c: usize| work_below(offsets, rows, starts[c]) as f64;
        let all = work(nc);
        let share = 1.0 / nc as f64;
        let (mut c, mut below) = (0, 0.0);
        for (k, cut) in self.cuts.iter_mut().enumerate() {
            let goal = total * (k + 1) as f64 / nc as f64;
            while c + 1 < nc && below + seconds[c] < goal {
                below += seconds[c];
                c += 1;
            }
            let within = if seconds[c] > 0.0 {
                ((goal - below) / seconds[c]).clamp(0.0, 1.0)
            } else {
                0.5
            };
            let target = (work(c) + within * (work(c + 1) - work(c))) / all;
            let step = (BALANCE_RATE * (target - *cut)).clamp(-BALANCE_STEP_MAX, BALANCE_STEP_MAX);
            let equal = (k + 1) as f64 * share;
            *cut =
                (*cut + step).clamp(equal - BALANCE_REACH * share, equal + BALANCE_REACH * share);
        }
    }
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

    /// The pairs `first..owned` (and the zero slot) for a gather.
    ///
    /// # Safety
    /// `owned <= np`; the pair passes of the chunks owning the pairs `first..owned` are done
    /// (their flags acquired) and none of those pairs is written while the value lives; it
    /// goes only to gathers of grains whose pairs are all in `first..owned`
    /// ([`PairShares::from_raw`]).
    unsafe fn shares<'a>(self, first: usize, owned: usize) -> PairShares<'a> {
        // SAFETY: the buffers hold np + 1 forces and np flags (run's assert), owned <= np;
        // the rest is the caller's.
        unsafe { PairShares::from_raw(self.out, self.touch, first, owned) }
    }
}

/// What the sweep returns: the pair and gather results merged in chunk order, and the seconds
/// spent in each pass, summed over the threads and divided by their number.
pub(super) struct Swept {
    pub(super) pairs: BlockResult,
    pub(super) gathered: GatherResult,
    pub(super) pair_seconds: f64,
    pub(super) gather_seconds: f64,
    /// Each chunk's times (for [`Balance::learn`]).
    pub(super) chunk_times: Vec<ChunkTimes>,
    /// The whole sweep, s (for [`Spread::learn`]).
    pub(super) seconds: f64,
}

/// How one sweep runs: its chunks and tasks ([`cut_chunks`]) and whether every chunk gathers
/// its own blocks first (`split`; else only one whose lower chunks are not all paired after
/// its own).
pub(super) struct Plan<'a> {
    pub(super) starts: &'a [usize],
    pub(super) tasks: usize,
    pub(super) split: bool,
}

/// One fused evaluation: the pair pass `pass` and the gather pass `gather` (its pair buffers
/// are set here) over the `plan`'s chunks in its tasks on the current rayon pool; `v`, `omega`
/// are this step's (read by both passes).
pub(super) fn run(
    pass: &PairPass<'_>,
    gather: &GatherPass<'_>,
    v: &[[f64; 3]],
    omega: &[[f64; 3]],
    b: Buffers<'_>,
    plan: Plan<'_>,
) -> Swept {
    let t0 = Instant::now();
    let Plan {
        starts,
        tasks,
        split,
    } = plan;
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
    // the gather of chunk c's blocks, all of them (`own` false) or only those whose reverse
    // pairs are all owned in the chunk (`own`), as `deferred` says they are not done yet
    let gather_blocks = |c: usize, p: &mut Paired<'_>, own: bool| {
        let (lo, hi) = span(c);
        let (o0, o1) = pairs_of(lo, hi);
        let first = if own { o0 } else { 0 };
        // SAFETY: `own`: only blocks with no pair below o0 are gathered, and chunk c's pairs
        // o0..o1 were written by this thread's pair pass of it; not `own`: every chunk up to c
        // is paired (the wavefront, acquired). Higher chunks write only pairs from o1 up.
        let pairs = unsafe { bufs.shares(first, o1) };
        let gp = GatherPass { pairs, ..*gather };
        let ch = &mut p.chunk;
        for blo in (lo..hi).step_by(GATHER_BLOCK) {
            let bhi = (blo + GATHER_BLOCK).min(hi);
            // deferred: the own blocks first, the others later; else all of them now
            if p.deferred
                && (gather_pass::lowest_pair(gather.rev_offsets, gather.rev_pairs, blo, bhi) >= o0)
                    != own
            {
                continue;
            }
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
            p.gathered = gather_pass::merge_blocks(p.gathered, r);
        }
    };
    let paired = |c: usize| {
        let (chunk, pairs) = pair_chunk(c);
        Paired {
            chunk,
            pairs,
            gathered: gather_pass::NO_BLOCK,
            deferred: false,
        }
    };
    // right after the pairing: nothing when the lower chunks are paired already (the whole
    // gather follows at once), else the chunk's own blocks
    let early = |c: usize, p: &mut Paired<'_>, lower_paired: bool| {
        if split || !lower_paired {
            p.deferred = true;
            gather_blocks(c, p, true);
        }
    };
    let rest = |c: usize, mut p: Paired<'_>| {
        gather_blocks(c, &mut p, false);
        (p.pairs, p.gathered)
    };
    let (results, pair_seconds, gather_seconds) = wavefront(nc, tasks, paired, early, rest);
    let (mut pairs, mut gathered) = (pair_pass::NO_BLOCK, gather_pass::NO_BLOCK);
    let mut chunk_times = Vec::with_capacity(nc);
    for ((pr, gr), times) in results {
        pairs = pair_pass::merge_blocks(pairs, pr);
        gathered = gather_pass::merge_blocks(gathered, gr);
        chunk_times.push(times);
    }
    Swept {
        pairs,
        gathered,
        pair_seconds,
        gather_seconds,
        chunk_times,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// A paired chunk on its way to its gather.
struct Paired<'a> {
    chunk: Chunk<'a>,
    pairs: BlockResult,
    gathered: GatherResult,
    /// Some lower chunk was not paired yet after this one's pairing (or `run`'s `split`): the
    /// chunk's own blocks are gathered, the others wait.
    deferred: bool,
}

/// Where one chunk's time went in a sweep, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct ChunkTimes {
    /// Its pair pass and gathers.
    pub(super) busy: f64,
    /// From the end of its early step to the start of its last gather: with one chunk per
    /// thread, how long its thread waited for the lower chunks' pairings.
    pub(super) pending: f64,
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
/// current rayon pool (one: on the calling thread), `gather(c, _)` only once `pair` has returned for every chunk up to c;
/// returns the gathers' results in chunk order, each with its chunk's [`ChunkTimes`], and the
/// seconds spent in pairings and in gathers (`early` and `gather`), summed over the threads
/// and divided by their number.
///
/// Each thread takes the next chunk from a shared counter and pairs it at once; it gathers its
/// chunks in the order it took them, each as soon as the lower chunks are paired, and pairs
/// the next chunk while its oldest must still wait. A thread waits only for chunks taken by
/// running threads, whose pairing waits for nothing: no deadlock, however many of the pool's
/// threads run (a pool shared with other work may run only some).
fn wavefront<P: Send, G: Send>(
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
    // one task per thread of the pool, started as rayon shares out work (rayon::broadcast
    // instead waits until every thread of the pool has run its task, which a pool busy with
    // other work would hold up; measured no faster here)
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

    /// A chunk's own blocks (those gathered before the lower chunks are paired) are exactly
    /// the blocks whose reverse pairs are all owned in the chunk or above: on random lists,
    /// for every block and every chunk start at or below it.
    #[test]
    fn own_blocks_have_no_pair_owned_below_the_chunk() {
        let mut rng = crate::rng::Rng::seed_from_u64(17);
        for _ in 0..20 {
            let n = 1 + (rng.next_u64() % 300) as usize;
            // rows of partners above their owner (as every list: row = the lower index)
            let (mut offsets, mut partners, mut owner) = (vec![0], Vec::new(), Vec::new());
            for i in 0..n {
                for j in i + 1..n {
                    if rng.uniform() < 8.0 / n as f64 {
                        partners.push(j as u32);
                        owner.push(i);
                    }
                }
                offsets.push(partners.len());
            }
            // reverse entries by partner (any order within a partner)
            let mut rev_offsets = vec![0; n + 1];
            for &j in &partners {
                rev_offsets[j as usize + 1] += 1;
            }
            for i in 0..n {
                rev_offsets[i + 1] += rev_offsets[i];
            }
            let mut fill = rev_offsets[..n].to_vec();
            let mut rev_pairs = vec![[0u32; 2]; partners.len()];
            for (k, &j) in partners.iter().enumerate().rev() {
                rev_pairs[fill[j as usize]] = [k as u32, j];
                fill[j as usize] += 1;
            }
            for lo in 0..n {
                let hi = (lo + 1 + (rng.next_u64() % 40) as usize).min(n);
                let lowest = gather_pass::lowest_pair(&rev_offsets, &rev_pairs, lo, hi);
                for (start, &first) in offsets.iter().enumerate().take(lo + 1) {
                    let own = lowest >= first;
                    let all_above = rev_pairs[rev_offsets[lo]..rev_offsets[hi]]
                        .iter()
                        .all(|e| owner[e[0] as usize] >= start);
                    assert_eq!(own, all_above, "grains {lo}..{hi}, chunk from {start}");
                }
            }
        }
    }

    /// Work spread evenly over 1000 grains (4 pairs each), the lower 500 grains three times as
    /// costly: the cut between two threads moves from half the work to a third (equal
    /// times), a bounded step per evaluation; equal times keep it where it is, unless the upper
    /// chunk's thread waited for the lower chunk (then it moves down); times that say one chunk
    /// costs everything move it at most BALANCE_REACH of a share.
    #[test]
    fn the_cut_moves_to_equal_times() {
        let n = 1000;
        let offsets: Vec<usize> = (0..=n).map(|i| 4 * i).collect();
        let cost = |a: usize, b: usize| (a..b).map(|i| if i < 500 { 3.0 } else { 1.0 }).sum();
        let busy = |busy: f64| ChunkTimes { busy, pending: 0.0 };
        let cut = |bal: &mut Balance, starts: &mut Vec<usize>| {
            let tasks = cut_chunks(&offsets, n, n, 2, bal, &Spread::default(), starts);
            assert_eq!(tasks, Some(2), "one chunk per thread");
        };
        let mut bal = Balance::default();
        let mut starts = Vec::new();
        let mut cuts = Vec::new();
        for _ in 0..200 {
            cut(&mut bal, &mut starts);
            let times: Vec<ChunkTimes> =
                starts.windows(2).map(|w| busy(cost(w[0], w[1]))).collect();
            bal.learn(&offsets, n, &starts, &times);
            cuts.push(bal.cuts[0]);
        }
        assert!(
            (cuts[0] - (0.5 - BALANCE_STEP_MAX)).abs() < 1e-12,
            "first step {}",
            cuts[0]
        );
        assert!(cuts
            .windows(2)
            .all(|w| (w[1] - w[0]).abs() <= BALANCE_STEP_MAX + 1e-12));
        let last = *cuts.last().unwrap();
        assert!((last - 1.0 / 3.0).abs() < 0.005, "settled at {last}");
        // equal times at equal work: no move
        let mut even = Balance::default();
        cut(&mut even, &mut starts);
        even.learn(&offsets, n, &starts, &[busy(1.0), busy(1.0)]);
        assert_eq!(even.cuts, vec![0.5]);
        // equal work, but the upper chunk's thread waited for the lower one: the cut moves down
        let mut waited = Balance::default();
        cut(&mut waited, &mut starts);
        let upper = ChunkTimes {
            busy: 1.0,
            pending: 0.5,
        };
        waited.learn(&offsets, n, &starts, &[busy(1.0), upper]);
        assert!(waited.cuts[0] < 0.5, "cut {} after a wait", waited.cuts[0]);
        // one chunk said to cost everything (a preempted step, for ever): bounded
        for _ in 0..1000 {
            even.learn(&offsets, n, &starts, &[busy(1.0), busy(0.0)]);
        }
        assert!((even.cuts[0] - (0.5 - 0.5 * BALANCE_REACH)).abs() < 1e-12);
        // no usable time: no move
        let before = even.cuts.clone();
        for bad in [[0.0, 0.0], [f64::NAN, 1.0], [f64::INFINITY, 1.0]] {
            even.learn(&offsets, n, &starts, &bad.map(busy));
            assert_eq!(even.cuts, before);
        }
    }

    /// The sweeps' way (all threads or one) follows the measured times: it starts on all
    /// threads, takes one thread after a trial where that is cheaper by more than the margin,
    /// keeps it until the next trial, comes back when all threads get cheaper again; a time
    /// within the margin, a preempted sweep in a trial, or a non-finite time changes nothing.
    #[test]
    fn the_sweep_takes_the_cheaper_way() {
        // (seconds per work on all threads, on one) -> the way after each sweep
        let run = |sp: &mut Spread, sweeps: u32, all: f64, one: f64, outlier: Option<u32>| {
            let mut solo = Vec::new();
            for k in 0..sweeps {
                let mut t = if sp.solo { one } else { all };
                if outlier == Some(k) {
                    t *= 100.0;
                }
                sp.learn(t, 1.0);
                solo.push(sp.solo);
            }
            solo
        };
        let half = SPREAD_SETTLE + SPREAD_TRIAL;
        let first = SPREAD_FIRST + 2 * half;
        let mut sp = Spread::default();
        assert!(!sp.solo, "starts on all threads");
        let ways = run(&mut sp, first, 2.0, 1.0, None);
        assert!(ways[..(SPREAD_FIRST + half - 1) as usize]
            .iter()
            .all(|&s| !s));
        assert!(
            sp.solo,
            "one thread is cheaper: taken after the first trial"
        );
        let ways = run(&mut sp, SPREAD_STAY, 2.0, 1.0, None);
        assert!(ways.iter().all(|&s| s), "kept until the next trial");
        run(&mut sp, 2 * half, 1.0, 2.0, None);
        assert!(
            !sp.solo,
            "all threads cheaper again: back at the next trial"
        );
        // within the margin: no switch
        let mut sp = Spread::default();
        run(&mut sp, first, 1.0, 0.99, None);
        assert!(!sp.solo, "1 % is within the margin");
        // one preempted sweep of the trial's first half: the median decides
        let mut sp = Spread::default();
        run(
            &mut sp,
            first,
            1.0,
            2.0,
            Some(SPREAD_FIRST + SPREAD_SETTLE + 3),
        );
        assert!(!sp.solo, "an outlier must not flip the way");
        // non-finite or negative times are not counted
        let mut sp = Spread::default();
        let before = sp.clone();
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            sp.learn(bad, 1.0);
        }
        sp.learn(1.0, 0.0);
        assert_eq!(
            (sp.left, sp.stage, sp.solo),
            (before.left, before.stage, before.solo)
        );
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
