//! Fast, deterministic evaluator of gravelbed's porosity surrogate in its folded form.
//!
//! `gravelbed.surrogate.fold_network` turns an ensemble of K one-hidden-layer logistic networks
//! (with the input scaler and target scaling) into one network
//!
//! ```text
//! y[n, m] = sum_j tanh( sum_i X[n, i] A[i, j] + c[j] ) B[j, m] + d[m]
//! ```
//!
//! (X: n rows of p inputs; A: p x H with H = K * hidden; B: H x m). This crate evaluates it on
//! row-major `f64` slices.
//!
//! Why a crate of its own: numpy's `tanh` costs about 50 ns per value on the project's machine
//! and how fast it is depends on how a numpy build vectorises that one function; the surrogate
//! must predict at least 1e7 rows/s. Here
//!
//! * rows are evaluated [`BLOCK_ROWS`] at a time with the row as the innermost loop, so the
//!   compiler vectorises every step (both matrix products and the activation) over rows;
//! * the activation is [`tanh`], a branch-free `expm1`-based formula (exponent-bit scaling and a
//!   degree-13 polynomial) that vectorises like any arithmetic (measured max error against
//!   `f64::tanh` over all of R: see [`tanh`]);
//! * the same code is compiled three times (portable x86-64 = SSE2, AVX2, AVX-512F; see
//!   [`Kernel`]) and the widest the CPU has is picked at run time, so no `target-cpu` flag is
//!   needed and the library runs on any x86-64 (and any other architecture, portably);
//! * row chunks of [`CHUNK_ROWS`] run in parallel on the current rayon pool.
//!
//! The crate also holds the checks that run on every prediction of a sample-level model: the
//! one-pass input checks ([`checks`]) and the applicability domain's exact, pruned
//! nearest-training-row distance ([`domain`]).
//!
//! Determinism: every row is computed by the same sequence of IEEE-754 operations (Rust never
//! fuses a multiply and an add into an FMA on its own, nor reorders floating-point sums), with no
//! operation mixing rows. The result of a row is therefore bit-identical whatever the chunking,
//! the thread count, the position of the row in its block, and the kernel (SSE2, AVX2 or
//! AVX-512): the tests check all of these bitwise.
//!
//! ```
//! use gravelbed_surrogate::FoldedNet;
//! // one input, two hidden units, one output: y = tanh(x + 0) * 1 + tanh(-x + 0) * 1 + 0.5 = 0.5
//! let net = FoldedNet::new(&[1.0, -1.0], [1, 2], &[0.0, 0.0], &[1.0, 1.0], [2, 1], &[0.5]).unwrap();
//! let mut y = [0.0; 3];
//! net.forward(&[0.3, -2.0, 7.0], &mut y).unwrap();
//! assert_eq!(y, [0.5; 3]);
//! ```

use rayon::prelude::*;
use std::fmt;

pub mod checks;
pub mod domain;

pub use checks::{check_inputs, InputProblem, InputSummary};
pub use domain::{DomainCheck, DomainIndex, SearchStats};

/// Rows evaluated together by one pass of the kernel: the innermost loops run over these rows,
/// so they become 2 (SSE2), 4 (AVX2) or 8 (AVX-512) lanes wide with several vectors in flight.
pub const BLOCK_ROWS: usize = 16;

/// Rows per parallel task (a multiple of [`BLOCK_ROWS`]); inputs of at most this many rows are
/// evaluated on the calling thread without waking the pool.
pub const CHUNK_ROWS: usize = 2048;

const _: () = assert!(CHUNK_ROWS.is_multiple_of(BLOCK_ROWS));

// ---------------------------------------------------------------------------------------------
// activation
// ---------------------------------------------------------------------------------------------

const LOG2E: f64 = std::f64::consts::LOG2_E;
/// ln 2 split Cody-Waite style (fdlibm's constants): `k * LN2_HI` is exact for |k| < 2^20.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5 * 2^52: adding it to |v| < 2^51 rounds v to the nearest integer, which then sits in the
/// low mantissa bits (round to nearest without SSE4.1's `roundpd` or an f64 -> i64 conversion).
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
/// tanh(u) rounds to exactly 1 for |u| > 19.06 (1 - tanh(u) = 2 / (e^{2u} + 1) < 2^-54); 2|u| is
/// clamped to 40 (so u = +-inf gives +-1 and the exponent never overflows).
const X_MAX: f64 = 40.0;
/// 1/k! for k = 2..=13: the Taylor series of (expm1(r) - r) / r^2 on |r| <= ln2/2; the first
/// term left out, r^14/14!, is below 1.3e-17 relative there.
const INV_FACT: [f64; 12] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5_040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
    1.0 / 6_227_020_800.0,
];

/// e^x - 1 for 0 <= x <= X_MAX (NaN propagates), the scalar form of the steps in `tanh_lanes`
/// (kept for its unit test): x = k ln2 + r with k = round(x / ln2),
/// |r| <= ln2/2; expm1(x) = 2^k expm1(r) + (2^k - 1), 2^k built from its exponent bits.
#[cfg(test)]
fn expm1_reduced(x: f64) -> f64 {
    let t = x * LOG2E + ROUND_MAGIC;
    let k = t - ROUND_MAGIC;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // k (0..=58 here) as an integer = the low bits of t; 2^k has biased exponent k + 1023.
    let k_bits = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits());
    let s = f64::from_bits(k_bits.wrapping_add(1023) << 52);
    let mut q = INV_FACT[11];
    for &cf in INV_FACT[..11].iter().rev() {
        q = q * r + cf;
    }
    let em_r = r + (r * r) * q;
    s * em_r + (s - 1.0)
}

/// Hyperbolic tangent, branch-free so that a loop over it vectorises:
/// tanh(u) = sign(u) * e / (e + 2) with e = expm1(2|u|), 2|u| clamped to 40.
///
/// Accuracy: measured against `f64::tanh` (glibc) on a dense grid of [-45, 45] (step 2^-16),
/// a log grid of |u| from 1e-300 to 1e3, ten million random values and the special values
/// (tests/tanh.rs, 2.2e7 points): max absolute error 2.2e-16 (2 ulp of values in [0.5, 1)),
/// max relative error 5.6e-16 (4 ulp). It is relative-accurate near 0 too (no cancellation as in
/// `1 - 2/(e^{2u} + 1)`), far inside the 1e-12 absolute the surrogate needs.
/// Saturation is exact: |u| >= 19.1 gives exactly +-1. Special values: NaN -> NaN,
/// +-inf -> +-1, -0 -> -0, subnormals -> themselves.
///
/// This scalar form and the evaluator's blocked form ([`Kernel::tanh_in_place`]) perform the
/// same operations per value and give the same bits.
#[inline(always)]
pub fn tanh(u: f64) -> f64 {
    let mut v = [u];
    tanh_lanes(&mut v);
    v[0]
}

/// [`tanh`] on N values at once, written step by step over the lanes: each step is one loop over
/// N independent values, which the compiler turns into N/2 .. N/8 independent vector
/// instructions, hiding the latency of the polynomial's dependency chain.
#[inline(always)]
fn tanh_lanes<const N: usize>(v: &mut [f64; N]) {
    let mut x = [0.0f64; N];
    for (x, u) in x.iter_mut().zip(v.iter()) {
        let a = 2.0 * u.abs();
        // `>` is false for NaN, so NaN passes the clamp and propagates to the result.
        *x = if a > X_MAX { X_MAX } else { a };
    }
    let mut s = [0.0f64; N]; // 2^k
    let mut r = [0.0f64; N]; // x - k ln2
    for ((s, r), &x) in s.iter_mut().zip(r.iter_mut()).zip(x.iter()) {
        let t = x * LOG2E + ROUND_MAGIC;
        let k = t - ROUND_MAGIC;
        *r = (x - k * LN2_HI) - k * LN2_LO;
        // k (0..=58 here) as an integer = the low bits of t; 2^k has biased exponent k + 1023.
        let k_bits = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits());
        *s = f64::from_bits(k_bits.wrapping_add(1023) << 52);
    }
    let mut q = [INV_FACT[11]; N];
    for &cf in INV_FACT[..11].iter().rev() {
        for (q, &r) in q.iter_mut().zip(r.iter()) {
            *q = *q * r + cf;
        }
    }
    for (((u, &q), &r), &s) in v.iter_mut().zip(q.iter()).zip(r.iter()).zip(s.iter()) {
        // expm1(x) = 2^k expm1(r) + (2^k - 1), expm1(r) = r + r^2 q
        let em = s * (r + (r * r) * q) + (s - 1.0);
        *u = (em / (em + 2.0)).copysign(*u);
    }
}

/// Values per step of the activation loop: 32 lanes keep 4 to 16 independent vector chains in
/// flight (the polynomial is a chain of 12 dependent multiply-adds per value).
const TANH_LANES: usize = 32;

/// [`tanh`] over a slice, TANH_LANES values at a time (a short tail is padded, so every value
/// takes the same operations).
#[inline(always)]
fn tanh_generic(v: &mut [f64]) {
    let mut chunks = v.chunks_exact_mut(TANH_LANES);
    for c in &mut chunks {
        let c: &mut [f64; TANH_LANES] = c.try_into().expect("chunk of TANH_LANES");
        tanh_lanes(c);
    }
    let tail = chunks.into_remainder();
    if !tail.is_empty() {
        let mut pad = [0.0f64; TANH_LANES];
        pad[..tail.len()].copy_from_slice(tail);
        tanh_lanes(&mut pad);
        let n = tail.len();
        tail.copy_from_slice(&pad[..n]);
    }
}

// ---------------------------------------------------------------------------------------------
// errors
// ---------------------------------------------------------------------------------------------

/// Why an evaluation was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EvalError {
    /// An argument has the wrong size or shape; `arg` names it (`X`, `A`, `c`, `B`, `d`, `out`).
    Shape { arg: &'static str, message: String },
    /// The requested [`Kernel`] needs instructions this CPU lacks.
    KernelUnavailable(Kernel),
}

impl EvalError {
    fn shape(arg: &'static str, message: String) -> Self {
        EvalError::Shape { arg, message }
    }
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EvalError::Shape { arg, message } => write!(f, "`{arg}`: {message}"),
            EvalError::KernelUnavailable(k) => {
                write!(f, "kernel {k:?} is not supported by this CPU")
            }
        }
    }
}

impl std::error::Error for EvalError {}

// ---------------------------------------------------------------------------------------------
// kernels (one generic body, compiled for several instruction sets)
// ---------------------------------------------------------------------------------------------

/// Instruction set the evaluator is compiled for. All kernels give bit-identical results (same
/// IEEE operations in the same order, no FMA); they differ only in vector width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Baseline of the target (SSE2 on x86-64): runs everywhere.
    Portable,
    /// x86-64 with AVX2 (4 f64 lanes).
    Avx2,
    /// x86-64 with AVX-512F (8 f64 lanes).
    Avx512,
}

impl Kernel {
    /// Whether this CPU can run the kernel (detected at run time).
    pub fn is_available(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The kernels this CPU can run, narrowest first.
    pub fn available() -> Vec<Kernel> {
        [Kernel::Portable, Kernel::Avx2, Kernel::Avx512]
            .into_iter()
            .filter(|k| k.is_available())
            .collect()
    }

    /// The widest kernel this CPU can run (what [`FoldedNet::forward`] uses).
    pub fn best() -> Kernel {
        [Kernel::Avx512, Kernel::Avx2]
            .into_iter()
            .find(|k| k.is_available())
            .unwrap_or(Kernel::Portable)
    }

    /// Apply [`tanh`] to every value in place with this kernel (the evaluator's activation step,
    /// exposed for tests and benchmarks).
    pub fn tanh_in_place(self, v: &mut [f64]) -> Result<(), EvalError> {
        if !self.is_available() {
            return Err(EvalError::KernelUnavailable(self));
        }
        match self {
            // SAFETY (both arms): the CPU supports the instruction set, checked just above.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { tanh_avx2(v) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { tanh_avx512(v) },
            _ => tanh_generic(v),
        }
        Ok(())
    }

    /// Evaluate whole rows `x` (row-major, `net.inputs()` per row) into `out` (`net.outputs()` per
    /// row) on the calling thread. The caller has checked the sizes and availability.
    fn rows(self, net: &FoldedNet, x: &[f64], out: &mut [f64]) {
        match self {
            // SAFETY (both arms): callers only pass kernels with `is_available()` true.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { rows_avx2(net, x, out) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { rows_avx512(net, x, out) },
            _ => rows_generic(net, x, out),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn tanh_avx2(v: &mut [f64]) {
    tanh_generic(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn tanh_avx512(v: &mut [f64]) {
    tanh_generic(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn rows_avx2(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    rows_generic(net, x, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rows_avx512(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    rows_generic(net, x, out)
}

/// The evaluator proper, for any number of rows, in blocks of BLOCK_ROWS rows:
/// transpose the block's inputs (rows innermost), t[j] = (sum_i x_i A[i, j]) + c[j] (i in order),
/// tanh, y[m] = (sum_j tanh(t[j]) B[j, m]) + d[m] (j in order). A short last block is padded
/// with zero rows whose results are dropped, so every row takes exactly the same operations.
#[inline(always)]
fn rows_generic(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    const R: usize = BLOCK_ROWS;
    let (p, h, m) = (net.inputs, net.hidden, net.outputs);
    let n = x.len() / p;
    let mut xt = vec![0.0f64; p * R]; // xt[i * R + r] = x[row r of the block, input i]
    let mut hid = vec![0.0f64; h * R]; // hid[j * R + r]
    for start in (0..n).step_by(R) {
        let rows = R.min(n - start);
        let xb = &x[start * p..(start + rows) * p];
        for (i, col) in xt.chunks_exact_mut(R).enumerate() {
            for (r, v) in col.iter_mut().enumerate() {
                *v = if r < rows { xb[r * p + i] } else { 0.0 };
            }
        }
        for ((hj, wj), &cj) in hid
            .chunks_exact_mut(R)
            .zip(net.at.chunks_exact(p))
            .zip(&net.c)
        {
            let mut acc = [0.0f64; R];
            for (col, &w) in xt.chunks_exact(R).zip(wj) {
                for (a, &xv) in acc.iter_mut().zip(col) {
                    *a += xv * w;
                }
            }
            for (t, a) in hj.iter_mut().zip(acc) {
                *t = a + cj;
            }
        }
        tanh_generic(&mut hid);
        let ob = &mut out[start * m..(start + rows) * m];
        for (k, &dk) in net.d.iter().enumerate() {
            let bk = &net.bt[k * h..(k + 1) * h];
            let mut acc = [0.0f64; R];
            for (hj, &b) in hid.chunks_exact(R).zip(bk) {
                for (a, &t) in acc.iter_mut().zip(hj) {
                    *a += t * b;
                }
            }
            for (r, a) in acc.iter().take(rows).enumerate() {
                ob[r * m + k] = a + dk;
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// the network
// ---------------------------------------------------------------------------------------------

/// A folded network y = tanh(x A + c) B + d, weights copied into the layout the kernel reads
/// (A and B transposed, so that one hidden unit's / one output's weights are contiguous).
#[derive(Debug, Clone)]
pub struct FoldedNet {
    inputs: usize,
    hidden: usize,
    outputs: usize,
    at: Vec<f64>, // at[j * inputs + i] = A[i, j]
    c: Vec<f64>,
    bt: Vec<f64>, // bt[k * hidden + j] = B[j, k]
    d: Vec<f64>,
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
        let mut at = vec![0.0; p * h];
        for i in 0..p {
            for j in 0..h {
                at[j * p + i] = a[i * h + j];
            }
        }
        let mut bt = vec![0.0; h * m];
        for j in 0..h {
            for k in 0..m {
                bt[k * h + j] = b[j * m + k];
            }
        }
        Ok(FoldedNet {
            inputs: p,
            hidden: h,
            outputs: m,
            at,
            c: c.to_vec(),
            bt,
            d: d.to_vec(),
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
        if !kernel.is_available() {
            return Err(EvalError::KernelUnavailable(kernel));
        }
        let n = self.rows_of(x, out)?;
        if n == 0 || self.outputs == 0 {
            return Ok(());
        }
        if !parallel || n <= CHUNK_ROWS {
            kernel.rows(self, x, out);
            return Ok(());
        }
        out.par_chunks_mut(CHUNK_ROWS * self.outputs)
            .zip(x.par_chunks(CHUNK_ROWS * self.inputs))
            .for_each(|(o, xc)| kernel.rows(self, xc, o));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm1_reduced_is_exact_at_the_reduction_nodes() {
        // x = k ln2 gives r ~ 0 and expm1 = 2^k - 1 to rounding
        for k in 0..=57 {
            let x = k as f64 * std::f64::consts::LN_2;
            let e = expm1_reduced(x);
            let want = x.exp_m1();
            assert!(
                (e - want).abs() <= 2.0 * f64::EPSILON * want.abs().max(1e-300),
                "k {k}"
            );
        }
    }

    #[test]
    fn clamp_lets_nan_through() {
        assert!(tanh(f64::NAN).is_nan());
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
    }
}
