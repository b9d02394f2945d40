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
//! force in `tests.rs`.
//!
//! # Determinism and parallelism
//!
//! The search runs in parallel (rayon) over fixed-size chunks of the sorted particle array, each
//! chunk writing its pairs into its own buffer. Rows are then counted (atomic integer adds:
//! order-independent), prefix-summed, scattered, and every row is sorted. The result is a set
//! per row in ascending order, bit-identical for any thread count. All scratch buffers live in
//! the [`NeighborGrid`] and are reused: steady-state builds do not allocate once the buffers
//! have grown to the working size.
//!
//! # Files
//!
//! * `hierarchical/`: [`NeighborGrid`], the multilevel grid the engine uses: `mod.rs` the build
//!   and its search kernels, `periodic.rs` the periodic build through image grains;
//! * `uniform.rs`: [`UniformGrid`], the LIGGGHTS-style single grid that the tests and
//!   `benches/neighbors.rs` compare against;
//! * `tests.rs`: both grids against brute force.

mod hierarchical;
#[cfg(test)]
mod tests;
mod uniform;

pub use hierarchical::{LevelInfo, NeighborGrid};
pub use uniform::UniformGrid;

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

    /// Whether every partner j of the rows `offsets` (CSR over `partners`, as the fields) is
    /// above its row i, as the builders make them: what the force evaluation's sweep relies on
    /// (a pair is owned by its lower index). `offsets` must be ascending and end at
    /// `partners.len()`.
    pub fn partners_above_rows(offsets: &[usize], partners: &[u32]) -> bool {
        offsets
            .windows(2)
            .enumerate()
            .all(|(i, w)| partners[w[0]..w[1]].iter().all(|&j| j as usize > i))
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
fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz
}
