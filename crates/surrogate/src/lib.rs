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
//! * the network is evaluated in its logistic form (tanh(t) = 2 logistic(2t) - 1, folded into
//!   the weights once, see [`FoldedNet`]) with a branch-free, division-free [`logistic`]
//!   (Cody-Waite exponential, degree-11 polynomial, polynomial reciprocal refined by
//!   multiply-adds; max absolute error 3.3e-16) that vectorises like any arithmetic;
//! * rows are evaluated in tiles of 8 rows x 8 (AVX-512) or 4 (AVX2) hidden units held in
//!   registers (explicit intrinsics: each input vector is loaded once per unit group), with
//!   fused multiply-adds;
//! * the second layer skips the zeros of the block-diagonal B that `fold_network` builds for the
//!   members (each output reads only the range of hidden units holding its nonzero weights);
//! * the same code is compiled three times (portable x86-64 = SSE2, AVX2 + FMA, AVX-512F; see
//!   [`Kernel`]) and the widest the CPU has is picked at run time, so no `target-cpu` flag is
//!   needed and the library runs on any x86-64 (and any other architecture, portably);
//! * row chunks of [`CHUNK_ROWS`] run in parallel on the current rayon pool.
//!
//! (The vectorised [`tanh`] of the earlier evaluator stays available, with its accuracy tests.)
//!
//! The crate also holds the checks that run on every prediction of a sample-level model: the
//! one-pass input checks ([`checks`]) and the applicability domain's exact, pruned
//! nearest-training-row distance ([`domain`]).
//!
//! Determinism: every row is computed by the same sequence of IEEE-754 operations (fused
//! multiply-adds written out explicitly; Rust never fuses or reorders on its own), with no
//! operation mixing rows. The result of a row is therefore bit-identical whatever the chunking,
//! the thread count, the position of the row in its tile, and the kernel among AVX2 and AVX-512;
//! the portable kernel on x86-64 (no FMA) differs from them by rounding only (<= 1e-14 in the
//! tests). The tests check all of these.
//!
//! ```
//! use gravelbed_surrogate::FoldedNet;
//! // one input, two hidden units, one output: y = tanh(x + 0) * 1 + tanh(-x + 0) * 1 + 0.5 = 0.5
//! let net = FoldedNet::new(&[1.0, -1.0], [1, 2], &[0.0, 0.0], &[1.0, 1.0], [2, 1], &[0.5]).unwrap();
//! let mut y = [0.0; 3];
//! net.forward(&[0.3, -2.0, 7.0], &mut y).unwrap();
//! assert!(y.iter().all(|v| (v - 0.5).abs() < 1e-15));
//! ```

use rayon::prelude::*;
use std::fmt;

pub mod checks;
pub mod domain;

pub use checks::{check_inputs, InputProblem, InputSummary};
pub use domain::{DomainCheck, DomainIndex, SearchStats};

/// Rows evaluated together by one tile of the AVX2 and AVX-512 kernels (4 for the portable one):
/// the innermost dimension, one AVX-512 register or two AVX2 ones per hidden unit.
pub const BLOCK_ROWS: usize = 8;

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
// the network's activation: the logistic function, division-free
// ---------------------------------------------------------------------------------------------

/// Largest |v| the logistic's exponential is evaluated at: e^-700 = 1e-304 is still a normal
/// number, and beyond it 1/(1 + e^|v|) is below 1e-304 (the clamp changes the result by less).
const LOGISTIC_V_MAX: f64 = 700.0;
/// e^r on |r| <= ln2/2 (1 + 1e-4): Chebyshev interpolation of degree 11, coefficients of r^0..r^11
/// rounded to f64 (computed with mpmath at 40 digits; truncation error 1.6e-17 relative).
const EXP_POLY: [f64; 12] = [
    1.0,
    1.0,
    0.500_000_000_000_001_9,
    0.166_666_666_666_666_8,
    0.041_666_666_666_487_95,
    0.008_333_333_333_319_589,
    0.001_388_888_895_235_286_3,
    0.000_198_412_698_900_764_03,
    2.480_148_544_156_131_3e-5,
    2.755_724_088_722_987e-6,
    2.763_265_472_252_779e-7,
    2.511_004_920_481_865_8e-8,
];
/// 1/g on 1 <= g <= 2: the polynomial p of degree 3 with 1 - g p(g) = T4(2g - 3) / T4(-3) (the
/// minimax relative error, 1.7e-3); two refinements follow (see [`logistic`]).
const RCP_POLY: [f64; 4] = [
    2.828_422_876_949_74,
    -2.939_341_421_143_847_6,
    1.331_022_530_329_289_5,
    -0.221_837_088_388_214_9,
];

/// a * b + c, fused (one rounding) when `FMA`, else a multiply and an add.
#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Whether the portable kernel fuses multiply-adds: where the compile target has hardware FMA
/// (aarch64 always; x86-64 only when built with `target-feature=+fma`). The x86-64 baseline has
/// none and `f64::mul_add` would be a slow library call there.
const PORTABLE_FMA: bool = cfg!(any(target_arch = "aarch64", target_feature = "fma"));

/// The logistic function 1 / (1 + e^-v), the activation the evaluator runs (the folded network's
/// tanh(t) is 2 logistic(2t) - 1, folded into the weights by [`FoldedNet::new`]).
///
/// Branch-free and without a division, so that a loop over it vectorises into multiply-adds only:
/// with x = min(|v|, 700), f = e^-x = 2^-k e^-r (k = round(x / ln2), Cody-Waite reduction,
/// degree-11 polynomial), g = 1 + f in (1, 2], 1/g from a degree-3 minimax polynomial refined by
/// one Newton and one third-order step (relative error 1.7e-3 -> 2.9e-6 -> 2.5e-17), and
/// logistic(v) = 1/g for v >= 0, f/g for v < 0.
///
/// Accuracy against the logistic computed with `f64::exp` on a dense grid, log grids and random
/// values over all of R (tests/logistic.rs): max absolute error 3.3e-16, 3 ulp of values near 1,
/// relative 4.4e-16 down to v = -700, fused or not (the network sums these
/// values times its output weights, so an output's error is at most 3.3e-16 times the sum of
/// |B|, plus the rounding of the sums). NaN -> NaN, +inf -> 1, -inf -> e^-700.
///
/// `FMA` chooses fused multiply-adds (the AVX2 and AVX-512 kernels; the same bits on both) or
/// separate multiplies and adds (the portable kernel on x86-64): the two differ by rounding only.
#[inline(always)]
pub fn logistic_with<const FMA: bool>(v: f64) -> f64 {
    let mut l = [v];
    logistic_lanes::<FMA, 1>(&mut l);
    l[0]
}

/// [`logistic_with`] on N values at once, written step by step over the lanes (as
/// `tanh_lanes`): each step is one simple loop over N independent values, which the compiler
/// vectorises; the steps per value are those of the scalar form, so the bits are the same.
#[inline(always)]
fn logistic_lanes<const FMA: bool, const N: usize>(v: &mut [f64; N]) {
    let mut w = [0.0f64; N];
    for (w, &u) in w.iter_mut().zip(v.iter()) {
        let a = u.abs();
        // `>` is false for NaN, so NaN passes the clamp and propagates to the result.
        *w = -(if a > LOGISTIC_V_MAX {
            LOGISTIC_V_MAX
        } else {
            a
        });
    }
    let mut s = [0.0f64; N]; // 2^k
    let mut r = [0.0f64; N]; // w - k ln2
    for ((s, r), &w) in s.iter_mut().zip(r.iter_mut()).zip(w.iter()) {
        let t = madd::<FMA>(w, LOG2E, ROUND_MAGIC);
        let k = t - ROUND_MAGIC; // -round(|v| / ln2), in -1010..=0
        let rr = madd::<FMA>(k, -LN2_HI, w);
        *r = madd::<FMA>(k, -LN2_LO, rr);
        // k as an integer = the low bits of t (two's complement); 2^k has biased exponent k + 1023
        *s = f64::from_bits(
            t.to_bits()
                .wrapping_add(1023u64.wrapping_sub(ROUND_MAGIC.to_bits()))
                << 52,
        );
    }
    let mut q = [EXP_POLY[11]; N];
    for &cf in EXP_POLY[..11].iter().rev() {
        for (q, &r) in q.iter_mut().zip(r.iter()) {
            *q = madd::<FMA>(*q, r, cf);
        }
    }
    let mut g = [0.0f64; N];
    for ((g, q), &s) in g.iter_mut().zip(q.iter_mut()).zip(s.iter()) {
        *q *= s; // f = e^-|v| in [1e-304, 1]
        *g = 1.0 + *q; // in (1, 2]
    }
    let mut y = [RCP_POLY[3]; N];
    for &cf in RCP_POLY[..3].iter().rev() {
        for (y, &g) in y.iter_mut().zip(g.iter()) {
            *y = madd::<FMA>(*y, g, cf);
        }
    }
    for (((u, &y), &g), &f) in v.iter_mut().zip(y.iter()).zip(g.iter()).zip(q.iter()) {
        let e = madd::<FMA>(-g, y, 1.0); // Newton: y (1 + e), error e^2
        let y = madd::<FMA>(y, e, y);
        let e = madd::<FMA>(-g, y, 1.0); // third order: y (1 + e + e^2), error e^3
        let y = madd::<FMA>(y, madd::<FMA>(e, e, e), y);
        let num = if *u >= 0.0 { 1.0 } else { f };
        *u = num * y;
    }
}

/// [`logistic_with`] as the AVX2 and AVX-512 kernels compute it (fused multiply-adds).
pub fn logistic(v: f64) -> f64 {
    logistic_with::<true>(v)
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

/// Instruction set the evaluator is compiled for. The AVX2 and AVX-512 kernels give bit-identical
/// results (the same IEEE operations in the same order, fused multiply-adds); the portable one
/// fuses them only where the compile target has FMA (aarch64), else it differs from them by
/// rounding (a few 1e-16; tested).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// Baseline of the target (SSE2 on x86-64): runs everywhere.
    Portable,
    /// x86-64 with AVX2 and FMA (4 f64 lanes).
    Avx2,
    /// x86-64 with AVX-512F (8 f64 lanes; FMA is part of AVX-512F).
    Avx512,
}

impl Kernel {
    /// Whether this CPU can run the kernel (detected at run time).
    pub fn is_available(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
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

    /// Whether this kernel fuses multiply-adds (see [`logistic_with`]).
    pub fn fused(self) -> bool {
        match self {
            Kernel::Portable => PORTABLE_FMA,
            Kernel::Avx2 | Kernel::Avx512 => true,
        }
    }

    /// Apply [`tanh`] to every value in place with this kernel (exposed for tests and
    /// benchmarks; the evaluator itself runs [`logistic_with`]).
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

    /// Apply the evaluator's activation [`logistic_with`] to every value in place with this kernel
    /// (the same bits as the evaluator computes; for tests and benchmarks).
    pub fn logistic_in_place(self, v: &mut [f64]) -> Result<(), EvalError> {
        if !self.is_available() {
            return Err(EvalError::KernelUnavailable(self));
        }
        match self {
            // SAFETY (both arms): the CPU supports the instruction set, checked just above.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { logistic_avx2(v) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { logistic_avx512(v) },
            _ => logistic_slice::<PORTABLE_FMA>(v),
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
            _ => rows_generic::<PORTABLE_FMA, 4, 4, 16>(
                net,
                x,
                out,
                layer1_portable::<PORTABLE_FMA, 4, 4, 16>,
                layer2_portable::<PORTABLE_FMA, 4>,
            ),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn tanh_avx2(v: &mut [f64]) {
    tanh_generic(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn tanh_avx512(v: &mut [f64]) {
    tanh_generic(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn logistic_avx2(v: &mut [f64]) {
    logistic_slice::<true>(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn logistic_avx512(v: &mut [f64]) {
    logistic_slice::<true>(v)
}

/// [`logistic_lanes`] over a slice, 32 values at a time (a short tail is padded).
#[inline(always)]
fn logistic_slice<const FMA: bool>(v: &mut [f64]) {
    let mut chunks = v.chunks_exact_mut(32);
    for c in &mut chunks {
        let c: &mut [f64; 32] = c.try_into().expect("chunk of 32");
        logistic_lanes::<FMA, 32>(c);
    }
    let tail = chunks.into_remainder();
    if !tail.is_empty() {
        let mut pad = [0.0f64; 32];
        pad[..tail.len()].copy_from_slice(tail);
        logistic_lanes::<FMA, 32>(&mut pad);
        let n = tail.len();
        tail.copy_from_slice(&pad[..n]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn rows_avx2(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    // 8 rows = 2 vectors per hidden unit, 4 units: 8 accumulators of the 16 registers
    // (the closures inherit this function's target features)
    rows_generic::<true, 8, 4, 32>(
        net,
        x,
        out,
        |xt, w, c, acc| layer1_avx2(xt, w, c, acc),
        |h, b, d| layer2_avx2(h, b, d),
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rows_avx512(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    // 8 rows = 1 vector per hidden unit, 8 units: 8 accumulators of the 32 registers
    // (the closures inherit this function's target features)
    rows_generic::<true, 8, 8, 64>(
        net,
        x,
        out,
        |xt, w, c, acc| layer1_avx512(xt, w, c, acc),
        |h, b, d| layer2_avx512(h, b, d),
    )
}

/// The evaluator proper, for any number of rows, in tiles of R rows (the innermost, vectorised
/// dimension) and J hidden units (J independent accumulators in registers, each input vector
/// loaded once for J units):
///
/// 1. transpose the tile's inputs (rows innermost);
/// 2. per group of J units: v[j] = fma chain c2[j] + x_0 a2[0, j] + x_1 a2[1, j] + ... (inputs in
///    order), then the activation [`logistic_with`] on the J x R values, into a buffer;
/// 3. per output k: y = d2[k] + b2[j0, k] s[j0] + ... over the units j0..j1 of its nonzero weights
///    only (a member's block of the block-diagonal B of `fold_network`), units in order.
///
/// A short last tile is padded with zero rows whose results are dropped, hidden units are padded
/// to a multiple of J with zero weights whose results are never read: every row takes exactly the
/// same operations whatever R, J, its position and the chunking, so the result is the same bits
/// for any thread count and for kernels of the same `FMA`.
#[inline(always)]
fn rows_generic<const FMA: bool, const R: usize, const J: usize, const N: usize>(
    net: &FoldedNet,
    x: &[f64],
    out: &mut [f64],
    layer1: impl Fn(&[[f64; R]], &[f64], &[f64; J], &mut [f64; N]),
    layer2: impl Fn(&[[f64; R]], &[f64], f64) -> [f64; R],
) {
    let (p, m) = (net.inputs, net.outputs);
    let hp = net.c2.len(); // hidden units padded to a multiple of UNIT_TILE (so of J)
    debug_assert!(N == R * J && UNIT_TILE.is_multiple_of(J) && hp.is_multiple_of(UNIT_TILE));
    let n = x.len() / p;
    let mut xt = vec![[0.0f64; R]; p]; // xt[i][r] = x[row r of the tile, input i]
    let mut hid = vec![[0.0f64; R]; hp]; // hid[j][r]
    let mut wg = vec![0.0f64; p * J]; // one unit group's weights, wg[i * J + jj]
    for start in (0..n).step_by(R) {
        let rows = R.min(n - start);
        let xb = &x[start * p..(start + rows) * p];
        for (i, col) in xt.iter_mut().enumerate() {
            for (r, v) in col.iter_mut().enumerate() {
                *v = if r < rows { xb[r * p + i] } else { 0.0 };
            }
        }
        for (g, hg) in hid.chunks_exact_mut(J).enumerate() {
            let cg: &[f64; J] = net.c2[g * J..(g + 1) * J].try_into().expect("J biases");
            let ag: &[f64] = if J == UNIT_TILE {
                &net.a2[g * J * p..(g + 1) * J * p]
            } else {
                // the weights of units g J .. g J + J: a slice of each input's UNIT_TILE group
                let (g8, off) = ((g * J) / UNIT_TILE, (g * J) % UNIT_TILE);
                let a8 = &net.a2[g8 * UNIT_TILE * p..(g8 + 1) * UNIT_TILE * p];
                for (wi, ai) in wg.chunks_exact_mut(J).zip(a8.chunks_exact(UNIT_TILE)) {
                    wi.copy_from_slice(&ai[off..off + J]);
                }
                &wg
            };
            // acc[jj * R + r]: unit g J + jj, row r
            let mut acc = [0.0f64; N];
            layer1(&xt, ag, cg, &mut acc);
            logistic_lanes::<FMA, N>(&mut acc);
            for (h, a) in hg.iter_mut().zip(acc.chunks_exact(R)) {
                h.copy_from_slice(a);
            }
        }
        let ob = &mut out[start * m..(start + rows) * m];
        for (k, (&dk, &(j0, j1))) in net.d2.iter().zip(&net.ranges).enumerate() {
            let acc = layer2(&hid[j0..j1], &net.b2[k * hp + j0..k * hp + j1], dk);
            for (r, a) in acc.iter().take(rows).enumerate() {
                ob[r * m + k] = *a;
            }
        }
    }
}

/// Layer 1 of one tile, portable: acc[jj R + r] = c[jj] + sum_i xt[i][r] w[i J + jj] (fma chain,
/// inputs in order).
#[inline(always)]
fn layer1_portable<const FMA: bool, const R: usize, const J: usize, const N: usize>(
    xt: &[[f64; R]],
    w: &[f64],
    c: &[f64; J],
    acc: &mut [f64; N],
) {
    for (a, &cj) in acc.chunks_exact_mut(R).zip(c) {
        a.iter_mut().for_each(|v| *v = cj);
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(J)) {
        for (a, &wj) in acc.chunks_exact_mut(R).zip(wi) {
            for (av, &xv) in a.iter_mut().zip(col) {
                *av = madd::<FMA>(xv, wj, *av);
            }
        }
    }
}

/// Layer 2 of one tile and output, portable: d + sum_j b[j] hid[j][r] (fma chain, units in order).
#[inline(always)]
fn layer2_portable<const FMA: bool, const R: usize>(
    hid: &[[f64; R]],
    b: &[f64],
    d: f64,
) -> [f64; R] {
    let mut acc = [d; R];
    for (h, &bj) in hid.iter().zip(b) {
        for (a, &s) in acc.iter_mut().zip(h) {
            *a = madd::<FMA>(bj, s, *a);
        }
    }
    acc
}

/// [`layer1_portable`] (fused) for AVX-512: 8 rows in one register, 8 units = 8 accumulators.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn layer1_avx512(xt: &[[f64; 8]], w: &[f64], c: &[f64; 8], acc: &mut [f64; 64]) {
    use std::arch::x86_64::*;
    let mut v = [_mm512_setzero_pd(); 8];
    for (vj, &cj) in v.iter_mut().zip(c) {
        *vj = _mm512_set1_pd(cj);
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(8)) {
        // SAFETY: col is 8 f64
        let xv = unsafe { _mm512_loadu_pd(col.as_ptr()) };
        for (vj, &wj) in v.iter_mut().zip(wi) {
            *vj = _mm512_fmadd_pd(xv, _mm512_set1_pd(wj), *vj);
        }
    }
    for (a, vj) in acc.chunks_exact_mut(8).zip(v) {
        // SAFETY: a is 8 f64
        unsafe { _mm512_storeu_pd(a.as_mut_ptr(), vj) };
    }
}

/// [`layer2_portable`] (fused) for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn layer2_avx512(hid: &[[f64; 8]], b: &[f64], d: f64) -> [f64; 8] {
    use std::arch::x86_64::*;
    let mut acc = _mm512_set1_pd(d);
    for (h, &bj) in hid.iter().zip(b) {
        // SAFETY: h is 8 f64
        let hv = unsafe { _mm512_loadu_pd(h.as_ptr()) };
        acc = _mm512_fmadd_pd(_mm512_set1_pd(bj), hv, acc);
    }
    let mut out = [0.0; 8];
    // SAFETY: out is 8 f64
    unsafe { _mm512_storeu_pd(out.as_mut_ptr(), acc) };
    out
}

/// [`layer1_portable`] (fused) for AVX2: 8 rows in two registers, 4 units = 8 accumulators.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn layer1_avx2(xt: &[[f64; 8]], w: &[f64], c: &[f64; 4], acc: &mut [f64; 32]) {
    use std::arch::x86_64::*;
    let mut v = [[_mm256_setzero_pd(); 2]; 4];
    for (vj, &cj) in v.iter_mut().zip(c) {
        *vj = [_mm256_set1_pd(cj); 2];
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(4)) {
        // SAFETY: col is 8 f64
        let (x0, x1) = unsafe {
            (
                _mm256_loadu_pd(col.as_ptr()),
                _mm256_loadu_pd(col.as_ptr().add(4)),
            )
        };
        for (vj, &wj) in v.iter_mut().zip(wi) {
            let wv = _mm256_set1_pd(wj);
            vj[0] = _mm256_fmadd_pd(x0, wv, vj[0]);
            vj[1] = _mm256_fmadd_pd(x1, wv, vj[1]);
        }
    }
    for (a, vj) in acc.chunks_exact_mut(8).zip(v) {
        // SAFETY: a is 8 f64
        unsafe {
            _mm256_storeu_pd(a.as_mut_ptr(), vj[0]);
            _mm256_storeu_pd(a.as_mut_ptr().add(4), vj[1]);
        }
    }
}

/// [`layer2_portable`] (fused) for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn layer2_avx2(hid: &[[f64; 8]], b: &[f64], d: f64) -> [f64; 8] {
    use std::arch::x86_64::*;
    let mut acc = [_mm256_set1_pd(d); 2];
    for (h, &bj) in hid.iter().zip(b) {
        let bv = _mm256_set1_pd(bj);
        // SAFETY: h is 8 f64
        let (h0, h1) = unsafe {
            (
                _mm256_loadu_pd(h.as_ptr()),
                _mm256_loadu_pd(h.as_ptr().add(4)),
            )
        };
        acc[0] = _mm256_fmadd_pd(bv, h0, acc[0]);
        acc[1] = _mm256_fmadd_pd(bv, h1, acc[1]);
    }
    let mut out = [0.0; 8];
    // SAFETY: out is 8 f64
    unsafe {
        _mm256_storeu_pd(out.as_mut_ptr(), acc[0]);
        _mm256_storeu_pd(out.as_mut_ptr().add(4), acc[1]);
    }
    out
}

// ---------------------------------------------------------------------------------------------
// the network
// ---------------------------------------------------------------------------------------------

/// Hidden units are padded to a multiple of this (the largest J of the kernels).
const UNIT_TILE: usize = 8;

/// A folded network y = tanh(x A + c) B + d, stored in the form the kernel evaluates:
/// tanh(t) = 2 logistic(2t) - 1, so y = logistic(x a2 + c2) b2 + d2 with a2 = 2A, c2 = 2c,
/// b2 = 2B (exact scalings) and d2 = d - sum_j B[j, :]; A regrouped by J units (one unit group's
/// weights contiguous), B transposed, and per output the range of hidden units holding its
/// nonzero weights.
#[derive(Debug, Clone)]
pub struct FoldedNet {
    inputs: usize,
    hidden: usize,
    outputs: usize,
    a2: Vec<f64>, // a2[(g * inputs + i) * UNIT_TILE + jj] = 2 A[i, g * UNIT_TILE + jj]
    c2: Vec<f64>, // padded hidden units
    b2: Vec<f64>, // b2[k * hp + j] = 2 B[j, k]
    d2: Vec<f64>,
    ranges: Vec<(usize, usize)>, // per output: units j0..j1 cover its nonzero weights (j1 > j0)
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
        Ok(FoldedNet {
            inputs: p,
            hidden: h,
            outputs: m,
            a2,
            c2,
            b2,
            d2,
            ranges,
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
