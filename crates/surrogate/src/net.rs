//! [`FoldedNet`]: the folded network's weights in the form the kernels read, with the shape
//! checks and the (parallel) forward pass.

use crate::kernel32::UNIT_TILE32;
use crate::{EvalError, Kernel, CHUNK_ROWS};
use rayon::prelude::*;

/// Hidden units are padded to a multiple of this (the largest J of the kernels).
pub(crate) const UNIT_TILE: usize = 8;

/// A folded network y = tanh(x A + c) B + d, stored in the form the kernel evaluates:
/// tanh(t) = 2 logistic(2t) - 1, so y = logistic(x a2 + c2) b2 + d2 with a2 = 2A, c2 = 2c,
/// b2 = 2B (exact scalings) and d2 = d - sum_j B[j, :]; A regrouped by J units (one unit group's
/// weights contiguous), B transposed, and per output the range of hidden units holding its
/// nonzero weights.
#[derive(Debug, Clone)]
pub struct FoldedNet {
    pub(crate) inputs: usize,
    pub(crate) hidden: usize,
    pub(crate) outputs: usize,
    pub(crate) a2: Vec<f64>, // a2[(g * inputs + i) * UNIT_TILE + jj] = 2 A[i, g * UNIT_TILE + jj]
    pub(crate) c2: Vec<f64>, // padded hidden units
    pub(crate) b2: Vec<f64>, // b2[k * hp + j] = 2 B[j, k]
    pub(crate) d2: Vec<f64>,
    pub(crate) ranges: Vec<(usize, usize)>, // per output: units j0..j1 cover its nonzero weights (j1 > j0)
    pub(crate) skip_zeros: bool, // every weight of A finite: an input that is 0 adds exactly nothing
    // the f32 kernels' copies, hidden units padded to a multiple of UNIT_TILE32 (hp32):
    pub(crate) a32: Vec<f32>, // a32[(g * inputs + i) * UNIT_TILE32 + jj] = 2 A[i, g * UNIT_TILE32 + jj]
    pub(crate) c32: Vec<f32>,
    pub(crate) b32: Vec<f32>, // b32[k * hp32 + j] = 2 B[j, k]
}

/// The arithmetic of a forward pass: [`F64`](Precision::F64), the reference kernels (error a few
/// 1e-16 against the definition), or [`F32`](Precision::F32), the first layer and the activation
/// in single precision (twice the lanes; outputs within a few 1e-7 of F64 for the shipped model,
/// see `kernel32`). Both are deterministic: the same bits for any thread count and chunking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Precision {
    /// Double precision throughout.
    #[default]
    F64,
    /// Single-precision first layer and activation, f64 inputs, output bias and outputs.
    F32,
}

impl FoldedNet {
    /// Check and copy the weights: `a` is A (p x H) row-major with `a_shape = [p, H]`, `c` has H
    /// values, `b` is B (H x m) row-major with `b_shape = [H, m]`, `d` has m values. p must be
    /// at least 1. Errors name the offending argument (`A`, `c`, `B`, `d`).
    pub fn new(
        a: &[f64],
        a_shape: [usize; 2],
        c: &[f64],
        b: &[f64],
        b_shape: [usize; 2],
        d: &[f64],
    ) -> Result<Self, EvalError> {
        let [p, h] = a_shape;
        let [hb, m] = b_shape;
        if p == 0 {
            return Err(EvalError::shape(
                "A",
                "must have at least one row (one per input)".into(),
            ));
        }
        if a.len() != p * h {
            return Err(EvalError::shape(
                "A",
                format!("{} values do not fill the shape ({p}, {h})", a.len()),
            ));
        }
        if c.len() != h {
            return Err(EvalError::shape(
                "c",
                format!(
                    "expected {h} values (one per column of `A`, shape ({p}, {h})), got {}",
                    c.len()
                ),
            ));
        }
        if hb != h {
            return Err(EvalError::shape(
                "B",
                format!("expected shape ({h}, m) (one row per column of `A`), got ({hb}, {m})"),
            ));
        }
        if b.len() != h * m {
            return Err(EvalError::shape(
                "B",
                format!("{} values do not fill the shape ({hb}, {m})", b.len()),
            ));
        }
        if d.len() != m {
            return Err(EvalError::shape(
                "d",
                format!(
                    "expected {m} values (one per column of `B`, shape ({h}, {m})), got {}",
                    d.len()
                ),
            ));
        }
        let hp = h.div_ceil(UNIT_TILE).max(1) * UNIT_TILE;
        let mut a2 = vec![0.0; p * hp];
        for i in 0..p {
            for j in 0..h {
                let (g, jj) = (j / UNIT_TILE, j % UNIT_TILE);
                a2[(g * p + i) * UNIT_TILE + jj] = 2.0 * a[i * h + j];
            }
        }
        let mut c2 = vec![0.0; hp];
        for (c2, &cj) in c2.iter_mut().zip(c) {
            *c2 = 2.0 * cj;
        }
        let mut b2 = vec![0.0; m * hp];
        let mut d2 = d.to_vec();
        let mut ranges = Vec::with_capacity(m);
        for k in 0..m {
            for j in 0..h {
                b2[k * hp + j] = 2.0 * b[j * m + k];
                d2[k] -= b[j * m + k];
            }
            // the units with a nonzero weight (at least one unit, so that a NaN row stays NaN
            // as 0 * NaN does in the definition)
            let j0 = (0..h).find(|&j| b[j * m + k] != 0.0).unwrap_or(0);
            let j1 = (0..h).rfind(|&j| b[j * m + k] != 0.0).map_or(1, |j| j + 1);
            ranges.push((j0, j1.max(j0 + 1)));
        }
        let hp32 = h.div_ceil(UNIT_TILE32).max(1) * UNIT_TILE32;
        let mut a32 = vec![0.0f32; p * hp32];
        for i in 0..p {
            for j in 0..h {
                let (g, jj) = (j / UNIT_TILE32, j % UNIT_TILE32);
                a32[(g * p + i) * UNIT_TILE32 + jj] = (2.0 * a[i * h + j]) as f32;
            }
        }
        let mut c32 = vec![0.0f32; hp32];
        for (c32, &cj) in c32.iter_mut().zip(c) {
            *c32 = (2.0 * cj) as f32;
        }
        let mut b32 = vec![0.0f32; m * hp32];
        for k in 0..m {
            for j in 0..h {
                b32[k * hp32 + j] = (2.0 * b[j * m + k]) as f32;
            }
        }
        Ok(FoldedNet {
            inputs: p,
            hidden: h,
            outputs: m,
            a2,
            c2,
            b2,
            d2,
            ranges,
            // finite in f32 too (a weight beyond f32's range would round to infinity)
            skip_zeros: a
                .iter()
                .all(|w| w.is_finite() && (2.0 * w).abs() < f64::from(f32::MAX)),
            a32,
            c32,
            b32,
        })
    }

    /// Number of inputs p (columns of X, rows of A).
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// Number of hidden units H (all members together).
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// Number of outputs m (columns of B).
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// Check `x_shape = [n, p]` of an input matrix against the network (error names `X`).
    pub fn check_input_shape(&self, x_shape: [usize; 2]) -> Result<(), EvalError> {
        if x_shape[1] != self.inputs {
            return Err(EvalError::shape(
                "X",
                format!(
                    "expected shape (n, {p}) (one column per row of `A`), got ({}, {})",
                    x_shape[0],
                    x_shape[1],
                    p = self.inputs
                ),
            ));
        }
        Ok(())
    }

    fn rows_of(&self, x: &[f64], out: &[f64]) -> Result<usize, EvalError> {
        let p = self.inputs;
        if !x.len().is_multiple_of(p) {
            return Err(EvalError::shape(
                "X",
                format!("{} values are not whole rows of {p} inputs", x.len()),
            ));
        }
        let n = x.len() / p;
        if out.len() != n * self.outputs {
            return Err(EvalError::shape(
                "out",
                format!(
                    "expected {n} x {} = {} values, got {}",
                    self.outputs,
                    n * self.outputs,
                    out.len()
                ),
            ));
        }
        Ok(n)
    }

    /// Evaluate the rows of `x` (row-major, p per row) into `out` (row-major, m per row) with the
    /// widest kernel of this CPU, in parallel on the current rayon pool (use
    /// `ThreadPool::install` to choose the threads). Bit-identical for any thread count.
    pub fn forward(&self, x: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
        self.forward_with(Kernel::best(), true, x, out)
    }

    /// As [`forward`](Self::forward), with a chosen kernel, in parallel or on the calling thread.
    pub fn forward_with(
        &self,
        kernel: Kernel,
        parallel: bool,
        x: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalError> {
        self.forward_precision(Precision::F64, kernel, parallel, x, out)
    }

    /// As [`forward_with`](Self::forward_with) in the chosen [`Precision`] (the f32 kernels:
    /// `kernel32`). Bit-identical for any thread count in either.
    pub fn forward_precision(
        &self,
        precision: Precision,
        kernel: Kernel,
        parallel: bool,
        x: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalError> {
        if !kernel.is_available() {
            return Err(EvalError::KernelUnavailable(kernel));
        }
        let n = self.rows_of(x, out)?;
        if n == 0 || self.outputs == 0 {
            return Ok(());
        }
        let rows = |xc: &[f64], o: &mut [f64]| match precision {
            Precision::F64 => kernel.rows(self, xc, o),
            Precision::F32 => kernel.rows32(self, xc, o),
        };
        if !parallel || n <= CHUNK_ROWS {
            rows(x, out);
            return Ok(());
        }
        out.par_chunks_mut(CHUNK_ROWS * self.outputs)
            .zip(x.par_chunks(CHUNK_ROWS * self.inputs))
            .for_each(|(o, xc)| rows(xc, o));
        Ok(())
    }
}
