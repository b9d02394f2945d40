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
//!
//! Files: `mod.rs` the driver ([`FlagStats`], `flag_rows_impl`: the rows in batches through the
//! three stages), `tree.rs` the k-d tree ([`FlagTree`]: its construction, the complete-tree copy
//! and batched descent of the fast first leaf, the exact depth-first search), `kernels.rs` the
//! per-ISA passes (range test and standardisation, leaf distances in f64 and f32, box bounds) and
//! the entry point per kernel that hands them to the driver (portable, AVX2, AVX-512; an entry
//! point and its passes stay in one module, so in one codegen unit, where the passes are inlined).

mod kernels;
mod tree;

use super::bound::{exact_padded, LiftBound, Query, Verdict, QL};
use super::DomainIndex;
pub(super) use kernels::flag_rows_generic;
#[cfg(target_arch = "x86_64")]
pub(super) use kernels::{flag_rows_avx2, flag_rows_avx512};
pub(super) use tree::FlagTree;

/// Relative margin of the cell-bound pruning (see the module documentation).
const CAP_MARGIN: f64 = 1e-9;

/// Rows per batch of the fast first leaf (see the module documentation).
const BATCH: usize = 8;

/// Deepest tree the fast first leaf's complete-tree copy is made for (2^depth entries).
const FAST_DEPTH: usize = 20;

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
