//! [`Kernel`]: the instruction set the evaluator runs with, and the evaluator proper: one generic
//! body over tiles of rows and hidden units (`rows_generic`), compiled for the portable target,
//! AVX2 + FMA and AVX-512F (explicit intrinsics for the two layers of the wide kernels), chosen at
//! run time. The first layer skips the inputs that are zero in every row of a block of
//! `SKIP_BLOCK` rows; the second runs group by group right after the activation.

#[cfg(target_arch = "x86_64")]
use crate::activation::{exp2_16ths_avx2, exp2_16ths_avx512};
use crate::activation::{
    exp2_16ths_lookup, logistic_lanes, logistic_slice, madd, tanh_generic, PORTABLE_FMA,
};
use crate::net::UNIT_TILE;
use crate::{EvalError, FoldedNet};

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

    /// Whether this kernel fuses multiply-adds (see [`logistic_with`](crate::logistic_with)).
    pub fn fused(self) -> bool {
        match self {
            Kernel::Portable => PORTABLE_FMA,
            Kernel::Avx2 | Kernel::Avx512 => true,
        }
    }

    /// Apply [`tanh`](crate::tanh) to every value in place with this kernel (exposed for tests and
    /// benchmarks; the evaluator itself runs [`logistic_with`](crate::logistic_with)).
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

    /// Apply the evaluator's activation [`logistic_with`](crate::logistic_with) to every value in place with this kernel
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
            _ => logistic_slice::<PORTABLE_FMA>(v, &exp2_16ths_lookup::<32>),
        }
        Ok(())
    }

    /// Evaluate whole rows `x` (row-major, `net.inputs()` per row) into `out` (`net.outputs()` per
    /// row) on the calling thread. The caller has checked the sizes and availability.
    pub(crate) fn rows(self, net: &FoldedNet, x: &[f64], out: &mut [f64]) {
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
                |acc| logistic_lanes::<PORTABLE_FMA, 16>(acc, &exp2_16ths_lookup::<16>),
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
    logistic_slice::<true>(v, &exp2_16ths_avx2::<32>)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn logistic_avx512(v: &mut [f64]) {
    logistic_slice::<true>(v, &exp2_16ths_avx512::<32>)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn rows_avx2(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    // 8 rows = 2 vectors per hidden unit, 4 units: 8 accumulators of the 16 registers
    // (the closures inherit this function's target features; the activation in halves of 16
    // values was measured slower: 2x the instructions)
    rows_generic::<true, 8, 4, 32>(
        net,
        x,
        out,
        |xt, w, off, c, acc| layer1_avx2(xt, w, off, c, acc),
        |acc| logistic_lanes::<true, 32>(acc, &exp2_16ths_avx2::<32>),
        |s, b, acc| layer2_avx2(s, b, acc),
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rows_avx512(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    // 16 rows = 2 vectors per hidden unit, 8 units: 16 accumulators of the 32 registers, enough
    // independent multiply-adds to fill both FMA ports (latency 4); the activation runs on the
    // 128 values in two halves of 64 (8 registers each, so its temporaries stay in registers).
    // The closures inherit this function's target features.
    rows_generic::<true, 16, 8, 128>(
        net,
        x,
        out,
        |xt, w, off, c, acc| layer1_avx512(xt, w, off, c, acc),
        |acc| {
            for half in acc.chunks_exact_mut(64) {
                let half: &mut [f64; 64] = half.try_into().expect("64 values");
                logistic_lanes::<true, 64>(half, &exp2_16ths_avx512::<64>);
            }
        },
        |s, b, acc| layer2_avx512(s, b, acc),
    )
}

/// The evaluator proper, for any number of rows, in tiles of R rows (the innermost, vectorised
/// dimension) and J hidden units (J independent accumulators in registers, each input vector
/// loaded once for J units):
///
/// 1. per block of [`SKIP_BLOCK`] rows, list the inputs that are not zero in every row of the block
///    (the *active* inputs; all of them if A has a non-finite weight) and gather their rows of A;
///    per tile, transpose the active inputs (rows innermost): the tile loop [`for_each_tile`],
///    shared with the f32 kernels;
/// 2. per group of J units: v[j] = fma chain c2[j] + x_i0 a2[i0, j] + x_i1 a2[i1, j] + ... over
///    the active inputs, in order, then the activation [`logistic_with`] on the J x R values;
/// 3. per output k, still in the same group: y += b2[j, k] s[j] for the group's units j inside
///    j0..j1, the range of k's nonzero weights (a member's block of the block-diagonal B of
///    `fold_network`), so y = d2[k] + b2[j0, k] s[j0] + ... is one fma chain over j0..j1 in
///    order, spread over the group loop (its latency hidden behind the next groups' work).
///
/// Skipping an input that is zero in the row changes no bit: fma(0, w, acc) = acc for finite w
/// (unless acc is a signed zero, and the logistic gives the same value for +0 and -0), and a
/// non-zero input (NaN included) is never skipped. Class fractions of narrow GSDs are mostly
/// zero: the shipped model's training rows have 11.3 zero inputs of 25 on average, 8 of them
/// zero in every row (7 classes no training GSD fills and the fines finer than D50/10).
///
/// A short last tile is padded with zero rows whose results are dropped, hidden units are padded
/// to a multiple of J with zero weights whose results are never read: every row takes exactly the
/// same operations whatever R, J, its position, its tile's other rows and the chunking, so the
/// result is the same bits for any thread count and for kernels of the same `FMA`.
#[inline(always)]
fn rows_generic<const FMA: bool, const R: usize, const J: usize, const N: usize>(
    net: &FoldedNet,
    x: &[f64],
    out: &mut [f64],
    layer1: impl Fn(&[[f64; R]], &[f64], usize, &[f64; J], &mut [f64; N]),
    activation: impl Fn(&mut [f64; N]),
    layer2: impl Fn(&[[f64; R]], &[f64], &mut [f64; R]),
) {
    let hp = net.c2.len(); // hidden units padded to a multiple of UNIT_TILE (so of J)
    debug_assert!(N == R * J && UNIT_TILE.is_multiple_of(J) && hp.is_multiple_of(UNIT_TILE));
    for_each_tile::<f64, R, UNIT_TILE>(net, &net.a2, x, out, |xt, aa, y| {
        let pa = xt.len();
        for g in 0..hp / J {
            let cg: &[f64; J] = net.c2[g * J..(g + 1) * J].try_into().expect("J biases");
            // the weights of units g J .. g J + J: columns off..off + J of their UNIT_TILE
            // group, active inputs only
            let (g8, off) = ((g * J) / UNIT_TILE, (g * J) % UNIT_TILE);
            let a8 = &aa[g8 * UNIT_TILE * pa..(g8 + 1) * UNIT_TILE * pa];
            // acc[jj * R + r]: unit g J + jj, row r
            let mut acc = [0.0f64; N];
            layer1(xt, a8, off, cg, &mut acc);
            activation(&mut acc);
            let s: &[[f64; R]] = as_rows::<R, N>(&acc);
            for (k, (yk, &(j0, j1))) in y.iter_mut().zip(&net.ranges).enumerate() {
                let (u0, u1) = (j0.max(g * J), j1.min((g + 1) * J));
                if u0 < u1 {
                    let b = &net.b2[k * hp + u0..k * hp + u1];
                    layer2(&s[u0 - g * J..u1 - g * J], b, yk);
                }
            }
        }
    })
}

/// An element of the kernels' transposed tiles: `f64`, or `f32` (the input rounded).
pub(crate) trait TileElem: Copy + Default {
    fn from_f64(v: f64) -> Self;
}

impl TileElem for f64 {
    #[inline(always)]
    fn from_f64(v: f64) -> f64 {
        v
    }
}

impl TileElem for f32 {
    #[inline(always)]
    fn from_f64(v: f64) -> f32 {
        v as f32
    }
}

/// The tile loop of both evaluators (f64 `rows_generic`, f32 `rows32_generic`): per block of
/// [`SKIP_BLOCK`] rows, the active inputs (not zero in every row of the block; all of them
/// unless `net.skip_zeros`) and their rows of the first-layer `weights` (`hp / UT` groups of
/// `p x UT`, `w[(g * p + i) * UT + jj]`) gathered into `aa[(g * pa + k) * UT + jj]` (pa active
/// inputs, input `act[k]`); per tile of R rows the active inputs transposed into `xt[k][r]` (rows
/// innermost, converted to `E`; a short last tile padded with zero rows) and `y[k]` set to the
/// output bias `d2[k]` for every row; then `tile(xt, aa, y)` accumulates the outputs into `y`,
/// which are scattered into `out` (padding rows dropped).
#[inline(always)]
pub(crate) fn for_each_tile<E: TileElem, const R: usize, const UT: usize>(
    net: &FoldedNet,
    weights: &[E],
    x: &[f64],
    out: &mut [f64],
    mut tile: impl FnMut(&[[E; R]], &[E], &mut [[f64; R]]),
) {
    let (p, m) = (net.inputs, net.outputs);
    let hp = weights.len() / p;
    debug_assert!(hp.is_multiple_of(UT) && SKIP_BLOCK.is_multiple_of(R));
    let n = x.len() / p;
    let mut xt = vec![[E::default(); R]; p]; // xt[k][r] = x[row r of the tile, input act[k]]
    let mut nonzero = vec![false; p];
    // the active inputs of this block and of the block whose weights `aa` holds
    let (mut act, mut prev): (Vec<usize>, Vec<usize>) = (Vec::with_capacity(p), Vec::new());
    let mut aa = vec![E::default(); p * hp];
    let mut y = vec![[0.0f64; R]; m]; // y[k][r]: output k of row r, accumulated over the groups
    for b0 in (0..n).step_by(SKIP_BLOCK) {
        let b1 = n.min(b0 + SKIP_BLOCK);
        act.clear();
        if net.skip_zeros {
            nonzero.iter_mut().for_each(|z| *z = false);
            for row in x[b0 * p..b1 * p].chunks_exact(p) {
                for (z, &v) in nonzero.iter_mut().zip(row) {
                    *z |= v != 0.0; // NaN != 0: kept
                }
            }
            act.extend((0..p).filter(|&i| nonzero[i]));
        } else {
            act.extend(0..p);
        }
        let pa = act.len();
        if act != prev {
            for g in 0..hp / UT {
                for (k, &i) in act.iter().enumerate() {
                    let src = &weights[(g * p + i) * UT..(g * p + i + 1) * UT];
                    aa[(g * pa + k) * UT..(g * pa + k + 1) * UT].copy_from_slice(src);
                }
            }
            prev.clone_from(&act);
        }
        for start in (b0..b1).step_by(R) {
            let rows = R.min(b1 - start);
            let xb = &x[start * p..(start + rows) * p];
            for (col, &i) in xt.iter_mut().zip(&act) {
                for (r, v) in col.iter_mut().enumerate() {
                    *v = if r < rows {
                        E::from_f64(xb[r * p + i])
                    } else {
                        E::default()
                    };
                }
            }
            for (yk, &dk) in y.iter_mut().zip(&net.d2) {
                *yk = [dk; R];
            }
            tile(&xt[..pa], &aa[..pa * hp], &mut y);
            let ob = &mut out[start * m..(start + rows) * m];
            for (k, yk) in y.iter().enumerate() {
                for (r, v) in yk.iter().take(rows).enumerate() {
                    ob[r * m + k] = *v;
                }
            }
        }
    }
}

/// Rows per block whose all-zero inputs the first layer skips (a multiple of every kernel's
/// tile rows): the zero test and the gathering of the active inputs' weights cost about 25 and
/// 3 operations per row at this size, against 160 multiply-adds saved per skipped input.
pub(crate) const SKIP_BLOCK: usize = 512;

/// The J x R values of a tile's unit group as J rows of R (unit jj's values for the R rows).
#[inline(always)]
fn as_rows<const R: usize, const N: usize>(acc: &[f64; N]) -> &[[f64; R]] {
    let (rows, rest) = acc.as_chunks::<R>();
    debug_assert!(rest.is_empty());
    rows
}

/// Layer 1 of one tile, portable: acc[jj R + r] = c[jj] + sum_k xt[k][r] w[k UNIT_TILE + off + jj]
/// over the tile's (active) inputs k (fma chain, inputs in order).
#[inline(always)]
fn layer1_portable<const FMA: bool, const R: usize, const J: usize, const N: usize>(
    xt: &[[f64; R]],
    w: &[f64],
    off: usize,
    c: &[f64; J],
    acc: &mut [f64; N],
) {
    for (a, &cj) in acc.chunks_exact_mut(R).zip(c) {
        a.iter_mut().for_each(|v| *v = cj);
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(UNIT_TILE)) {
        for (a, &wj) in acc.chunks_exact_mut(R).zip(&wi[off..off + J]) {
            for (av, &xv) in a.iter_mut().zip(col) {
                *av = madd::<FMA>(xv, wj, *av);
            }
        }
    }
}

/// Layer 2 of one tile, portable: y[r] += b[j] s[j][r] over the given units (fma chain, units in
/// order).
#[inline(always)]
fn layer2_portable<const FMA: bool, const R: usize>(s: &[[f64; R]], b: &[f64], y: &mut [f64; R]) {
    for (h, &bj) in s.iter().zip(b) {
        for (a, &v) in y.iter_mut().zip(h) {
            *a = madd::<FMA>(bj, v, *a);
        }
    }
}

/// [`layer1_portable`] (fused) for AVX-512: 16 rows in two registers, 8 units = 16 accumulators.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn layer1_avx512(xt: &[[f64; 16]], w: &[f64], off: usize, c: &[f64; 8], acc: &mut [f64; 128]) {
    use std::arch::x86_64::*;
    debug_assert_eq!(off, 0);
    let mut v = [[_mm512_setzero_pd(); 2]; 8];
    for (vj, &cj) in v.iter_mut().zip(c) {
        *vj = [_mm512_set1_pd(cj); 2];
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(8)) {
        // SAFETY: col is 16 f64
        let (x0, x1) = unsafe {
            (
                _mm512_loadu_pd(col.as_ptr()),
                _mm512_loadu_pd(col.as_ptr().add(8)),
            )
        };
        for (vj, &wj) in v.iter_mut().zip(wi) {
            let wv = _mm512_set1_pd(wj);
            vj[0] = _mm512_fmadd_pd(x0, wv, vj[0]);
            vj[1] = _mm512_fmadd_pd(x1, wv, vj[1]);
        }
    }
    for (a, vj) in acc.chunks_exact_mut(16).zip(v) {
        // SAFETY: a is 16 f64
        unsafe {
            _mm512_storeu_pd(a.as_mut_ptr(), vj[0]);
            _mm512_storeu_pd(a.as_mut_ptr().add(8), vj[1]);
        }
    }
}

/// [`layer2_portable`] (fused) for AVX-512, 16 rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn layer2_avx512(s: &[[f64; 16]], b: &[f64], y: &mut [f64; 16]) {
    use std::arch::x86_64::*;
    // SAFETY: y is 16 f64
    let mut acc = unsafe {
        [
            _mm512_loadu_pd(y.as_ptr()),
            _mm512_loadu_pd(y.as_ptr().add(8)),
        ]
    };
    for (h, &bj) in s.iter().zip(b) {
        let bv = _mm512_set1_pd(bj);
        // SAFETY: h is 16 f64
        let (h0, h1) = unsafe {
            (
                _mm512_loadu_pd(h.as_ptr()),
                _mm512_loadu_pd(h.as_ptr().add(8)),
            )
        };
        acc[0] = _mm512_fmadd_pd(bv, h0, acc[0]);
        acc[1] = _mm512_fmadd_pd(bv, h1, acc[1]);
    }
    // SAFETY: y is 16 f64
    unsafe {
        _mm512_storeu_pd(y.as_mut_ptr(), acc[0]);
        _mm512_storeu_pd(y.as_mut_ptr().add(8), acc[1]);
    }
}

/// [`layer1_portable`] (fused) for AVX2: 8 rows in two registers, 4 units = 8 accumulators.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn layer1_avx2(xt: &[[f64; 8]], w: &[f64], off: usize, c: &[f64; 4], acc: &mut [f64; 32]) {
    use std::arch::x86_64::*;
    let mut v = [[_mm256_setzero_pd(); 2]; 4];
    for (vj, &cj) in v.iter_mut().zip(c) {
        *vj = [_mm256_set1_pd(cj); 2];
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(8)) {
        let wi = &wi[off..off + 4];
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

/// [`layer2_portable`] (fused) for AVX2, 8 rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn layer2_avx2(s: &[[f64; 8]], b: &[f64], y: &mut [f64; 8]) {
    use std::arch::x86_64::*;
    // SAFETY: y is 8 f64
    let mut acc = unsafe {
        [
            _mm256_loadu_pd(y.as_ptr()),
            _mm256_loadu_pd(y.as_ptr().add(4)),
        ]
    };
    for (h, &bj) in s.iter().zip(b) {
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
    // SAFETY: y is 8 f64
    unsafe {
        _mm256_storeu_pd(y.as_mut_ptr(), acc[0]);
        _mm256_storeu_pd(y.as_mut_ptr().add(4), acc[1]);
    }
}
