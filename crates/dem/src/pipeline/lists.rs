//! The Verlet neighbour list: its rebuild with the contact histories carried over, the owner
//! and reverse indices, the spatial (Morton) sort, and the per-particle wall masks and gaps of
//! the wall-loop skip.

use super::pair_pass::PairForce;
use super::{split_front, sub, Simulation, DEFAULT_SKIN_FRACTION};
use crate::config::RollingModel;
use crate::contact::ContactHistory;
use crate::neighbors::PairList;
use rayon::prelude::*;

/// Sort particles spatially (Morton order) every this many neighbour-list rebuilds.
pub(super) const SORT_EVERY: u64 = 20;
/// Smallest system that is sorted (smaller ones fit in cache anyway).
const SORT_MIN_PARTICLES: usize = 512;
/// Minimum pairs per rayon task (history transfer): 512 (was 2048) lets a
/// 1000-grain bed (~2700 pairs, ~60 instructions per pair for the transfer) use both threads;
/// the transfer ran on one thread there (1.6 % of a uniform-pour window's instructions).
const PAIR_MIN_LEN: usize = 512;
/// Minimum particles per rayon task of the wall gaps (~135 instructions per grain for a box):
/// 256 gives a 1000-grain bed 4 tasks (with the engine's 1024 per task it was one).
const GAP_MIN_LEN: usize = 256;
/// Owner rows per rayon task of the owner index (~3 instructions per pair, 10 per row).
const OWNER_ROWS: usize = 256;

impl Simulation {
    /// Owner index and reverse (by partner) index of the current pair list.
    pub(super) fn build_indices(&mut self) {
        let n = self.s.particles.len();
        let np = self.pairs.partners.len();
        // a new list: the pair-pass blocks are cut again at the next force evaluation
        self.block_starts.clear();
        let offsets = &self.pairs.offsets;
        let rows = offsets.len().saturating_sub(1);
        // owner per pair, in blocks of rows (one rayon task each: the serial fill was ~28
        // instructions per row, 0.4 % of a 1000-grain pour's instructions on one thread)
        // every entry is written below: no clearing
        self.pair_i.resize(np, 0);
        {
            let mut blocks = Vec::with_capacity(rows.div_ceil(OWNER_ROWS));
            let mut rest = &mut self.pair_i[..];
            for lo in (0..rows).step_by(OWNER_ROWS) {
                let hi = (lo + OWNER_ROWS).min(rows);
                blocks.push((lo, hi, split_front(&mut rest, offsets[hi] - offsets[lo])));
            }
            blocks.into_par_iter().for_each(|(lo, hi, b)| {
                let base = offsets[lo];
                let mut i = lo;
                for (k, o) in b.iter_mut().enumerate() {
                    // the row of pair base + k (rows without pairs are stepped over)
                    while offsets[i + 1] - base <= k {
                        i += 1;
                    }
                    debug_assert!(i < hi);
                    *o = i as u32;
                }
            });
        }
        let partners = &self.pairs.partners[..];
        let rev_offsets = &mut self.rev_offsets;
        rev_offsets.clear();
        rev_offsets.resize(n + 1, 0);
        for &j in partners {
            // SAFETY: partners are indices of particles (< n), checked when the list is built
            // and when a checkpoint is restored; rev_offsets.len() == n + 1.
            debug_assert!((j as usize) < n);
            unsafe { *rev_offsets.get_unchecked_mut(j as usize + 1) += 1 };
        }
        for i in 0..n {
            rev_offsets[i + 1] += rev_offsets[i];
        }
        // every entry is written below (each pair once): no clearing
        self.rev_pairs.resize(np, [0; 2]);
        // Every partner is above its pair's owner (the lists are built so: row = the lower
        // index): the one-sweep evaluation and the gather pass's unchecked reads rely on it
        // (the reverse entries of grains below hi are pairs owned below hi).
        assert!(
            PairList::partners_above_rows(offsets, partners),
            "neighbour list with a partner not above its owner"
        );
        let mut fill = rev_offsets[..n].to_vec();
        for (k, &j) in partners.iter().enumerate() {
            // SAFETY: j < n = fill.len(); fill[j] < rev_offsets[j + 1] <= np = rev_pairs.len()
            // (each j is counted once per occurrence).
            unsafe {
                let f = fill.get_unchecked_mut(j as usize);
                *self.rev_pairs.get_unchecked_mut(*f) = [k as u32, j];
                *f += 1;
            }
        }
        // a pair's force is written by the pair pass before it is read (where its touch flag is
        // set, also written by the pair pass): no clearing; one more slot in front, never a
        // pair's (pair k is at k + 1), holds the +0.0 force read for the pairs that do not touch,
        // so that the forces of the lower owners and the zero slot are one prefix of the buffer
        self.pair_out.resize(np + 1, PairForce::default());
        self.pair_out[0] = PairForce::default();
        self.pair_touch.resize(np, 0);
        if self.shear.len() != np {
            self.shear.resize(np, [0.0; 3]);
        }
        if self.s.cfg.rolling_model == RollingModel::Epsd && self.roll.len() != np {
            self.roll.resize(np, [0.0; 3]);
        }
    }

    /// Reorder the particles along a Morton curve of cells (4 r_min) so that neighbours are
    /// close in memory. Wall histories are permuted with them; pair histories are carried into a
    /// list in the new numbering (negated when the pair's orientation flips), which the following
    /// rebuild transfers as usual.
    fn sort_spatially(&mut self) {
        let p = &self.s.particles;
        let n = p.len();
        let mut lo = [f64::INFINITY; 3];
        for x in &p.x {
            for d in 0..3 {
                lo[d] = lo[d].min(x[d]);
            }
        }
        let rmin = p.radius.iter().copied().fold(f64::INFINITY, f64::min);
        let cell = 4.0 * rmin;
        let spread = |mut v: u64| {
            v &= 0x1f_ffff;
            v = (v | v << 32) & 0x1f_0000_0000_ffff;
            v = (v | v << 16) & 0x1f_0000_ff00_00ff;
            v = (v | v << 8) & 0x100f_00f0_0f00_f00f;
            v = (v | v << 4) & 0x10c3_0c30_c30c_30c3;
            v = (v | v << 2) & 0x1249_2492_4924_9249;
            v
        };
        let mut keyed: Vec<(u64, u32)> = p
            .x
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let c: [u64; 3] = std::array::from_fn(|d| ((x[d] - lo[d]) / cell).max(0.0) as u64);
                (
                    spread(c[0]) | spread(c[1]) << 1 | spread(c[2]) << 2,
                    i as u32,
                )
            })
            .collect();
        keyed.par_sort_unstable();
        if keyed.iter().enumerate().all(|(k, e)| e.1 as usize == k) {
            return;
        }
        let perm: Vec<usize> = keyed.iter().map(|e| e.1 as usize).collect();
        let mut inv = vec![0u32; n];
        for (new, &old) in perm.iter().enumerate() {
            inv[old] = new as u32;
        }
        self.s.particles.permute(&perm);
        // the grid's kept order (the next build's nearly sorted start) in the new numbering
        self.grid.renumber(&inv);
        let nw = self.walls.len();
        let old_wh = std::mem::take(&mut self.s.wall_hist);
        self.s.wall_hist = perm
            .iter()
            .flat_map(|&o| old_wh[o * nw..(o + 1) * nw].iter().copied())
            .collect();
        self.build_wall_mask();
        // pair histories in the new numbering (only non-zero ones need to survive)
        let zero = ContactHistory::default();
        let epsd = self.s.cfg.rolling_model == RollingModel::Epsd;
        let mut carried: Vec<(u32, u32, ContactHistory)> = Vec::new();
        for k in 0..self.shear.len() {
            let h = &ContactHistory {
                shear: self.shear[k],
                roll: if epsd { self.roll[k] } else { [0.0; 3] },
            };
            if *h == zero {
                continue;
            }
            let (a, b) = (
                inv[self.pair_i[k] as usize],
                inv[self.pairs.partners[k] as usize],
            );
            if a < b {
                carried.push((a, b, *h));
            } else {
                let neg = |v: [f64; 3]| [-v[0], -v[1], -v[2]];
                carried.push((
                    b,
                    a,
                    ContactHistory {
                        shear: neg(h.shear),
                        roll: neg(h.roll),
                    },
                ));
            }
        }
        carried.sort_unstable_by_key(|c| (c.0, c.1));
        let mut offsets = vec![0usize; n + 1];
        for c in &carried {
            offsets[c.0 as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        self.pairs.offsets = offsets;
        self.pairs.partners = carried.iter().map(|c| c.1).collect();
        self.shear = carried.iter().map(|c| c.2.shear).collect();
        if epsd {
            self.roll = carried.iter().map(|c| c.2.roll).collect();
        }
    }

    pub(super) fn rebuild(&mut self) {
        if self.s.particles.len() >= SORT_MIN_PARTICLES {
            self.s.rebuilds_since_sort += 1;
            if self.s.rebuilds_since_sort >= SORT_EVERY {
                self.s.rebuilds_since_sort = 0;
                self.sort_spatially();
            }
        }
        let p = &self.s.particles;
        let rmin = p.radius.iter().copied().fold(f64::INFINITY, f64::min);
        let skin = self.s.cfg.skin.unwrap_or(if rmin.is_finite() {
            DEFAULT_SKIN_FRACTION * rmin
        } else {
            0.0
        });
        std::mem::swap(&mut self.pairs, &mut self.spare_pairs);
        std::mem::swap(&mut self.shear, &mut self.spare_shear);
        std::mem::swap(&mut self.roll, &mut self.spare_roll);
        match &self.periodic {
            Some(pb) => {
                self.grid
                    .build_periodic(&p.x, &p.radius, skin, pb.lo, pb.len, &mut self.pairs)
            }
            None => self.grid.build(&p.x, &p.radius, skin, &mut self.pairs),
        }
        self.s.skin_used = skin;
        self.shear.clear();
        self.shear.resize(self.pairs.partners.len(), [0.0; 3]);
        self.roll.clear();
        self.build_indices();
        // carry contact histories over: both lists are sorted by (i, j)
        let old = &self.spare_pairs;
        let (old_shear, old_roll) = (&self.spare_shear, &self.spare_roll);
        let old_rows = old.offsets.len().saturating_sub(1);
        let pair_i = &self.pair_i;
        let partners = &self.pairs.partners;
        // the old position of pair k in the old list, if it was there
        let old_pos = |k: usize| {
            let i = pair_i[k] as usize;
            if i < old_rows {
                let (a, b) = (old.offsets[i], old.offsets[i + 1]);
                if let Ok(pos) = old.partners[a..b].binary_search(&partners[k]) {
                    return Some(a + pos);
                }
            }
            None
        };
        if self.roll.is_empty() {
            self.shear
                .par_iter_mut()
                .enumerate()
                .with_min_len(PAIR_MIN_LEN)
                .for_each(|(k, h)| {
                    if let Some(q) = old_pos(k) {
                        *h = old_shear[q];
                    }
                });
        } else {
            self.shear
                .par_iter_mut()
                .zip(self.roll.par_iter_mut())
                .enumerate()
                .with_min_len(PAIR_MIN_LEN)
                .for_each(|(k, (h, hr))| {
                    if let Some(q) = old_pos(k) {
                        *h = old_shear[q];
                        *hr = old_roll[q];
                    }
                });
        }
        self.s.x_build.clone_from(&self.s.particles.x);
        self.disp_bound = 0.0;
        self.build_wall_gaps();
        self.s.needs_rebuild = false;
        self.s.neighbor_builds += 1;
    }

    /// Each particle's clearance from the walls at the list-build positions `x_build`, with the
    /// walls where they are now (`off_build`), m: the gather pass skips the wall work of a
    /// particle whose clearance exceeds how far it and the walls have moved since. Called at
    /// every build and on restore, where `x_build` comes from the checkpoint: the clearance is
    /// a bound for any wall reference offset it is computed with, so the skips (which only
    /// leave out work that adds nothing) keep a restored run bit for bit the uninterrupted one.
    /// Without build positions (no list yet) the vector stays empty and nothing is skipped.
    pub(super) fn build_wall_gaps(&mut self) {
        self.wall_gap.clear();
        if self.s.x_build.len() != self.s.particles.len() {
            return;
        }
        self.off_build = self.wall_offset();
        let ob = self.off_build;
        let walls = &self.walls;
        self.wall_gap.par_extend(
            self.s
                .x_build
                .par_iter()
                .zip(self.s.particles.radius.par_iter())
                .with_min_len(GAP_MIN_LEN)
                .map(|(&xb, &r)| walls.min_inside_distance(sub(xb, ob)) - r),
        );
    }

    /// Recompute `wall_mask` from the wall histories (after restore and reordering).
    pub(super) fn build_wall_mask(&mut self) {
        let nw = self.walls.len();
        self.wall_mask.clear();
        if nw == 0 {
            self.wall_mask.resize(self.s.particles.len(), 0);
            return;
        }
        self.wall_mask.extend(self.s.wall_hist.chunks(nw).map(|hs| {
            hs.iter()
                .enumerate()
                .fold(0u8, |m, (w, h)| m | (u8::from(h.is_set()) << w))
        }));
    }
}
