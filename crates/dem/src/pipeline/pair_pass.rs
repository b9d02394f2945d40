//! The pair pass: the forces of each Verlet-list pair once, in blocks of owner particles (one
//! rayon task per block), monomorphised on the rolling model, the history update and
//! periodicity, with an AVX2 build of the same operations. Without rolling history (rolling
//! model none or cdt) the contact law runs on lanes of four touching pairs
//! ([`super::pair_lanes`]); epsd keeps the pair-by-pair loop. Its tests (the lane law against
//! the pair-by-pair law, bit for bit) are in `pair_pass/tests.rs`.

use super::checks::contact_severity;
use super::forces::Worst;
use super::lane_law::ConstLanes;
use super::pair_lanes::{LawInputs, Queue, QUEUE};
use super::sub;
use crate::config::RollingModel;
use crate::contact::{
    self, vec_is_set, ContactInput, ContactSettings, Sphere, ROLL_CDT, ROLL_EPSD, ROLL_NONE,
};
use crate::material::MaterialTable;
use crate::periodic::Periodic;

/// Forces of one pair, written by the pair pass and gathered per particle.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PairForce {
    /// Force on the owner i (j receives its negative).
    pub(super) fi: [f64; 3],
    /// Torque on the partner j.
    pub(super) tj: [f64; 3],
}

/// Read-only inputs of the pair pass (one block of owner particles per rayon task).
pub(super) struct PairPass<'a> {
    pub(super) x: &'a [[f64; 3]],
    pub(super) v: &'a [[f64; 3]],
    pub(super) omega: &'a [[f64; 3]],
    pub(super) radius: &'a [f64],
    pub(super) mass: &'a [f64],
    pub(super) material: &'a [u32],
    pub(super) partners: &'a [u32],
    /// Owner of each pair (the owner index of the list).
    pub(super) pair_i: &'a [u32],
    pub(super) offsets: &'a [usize],
    pub(super) rows: usize,
    pub(super) n: usize,
    pub(super) epsd: bool,
    pub(super) settings: ContactSettings,
    pub(super) table: &'a MaterialTable,
    pub(super) single_pc: Option<&'a crate::material::PairConstants>,
    /// Periodic axes: pair separations are taken as their minimum image.
    pub(super) per: Option<Periodic>,
    /// Run the AVX2 build of the block loop (same operations, so the same bits: Rust never
    /// fuses a*b+c on its own; the lane law runs four pairs per 256-bit register there, two
    /// per 128-bit register in the generic build).
    pub(super) avx2: bool,
    /// Dilute bed (few listed pairs touch, [`super::forces`] decides per evaluation): the
    /// lane pass marks each pair's touch flag instead of storing a zero force for the pairs
    /// out of reach, and the gather pass reads the flags. Either way the same bits.
    pub(super) dilute: bool,
}

/// (touching pairs, worst contacts by pair index) of a block of owners.
pub(super) type BlockResult = (usize, Worst);

/// The result of no block, the start of a reduction over blocks.
pub(super) const NO_BLOCK: BlockResult = (0, Worst::NONE);

/// Two blocks' results as one: counts add, worst contacts merge exactly (ties: the lower pair),
/// so any order of merging gives the same result.
pub(super) fn merge_blocks(a: BlockResult, b: BlockResult) -> BlockResult {
    (a.0 + b.0, a.1.merge(b.1))
}

/// `x`, hidden from the optimiser (no instruction: the value stays in its register), so that
/// a branch on it is one branch on the value as computed.
#[inline(always)]
fn opaque(x: u64) -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        let mut x = x;
        // SAFETY: an empty template (a comment naming the register): reads and writes
        // nothing, touches no memory, stack or flags.
        unsafe {
            std::arch::asm!("/* {0} */", inout(reg) x, options(pure, nomem, nostack, preserves_flags));
        }
        x
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::hint::black_box(x)
    }
}

thread_local! {
    /// Each thread's queue of touching pairs for the lane law ([`PairPass::block_lanes`]).
    static QUEUE_OF_THREAD: std::cell::UnsafeCell<Queue> =
        const { std::cell::UnsafeCell::new(Queue::new()) };
}

impl PairPass<'_> {
    /// Pair forces for owners `lo..hi`: force and torque on i summed in row order into
    /// `fb`/`tb` (indexed i - lo; meaningful only for rows with partners, the others are left
    /// as they were or zeroed), j's share into `outs`; in a [`dilute`](Self::dilute) pass the
    /// touch flags `tf` are set (1 touching, 0 not) and the `outs` of the pairs that do not
    /// touch are left as they were, else those are stored as zero (the pair-by-pair law, used
    /// for epsd, does both); returns (touching pairs, the worst contacts by pair index).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn block(
        &self,
        lo: usize,
        hi: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        outs: &mut [PairForce],
        tf: &mut [u8],
        hs: &mut [[f64; 3]],
        hr: &mut [[f64; 3]],
    ) -> BlockResult {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 presence was checked at run time (avx2_available).
            return unsafe { self.block_avx2(lo, hi, fb, tb, outs, tf, hs, hr) };
        }
        self.block_dispatch(lo, hi, fb, tb, outs, tf, hs, hr)
    }

    /// Monomorphised on the loop-invariant model switches (rolling model, history update), so
    /// the contact law has no run-time branches on them.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_dispatch(
        &self,
        lo: usize,
        hi: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        outs: &mut [PairForce],
        tf: &mut [u8],
        hs: &mut [[f64; 3]],
        hr: &mut [[f64; 3]],
    ) -> BlockResult {
        match (self.settings.rolling, self.settings.update_history) {
            (RollingModel::None, true) => {
                self.block_roll::<ROLL_NONE, true>(lo, hi, fb, tb, outs, tf, hs, hr)
            }
            (RollingModel::None, false) => {
                self.block_roll::<ROLL_NONE, false>(lo, hi, fb, tb, outs, tf, hs, hr)
            }
            (RollingModel::Cdt, true) => {
                self.block_roll::<ROLL_CDT, true>(lo, hi, fb, tb, outs, tf, hs, hr)
            }
            (RollingModel::Cdt, false) => {
                self.block_roll::<ROLL_CDT, false>(lo, hi, fb, tb, outs, tf, hs, hr)
            }
            (RollingModel::Epsd, true) => {
                self.block_roll::<ROLL_EPSD, true>(lo, hi, fb, tb, outs, tf, hs, hr)
            }
            (RollingModel::Epsd, false) => {
                self.block_roll::<ROLL_EPSD, false>(lo, hi, fb, tb, outs, tf, hs, hr)
            }
        }
    }

    /// One model combination, monomorphised also on periodicity (the non-periodic loop is
    /// exactly the one without periodic support).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_roll<const ROLL: u8, const UPDATE: bool>(
        &self,
        lo: usize,
        hi: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        outs: &mut [PairForce],
        tf: &mut [u8],
        hs: &mut [[f64; 3]],
        hr: &mut [[f64; 3]],
    ) -> BlockResult {
        // epsd (rolling history) keeps the pair-by-pair law; the others run on lanes
        if ROLL == ROLL_EPSD {
            if self.per.is_some() {
                self.block_impl::<ROLL, UPDATE, true>(lo, hi, fb, tb, outs, tf, hs, hr)
            } else {
                self.block_impl::<ROLL, UPDATE, false>(lo, hi, fb, tb, outs, tf, hs, hr)
            }
        } else {
            match (self.per.is_some(), self.dilute) {
                (true, true) => {
                    self.block_lanes::<ROLL, UPDATE, true, true>(lo, hi, fb, tb, outs, tf, hs)
                }
                (true, false) => {
                    self.block_lanes::<ROLL, UPDATE, true, false>(lo, hi, fb, tb, outs, tf, hs)
                }
                (false, true) => {
                    self.block_lanes::<ROLL, UPDATE, false, true>(lo, hi, fb, tb, outs, tf, hs)
                }
                (false, false) => {
                    self.block_lanes::<ROLL, UPDATE, false, false>(lo, hi, fb, tb, outs, tf, hs)
                }
            }
        }
    }

    /// [`Self::block_impl`] for ROLL [`ROLL_NONE`] or [`ROLL_CDT`] with the contact law on
    /// lanes of four pairs ([`pair_lanes`]): the reach test per pair (pairs out of reach get a
    /// zero force and lose their history, as there), the touching pairs queued and evaluated
    /// four at a time, their forces summed per owner in pair order. Same operations per pair
    /// in the same order, hence the same bits as the pair-by-pair loop.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_lanes<const ROLL: u8, const UPDATE: bool, const PER: bool, const DILUTE: bool>(
        &self,
        lo: usize,
        hi: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        outs: &mut [PairForce],
        tf: &mut [u8],
        hs: &mut [[f64; 3]],
    ) -> BlockResult {
        let PairPass {
            x,
            v,
            omega,
            radius,
            mass,
            material,
            partners,
            pair_i,
            offsets,
            rows,
            n,
            settings,
            table,
            single_pc,
            per,
            ..
        } = *self;
        let pbox = if PER {
            per.expect("PER is set only with periodic axes")
        } else {
            Periodic::NONE
        };
        assert!(pair_i.len() == partners.len());
        let inp = LawInputs {
            v,
            omega,
            radius,
            mass,
            material,
            table,
            single: single_pc.map(ConstLanes::splat),
            limit_force: settings.limit_force,
            dt: settings.dt,
        };
        let mut nc = 0usize;
        let mut worst = Worst::NONE;
        let base = offsets[lo.min(rows)];
        // what the unchecked accesses below and in the queue rely on
        assert!(outs.len() >= offsets[hi.min(rows)] - base && hs.len() == outs.len());
        assert!(tf.len() == outs.len());
        assert!(fb.len() >= hi.min(rows).saturating_sub(lo) && tb.len() == fb.len());
        // The thread's queue, used through a pointer taken out of `LocalKey::with`: a block body
        // inside the `with` closure would be one function shared by the generic and the AVX2
        // copy of this pass (compiled without AVX2), and a queue on the stack would be zeroed
        // for every block (10 kB, 11 % of a dense step's instructions under callgrind).
        // SAFETY: only this function uses QUEUE_OF_THREAD, and it neither recurses nor yields
        // to rayon (no work can be stolen onto this thread while the reference lives).
        let q: &mut Queue = unsafe { &mut *QUEUE_OF_THREAD.with(|c| c.get()) };
        q.len = 0;
        let hi_r = hi.min(rows);
        // every row of the block starts from +0.0 (the queue adds each row's forces in pair
        // order, as block_impl; rows without partners are ignored by the gather pass)
        fb[..hi_r.saturating_sub(lo)].fill([0.0; 3]);
        tb[..hi_r.saturating_sub(lo)].fill([0.0; 3]);
        // The reach test, one flat loop over the block's pairs with the owner from the owner
        // index, fills the queue until it is full, then the queue is evaluated. No branch in it
        // depends on the pair: every pair is written to the next queue slot, which advances only
        // for a touching pair, and every pair's force is zeroed (a touching pair's is written
        // by the flush). In a dense bed about half the listed pairs touch, in no pattern a
        // predictor can learn: the branch on the reach test and the ends of the owner rows
        // (a nested loop) were mispredicted ~1.3 times per touching pair (callgrind
        // --branch-sim), ~15-20 cycles each. The fill loop holds no flush (inlined there, the
        // lane law made LLVM keep the loop's pointers and counters on the stack).
        let end = offsets[hi_r.max(lo.min(rows))];
        let mut k = base;
        loop {
            let mut s = q.len;
            while k < end && s < QUEUE {
                // SAFETY: base <= k < end <= partners.len() == pair_i.len(); partners and
                // owners are indices of particles (< n), checked when the list is built and
                // when a checkpoint is restored; kb < outs.len() == hs.len() (asserted above).
                let (i, j) = unsafe {
                    (
                        *pair_i.get_unchecked(k) as usize,
                        *partners.get_unchecked(k) as usize,
                    )
                };
                debug_assert!(i < n && j < n && (lo..hi_r).contains(&i));
                let (xi, ri) = unsafe { (*x.get_unchecked(i), *radius.get_unchecked(i)) };
                let (xj, rj) = unsafe { (*x.get_unchecked(j), *radius.get_unchecked(j)) };
                let d = if PER {
                    pbox.min_image(sub(xi, xj))
                } else {
                    sub(xi, xj)
                };
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let radsum = ri + rj;
                let kb = k - base;
                k += 1;
                debug_assert!(kb < outs.len() && kb < hs.len());
                let touch = r2 < radsum * radsum;
                // dilute: the gather pass reads the force of a pair only where its flag is set
                // (a touching pair's force is written by the flush), so no zero force is stored
                // for the others (nearly every listed pair of a dilute pour); dense: every
                // pair's force is read, the others' stored as zero (monomorphised: a branch
                // on the mode here cost ~4 instructions a pair).
                if DILUTE {
                    unsafe { *tf.get_unchecked_mut(kb) = u8::from(touch) };
                } else {
                    unsafe { *outs.get_unchecked_mut(kb) = PairForce::default() };
                }
                // a pair out of reach loses its history (`if vec_is_set(h) { *h = [0.0; 3] }`
                // there). The branch is on the combined condition, rarely true (a contact that
                // opened this step), so it is predicted; the condition passes through
                // `opaque` so that LLVM cannot split it into a branch on `touch` (unpredictable)
                // and one on `set`, as it did with a plain `if !touch && set`. The bit mask
                // used instead before (the same values) cost ~19 instructions per pair.
                let h = unsafe { hs.get_unchecked_mut(kb) };
                if opaque(u64::from(!touch & vec_is_set(h))) != 0 {
                    *h = [0.0; 3];
                }
                // SAFETY: s < QUEUE (the loop condition).
                unsafe {
                    *q.k.get_unchecked_mut(s) = kb as u32;
                    *q.i.get_unchecked_mut(s) = i as u32;
                    *q.j.get_unchecked_mut(s) = j as u32;
                    *q.d[0].get_unchecked_mut(s) = d[0];
                    *q.d[1].get_unchecked_mut(s) = d[1];
                    *q.d[2].get_unchecked_mut(s) = d[2];
                    *q.r2.get_unchecked_mut(s) = r2;
                }
                s += usize::from(touch);
            }
            q.len = s;
            nc += q.flush::<ROLL, UPDATE>(&inp, lo, base, fb, tb, outs, hs, &mut worst);
            if k >= end {
                break;
            }
        }
        (nc, worst)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn block_avx2(
        &self,
        lo: usize,
        hi: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        outs: &mut [PairForce],
        tf: &mut [u8],
        hs: &mut [[f64; 3]],
        hr: &mut [[f64; 3]],
    ) -> BlockResult {
        self.block_dispatch(lo, hi, fb, tb, outs, tf, hs, hr)
    }

    /// ROLL: [`ROLL_NONE`], [`ROLL_CDT`] or [`ROLL_EPSD`] (must match `settings`); UPDATE = settings.update_history;
    /// PER: `per` is Some (minimum-image separations).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_impl<const ROLL: u8, const UPDATE: bool, const PER: bool>(
        &self,
        lo: usize,
        hi: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        outs: &mut [PairForce],
        tf: &mut [u8],
        hs: &mut [[f64; 3]],
        hr: &mut [[f64; 3]],
    ) -> BlockResult {
        let PairPass {
            x,
            v,
            omega,
            radius,
            mass,
            material,
            partners,
            offsets,
            rows,
            n,
            epsd,
            settings,
            table,
            single_pc,
            per,
            ..
        } = *self;
        let pbox = if PER {
            per.expect("PER is set only with periodic axes")
        } else {
            Periodic::NONE
        };
        let settings = settings.fixed::<ROLL, UPDATE>();
        let epsd = epsd && ROLL == ROLL_EPSD;
        if ROLL == ROLL_EPSD {
            assert!(hr.len() == hs.len());
        }
        assert!(tf.len() == outs.len());
        let mut nc = 0usize;
        let mut worst = Worst::NONE;
        let dt = settings.dt;
        let base = offsets[lo.min(rows)];
        // rows without partners (most grains of a dilute pour) are skipped: nothing is
        // loaded or stored for them (the gather pass takes their own-pair sums as zero)
        for i in lo..hi.min(rows) {
            if offsets[i] != offsets[i + 1] {
                let mut fa = [0.0; 3];
                let mut ta = [0.0; 3];
                let (xi, ri, mati) = (x[i], radius[i], material[i]);
                let si = Sphere {
                    r: ri,
                    m: mass[i],
                    v: v[i],
                    w: omega[i],
                };
                let (k0, k1) = (offsets[i], offsets[i + 1]);
                let row = outs[k0 - base..k1 - base]
                    .iter_mut()
                    .zip(hs[k0 - base..k1 - base].iter_mut())
                    .zip(partners[k0..k1].iter());
                // rolling history only for epsd (`hr` is empty otherwise; never touched then)
                let mut no_roll = [0.0; 3];
                for (k, ((out, h), &j)) in (k0..k1).zip(row) {
                    let hroll: &mut [f64; 3] = if ROLL == ROLL_EPSD {
                        // SAFETY: hr.len() == hs.len() (asserted above) and k - base < hs.len().
                        unsafe { hr.get_unchecked_mut(k - base) }
                    } else {
                        &mut no_roll
                    };
                    // SAFETY: partners are indices of particles (< n), checked when the
                    // list is built and when a checkpoint is restored.
                    let j = j as usize;
                    debug_assert!(j < n);
                    let xj = unsafe { *x.get_unchecked(j) };
                    let rj = unsafe { *radius.get_unchecked(j) };
                    let d = if PER {
                        pbox.min_image(sub(xi, xj))
                    } else {
                        sub(xi, xj)
                    };
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    let radsum = ri + rj;
                    // SAFETY: tf.len() == outs.len() (asserted above) and k - base < outs.len().
                    unsafe { *tf.get_unchecked_mut(k - base) = u8::from(r2 < radsum * radsum) };
                    if r2 >= radsum * radsum {
                        *out = PairForce::default();
                        if ROLL == ROLL_EPSD {
                            if vec_is_set(h) || vec_is_set(hroll) {
                                *h = [0.0; 3];
                                *hroll = [0.0; 3];
                            }
                        } else if vec_is_set(h) {
                            *h = [0.0; 3];
                        }
                        continue;
                    }
                    let r = r2.sqrt();
                    let delta = radsum - r;
                    let rinv = 1.0 / r;
                    let en = [d[0] * rinv, d[1] * rinv, d[2] * rinv];
                    let sj = Sphere {
                        r: rj,
                        m: unsafe { *mass.get_unchecked(j) },
                        v: unsafe { *v.get_unchecked(j) },
                        w: unsafe { *omega.get_unchecked(j) },
                    };
                    let input = ContactInput::pair(en, delta, &si, &sj, epsd);
                    let pc = match single_pc {
                        Some(pc) => pc,
                        None => table.get(mati, unsafe { *material.get_unchecked(j) }),
                    };
                    let o = contact::evaluate(pc, &settings, &input, h, hroll);
                    for dd in 0..3 {
                        fa[dd] += o.force_i[dd];
                        ta[dd] += o.torque_i[dd];
                    }
                    *out = PairForce {
                        fi: o.force_i,
                        tj: o.torque_j,
                    };
                    nc += 1;
                    let inv_small = 1.0 / ri.min(rj);
                    let vr = input.vr;
                    let vn = vr[0] * en[0] + vr[1] * en[1] + vr[2] * en[2];
                    worst.note(delta * inv_small, contact_severity(vn, inv_small, dt), k);
                }
                fb[i - lo] = fa;
                tb[i - lo] = ta;
            }
        }
        (nc, worst)
    }
}

#[cfg(test)]
mod tests;
