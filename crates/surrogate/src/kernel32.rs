//! The single-precision evaluator ([`Precision::F32`](crate::Precision)): the folded network with
//! its first layer and activation in `f32` (16 lanes per AVX-512 register, 8 per AVX2 one, twice
//! the f64 kernels' lanes), from the `f64` output bias. Inputs arrive as `f64` and are rounded to
//! `f32`; outputs are `f64`. The AVX2 and portable kernels hold 8 rows per register (a tile of
//! rows x 8 units, inputs transposed per tile) and sum the second layer in `f32` over a unit
//! group of 16 and in `f64` across groups; the AVX-512 kernel holds 16 hidden units per register
//! (no transposition: a row's inputs are broadcast) and sums each output in `f32` over all its
//! units, see `rows32_avx512`. Profiled on the shipped model (perf, one core, 4000 rows), the
//! earlier AVX-512 tiles of 16 rows x 16 units spent about a third of their time on the
//! transposition (scalar conversions and stores) and the per-block zero scan rather than on
//! multiply-adds; the units-in-lanes kernel brings 105-140 ns per row to about 70.
//!
//! Why: in f64 the shipped model needs ≈ 1000 port-0/5 operations per row on AVX-512 (380 FMAs for
//! layer 1, 600 for 160 logistic values), at best 4e6 rows/s per core at 2.0 GHz; in f32 the same
//! work is half the vectors. The accuracy this costs is bounded and tested
//! (tests/evaluator.rs, tests/test_fast_evaluator.py): <= 3.3e-8 in porosity measured, against the
//! model's held-out RMSE of 3.7e-3.
//!
//! The activation [`logistic32`]: u clamped to [-87, 86] (so e^-u stays a normal number and
//! 1 + e^-u finite), e^-u = 2^k e^r with k = round(-u log2 e) (a magic-number rounding whose bits
//! also hold k + 127, the exponent of 2^k), r = -u - k ln2 (one fused multiply-add, |r| <= ln2/2),
//! e^r by a degree-5 polynomial (relative error 1.9e-7 in f32), and the reciprocal of
//! g = 1 + e^-u: `vrcp14ps` and one Newton step on AVX-512 (relative error 2^-28 before rounding),
//! a division elsewhere. So the AVX-512 kernel differs from the AVX2 and portable ones by the
//! rounding of the reciprocal (<= 2 ulp of f32 per hidden value) and of its output sums (another
//! order; tested to 1e-5 on the outputs),
//! while each kernel gives the same bits for any thread count, chunking and position of a row
//! (every row takes the same operations; skipping an input that is zero in every row of a block
//! adds exactly nothing, as in f64).
//!
//! Size (~620 lines, over the package's ~600): one job, the f32 evaluator, whose activation
//! (`logistic32*` and its constants, ~180 lines) is its own and not a job beside it: no other
//! evaluator uses it (the public `logistic32` forms are for the tests), the kernels inline its lane
//! forms and share `madd32`, the safety of `logistic32_avx512` rests on its being inlined only into
//! this file's `avx512f` functions, and the accuracy argument above (the reciprocal's rounding)
//! spans both.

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

/// [`logistic32_avx512`] on N registers, step by step across them (N independent chains in flight:
/// the steps of one chain depend on each other); the same bits per register.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn logistic32_avx512_n<const N: usize>(
    u: [std::arch::x86_64::__m512; N],
) -> [std::arch::x86_64::__m512; N] {
    use std::arch::x86_64::*;
    // SAFETY: as logistic32_avx512
    unsafe {
        let one = _mm512_set1_ps(1.0);
        let uc = u.map(|u| {
            _mm512_min_ps(
                _mm512_set1_ps(U_MAX),
                _mm512_max_ps(_mm512_set1_ps(U_MIN), u),
            )
        });
        let t = uc.map(|uc| _mm512_fmadd_ps(uc, _mm512_set1_ps(-LOG2E), _mm512_set1_ps(MAGIC)));
        let k = t.map(|t| _mm512_sub_ps(t, _mm512_set1_ps(MAGIC)));
        let r: [__m512; N] =
            std::array::from_fn(|i| _mm512_fnmsub_ps(k[i], _mm512_set1_ps(LN2), uc[i]));
        let mut p = [_mm512_set1_ps(EXP_POLY[5]); N];
        for &cf in EXP_POLY[..5].iter().rev() {
            for (p, &r) in p.iter_mut().zip(&r) {
                *p = _mm512_fmadd_ps(*p, r, _mm512_set1_ps(cf));
            }
        }
        let g: [__m512; N] =
            std::array::from_fn(|i| _mm512_add_ps(_mm512_scalef_ps(p[i], k[i]), one));
        let y = g.map(|g| _mm512_rcp14_ps(g));
        std::array::from_fn(|i| _mm512_fmadd_ps(y[i], _mm512_fnmadd_ps(g[i], y[i], one), y[i]))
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

/// Rows of one layer-2 tile of the AVX-512 kernel (lanes of the reduced outputs).
#[cfg(target_arch = "x86_64")]
const TILE32: usize = 16;
/// Rows per register block of the AVX-512 first layer (8 rows x up to 3 unit vectors = 24
/// accumulators of the 32 registers).
#[cfg(target_arch = "x86_64")]
const BLOCK32: usize = 8;
/// Inputs per row whose zero test is a bit mask (more inputs: none is skipped).
#[cfg(target_arch = "x86_64")]
const MASK_INPUTS: usize = 64;

/// The f32 evaluator on AVX-512 with the hidden units in the lanes: per row the inputs are
/// rounded to f32 (8 per `vcvtpd2ps`, no transposition), and per block of [`BLOCK32`] rows each
/// input that is nonzero in some row of the block is broadcast and multiplied into the row's
/// unit vectors (16 units per register, up to 3 registers per row in one pass over the inputs:
/// 24 accumulators, each weight vector loaded once per block), from the bias c, inputs in
/// order; the activation is applied to whole unit vectors. Layer 2 per tile of [`TILE32`] rows
/// and output k: per row the products b_kj h_j over the output's unit range (a lane mask: units
/// outside it are exactly 0 whatever h is) summed over the unit vectors in f32, then the 16 lanes
/// of every row reduced by one fixed tree (lanes l and l + 8, then l + 4, l + 2, l + 1: the
/// same order for every row, wherever it sits in the tile), 16 rows at once by shuffles; the
/// f32 sum is added to the f64 bias d2[k].
///
/// The first layer gives the same bits as the tile kernels (the same fused multiply-adds in
/// the same order; a skipped zero input adds exactly nothing); layer 2 sums in another order
/// than [`layer2_generic`], so AVX-512 differs from AVX2 by f32 rounding (tested).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn rows32_avx512(net: &FoldedNet, x: &[f64], out: &mut [f64]) {
    use std::arch::x86_64::*;
    let (p, m) = (net.inputs, net.outputs);
    let hp = net.c32.len();
    let groups = hp / UNIT_TILE32;
    let n = x.len() / p;
    let pr = p.div_ceil(UNIT_TILE32) * UNIT_TILE32; // f32 per row of the converted tile
    let mut xr = vec![0.0f32; TILE32 * pr];
    let mut h = vec![_mm512_setzero_ps(); TILE32 * groups]; // h[r * groups + g]
                                                            // per output k: the unit vectors ga..gb its range touches, and from l2_off[k] on their
                                                            // weights and lane masks (units outside the range masked off)
    let mut l2 = Vec::with_capacity(m);
    let (mut l2_b, mut l2_mask) = (Vec::new(), Vec::new());
    for (k, &(j0, j1)) in net.ranges.iter().enumerate() {
        let (ga, gb) = (j0 / UNIT_TILE32, j1.div_ceil(UNIT_TILE32));
        l2.push((ga, gb, l2_b.len()));
        for g in ga..gb {
            let mut mask: __mmask16 = 0;
            for l in 0..UNIT_TILE32 {
                let j = g * UNIT_TILE32 + l;
                if j >= j0 && j < j1 {
                    mask |= 1 << l;
                }
            }
            // SAFETY: 16 f32 of b32 (hp is a multiple of 16, g < hp / 16)
            l2_b.push(unsafe { _mm512_loadu_ps(net.b32.as_ptr().add(k * hp + g * 16)) });
            l2_mask.push(mask);
        }
    }
    let all_inputs: u64 = if p >= 64 { u64::MAX } else { (1u64 << p) - 1 };
    let skip = net.skip_zeros && p <= MASK_INPUTS;
    for t0 in (0..n).step_by(TILE32) {
        let rows = TILE32.min(n - t0);
        // inputs rounded to f32, row by row (the rows past the end of a short last tile are 0)
        if rows < TILE32 {
            xr[rows * pr..].iter_mut().for_each(|v| *v = 0.0);
        }
        let mut nz = [0u64; TILE32 / BLOCK32];
        for r in 0..rows {
            let src = &x[(t0 + r) * p..(t0 + r + 1) * p];
            let dst = &mut xr[r * pr..(r + 1) * pr];
            let bits = match p.div_ceil(8) {
                1 => convert_row_avx512::<1>(src, dst, skip),
                2 => convert_row_avx512::<2>(src, dst, skip),
                3 => convert_row_avx512::<3>(src, dst, skip),
                4 => convert_row_avx512::<4>(src, dst, skip),
                5 => convert_row_avx512::<5>(src, dst, skip),
                6 => convert_row_avx512::<6>(src, dst, skip),
                7 => convert_row_avx512::<7>(src, dst, skip),
                8 => convert_row_avx512::<8>(src, dst, skip),
                _ => {
                    for (d, &v) in dst.iter_mut().zip(src) {
                        *d = v as f32;
                    }
                    all_inputs
                }
            };
            nz[r / BLOCK32] |= if skip { bits } else { all_inputs };
        }
        for (blk, &mask) in nz.iter().enumerate() {
            if blk * BLOCK32 >= rows {
                break;
            }
            let xb = &xr[blk * BLOCK32 * pr..(blk + 1) * BLOCK32 * pr];
            let hb = &mut h[blk * BLOCK32 * groups..(blk + 1) * BLOCK32 * groups];
            let mut g0 = 0;
            while g0 < groups {
                let gn = (groups - g0).min(3);
                match gn {
                    3 => layer1_block_avx512::<3>(net, xb, pr, mask, p, g0, groups, hb),
                    2 => layer1_block_avx512::<2>(net, xb, pr, mask, p, g0, groups, hb),
                    _ => layer1_block_avx512::<1>(net, xb, pr, mask, p, g0, groups, hb),
                }
                g0 += gn;
            }
        }
        for (k, &(ga, gb, off)) in l2.iter().enumerate() {
            let mut v = [_mm512_setzero_ps(); TILE32];
            let (bk, mk) = (&l2_b[off..off + gb - ga], &l2_mask[off..off + gb - ga]);
            for (r, vr) in v.iter_mut().enumerate() {
                let hr = &h[r * groups + ga..r * groups + gb];
                let mut acc = _mm512_maskz_mul_ps(mk[0], hr[0], bk[0]);
                for ((&hv, &bv), &mv) in hr.iter().zip(bk).zip(mk).skip(1) {
                    acc = _mm512_mask3_fmadd_ps(hv, bv, acc, mv);
                }
                *vr = acc;
            }
            let t = reduce16_avx512(&v);
            let d = _mm512_set1_pd(net.d2[k]);
            let lo = _mm512_add_pd(d, _mm512_cvtps_pd(_mm512_castps512_ps256(t)));
            let hi = _mm512_add_pd(
                d,
                _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(
                    _mm512_castps_pd(t),
                ))),
            );
            let mut y = [0.0f64; TILE32];
            // SAFETY: y is 16 f64
            unsafe {
                _mm512_storeu_pd(y.as_mut_ptr(), lo);
                _mm512_storeu_pd(y.as_mut_ptr().add(8), hi);
            }
            for (r, &v) in y.iter().take(rows).enumerate() {
                out[(t0 + r) * m + k] = v;
            }
        }
    }
}

/// One row's `NC * 8 >= p` inputs rounded to f32 into `dst` (8 per `vcvtpd2ps`, the last
/// register masked to the row), and (when `skip`) the bit mask of its nonzero inputs (NaN counts
/// as nonzero; -0 as zero).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn convert_row_avx512<const NC: usize>(src: &[f64], dst: &mut [f32], skip: bool) -> u64 {
    use std::arch::x86_64::*;
    let p = src.len();
    debug_assert!(p.div_ceil(8) == NC && dst.len() >= NC * 8);
    let mut bits = 0u64;
    for c8 in 0..NC {
        let k: __mmask8 = if c8 + 1 < NC {
            0xff
        } else {
            ((1u32 << (p - 8 * c8)) - 1) as __mmask8
        };
        // SAFETY: the mask reads inputs 8 c8.. < p of the row; 8 f32 fit in dst (NC 8 <= pr)
        unsafe {
            let v = _mm512_maskz_loadu_pd(k, src.as_ptr().add(8 * c8));
            _mm256_storeu_ps(dst.as_mut_ptr().add(8 * c8), _mm512_cvtpd_ps(v));
            if skip {
                let nzk = _mm512_mask_cmp_pd_mask::<_CMP_NEQ_UQ>(k, v, _mm512_setzero_pd());
                bits |= u64::from(nzk) << (8 * c8);
            }
        }
    }
    bits
}

/// Layer 1 and the activation of one block of [`BLOCK32`] rows (`xb`: their f32 inputs, `pr`
/// per row) for the unit vectors g0..g0 + G: acc = c, then for each input i set in `mask` (in
/// order) acc += x_i a_i by fused multiply-adds; h[r * groups + g] = logistic(acc).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
fn layer1_block_avx512<const G: usize>(
    net: &FoldedNet,
    xb: &[f32],
    pr: usize,
    mask: u64,
    p: usize,
    g0: usize,
    groups: usize,
    h: &mut [std::arch::x86_64::__m512],
) {
    use std::arch::x86_64::*;
    debug_assert!(xb.len() == BLOCK32 * pr && h.len() == BLOCK32 * groups);
    // SAFETY (loads): c32 and a32 hold `groups` vectors of 16 per bias / input row
    let c: [__m512; G] =
        std::array::from_fn(|g| unsafe { _mm512_loadu_ps(net.c32.as_ptr().add((g0 + g) * 16)) });
    let mut acc = [c; BLOCK32];
    // raw pointers, no bounds checks: a panic path in the loop would keep the accumulators in
    // memory (stored after every multiply-add)
    let (a, xp) = (net.a32.as_ptr(), xb.as_ptr());
    // SAFETY: i < p, so a32[((g0 + g) p + i) 16 ..+16] (g0 + g < groups) and xb[r pr + i]
    // (r < BLOCK32, i < p <= pr) are in bounds
    let step = |acc: &mut [[__m512; G]; BLOCK32], i: usize| unsafe {
        let w: [__m512; G] =
            std::array::from_fn(|g| _mm512_loadu_ps(a.add(((g0 + g) * p + i) * 16)));
        for (r, ar) in acc.iter_mut().enumerate() {
            let xv = _mm512_set1_ps(*xp.add(r * pr + i));
            for (av, &wv) in ar.iter_mut().zip(&w) {
                *av = _mm512_fmadd_ps(xv, wv, *av);
            }
        }
    };
    if p <= MASK_INPUTS {
        let mut bits = mask;
        while bits != 0 {
            step(&mut acc, bits.trailing_zeros() as usize);
            bits &= bits - 1;
        }
    } else {
        for i in 0..p {
            step(&mut acc, i);
        }
    }
    for (r, ar) in acc.iter().enumerate() {
        for (g, av) in logistic32_avx512_n(*ar).into_iter().enumerate() {
            h[r * groups + g0 + g] = av;
        }
    }
}

/// The 16 lanes of each of 16 vectors summed into lane r of one vector (v[r] -> lane r), by a
/// fixed tree: lanes l + l ^ 8 first (l < 8), then the partials of lanes l, l + 4, then l + 2,
/// then l + 1 — the same pairing for every vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn reduce16_avx512(v: &[std::arch::x86_64::__m512; 16]) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    // level 1: w[a] lanes 0-7 = v[2a] l + (l + 8), lanes 8-15 = v[2a + 1] likewise
    let w: [__m512; 8] = std::array::from_fn(|a| {
        let (x, y) = (v[2 * a], v[2 * a + 1]);
        _mm512_add_ps(
            _mm512_shuffle_f32x4::<0x44>(x, y),
            _mm512_shuffle_f32x4::<0xEE>(x, y),
        )
    });
    // level 2: z[b] 128-bit block q = row 4b + q, 4 partials (pairs l, l + 4 of the 8)
    let z: [__m512; 4] = std::array::from_fn(|b| {
        let (x, y) = (w[2 * b], w[2 * b + 1]);
        _mm512_add_ps(
            _mm512_shuffle_f32x4::<0x88>(x, y),
            _mm512_shuffle_f32x4::<0xDD>(x, y),
        )
    });
    // level 3: s[c] block q = [row 8c + q: 2 partials, row 8c + 4 + q: 2 partials]
    let s: [__m512; 2] = std::array::from_fn(|c| {
        let (x, y) = (z[2 * c], z[2 * c + 1]);
        _mm512_add_ps(
            _mm512_shuffle_ps::<0x44>(x, y),
            _mm512_shuffle_ps::<0xEE>(x, y),
        )
    });
    // level 4: block q = [row q, row 4 + q, row 8 + q, row 12 + q]
    let t = _mm512_add_ps(
        _mm512_shuffle_ps::<0x88>(s[0], s[1]),
        _mm512_shuffle_ps::<0xDD>(s[0], s[1]),
    );
    // lane 4q + u holds row q + 4u: gather lane r = row r
    let idx = _mm512_setr_epi32(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15);
    _mm512_permutexvar_ps(idx, t)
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
