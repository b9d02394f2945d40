//! Where a sweep cuts the bed and on how many threads: the chunks ([`cut_chunks`]), the cuts
//! between the threads learnt from the chunks' times ([`Balance`]), and whether the pool's
//! threads or one thread run the sweep, learnt from the sweeps' times ([`Spread`]). Only speed:
//! the results do not depend on any of it.

use super::super::forces::{first_reaching, work_below};
use super::super::gather_pass::GATHER_BLOCK;
use super::ChunkTimes;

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

/// Cuts the sweep's chunks (grains `starts[c]..starts[c + 1]`) for `n` grains on a pool of
/// `threads` threads, from the list's row `offsets`: as for one thread where `spread` says one
/// is faster, else one chunk per thread at the `balance`'s cuts; returns the number of tasks
/// to run the sweep on, or None (and `starts` empty) where the two passes are used instead.
/// Depends on the thread count and on measured times; the results do not depend on the chunks
/// at all.
pub(in crate::pipeline) fn cut_chunks(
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
        let total = work_below(offsets, rows, n);
        for &cut in balance.cuts(threads) {
            let i = first_reaching(offsets, rows, 0, n, (cut * total as f64) as usize);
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
pub(in crate::pipeline) struct Spread {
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
    pub(in crate::pipeline) fn learn(&mut self, seconds: f64, work: f64) {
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
pub(in crate::pipeline) struct Balance {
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
    pub(in crate::pipeline) fn learn(
        &mut self,
        offsets: &[usize],
        rows: usize,
        starts: &[usize],
        times: &[ChunkTimes],
    ) {
        let nc = times.len();
        let seconds = |c: usize| times[c].busy + times.get(c + 1).map_or(0.0, |t| t.pending);
        let total: f64 = (0..nc).map(seconds).sum();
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
            while c + 1 < nc && below + seconds(c) < goal {
                below += seconds(c);
                c += 1;
            }
            let within = if seconds(c) > 0.0 {
                ((goal - below) / seconds(c)).clamp(0.0, 1.0)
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
