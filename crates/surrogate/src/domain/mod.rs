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
//! The flag alone ([`DomainIndex::inside`], what every `predict` asks) has a search of its own
//! (`flag/`): a k-d tree over the standardised training rows in the input space, descended to
//! one leaf of LANES rows whose distances are one vector pass, which settles most rows; the rest
//! get lower and upper bounds of their distance to every training row from a lift onto 8
//! principal axes and the residual norm (`bound.rs`, f32 with rigorous margins), and exact
//! distances to the few training rows those leave (a depth-first search of the tree where the
//! bounds cannot be used). It gives `check`'s verdict bit for bit (the same exact distances,
//! `sqrt(e) <= threshold` tested exactly; the approximate tests only settle certain rows). For
//! the shipped model: ~121 ns per resampled training row and ~282 ns per mixture of two on one
//! thread at 4000 rows (benchmarks/README.md, session 12).
//!
//! Rows are independent (no operation mixes rows) and are computed by the same IEEE operations
//! (no FMA), so results are bit-identical for any thread count and chunking, and for every
//! [`Kernel`] the search is compiled for.
//!
//! Files: `mod.rs` the index and its public calls (one [`DomainIndex`], checks in parallel
//! chunks), `build.rs` its construction (axes, leaves), `search.rs` the per-row nearest
//! search, `flag/` the flag-only search (`mod.rs` its design note and driver, `tree.rs` its k-d
//! tree, `kernels.rs` its per-ISA passes and entry points), `bound.rs` its lifted principal-axes
//! bounds.

mod bound;
mod build;
mod flag;
mod search;

pub use flag::FlagStats;
#[cfg(target_arch = "x86_64")]
use flag::{flag_rows_avx2, flag_rows_avx512};
use flag::{flag_rows_generic, FlagTree};
use search::{project, rows_generic};
#[cfg(target_arch = "x86_64")]
use search::{rows_avx2, rows_avx512};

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
    /// The k-d tree of the flag-only search ([`inside`](Self::inside)).
    flag: FlagTree,
}

impl DomainIndex {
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
            self.rows(kernel, xc, ir, d, None);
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
    /// pool. Faster, because the search need not find the nearest row: a k-d tree (module
    /// `flag`) settles most rows with one descent and one leaf of distances, bounds from the
    /// principal axes most of the rest, and exact distances to the few training rows those leave
    /// settle the others; a row out of range is not searched (it is outside whatever its
    /// distance). For callers that use only the
    /// flag (`PortableModel.predict`'s warning); the distance and the widening need
    /// [`check`](Self::check).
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
        let run = |xc: &[f64], ir: &mut [bool], ins: &mut [bool]| match kernel {
            // SAFETY (both arms): `kernel.is_available()` was checked above.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { flag_rows_avx2(self, xc, ir, ins) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { flag_rows_avx512(self, xc, ir, ins) },
            _ => flag_rows_generic(self, xc, ir, ins, None),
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

    /// The flags of [`inside`](Self::inside) (on the calling thread, portable kernel) with the
    /// work counters of its search.
    pub fn inside_stats(&self, x: &[f64]) -> Result<(Vec<bool>, Vec<bool>, FlagStats), EvalError> {
        let n = self.rows_of(x)?;
        let mut in_range = vec![false; n];
        let mut inside = vec![false; n];
        let mut st = FlagStats::default();
        flag_rows_generic(self, x, &mut in_range, &mut inside, Some(&mut st));
        Ok((in_range, inside, st))
    }

    /// Leaves of the flag-only search's k-d tree.
    pub fn flag_leaves(&self) -> usize {
        self.flag.leaves()
    }

    /// Nearest distances of the rows of `x` (on the calling thread, widest kernel) with the work
    /// counters of the search: `bounds / points()` per row is the pruning ratio against brute
    /// force (which computes `points()` full distances per row).
    pub fn search_stats(&self, x: &[f64]) -> Result<(Vec<f64>, SearchStats), EvalError> {
        let n = self.rows_of(x)?;
        let mut ir = vec![false; n];
        let mut d = vec![0.0; n];
        let mut st = SearchStats::default();
        self.rows(Kernel::Portable, x, &mut ir, &mut d, Some(&mut st));
        Ok((d, st))
    }

    fn rows(
        &self,
        kernel: Kernel,
        x: &[f64],
        in_range: &mut [bool],
        dist: &mut [f64],
        stats: Option<&mut SearchStats>,
    ) {
        match (kernel, stats) {
            (_, Some(st)) => rows_generic(self, x, in_range, dist, Some(st)),
            // SAFETY (both arms): callers only pass kernels with `is_available()` true.
            #[cfg(target_arch = "x86_64")]
            (Kernel::Avx2, None) => unsafe { rows_avx2(self, x, in_range, dist) },
            #[cfg(target_arch = "x86_64")]
            (Kernel::Avx512, None) => unsafe { rows_avx512(self, x, in_range, dist) },
            _ => rows_generic(self, x, in_range, dist, None),
        }
    }
}
