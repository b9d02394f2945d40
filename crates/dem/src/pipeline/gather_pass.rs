//! The per-particle pass: body forces and drag, the pair forces gathered in a fixed order, the
//! walls (their contacts: [`super::gather_walls`]), the second half kick with the state check,
//! and (fused) the next step's first half kick and drift.

use super::forces::Worst;
use super::gather_walls;
use super::pair_pass::PairForce;
use super::sub;
use crate::contact::{ContactHistory, ContactSettings};
use crate::fluid;
use crate::integrate::Top2;
use crate::material::MaterialTable;
use crate::periodic::Periodic;
use crate::walls::EscapeTest;
use std::marker::PhantomData;

/// Particles per task of the gather (+ walls + final kick) pass: 128 (was 256) gives a
/// 1000-grain bed 8 tasks, so that work stealing can even out grains near walls (several wall
/// contacts) against grains in the interior.
pub(super) const GATHER_BLOCK: usize = 128;

/// The pair forces a gather reads: `Simulation::pair_out` (the zero slot, then each pair's
/// share for its partner) and `pair_touch` (a flag per pair, read in a
/// [`dilute`](GatherPass::dilute) pass: where clear, the pair's force is the zero slot), as
/// raw parts, because in a sweep (`sweep`) a chunk's grains may be gathered while other threads
/// still write the forces of pairs those grains do not have: a slice over the whole buffer
/// would claim those too. Reads go through [`force`](Self::force) and
/// [`touched`](Self::touched) one element at a time.
#[derive(Clone, Copy)]
pub(super) struct PairShares<'a> {
    out: *const PairForce,
    touch: *const u8,
    /// Pairs `first..owned` may be read (and the zero slot).
    first: usize,
    owned: usize,
    _buffers: PhantomData<&'a [PairForce]>,
}

// SAFETY: the parts are only read, and only the elements the constructor's contract says are
// written before and not written while the value lives ([`PairShares::from_raw`]).
unsafe impl Send for PairShares<'_> {}
unsafe impl Sync for PairShares<'_> {}

impl<'a> PairShares<'a> {
    /// None readable (the gather's template before the pair pass has run).
    pub(super) const NONE: PairShares<'static> = PairShares {
        out: std::ptr::null(),
        touch: std::ptr::null(),
        first: 0,
        owned: 0,
        _buffers: PhantomData,
    };

    /// The whole buffers, every pair readable (the two passes: the pair pass is done).
    pub(super) fn whole(out: &'a [PairForce], touch: &'a [u8]) -> Self {
        assert!(
            out.len() == touch.len() + 1,
            "the zero slot, then one force a pair"
        );
        PairShares {
            out: out.as_ptr(),
            touch: touch.as_ptr(),
            first: 0,
            owned: touch.len(),
            _buffers: PhantomData,
        }
    }

    /// Pairs `first..owned` of the buffers at `out` (the zero slot, then the pairs) and
    /// `touch`.
    ///
    /// # Safety
    /// `out` points at `owned + 1` or more forces and `touch` at `owned` or more flags, valid
    /// for `'a`; the zero slot and the forces and flags of the pairs `first..owned` are written
    /// before and not written during `'a`; and the value is given only to gathers of grains
    /// whose reverse entries are all pairs in `first..owned` ([`lowest_pair`] at
    /// least `first`, partners below the block end, so pairs below `owned`).
    pub(super) unsafe fn from_raw(
        out: *const PairForce,
        touch: *const u8,
        first: usize,
        owned: usize,
    ) -> Self {
        PairShares {
            out,
            touch,
            first,
            owned,
            _buffers: PhantomData,
        }
    }

    /// Pair k's touch flag (0 or 1).
    ///
    /// # Safety
    /// `first <= k < owned`.
    #[inline(always)]
    unsafe fn touched(&self, k: usize) -> u8 {
        debug_assert!(self.first <= k && k < self.owned);
        // SAFETY: k is readable (the caller), within the flags (from_raw / whole).
        unsafe { *self.touch.add(k) }
    }

    /// The force in slot `s`: 0, the zero slot, or k + 1 for pair k.
    ///
    /// # Safety
    /// `s == 0` or `first < s <= owned`.
    #[inline(always)]
    unsafe fn force(&self, s: usize) -> &'a PairForce {
        debug_assert!(s == 0 || (self.first < s && s <= self.owned));
        // SAFETY: slot s is readable (the caller), within the forces (from_raw / whole).
        unsafe { &*self.out.add(s) }
    }
}

/// Read-only inputs of the per-particle pass (body forces, reverse pairs, walls, final kick).
pub(super) struct GatherPass<'a> {
    /// The pair forces this pass may read: all of them (two passes), or (`sweep`) those of the
    /// pairs owned in or below the chunk being gathered.
    pub(super) pairs: PairShares<'a>,
    /// The pair pass ran dilute (set the touch flags, stored no zero forces).
    pub(super) dilute: bool,
    /// Row offsets of the pair list: a particle without own pairs has no pair-pass sums in
    /// `f`, `torque` (they are stale there) and starts from zero.
    pub(super) offsets: &'a [usize],
    pub(super) rows: usize,
    pub(super) rev_offsets: &'a [usize],
    /// Reverse entries [pair index, partner] by partner (`Simulation::rev_pairs`).
    pub(super) rev_pairs: &'a [[u32; 2]],
    pub(super) walls: &'a [crate::walls::WallShape],
    /// The walls as planes (a box container): pre-test of wall contact; None otherwise.
    pub(super) planes: Option<&'a [crate::walls::Plane]>,
    pub(super) body_coef: &'a [f64],
    pub(super) g: [f64; 3],
    pub(super) fluid: Option<&'a crate::config::FluidParams>,
    pub(super) wm: u32,
    pub(super) half_dt: f64,
    pub(super) escape: &'a EscapeTest,
    pub(super) nwb: usize,
    pub(super) x: &'a [[f64; 3]],
    pub(super) radius: &'a [f64],
    pub(super) mass: &'a [f64],
    pub(super) material: &'a [u32],
    pub(super) inv_mass: &'a [f64],
    pub(super) inv_inertia: &'a [f64],
    pub(super) off: [f64; 3],
    pub(super) wall_vel: [f64; 3],
    pub(super) table: &'a MaterialTable,
    pub(super) settings: ContactSettings,
    pub(super) kick: bool,
    /// Per particle: smallest distance of its surface from a wall at the last list build
    /// (None when not valid for the current particles), m.
    pub(super) wall_gap: Option<&'a [f64]>,
    /// Largest possible decrease of that distance since then: the largest particle
    /// displacement since the build (at most the skin, see [`Top2`]) plus
    /// the wall displacement since the build, m. A particle with gap > margin touches no wall.
    pub(super) gap_margin: f64,
    /// As [`PairPass::avx2`].
    ///
    /// [`PairPass::avx2`]: super::pair_pass::PairPass::avx2
    pub(super) avx2: bool,
    /// Evaluate the wall contacts four at a time ([`gather_walls`]; not with epsd).
    pub(super) wall_lanes: bool,
    /// Also do the first half kick and drift of the next step (into the `next` buffers,
    /// leaving v and omega of this step untouched: [`Simulation::compute_forces`]).
    ///
    /// [`Simulation::compute_forces`]: super::Simulation::compute_forces
    pub(super) fused: bool,
    /// Time step, s (fused drift).
    pub(super) dt: f64,
    /// Positions at the last list build (fused displacement check).
    pub(super) x_build: &'a [[f64; 3]],
    /// Periodic axes: the fused drift wraps positions, displacements are minimum images.
    pub(super) per: Option<&'a Periodic>,
}

/// (wall contacts, (largest wall overlap / radius, particle), lowest bad particle or MAX,
/// two largest squared displacements since the list build after the fused drift).
pub(super) type GatherResult = (usize, Worst, usize, Top2);

/// The result of no block, the start of a reduction over blocks.
pub(super) const NO_BLOCK: GatherResult = (0, Worst::NONE, usize::MAX, Top2::ZERO);

/// Two blocks' results as one: counts add, worst contacts and displacements merge exactly, the
/// lowest bad particle wins, so any order of merging gives the same result.
pub(super) fn merge_blocks(a: GatherResult, b: GatherResult) -> GatherResult {
    (a.0 + b.0, a.1.merge(b.1), a.2.min(b.2), a.3.merge(b.3))
}

/// Chunks of `Simulation::x_next`, `v_next`, `w_next`: this step's state advanced by the next
/// step's first half kick and drift (fused), or (a kick, not fused) v and omega after this
/// step's second half kick, which the caller swaps into the particles (x_next unused). The
/// pass never writes v and omega themselves, so that it can share them with a pair pass.
type NextChunks<'b> = (&'b mut [[f64; 3]], &'b mut [[f64; 3]], &'b mut [[f64; 3]]);

/// The lowest pair index among the reverse entries (`rev_offsets`, `rev_pairs`: as
/// [`GatherPass`]) of the grains `lo..hi`, `usize::MAX` when they have none. Pairs are numbered
/// in owner order (CSR rows), so the lowest pair is at or above `offsets[s]` exactly when every
/// pair of these grains is owned at or above grain s.
pub(super) fn lowest_pair(
    rev_offsets: &[usize],
    rev_pairs: &[[u32; 2]],
    lo: usize,
    hi: usize,
) -> usize {
    rev_pairs[rev_offsets[lo]..rev_offsets[hi]]
        .iter()
        .map(|e| e[0] as usize)
        .min()
        .unwrap_or(usize::MAX)
}

impl GatherPass<'_> {
    /// The block of particles `lo..lo + fb.len()` (at most [`GATHER_BLOCK`]) of the
    /// per-particle pass.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn block(
        &self,
        lo: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        whb: &mut [ContactHistory],
        mb: &mut [u8],
        vb: &[[f64; 3]],
        wb: &[[f64; 3]],
        nx: NextChunks<'_>,
    ) -> GatherResult {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: AVX2 presence was checked at run time (avx2_available).
            return unsafe { self.block_avx2(lo, fb, tb, whb, mb, vb, wb, nx) };
        }
        self.block_dispatch(lo, fb, tb, whb, mb, vb, wb, nx)
    }

    /// Monomorphised on periodicity, so that a box with walls all round runs a pass with no
    /// periodic code in it (the wrap branch in the fused drift cost it ~8 % of its instructions).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_dispatch(
        &self,
        lo: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        whb: &mut [ContactHistory],
        mb: &mut [u8],
        vb: &[[f64; 3]],
        wb: &[[f64; 3]],
        nx: NextChunks<'_>,
    ) -> GatherResult {
        if self.per.is_some() {
            self.block_impl::<true>(lo, fb, tb, whb, mb, vb, wb, nx)
        } else {
            self.block_impl::<false>(lo, fb, tb, whb, mb, vb, wb, nx)
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn block_avx2(
        &self,
        lo: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        whb: &mut [ContactHistory],
        mb: &mut [u8],
        vb: &[[f64; 3]],
        wb: &[[f64; 3]],
        nx: NextChunks<'_>,
    ) -> GatherResult {
        self.block_dispatch(lo, fb, tb, whb, mb, vb, wb, nx)
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_impl<const PER: bool>(
        &self,
        lo: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        whb: &mut [ContactHistory],
        mb: &mut [u8],
        vb: &[[f64; 3]],
        wb: &[[f64; 3]],
        nx: NextChunks<'_>,
    ) -> GatherResult {
        let GatherPass {
            pairs,
            dilute,
            offsets,
            rows,
            rev_offsets,
            rev_pairs,
            planes,
            body_coef,
            g,
            fluid,
            half_dt,
            escape,
            nwb,
            x,
            radius,
            mass,
            material,
            inv_mass,
            inv_inertia,
            off,
            kick,
            wall_gap,
            gap_margin,
            fused,
            dt,
            x_build,
            per,
            ..
        } = *self;
        let hi = lo + fb.len();
        let mut nwc = 0usize;
        let mut worst = Worst::NONE;
        let mut bad = usize::MAX;
        let mut maxd2 = Top2::ZERO;
        // equal-length slices indexed by k < m: the compiler drops the bounds checks
        let m = fb.len();
        let (xn, vn, wn) = nx;
        let (xn, vn, wn) = (&mut xn[..m], &mut vn[..m], &mut wn[..m]);
        let xbs = if fused { &x_build[lo..hi] } else { &[] };
        let (tb, mb, vb, wb) = (&mut tb[..m], &mut mb[..m], &vb[..m], &wb[..m]);
        let whb = &mut whb[..m * nwb];
        let (xs, rs, ms) = (&x[lo..hi], &radius[lo..hi], &mass[lo..hi]);
        let (mats, ims, iis) = (&material[lo..hi], &inv_mass[lo..hi], &inv_inertia[lo..hi]);
        let rev_off = &rev_offsets[lo..=hi];
        // own-pair rows of this block (shorter than m when the last particles have no row)
        let own_off = &offsets[lo.min(rows)..=hi.min(rows)];
        let gaps = wall_gap.map(|gp| &gp[lo..hi]);
        // two loops over the block (forces, then kick and checks): one loop with both held
        // ~20 slice pointers and values on the stack; split, each keeps its own in registers
        // (the block's f, torque, v, omega stay in L1 between them). Same operations per
        // particle, same bits.
        assert!(m <= GATHER_BLOCK);
        let mut far_of = [false; GATHER_BLOCK];
        // forces without the walls: own pairs, body forces, drag
        for k in 0..m {
            let (fi, ti) = (&mut fb[k], &mut tb[k]);
            let (ri, mi, mati) = (rs[k], ms[k], mats[k]);
            // own pairs were summed by the pair pass (rows with partners only; +0.0 otherwise,
            // as the sum over an empty row)
            let bc = mi * body_coef[mati as usize];
            let (f_own, t_own) = if k + 1 < own_off.len() && own_off[k] != own_off[k + 1] {
                (*fi, *ti)
            } else {
                ([0.0; 3], [0.0; 3])
            };
            let mut fa = [
                f_own[0] + bc * g[0],
                f_own[1] + bc * g[1],
                f_own[2] + bc * g[2],
            ];
            if let Some(fl) = fluid {
                let dr = fluid::drag(fl, 2.0 * ri, vb[k]);
                for d in 0..3 {
                    fa[d] += dr[d];
                }
            }
            *fi = fa;
            *ti = t_own;
        }
        // then the reverse pairs: one flat loop over the block's entries, each added to its
        // partner's sums in memory. Per particle the same sums in the same order as a loop per
        // particle, which mispredicted its end about once per particle (callgrind
        // --branch-sim: 0.83 M of a dense 3930-grain window's 2.2 M mispredicted branches).
        // Dilute: a pair that did not touch has no force stored; its entry reads the zero
        // slot in front of pair_out instead (the same +0.0 as a stored zero force, so the
        // same sums), chosen without a branch. The flags are 1 B a pair, so a dilute bed's
        // many untouched pairs cost no scattered 48 B load. Dense: every pair's force is
        // stored (half the listed pairs touch, in no pattern), read directly.
        //
        // What the unchecked reads below rely on (once a block): every pair of the list has its
        // owner below its partner (asserted by `build_indices`), so a reverse entry of the
        // partners lo..hi is a pair k < offsets[hi] (its owner is below hi), readable when
        // offsets[hi] <= pairs.owned; and (`PairShares::from_raw`, the caller's) none of them
        // is below pairs.first.
        let owned = offsets[hi.min(rows)];
        assert!(owned <= pairs.owned);
        let entries = &rev_pairs[rev_off[0]..rev_off[m]];
        if dilute {
            for &[kp, j] in entries {
                let kp = kp as usize;
                // SAFETY: first <= kp < owned <= pairs.owned (above).
                let touched = 0usize.wrapping_sub(usize::from(unsafe { pairs.touched(kp) }));
                let slot = (kp + 1) & touched;
                // SAFETY: slot is kp + 1 (first < kp + 1 <= owned) or the zero slot 0.
                gather_entry(unsafe { pairs.force(slot) }, j, lo, fb, tb);
            }
        } else {
            for &[kp, j] in entries {
                // SAFETY: first < kp + 1 <= owned <= pairs.owned (above).
                gather_entry(unsafe { pairs.force(kp as usize + 1) }, j, lo, fb, tb);
            }
        }
        // then the walls, added last as before (a loop of its own: with the wall call in the
        // force loop, the force sums lived on the stack for every grain); without epsd the
        // touching walls are queued and evaluated four at a time (gather_walls), else one by
        // one with the scalar law
        let lanes = self.wall_lanes;
        {
            // SAFETY: see gather_walls::thread_queue; this block holds the queue only here, and
            // nothing in it recurses into the gather pass or yields to rayon.
            let q = unsafe { gather_walls::thread_queue() };
            let inp = gather_walls::WallInputs {
                radius: rs,
                mass: ms,
                material: mats,
                v: vb,
                omega: wb,
                table: self.table,
                wall_material: self.wm,
                wall_vel: self.wall_vel,
                limit_force: self.settings.limit_force,
                dt: self.settings.dt,
                lo,
            };
            let (rolling, update) = (self.settings.rolling, self.settings.update_history);
            // first the grains with walls to visit (a lean loop: in a free fall nearly every
            // grain is far from the walls), then their walls
            let mut nv = 0;
            for k in 0..m {
                let mask = mb[k];
                // far from every wall since the last list build and no wall history: no wall work
                let far = mask == 0 && gaps.is_some_and(|gp| gp[k] > gap_margin);
                far_of[k] = far;
                if far {
                    continue;
                }
                if mask != 0 {
                    // the wall histories this grain held at the last evaluation (240 B a
                    // grain in a box, mostly not in cache): asked for now, read when its walls
                    // are queued below, after the rest of the block's grains
                    gather_walls::prefetch_histories(mask, &whb[k * nwb..(k + 1) * nwb]);
                }
                let xr = sub(xs[k], off);
                // walls to visit: those touching now or holding a history (a box: exact plane
                // pre-test, the same operations as the contact test; other containers: all)
                let cand = match planes {
                    Some(pl) => crate::walls::planes_touching(pl, xr, rs[k]) | mask,
                    None => u8::MAX,
                };
                if cand != 0 {
                    q.visit[nv] = (k as u8, cand);
                    nv += 1;
                }
            }
            for v in 0..nv {
                let (k, cand) = q.visit[v];
                let k = usize::from(k);
                let (xr, ri) = (sub(xs[k], off), rs[k]);
                let mut mask = mb[k];
                let wh = &mut whb[k * nwb..(k + 1) * nwb];
                if lanes {
                    self.queue_walls(q, k, nwb, xr, ri, wh, &mut mask, cand);
                    mb[k] = mask;
                    if q.nearly_full() {
                        let mut out = gather_walls::WallSums {
                            f: &mut fb[..],
                            torque: &mut tb[..],
                            hist: &mut whb[..],
                            worst: &mut worst,
                        };
                        nwc += q.flush(&inp, &mut out, rolling, update, self.avx2);
                    }
                    continue;
                }
                // out of line: inlined, the wall contact law made the compiler spill the
                // whole per-particle loop to the stack (~2x its instructions for every grain)
                let (mi, mati, v_i, w_i) = (ms[k], mats[k], vb[k], wb[k]);
                if let Some((ratio, sev, n)) = self.walls_of(
                    xr, ri, mi, mati, v_i, w_i, wh, &mut mask, &mut fb[k], &mut tb[k], cand,
                ) {
                    nwc += n;
                    worst.note(ratio, sev, lo + k);
                }
                mb[k] = mask;
            }
            let mut out = gather_walls::WallSums {
                f: &mut fb[..],
                torque: &mut tb[..],
                hist: &mut whb[..],
                worst: &mut worst,
            };
            nwc += q.flush(&inp, &mut out, rolling, update, self.avx2);
        }
        if !kick {
            return (nwc, worst, bad, maxd2);
        }
        for k in 0..m {
            let i = lo + k;
            let (fa, ta) = (fb[k], tb[k]);
            let (xi, ri, imi, iii) = (xs[k], rs[k], ims[k], iis[k]);
            let (v_i, w_i) = (vb[k], wb[k]);
            let far = far_of[k];
            let xr = sub(xi, off);
            {
                let im = imi * half_dt;
                let ii = iii * half_dt;
                let (mut vk, mut wk) = (v_i, w_i);
                let mut sum = 0.0;
                for d in 0..3 {
                    vk[d] += im * fa[d];
                    wk[d] += ii * ta[d];
                    sum += xi[d] + vk[d] + wk[d];
                }
                if fused {
                    // the next step's first half kick and drift, as integrate::initial (same
                    // operations in the same order); v and omega of this step stay as they
                    // were (the caller applies this kick to them if the step fails)
                    let (mut x2, mut d2) = (xi, 0.0);
                    let xb = xbs[k];
                    for d in 0..3 {
                        vk[d] += im * fa[d];
                        x2[d] += dt * vk[d];
                        wk[d] += ii * ta[d];
                        let dx = x2[d] - xb[d];
                        d2 += dx * dx;
                    }
                    if let Some(pb) = per.filter(|_| PER) {
                        pb.wrap(&mut x2);
                        let dd = pb.min_image(sub(x2, xb));
                        d2 = dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2];
                    }
                    xn[k] = x2;
                    vn[k] = vk;
                    wn[k] = wk;
                    maxd2.note(d2);
                } else {
                    // the caller swaps these into v and omega
                    vn[k] = vk;
                    wn[k] = wk;
                }
                // a particle far from every wall is inside them: only the open top is tested
                let escaped = if far {
                    escape.escaped_inside_walls(xr, ri)
                } else {
                    escape.escaped(xr, ri)
                };
                // NaN or inf anywhere makes the sum non-finite
                if bad == usize::MAX && (!sum.is_finite() || escaped) {
                    bad = i;
                }
            }
        }
        (nwc, worst, bad, maxd2)
    }
}

/// Adds the share `o` of one reverse entry to its partner `j`'s sums (`fb`, `tb` indexed
/// `j - lo`): the force with its sign flipped, the torque on j as it is.
#[inline(always)]
fn gather_entry(o: &PairForce, j: u32, lo: usize, fb: &mut [[f64; 3]], tb: &mut [[f64; 3]]) {
    let t = (j as usize).wrapping_sub(lo);
    debug_assert!(t < fb.len() && t < tb.len());
    // SAFETY: the gather pass passes the entries rev_off[0]..rev_off[m] of the partners
    // lo..hi, so t = j - lo < m = fb.len() = tb.len().
    let (fa, ta) = unsafe { (fb.get_unchecked_mut(t), tb.get_unchecked_mut(t)) };
    fa[0] -= o.fi[0];
    fa[1] -= o.fi[1];
    fa[2] -= o.fi[2];
    ta[0] += o.tj[0];
    ta[1] += o.tj[1];
    ta[2] += o.tj[2];
}
