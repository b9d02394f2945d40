//! [`Kernel`]: the instruction set the evaluator runs with, and the evaluator proper: one generic
//! body over tiles of rows and hidden units (`rows_generic`), compiled for the portable target,
//! AVX2 + FMA and AVX-512F (explicit intrinsics for the two layers of the wide kernels), chosen at
//! run time.

use crate::activation::{logistic_lanes, logistic_slice, madd, tanh_generic, PORTABLE_FMA};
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
