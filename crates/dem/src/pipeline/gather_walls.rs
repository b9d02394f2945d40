//! The wall contacts of the gather pass: which walls a grain touches, and their law, four
//! contacts at a time on lanes ([`super::lane_law`]; rolling none or cdt) or one at a time
//! (epsd, whose rolling history is not on lanes).
//!
//! Why lanes: one wall contact at a time the law is a chain of dependent square roots and
//! divisions (~270 instructions) behind a branch on whether the wall touches. The gather pass
//! finds the touching walls as before (exact plane pre-test, the wall's own contact test, the
//! history of a wall no longer touching reset), queues them in (particle, wall) order with
//! their shear histories, and evaluates the queue in lanes of four:
//! `contact::ContactInput::wall` and `contact::evaluate` operation for operation, so each lane
//! has the scalar bits. The sums are then added in queue order, each particle's walls in wall
//! order as the scalar loop adds them, and the worst contacts are noted contact by contact in
//! the same order (the largest value wins, ties the lower particle), so forces, histories and
//! the verdict are the same bits (`tests/wall_lanes_bit_identical.rs`). Half of the wall time
//! was waiting for the histories (240 B a grain in a box, mostly not in cache): they are asked
//! for early ([`prefetch_histories`]) and read when queued, not in the law.

use super::checks::contact_severity;
use super::forces::Worst;
use super::gather_pass::{GatherPass, GATHER_BLOCK};
use super::lane_law::*;
use crate::config::RollingModel;
use crate::contact::{self, ContactHistory, ContactInput, Sphere, ROLL_CDT, ROLL_EPSD, ROLL_NONE};
use crate::material::MaterialTable;

/// Wall contacts a queue holds (a multiple of [`LANES`]); it is evaluated when fewer than
/// [`MAX_WALLS`] places are left, so one particle's contacts always fit.
pub(super) const WALL_QUEUE: usize = 64;
/// The most walls one particle can touch (the wall masks have 8 bits).
const MAX_WALLS: usize = 8;
// the visit list holds a grain's place in its block in a byte
const _: () = assert!(GATHER_BLOCK <= 256);

/// A block's queued wall contacts and their results (slot q: the q-th contact in
/// (particle, wall) order since the last evaluation).
pub(super) struct WallQueue {
    /// Particle, relative to the block's first.
    k: [u32; WALL_QUEUE],
    /// Its history in the block's wall histories (particle × walls + wall).
    slot: [u32; WALL_QUEUE],
    /// Unit normal from the wall to the particle.
    en: [[f64; WALL_QUEUE]; 3],
    /// Overlap, m.
    delta: [f64; WALL_QUEUE],
    /// Shear history before the law, m (read when queued, see the module doc).
    sh0: [[f64; WALL_QUEUE]; 3],
    len: usize,
    fi: [[f64; WALL_QUEUE]; 3],
    ti: [[f64; WALL_QUEUE]; 3],
    sh: [[f64; WALL_QUEUE]; 3],
    vn: [f64; WALL_QUEUE],
    /// The grains of a block with walls to visit: (grain in the block, candidate walls), kept
    /// here so that a block need not zero a list of its own.
    pub(super) visit: [(u8, u8); GATHER_BLOCK],
}

/// What the wall law reads besides the queue: the block's particles (slices indexed by the
/// queue's particle), the constants and the wall motion.
pub(super) struct WallInputs<'a> {
    pub(super) radius: &'a [f64],
    pub(super) mass: &'a [f64],
    pub(super) material: &'a [u32],
    pub(super) v: &'a [[f64; 3]],
    pub(super) omega: &'a [[f64; 3]],
    pub(super) table: &'a MaterialTable,
    /// Material index of the walls.
    pub(super) wall_material: u32,
    /// Wall velocity, m/s.
    pub(super) wall_vel: [f64; 3],
    pub(super) limit_force: bool,
    /// Time step, s.
    pub(super) dt: f64,
    /// Index of the block's first particle (where the worst contacts are noted).
    pub(super) lo: usize,
}

/// Where the results go: the block's sums (indexed by the queue's particle) and wall
/// histories, the worst contacts.
pub(super) struct WallSums<'b> {
    pub(super) f: &'b mut [[f64; 3]],
    pub(super) torque: &'b mut [[f64; 3]],
    pub(super) hist: &'b mut [ContactHistory],
    pub(super) worst: &'b mut Worst,
}

thread_local! {
    /// Each thread's wall queue (a queue on the stack would be zeroed for every block).
    static WALL_QUEUE_OF_THREAD: std::cell::UnsafeCell<WallQueue> =
        const { std::cell::UnsafeCell::new(WallQueue::new()) };
}

/// True when the walls of a pass with this rolling model run on lanes (none, cdt).
pub(super) fn on_lanes(rolling: RollingModel) -> bool {
    rolling != RollingModel::Epsd
}

/// This thread's wall queue, emptied.
///
/// Taken out of `LocalKey::with` as a pointer (as the pair pass's queue): a block body inside
/// the `with` closure, or a closure handed the queue, is compiled as a function of its own,
/// outside the gather pass's AVX2 copy (the wall loop cost 5 % of a step more that way).
///
/// # Safety
/// The caller must not hold two of these references at once: a gather block takes it once, and
/// nothing while it holds it recurses into the gather pass or yields to rayon (no other block
/// can start on this thread).
#[inline(always)]
pub(super) unsafe fn thread_queue() -> &'static mut WallQueue {
    // SAFETY: the pointer is this thread's own queue, alive as long as the thread; exclusive by
    // the caller's contract.
    let q: &mut WallQueue = unsafe { &mut *WALL_QUEUE_OF_THREAD.with(|c| c.get()) };
    q.len = 0;
    q
}

impl WallQueue {
    const fn new() -> Self {
        WallQueue {
            k: [0; WALL_QUEUE],
            slot: [0; WALL_QUEUE],
            en: [[0.0; WALL_QUEUE]; 3],
            delta: [0.0; WALL_QUEUE],
            sh0: [[0.0; WALL_QUEUE]; 3],
            len: 0,
            fi: [[0.0; WALL_QUEUE]; 3],
            ti: [[0.0; WALL_QUEUE]; 3],
            sh: [[0.0; WALL_QUEUE]; 3],
            vn: [0.0; WALL_QUEUE],
            visit: [(0, 0); GATHER_BLOCK],
        }
    }

    /// Queue the contact of particle `k` (of the block) with the wall whose history is `slot`
    /// and holds the shear displacement `shear`.
    #[inline(always)]
    pub(super) fn push(
        &mut self,
        k: usize,
        slot: usize,
        en: [f64; 3],
        delta: f64,
        shear: [f64; 3],
    ) {
        let q = self.len;
        assert!(q < WALL_QUEUE);
        self.k[q] = k as u32;
        self.slot[q] = slot as u32;
        for c in 0..3 {
            self.en[c][q] = en[c];
            self.sh0[c][q] = shear[c];
        }
        self.delta[q] = delta;
        self.len = q + 1;
    }

    /// True when another particle's contacts might not fit: evaluate first.
    #[inline(always)]
    pub(super) fn nearly_full(&self) -> bool {
        self.len + MAX_WALLS > WALL_QUEUE
    }

    /// Evaluate the queued contacts (ROLL: none or cdt, `rolling` of the pass; `update`: the
    /// history switch), add their forces to `out`, and empty the queue; returns the number
    /// of contacts. In the AVX2 copy when `avx2` (AVX2 checked at run time by the caller).
    #[inline(always)]
    pub(super) fn flush(
        &mut self,
        inp: &WallInputs<'_>,
        out: &mut WallSums<'_>,
        rolling: RollingModel,
        update: bool,
        avx2: bool,
    ) -> usize {
        if self.len == 0 {
            return 0;
        }
        macro_rules! go {
            ($r:ident, $u:literal) => {{
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: AVX2 presence was checked at run time (avx2_available).
                    return unsafe { self.flush_avx2::<$r, $u>(inp, out) };
                }
                self.flush_plain::<$r, $u>(inp, out)
            }};
        }
        match (rolling, update) {
            (RollingModel::None, true) => go!(ROLL_NONE, true),
            (RollingModel::None, false) => go!(ROLL_NONE, false),
            (RollingModel::Cdt, true) => go!(ROLL_CDT, true),
            (RollingModel::Cdt, false) => go!(ROLL_CDT, false),
            (RollingModel::Epsd, _) => unreachable!("epsd walls use the scalar law"),
        }
    }

    #[inline(never)]
    fn flush_plain<const ROLL: u8, const UPDATE: bool>(
        &mut self,
        inp: &WallInputs<'_>,
        out: &mut WallSums<'_>,
    ) -> usize {
        self.flush_impl::<ROLL, UPDATE>(inp, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(never)]
    #[target_feature(enable = "avx2")]
    unsafe fn flush_avx2<const ROLL: u8, const UPDATE: bool>(
        &mut self,
        inp: &WallInputs<'_>,
        out: &mut WallSums<'_>,
    ) -> usize {
        self.flush_impl::<ROLL, UPDATE>(inp, out)
    }

    #[inline(always)]
    fn flush_impl<const ROLL: u8, const UPDATE: bool>(
        &mut self,
        inp: &WallInputs<'_>,
        out: &mut WallSums<'_>,
    ) -> usize {
        let nq = self.len;
        let m = inp.radius.len();
        // what the unchecked reads below rely on
        assert!(inp.mass.len() == m && inp.material.len() == m);
        assert!(inp.v.len() == m && inp.omega.len() == m);
        assert!(out.f.len() == m && out.torque.len() == m);
        let groups = nq.div_ceil(LANES);
        // pad the last group with copies of the last contact (results not used)
        for q in nq..groups * LANES {
            self.k[q] = self.k[nq - 1];
            self.slot[q] = self.slot[nq - 1];
            for c in 0..3 {
                self.en[c][q] = self.en[c][nq - 1];
                self.sh0[c][q] = self.sh0[c][nq - 1];
            }
            self.delta[q] = self.delta[nq - 1];
        }
        let single = inp.table.single().map(ConstLanes::splat);
        for g in 0..groups {
            self.group::<ROLL, UPDATE>(inp, single, g * LANES);
        }
        // in queue (= particle, then wall) order
        for q in 0..nq {
            let k = self.k[q] as usize;
            assert!(k < m);
            let (fa, ta) = (&mut out.f[k], &mut out.torque[k]);
            for c in 0..3 {
                fa[c] += self.fi[c][q];
                ta[c] += self.ti[c][q];
            }
            // also without UPDATE: a slipping contact rescales its history (as the scalar law)
            out.hist[self.slot[q] as usize].shear = [self.sh[0][q], self.sh[1][q], self.sh[2][q]];
            let inv_r = 1.0 / inp.radius[k];
            let sev = contact_severity(self.vn[q], inv_r, inp.dt);
            out.worst.note(self.delta[q] * inv_r, sev, inp.lo + k);
        }
        self.len = 0;
        nq
    }

    /// The law for queue slots `q0..q0 + LANES`, results into the queue's result arrays.
    #[inline(always)]
    fn group<const ROLL: u8, const UPDATE: bool>(
        &mut self,
        inp: &WallInputs<'_>,
        single: Option<ConstLanes>,
        q0: usize,
    ) {
        let kk: [usize; LANES] = std::array::from_fn(|l| self.k[q0 + l] as usize);
        // bounds-checked loads: four per lane and field, a small share of the law's work
        let ld = |a: &[f64]| -> V { kk.map(|k| a[k]) };
        let ld3 = |r: [[f64; 3]; LANES]| -> [V; 3] {
            [
                [r[0][0], r[1][0], r[2][0], r[3][0]],
                [r[0][1], r[1][1], r[2][1], r[3][1]],
                [r[0][2], r[1][2], r[2][2], r[3][2]],
            ]
        };
        let lane = |a: &[f64; WALL_QUEUE]| -> V { std::array::from_fn(|l| a[q0 + l]) };
        let pc = match single {
            Some(c) => c,
            None => {
                ConstLanes::gather(kk.map(|k| inp.table.get(inp.material[k], inp.wall_material)))
            }
        };
        let (ri, mi) = (ld(inp.radius), ld(inp.mass));
        let en = [lane(&self.en[0]), lane(&self.en[1]), lane(&self.en[2])];
        let delta = lane(&self.delta);
        // ContactInput::wall: R* = r_i, m* = m_i, c_j = 0, w_j = 0, the cdt lever c_i
        let c_i = sub(ri, mul(splat(0.5), delta));
        let vi = ld3(kk.map(|k| inp.v[k]));
        let wv = inp.wall_vel;
        let vr = [
            sub(vi[0], splat(wv[0])),
            sub(vi[1], splat(wv[1])),
            sub(vi[2], splat(wv[2])),
        ];
        let (r_eff, m_eff, c_j) = (ri, mi, splat(0.0));
        let w_i = ld3(kk.map(|k| inp.omega[k]));
        let w_j = [splat(0.0); 3];
        let shear0 = [lane(&self.sh0[0]), lane(&self.sh0[1]), lane(&self.sh0[2])];
        lane_law!(ROLL, UPDATE, pc, inp.limit_force, inp.dt;
            en, delta, r_eff, m_eff, c_i, c_j, vr, w_i, w_j, c_i, shear0
            => vn, force_i, torque_i, torque_j, shear);
        let _ = torque_j; // a wall takes no torque
        for l in 0..LANES {
            let q = q0 + l;
            for c in 0..3 {
                self.fi[c][q] = force_i[c][l];
                self.ti[c][q] = torque_i[c][l];
                self.sh[c][q] = shear[c][l];
            }
            self.vn[q] = vn[l];
        }
    }
}

/// The wall contacts of one grain (the gather pass's wall loop).
impl GatherPass<'_> {
    /// Wall contacts of particle i (x in the wall rest frame): forces and torques added to
    /// `fa`, `ta`, histories `wh` and the history mask updated; returns (largest overlap /
    /// radius, touching walls) when it touches a wall. Only the walls with a bit in `cand` are
    /// visited (the others neither touch nor hold a history: nothing to do for them).
    ///
    /// Dispatches to a copy monomorphised on the rolling model and the history switch, in an
    /// AVX2 build when the CPU has it (as the pair pass): the wall law was a plain SSE2
    /// function with run-time model branches, ~440 instructions per wall contact against
    /// ~290 per pair contact, and 16 % of a settled 1000-grain bed. Same operations in the
    /// same order, hence the same bits.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn walls_of(
        &self,
        xr: [f64; 3],
        ri: f64,
        mi: f64,
        mati: u32,
        v_i: [f64; 3],
        w_i: [f64; 3],
        wh: &mut [ContactHistory],
        mask: &mut u8,
        fa: &mut [f64; 3],
        ta: &mut [f64; 3],
        cand: u8,
    ) -> Option<(f64, f64, usize)> {
        macro_rules! go {
            ($r:ident, $u:literal) => {{
                #[cfg(target_arch = "x86_64")]
                if self.avx2 {
                    // SAFETY: AVX2 presence was checked at run time (avx2_available).
                    return unsafe {
                        self.walls_avx2::<$r, $u>(
                            xr, ri, mi, mati, v_i, w_i, wh, mask, fa, ta, cand,
                        )
                    };
                }
                self.walls_plain::<$r, $u>(xr, ri, mi, mati, v_i, w_i, wh, mask, fa, ta, cand)
            }};
        }
        match (self.settings.rolling, self.settings.update_history) {
            (RollingModel::None, true) => go!(ROLL_NONE, true),
            (RollingModel::None, false) => go!(ROLL_NONE, false),
            (RollingModel::Cdt, true) => go!(ROLL_CDT, true),
            (RollingModel::Cdt, false) => go!(ROLL_CDT, false),
            (RollingModel::Epsd, true) => go!(ROLL_EPSD, true),
            (RollingModel::Epsd, false) => go!(ROLL_EPSD, false),
        }
    }

    /// Queue the walls among `cand` that particle `k` (at `xr` in the wall rest frame, radius
    /// `ri`) touches, in wall order, with their histories' slots in the block; a wall with a
    /// history that no longer touches has it reset, as in [`Self::walls_of`].
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn queue_walls(
        &self,
        q: &mut WallQueue,
        k: usize,
        nwb: usize,
        xr: [f64; 3],
        ri: f64,
        wh: &mut [ContactHistory],
        mask: &mut u8,
        cand: u8,
    ) {
        visit_walls(self.walls, cand, xr, ri, wh, mask, |wk, h, en, delta| {
            q.push(k, k * nwb + wk, en, delta, h.shear);
        });
    }

    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn walls_plain<const ROLL: u8, const UPDATE: bool>(
        &self,
        xr: [f64; 3],
        ri: f64,
        mi: f64,
        mati: u32,
        v_i: [f64; 3],
        w_i: [f64; 3],
        wh: &mut [ContactHistory],
        mask: &mut u8,
        fa: &mut [f64; 3],
        ta: &mut [f64; 3],
        cand: u8,
    ) -> Option<(f64, f64, usize)> {
        self.walls_impl::<ROLL, UPDATE>(xr, ri, mi, mati, v_i, w_i, wh, mask, fa, ta, cand)
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(never)]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn walls_avx2<const ROLL: u8, const UPDATE: bool>(
        &self,
        xr: [f64; 3],
        ri: f64,
        mi: f64,
        mati: u32,
        v_i: [f64; 3],
        w_i: [f64; 3],
        wh: &mut [ContactHistory],
        mask: &mut u8,
        fa: &mut [f64; 3],
        ta: &mut [f64; 3],
        cand: u8,
    ) -> Option<(f64, f64, usize)> {
        self.walls_impl::<ROLL, UPDATE>(xr, ri, mi, mati, v_i, w_i, wh, mask, fa, ta, cand)
    }

    /// ROLL: [`ROLL_NONE`], [`ROLL_CDT`] or [`ROLL_EPSD`] (must match `settings`); UPDATE = settings.update_history.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn walls_impl<const ROLL: u8, const UPDATE: bool>(
        &self,
        xr: [f64; 3],
        ri: f64,
        mi: f64,
        mati: u32,
        v_i: [f64; 3],
        w_i: [f64; 3],
        wh: &mut [ContactHistory],
        mask: &mut u8,
        fa: &mut [f64; 3],
        ta: &mut [f64; 3],
        cand: u8,
    ) -> Option<(f64, f64, usize)> {
        let mut touching = 0usize;
        let mut worst = 0.0f64;
        let mut worst_sev = 0.0f64;
        visit_walls(self.walls, cand, xr, ri, wh, mask, |_, h, en, delta| {
            let si = Sphere {
                r: ri,
                m: mi,
                v: v_i,
                w: w_i,
            };
            let input = ContactInput::wall(en, delta, &si, self.wall_vel);
            let pc = self.table.get(mati, self.wm);
            let settings = self.settings.fixed::<ROLL, UPDATE>();
            let o = contact::evaluate(pc, &settings, &input, &mut h.shear, &mut h.roll);
            for d in 0..3 {
                fa[d] += o.force_i[d];
                ta[d] += o.torque_i[d];
            }
            touching += 1;
            let inv_r = 1.0 / ri;
            worst = worst.max(delta * inv_r);
            let vr = input.vr;
            let vn = vr[0] * en[0] + vr[1] * en[1] + vr[2] * en[2];
            worst_sev = worst_sev.max(contact_severity(vn, inv_r, self.settings.dt));
        });
        (touching > 0).then_some((worst, worst_sev, touching))
    }
}

/// Visits the walls among `cand` (bits, wall order: the order of the force sums) for a grain
/// at `xr` (wall rest frame) of radius `ri`: a wall it touches gets its mask bit set and
/// `touch(wall, its history, unit normal from the wall, overlap)`; a wall with a history that it
/// no longer touches has the history reset and the bit cleared. Bits past the last wall are
/// ignored (`cand` = `u8::MAX` for a non-box container).
#[inline(always)]
fn visit_walls(
    walls: &[crate::walls::WallShape],
    cand: u8,
    xr: [f64; 3],
    ri: f64,
    wh: &mut [ContactHistory],
    mask: &mut u8,
    mut touch: impl FnMut(usize, &mut ContactHistory, [f64; 3], f64),
) {
    // only the candidate walls: a loop over all walls tested each bit (~12 instructions per
    // wall, ~60 per visited grain of a box)
    let mut rest = cand;
    while rest != 0 {
        let wk = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        let (Some(w), Some(h)) = (walls.get(wk), wh.get_mut(wk)) else {
            break;
        };
        let bit = 1u8 << wk;
        match w.contact(xr, ri) {
            None => {
                if *mask & bit != 0 {
                    *h = ContactHistory::default();
                    *mask &= !bit;
                }
            }
            Some((en, delta)) => {
                *mask |= bit;
                touch(wk, h, en, delta);
            }
        }
    }
}

/// Asks for the cache lines of the histories `wh` whose bits are set in `mask` (a hint: no
/// effect on any value).
#[inline(always)]
pub(super) fn prefetch_histories(mask: u8, wh: &[ContactHistory]) {
    let mut rest = mask;
    while rest != 0 {
        let wk = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        if let Some(h) = wh.get(wk) {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a prefetch of a valid reference's address reads and writes nothing.
            unsafe {
                use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
                _mm_prefetch::<_MM_HINT_T0>((h as *const ContactHistory).cast::<i8>());
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = h;
        }
    }
}
