//! The flag-only search of a [`DomainIndex`](super::DomainIndex): is some training row within the
//! threshold of a row? Three stages, each settling what it can with certainty:
//!
//! 1. **Fast first leaf.** Rows go [`BATCH`] at a time: standardised with a multiplication by
//!    the reciprocal scale (`z'`, no division), each descends a k-d tree over the distinct
//!    standardised training rows (one comparison per level, the tree copied into a complete tree
//!    in heap order so that the descent has no branch; the rows' descents overlap), and the LANES
//!    training rows of the leaf reached get their squared distances `e'` from `z'` in one vector
//!    pass, in f32 (`z'` and the leaf blocks rounded to f32). A lane whose sum is at most a
//!    threshold below `e_max` by more than `z'`, the f32 values and the rounding of the pass can
//!    move `e` (see below) settles the row inside. This settles every resampled training row and
//!    ~58 % of mixtures of two training GSDs.
//! 2. **Lifted bounds** (`bound.rs`). A row the first leaf did not settle gets, from `z'`, lower
//!    and upper bounds of its squared distance to *every* training row from its projection onto
//!    8 principal axes and its residual norm (f32, 16 training rows a vector, groups of 16 with a
//!    box bound each): an upper bound within the threshold settles it inside, no lower bound
//!    within it settles it outside (~3/4 of such mixtures together); the training rows whose
//!    lower bound does not exclude them (about one per row left) get their exact distance from
//!    the exact `z`.
//! 3. **Exact depth-first search**, only where the first two cannot be used (an infinite range
//!    bound, a tree deeper than [`FAST_DEPTH`], more than 256 inputs, a row 1e14 from the
//!    training rows, axes that cannot be made orthonormal): the descent and leaf pass from the
//!    exact `z`, then the cells of the tree depth first with the cell bounds of Arya & Mount and
//!    each leaf's box, stopping at the first leaf that holds a row within the threshold.
//!
//! Cost for the shipped model (25 inputs, 450 distinct training rows, 69 leaves; one thread,
//! AVX-512, `stages DIR ROWS domain best SET`): resampled training rows ~121 ns, mixtures ~282 ns
//! per row at 4000 rows, ~146 and ~373 ns at 10^6 rows (before: ~200 and ~730 ns with the exact
//! first leaf and the depth-first search after a miss; benchmarks/README.md, session 12).
//!
//! Why a second structure: the nearest-row search ([`rows_generic`](super::search)) must find
//! the minimum, so it projects every row onto the principal axes and bounds every leaf before it
//! looks at one (~4400 instructions per row for the shipped model, more than the network). The flag
//! needs any row within the threshold, and most rows a user asks about have one in the first leaf
//! their descent reaches.
//!
//! Exactness. A row is inside iff `sqrt(e) <= threshold` for the exact squared distance `e` of some
//! training row, computed as [`exact_sq`](super::search) computes it (four partial sums by input
//! index mod 4, added `(s0 + s1) + (s2 + s3)`), tested as `e <= e_max`, the largest double whose
//! square root is at most the threshold (the same verdict for every double, sqrt being correctly
//! rounded and monotone). Every `e` that decides a verdict is computed exactly so: the exact leaf
//! pass keeps one lane per training row and the same operations in the same order per lane, and
//! the candidates of the lifted bounds get `exact_sq`'s operations on rows padded with zeros (which
//! add exact zeros). The other tests only settle a row when they are certain. The fast first leaf:
//! the vector `v'` of differences of the f32 row and the f32 training row is within `δ = 1e-7 (1 +
//! |z'| + T)` of the exact `z - t` (f32 rounding 2^-24 of each value, `|z' - z| <= 3.1 2^-53 |z|`;
//! T the largest norm of a training row), and the f32 sum `s` of its squares (fused or not) is
//! within relative `γ = 1e-5` of `|v'|^2` (above (p4 / 4 + 4) 2^-23 for p4 <= 256), so `sqrt(e) <=
//! sqrt(s (1 + γ)) + δ`; a lane settles the row when `s <= A - B |z'|^2` (in f32, rounded down), with
//! `A = (D^2 - 2 D 1e-7 (1.5 + T)) / (1 + γ)`, `B = D 1e-7 / (1 + γ)`, `D = sqrt(e_max) (1 - 1e-9)`:
//! since `(D - δ)^2 >= D^2 - 2 D δ` and `1 + |z'| <= 1.5 + |z'|^2 / 2`, that gives `sqrt(e) <= D`,
//! and the exact `e` (relative rounding ~1e-15) stays below `e_max`. The lifted bounds have the
//! margins of `bound.rs`; the
//! cell bounds of the depth-first search skip a cell only above `cap = e_max (1 + 1e-9)`, far above
//! their ~1e-14 relative rounding. So the flag equals `check`'s `distance <= threshold` bit for
//! bit, ties at the threshold included, on every kernel (tested).
//!
//! Identical training rows (replicate seeds of a GSD) are kept once (they have the same `e`).

use super::bound::{exact_padded, LiftBound, Query, Verdict, QL};
use super::{DomainIndex, LANES};

/// A child index with this bit set names a leaf (the rest of the bits its number).
const LEAF: u32 = 1 << 31;

/// Relative margin of the cell-bound pruning (see the module documentation).
const CAP_MARGIN: f64 = 1e-9;

/// Rows per batch of the fast first leaf (see the module documentation).
const BATCH: usize = 8;

/// Deepest tree the fast first leaf's complete-tree copy is made for (2^depth entries).
const FAST_DEPTH: usize = 20;

/// An inner node: the training rows with `z[axis] <= left_hi` went to `child[0]`, those with
/// `z[axis] >= right_lo` to `child[1]` (`left_hi < right_lo`: splits fall between distinct
/// values); a query goes to `child[1]` iff `z[axis] >= split`, the midpoint.
#[derive(Debug, Clone, Copy)]
struct Node {
    split: f64,
    left_hi: f64,
    right_lo: f64,
    axis: u32,
    child: [u32; 2],
}

/// Counters of the flag-only search (see [`DomainIndex::inside_stats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FlagStats {
    /// Rows searched (in range and finite; the others need no search).
    pub rows: u64,
    /// Rows decided inside by the first leaf of their descent.
    pub first_leaf: u64,
    /// Rows the lifted bounds certified inside (after a miss in the first leaf).
    pub bound_inside: u64,
    /// Rows the lifted bounds certified outside: no training row left to look at.
    pub bound_outside: u64,
    /// Exact distances to the training rows the lifted bounds left (rows neither certified).
    pub bound_exact: u64,
    /// Rows searched depth first in the tree (when the lifted bounds cannot be used).
    pub tree_rows: u64,
    /// Rows the training rows' box alone rejected (in the depth-first search).
    pub box_rejects: u64,
    /// Leaves whose LANES distances were computed (the first one included).
    pub leaves: u64,
}

/// The k-d tree of the flag-only search, and the padded per-input arrays of its vector pass.
#[derive(Debug, Clone)]
pub(super) struct FlagTree {
    p: usize,
    /// p rounded up to a multiple of 4 (the inputs of a leaf block; the padding is 0 in `z` and in
    /// the block, so it adds exact zeros).
    p4: usize,
    /// p rounded up to a multiple of 8: the length of the standardised row buffer.
    pp: usize,
    nodes: Vec<Node>,
    /// Root (a node index, or a leaf with [`LEAF`]).
    root: u32,
    /// Leaves: `leaf_z[(l * p4 + i) * LANES + lane]` input i of the lane's training row (NaN in
    /// padding lanes, 0 in padding inputs).
    leaf_z: Vec<f64>,
    /// Leaves' boxes: `leaf_box[(2 l + s) * p4 + i]` the least (s = 0) and the largest (s = 1)
    /// input i of the leaf's training rows (0 in padding inputs).
    leaf_box: Vec<f64>,
    /// Per-input range of the training rows, the root cell: least values, then largest (p4 each,
    /// 0 in padding inputs).
    root_box: Vec<f64>,
    /// The range test's bounds, the mean and the scale, padded to `pp` with -inf, +inf, 0, 1.
    pub(super) lo_tol: Vec<f64>,
    pub(super) hi_tol: Vec<f64>,
    pub(super) mean: Vec<f64>,
    pub(super) scale: Vec<f64>,
    /// Largest double whose square root is at most the threshold.
    e_max: f64,
    /// `e_max (1 + CAP_MARGIN)`: cells with a larger bound are skipped.
    cap: f64,
    /// Depth of the tree (bounds the search stack).
    depth: usize,
    /// Whether every range bound is finite (then a row in range is finite).
    bounds_finite: bool,
    /// `1 / scale`, rounded, padded to `pp` with 1 (the fast first leaf's standardisation).
    inv_scale: Vec<f64>,
    /// `(A, B)`: a lane of the fast first leaf whose f32 sum is at most `A - B |z'|^2` is
    /// certainly within the threshold (module documentation); `None` disables the batched path
    /// (an infinite range bound, a tree deeper than [`FAST_DEPTH`], more than 256 inputs).
    fast: Option<(f64, f64)>,
    /// The fast first leaf's blocks: `leaf32[(l * p4 + i) * LANES + lane]`, `leaf_z` in f32.
    leaf32: Vec<f32>,
    /// The first descent as a complete tree of depth `fdepth` in heap order (children of i at
    /// 2 i + 1 and 2 i + 2): split and axis of the inner positions (+inf and 0 below a shallow
    /// leaf: always left), then the leaf at each of the 2^fdepth bottom positions.
    fdepth: usize,
    fsplit: Vec<f64>,
    faxis: Vec<u32>,
    fleaf: Vec<u32>,
    /// The distinct training rows, padded to p4 with zeros, row-major (the lifted bounds'
    /// candidates get their exact distances from these).
    rows4: Vec<f64>,
    /// The lifted bounds over the distinct training rows (`None`: see [`LiftBound::new`]).
    lift: Option<LiftBound>,
}

/// The largest double `x` with `x.sqrt() <= t` (t >= 0, not NaN).
fn largest_sq_within(t: f64) -> f64 {
    let mut x = t * t;
    if x.is_infinite() {
        return x;
    }
    while x > 0.0 && x.sqrt() > t {
        x = x.next_down();
    }
    while x.next_up().is_finite() && x.next_up().sqrt() <= t {
        x = x.next_up();
    }
    x
}

impl FlagTree {
    /// The tree over the n standardised training rows `points` (n x p row-major, finite), with
    /// the range test's bounds `lo_tol`, `hi_tol`, the standardisation and the threshold, and
    /// the lifted bounds on the principal axes `u` (p x k row-major) about `mu`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        points: &[f64],
        p: usize,
        lo_tol: &[f64],
        hi_tol: &[f64],
        mean: &[f64],
        scale: &[f64],
        threshold: f64,
        (mu, u, k): (&[f64], &[f64], usize),
    ) -> Self {
        // distinct rows only (bitwise): duplicates cannot be split and give the same distance
        let row = |r: usize| &points[r * p..(r + 1) * p];
        let bits = |r: usize| row(r).iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let mut idx: Vec<usize> = (0..points.len() / p).collect();
        idx.sort_by(|&a, &b| bits(a).cmp(&bits(b)).then(a.cmp(&b)));
        idx.dedup_by(|a, b| bits(*a) == bits(*b));
        let p4 = p.div_ceil(4) * 4;
        let mut root_box = vec![0.0; 2 * p4];
        for i in 0..p {
            let col = idx.iter().map(|&r| points[r * p + i]);
            root_box[i] = col.clone().fold(f64::INFINITY, f64::min);
            root_box[p4 + i] = col.fold(f64::NEG_INFINITY, f64::max);
        }
        let pp = p.div_ceil(8) * 8;
        let pad = |v: &[f64], fill: f64| {
            let mut out = v.to_vec();
            out.resize(pp, fill);
            out
        };
        let e_max = largest_sq_within(threshold);
        let bounds_finite = lo_tol.iter().chain(hi_tol).all(|v| v.is_finite());
        // the fast first leaf: (see the module documentation) D' = sqrt(e_max) (1 - 1e-9),
        // T the largest norm of a training row, gamma = 1e-5
        let tmax = idx
            .iter()
            .map(|&r| row(r).iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        let dp = e_max.sqrt() * (1.0 - 1e-9);
        let fast = (bounds_finite && p4 <= 256 && dp.is_finite()).then(|| {
            let g = 1.0 + 1e-5;
            (
                (dp * dp - 2.0 * dp * 1e-7 * (1.5 + tmax)) / g,
                dp * 1e-7 / g,
            )
        });
        let inv_scale: Vec<f64> = scale.iter().map(|s| 1.0 / s).collect();
        let mut rows4 = vec![0.0; idx.len() * p4];
        for (t, &r) in idx.iter().enumerate() {
            rows4[t * p4..t * p4 + p].copy_from_slice(row(r));
        }
        let distinct: Vec<f64> = idx.iter().flat_map(|&r| row(r).iter().copied()).collect();
        let lift = LiftBound::new(&distinct, p, pp, mu, u, k);
        let mut t = FlagTree {
            p,
            p4,
            pp,
            nodes: Vec::new(),
            root: 0,
            leaf_z: Vec::new(),
            leaf_box: Vec::new(),
            root_box,
            lo_tol: pad(lo_tol, f64::NEG_INFINITY),
            hi_tol: pad(hi_tol, f64::INFINITY),
            mean: pad(mean, 0.0),
            scale: pad(scale, 1.0),
            e_max,
            cap: e_max * (1.0 + CAP_MARGIN),
            depth: 0,
            bounds_finite,
            inv_scale: pad(&inv_scale, 1.0),
            fast,
            leaf32: Vec::new(),
            fdepth: 0,
            fsplit: Vec::new(),
            faxis: Vec::new(),
            fleaf: Vec::new(),
            rows4,
            lift,
        };
        t.root = t.split(points, &mut idx, 0);
        if t.depth <= FAST_DEPTH {
            t.fdepth = t.depth;
            let inner = (1usize << t.fdepth) - 1;
            t.fsplit = vec![f64::INFINITY; inner];
            t.faxis = vec![0; inner];
            t.fleaf = vec![0; inner + 1];
            t.fill(t.root, 0, 0);
        } else {
            t.fast = None;
        }
        t.leaf32 = t.leaf_z.iter().map(|&v| v as f32).collect();
        t
    }

    /// Leaf `l`'s f32 block of the fast first leaf (p4 x LANES, column-wise).
    #[inline(always)]
    fn block32(&self, l: usize) -> &[f32] {
        &self.leaf32[l * self.p4 * LANES..(l + 1) * self.p4 * LANES]
    }

    /// Copy the subtree `node` to heap position `pos` (depth `d`) of the complete tree.
    fn fill(&mut self, node: u32, pos: usize, d: usize) {
        if d == self.fdepth {
            debug_assert!(node & LEAF != 0, "the deepest leaves are at fdepth");
            self.fleaf[pos - self.fsplit.len()] = node;
            return;
        }
        let child = if node & LEAF != 0 {
            [node; 2] // fsplit[pos] stays +inf: always left
        } else {
            let nd = self.nodes[node as usize];
            self.fsplit[pos] = nd.split;
            self.faxis[pos] = nd.axis;
            nd.child
        };
        self.fill(child[0], 2 * pos + 1, d + 1);
        self.fill(child[1], 2 * pos + 2, d + 1);
    }

    /// The leaves the first descents of the BATCH rows `zb` (pp values each) reach, level by
    /// level so that the rows' dependent loads overlap (the same leaves as the descent of
    /// [`near`](Self::near) on the same rows).
    #[inline(always)]
    fn descend_batch(&self, zb: &[f64]) -> [usize; BATCH] {
        debug_assert!(zb.len() >= BATCH * self.pp);
        let mut pos = [0usize; BATCH];
        // row by row: each row's descent is a chain of dependent loads, but the rows' chains
        // are independent and branch-free, so they overlap out of order (a version the compiler
        // vectorised level by level, with gathers, was slower: their latency is on the chain)
        for (r, ps) in pos.iter_mut().enumerate() {
            let zr = &zb[r * self.pp..(r + 1) * self.pp];
            for _ in 0..self.fdepth {
                debug_assert!(*ps < self.fsplit.len());
                // SAFETY: at level d < fdepth, pos < 2^(d+1) - 1 <= fsplit.len() (= faxis's);
                // axes are < p <= pp = zr.len()
                unsafe {
                    let a = *self.faxis.get_unchecked(*ps) as usize;
                    let za = *zr.get_unchecked(a);
                    *ps = 2 * *ps + 1 + usize::from(za >= *self.fsplit.get_unchecked(*ps));
                }
            }
        }
        pos.map(|ps| (self.fleaf[ps - self.fsplit.len()] & !LEAF) as usize)
    }

    /// Split `idx` at a gap of its widest input (the gap nearest to whole leaves of LANES rows
    /// on each side), recursively, until at most LANES rows remain; returns the subtree's index.
    fn split(&mut self, points: &[f64], idx: &mut [usize], depth: usize) -> u32 {
        let (p, p4) = (self.p, self.p4);
        self.depth = self.depth.max(depth);
        if idx.len() <= LANES {
            let l = self.leaf_z.len() / (p4 * LANES);
            self.leaf_z.resize((l + 1) * p4 * LANES, 0.0);
            for lane in idx.len()..LANES {
                for i in 0..p4 {
                    self.leaf_z[(l * p4 + i) * LANES + lane] = f64::NAN;
                }
            }
            for (lane, &r) in idx.iter().enumerate() {
                for i in 0..p {
                    self.leaf_z[(l * p4 + i) * LANES + lane] = points[r * p + i];
                }
            }
            let mut bx = vec![0.0; 2 * p4];
            for i in 0..p {
                let col = idx.iter().map(|&r| points[r * p + i]);
                bx[i] = col.clone().fold(f64::INFINITY, f64::min);
                bx[p4 + i] = col.fold(f64::NEG_INFINITY, f64::max);
            }
            self.leaf_box.extend(bx);
            return LEAF | l as u32;
        }
        let mut widest = (0, -1.0);
        for j in 0..p {
            let (lo, hi) = idx
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
                    (lo.min(points[r * p + j]), hi.max(points[r * p + j]))
                });
            if hi - lo > widest.1 {
                widest = (j, hi - lo);
            }
        }
        let a = widest.0;
        let v = |r: usize| points[r * p + a];
        idx.sort_by(|&x, &y| v(x).total_cmp(&v(y)).then(x.cmp(&y)));
        let target = idx.len().div_ceil(2 * LANES) * LANES;
        let target = if target >= idx.len() {
            idx.len() / 2
        } else {
            target
        };
        // the rows are distinct, so their widest input has a width > 0 and at least one gap
        let h = (1..idx.len())
            .filter(|&h| v(idx[h - 1]) < v(idx[h]))
            .min_by_key(|&h| (h.abs_diff(target), h))
            .expect("distinct rows have a gap on their widest input");
        let (left_hi, right_lo) = (v(idx[h - 1]), v(idx[h]));
        let node = self.nodes.len();
        self.nodes.push(Node {
            split: 0.5 * left_hi + 0.5 * right_lo,
            left_hi,
            right_lo,
            axis: a as u32,
            child: [0, 0],
        });
        let (l, r) = idx.split_at_mut(h);
        let left = self.split(points, l, depth + 1);
        let right = self.split(points, r, depth + 1);
        self.nodes[node].child = [left, right];
        node as u32
    }

    /// Number of leaves.
    pub(super) fn leaves(&self) -> usize {
        self.leaf_z.len() / (self.p4 * LANES)
    }

    /// Leaf `l`'s block (p4 x LANES, column-wise).
    #[inline(always)]
    fn block(&self, l: usize) -> &[f64] {
        &self.leaf_z[l * self.p4 * LANES..(l + 1) * self.p4 * LANES]
    }

    /// Whether the finite standardised row `z` (padded to `pp` with zeros) is within the
    /// threshold of some training row. `leaf_hit(block, z, e_max)`: whether some lane of a leaf
    /// block has `e <= e_max`; `box_sq(box, z, off)`: the squared distance from z to a box (a
    /// lower bound of its rows' `e`, up to rounding), and the per-input distances into `off` if
    /// given. `off`, `stack`, `log`: scratch (p4 values; vectors of capacity depth + 1).
    #[inline(always)]
    #[allow(clippy::type_complexity, clippy::too_many_arguments)]
    fn near(
        &self,
        z: &[f64],
        leaf_hit: &impl Fn(&[f64], &[f64], f64) -> bool,
        box_sq: &impl Fn(&[f64], &[f64], Option<&mut [f64]>) -> f64,
        off: &mut [f64],
        stack: &mut Vec<(u32, f64, u32, f64, u32)>,
        log: &mut Vec<(u32, f64)>,
        mut stats: Option<&mut FlagStats>,
    ) -> bool {
        // first descent: no bounds, one comparison per level
        let mut node = self.root;
        while node & LEAF == 0 {
            debug_assert!((node as usize) < self.nodes.len());
            // SAFETY: node indices and axes come from `split` (node < nodes.len(), axis < p <=
            // z.len()); unchecked, the level costs 9 instructions instead of 17
            let nd = unsafe { self.nodes.get_unchecked(node as usize) };
            let za = unsafe { *z.get_unchecked(nd.axis as usize) };
            node = nd.child[usize::from(za >= nd.split)];
        }
        let first = node;
        let hit = leaf_hit(self.block((node & !LEAF) as usize), z, self.e_max);
        if let Some(st) = stats.as_deref_mut() {
            st.tree_rows += 1;
            st.leaves += 1;
            st.first_leaf += u64::from(hit);
        }
        if hit {
            return true;
        }
        // the rest: depth first, near child first, cells whose bound exceeds cap skipped; the
        // root cell's bound is the distance to the training rows' box, per input
        let mut rd = box_sq(&self.root_box, z, Some(off));
        if rd > self.cap {
            if let Some(st) = stats.as_deref_mut() {
                st.box_rejects += 1;
            }
            return false;
        }
        // a stack entry: (cell, its bound, the input whose offset it changes, that offset, log
        // length when pushed); popping one undoes the offsets set since, then sets its own
        stack.clear();
        log.clear();
        let mut node = self.root;
        loop {
            while node & LEAF == 0 {
                debug_assert!((node as usize) < self.nodes.len());
                // SAFETY: as in the first descent (and off has p4 >= p values)
                let nd = unsafe { self.nodes.get_unchecked(node as usize) };
                let a = nd.axis as usize;
                let (za, old) = unsafe { (*z.get_unchecked(a), *off.get_unchecked(a)) };
                let right = za >= nd.split;
                let gap = if right {
                    za - nd.left_hi
                } else {
                    nd.right_lo - za
                };
                let far_rd = rd - old * old + gap * gap;
                if far_rd <= self.cap {
                    let far = nd.child[usize::from(!right)];
                    stack.push((far, far_rd, a as u32, gap, log.len() as u32));
                }
                node = nd.child[usize::from(right)];
            }
            let l = (node & !LEAF) as usize;
            if node != first
                && box_sq(
                    &self.leaf_box[2 * l * self.p4..2 * (l + 1) * self.p4],
                    z,
                    None,
                ) <= self.cap
            {
                let hit = leaf_hit(self.block(l), z, self.e_max);
                if let Some(st) = stats.as_deref_mut() {
                    st.leaves += 1;
                }
                if hit {
                    return true;
                }
            }
            let Some((cell, bound, a, gap, mark)) = stack.pop() else {
                return false;
            };
            while log.len() > mark as usize {
                let (i, v) = log.pop().expect("entries above the mark");
                off[i as usize] = v;
            }
            log.push((a, off[a as usize]));
            off[a as usize] = gap;
            rd = bound;
            node = cell;
        }
    }
}

/// The flag-only test of the rows of `x`: `in_range` and `inside` per row (the search runs only
/// for rows in range: `inside` needs both). `prologue(tree, row, z)`: the range test (returned)
/// and the standardised row (into `z`, padded with zeros); `prologue_fast`: the same with `z`
/// multiplied by the reciprocal scale (`z'`); `leaf_hit`, `box_sq`: see [`FlagTree::near`];
/// `leaf_fast(block32, z32, thr)`: whether some lane's f32 sum is at most `thr`; `to_f32(z,
/// z32)`: z in f32 and `|z|^2`; `query`, `scan`: the lifted bounds' query and verdict
/// ([`LiftBound::query`], [`LiftBound::scan_portable`]).
///
/// With the fast first leaf (module documentation), rows go BATCH at a time: `z'`, the descents
/// (row by row, each branch-free), the first leaves' f32 passes (a hit counts only at or below
/// the row's threshold `A - B |z'|^2`); a row
/// that is not settled so gets the lifted bounds from `z'`, and exact distances (from the exact
/// `z`) to the training rows they leave; without the bounds, the exact depth-first search.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn flag_rows_impl(
    ix: &DomainIndex,
    x: &[f64],
    in_range: &mut [bool],
    inside: &mut [bool],
    mut stats: Option<&mut FlagStats>,
    prologue: impl Fn(&FlagTree, &[f64], &mut [f64]) -> bool,
    prologue_fast: impl Fn(&FlagTree, &[f64], &mut [f64]) -> bool,
    leaf_hit: impl Fn(&[f64], &[f64], f64) -> bool,
    leaf_fast: impl Fn(&[f32], &[f32], f32) -> bool,
    to_f32: impl Fn(&[f64], &mut [f32]) -> f64,
    box_sq: impl Fn(&[f64], &[f64], Option<&mut [f64]>) -> f64,
    query: impl Fn(&LiftBound, &[f64], f64) -> Option<Query>,
    scan: impl Fn(&LiftBound, &Query, &mut [u32]) -> Verdict,
) {
    let (p, t) = (ix.p, &ix.flag);
    let mut z = vec![0.0f64; t.pp];
    let mut off = vec![0.0f64; t.p4];
    let mut stack = Vec::with_capacity(t.depth + 1);
    let mut log = Vec::with_capacity(t.depth + 1);
    let Some((fast_a, fast_b)) = t.fast else {
        for ((row, ir), ins) in x
            .chunks_exact(p)
            .zip(in_range.iter_mut())
            .zip(inside.iter_mut())
        {
            let inr = prologue(t, row, &mut z);
            *ir = inr;
            *ins = if !inr {
                false
            } else if t.bounds_finite || row.iter().all(|v| v.is_finite()) {
                if let Some(st) = stats.as_deref_mut() {
                    st.rows += 1;
                }
                t.near(
                    &z,
                    &leaf_hit,
                    &box_sq,
                    &mut off,
                    &mut stack,
                    &mut log,
                    stats.as_deref_mut(),
                )
            } else {
                // (only with an infinite range bound) the distance of `check`: NaN or +inf
                let d = if row.iter().any(|v| v.is_nan()) {
                    f64::NAN
                } else {
                    f64::INFINITY
                };
                d <= ix.threshold
            };
        }
        return;
    };
    // (fast is only set with finite range bounds: a row in range is finite)
    let pp = t.pp;
    let mut zb = vec![0.0f64; BATCH * pp];
    let mut z32 = vec![0.0f32; pp];
    let mut cand = vec![0u32; t.lift.as_ref().map_or(0, |l| l.groups() * QL)];
    for ((xb, irb), insb) in x
        .chunks(BATCH * p)
        .zip(in_range.chunks_mut(BATCH))
        .zip(inside.chunks_mut(BATCH))
    {
        for ((row, ir), zr) in xb
            .chunks_exact(p)
            .zip(irb.iter_mut())
            .zip(zb.chunks_exact_mut(pp))
        {
            *ir = prologue_fast(t, row, zr);
        }
        let leaf = t.descend_batch(&zb);
        for (r, ((row, &ir), ins)) in xb
            .chunks_exact(p)
            .zip(irb.iter())
            .zip(insb.iter_mut())
            .enumerate()
        {
            let zr = &zb[r * pp..(r + 1) * pp];
            if !ir {
                *ins = false;
                continue;
            }
            // z' in f32 and |z'|^2, the lanes' threshold A - B |z'|^2 rounded down to f32
            let ss = to_f32(zr, &mut z32);
            let thr = fast_a - fast_b * ss;
            let thr32 = if thr > 0.0 {
                (thr * (1.0 - 1e-6)) as f32
            } else {
                -1.0
            };
            let hit = leaf_fast(t.block32(leaf[r]), &z32, thr32);
            if let Some(st) = stats.as_deref_mut() {
                st.rows += 1;
                st.leaves += 1;
                st.first_leaf += u64::from(hit);
            }
            if hit {
                *ins = true;
                continue;
            }
            let qr = t
                .lift
                .as_ref()
                .and_then(|lb| Some((lb, query(lb, zr, t.e_max)?)));
            *ins = if let Some((lb, qr)) = qr {
                match scan(lb, &qr, &mut cand) {
                    Verdict::Inside => {
                        if let Some(st) = stats.as_deref_mut() {
                            st.bound_inside += 1;
                        }
                        true
                    }
                    Verdict::Candidates(0) => {
                        if let Some(st) = stats.as_deref_mut() {
                            st.bound_outside += 1;
                        }
                        false
                    }
                    Verdict::Candidates(nc) => {
                        prologue(t, row, &mut z);
                        let mut hit = false;
                        for &c in &cand[..nc] {
                            let c = c as usize;
                            if let Some(st) = stats.as_deref_mut() {
                                st.bound_exact += 1;
                            }
                            if exact_padded(&z, &t.rows4[c * t.p4..(c + 1) * t.p4]) <= t.e_max {
                                hit = true;
                                break;
                            }
                        }
                        hit
                    }
                }
            } else {
                prologue(t, row, &mut z);
                t.near(
                    &z,
                    &leaf_hit,
                    &box_sq,
                    &mut off,
                    &mut stack,
                    &mut log,
                    stats.as_deref_mut(),
                )
            };
        }
    }
}

/// The range test and `z = (x - mean) / scale` of one row, one input at a time.
#[inline(always)]
fn prologue_portable<const FAST: bool>(t: &FlagTree, row: &[f64], z: &mut [f64]) -> bool {
    let mut inr = true;
    for ((((zi, &m), (&lo, &hi)), (&mu, &sc)), &inv) in z
        .iter_mut()
        .zip(row)
        .zip(t.lo_tol.iter().zip(&t.hi_tol))
        .zip(t.mean.iter().zip(&t.scale))
        .zip(&t.inv_scale)
    {
        inr &= (m >= lo) & (m <= hi);
        *zi = if FAST { (m - mu) * inv } else { (m - mu) / sc };
    }
    inr
}

/// Whether some lane of a leaf block (p4 x LANES, column-wise) has its squared distance to `z`
/// at most `limit`, lane by lane the operations of `exact_sq`: four partial sums by input index
/// mod 4, added `(s0 + s1) + (s2 + s3)`. In f64 ([`leaf_hit_portable`]) these are the exact
/// distances; in f32 ([`leaf32_portable`], `z` the row rounded to f32) the fast first leaf's sums,
/// whose rounding the margin of its threshold covers.
#[inline(always)]
fn leaf_sums_within<T>(block: &[T], z: &[T], limit: T) -> bool
where
    T: Copy + Default + PartialOrd + std::ops::Add<Output = T> + std::ops::Sub<Output = T>,
    T: std::ops::Mul<Output = T> + std::ops::AddAssign,
{
    let mut acc = [[T::default(); LANES]; 4];
    for (zz, bb) in z.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, (a, t)) in acc.iter_mut().zip(bb.chunks_exact(LANES)).enumerate() {
            for (lane, &tl) in t.iter().enumerate() {
                let d = zz[q] - tl;
                a[lane] += d * d;
            }
        }
    }
    let [a0, a1, a2, a3] = &acc;
    let mut hit = false;
    for (((&s0, &s1), &s2), &s3) in a0.iter().zip(a1).zip(a2).zip(a3) {
        hit |= (s0 + s1) + (s2 + s3) <= limit;
    }
    hit
}

/// The exact squared distances of a leaf's LANES rows: some lane within `e_max`.
#[inline(always)]
fn leaf_hit_portable(block: &[f64], z: &[f64], e_max: f64) -> bool {
    leaf_sums_within(block, z, e_max)
}

/// The fast first leaf's f32 sums of a leaf's LANES rows (`z32`: the row in f32, p4 values
/// used): whether some lane has `s <= thr` (any rounding of the sums: the margin of the fast
/// threshold covers it).
#[inline(always)]
fn leaf32_portable(block: &[f32], z32: &[f32], thr: f32) -> bool {
    leaf_sums_within(block, z32, thr)
}

/// `z` rounded to f32 into `z32` (same length or longer), and `|z|^2` (f64, any order).
#[inline(always)]
fn to_f32_portable(z: &[f64], z32: &mut [f32]) -> f64 {
    let mut ss = 0.0;
    for (o, &v) in z32.iter_mut().zip(z) {
        *o = v as f32;
        ss += v * v;
    }
    ss
}

/// Squared distance from `z` to the box `bx` (least values, then largest, p4 each), and the
/// per-input distances into `off` if given.
#[inline(always)]
fn box_sq_portable(bx: &[f64], z: &[f64], mut off: Option<&mut [f64]>) -> f64 {
    let (lo, hi) = bx.split_at(bx.len() / 2);
    let mut s = 0.0;
    for (i, ((&l, &h), &zi)) in lo.iter().zip(hi).zip(z).enumerate() {
        let q = (l - zi).max(zi - h).max(0.0);
        if let Some(o) = off.as_deref_mut() {
            o[i] = q;
        }
        s += q * q;
    }
    s
}

/// [`flag_rows_impl`] one input at a time (any CPU), with optional counters.
pub(super) fn flag_rows_generic(
    ix: &DomainIndex,
    x: &[f64],
    ir: &mut [bool],
    ins: &mut [bool],
    stats: Option<&mut FlagStats>,
) {
    flag_rows_impl(
        ix,
        x,
        ir,
        ins,
        stats,
        prologue_portable::<false>,
        prologue_portable::<true>,
        leaf_hit_portable,
        leaf32_portable,
        to_f32_portable,
        box_sq_portable,
        |lb, z, e| lb.query(z, e),
        |lb, qr, cand| lb.scan_portable(qr, cand),
    )
}

/// [`prologue_portable`], 4 inputs a vector (the last one masked), up to p4.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn prologue_avx2<const FAST: bool>(t: &FlagTree, row: &[f64], z: &mut [f64]) -> bool {
    use std::arch::x86_64::*;
    let p = row.len();
    debug_assert!(z.len() >= t.p4 && t.mean.len() >= t.p4);
    let mut ok = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    let step = |i: usize, m: __m256d, ok: &mut __m256d, z: &mut [f64]| {
        // SAFETY: i + 4 <= p4 <= pp, the length of the padded arrays and of z
        unsafe {
            let lo = _mm256_loadu_pd(t.lo_tol.as_ptr().add(i));
            let hi = _mm256_loadu_pd(t.hi_tol.as_ptr().add(i));
            let inr = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(m, lo),
                _mm256_cmp_pd::<_CMP_LE_OQ>(m, hi),
            );
            *ok = _mm256_and_pd(*ok, inr);
            let mu = _mm256_loadu_pd(t.mean.as_ptr().add(i));
            let w = _mm256_sub_pd(m, mu);
            let zi = if FAST {
                _mm256_mul_pd(w, _mm256_loadu_pd(t.inv_scale.as_ptr().add(i)))
            } else {
                _mm256_div_pd(w, _mm256_loadu_pd(t.scale.as_ptr().add(i)))
            };
            _mm256_storeu_pd(z.as_mut_ptr().add(i), zi);
        }
    };
    let full = p / 4 * 4;
    for i in (0..full).step_by(4) {
        // SAFETY: i + 4 <= p
        let m = unsafe { _mm256_loadu_pd(row.as_ptr().add(i)) };
        step(i, m, &mut ok, z);
    }
    if full < p {
        let lanes = _mm256_set_epi64x(3, 2, 1, 0);
        let mask = _mm256_cmpgt_epi64(_mm256_set1_epi64x((p - full) as i64), lanes);
        // SAFETY: the mask loads only lanes full..p, which are in `row`
        let m = unsafe { _mm256_maskload_pd(row.as_ptr().add(full), mask) };
        step(full, m, &mut ok, z);
    }
    _mm256_movemask_pd(ok) == 0xf
}

/// [`leaf_hit_portable`] with each lane pair of rows in one AVX2 register pair.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn leaf_hit_avx2(block: &[f64], z: &[f64], e_max: f64) -> bool {
    use std::arch::x86_64::*;
    let mut acc = [[_mm256_setzero_pd(); 2]; 4];
    for (zz, bb) in z.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, a) in acc.iter_mut().enumerate() {
            let zq = _mm256_set1_pd(zz[q]);
            // SAFETY: bb has 4 LANES = 32 values
            let (t0, t1) = unsafe {
                (
                    _mm256_loadu_pd(bb.as_ptr().add(q * LANES)),
                    _mm256_loadu_pd(bb.as_ptr().add(q * LANES + 4)),
                )
            };
            let (d0, d1) = (_mm256_sub_pd(zq, t0), _mm256_sub_pd(zq, t1));
            a[0] = _mm256_add_pd(a[0], _mm256_mul_pd(d0, d0));
            a[1] = _mm256_add_pd(a[1], _mm256_mul_pd(d1, d1));
        }
    }
    let em = _mm256_set1_pd(e_max);
    let [a0, a1, a2, a3] = acc;
    let mut hit = 0;
    for h in 0..2 {
        let e = _mm256_add_pd(_mm256_add_pd(a0[h], a1[h]), _mm256_add_pd(a2[h], a3[h]));
        hit |= _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(e, em));
    }
    hit != 0
}

/// [`box_sq_portable`], 4 inputs a vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn box_sq_avx2(bx: &[f64], z: &[f64], mut off: Option<&mut [f64]>) -> f64 {
    use std::arch::x86_64::*;
    let p4 = bx.len() / 2;
    debug_assert!(z.len() >= p4 && p4.is_multiple_of(4));
    let mut s = _mm256_setzero_pd();
    for i in (0..p4).step_by(4) {
        // SAFETY: i + 4 <= p4 <= z.len(), bx has 2 p4 values, off (if given) p4
        unsafe {
            let zi = _mm256_loadu_pd(z.as_ptr().add(i));
            let l = _mm256_loadu_pd(bx.as_ptr().add(i));
            let h = _mm256_loadu_pd(bx.as_ptr().add(p4 + i));
            let q = _mm256_max_pd(
                _mm256_max_pd(_mm256_sub_pd(l, zi), _mm256_sub_pd(zi, h)),
                _mm256_setzero_pd(),
            );
            if let Some(o) = off.as_deref_mut() {
                debug_assert!(o.len() >= p4);
                _mm256_storeu_pd(o.as_mut_ptr().add(i), q);
            }
            s = _mm256_add_pd(s, _mm256_mul_pd(q, q));
        }
    }
    let h = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd::<1>(s));
    _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn flag_rows_avx2(ix: &DomainIndex, x: &[f64], ir: &mut [bool], ins: &mut [bool]) {
    // (the closures inherit this function's target features)
    flag_rows_impl(
        ix,
        x,
        ir,
        ins,
        None,
        |t, row, z| prologue_avx2::<false>(t, row, z),
        |t, row, z| prologue_avx2::<true>(t, row, z),
        |b, z, e| leaf_hit_avx2(b, z, e),
        leaf32_portable,
        to_f32_portable,
        |bx, z, off| box_sq_avx2(bx, z, off),
        |lb, z, e| lb.query(z, e),
        |lb, qr, cand| lb.scan_portable(qr, cand),
    )
}

/// [`prologue_portable`], 8 inputs a vector (the last one masked), up to pp.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn prologue_avx512<const FAST: bool>(t: &FlagTree, row: &[f64], z: &mut [f64]) -> bool {
    use std::arch::x86_64::*;
    let p = row.len();
    debug_assert!(z.len() >= t.pp && t.mean.len() >= t.pp);
    let mut ok = 0xffu8;
    for i in (0..t.pp).step_by(8) {
        let k: u8 = if i + 8 <= p {
            0xff
        } else {
            ((1u32 << (p - i)) - 1) as u8
        };
        // SAFETY: the mask loads only lanes i.. with i < p, which are in `row` (pp - p < 8);
        // the padded arrays and z have pp values
        unsafe {
            let m = _mm512_maskz_loadu_pd(k, row.as_ptr().add(i));
            let lo = _mm512_loadu_pd(t.lo_tol.as_ptr().add(i));
            let hi = _mm512_loadu_pd(t.hi_tol.as_ptr().add(i));
            ok &= _mm512_cmp_pd_mask::<_CMP_GE_OQ>(m, lo) & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(m, hi);
            let mu = _mm512_loadu_pd(t.mean.as_ptr().add(i));
            let w = _mm512_sub_pd(m, mu);
            let zi = if FAST {
                _mm512_mul_pd(w, _mm512_loadu_pd(t.inv_scale.as_ptr().add(i)))
            } else {
                _mm512_div_pd(w, _mm512_loadu_pd(t.scale.as_ptr().add(i)))
            };
            _mm512_storeu_pd(z.as_mut_ptr().add(i), zi);
        }
    }
    ok == 0xff
}

/// [`leaf_hit_portable`] with the LANES rows in one AVX-512 register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn leaf_hit_avx512(block: &[f64], z: &[f64], e_max: f64) -> bool {
    use std::arch::x86_64::*;
    let mut acc = [_mm512_setzero_pd(); 4];
    for (zz, bb) in z.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, a) in acc.iter_mut().enumerate() {
            // SAFETY: bb has 4 LANES = 32 values
            let t = unsafe { _mm512_loadu_pd(bb.as_ptr().add(q * LANES)) };
            let d = _mm512_sub_pd(_mm512_set1_pd(zz[q]), t);
            *a = _mm512_add_pd(*a, _mm512_mul_pd(d, d));
        }
    }
    let e = _mm512_add_pd(_mm512_add_pd(acc[0], acc[1]), _mm512_add_pd(acc[2], acc[3]));
    _mm512_cmp_pd_mask::<_CMP_LE_OQ>(e, _mm512_set1_pd(e_max)) != 0
}

/// [`leaf32_portable`] with the LANES rows in one 256-bit register and fused multiply-adds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn leaf32_avx512(block: &[f32], z32: &[f32], thr: f32) -> bool {
    use std::arch::x86_64::*;
    let mut acc = [_mm256_setzero_ps(); 4];
    for (zz, bb) in z32.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, a) in acc.iter_mut().enumerate() {
            // SAFETY: bb has 4 LANES = 32 values
            let t = unsafe { _mm256_loadu_ps(bb.as_ptr().add(q * LANES)) };
            let d = _mm256_sub_ps(_mm256_set1_ps(zz[q]), t);
            *a = _mm256_fmadd_ps(d, d, *a);
        }
    }
    let e = _mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]));
    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(e, _mm256_set1_ps(thr))) != 0
}

/// [`to_f32_portable`], 8 inputs a vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn to_f32_avx512(z: &[f64], z32: &mut [f32]) -> f64 {
    use std::arch::x86_64::*;
    assert!(z.len().is_multiple_of(8) && z32.len() >= z.len());
    let mut ss = _mm512_setzero_pd();
    for i in (0..z.len()).step_by(8) {
        // SAFETY: i + 8 <= z.len() <= z32.len()
        unsafe {
            let v = _mm512_loadu_pd(z.as_ptr().add(i));
            ss = _mm512_fmadd_pd(v, v, ss);
            _mm256_storeu_ps(z32.as_mut_ptr().add(i), _mm512_cvtpd_ps(v));
        }
    }
    _mm512_reduce_add_pd(ss)
}

/// [`box_sq_portable`], 8 inputs a vector (the last one masked).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn box_sq_avx512(bx: &[f64], z: &[f64], mut off: Option<&mut [f64]>) -> f64 {
    use std::arch::x86_64::*;
    let p4 = bx.len() / 2;
    debug_assert!(z.len() >= p4 && p4.is_multiple_of(4));
    let mut s = _mm512_setzero_pd();
    for i in (0..p4).step_by(8) {
        let k: u8 = if i + 8 <= p4 { 0xff } else { 0x0f };
        // SAFETY: the masks load and store only lanes < p4 (p4 is a multiple of 4) of z, of
        // the halves of bx and of off (if given)
        unsafe {
            let zi = _mm512_maskz_loadu_pd(k, z.as_ptr().add(i));
            let l = _mm512_maskz_loadu_pd(k, bx.as_ptr().add(i));
            let h = _mm512_maskz_loadu_pd(k, bx.as_ptr().add(p4 + i));
            let q = _mm512_max_pd(
                _mm512_max_pd(_mm512_sub_pd(l, zi), _mm512_sub_pd(zi, h)),
                _mm512_setzero_pd(),
            );
            if let Some(o) = off.as_deref_mut() {
                debug_assert!(o.len() >= p4);
                _mm512_mask_storeu_pd(o.as_mut_ptr().add(i), k, q);
            }
            s = _mm512_add_pd(s, _mm512_mul_pd(q, q));
        }
    }
    _mm512_reduce_add_pd(s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) fn flag_rows_avx512(ix: &DomainIndex, x: &[f64], ir: &mut [bool], ins: &mut [bool]) {
    // (the closures inherit this function's target features)
    flag_rows_impl(
        ix,
        x,
        ir,
        ins,
        None,
        |t, row, z| prologue_avx512::<false>(t, row, z),
        |t, row, z| prologue_avx512::<true>(t, row, z),
        |b, z, e| leaf_hit_avx512(b, z, e),
        |b, z, e| leaf32_avx512(b, z, e),
        |z, z32| to_f32_avx512(z, z32),
        |bx, z, off| box_sq_avx512(bx, z, off),
        |lb, z, e| lb.query(z, e),
        |lb, qr, cand| lb.scan_avx512(qr, cand),
    )
}
