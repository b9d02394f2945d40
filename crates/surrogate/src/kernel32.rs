//! The single-precision evaluator ([`Precision::F32`](crate::Precision)): the folded network with
//! its first layer and activation in `f32` (16 lanes per AVX-512 register, 8 per AVX2 one, twice
//! the f64 kernels' lanes), the second layer summed in `f32` over a unit group of 16 and in `f64`
//! across groups, from the `f64` output bias. Inputs arrive as `f64` and are rounded to `f32`
//! tile by tile; outputs are `f64`.
//!
//! Why: in f64 the shipped model needs ≈ 1000 port-0/5 operations per row on AVX-512 (380 FMAs for
//! layer 1, 600 for 160 logistic values), at best 4e6 rows/s per core at 2.0 GHz; in f32 the same
//! work is half the vectors. The accuracy this costs is bounded and tested
//! (tests/evaluator.rs, tests/test_fast_evaluator.py): <= 4.3e-8 in porosity measured, against the
//! model's held-out RMSE of 3.7e-3.
//!
//! The activation [`logistic32`]: u clamped to [-87, 86] (so e^-u stays a normal number and
//! 1 + e^-u finite), e^-u = 2^k e^r with k = round(-u log2 e) (a magic-number rounding whose bits
//! also hold k + 127, the exponent of 2^k), r = -u - k ln2 (one fused multiply-add, |r| <= ln2/2),
//! e^r by a degree-5 polynomial (relative error 1.9e-7 in f32), and the reciprocal of
//! g = 1 + e^-u: `vrcp14ps` and one Newton step on AVX-512 (relative error 2^-28 before rounding),
//! a division elsewhere. So the AVX-512 kernel differs from the AVX2 and portable ones by the
//! rounding of the reciprocal (<= 2 ulp of f32 per hidden value; tested to 1e-6 on the outputs),
//! while each kernel gives the same bits for any thread count, chunking and position of a row
//! (every row takes the same operations; skipping an input that is zero in every row of a block
//! adds exactly nothing, as in f64).

use crate::activation::PORTABLE_FMA;
use crate::kernel::for_each_tile;
use crate::{FoldedNet, Kernel};

/// Hidden units per weight group of the f32 kernels (the AVX-512 kernel's J; AVX2 reads halves).
pub(crate) const UNIT_TILE32: usize = 16;

/// 1.5 * 2^23 + 127: t = fl(MAGIC - u log2 e) is an integer (spacing 1 in [2^23, 2^24)), and its
/// low mantissa bits hold k + 127 in 3..=253 (k = t - MAGIC in -124..=126), the biased exponent
/// of 2^k: `t.to_bits() << 23` is 2^k.
const MAGIC: f32 = 12_582_912.0 + 127.0;
/// Clamp of the pre-activation u: e^-u for u in [-87, 86] lies in [4.4e-38, 6.1e37], normal and
/// finite (no subnormal operands, which cost microcode assists; 1 + e^-u never overflows). The
/// logistic is 1 in f32 beyond u = 17 and below 1.7e-38 beyond u = -87, so the clamp changes no
/// result by more than that.
const U_MIN: f32 = -87.0;
const U_MAX: f32 = 86.0;
const LOG2E: f32 = std::f32::consts::LOG2_E;
const LN2: f32 = std::f32::consts::LN_2;
/// e^r on |r| <= ln2/2: coefficients of r^0..r^5, fitted for minimal maximum relative error
/// (iteratively reweighted least squares at 4000 Chebyshev nodes, 7.5e-8) and rounded to f32;
/// evaluated by Horner's rule in f32 fused multiply-adds the relative error is 1.9e-7.
const EXP_POLY: [f32; 6] = [
    1.000_000_1,
    0.999_999_7,
    0.499_988_9,
    0.166_675_76,
    0.041_915_63,
    0.008_297_619,
];

/// a * b + c in f32, fused when `FMA`.
#[inline(always)]
fn madd32<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// The f32 logistic 1 / (1 + e^-u) as the AVX2 and portable kernels compute it (a division for
/// the reciprocal; `FMA`: fused multiply-adds). NaN -> NaN, +inf -> 1, -inf -> 1.6e-38.
/// Accuracy (tests/logistic.rs, against the f64 logistic): <= 1.2e-7 absolute.
#[inline(always)]
pub fn logistic32_with<const FMA: bool>(u: f32) -> f32 {
    let mut v = [u];
    logistic32_lanes::<FMA, 1>(&mut v);
    v[0]
}

/// [`logistic32_with`] with fused multiply-adds (the AVX2 kernel's bits).
pub fn logistic32(u: f32) -> f32 {
    logistic32_with::<true>(u)
}

/// [`logistic32_with`] on N values, step by step over the lanes (each step a loop the compiler
/// vectorises).
#[inline(always)]
fn logistic32_lanes<const FMA: bool, const N: usize>(v: &mut [f32; N]) {
    let (mut uc, mut k, mut two_k) = ([0.0f32; N], [0.0f32; N], [0.0f32; N]);
    for (((uc, k), two_k), &u) in uc.iter_mut().zip(&mut k).zip(&mut two_k).zip(v.iter()) {
        // `<` and `>` are false for NaN: it passes the clamp and propagates
        let a = if u < U_MIN { U_MIN } else { u };
        *uc = if a > U_MAX { U_MAX } else { a };
        let t = madd32::<FMA>(*uc, -LOG2E, MAGIC);
        *k = t - MAGIC;
        *two_k = f32::from_bits(t.to_bits() << 23);
    }
    let mut r = [0.0f32; N];
    for ((r, &k), &uc) in r.iter_mut().zip(&k).zip(&uc) {
        *r = madd32::<FMA>(-k, LN2, -uc); // -u - k ln2
    }
    let mut p = [EXP_POLY[5]; N];
    for &cf in EXP_POLY[..5].iter().rev() {
        for (p, &r) in p.iter_mut().zip(&r) {
            *p = madd32::<FMA>(*p, r, cf);
        }
    }
    for ((v, &p), &s) in v.iter_mut().zip(&p).zip(&two_k) {
        *v = 1.0 / (p * s + 1.0);
    }
}

/// The f32 logistic on 16 lanes as the AVX-512 kernel computes it: the steps of
/// [`logistic32_lanes`] (`vscalefps` for the exact scaling by 2^k), then `vrcp14ps` and one Newton
/// step in place of the division.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn logistic32_avx512(u: std::arch::x86_64::__m512) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    // SAFETY: only inlined into `#[target_feature(enable = "avx512f")]` functions, which run only
    // where `Kernel::Avx512.is_available()`.
    unsafe {
        let one = _mm512_set1_ps(1.0);
        // max(lo, u) / min(hi, m) return their second operand when either is NaN: NaN passes
        let uc = _mm512_min_ps(
            _mm512_set1_ps(U_MAX),
            _mm512_max_ps(_mm512_set1_ps(U_MIN), u),
        );
        let t = _mm512_fmadd_ps(uc, _mm512_set1_ps(-LOG2E), _mm512_set1_ps(MAGIC));
        let k = _mm512_sub_ps(t, _mm512_set1_ps(MAGIC));
        let r = _mm512_fnmsub_ps(k, _mm512_set1_ps(LN2), uc); // -(k ln2) - u
        let mut p = _mm512_set1_ps(EXP_POLY[5]);
        for &cf in EXP_POLY[..5].iter().rev() {
            p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(cf));
        }
        let g = _mm512_add_ps(_mm512_scalef_ps(p, k), one);
        let y = _mm512_rcp14_ps(g);
        _mm512_fmadd_ps(y, _mm512_fnmadd_ps(g, y, one), y)
    }
}

impl Kernel {
    /// Apply the f32 activation of this kernel to every value in place (for tests: the same bits
    /// as the f32 evaluator computes).
    pub fn logistic32_in_place(self, v: &mut [f32]) -> Result<(), crate::EvalError> {
        if !self.is_available() {
            return Err(crate::EvalError::KernelUnavailable(self));
        }
        match self {
            // SAFETY: available, checked just above.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { logistic32_slice_avx512(v) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => v.iter_mut().for_each(|u| *u = logistic32_with::<true>(*u)),
            _ => v
                .iter_mut()
                .for_each(|u| *u = logistic32_with::<PORTABLE_FMA>(*u)),
        }
        Ok(())
    }

    /// Evaluate whole rows in f32 (see the module doc) on the calling thread; the caller has
    /// checked the sizes and availability.
    pub(crate) fn rows32(self, net: &FoldedNet, x: &[f64], out: &mut [f64]) {
        match self {
            // SAFETY (both arms): callers only pass kernels with `is_available()` true.
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => unsafe { rows32_avx512(net, x, out) },
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => unsafe { rows32_avx2(net, x, out) },
            _ => rows32_generic::<8, 8, 64>(
                net,
                x,
                out,
                |xt, w, off, c, s| {
                    layer1_generic::<PORTABLE_FMA, 8, 8, 64>(xt, w, off, c, s);
                    logistic32_lanes::<PORTABLE_FMA, 64>(s);
                },
                layer2_generic::<PORTABLE_FMA, 8>,
            ),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn logistic32_slice_avx512(v: &mut [f32]) {
    use std::arch::x86_64::*;
    for c in v.chunks_mut(16) {
        let mut pad = [0.0f32; 16];
        pad[..c.len()].copy_from_slice(c);
        // SAFETY: pad is 16 f32
        unsafe {
            _mm512_storeu_ps(
                pad.as_mut_ptr(),
                logistic32_avx512(_mm512_loadu_ps(pad.as_ptr())),
            )
        };
        let n = c.len();
        c.copy_from_slice(&pad[..n]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rows32_avx512(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    // 16 rows in one register per unit, 16 units: 16 accumulators of the 32 registers
    rows32_generic::<16, 16, 256>(
        net,
        x,
        out,
        |xt, w, _off, c, s| group_avx512(xt, w, c, s),
        |s, b| layer2_avx512(s, b),
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn rows32_avx2(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    // 8 rows in one register per unit, 8 units: 8 accumulators of the 16 registers
    rows32_generic::<8, 8, 64>(
        net,
        x,
        out,
        |xt, w, off, c, s| {
            layer1_avx2(xt, w, off, c, s);
            logistic32_lanes::<true, 64>(s);
        },
        layer2_generic::<true, 8>,
    )
}

/// The f32 evaluator for any number of rows, in tiles of R rows x J units, in the tile loop of
/// the f64 kernels ([`for_each_tile`]: per block of `SKIP_BLOCK` rows the active inputs and their
/// weights; per tile the active inputs rounded to f32 and transposed, rows innermost); per group
/// of J units the first layer and the activation (`group`, into s[jj R + r]), then per output k
/// the group's part of its unit range summed in f32 from 0 in unit order (`layer2`) and added to
/// the row's f64 output, which starts at d2[k]. A short last tile is padded with zero rows,
/// hidden units with zero weights: every row takes the same operations wherever it is.
#[inline(always)]
fn rows32_generic<const R: usize, const J: usize, const N: usize>(
    net: &FoldedNet,
    x: &[f64],
    out: &mut [f64],
    group: impl Fn(&[[f32; R]], &[f32], usize, &[f32; J], &mut [f32; N]),
    layer2: impl Fn(&[[f32; R]], &[f32]) -> [f32; R],
) {
    let hp = net.c32.len(); // hidden units padded to a multiple of UNIT_TILE32 (so of J)
    debug_assert!(N == R * J && UNIT_TILE32.is_multiple_of(J) && hp.is_multiple_of(UNIT_TILE32));
    for_each_tile::<f32, R, UNIT_TILE32>(net, &net.a32, x, out, |xt, aa, y| {
        let pa = xt.len();
        for g in 0..hp / J {
            let cg: &[f32; J] = net.c32[g * J..(g + 1) * J].try_into().expect("J biases");
            let (g16, off) = ((g * J) / UNIT_TILE32, (g * J) % UNIT_TILE32);
            let a16 = &aa[g16 * UNIT_TILE32 * pa..(g16 + 1) * UNIT_TILE32 * pa];
            let mut s = [0.0f32; N];
            group(xt, a16, off, cg, &mut s);
            let (s, _) = s.as_chunks::<R>();
            for (k, (yk, &(j0, j1))) in y.iter_mut().zip(&net.ranges).enumerate() {
                let (u0, u1) = (j0.max(g * J), j1.min((g + 1) * J));
                if u0 < u1 {
                    let part = layer2(
                        &s[u0 - g * J..u1 - g * J],
                        &net.b32[k * hp + u0..k * hp + u1],
                    );
                    for (a, &v) in yk.iter_mut().zip(&part) {
                        *a += f64::from(v);
                    }
                }
            }
        }
    })
}

/// Layer 1 of one tile, portable: s[jj R + r] = c[jj] + sum_k xt[k][r] w[k UNIT_TILE32 + off + jj]
/// (fma chain over the active inputs, in order).
#[inline(always)]
fn layer1_generic<const FMA: bool, const R: usize, const J: usize, const N: usize>(
    xt: &[[f32; R]],
    w: &[f32],
    off: usize,
    c: &[f32; J],
    acc: &mut [f32; N],
) {
    for (a, &cj) in acc.chunks_exact_mut(R).zip(c) {
        a.iter_mut().for_each(|v| *v = cj);
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(UNIT_TILE32)) {
        for (a, &wj) in acc.chunks_exact_mut(R).zip(&wi[off..off + J]) {
            for (av, &xv) in a.iter_mut().zip(col) {
                *av = madd32::<FMA>(xv, wj, *av);
            }
        }
    }
}

/// Layer 2's part of one group, portable: sum_j b[j] s[j][r] from 0, units in order.
#[inline(always)]
fn layer2_generic<const FMA: bool, const R: usize>(s: &[[f32; R]], b: &[f32]) -> [f32; R] {
    let mut y = [0.0f32; R];
    for (h, &bj) in s.iter().zip(b) {
        for (a, &v) in y.iter_mut().zip(h) {
            *a = madd32::<FMA>(bj, v, *a);
        }
    }
    y
}

/// Layer 1 and the activation of one AVX-512 tile: 16 rows, 16 units, in registers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn group_avx512(xt: &[[f32; 16]], w: &[f32], c: &[f32; 16], s: &mut [f32; 256]) {
    use std::arch::x86_64::*;
    let mut v = [_mm512_setzero_ps(); 16];
    for (vj, &cj) in v.iter_mut().zip(c) {
        *vj = _mm512_set1_ps(cj);
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(16)) {
        // SAFETY: col is 16 f32
        let xv = unsafe { _mm512_loadu_ps(col.as_ptr()) };
        for (vj, &wj) in v.iter_mut().zip(wi) {
            *vj = _mm512_fmadd_ps(xv, _mm512_set1_ps(wj), *vj);
        }
    }
    for (sj, vj) in s.chunks_exact_mut(16).zip(v) {
        // SAFETY: sj is 16 f32
        unsafe { _mm512_storeu_ps(sj.as_mut_ptr(), logistic32_avx512(vj)) };
    }
}

/// [`layer2_generic`] (fused) for AVX-512, 16 rows.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn layer2_avx512(s: &[[f32; 16]], b: &[f32]) -> [f32; 16] {
    use std::arch::x86_64::*;
    let mut acc = _mm512_setzero_ps();
    for (h, &bj) in s.iter().zip(b) {
        // SAFETY: h is 16 f32
        let hv = unsafe { _mm512_loadu_ps(h.as_ptr()) };
        acc = _mm512_fmadd_ps(_mm512_set1_ps(bj), hv, acc);
    }
    let mut y = [0.0f32; 16];
    // SAFETY: y is 16 f32
    unsafe { _mm512_storeu_ps(y.as_mut_ptr(), acc) };
    y
}

/// [`layer1_generic`] (fused) for AVX2: 8 rows in one register, 8 units = 8 accumulators.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn layer1_avx2(xt: &[[f32; 8]], w: &[f32], off: usize, c: &[f32; 8], acc: &mut [f32; 64]) {
    use std::arch::x86_64::*;
    let mut v = [_mm256_setzero_ps(); 8];
    for (vj, &cj) in v.iter_mut().zip(c) {
        *vj = _mm256_set1_ps(cj);
    }
    for (col, wi) in xt.iter().zip(w.chunks_exact(UNIT_TILE32)) {
        let wi = &wi[off..off + 8];
        // SAFETY: col is 8 f32
        let xv = unsafe { _mm256_loadu_ps(col.as_ptr()) };
        for (vj, &wj) in v.iter_mut().zip(wi) {
            *vj = _mm256_fmadd_ps(xv, _mm256_set1_ps(wj), *vj);
        }
    }
    for (a, vj) in acc.chunks_exact_mut(8).zip(v) {
        // SAFETY: a is 8 f32
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), vj) };
    }
}
