//! Applicability-domain test of a sample-level surrogate: per-input training range, and the exact
//! Euclidean distance from each (standardised) input row to its nearest training row.
//!
//! Why here: `gravelbed.learn.domain` computes the nearest distance in numpy by brute force
//! (every row against every training row, ~6 µs per row for 238 rows × 18 inputs), which made it
//! 20× slower than the network it guards. [`DomainIndex`] gives the same distance with pruning:
//!
//! * **Subspace.** The standardised training rows are centred and rotated onto their principal
//!   axes (Jacobi eigen-decomposition of their covariance); axes with (relative) variance below
//!   [`RANK_TOL`] are dropped. Projection onto orthonormal axes is a contraction, so the squared
//!   distance in the subspace, `s`, is a lower bound of the full squared distance `e` whatever is
//!   dropped (the shipped model's 18 inputs span 9 dimensions: half the work per bound).
//! * **Clusters.** The projected rows are split recursively at the median of their widest axis into
//!   leaves of at most [`LANES`] rows, stored column-wise so that one leaf's bounds are one
//!   vectorised pass. A leaf whose ball (centre, radius) is farther than the best exact distance
//!   so far is skipped: `max(0, |a - c| - r)^2 <= s <= e` for each of its rows.
//! * **Exact distances.** The leaf nearest (by centre) is visited first; within a leaf only rows
//!   whose bound `s` is at most the best exact squared distance so far (plus a rounding margin)
//!   get their exact distance, `sum_i (z_i - t_i)^2` over all inputs in the original coordinates.
//!   The result is therefore the minimum exact distance over all training rows: the bounds only
//!   decide which rows are looked at, never the value (a row is skipped only if its bound, less
//!   [`MARGIN`], exceeds the best — rounding cannot drop the true nearest one).
//!
//! Rows are independent (no operation mixes rows) and are computed by the same IEEE operations
//! (no FMA), so results are bit-identical for any thread count and chunking, and for every
//! [`Kernel`] the search is compiled for.

use crate::{EvalError, Kernel};
use rayon::prelude::*;

/// Rows per leaf, and lanes of the column-wise leaf and centre blocks (8 f64 = one AVX-512
/// register, two AVX2 ones).
pub const LANES: usize = 8;

/// Principal axes whose variance is below `RANK_TOL` times the largest are dropped from the
/// bound space (only a speed choice: the bound stays a lower bound).
pub const RANK_TOL: f64 = 1e-12;

/// Relative rounding margin of the pruning tests, in squared standardised units (times
/// `1 + (|a| + R)^2`, R the largest norm of a projected training row or centre): far above the
/// ~1e-15 relative rounding of the bounds, far below any distance that matters.
pub const MARGIN: f64 = 1e-10;

/// Rows per parallel task of [`DomainIndex::check`].
pub const CHUNK_ROWS: usize = 1024;

/// Counters of one search (see [`DomainIndex::search_stats`]): how much work pruning left.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SearchStats {
    /// Rows searched (finite rows only).
    pub rows: u64,
    /// Leaves whose rows got their subspace bound computed (the nearest-centre one included).
    pub leaves_visited: u64,
    /// Subspace bounds computed (LANES per visited leaf, padding included).
    pub bounds: u64,
    /// Exact full-dimensional distances computed.
    pub exact: u64,
}

/// The result of [`DomainIndex::check`] per row.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DomainCheck {
    /// Every input within [lo - tol, hi + tol], tol = 1e-9 + 1e-9 |hi - lo|.
    pub in_range: Vec<bool>,
    /// Distance to the nearest training row (standardised units); NaN for a row with a NaN input,
    /// +inf for one with an infinite input and no NaN.
    pub distance: Vec<f64>,
    /// `in_range` and `distance <= threshold`.
    pub inside: Vec<bool>,
    /// `max(1, distance / threshold)` (1 when the threshold is 0); NaN rows give NaN.
    pub widen: Vec<f64>,
}

/// The domain of a sample-level model, ready for fast checks (see the module documentation).
#[derive(Debug, Clone)]
pub struct DomainIndex {
    p: usize,
    k: usize,
    n: usize,
    lo_tol: Vec<f64>,
    hi_tol: Vec<f64>,
    mean: Vec<f64>,
    scale: Vec<f64>,
    threshold: f64,
    /// Standardised training rows, row-major (n x p): the exact distances use these.
    points: Vec<f64>,
    /// Centre of the rotation (mean of `points`).
    mu: Vec<f64>,
    /// Axes, p x k row-major: `a_j = sum_i (z_i - mu_i) u[i * k + j]`.
    u: Vec<f64>,
    /// Leaves: `leaf_pts[(l * k + j) * LANES + lane]` projected coordinate j (NaN padding).
    leaf_pts: Vec<f64>,
    /// `leaf_idx[l * LANES + lane]`: the training row (usize::MAX for padding).
    leaf_idx: Vec<usize>,
    /// Leaf centres by groups of LANES leaves: `cen[(g * k + j) * LANES + lane]` (NaN padding).
    cen: Vec<f64>,
    /// Leaf radii (with a 1e-12 relative allowance for rounding), NaN for padding leaves.
    radius: Vec<f64>,
    leaves: usize,
    /// Largest norm of a projected row or centre (scales the rounding margin).
    reach: f64,
}

/// Eigen-decomposition of a symmetric n x n matrix (row-major) by cyclic Jacobi rotations:
/// returns (eigenvalues, eigenvectors as the columns of an n x n row-major matrix). Small n only
/// (the inputs of a model); deterministic.
fn jacobi_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let total: f64 = a.iter().map(|x| x * x).sum();
    for _sweep in 0..100 {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[p * n + q] * a[p * n + q];
            }
        }
        if off <= 1e-32 * total || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for r in 0..n {
                    let (arp, arq) = (a[r * n + p], a[r * n + q]);
                    a[r * n + p] = c * arp - s * arq;
                    a[r * n + q] = s * arp + c * arq;
                }
                for r in 0..n {
                    let (apr, aqr) = (a[p * n + r], a[q * n + r]);
                    a[p * n + r] = c * apr - s * aqr;
                    a[q * n + r] = s * apr + c * aqr;
                }
                for r in 0..n {
                    let (vrp, vrq) = (v[r * n + p], v[r * n + q]);
                    v[r * n + p] = c * vrp - s * vrq;
                    v[r * n + q] = s * vrp + c * vrq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// Split `idx` (rows of the k-column matrix `coords`) recursively at the median of the widest
/// axis until at most LANES rows remain; leaves are appended to `out` in order.
fn split_leaves(idx: &mut [usize], coords: &[f64], k: usize, out: &mut Vec<Vec<usize>>) {
    if idx.len() <= LANES {
        out.push(idx.to_vec());
        return;
    }
    let mut widest = (0, -1.0);
    for j in 0..k {
        let (lo, hi) = idx
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
                (lo.min(coords[r * k + j]), hi.max(coords[r * k + j]))
            });
        if hi - lo > widest.1 {
            widest = (j, hi - lo);
        }
    }
    let j = widest.0;
    idx.sort_by(|&x, &y| {
        coords[x * k + j]
            .total_cmp(&coords[y * k + j])
            .then(x.cmp(&y))
    });
    // halves rounded to whole leaves keep leaves full (238 rows -> 30 leaves of 8 and one of 6 ...)
    let half = idx.len().div_ceil(2 * LANES) * LANES;
    let half = if half >= idx.len() {
        idx.len() / 2
    } else {
        half
    };
    let (left, right) = idx.split_at_mut(half);
    split_leaves(left, coords, k, out);
    split_leaves(right, coords, k, out);
}

impl DomainIndex {
    /// Build the index. `points`: the n standardised training rows (n x p row-major, n >= 1,
    /// finite); `mean`, `scale`: the standardisation (p each, scale > 0); `lo`, `hi`: the range
    /// test's bounds (raw units, p each); `threshold`: the distance threshold (>= 0).
    /// Errors name the argument (`points`, `mean`, `scale`, `lo`, `hi`, `threshold`).
    pub fn new(
        points: &[f64],
        points_shape: [usize; 2],
        mean: &[f64],
        scale: &[f64],
        lo: &[f64],
        hi: &[f64],
        threshold: f64,
    ) -> Result<Self, EvalError> {
        let [n, p] = points_shape;
        let shape = |arg, m: String| Err(EvalError::Shape { arg, message: m });
        if n == 0 || p == 0 {
            return shape(
                "points",
                format!("needs at least one row and column, got ({n}, {p})"),
            );
        }
        if points.len() != n * p {
            return shape(
                "points",
                format!("{} values do not fill ({n}, {p})", points.len()),
            );
        }
        if points.iter().any(|v| !v.is_finite()) {
            return shape("points", "must be finite".into());
        }
        for (arg, v) in [("mean", mean), ("scale", scale), ("lo", lo), ("hi", hi)] {
            if v.len() != p {
                return shape(
                    arg,
                    format!("expected {p} values (one per input), got {}", v.len()),
                );
            }
        }
        if scale.iter().any(|&s| !(s > 0.0 && s.is_finite())) {
            return shape("scale", "must be finite and > 0".into());
        }
        if threshold.is_nan() || threshold < 0.0 {
            return shape("threshold", format!("must be >= 0, got {threshold}"));
        }
        let mut mu = vec![0.0; p];
        for row in points.chunks_exact(p) {
            for (m, &v) in mu.iter_mut().zip(row) {
                *m += v;
            }
        }
        mu.iter_mut().for_each(|m| *m /= n as f64);
        let mut cov = vec![0.0; p * p];
        for row in points.chunks_exact(p) {
            for a in 0..p {
                for b in 0..p {
                    cov[a * p + b] += (row[a] - mu[a]) * (row[b] - mu[b]);
                }
            }
        }
        let (w, vecs) = jacobi_eigen(cov, p);
        let mut order: Vec<usize> = (0..p).collect();
        order.sort_by(|&x, &y| w[y].total_cmp(&w[x]).then(x.cmp(&y)));
        let wmax = w[order[0]].max(0.0);
        let mut axes: Vec<usize> = order
            .into_iter()
            .filter(|&j| w[j] > RANK_TOL * wmax)
            .collect();
        if axes.is_empty() {
            axes.push(0); // all training rows equal: any axis (the bound is then |a - a0| >= 0)
        }
        let k = axes.len();
        let mut u = vec![0.0; p * k];
        for i in 0..p {
            for (j, &ax) in axes.iter().enumerate() {
                u[i * k + j] = vecs[i * p + ax];
            }
        }
        let mut coords = vec![0.0; n * k];
        for (r, row) in points.chunks_exact(p).enumerate() {
            project(row, &mu, &u, k, &mut coords[r * k..(r + 1) * k]);
        }
        let mut idx: Vec<usize> = (0..n).collect();
        let mut groups = Vec::new();
        split_leaves(&mut idx, &coords, k, &mut groups);
        let leaves = groups.len();
        let ngroups = leaves.div_ceil(LANES);
        let mut leaf_pts = vec![f64::NAN; leaves * k * LANES];
        let mut leaf_idx = vec![usize::MAX; leaves * LANES];
        let mut cen = vec![f64::NAN; ngroups * k * LANES];
        let mut radius = vec![f64::NAN; ngroups * LANES];
        let mut reach: f64 = 0.0;
        for (l, g) in groups.iter().enumerate() {
            let mut c = vec![0.0; k];
            for (lane, &r) in g.iter().enumerate() {
                leaf_idx[l * LANES + lane] = r;
                for j in 0..k {
                    leaf_pts[(l * k + j) * LANES + lane] = coords[r * k + j];
                    c[j] += coords[r * k + j];
                }
            }
            c.iter_mut().for_each(|v| *v /= g.len() as f64);
            let mut rad: f64 = 0.0;
            for &r in g {
                let d2: f64 = (0..k).map(|j| (coords[r * k + j] - c[j]).powi(2)).sum();
                rad = rad.max(d2.sqrt());
                reach = reach.max(
                    (0..k)
                        .map(|j| coords[r * k + j].powi(2))
                        .sum::<f64>()
                        .sqrt(),
                );
            }
            reach = reach.max(c.iter().map(|v| v * v).sum::<f64>().sqrt());
            let (grp, lane) = (l / LANES, l % LANES);
            for j in 0..k {
                cen[(grp * k + j) * LANES + lane] = c[j];
            }
            radius[grp * LANES + lane] = rad * (1.0 + 1e-12);
        }
        let tol: Vec<f64> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| 1e-9 + 1e-9 * (h - l).abs())
            .collect();
        Ok(DomainIndex {
            p,
            k,
            n,
            lo_tol: lo.iter().zip(&tol).map(|(l, t)| l - t).collect(),
            hi_tol: hi.iter().zip(&tol).map(|(h, t)| h + t).collect(),
            mean: mean.to_vec(),
            scale: scale.to_vec(),
            threshold,
            points: points.to_vec(),
            mu,
            u,
            leaf_pts,
            leaf_idx,
            cen,
            radius,
            leaves,
            reach,
        })
    }

    /// Number of inputs p.
    pub fn inputs(&self) -> usize {
        self.p
    }

    /// Number of training rows.
    pub fn points(&self) -> usize {
        self.n
    }

    /// Dimension of the bound subspace (principal axes kept).
    pub fn dims(&self) -> usize {
        self.k
    }

    /// Number of leaves.
    pub fn leaves(&self) -> usize {
        self.leaves
    }

    fn rows_of(&self, x: &[f64]) -> Result<usize, EvalError> {
        if !x.len().is_multiple_of(self.p) {
            return Err(EvalError::Shape {
                arg: "X",
                message: format!("{} values are not whole rows of {} inputs", x.len(), self.p),
            });
        }
        Ok(x.len() / self.p)
    }

    /// The domain test of every row of `x` (raw inputs, row-major, p per row) with the widest
    /// kernel of this CPU, in parallel on the current rayon pool; bit-identical for any thread
    /// count.
    pub fn check(&self, x: &[f64]) -> Result<DomainCheck, EvalError> {
        self.check_with(Kernel::best(), true, x)
    }

    /// As [`check`](Self::check) with a chosen kernel, in parallel or on the calling thread.
    pub fn check_with(
        &self,
        kernel: Kernel,
        parallel: bool,
        x: &[f64],
    ) -> Result<DomainCheck, EvalError> {
        if !kernel.is_available() {
            return Err(EvalError::KernelUnavailable(kernel));
        }
        let n = self.rows_of(x)?;
        let mut out = DomainCheck {
            in_range: vec![false; n],
            distance: vec![0.0; n],
            inside: vec![false; n],
            widen: vec![0.0; n],
        };
        let p = self.p;
        let run = |xc: &[f64], ir: &mut [bool], d: &mut [f64], ins: &mut [bool], w: &mut [f64]| {
            self.rows(kernel, xc, ir, d, None, false);
            for ((&r, &dist), (i, wv)) in ir.iter().zip(d.iter()).zip(ins.iter_mut().zip(w)) {
                *i = r && dist <= self.threshold;
                *wv = if self.threshold > 0.0 {
                    let q = dist / self.threshold;
                    if q.is_nan() {
                        q
                    } else {
                        q.max(1.0)
                    }
                } else {
                    1.0
                };
            }
        };
        if !parallel || n <= CHUNK_ROWS {
            run(
                x,
                &mut out.in_range,
                &mut out.distance,
                &mut out.inside,
                &mut out.widen,
            );
        } else {
            x.par_chunks(CHUNK_ROWS * p)
                .zip(out.in_range.par_chunks_mut(CHUNK_ROWS))
                .zip(out.distance.par_chunks_mut(CHUNK_ROWS))
                .zip(out.inside.par_chunks_mut(CHUNK_ROWS))
                .zip(out.widen.par_chunks_mut(CHUNK_ROWS))
                .for_each(|((((xc, ir), d), ins), w)| run(xc, ir, d, ins, w));
        }
        Ok(out)
    }

    /// Only the flags of [`check`](Self::check): `(in_range, inside)` per row, the same values
    /// as `check(x)` gives (tested), with the widest kernel, in parallel on the current rayon
    /// pool. Faster, because the search need not find the nearest row: it prunes everything
    /// farther than the threshold and stops at the first training row within it. For callers
    /// that use only the flag (`PortableModel.predict`'s warning); the distance and the widening
    /// need [`check`](Self::check).
    pub fn inside(&self, x: &[f64]) -> Result<(Vec<bool>, Vec<bool>), EvalError> {
        self.inside_with(Kernel::best(), true, x)
    }

    /// As [`inside`](Self::inside) with a chosen kernel, in parallel or on the calling thread.
    pub fn inside_with(
        &self,
        kernel: Kernel,
        parallel: bool,
        x: &[f64],
    ) -> Result<(Vec<bool>, Vec<bool>), EvalError> {
        if !kernel.is_available() {
            return Err(EvalError::KernelUnavailable(kernel));
        }
        let n = self.rows_of(x)?;
        let mut in_range = vec![false; n];
        let mut inside = vec![false; n];
        let p = self.p;
        let run = |xc: &[f64], ir: &mut [bool], ins: &mut [bool]| {
            let mut d = vec![0.0; ir.len()];
            self.rows(kernel, xc, ir, &mut d, None, true);
            for ((i, &r), &dist) in ins.iter_mut().zip(ir.iter()).zip(&d) {
                *i = r && dist <= self.threshold;
            }
        };
        if !parallel || n <= CHUNK_ROWS {
            run(x, &mut in_range, &mut inside);
        } else {
            x.par_chunks(CHUNK_ROWS * p)
                .zip(in_range.par_chunks_mut(CHUNK_ROWS))
                .zip(inside.par_chunks_mut(CHUNK_ROWS))
                .for_each(|((xc, ir), ins)| run(xc, ir, ins));
        }
        Ok((in_range, inside))
    }

    /// Nearest distances of the rows of `x` (on the calling thread, widest kernel) with the work
    /// counters of the search: `bounds / points()` per row is the pruning ratio against brute
    /// force (which computes `points()` full distances per row).
    pub fn search_stats(&self, x: &[f64]) -> Result<(Vec<f64>, SearchStats), EvalError> {
        let n = self.rows_of(x)?;
        let mut ir = vec![false; n];
        let mut d = vec![0.0; n];
        let mut st = SearchStats::default();
        self.rows(Kernel::Portable, x, &mut ir, &mut d, Some(&mut st), false);
        Ok((d, st))
    }

    #[allow(clippy::too_many_arguments)]
    fn rows(
        &self,
        kernel: Kernel,
        x: &[f64],
        in_range: &mut [bool],
        dist: &mut [f64],
        stats: Option<&mut SearchStats>,
        flag_only: bool,
    ) {
        match (kernel, stats) {
            (_, Some(st)) => rows_generic(self, x, in_range, dist, Some(st), flag_only),
            // SAFETY (both arms): callers only pass kernels with `is_available()` true.
            #[cfg(target_arch = "x86_64")]
            (Kernel::Avx2, None) => unsafe { rows_avx2(self, x, in_range, dist, flag_only) },
            #[cfg(target_arch = "x86_64")]
            (Kernel::Avx512, None) => unsafe { rows_avx512(self, x, in_range, dist, flag_only) },
            _ => rows_generic(self, x, in_range, dist, None, flag_only),
        }
    }
}

/// a = U^T (z - mu) with U p x k row-major (the inner loop runs over the k axes, so it vectorises
/// without reassociating any sum: a_j accumulates over i in order).
#[inline(always)]
fn project(z: &[f64], mu: &[f64], u: &[f64], k: usize, a: &mut [f64]) {
    a.iter_mut().for_each(|v| *v = 0.0);
    for ((&zi, &mi), ui) in z.iter().zip(mu).zip(u.chunks_exact(k)) {
        let w = zi - mi;
        for (aj, &uij) in a.iter_mut().zip(ui) {
            *aj += w * uij;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rows_avx2(ix: &DomainIndex, x: &[f64], ir: &mut [bool], dist: &mut [f64], flag_only: bool) {
    rows_generic(ix, x, ir, dist, None, flag_only)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rows_avx512(ix: &DomainIndex, x: &[f64], ir: &mut [bool], dist: &mut [f64], flag_only: bool) {
    rows_generic(ix, x, ir, dist, None, flag_only)
}

/// Exact squared distance sum_i (z_i - t_i)^2, four partial sums (i mod 4) added at the end in a
/// fixed order (a shorter dependency chain than one running sum; the same bits every time).
#[inline(always)]
fn exact_sq(z: &[f64], t: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut zc = z.chunks_exact(4);
    let mut tc = t.chunks_exact(4);
    for (zz, tt) in (&mut zc).zip(&mut tc) {
        for l in 0..4 {
            let d = zz[l] - tt[l];
            acc[l] += d * d;
        }
    }
    for (l, (&zi, &ti)) in zc.remainder().iter().zip(tc.remainder()).enumerate() {
        let d = zi - ti;
        acc[l] += d * d;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Squared subspace distances from `a` to the LANES columns of `block` (k x LANES, column-wise).
#[inline(always)]
fn block_sq(a: &[f64], block: &[f64]) -> [f64; LANES] {
    let mut s = [0.0f64; LANES];
    for (&aj, t) in a.iter().zip(block.chunks_exact(LANES)) {
        let t: &[f64; LANES] = t.try_into().expect("LANES values");
        for lane in 0..LANES {
            let q = aj - t[lane];
            s[lane] += q * q;
        }
    }
    s
}

/// Subspace bounds of the LANES rows of leaf `l`, then the exact distance of those whose bound
/// can still beat `best` (the nearest bound first); returns the exact distances computed.
#[inline(always)]
fn visit_leaf(
    ix: &DomainIndex,
    l: usize,
    z: &[f64],
    a: &[f64],
    margin: f64,
    best: &mut f64,
) -> u64 {
    let (p, k) = (ix.p, ix.k);
    let s = block_sq(a, &ix.leaf_pts[l * k * LANES..(l + 1) * k * LANES]);
    let mut lane0 = 0;
    let mut smin = s[0];
    for (lane, &v) in s.iter().enumerate().skip(1) {
        if v < smin {
            smin = v;
            lane0 = lane;
        }
    }
    // (smin is never NaN for a finite row: padding lanes are NaN but a leaf has >= 1 row)
    if smin > *best + margin {
        return 0;
    }
    let idx = &ix.leaf_idx[l * LANES..(l + 1) * LANES];
    let r = idx[lane0];
    let mut exact = 1;
    let e = exact_sq(z, &ix.points[r * p..(r + 1) * p]);
    if e < *best {
        *best = e;
    }
    for lane in 0..LANES {
        if lane != lane0 && s[lane] <= *best + margin {
            let r = idx[lane];
            let e = exact_sq(z, &ix.points[r * p..(r + 1) * p]);
            exact += 1;
            if e < *best {
                *best = e;
            }
        }
    }
    exact
}

/// The per-row search (module documentation), for rows of `x`.
#[inline(always)]
fn rows_generic(
    ix: &DomainIndex,
    x: &[f64],
    in_range: &mut [bool],
    dist: &mut [f64],
    mut stats: Option<&mut SearchStats>,
    flag_only: bool,
) {
    // flag only: rows farther than the threshold need not be found (the search starts from a
    // best of cap, a hair above threshold^2, and stops at the first row within the threshold)
    let cap = if flag_only {
        ix.threshold * ix.threshold * (1.0 + 1e-15)
    } else {
        f64::INFINITY
    };
    let (p, k) = (ix.p, ix.k);
    let ngroups = ix.leaves.div_ceil(LANES);
    let mut z = vec![0.0f64; p];
    let mut a = vec![0.0f64; k];
    let mut lb2 = vec![0.0f64; ngroups * LANES];
    let mut dcs = vec![0.0f64; ngroups * LANES];
    for ((row, ir), d) in x
        .chunks_exact(p)
        .zip(in_range.iter_mut())
        .zip(dist.iter_mut())
    {
        let mut inr = true;
        for ((&m, &lo), &hi) in row.iter().zip(&ix.lo_tol).zip(&ix.hi_tol) {
            inr &= (m >= lo) & (m <= hi);
        }
        *ir = inr;
        let mut finite = true;
        for (zi, ((&m, &mu), &sc)) in z.iter_mut().zip(row.iter().zip(&ix.mean).zip(&ix.scale)) {
            *zi = (m - mu) / sc;
            finite &= m.is_finite();
        }
        if !finite {
            *d = if row.iter().any(|v| v.is_nan()) {
                f64::NAN
            } else {
                f64::INFINITY
            };
            continue;
        }
        project(&z, &ix.mu, &ix.u, k, &mut a);
        let an: f64 = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        let margin = MARGIN * (1.0 + (an + ix.reach) * (an + ix.reach));
        // squared distances to the leaf centres and the leaves' lower bounds, LANES at a time
        for (g, (lbg, dcg)) in lb2
            .chunks_exact_mut(LANES)
            .zip(dcs.chunks_exact_mut(LANES))
            .enumerate()
        {
            let acc = block_sq(&a, &ix.cen[g * k * LANES..(g + 1) * k * LANES]);
            let rad: &[f64; LANES] = ix.radius[g * LANES..(g + 1) * LANES]
                .try_into()
                .expect("LANES values");
            for ((lb, dc), (&s, &r)) in lbg.iter_mut().zip(dcg.iter_mut()).zip(acc.iter().zip(rad))
            {
                let q = s.sqrt() - r;
                let q = if q > 0.0 { q } else { 0.0 };
                *lb = q * q;
                *dc = s;
            }
        }
        let mut first = 0;
        for l in 1..ix.leaves {
            if dcs[l] < dcs[first] {
                first = l;
            }
        }
        let mut best = cap;
        let mut visited = 1u64;
        let mut exact = visit_leaf(ix, first, &z, &a, margin, &mut best);
        let found = |best: f64| flag_only && best < cap && best.sqrt() <= ix.threshold;
        if !found(best) {
            for (l, &lb) in lb2.iter().enumerate().take(ix.leaves) {
                if l != first && lb <= best + margin {
                    visited += 1;
                    exact += visit_leaf(ix, l, &z, &a, margin, &mut best);
                    if found(best) {
                        break;
                    }
                }
            }
        }
        *d = best.sqrt();
        if let Some(st) = stats.as_deref_mut() {
            st.rows += 1;
            st.leaves_visited += visited;
            st.bounds += visited * LANES as u64;
            st.exact += exact;
        }
    }
}
