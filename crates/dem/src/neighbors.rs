//! Contact detection: Verlet pair lists for arbitrarily polydisperse spheres.
//!
//! Units: positions, radii, skin and cell sizes are in metres (any consistent length unit works).
//!
//! # What
//!
//! [`NeighborGrid::build`] finds every pair (i, j), i < j, whose surfaces are closer than the Verlet
//! `skin`: `|x_i − x_j| < r_i + r_j + skin`. The result is a [`PairList`] in CSR form owned by the
//! lower index: row i holds its partners j > i in ascending order. The engine keeps the list while
//! no particle has moved more than `skin / 2` since the build, and computes contact forces from it.
//!
//! # Why a hierarchical grid
//!
//! A single uniform grid (LIGGGHTS / LAMMPS `neighbor bin`) must use cells as large as the largest
//! cutoff. With a size ratio 1:k every cell then holds ~k³ small grains and each small grain
//! tests ~27 k³ candidates: at 1:14 that is tens of thousands of distance tests per particle and
//! contact detection dominates the run. Here we follow Ogarko & Luding (2012, "A fast multilevel
//! algorithm for contact detection of arbitrarily polydisperse objects", Comput. Phys. Commun.
//! 183:931–936):
//!
//! * size classes a factor 2 apart in cutoff `2r + skin`, anchored at the largest grain:
//!   class m holds grains with `top/2^(m+1) < 2r + skin ≤ top/2^m`, `top = 2 r_max + skin`
//!   (at most 12 classes; finer grains share the last one). Each occupied class is one level
//!   whose cell edge is the *largest cutoff actually present in it*, so a level's cell holds at
//!   most a few grains and a monodisperse packing gets exactly the optimal uniform grid;
//! * pairs within one level: the 13 "forward" neighbour cells plus the later grains of the own
//!   cell (half shell), visited as the own column above the grain plus 4 forward columns of 3;
//! * pairs across two levels are searched from one side only, chosen per level pair at each
//!   build from the estimated number of hash probes:
//!   - from the finer grain (comparable populations): it visits the (at most 3×3, usually 2×2)
//!     columns of the coarse level overlapping its box `x_i ± (r_i + r_max,h + skin)`, so it
//!     never meets more than a few coarse grains; a coarse level of ≤ 8 grains is simply tested
//!     grain by grain;
//!   - from the coarser grain (a few big grains among many fines, the usual gravel case): it
//!     visits the fine columns within reach, each only over the chord of its reach sphere.
//!     The cost is a few probes per big grain per fine column it spans (~k² for a size ratio k),
//!     shared among the ~k³ fines it displaces.
//!
//! A level whose bounding box is out of reach is skipped. The cost per particle is flat in the
//! size ratio for binary mixtures (1:1 to 1:100 measured); for a continuous spread it grows
//! mildly with the number of occupied levels (~2.4× from 1 to 7 levels, log-normal 1:100).
//!
//! Cells are *sparse*: occupied cells only. Particles are sorted by (level, cx, cy, cz); an
//! open-addressing hash maps each occupied column (level, cx, cy) to its run in that array, and a
//! binary search on cz finds the cells in the column. Memory is O(N) whatever the size ratio or
//! the box (a dense grid of 0.15 mm fines in a 0.15 m box would need 10⁹ cells). Cell
//! coordinates are wrapped to 20 bits per axis; two far-apart cells that alias share a bucket,
//! which only adds candidates that the exact distance test rejects.
//!
//! The level construction follows the paper; the per-pair choice of search direction, the
//! shrunk cells and the column hash are this module's own choices, validated against brute
//! force in the tests below.
//!
//! # Determinism and parallelism
//!
//! The search runs in parallel (rayon) over fixed-size chunks of the sorted particle array, each
//! chunk writing its pairs into its own buffer. Rows are then counted (atomic integer adds:
//! order-independent), prefix-summed, scattered, and every row is sorted. The result is a set
//! per row in ascending order, bit-identical for any thread count. All scratch buffers live in
//! the [`NeighborGrid`] and are reused: steady-state builds do not allocate once the buffers
//! have grown to the working size.

use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Verlet pair list in CSR form over the owning particle i: partners j > i in ascending order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PairList {
    /// `offsets[i]..offsets[i + 1]` indexes `partners` for particle i; `offsets.len() == n + 1`.
    pub offsets: Vec<usize>,
    /// Partner indices j (> i), ascending within each row.
    pub partners: Vec<u32>,
}

impl Default for PairList {
    fn default() -> Self {
        Self::new()
    }
}

impl PairList {
    /// Empty list (zero particles).
    pub fn new() -> Self {
        Self {
            offsets: vec![0],
            partners: Vec::new(),
        }
    }

    /// Total number of pairs.
    pub fn len(&self) -> usize {
        self.partners.len()
    }

    /// True when there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.partners.is_empty()
    }

    /// Number of rows (particles the list was built for).
    pub fn n_particles(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Partners j > i of particle i, ascending.
    pub fn partners_of(&self, i: usize) -> &[u32] {
        &self.partners[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Iterator over all pairs (i, j), i < j, in row-major order.
    pub fn iter(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.n_particles())
            .flat_map(move |i| self.partners_of(i).iter().map(move |&j| (i, j as usize)))
    }
}

/// At most this many levels (cell sizes s_0 … s_0·2^(MAX_LEVELS−1)): size ratios up to ~1:2000
/// resolve fully; beyond that the finest level is coarsened (still exact, only slower).
const MAX_LEVELS: usize = 12;
/// Bits per axis of the packed cell key (coordinates wrap modulo 2^20).
const AXIS_BITS: u32 = 20;
const AXIS_MASK: u64 = (1 << AXIS_BITS) - 1;
/// Cell sizes are made this much (relative) larger than strictly needed, so that rounding in
/// `(x − lo) / s` can never put two interacting grains of one level two cells apart.
const SAFETY: f64 = 1e-6;
/// Sorted particles per parallel task of the search (fixed: the output does not depend on it,
/// rows are sorted after the scatter). 256, not 1024: a 1000-grain bed was one task, so its
/// whole search (11 % of the instructions of a uniform pour window) ran on one thread.
const CHUNK: usize = 256;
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
fn pack(level: usize, c: [i64; 3]) -> u64 {
    ((level as u64) << (3 * AXIS_BITS))
        | (((c[0] as u64) & AXIS_MASK) << (2 * AXIS_BITS))
        | (((c[1] as u64) & AXIS_MASK) << AXIS_BITS)
        | ((c[2] as u64) & AXIS_MASK)
}

/// `floor(x) as i64` without the libm call `f64::floor` compiles to on baseline x86-64
/// (clamped to ±2^62, where cell coordinates are meaningless anyway: no overflow on ±1).
#[inline]
fn ifloor(x: f64) -> i64 {
    let t = x as i64;
    (t - ((t as f64) > x) as i64).clamp(-(1 << 62), 1 << 62)
}

#[inline]
fn hash(key: u64, bits: u32) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - bits)) as usize
}

#[inline]
fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz
}

impl NeighborGrid {
    /// Empty grid; buffers grow on the first build.
    pub fn new() -> Self {
        Self::default()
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
        self.entries.resize(n, (0, 0));
        {
            let level = &self.level;
            self.entries.par_iter_mut().enumerate().for_each(|(i, e)| {
                let l = level[i] as usize;
                let c = [
                    ifloor((pos[i][0] - lo[0]) * inv[l]),
                    ifloor((pos[i][1] - lo[1]) * inv[l]),
                    ifloor((pos[i][2] - lo[2]) * inv[l]),
                ];
                *e = (pack(l, c), i as u32);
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
        self.entries.par_sort_unstable();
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

/// Baseline for benchmarks and tests: one uniform grid binned at the largest cutoff
/// `2 r_max + skin` (what LIGGGHTS' `neighbor bin` does for polydisperse systems): a dense bin
/// array (counting sort, positions gathered in bin order), full 27-cell stencil, one pass,
/// parallel over fixed chunks of particles.
/// Same output as [`NeighborGrid::build`]; its cost per particle grows like the cube of the size
/// ratio, because every bin holds ~(d_max / d_min)³ small grains. Falls back to a sorted-key
/// binary search when the dense bin array would exceed 8 N bins.
#[derive(Debug, Default)]
pub struct UniformGrid {
    cell_of: Vec<usize>,
    bin_start: Vec<u32>,
    bin_cursor: Vec<u32>,
    sorted: Vec<u32>,
    spos: Vec<[f64; 4]>,
    keys: Vec<(u64, u32)>,
    chunk_rows: Vec<(Vec<u32>, Vec<u32>)>,
}

impl UniformGrid {
    /// Empty grid.
    pub fn new() -> Self {
        Self::default()
    }

    /// Same contract as [`NeighborGrid::build`].
    pub fn build(&mut self, pos: &[[f64; 3]], radius: &[f64], skin: f64, pairs: &mut PairList) {
        assert_eq!(pos.len(), radius.len());
        let n = pos.len();
        pairs.offsets.clear();
        pairs.partners.clear();
        pairs.offsets.push(0);
        if n == 0 {
            return;
        }
        let rmax = radius.iter().cloned().fold(0.0, f64::max);
        let cell = ((2.0 * rmax + skin) * (1.0 + SAFETY)).max(f64::MIN_POSITIVE);
        let inv = 1.0 / cell;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in pos {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        let dims = [
            ((hi[0] - lo[0]) * inv).floor() + 1.0,
            ((hi[1] - lo[1]) * inv).floor() + 1.0,
            ((hi[2] - lo[2]) * inv).floor() + 1.0,
        ];
        let cidx = |p: &[f64; 3]| {
            [
                ifloor((p[0] - lo[0]) * inv),
                ifloor((p[1] - lo[1]) * inv),
                ifloor((p[2] - lo[2]) * inv),
            ]
        };
        let dense = dims[0] * dims[1] * dims[2] <= 8.0 * n as f64 + 64.0;
        let dims = dims.map(|x| x as i64);
        let lin = |c: [i64; 3]| ((c[0] * dims[1] + c[1]) * dims[2] + c[2]) as usize;
        if dense {
            let nb = (dims[0] * dims[1] * dims[2]) as usize;
            self.cell_of.clear();
            self.cell_of.extend(pos.iter().map(|p| lin(cidx(p))));
            self.bin_start.clear();
            self.bin_start.resize(nb + 1, 0);
            for &c in &self.cell_of {
                self.bin_start[c + 1] += 1;
            }
            for b in 0..nb {
                self.bin_start[b + 1] += self.bin_start[b];
            }
            self.sorted.clear();
            self.sorted.resize(n, 0);
            self.bin_cursor.clear();
            self.bin_cursor.extend_from_slice(&self.bin_start[..nb]);
            for (i, &c) in self.cell_of.iter().enumerate() {
                self.sorted[self.bin_cursor[c] as usize] = i as u32;
                self.bin_cursor[c] += 1;
            }
            // positions gathered in bin order (LIGGGHTS gets similar locality from atom sorting)
            self.spos.clear();
            self.spos.extend(self.sorted.iter().map(|&i| {
                [
                    pos[i as usize][0],
                    pos[i as usize][1],
                    pos[i as usize][2],
                    radius[i as usize],
                ]
            }));
        } else {
            self.keys.clear();
            self.keys.extend(
                pos.iter()
                    .enumerate()
                    .map(|(i, p)| (pack(0, cidx(p)), i as u32)),
            );
            self.keys.par_sort_unstable();
        }
        let nchunks = n.div_ceil(CHUNK);
        if self.chunk_rows.len() < nchunks {
            self.chunk_rows.resize_with(nchunks, Default::default);
        }
        let mut chunk_rows = std::mem::take(&mut self.chunk_rows);
        {
            let this = &*self;
            chunk_rows[..nchunks]
                .par_iter_mut()
                .enumerate()
                .for_each(|(ci, (part, lens))| {
                    part.clear();
                    lens.clear();
                    for i in ci * CHUNK..((ci + 1) * CHUNK).min(n) {
                        let before = part.len();
                        let c = cidx(&pos[i]);
                        let (xi, ri) = (pos[i], radius[i]);
                        let mut visit = |j: u32, xj: &[f64; 4]| {
                            if j as usize > i {
                                let cut = ri + xj[3] + skin;
                                let d2 = dist2(&xi, &[xj[0], xj[1], xj[2]]);
                                if d2 < cut * cut {
                                    part.push(j);
                                }
                            }
                        };
                        for dx in -1..=1 {
                            for dy in -1..=1 {
                                for dz in -1..=1 {
                                    let cc = [c[0] + dx, c[1] + dy, c[2] + dz];
                                    if dense {
                                        if (0..3).any(|d| cc[d] < 0 || cc[d] >= dims[d]) {
                                            continue;
                                        }
                                        let b = lin(cc);
                                        let (s, e) = (this.bin_start[b], this.bin_start[b + 1]);
                                        for k in s as usize..e as usize {
                                            visit(this.sorted[k], &this.spos[k]);
                                        }
                                    } else {
                                        let k = pack(0, cc);
                                        let s = this.keys.partition_point(|e| e.0 < k);
                                        for &(kk, j) in &this.keys[s..] {
                                            if kk != k {
                                                break;
                                            }
                                            let q = &pos[j as usize];
                                            visit(j, &[q[0], q[1], q[2], radius[j as usize]]);
                                        }
                                    }
                                }
                            }
                        }
                        part[before..].sort_unstable();
                        lens.push((part.len() - before) as u32);
                    }
                });
        }
        for (part, lens) in &chunk_rows[..nchunks] {
            for &l in lens {
                let last = *pairs.offsets.last().unwrap();
                pairs.offsets.push(last + l as usize);
            }
            pairs.partners.extend_from_slice(part);
        }
        self.chunk_rows = chunk_rows;
    }
}

/// Image shifts of a periodic build: one of each pair ±s (the first non-zero component
/// positive), so that a pair across a seam is found exactly once, grain against image.
const HALF_SHIFTS: [[i8; 3]; 13] = [
    [1, -1, -1],
    [1, -1, 0],
    [1, -1, 1],
    [1, 0, -1],
    [1, 0, 0],
    [1, 0, 1],
    [1, 1, -1],
    [1, 1, 0],
    [1, 1, 1],
    [0, 1, -1],
    [0, 1, 0],
    [0, 1, 1],
    [0, 0, 1],
];

impl NeighborGrid {
    /// [`NeighborGrid::build`] in a periodic box: all pairs (i, j), i < j, whose minimum-image
    /// separation is below r_i + r_j + skin (m). `lo` is the lower corner of the period and
    /// `len` its length per axis (0: not periodic); every centre must lie in [lo, lo + len) on
    /// the periodic axes, and each period must exceed 2 (2 r_max + skin) so that the minimum
    /// image is unique (the engine checks both).
    ///
    /// Images: each grain within the largest cutoff 2 r_max + skin of a lower face gets a copy
    /// shifted by +L beyond the upper face (and the edge and corner copies for two periodic
    /// axes), for half of the 26 shift directions only, so that a pair across a seam is seen
    /// once, as grain against image. The hierarchical grid runs on grains plus images; pairs
    /// against an image are mapped back to the grain and the rows re-sorted. Output is the same
    /// for any thread count.
    pub fn build_periodic(
        &mut self,
        pos: &[[f64; 3]],
        radius: &[f64],
        skin: f64,
        lo: [f64; 3],
        len: [f64; 3],
        pairs: &mut PairList,
    ) {
        assert_eq!(pos.len(), radius.len(), "pos and radius lengths differ");
        let n = pos.len();
        if len.iter().all(|&l| l <= 0.0) || n == 0 {
            return self.build(pos, radius, skin, pairs);
        }
        let rmax = radius.iter().copied().fold(0.0f64, f64::max);
        let reach = 2.0 * rmax + skin;
        let mut ipos = std::mem::take(&mut self.img_pos);
        let mut irad = std::mem::take(&mut self.img_radius);
        let mut src = std::mem::take(&mut self.img_src);
        let mut tmp = std::mem::take(&mut self.img_pairs);
        let mut rows = std::mem::take(&mut self.img_rows);
        ipos.clear();
        irad.clear();
        src.clear();
        ipos.extend_from_slice(pos);
        irad.extend_from_slice(radius);
        for s in HALF_SHIFTS {
            if (0..3).any(|d| s[d] != 0 && len[d] <= 0.0) {
                continue;
            }
            for (i, (x, &r)) in pos.iter().zip(radius).enumerate() {
                let near = (0..3).all(|d| match s[d] {
                    0 => true,
                    1 => x[d] - lo[d] < reach,
                    _ => lo[d] + len[d] - x[d] < reach,
                });
                if near {
                    ipos.push(std::array::from_fn(|d| x[d] + f64::from(s[d]) * len[d]));
                    irad.push(r);
                    src.push(i as u32);
                }
            }
        }
        self.build(&ipos, &irad, skin, &mut tmp);
        // rows of the result: grain-grain pairs keep their row; grain-image pairs (a, img b)
        // become (min(a, b), max(a, b)); image-image pairs repeat a grain-image pair and go
        rows.clear();
        rows.resize(n + 1, 0);
        for a in 0..n {
            for &b in tmp.partners_of(a) {
                let b = b as usize;
                if b < n {
                    rows[a + 1] += 1;
                } else {
                    let j = src[b - n] as usize;
                    if j != a {
                        rows[a.min(j) + 1] += 1;
                    }
                }
            }
        }
        for i in 0..n {
            rows[i + 1] += rows[i];
        }
        pairs.offsets.clear();
        pairs.offsets.extend_from_slice(&rows);
        pairs.partners.clear();
        pairs.partners.resize(rows[n], 0);
        for a in 0..n {
            for &b in tmp.partners_of(a) {
                let b = b as usize;
                let (row, partner) = if b < n {
                    (a, b)
                } else {
                    let j = src[b - n] as usize;
                    if j == a {
                        continue;
                    }
                    (a.min(j), a.max(j))
                };
                pairs.partners[rows[row]] = partner as u32;
                rows[row] += 1;
            }
        }
        let offsets = &pairs.offsets;
        let mut rest = &mut pairs.partners[..];
        for i in 0..n {
            let (row, tail) = std::mem::take(&mut rest).split_at_mut(offsets[i + 1] - offsets[i]);
            row.sort_unstable();
            debug_assert!(
                row.windows(2).all(|w| w[0] < w[1]),
                "a pair seen twice: period too short for the cutoff"
            );
            rest = tail;
        }
        self.img_pos = ipos;
        self.img_radius = irad;
        self.img_src = src;
        self.img_pairs = tmp;
        self.img_rows = rows;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Test data come from the engine's own generator.
    use crate::rng::Rng;

    /// Standard normal deviate (Box–Muller) for log-normal test radii.
    fn normal(rng: &mut Rng) -> f64 {
        let u = rng.uniform().max(1e-300);
        let v = rng.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    fn brute(pos: &[[f64; 3]], radius: &[f64], skin: f64) -> PairList {
        let n = pos.len();
        let mut pl = PairList::new();
        for i in 0..n {
            for j in i + 1..n {
                let cut = radius[i] + radius[j] + skin;
                if dist2(&pos[i], &pos[j]) < cut * cut {
                    pl.partners.push(j as u32);
                }
            }
            pl.offsets.push(pl.partners.len());
        }
        pl
    }

    fn check(pos: &[[f64; 3]], radius: &[f64], skin: f64) -> PairList {
        let expect = brute(pos, radius, skin);
        let mut grid = NeighborGrid::new();
        let mut got = PairList::new();
        grid.build(pos, radius, skin, &mut got);
        assert_eq!(got, expect, "hierarchical grid differs from brute force");
        // second build on the same buffers gives the same answer
        grid.build(pos, radius, skin, &mut got);
        assert_eq!(got, expect, "rebuild differs");
        let mut uni = UniformGrid::new();
        let mut got_u = PairList::new();
        uni.build(pos, radius, skin, &mut got_u);
        assert_eq!(got_u, expect, "uniform baseline differs from brute force");
        expect
    }

    /// Random positions in a cube sized so that the solid volume fraction is `phi`
    /// (overlaps allowed: this is a geometric test, not a packing).
    fn cloud(rng: &mut Rng, radius: &[f64], phi: f64, origin: f64) -> Vec<[f64; 3]> {
        let vs: f64 = radius
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .sum();
        let side = (vs / phi).cbrt();
        (0..radius.len())
            .map(|_| [0, 1, 2].map(|_| origin + side * rng.uniform()))
            .collect()
    }

    fn binary(rng: &mut Rng, n: usize, ratio: f64, n_big: usize) -> Vec<f64> {
        let r = 1e-3;
        let mut v: Vec<f64> = (0..n).map(|_| r * (0.95 + 0.1 * rng.uniform())).collect();
        for _ in 0..n_big {
            let idx = (rng.next_u64() as usize) % n;
            v[idx] = r * ratio * (0.95 + 0.1 * rng.uniform());
        }
        v
    }

    #[test]
    fn empty_and_single() {
        let mut g = NeighborGrid::new();
        let mut pl = PairList::new();
        g.build(&[], &[], 1e-4, &mut pl);
        assert_eq!(pl.offsets, vec![0]);
        assert!(pl.is_empty());
        g.build(&[[1.0, -2.0, 3.0]], &[1e-3], 1e-4, &mut pl);
        assert_eq!(pl.offsets, vec![0, 0]);
        assert_eq!(pl.partners_of(0), &[] as &[u32]);
        g.build(&[], &[], 0.0, &mut pl);
        assert_eq!(pl.n_particles(), 0);
    }

    #[test]
    fn uniform_radii() {
        let mut rng = Rng::seed_from_u64(1);
        let radius: Vec<f64> = (0..3000).map(|_| 1e-3 * (0.5 + rng.uniform())).collect();
        let pos = cloud(&mut rng, &radius, 0.4, 0.0);
        let pl = check(&pos, &radius, 2e-4);
        assert!(pl.len() > 3000, "test set too sparse: {}", pl.len());
    }

    #[test]
    fn binary_ratios() {
        for (seed, ratio, n_big) in [(2, 14.0, 20), (3, 50.0, 4), (4, 100.0, 2), (5, 100.0, 1)] {
            let mut rng = Rng::seed_from_u64(seed);
            let radius = binary(&mut rng, 3000, ratio, n_big);
            // small grains dense around the big ones: big grains volume ~ comparable
            let pos = cloud(&mut rng, &radius, 0.6, -0.01);
            let pl = check(&pos, &radius, 1e-4);
            assert!(pl.len() > 100, "ratio {ratio}: only {} pairs", pl.len());
        }
    }

    #[test]
    fn lognormal() {
        let mut rng = Rng::seed_from_u64(6);
        let radius: Vec<f64> = (0..3000)
            .map(|_| 1e-3 * (0.8 * normal(&mut rng)).exp().min(60.0))
            .collect();
        let pos = cloud(&mut rng, &radius, 0.5, 0.02);
        check(&pos, &radius, 1e-4);
        check(&pos, &radius, 0.0);
        check(&pos, &radius, 3e-3);
    }

    #[test]
    fn coincident_and_near_coincident() {
        let mut pos = vec![[0.1, 0.1, 0.1]; 5];
        pos.push([0.1 + 1e-15, 0.1, 0.1]);
        pos.push([0.1, 0.1 - 1e-17, 0.1]);
        pos.push([0.1 + 2e-3, 0.1, 0.1]);
        let radius = vec![1e-3; pos.len()];
        let pl = check(&pos, &radius, 0.0);
        assert!(pl.len() >= 7 * 6 / 2);
        // zero radii, zero skin: nothing can be closer than 0
        let pl0 = check(&pos, &vec![0.0; pos.len()], 0.0);
        assert!(pl0.is_empty());
    }

    #[test]
    fn exactly_on_cell_borders_and_cutoff() {
        // lattice spacing = cutoff exactly: distance == cut must NOT be a pair; with the
        // diagonal and a slightly smaller spacing it must
        let r = 0.5e-3;
        let skin = 1e-4;
        let cut = 2.0 * r + skin;
        for spacing in [cut, cut * (1.0 - 1e-12), cut * 0.5, cut * 2.0] {
            let mut pos = Vec::new();
            for a in 0..6 {
                for b in 0..6 {
                    for c in 0..6 {
                        pos.push([a as f64 * spacing, b as f64 * spacing, c as f64 * spacing]);
                    }
                }
            }
            let radius = vec![r; pos.len()];
            check(&pos, &radius, skin);
        }
    }

    #[test]
    fn negative_coordinates_and_far_offsets() {
        let mut rng = Rng::seed_from_u64(7);
        let radius: Vec<f64> = (0..1500).map(|_| 1e-3 * (0.2 + rng.uniform())).collect();
        let pos = cloud(&mut rng, &radius, 0.3, -50.0);
        check(&pos, &radius, 1e-4);
        // a far outlier stretches the box past the 20-bit cell-coordinate wrap
        let mut pos2 = pos.clone();
        pos2[0] = [1e4, -1e4, 3e3];
        pos2[1] = [1e4 + 1e-3, -1e4, 3e3];
        check(&pos2, &radius, 1e-4);
    }

    #[test]
    fn single_huge_grain_among_tiny_ones() {
        let mut rng = Rng::seed_from_u64(8);
        let n = 4000;
        let r = 1e-4;
        let mut radius = vec![r; n];
        radius[1234] = 100.0 * r;
        let mut pos: Vec<[f64; 3]> = (0..n)
            .map(|_| [0, 1, 2].map(|_| 0.025 * (rng.uniform() - 0.5)))
            .collect();
        pos[1234] = [0.0, 0.0, 0.0];
        // put tiny grains right on the big surface
        for p in pos.iter_mut().take(500) {
            let v = [normal(&mut rng), normal(&mut rng), normal(&mut rng)];
            let nv = dist2(&v, &[0.0; 3]).sqrt();
            let d = 101.0 * r + (rng.uniform() - 0.5) * 4e-5;
            *p = v.map(|x| x / nv * d);
        }
        let pl = check(&pos, &radius, 5e-5);
        let big_pairs = pl.iter().filter(|&(i, j)| i == 1234 || j == 1234).count();
        assert!(big_pairs > 200, "big grain has only {big_pairs} partners");
        let g = {
            let mut g = NeighborGrid::new();
            let mut p = PairList::new();
            g.build(&pos, &radius, 5e-5, &mut p);
            g
        };
        let occupied = g.levels().iter().filter(|l| l.count > 0).count();
        assert_eq!(occupied, 2);
    }

    #[test]
    fn ratio_beyond_max_levels() {
        // 1:10^4 (more size classes than MAX_LEVELS): the finest grains share the last level
        let mut rng = Rng::seed_from_u64(11);
        let n = 2500;
        let mut radius: Vec<f64> = (0..n)
            .map(|_| 1e-6 * 10f64.powf(2.0 * rng.uniform()))
            .collect();
        for r in radius.iter_mut().take(5) {
            *r = 1e-2;
        }
        let pos: Vec<[f64; 3]> = (0..n)
            .map(|_| [0, 1, 2].map(|_| 0.004 * rng.uniform()))
            .collect();
        let pl = check(&pos, &radius, 1e-6);
        assert!(pl.len() > 5 * (n - 5) / 2, "big grains must see most fines");
        let mut g = NeighborGrid::new();
        let mut p = PairList::new();
        g.build(&pos, &radius, 1e-6, &mut p);
        assert_eq!(g.levels().len(), MAX_LEVELS);
        assert!(g.levels()[0].count > 0 && g.levels()[MAX_LEVELS - 1].count == 5);
    }

    #[test]
    fn thread_count_independent() {
        let mut rng = Rng::seed_from_u64(9);
        let radius: Vec<f64> = (0..20000)
            .map(|_| 1e-3 * (0.7 * normal(&mut rng)).exp().min(30.0))
            .collect();
        let pos = cloud(&mut rng, &radius, 0.5, 0.0);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut g = NeighborGrid::new();
                let mut p = PairList::new();
                g.build(&pos, &radius, 1e-4, &mut p);
                p
            })
        };
        let a = run(1);
        let b = run(4);
        assert_eq!(a, b);
        assert!(a.len() > 10000);
        let mut u = UniformGrid::new();
        let mut c = PairList::new();
        u.build(&pos, &radius, 1e-4, &mut c);
        assert_eq!(a, c);
    }

    #[test]
    fn steady_state_reuses_buffers() {
        let mut rng = Rng::seed_from_u64(10);
        let radius: Vec<f64> = (0..5000).map(|_| 1e-3 * (0.5 + rng.uniform())).collect();
        let mut pos = cloud(&mut rng, &radius, 0.4, 0.0);
        let mut g = NeighborGrid::new();
        let mut p = PairList::new();
        g.build(&pos, &radius, 1e-4, &mut p);
        g.build(&pos, &radius, 1e-4, &mut p);
        let caps = (
            g.entries.capacity(),
            g.table.capacity(),
            p.partners.capacity(),
            p.offsets.capacity(),
        );
        for p_ in pos.iter_mut() {
            p_[0] += 1e-6; // tiny move, same structure
        }
        g.build(&pos, &radius, 1e-4, &mut p);
        assert_eq!(
            caps,
            (
                g.entries.capacity(),
                g.table.capacity(),
                p.partners.capacity(),
                p.offsets.capacity()
            )
        );
    }

    /// Brute-force minimum-image pairs.
    fn brute_periodic(pos: &[[f64; 3]], radius: &[f64], skin: f64, len: [f64; 3]) -> PairList {
        let n = pos.len();
        let mut pl = PairList::new();
        for i in 0..n {
            for j in i + 1..n {
                let mut d = [0.0; 3];
                for k in 0..3 {
                    d[k] = pos[i][k] - pos[j][k];
                    if len[k] > 0.0 {
                        d[k] -= len[k] * (d[k] / len[k]).round();
                    }
                }
                let cut = radius[i] + radius[j] + skin;
                if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < cut * cut {
                    pl.partners.push(j as u32);
                }
            }
            pl.offsets.push(pl.partners.len());
        }
        pl
    }

    #[test]
    fn periodic_matches_brute_force() {
        for (seed, axes) in [(21, [true, true]), (22, [true, false]), (23, [false, true])] {
            let mut rng = Rng::seed_from_u64(seed);
            let radius = binary(&mut rng, 2500, 5.0, 30);
            let lo = [-0.01, 0.02, 0.0];
            let side = 0.03;
            let len = [
                if axes[0] { side } else { 0.0 },
                if axes[1] { side } else { 0.0 },
                0.0,
            ];
            let pos: Vec<[f64; 3]> = (0..radius.len())
                .map(|_| std::array::from_fn(|d| lo[d] + side * rng.uniform()))
                .collect();
            let expect = brute_periodic(&pos, &radius, 1e-4, len);
            let mut g = NeighborGrid::new();
            let mut got = PairList::new();
            g.build_periodic(&pos, &radius, 1e-4, lo, len, &mut got);
            assert_eq!(
                got, expect,
                "periodic grid differs from brute force ({axes:?})"
            );
            let seam = expect
                .iter()
                .filter(|&(i, j)| {
                    (0..2).any(|k| len[k] > 0.0 && (pos[i][k] - pos[j][k]).abs() > 0.5 * side)
                })
                .count();
            assert!(seam > 50, "too few pairs across the seam: {seam}");
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(3)
                .build()
                .unwrap();
            let got3 = pool.install(|| {
                let mut g = NeighborGrid::new();
                let mut p = PairList::new();
                g.build_periodic(&pos, &radius, 1e-4, lo, len, &mut p);
                p
            });
            assert_eq!(got3, expect, "periodic build depends on the thread count");
        }
    }
}
