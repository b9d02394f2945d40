//! Input checks of a surrogate's rows in one pass: every value finite, mass fractions >= 0 and
//! summing to 1 within a tolerance, and the column minima and maxima (for the training-range
//! test).
//!
//! Why: in numpy these are five passes over the input (two column reductions, a fraction
//! reduction, `M @ w` by BLAS `dgemv`, a comparison), 65-100 ns per row, more than the network.
//! Here each row is read once, chunks of rows run in parallel, and the per-chunk results are
//! merged in row order, so the answer (which row is reported first, the counts) does not depend
//! on the thread count. The first problem is reported in the order the numpy reference
//! (`gravelbed.surrogate._check_values`) checks: non-finite values, then negative fractions,
//! then fraction sums; within each, the first row (and the first column of that row, fractions
//! in the order given).

use crate::EvalError;
use rayon::prelude::*;

/// Rows per parallel task.
pub const CHUNK_ROWS: usize = 4096;

/// The first problem found in the input, in the reference's order.
#[derive(Debug, Clone, PartialEq)]
pub enum InputProblem {
    /// A NaN or infinite value at (row, column).
    NonFinite { row: usize, col: usize },
    /// A negative fraction at row `row`, position `frac` in the fraction list, of value `value`.
    Negative { row: usize, frac: usize, value: f64 },
    /// The fractions of row `row` sum to `sum`, outside 1 +- tol; `count` rows are off in all.
    Sum { row: usize, sum: f64, count: usize },
}

/// What [`check_inputs`] found: the first problem (None: the input is valid) and the column
/// minima and maxima (meaningful when there is no non-finite value).
#[derive(Debug, Clone, PartialEq)]
pub struct InputSummary {
    pub problem: Option<InputProblem>,
    pub col_min: Vec<f64>,
    pub col_max: Vec<f64>,
}

#[derive(Clone)]
struct Part {
    nonfinite: Option<(usize, usize)>,
    negative: Option<(usize, usize, f64)>,
    bad_sum: Option<(usize, f64)>,
    bad_count: usize,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

fn part(x: &[f64], row0: usize, p: usize, frac: &[usize], tol: f64) -> Part {
    let mut pt = Part {
        nonfinite: None,
        negative: None,
        bad_sum: None,
        bad_count: 0,
        lo: vec![f64::INFINITY; p],
        hi: vec![f64::NEG_INFINITY; p],
    };
    let (smax, smin) = (1.0 + tol, 1.0 - tol);
    for (r, row) in x.chunks_exact(p).enumerate() {
        let mut finite = true;
        for ((v, lo), hi) in row.iter().zip(pt.lo.iter_mut()).zip(pt.hi.iter_mut()) {
            finite &= v.is_finite();
            *lo = lo.min(*v);
            *hi = hi.max(*v);
        }
        if !finite {
            if pt.nonfinite.is_none() {
                let c = row.iter().position(|v| !v.is_finite()).unwrap_or(0);
                pt.nonfinite = Some((row0 + r, c));
            }
            continue;
        }
        if frac.is_empty() {
            continue;
        }
        let mut s = 0.0;
        let mut neg = false;
        for &i in frac {
            s += row[i];
            neg |= row[i] < 0.0;
        }
        if neg && pt.negative.is_none() {
            let f = frac.iter().position(|&i| row[i] < 0.0).unwrap_or(0);
            pt.negative = Some((row0 + r, f, row[frac[f]]));
        }
        if s > smax || s < smin {
            pt.bad_count += 1;
            if pt.bad_sum.is_none() {
                pt.bad_sum = Some((row0 + r, s));
            }
        }
    }
    pt
}

fn merge(mut a: Part, b: Part) -> Part {
    a.nonfinite = a.nonfinite.or(b.nonfinite);
    a.negative = a.negative.or(b.negative);
    a.bad_sum = a.bad_sum.or(b.bad_sum);
    a.bad_count += b.bad_count;
    for (x, y) in a.lo.iter_mut().zip(&b.lo) {
        *x = x.min(*y);
    }
    for (x, y) in a.hi.iter_mut().zip(&b.hi) {
        *x = x.max(*y);
    }
    a
}

/// Check the rows of `x` (row-major, `p` per row): finite values; for the columns `fraction_idx`
/// (in that order), values >= 0 and a sum (in that order, from 0) within [1 - tol, 1 + tol].
/// `parallel`: chunks of [`CHUNK_ROWS`] rows on the current rayon pool (the same answer either
/// way). Errors: `X` not whole rows, a fraction index >= p.
pub fn check_inputs(
    x: &[f64],
    p: usize,
    fraction_idx: &[usize],
    tol: f64,
    parallel: bool,
) -> Result<InputSummary, EvalError> {
    if p == 0 || !x.len().is_multiple_of(p) {
        return Err(EvalError::Shape {
            arg: "X",
            message: format!("{} values are not whole rows of {p} inputs", x.len()),
        });
    }
    if let Some(&i) = fraction_idx.iter().find(|&&i| i >= p) {
        return Err(EvalError::Shape {
            arg: "fraction_idx",
            message: format!("column {i} is not one of the {p} inputs"),
        });
    }
    let n = x.len() / p;
    let pt = if !parallel || n <= CHUNK_ROWS {
        part(x, 0, p, fraction_idx, tol)
    } else {
        let parts: Vec<Part> = x
            .par_chunks(CHUNK_ROWS * p)
            .enumerate()
            .map(|(c, xc)| part(xc, c * CHUNK_ROWS, p, fraction_idx, tol))
            .collect();
        parts.into_iter().reduce(merge).expect("at least one chunk")
    };
    let problem = if let Some((row, col)) = pt.nonfinite {
        Some(InputProblem::NonFinite { row, col })
    } else if let Some((row, frac, value)) = pt.negative {
        Some(InputProblem::Negative { row, frac, value })
    } else {
        pt.bad_sum.map(|(row, sum)| InputProblem::Sum {
            row,
            sum,
            count: pt.bad_count,
        })
    };
    Ok(InputSummary {
        problem,
        col_min: pt.lo,
        col_max: pt.hi,
    })
}
