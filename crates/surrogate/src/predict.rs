//! The whole prediction of a sample-level model in one pass over the rows: per chunk of
//! [`CHUNK_ROWS`] rows the input checks ([`checks`](crate::checks)), the training-range test,
//! the applicability-domain flag ([`DomainIndex::inside_with`]) and the network
//! ([`FoldedNet`]), one chunk after the other while it is in the L2 cache, chunks in parallel on
//! the current rayon pool.
//!
//! Why: run as separate calls, each of the three passes streams the 200-byte rows of the
//! shipped model (25 inputs) from memory again: at 10^6 rows (200 MB) each stage cost 30-140 ns
//! per row more than on 4000 rows. A chunk of 1024 rows is 200 kB, which stays in the 1 MB L2 of
//! the project's machine together with the weights, the domain's k-d tree and the chunk's
//! outputs. Measured (benchmarks/README.md, session 12), the fused pass is within the noise of
//! the separate calls (2 cores, 10^6 rows: 4.4-4.6e6 against 4.2-4.6e6 rows/s on training rows):
//! most of the 10^6-row excess of the domain flag, the largest stage, is apparently not memory
//! traffic (a likely cause, not verified without hardware counters: on 4000 rows repeated, the
//! branch predictor learns the search's branches), so little of it is saved. Chunk sizes
//! 256-4096 gave the same within the noise.
//!
//! The answer is that of the separate calls, whatever the chunking and the thread count: the
//! chunks' checks are merged in row order (the first problem, its row, column, value and count
//! as [`check_inputs`](crate::check_inputs) reports them), the counts are sums, and every row's
//! flag and output are computed by the same operations as in [`DomainIndex::inside`] and
//! [`FoldedNet::forward_precision`] (tested bit for bit, tests/predict.rs).

use crate::checks::{check_args, merge, part_with, Part};
use crate::{DomainIndex, EvalError, FoldedNet, InputSummary, Kernel, Precision};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Rows per chunk of [`Predict::run`] (and per parallel task): 200 kB of the shipped model's
/// rows, in L2 with everything the chunk's stages read.
pub const CHUNK_ROWS: usize = 1024;

/// What one prediction checks and evaluates (borrowed parts of a model).
#[derive(Debug, Clone, Copy)]
pub struct Predict<'a> {
    /// The folded network (its outputs go to `out`).
    pub net: &'a FoldedNet,
    /// The network's arithmetic.
    pub precision: Precision,
    /// Columns of the mass fractions (checked >= 0 and summing to 1 within `tol`, in this order).
    pub fraction_idx: &'a [usize],
    /// Tolerance of the fraction sum.
    pub tol: f64,
    /// Training range `(lo, hi)` (p values each, tolerances included): a row is out of range if
    /// some input `v < lo[i]` or `v > hi[i]`. None: not tested (count 0).
    pub range: Option<(&'a [f64], &'a [f64])>,
    /// The applicability domain, whose flag-only test runs on every row. None: not tested.
    pub domain: Option<&'a DomainIndex>,
}

/// What [`Predict::run`] found besides the outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictSummary {
    /// The input checks, as [`check_inputs`](crate::check_inputs) gives them. When `problem` is
    /// Some, the counts below and the outputs are unspecified (the rows after the problem may be
    /// skipped): the caller reports the problem instead.
    pub checks: InputSummary,
    /// Rows with an input outside the training range.
    pub out_of_range: usize,
    /// Rows outside the applicability domain (`inside` false).
    pub outside_domain: usize,
    /// Rows outside the domain's input range (`in_range` false; a subset of `outside_domain`).
    pub outside_domain_range: usize,
}

struct ChunkOut {
    part: Part,
    out_of_range: usize,
    outside: usize,
    far: usize,
}

impl Predict<'_> {
    /// Check and evaluate the rows of `x` (row-major, p per row) into `out` (row-major, m per
    /// row) with the widest kernel of this CPU, chunks of [`CHUNK_ROWS`] in parallel on the
    /// current rayon pool.
    pub fn run(&self, x: &[f64], out: &mut [f64]) -> Result<PredictSummary, EvalError> {
        self.run_with(Kernel::best(), true, CHUNK_ROWS, x, out)
    }

    /// As [`run`](Self::run) with a chosen kernel, in parallel or on the calling thread, in
    /// chunks of `chunk_rows` rows (>= 1; the answer does not depend on it). Errors: the kernel
    /// unavailable, `x` not whole rows of the network's inputs, `out` not m values per row, a
    /// fraction index, range or domain that does not fit the inputs.
    pub fn run_with(
        &self,
        kernel: Kernel,
        parallel: bool,
        chunk_rows: usize,
        x: &[f64],
        out: &mut [f64],
    ) -> Result<PredictSummary, EvalError> {
        if !kernel.is_available() {
            return Err(EvalError::KernelUnavailable(kernel));
        }
        let (p, m) = (self.net.inputs(), self.net.outputs());
        check_args(x, p, self.fraction_idx)?;
        let n = x.len() / p;
        if out.len() != n * m {
            return Err(EvalError::shape(
                "out",
                format!("expected {n} x {m} = {} values, got {}", n * m, out.len()),
            ));
        }
        if let Some((lo, hi)) = self.range {
            if lo.len() != p || hi.len() != p {
                return Err(EvalError::shape(
                    "range",
                    format!(
                        "expected {p} lower and upper bounds, got {} and {}",
                        lo.len(),
                        hi.len()
                    ),
                ));
            }
        }
        if let Some(d) = self.domain {
            if d.inputs() != p {
                return Err(EvalError::shape(
                    "domain",
                    format!("has {} inputs, the network {p}", d.inputs()),
                ));
            }
        }
        if chunk_rows == 0 {
            return Err(EvalError::shape("chunk_rows", "must be at least 1".into()));
        }
        let stop = AtomicBool::new(false);
        let run = |c: usize, xc: &[f64], oc: &mut [f64]| {
            self.chunk(kernel, xc, c * chunk_rows, oc, &stop)
        };
        let (xs, os) = (chunk_rows * p, chunk_rows * m);
        let parts: Vec<ChunkOut> = if n == 0 {
            vec![run(0, x, out)?]
        } else if m == 0 {
            // no outputs: the checks and counts alone
            let each = |(c, xc): (usize, &[f64])| run(c, xc, &mut []);
            if parallel {
                x.par_chunks(xs)
                    .enumerate()
                    .map(each)
                    .collect::<Result<_, _>>()?
            } else {
                x.chunks(xs)
                    .enumerate()
                    .map(each)
                    .collect::<Result<_, _>>()?
            }
        } else if !parallel || n <= chunk_rows {
            // chunk by chunk on this thread (each chunk's stages while it is in cache)
            x.chunks(xs)
                .zip(out.chunks_mut(os))
                .enumerate()
                .map(|(c, (xc, oc))| run(c, xc, oc))
                .collect::<Result<_, _>>()?
        } else {
            x.par_chunks(xs)
                .zip(out.par_chunks_mut(os))
                .enumerate()
                .map(|(c, (xc, oc))| run(c, xc, oc))
                .collect::<Result<_, _>>()?
        };
        let total = parts
            .into_iter()
            .reduce(|a, b| ChunkOut {
                part: merge(a.part, b.part),
                out_of_range: a.out_of_range + b.out_of_range,
                outside: a.outside + b.outside,
                far: a.far + b.far,
            })
            .expect("at least one chunk");
        Ok(PredictSummary {
            checks: total.part.summary(),
            out_of_range: total.out_of_range,
            outside_domain: total.outside,
            outside_domain_range: total.far,
        })
    }

    /// All the stages of one chunk (rows `row0..` of the input), in order: checks, range,
    /// domain, network. After a problem in any chunk (`stop`), later chunks are only checked.
    fn chunk(
        &self,
        kernel: Kernel,
        x: &[f64],
        row0: usize,
        out: &mut [f64],
        stop: &AtomicBool,
    ) -> Result<ChunkOut, EvalError> {
        let p = self.net.inputs();
        let part = part_with(kernel, x, row0, p, self.fraction_idx, self.tol);
        let mut res = ChunkOut {
            part,
            out_of_range: 0,
            outside: 0,
            far: 0,
        };
        if res.part.has_problem() {
            stop.store(true, Ordering::Relaxed);
        }
        if stop.load(Ordering::Relaxed) {
            return Ok(res);
        }
        if let Some((lo, hi)) = self.range {
            // the chunk's extremes decide for all its rows when they lie inside (no NaN here)
            if !res.part.extremes_within(lo, hi) {
                res.out_of_range = x
                    .chunks_exact(p)
                    .filter(|row| {
                        row.iter()
                            .zip(lo.iter().zip(hi))
                            .any(|(v, (l, h))| v < l || v > h)
                    })
                    .count();
            }
        }
        if let Some(d) = self.domain {
            let (in_range, inside) = d.inside_with(kernel, false, x)?;
            res.outside = inside.iter().filter(|&&b| !b).count();
            res.far = in_range.iter().filter(|&&b| !b).count();
        }
        if !out.is_empty() {
            match self.precision {
                Precision::F64 => kernel.rows(self.net, x, out),
                Precision::F32 => kernel.rows32(self.net, x, out),
            }
        }
        Ok(res)
    }
}
