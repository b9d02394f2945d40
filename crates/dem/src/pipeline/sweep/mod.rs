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
//!
//! Files: this one the sweep itself ([`run`]: the chunks' buffers, their pairings and gathers,
//! a chunk's own blocks first where it must wait); `layout.rs` where the bed is cut and on how
//! many threads ([`cut_chunks`], [`Balance`], [`Spread`]); `wavefront.rs` the order the
//! threads run the chunks in.

mod layout;
mod wavefront;

pub(super) use layout::{cut_chunks, Balance, Spread};
use wavefront::wavefront;
pub(super) use wavefront::ChunkTimes;

use super::gather_pass::{self, GatherPass, GatherResult, PairShares, GATHER_BLOCK};
use super::pair_pass::{self, BlockResult, PairForce, PairPass};
use super::split_front;
use crate::contact::ContactHistory;
use std::sync::Mutex;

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
