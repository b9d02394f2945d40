//! The pair contact law four pairs at a time, for the pair pass: the queue of touching pairs
//! and their kinematics; the law itself is [`super::lane_law`].
//!
//! Why: in a dense bed the pair pass is ~56 % of a step, ~290 instructions per touching pair
//! evaluated one pair at a time, with four divisions and two square roots each. Here the
//! touching pairs of a block are first queued (the reach test stays scalar, it also resets the
//! histories of pairs out of reach), then the law runs on lanes of four queued pairs, each lane
//! with exactly the scalar bits.
//!
//! The per-owner sums are taken afterwards in queue (= pair) order, as the scalar loop takes
//! them, so they are the same bits. The worst contacts are tested per group against the worst
//! so far (they only grow) and noted lane by lane in pair order only where a lane exceeds it,
//! so the verdict is the same too.

use super::checks::contact_severity;
use super::forces::Worst;
use super::lane_law::*;
use super::pair_pass::PairForce;

/// Touching pairs queued before the queue is evaluated (a multiple of [`LANES`]): the queue
/// and its results (~20 arrays of this length, 20 kB) stay in L1.
pub(super) const QUEUE: usize = 128;

/// Queued touching pairs of one block of the pair pass, and the law's results for them, by
/// queue slot (structure of arrays, so that lane groups load and store whole vectors).
pub(super) struct Queue {
    /// Pair index relative to the block's first pair.
    pub(super) k: [u32; QUEUE],
    /// Owner i.
    pub(super) i: [u32; QUEUE],
    /// Partner j.
    pub(super) j: [u32; QUEUE],
    /// Separation x_i - x_j (minimum image in periodic boxes), m.
    pub(super) d: [[f64; QUEUE]; 3],
    /// |x_i - x_j|^2, m^2.
    pub(super) r2: [f64; QUEUE],
    /// Queued pairs.
    pub(super) len: usize,
    /// Results: force on i, N.
    fi: [[f64; QUEUE]; 3],
    /// Torque on i, N m.
    ti: [[f64; QUEUE]; 3],
    /// Torque on j, N m.
    tj: [[f64; QUEUE]; 3],
    /// Shear history after this step, m.
    sh: [[f64; QUEUE]; 3],
}

/// Read-only per-particle arrays and settings the law reads.
pub(super) struct LawInputs<'a> {
    pub(super) v: &'a [[f64; 3]],
    pub(super) omega: &'a [[f64; 3]],
    pub(super) radius: &'a [f64],
    pub(super) mass: &'a [f64],
    pub(super) material: &'a [u32],
    pub(super) table: &'a crate::material::MaterialTable,
    /// Lanes of the single pair constants, when every particle pair has the same ones.
    pub(super) single: Option<ConstLanes>,
    pub(super) limit_force: bool,
    /// Time step, s.
    pub(super) dt: f64,
}

impl Queue {
    /// An empty queue.
    pub(super) const fn new() -> Self {
        Queue {
            k: [0; QUEUE],
            i: [0; QUEUE],
            j: [0; QUEUE],
            d: [[0.0; QUEUE]; 3],
            r2: [0.0; QUEUE],
            len: 0,
            fi: [[0.0; QUEUE]; 3],
            ti: [[0.0; QUEUE]; 3],
            tj: [[0.0; QUEUE]; 3],
            sh: [[0.0; QUEUE]; 3],
        }
    }

    /// Evaluate the queued pairs and empty the queue: pair forces into `outs`, histories into
    /// `hs` (both by block-relative pair index), force and torque on i added to `fb`, `tb`
    /// (indexed i - `lo`; the rows were zeroed when they were started), the worst contacts
    /// noted at `base` + pair index; returns the number of pairs evaluated.
    /// ROLL: [`crate::contact::ROLL_NONE`] or [`ROLL_CDT`]; UPDATE: advance the histories.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn flush<const ROLL: u8, const UPDATE: bool>(
        &mut self,
        inp: &LawInputs<'_>,
        lo: usize,
        base: usize,
        fb: &mut [[f64; 3]],
        tb: &mut [[f64; 3]],
        outs: &mut [PairForce],
        hs: &mut [[f64; 3]],
        worst: &mut Worst,
    ) -> usize {
        let nq = self.len;
        if nq == 0 {
            return 0;
        }
        // pad the last group with copies of the last pair (evaluated, never stored)
        let groups = nq.div_ceil(LANES);
        for q in nq..groups * LANES {
            self.k[q] = self.k[nq - 1];
            self.i[q] = self.i[nq - 1];
            self.j[q] = self.j[nq - 1];
            for c in 0..3 {
                self.d[c][q] = self.d[c][nq - 1];
            }
            self.r2[q] = self.r2[nq - 1];
        }
        for g in 0..groups {
            self.group::<ROLL, UPDATE>(inp, g * LANES, base, hs, worst);
        }
        // results in queue (= pair) order
        for q in 0..nq {
            let (k, i) = (self.k[q] as usize, self.i[q] as usize - lo);
            debug_assert!(i < fb.len() && i < tb.len() && k < outs.len() && k < hs.len());
            // SAFETY: i - lo is a row of this block (fb, tb hold its rows), k one of its pairs
            // (outs, hs hold its pairs): the queue holds only those (the pass asserts the
            // lengths).
            let (fa, ta) = unsafe { (fb.get_unchecked_mut(i), tb.get_unchecked_mut(i)) };
            let fi = [self.fi[0][q], self.fi[1][q], self.fi[2][q]];
            for c in 0..3 {
                fa[c] += fi[c];
                ta[c] += self.ti[c][q];
            }
            unsafe {
                *outs.get_unchecked_mut(k) = PairForce {
                    fi,
                    tj: [self.tj[0][q], self.tj[1][q], self.tj[2][q]],
                };
                // also without UPDATE: a slipping contact rescales its history (as the scalar law)
                *hs.get_unchecked_mut(k) = [self.sh[0][q], self.sh[1][q], self.sh[2][q]];
            }
        }
        self.len = 0;
        nq
    }

    /// The contact law for queue slots `q0..q0 + LANES`: `contact::ContactInput::pair` and
    /// `contact::evaluate` (no epsd) with the pair pass's overlap and severity, operation for
    /// operation; results into the queue's result arrays, the worst contacts (at `base` + pair
    /// index) noted in `worst`.
    #[inline(always)]
    fn group<const ROLL: u8, const UPDATE: bool>(
        &mut self,
        inp: &LawInputs<'_>,
        q0: usize,
        base: usize,
        hs: &[[f64; 3]],
        worst: &mut Worst,
    ) {
        let ii: [usize; LANES] = std::array::from_fn(|l| self.i[q0 + l] as usize);
        let jj: [usize; LANES] = std::array::from_fn(|l| self.j[q0 + l] as usize);
        let kk: [usize; LANES] = std::array::from_fn(|l| self.k[q0 + l] as usize);
        // SAFETY (all get_unchecked below): i and j are particle indices (< n, checked when
        // the list is built and when a checkpoint is restored); k indexes the block's pairs.
        let ld = |a: &[f64], ix: &[usize; LANES]| -> V {
            std::array::from_fn(|l| unsafe { *a.get_unchecked(ix[l]) })
        };
        let ld3 = |a: &[[f64; 3]], ix: &[usize; LANES]| -> [V; 3] {
            let r: [[f64; 3]; LANES] = std::array::from_fn(|l| unsafe { *a.get_unchecked(ix[l]) });
            [
                [r[0][0], r[1][0], r[2][0], r[3][0]],
                [r[0][1], r[1][1], r[2][1], r[3][1]],
                [r[0][2], r[1][2], r[2][2], r[3][2]],
            ]
        };
        let lane = |a: &[f64; QUEUE]| -> V { std::array::from_fn(|l| a[q0 + l]) };
        let pc = match inp.single {
            Some(c) => c,
            None => ConstLanes::gather(std::array::from_fn(|l| {
                let (mi, mj) = unsafe {
                    (
                        *inp.material.get_unchecked(ii[l]),
                        *inp.material.get_unchecked(jj[l]),
                    )
                };
                inp.table.get(mi, mj)
            })),
        };
        let (ri, rj) = (ld(inp.radius, &ii), ld(inp.radius, &jj));
        let (mi, mj) = (ld(inp.mass, &ii), ld(inp.mass, &jj));
        let d = [lane(&self.d[0]), lane(&self.d[1]), lane(&self.d[2])];
        let r2 = lane(&self.r2);
        // the pair pass: r, overlap, unit normal from j to i
        let radsum = add(ri, rj);
        let r = sqrt(r2);
        let delta = sub(radsum, r);
        let rinv = div(splat(1.0), r);
        let en = [mul(d[0], rinv), mul(d[1], rinv), mul(d[2], rinv)];
        // ContactInput::pair (no epsd inertia)
        let r_eff = div(mul(ri, rj), add(ri, rj));
        let m_eff = div(mul(mi, mj), add(mi, mj));
        let half = splat(0.5);
        let c_i = sub(ri, mul(half, delta));
        let c_j = sub(rj, mul(half, delta));
        let vi = ld3(inp.v, &ii);
        let vj = ld3(inp.v, &jj);
        let vr = [sub(vi[0], vj[0]), sub(vi[1], vj[1]), sub(vi[2], vj[2])];
        let w_i = ld3(inp.omega, &ii);
        let w_j = ld3(inp.omega, &jj);
        lane_law!(ROLL, UPDATE, pc, inp.limit_force, inp.dt;
            en, delta, r_eff, m_eff, c_i, c_j, vr, w_i, w_j, r_eff, ld3(hs, &kk)
            => vn, force_i, torque_i, torque_j, shear);
        // the pass's worst-contact measures
        let inv_small = div(splat(1.0), min(ri, rj));
        let overlap = mul(delta, inv_small);
        let severity: V = std::array::from_fn(|l| contact_severity(vn[l], inv_small[l], inp.dt));
        // the worst contacts only grow: most groups change nothing, and a group that may is
        // noted lane by lane in pair order (a padded lane repeats its pair: no change)
        let mo = gt(overlap, splat(worst.overlap));
        let ms = gt(severity, splat(worst.severity));
        if mo[0] | mo[1] | mo[2] | mo[3] | ms[0] | ms[1] | ms[2] | ms[3] {
            for l in 0..LANES {
                worst.note(overlap[l], severity[l], base + kk[l]);
            }
        }
        for l in 0..LANES {
            let q = q0 + l;
            for c in 0..3 {
                self.fi[c][q] = force_i[c][l];
                self.ti[c][q] = torque_i[c][l];
                self.tj[c][q] = torque_j[c][l];
                self.sh[c][q] = shear[c][l];
            }
        }
    }
}
