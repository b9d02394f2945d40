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
//!
//! Two paths give the same answer (tested): the row-by-row reference (the portable and AVX2
//! kernels), and the vectorised one of the AVX-512 kernel (`part_avx512`): a row's inputs 8 to a
//! register, the fraction sum by multiply-adds in another order than the reference's, trusted
//! only where it is inside the tolerance by far more than the two orders can differ. A tile of
//! rows with any non-finite value, negative fraction or sum not certainly inside is checked
//! again row by row, which decides and locates the first problem; a valid tile only updates the
//! column extremes. Row by row, the sum's chain of dependent additions and the NaN-aware minimum
//! and maximum cost about 100 ns per row of 25 inputs; vectorised, about 30 vector operations.

use crate::{EvalError, Kernel};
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

/// The checks of a run of consecutive rows: the first row of each kind of problem (absolute row
/// numbers), the rows whose sum is off, and the column extremes. Chunks are merged in row order
/// ([`merge`]), which is what makes the answer independent of the chunking.
#[derive(Clone)]
pub(crate) struct Part {
    nonfinite: Option<(usize, usize)>,
    negative: Option<(usize, usize, f64)>,
    bad_sum: Option<(usize, f64)>,
    bad_count: usize,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

fn part(x: &[f64], row0: usize, p: usize, frac: &[usize], tol: f64) -> Part {
    let mut pt = Part::empty(p);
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

pub(crate) fn merge(mut a: Part, b: Part) -> Part {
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

/// Rows per tile of the vectorised checks: a tile with a problem is checked again row by row.
pub const TILE: usize = 8;

/// [`part`] of the rows of `x`, vectorised across the inputs of a row (8 per AVX-512 register,
/// the last register masked): the column extremes, the finite test and the negative test of the
/// fractions are exact lane operations, and the fraction sum is taken as multiply-adds by each
/// column's multiplicity in `frac` (exact: 0, 1, 2, ...) and a horizontal sum, an order other
/// than `part`'s. Both sums are within `(len(frac) + 2) u S` of the exact sum S of the
/// (non-negative) fractions, so a row whose vector sum lies inside `[1 - tol, 1 + tol]` by more
/// than twice that (`margin`) passes `part`'s test too. A tile of [`TILE`] rows with a
/// non-finite value, a negative fraction or a sum not certainly inside is passed to `part`,
/// which decides and locates the problem (its extremes are the same values, so merging both is
/// harmless); so is the short last tile.
///
/// `NC = ceil(p / 8)` registers per row (at most 4: up to 32 inputs), so that the extremes and
/// the weights stay in registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn part_avx512<const NC: usize>(
    x: &[f64],
    row0: usize,
    p: usize,
    frac: &[usize],
    tol: f64,
) -> Part {
    use std::arch::x86_64::*;
    debug_assert_eq!(NC, p.div_ceil(8));
    let n = x.len() / p;
    let full = n / TILE * TILE;
    let nc = NC;
    let kmask: [__mmask8; NC] = std::array::from_fn(|c| {
        if 8 * c + 8 <= p {
            0xff
        } else {
            ((1u32 << (p - 8 * c)) - 1) as __mmask8
        }
    });
    let mut mult = vec![0.0f64; nc * 8];
    for &i in frac {
        mult[i] += 1.0;
    }
    // SAFETY (all loads): chunk c reads mult[8 c..8 c + 8], inside its nc * 8 values
    let w: [__m512d; NC] =
        std::array::from_fn(|c| unsafe { _mm512_loadu_pd(mult.as_ptr().add(8 * c)) });
    let fmask: [__mmask8; NC] =
        std::array::from_fn(|c| _mm512_cmp_pd_mask::<_CMP_GT_OQ>(w[c], _mm512_setzero_pd()));
    let margin = 4.0 * (frac.len() as f64 + 2.0) * f64::EPSILON;
    let (smax, smin) = (1.0 + tol, 1.0 - tol);
    let (s_hi, s_lo) = (smax - margin, smin + margin);
    let zero = _mm512_setzero_pd();
    let mut lo = [_mm512_set1_pd(f64::INFINITY); NC];
    let mut hi = [_mm512_set1_pd(f64::NEG_INFINITY); NC];
    let mut pt = Part::empty(p);
    for t in (0..full).step_by(TILE) {
        let xt = &x[t * p..(t + TILE) * p];
        let mut ok = true;
        for row in xt.chunks_exact(p) {
            let (mut finite, mut neg) = (0xffu8, 0u8);
            let mut s = zero;
            for c in 0..NC {
                let k = kmask[c];
                // SAFETY: the mask reads only inputs 8 c.. < p of the row
                let v = unsafe { _mm512_maskz_loadu_pd(k, row.as_ptr().add(8 * c)) };
                // vminpd / vmaxpd return the second operand when either is NaN: a NaN leaves
                // the extremes, as f64::min / max do (masked-off lanes are never read back)
                lo[c] = _mm512_min_pd(v, lo[c]);
                hi[c] = _mm512_max_pd(v, hi[c]);
                // v - v is NaN for NaN and +-inf (masked-off lanes are 0)
                finite &= _mm512_cmp_pd_mask::<_CMP_ORD_Q>(_mm512_sub_pd(v, v), zero);
                neg |= _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(fmask[c], v, zero);
                s = _mm512_fmadd_pd(v, w[c], s);
            }
            let sum = _mm512_reduce_add_pd(s);
            ok &= finite == 0xff && neg == 0 && (frac.is_empty() || (sum <= s_hi && sum >= s_lo));
        }
        if !ok {
            pt = merge(pt, part(xt, row0 + t, p, frac, tol));
        }
    }
    if full < n {
        pt = merge(pt, part(&x[full * p..], row0 + full, p, frac, tol));
    }
    for c in 0..nc {
        let (mut lv, mut hv) = ([0.0f64; 8], [0.0f64; 8]);
        // SAFETY: 8 f64 each
        unsafe {
            _mm512_storeu_pd(lv.as_mut_ptr(), lo[c]);
            _mm512_storeu_pd(hv.as_mut_ptr(), hi[c]);
        }
        for l in 0..8.min(p - 8 * c) {
            let i = 8 * c + l;
            pt.lo[i] = pt.lo[i].min(lv[l]);
            pt.hi[i] = pt.hi[i].max(hv[l]);
        }
    }
    pt
}

impl Part {
    /// The checks of no rows yet over p inputs: no problem, empty column extremes.
    fn empty(p: usize) -> Self {
        Part {
            nonfinite: None,
            negative: None,
            bad_sum: None,
            bad_count: 0,
            lo: vec![f64::INFINITY; p],
            hi: vec![f64::NEG_INFINITY; p],
        }
    }

    /// Whether these rows hold any problem (non-finite, negative fraction or sum off).
    pub(crate) fn has_problem(&self) -> bool {
        self.nonfinite.is_some() || self.negative.is_some() || self.bad_sum.is_some()
    }

    /// Whether any row lies outside `[lo, hi]` in some input (from the column extremes: exact for
    /// rows without NaN, which is all rows when there is no problem).
    pub(crate) fn extremes_within(&self, lo: &[f64], hi: &[f64]) -> bool {
        self.lo.iter().zip(lo).all(|(v, l)| v >= l) && self.hi.iter().zip(hi).all(|(v, h)| v <= h)
    }

    /// The summary of all the rows (the merge of every chunk): the first problem in the
    /// reference's order, and the column extremes.
    pub(crate) fn summary(self) -> InputSummary {
        let problem = if let Some((row, col)) = self.nonfinite {
            Some(InputProblem::NonFinite { row, col })
        } else if let Some((row, frac, value)) = self.negative {
            Some(InputProblem::Negative { row, frac, value })
        } else {
            self.bad_sum.map(|(row, sum)| InputProblem::Sum {
                row,
                sum,
                count: self.bad_count,
            })
        };
        InputSummary {
            problem,
            col_min: self.lo,
            col_max: self.hi,
        }
    }
}

/// Check the arguments of [`check_inputs_with`] (and of the fused prediction): `x` whole rows of
/// `p`, every fraction index < p.
pub(crate) fn check_args(x: &[f64], p: usize, fraction_idx: &[usize]) -> Result<(), EvalError> {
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
    Ok(())
}

/// The checks of one chunk with `kernel` (available: checked by the caller); `row0` is the
/// chunk's first row in the whole input.
pub(crate) fn part_with(
    kernel: Kernel,
    x: &[f64],
    row0: usize,
    p: usize,
    frac: &[usize],
    tol: f64,
) -> Part {
    match kernel {
        // SAFETY: callers only pass kernels with `is_available()` true.
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 => unsafe {
            match p.div_ceil(8) {
                1 => part_avx512::<1>(x, row0, p, frac, tol),
                2 => part_avx512::<2>(x, row0, p, frac, tol),
                3 => part_avx512::<3>(x, row0, p, frac, tol),
                4 => part_avx512::<4>(x, row0, p, frac, tol),
                _ => part(x, row0, p, frac, tol),
            }
        },
        _ => part(x, row0, p, frac, tol),
    }
}

/// Check the rows of `x` (row-major, `p` per row): finite values; for the columns `fraction_idx`
/// (in that order), values >= 0 and a sum (in that order, from 0) within [1 - tol, 1 + tol].
/// `parallel`: chunks of [`CHUNK_ROWS`] rows on the current rayon pool (the same answer either
/// way). The widest kernel of this CPU (the same answer with every kernel). Errors: `X` not
/// whole rows, a fraction index >= p.
pub fn check_inputs(
    x: &[f64],
    p: usize,
    fraction_idx: &[usize],
    tol: f64,
    parallel: bool,
) -> Result<InputSummary, EvalError> {
    check_inputs_with(Kernel::best(), x, p, fraction_idx, tol, parallel)
}

/// As [`check_inputs`] with a chosen kernel: [`Kernel::Avx512`] vectorised (up to 32 inputs),
/// the others row by row (the reference; see the module documentation).
pub fn check_inputs_with(
    kernel: Kernel,
    x: &[f64],
    p: usize,
    fraction_idx: &[usize],
    tol: f64,
    parallel: bool,
) -> Result<InputSummary, EvalError> {
    if !kernel.is_available() {
        return Err(EvalError::KernelUnavailable(kernel));
    }
    check_args(x, p, fraction_idx)?;
    let n = x.len() / p;
    let pt = if !parallel || n <= CHUNK_ROWS {
        part_with(kernel, x, 0, p, fraction_idx, tol)
    } else {
        let parts: Vec<Part> = x
            .par_chunks(CHUNK_ROWS * p)
            .enumerate()
            .map(|(c, xc)| part_with(kernel, xc, c * CHUNK_ROWS, p, fraction_idx, tol))
            .collect();
        parts.into_iter().reduce(merge).expect("at least one chunk")
    };
    Ok(pt.summary())
}
