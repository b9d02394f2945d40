//! [`NeighborGrid`]: the hierarchical (multilevel) cell grid of Ogarko & Luding (2012); the
//! method is described in the parent module. This file: the type, its build and the per-grain
//! search kernels (same level, from the finer, from the coarser grain), which share the grid's
//! private buffers and are read together when the method changes; `periodic.rs`: the periodic
//! build, through image grains, on top of [`NeighborGrid::build`].

mod periodic;

use super::{ifloor, pack, PairList, AXIS_BITS, AXIS_MASK, CHUNK, SAFETY};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// At most this many levels (cell sizes s_0 … s_0·2^(MAX_LEVELS−1)): size ratios up to ~1:2000
/// resolve fully; beyond that the finest level is coarsened (still exact, only slower).
pub(super) const MAX_LEVELS: usize = 12;
const EMPTY: u64 = u64::MAX;
/// A coarser level with at most this many grains is tested grain by grain, not cell by cell.
const FEW: usize = 8;

#[derive(Debug, Clone, Copy)]
struct Slot {
    key: u64,
    start: u32,
    end: u32,
}

/// Per-level summary of the last build.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LevelInfo {
    /// Cell edge length, m.
    pub cell_size: f64,
    /// Number of particles stored in this level.
    pub count: usize,
    /// Largest radius stored in this level, m.
    pub max_radius: f64,
}

/// Hierarchical (multilevel) cell grid for polydisperse contact detection; reuse one instance
/// across builds so that its buffers are recycled.
#[derive(Debug, Default)]
pub struct NeighborGrid {
    /// (cell key, particle index), sorted.
    entries: Vec<(u64, u32)>,
    /// (x, y, z, r) of `entries[p]`, m.
    spos: Vec<[f64; 4]>,
    lo: [f64; 3],
    inv: [f64; MAX_LEVELS],
    skin: f64,
    /// Level of each particle.
    level: Vec<u8>,
    /// Open-addressing hash: column key (level, cx, cy) → range in `entries`.
    table: Vec<Slot>,
    table_bits: u32,
    levels: Vec<LevelInfo>,
    /// Occupied levels, ascending.
    occupied: Vec<usize>,
    /// Per level: bounding box of the centres [lo, hi], m, and start of its run in `entries`.
    lvl_box: [[[f64; 3]; 2]; MAX_LEVELS],
    lvl_start: [usize; MAX_LEVELS + 1],
    /// `from_coarse[f][h]`: pairs between levels f < h are searched from the level-h grains.
    from_coarse: [[bool; MAX_LEVELS]; MAX_LEVELS],
    /// One pair buffer per chunk of sorted particles: (row = min index, partner = max index).
    chunk_pairs: Vec<Vec<(u32, u32)>>,
    /// Per-row counters, then scatter cursors.
    cursor: Vec<AtomicUsize>,
    /// Periodic builds: the grains followed by their periodic images, m.
    img_pos: Vec<[f64; 3]>,
    img_radius: Vec<f64>,
    /// Periodic builds: the grain each image copies.
    img_src: Vec<u32>,
    /// Periodic builds: pairs over grains and images, and the per-row counts of the result.
    img_pairs: PairList,
    img_rows: Vec<usize>,
}

/// Raw pointer that may be shared between rayon tasks writing disjoint elements.
#[derive(Clone, Copy)]
struct SharedMut(*mut u32);
// SAFETY: only used to write distinct indices (each handed out once by an atomic cursor) and to
// sort disjoint row ranges; no two tasks touch the same element.
unsafe impl Send for SharedMut {}
unsafe impl Sync for SharedMut {}
impl SharedMut {
    /// Accessor, so that closures capture the (Sync) wrapper rather than the raw field.
    #[inline]
    fn ptr(&self) -> *mut u32 {
        self.0
    }
}

#[inline]
fn hash(key: u64, bits: u32) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - bits)) as usize
}

impl NeighborGrid {
    /// Empty grid; buffers grow on the first build.
    pub fn new() -> Self {
        Self::default()
    }

    /// Capacities of the sorted entries and of the column hash (the buffer-reuse test).
    #[cfg(test)]
    pub(super) fn buffer_capacities(&self) -> (usize, usize) {
        (self.entries.capacity(), self.table.capacity())
    }

    /// Levels of the last build (cell size, count, largest radius), finest first; unused
    /// levels have `count == 0`.
    pub fn levels(&self) -> &[LevelInfo] {
        &self.levels
    }

    /// Particle indices of the last build in grid order (by level, then cell). Renumbering the
    /// particle arrays in this order now and then makes the pair list, the force loop and the
    /// next builds cache-friendly (builds ~1.4× faster at 1e5 grains than in a random order). The
    /// grid itself is correct for any order.
    pub fn grid_order(&self) -> impl ExactSizeIterator<Item = u32> + '_ {
        self.entries.iter().map(|e| e.1)
    }

    /// The particles were renumbered (`new_index[old]`, a permutation of the last build's n):
    /// the kept order of the last build (the next build's nearly sorted start) follows them.
    pub fn renumber(&mut self, new_index: &[u32]) {
        if self.entries.len() == new_index.len() {
            for e in &mut self.entries {
                e.1 = new_index[e.1 as usize];
            }
        }
    }

    #[inline]
    fn lookup(&self, key: u64) -> Option<(usize, usize)> {
        let mask = self.table.len() - 1;
        let mut h = hash(key, self.table_bits);
        loop {
            let s = self.table[h];
            if s.key == key {
                return Some((s.start as usize, s.end as usize));
            }
            if s.key == EMPTY {
                return None;
            }
            h = (h + 1) & mask;
        }
    }

    /// All pairs (i, j), i < j, with |x_i − x_j| < r_i + r_j + skin (m). Output is deterministic
    /// (independent of thread count). Panics if lengths differ, `skin` is negative or not finite,
    /// or there are ≥ 2³² particles.
    pub fn build(&mut self, pos: &[[f64; 3]], radius: &[f64], skin: f64, pairs: &mut PairList) {
        assert_eq!(pos.len(), radius.len(), "pos and radius lengths differ");
        assert!(
            skin >= 0.0 && skin.is_finite(),
            "skin must be finite and >= 0"
        );
        let n = pos.len();
        assert!(n < u32::MAX as usize, "too many particles for u32 indices");
        pairs.offsets.clear();
        pairs.partners.clear();
        pairs.offsets.push(0);
        self.levels.clear();
        self.occupied.clear();
        if n == 0 {
            return;
        }

        // --- bounds and level sizes -------------------------------------------------------
        let (lo, rmax) = pos
            .par_iter()
            .zip(radius.par_iter())
            .fold(
                || ([f64::INFINITY; 3], 0.0f64),
                |(mut lo, rmax), (p, &r)| {
                    for d in 0..3 {
                        lo[d] = lo[d].min(p[d]);
                    }
                    (lo, rmax.max(r))
                },
            )
            .reduce(
                || ([f64::INFINITY; 3], 0.0f64),
                |a, b| {
                    (
                        [a.0[0].min(b.0[0]), a.0[1].min(b.0[1]), a.0[2].min(b.0[2])],
                        a.1.max(b.1),
                    )
                },
            );
        // Size classes by cutoff `need = (2r + skin)(1 + SAFETY)`, factor 2 apart and anchored at
        // the largest: class m holds top/2^(m+1) < need ≤ top/2^m (the last class takes all
        // smaller grains). Level index L = MAX_LEVELS − 1 − m, so larger L = coarser.
        let top = (2.0 * rmax + skin) * (1.0 + SAFETY);
        self.levels.resize(MAX_LEVELS, LevelInfo::default());
        self.level.resize(n, 0);
        self.level.par_iter_mut().enumerate().for_each(|(i, lv)| {
            let need = (2.0 * radius[i] + skin) * (1.0 + SAFETY);
            let mut m = 0;
            let mut bound = top * 0.5;
            while m + 1 < MAX_LEVELS && need <= bound {
                m += 1;
                bound *= 0.5;
            }
            *lv = (MAX_LEVELS - 1 - m) as u8;
        });
        // Each level's cell is shrunk to its own largest cutoff: one cell per grain diameter,
        // as tight as a uniform grid of a monodisperse packing.
        self.lvl_box = [[[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]]; MAX_LEVELS];
        for ((&lv, &r), x) in self.level.iter().zip(radius).zip(pos) {
            let li = &mut self.levels[lv as usize];
            li.count += 1;
            li.max_radius = li.max_radius.max(r);
            let b = &mut self.lvl_box[lv as usize];
            for d in 0..3 {
                b[0][d] = b[0][d].min(x[d]);
                b[1][d] = b[1][d].max(x[d]);
            }
        }
        // entries are sorted by level first: level l occupies lvl_start[l]..lvl_start[l + 1]
        self.lvl_start[0] = 0;
        for l in 0..MAX_LEVELS {
            self.lvl_start[l + 1] = self.lvl_start[l] + self.levels[l].count;
        }
        let floor_size = if top > 0.0 {
            top / (1u64 << MAX_LEVELS) as f64
        } else {
            1.0 // all radii and the skin are zero: nothing can touch; any cell size works
        };
        for li in self.levels.iter_mut() {
            li.cell_size = ((2.0 * li.max_radius + skin) * (1.0 + SAFETY)).max(floor_size);
        }
        let inv: [f64; MAX_LEVELS] = std::array::from_fn(|l| 1.0 / self.levels[l].cell_size);

        // --- cell keys, sort by (level, cell) ---------------------------------------------
        // The keys are made in the last build's order of the particles (when it holds n of
        // them, a permutation of 0..n): grains move a fraction of a cell between builds, so
        // the entries are then nearly sorted and the merge sort below (natural runs) does little
        // work (at 1000 grains ~320 instructions per entry with the quicksort of a fresh order,
        // serial below 2000 entries). The entries are distinct (particle index), so any order
        // sorts to the same array.
        if self.entries.len() != n {
            self.entries.clear();
            self.entries.extend((0..n as u32).map(|i| (0, i)));
        }
        {
            let level = &self.level;
            self.entries.par_iter_mut().for_each(|e| {
                let i = e.1 as usize;
                let l = level[i] as usize;
                let c = [
                    ifloor((pos[i][0] - lo[0]) * inv[l]),
                    ifloor((pos[i][1] - lo[1]) * inv[l]),
                    ifloor((pos[i][2] - lo[2]) * inv[l]),
                ];
                e.0 = pack(l, c);
            });
        }
        self.occupied
            .extend((0..MAX_LEVELS).filter(|&l| self.levels[l].count > 0));
        // Direction of each cross-level search (fine level f < coarse level h): estimated hash
        // probes for "every fine grain probes the coarse columns around it" vs "every coarse grain
        // probes the fine columns it covers". Distance tests are about the same either way
        // (N_f·N_h/V); probes are not: a few big grains among many fines are searched from the
        // big side, comparable populations from the fine side.
        self.from_coarse = [[false; MAX_LEVELS]; MAX_LEVELS];
        for (a, &f) in self.occupied.iter().enumerate() {
            for &h in &self.occupied[a + 1..] {
                let (lf, lh) = (&self.levels[f], &self.levels[h]);
                let w = lf.max_radius + lh.max_radius + skin;
                let fine_side = if lh.count <= FEW {
                    lh.count as f64 * 0.1 // grain-by-grain test ~ 1/10 of a probe
                } else {
                    (2.0 * w / lh.cell_size + 2.0).powi(2)
                };
                let coarse_side = (2.0 * w / lf.cell_size + 2.0).powi(2);
                self.from_coarse[f][h] =
                    lh.count as f64 * coarse_side < lf.count as f64 * fine_side;
            }
        }
        self.entries.par_sort();
        // positions and radii gathered in cell order: the search then reads memory sequentially
        // whatever the order of the caller's particles
        self.spos.resize(n, [0.0; 4]);
        // the per-row pair counters are zeroed in the same parallel region (one region less
        // per build: each costs a wake-up of the other threads)
        if self.cursor.len() < n {
            self.cursor.resize_with(n, || AtomicUsize::new(0));
        }
        {
            let entries = &self.entries;
            self.spos
                .par_iter_mut()
                .zip(self.cursor[..n].par_iter())
                .enumerate()
                .for_each(|(p, (s, c))| {
                    let i = entries[p].1 as usize;
                    *s = [pos[i][0], pos[i][1], pos[i][2], radius[i]];
                    c.store(0, Ordering::Relaxed);
                });
        }
        self.lo = lo;
        self.inv = inv;
        self.skin = skin;

        // --- hash of occupied columns (level, cx, cy) ------------------------------------
        let mut ncols: usize = 0;
        for k in 0..n {
            if k == 0 || self.entries[k].0 >> AXIS_BITS != self.entries[k - 1].0 >> AXIS_BITS {
                ncols += 1;
            }
        }
        let bits = (2 * ncols).next_power_of_two().trailing_zeros().max(4);
        self.table_bits = bits;
        self.table.clear();
        self.table.resize(
            1 << bits,
            Slot {
                key: EMPTY,
                start: 0,
                end: 0,
            },
        );
        let mask = (1usize << bits) - 1;
        let mut start = 0;
        while start < n {
            let col = self.entries[start].0 >> AXIS_BITS;
            let mut end = start + 1;
            while end < n && self.entries[end].0 >> AXIS_BITS == col {
                end += 1;
            }
            let mut h = hash(col, bits);
            while self.table[h].key != EMPTY {
                h = (h + 1) & mask;
            }
            self.table[h] = Slot {
                key: col,
                start: start as u32,
                end: end as u32,
            };
            start = end;
        }

        // --- search (parallel over chunks of the sorted array) ----------------------------
        let nchunks = n.div_ceil(CHUNK);
        if self.chunk_pairs.len() < nchunks {
            self.chunk_pairs.resize_with(nchunks, Vec::new);
        }
        let mut chunk_pairs = std::mem::take(&mut self.chunk_pairs);
        {
            let this = &*self;
            chunk_pairs[..nchunks]
                .par_iter_mut()
                .enumerate()
                .for_each(|(ci, out)| {
                    out.clear();
                    let end = ((ci + 1) * CHUNK).min(n);
                    for p in ci * CHUNK..end {
                        this.search_one(p, out);
                    }
                });
        }

        // --- CSR: count, prefix sum, scatter, sort rows -----------------------------------
        let cursor = &self.cursor[..n];
        chunk_pairs[..nchunks].par_iter().for_each(|v| {
            for &(i, _) in v {
                cursor[i as usize].fetch_add(1, Ordering::Relaxed);
            }
        });
        let mut acc = 0;
        for c in cursor {
            let k = c.load(Ordering::Relaxed);
            c.store(acc, Ordering::Relaxed);
            acc += k;
            pairs.offsets.push(acc);
        }
        pairs.partners.resize(acc, 0);
        let out = SharedMut(pairs.partners.as_mut_ptr());
        chunk_pairs[..nchunks].par_iter().for_each(|v| {
            for &(i, j) in v {
                let at = cursor[i as usize].fetch_add(1, Ordering::Relaxed);
                // SAFETY: `at` < acc = partners.len(), and each index is handed out exactly once.
                unsafe { *out.ptr().add(at) = j };
            }
        });
        let offsets = &pairs.offsets;
        (0..n).into_par_iter().with_min_len(256).for_each(|i| {
            let (a, b) = (offsets[i], offsets[i + 1]);
            if b - a > 1 {
                // SAFETY: rows [a, b) are disjoint and inside `partners`.
                let row = unsafe { std::slice::from_raw_parts_mut(out.ptr().add(a), b - a) };
                row.sort_unstable();
            }
        });
        self.chunk_pairs = chunk_pairs;
    }

    /// Visit the entries of cells (l, cx, cy, z) for z in z0..=z1 (z1 − z0 ≤ 2). A column is
    /// one contiguous, z-sorted run of the array: one hash probe finds it (consecutive particles
    /// probe the same few columns, so the small table stays in cache), a binary search finds z0.
    #[inline(always)]
    fn scan_column(&self, l: usize, cx: i64, cy: i64, z0: i64, z1: i64, mut f: impl FnMut(usize)) {
        let base = pack(l, [cx, cy, 0]);
        let Some((a, b)) = self.lookup(base >> AXIS_BITS) else {
            return;
        };
        let col = &self.entries[a..b];
        let (z0m, z1m) = ((z0 as u64) & AXIS_MASK, (z1 as u64) & AXIS_MASK);
        let mut run = |k0: u64, k1: u64| {
            let mut q = a + col.partition_point(|e| e.0 < k0);
            while q < b && self.entries[q].0 <= k1 {
                f(q);
                q += 1;
            }
        };
        if z0m <= z1m {
            run(base | z0m, base | z1m);
        } else {
            // the z window wraps the 20-bit coordinate
            run(base | z0m, base | AXIS_MASK);
            run(base, base | z1m);
        }
    }

    /// Cells (lower and upper corner, inclusive) that the box `x ± w` of a grain at `xi` overlaps
    /// on a level of inverse cell size `inv`: the window of a cross-level search, from either side.
    /// The three components are written out (no `[0, 1, 2].map`, which LLVM may leave as calls).
    #[inline(always)]
    fn cell_range(&self, xi: [f64; 4], w: f64, inv: f64) -> ([i64; 3], [i64; 3]) {
        let lo_c = [
            ifloor((xi[0] - w - self.lo[0]) * inv),
            ifloor((xi[1] - w - self.lo[1]) * inv),
            ifloor((xi[2] - w - self.lo[2]) * inv),
        ];
        let hi_c = [
            ifloor((xi[0] + w - self.lo[0]) * inv),
            ifloor((xi[1] + w - self.lo[1]) * inv),
            ifloor((xi[2] + w - self.lo[2]) * inv),
        ];
        (lo_c, hi_c)
    }

    /// Pairs of the particle at sorted position `p`: same level (half shell: later entries of
    /// its own cell, the cell above, 4 forward columns of 3 cells) and every occupied coarser
    /// level (cells overlapping its box `x ± (r + r_max,h + skin)`).
    #[inline]
    fn search_one(&self, p: usize, out: &mut Vec<(u32, u32)>) {
        let (key, iu) = self.entries[p];
        let l = (key >> (3 * AXIS_BITS)) as usize;
        let xi = self.spos[p];
        let skin = self.skin;
        let mut emit = |q: usize| {
            let xj = &self.spos[q];
            let cut = xi[3] + xj[3] + skin;
            let dx = xi[0] - xj[0];
            let dy = xi[1] - xj[1];
            let dz = xi[2] - xj[2];
            if dx * dx + dy * dy + dz * dz < cut * cut {
                let j = self.entries[q].1;
                out.push(if iu < j { (iu, j) } else { (j, iu) });
            }
        };
        let inv = self.inv[l];
        let c = [
            ifloor((xi[0] - self.lo[0]) * inv),
            ifloor((xi[1] - self.lo[1]) * inv),
            ifloor((xi[2] - self.lo[2]) * inv),
        ];
        // own cell (later entries) followed directly by the cell above, when it does not wrap
        let mut q = p + 1;
        if ((c[2] + 1) as u64) & AXIS_MASK != 0 {
            let k_up = pack(l, [c[0], c[1], c[2] + 1]);
            while q < self.entries.len() && self.entries[q].0 <= k_up {
                emit(q);
                q += 1;
            }
        } else {
            while q < self.entries.len() && self.entries[q].0 == key {
                emit(q);
                q += 1;
            }
            self.scan_column(l, c[0], c[1], c[2] + 1, c[2] + 1, &mut emit);
        }
        for (dx, dy) in [(0, 1), (1, -1), (1, 0), (1, 1)] {
            self.scan_column(l, c[0] + dx, c[1] + dy, c[2] - 1, c[2] + 1, &mut emit);
        }
        // coarser levels searched from this (finer) grain
        for &h in &self.occupied {
            if h <= l || self.from_coarse[l][h] {
                continue;
            }
            let w = (xi[3] + self.levels[h].max_radius + skin) * (1.0 + SAFETY);
            // skip a level whose grains are all out of reach (bounding box of its centres)
            let b = &self.lvl_box[h];
            if (0..3).any(|d| xi[d] + w < b[0][d] || xi[d] - w > b[1][d]) {
                continue;
            }
            if self.levels[h].count <= FEW {
                // a handful of big grains: testing them all beats probing their cells
                (self.lvl_start[h]..self.lvl_start[h + 1]).for_each(&mut emit);
                continue;
            }
            let inv = self.inv[h];
            let (lo_c, hi_c) = self.cell_range(xi, w, inv);
            for cx in lo_c[0]..=hi_c[0] {
                for cy in lo_c[1]..=hi_c[1] {
                    self.scan_column(h, cx, cy, lo_c[2], hi_c[2], &mut emit);
                }
            }
        }
        // finer levels searched from this (coarser) grain: the fine columns inside its reach,
        // each only over the chord of the sphere of radius w
        for &f in &self.occupied {
            if f >= l {
                break;
            }
            if !self.from_coarse[f][l] {
                continue;
            }
            let w = (xi[3] + self.levels[f].max_radius + skin) * (1.0 + SAFETY);
            let b = &self.lvl_box[f];
            if (0..3).any(|d| xi[d] + w < b[0][d] || xi[d] - w > b[1][d]) {
                continue;
            }
            let s_f = self.levels[f].cell_size;
            let inv = self.inv[f];
            let margin = s_f * 1e-9;
            let (lo_c, hi_c) = self.cell_range(xi, w, inv);
            for cx in lo_c[0]..=hi_c[0] {
                let x0 = self.lo[0] + cx as f64 * s_f;
                let ex = (x0 - xi[0]).max(xi[0] - (x0 + s_f)).max(0.0);
                for cy in lo_c[1]..=hi_c[1] {
                    let y0 = self.lo[1] + cy as f64 * s_f;
                    let ey = (y0 - xi[1]).max(xi[1] - (y0 + s_f)).max(0.0);
                    let exy2 = (ex - margin).max(0.0).powi(2) + (ey - margin).max(0.0).powi(2);
                    if exy2 >= w * w {
                        continue;
                    }
                    let dz = (w * w - exy2).sqrt() + margin;
                    let z0 = ifloor((xi[2] - dz - self.lo[2]) * inv).max(lo_c[2]);
                    let z1 = ifloor((xi[2] + dz - self.lo[2]) * inv).min(hi_c[2]);
                    self.scan_column(f, cx, cy, z0, z1, &mut emit);
                }
            }
        }
    }
}
