//! The k-d tree of the flag-only search ([`FlagTree`]): its construction over the distinct
//! standardised training rows (leaves of LANES rows, column-wise), the complete-tree copy and
//! batched descent of the fast first leaf, and the exact depth-first search
//! ([`near`](FlagTree::near)) for rows the lifted bounds cannot settle. The design, the margins
//! and the exactness argument are in the module documentation of `flag` (`mod.rs`).

use super::{FlagStats, BATCH, CAP_MARGIN, FAST_DEPTH};
use crate::domain::bound::LiftBound;
use crate::domain::LANES;

/// A child index with this bit set names a leaf (the rest of the bits its number).
const LEAF: u32 = 1 << 31;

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

/// The k-d tree of the flag-only search, and the padded per-input arrays of its vector pass.
#[derive(Debug, Clone)]
pub(crate) struct FlagTree {
    p: usize,
    /// p rounded up to a multiple of 4 (the inputs of a leaf block; the padding is 0 in `z` and in
    /// the block, so it adds exact zeros).
    pub(super) p4: usize,
    /// p rounded up to a multiple of 8: the length of the standardised row buffer.
    pub(super) pp: usize,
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
    pub(super) e_max: f64,
    /// `e_max (1 + CAP_MARGIN)`: cells with a larger bound are skipped.
    cap: f64,
    /// Depth of the tree (bounds the search stack).
    pub(super) depth: usize,
    /// Whether every range bound is finite (then a row in range is finite).
    pub(super) bounds_finite: bool,
    /// `1 / scale`, rounded, padded to `pp` with 1 (the fast first leaf's standardisation).
    pub(super) inv_scale: Vec<f64>,
    /// `(A, B)`: a lane of the fast first leaf whose f32 sum is at most `A - B |z'|^2` is
    /// certainly within the threshold (`flag`'s module documentation); `None` disables the
    /// batched path (an infinite range bound, a tree deeper than [`FAST_DEPTH`], more than 256
    /// inputs).
    pub(super) fast: Option<(f64, f64)>,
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
    pub(super) rows4: Vec<f64>,
    /// The lifted bounds over the distinct training rows (`None`: see [`LiftBound::new`]).
    pub(super) lift: Option<LiftBound>,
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
    pub(crate) fn new(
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
        // the fast first leaf: (see `flag`'s module documentation) D' = sqrt(e_max)
        // (1 - 1e-9), T the largest norm of a training row, gamma = 1e-5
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
    pub(super) fn block32(&self, l: usize) -> &[f32] {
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
    pub(super) fn descend_batch(&self, zb: &[f64]) -> [usize; BATCH] {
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
    pub(crate) fn leaves(&self) -> usize {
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
    pub(super) fn near(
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
