//! The activations, branch-free so that a loop over them vectorises: [`tanh`] (expm1-based, the
//! earlier evaluator's, kept with its accuracy tests) and the network's [`logistic`] /
//! [`logistic_with`] (Cody-Waite exponential with a 16-entry table of 2^(j/16) and a degree-5
//! polynomial, polynomial reciprocal refined by multiply-adds), each in a scalar form and a form
//! on N lanes that the kernels run (with the table lookup of their instruction set:
//! `exp2_16ths_lookup`, `exp2_16ths_avx2`, `exp2_16ths_avx512`); the forms perform the same
//! operations per value and give the same bits.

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
/// This scalar form and the evaluator's blocked form ([`Kernel::tanh_in_place`](crate::Kernel::tanh_in_place)) perform the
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
pub(crate) fn tanh_generic(v: &mut [f64]) {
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

// the network's activation: the logistic function, division-free

/// Largest |v| the logistic's exponential is evaluated at: e^-700 = 1e-304 is still a normal
/// number, and beyond it 1/(1 + e^|v|) is below 1e-304 (the clamp changes the result by less).
const LOGISTIC_V_MAX: f64 = 700.0;
/// e^r = 1 + r P(r) on |r| <= ln2/32 (1 + 1e-4): P of degree 5 interpolating (e^r - 1) / r at the
/// Chebyshev nodes, coefficients of r^0..r^5 rounded to f64 (computed with mpmath at 50 digits;
/// max relative error of 1 + r P(r) with these coefficients 1.4e-17).
const EXPM1_POLY: [f64; 6] = [
    1.000_000_000_000_000_7,
    0.500_000_000_000_000_1,
    0.166_666_666_642_087_24,
    0.041_666_666_663_594_25,
    0.008_333_473_002_881_155,
    0.001_388_906_347_556_763,
];
/// 2^(j/16) for j = 0..15, correctly rounded (mpmath): e^-x = 2^q 2^(j/16) e^r with
/// 16 q + j = round(-16 x / ln2), so that the polynomial only spans |r| <= ln2/32.
pub const EXP2_16THS: [f64; 16] = [
    f64::from_bits(0x3ff0_0000_0000_0000),
    f64::from_bits(0x3ff0_b558_6cf9_890f),
    f64::from_bits(0x3ff1_72b8_3c7d_517b),
    f64::from_bits(0x3ff2_387a_6e75_6238),
    f64::from_bits(0x3ff3_06fe_0a31_b715),
    f64::from_bits(0x3ff3_dea6_4c12_3422),
    f64::from_bits(0x3ff4_bfda_d536_2a27),
    f64::from_bits(0x3ff5_ab07_dd48_5429),
    f64::from_bits(0x3ff6_a09e_667f_3bcd),
    f64::from_bits(0x3ff7_a114_73eb_0187),
    f64::from_bits(0x3ff8_ace5_422a_a0db),
    f64::from_bits(0x3ff9_c491_82a3_f090),
    f64::from_bits(0x3ffa_e89f_995a_d3ad),
    f64::from_bits(0x3ffc_199b_dd85_529c),
    f64::from_bits(0x3ffd_5818_dcfb_a487),
    f64::from_bits(0x3ffe_a4af_a2a4_90da),
];
/// 16 / ln 2 (16 log2 e: an exact scaling of LOG2E).
const LOG2E_16: f64 = 16.0 * LOG2E;
/// ln2 / 16 split as [`LN2_HI`], [`LN2_LO`] (exact scalings): `k * LN2_16_HI` is exact for
/// |k| < 2^21.
const LN2_16_HI: f64 = LN2_HI / 16.0;
const LN2_16_LO: f64 = LN2_LO / 16.0;
/// [`ROUND_MAGIC`] + 1023 * 16: t = -16 x / ln2 + this holds k + 16368 (k = round(-16 x / ln2) in
/// -16158..=0) in its low mantissa bits, a nonnegative integer whose low 4 bits are j = k mod 16
/// (the table index) and whose bits 4..14 are q + 1023 (q = floor(k / 16)), the biased exponent of
/// 2^q: both read off t's bits without integer arithmetic on k.
const ROUND_MAGIC_16: f64 = ROUND_MAGIC + 16_368.0;
/// Keeps bits 52..63 of `t.to_bits() << 48`, i.e. t's bits 4..15 as an exponent field (bit 63, the
/// sign, is t's bit 15: zero, as k + 16368 < 2^14).
const EXP_FIELD_MASK: u64 = 0xfff0_0000_0000_0000;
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
pub(crate) fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Whether the portable kernel fuses multiply-adds: where the compile target has hardware FMA
/// (aarch64 always; x86-64 only when built with `target-feature=+fma`). The x86-64 baseline has
/// none and `f64::mul_add` would be a slow library call there.
pub(crate) const PORTABLE_FMA: bool = cfg!(any(target_arch = "aarch64", target_feature = "fma"));

/// The logistic function 1 / (1 + e^-v), the activation the evaluator runs (the folded network's
/// tanh(t) is 2 logistic(2t) - 1, folded into the weights by [`FoldedNet::new`](crate::FoldedNet::new)).
///
/// Branch-free and without a division, so that a loop over it vectorises into multiply-adds only:
/// with x = min(|v|, 700), f = e^-x = 2^q 2^(j/16) e^r (16 q + j = k = round(-16 x / ln2),
/// Cody-Waite reduction to |r| <= ln2/32, 2^(j/16) from the 16-entry table [`EXP2_16THS`],
/// e^r = 1 + r P(r) with P of degree 5, 2^q built from its exponent bits), g = 1 + f in (1, 2],
/// 1/g from a degree-3 minimax polynomial refined by one Newton and one third-order step
/// (relative error 1.7e-3 -> 2.9e-6 -> 2.5e-17), and logistic(v) = 1/g for v >= 0, f/g for v < 0.
/// (Until 2026-12-21 e^r was a degree-11 polynomial on |r| <= ln2/2: 11 multiply-adds, against
/// 5, a table lookup and one multiply now, for the same accuracy.)
///
/// Accuracy against the logistic computed with `f64::exp` on a dense grid, log grids and random
/// values over all of R (tests/logistic.rs): max absolute error 3.4e-16, 3 ulp of values near 1,
/// relative 1e-15 down to v = -700, fused or not (the network sums these values times its
/// output weights, so an output's error is at most 3.4e-16 times the sum of |B|, plus the
/// rounding of the sums). NaN -> NaN, +inf -> 1, -inf -> e^-700.
///
/// `FMA` chooses fused multiply-adds (the AVX2 and AVX-512 kernels; the same bits on both: the
/// table lookup is exact whichever instruction does it) or separate multiplies and adds (the
/// portable kernel on x86-64): the two differ by rounding only.
#[inline(always)]
pub fn logistic_with<const FMA: bool>(v: f64) -> f64 {
    let mut l = [v];
    logistic_lanes::<FMA, 1>(&mut l, &exp2_16ths_lookup::<1>);
    l[0]
}

/// The table lookup of [`logistic_lanes`], portable: tab[l] = 2^(j/16) with j the low 4 bits of
/// t[l] (see [`ROUND_MAGIC_16`]).
#[inline(always)]
pub(crate) fn exp2_16ths_lookup<const N: usize>(t: &[f64; N], tab: &mut [f64; N]) {
    for (o, t) in tab.iter_mut().zip(t) {
        *o = EXP2_16THS[(t.to_bits() & 15) as usize];
    }
}

/// [`exp2_16ths_lookup`] with AVX-512F: one two-register permute per 8 values (`vpermt2pd` reads
/// the low 4 bits of each index lane), the same values. Only called, inlined, from functions
/// compiled with `avx512f` (the intrinsics then inline too).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn exp2_16ths_avx512<const N: usize>(t: &[f64; N], tab: &mut [f64; N]) {
    use std::arch::x86_64::*;
    // SAFETY: reached only from `#[target_feature(enable = "avx512f")]` functions (rows_avx512,
    // logistic_avx512), which run only where `Kernel::Avx512.is_available()`; every load and
    // store is of 8 f64 inside the arrays (N is a multiple of 8, asserted).
    const { assert!(N.is_multiple_of(8)) };
    unsafe {
        let lo = _mm512_loadu_pd(EXP2_16THS.as_ptr());
        let hi = _mm512_loadu_pd(EXP2_16THS.as_ptr().add(8));
        for (tc, oc) in t.chunks_exact(8).zip(tab.chunks_exact_mut(8)) {
            let idx = _mm512_castpd_si512(_mm512_loadu_pd(tc.as_ptr()));
            _mm512_storeu_pd(oc.as_mut_ptr(), _mm512_permutex2var_pd(lo, idx, hi));
        }
    }
}

/// [`exp2_16ths_lookup`] with AVX2: one gather per 4 values, the same values. Only called,
/// inlined, from functions compiled with `avx2` (the intrinsics then inline too).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn exp2_16ths_avx2<const N: usize>(t: &[f64; N], tab: &mut [f64; N]) {
    use std::arch::x86_64::*;
    const { assert!(N.is_multiple_of(4)) };
    // SAFETY: reached only from `#[target_feature(enable = "avx2,fma")]` functions (rows_avx2,
    // logistic_avx2), which run only where `Kernel::Avx2.is_available()`; the loads and stores
    // are of 4 f64 inside the arrays, and the gathered indices are masked to 0..16.
    unsafe {
        let mask = _mm256_set1_epi64x(15);
        for (tc, oc) in t.chunks_exact(4).zip(tab.chunks_exact_mut(4)) {
            let idx = _mm256_and_si256(_mm256_castpd_si256(_mm256_loadu_pd(tc.as_ptr())), mask);
            let v = _mm256_i64gather_pd::<8>(EXP2_16THS.as_ptr(), idx);
            _mm256_storeu_pd(oc.as_mut_ptr(), v);
        }
    }
}

/// [`logistic_with`] on N values at once, written step by step over the lanes (as
/// `tanh_lanes`): each step is one simple loop over N independent values, which the compiler
/// vectorises; the steps per value are those of the scalar form, so the bits are the same.
/// `lookup` is the table lookup ([`exp2_16ths_lookup`] or a kernel's own, giving the same values).
#[inline(always)]
pub(crate) fn logistic_lanes<const FMA: bool, const N: usize>(
    v: &mut [f64; N],
    lookup: &impl Fn(&[f64; N], &mut [f64; N]),
) {
    // r holds w = -|u| clamped to -700 until it becomes w - k ln2/16
    let (mut t, mut r) = ([0.0f64; N], [0.0f64; N]);
    for ((t, w), &u) in t.iter_mut().zip(r.iter_mut()).zip(v.iter()) {
        // `<` is false for NaN, so NaN passes the clamp and propagates.
        let a = -u.abs();
        *w = if a < -LOGISTIC_V_MAX {
            -LOGISTIC_V_MAX
        } else {
            a
        };
        *t = madd::<FMA>(*w, LOG2E_16, ROUND_MAGIC_16);
    }
    let mut st = [0.0f64; N]; // 2^q 2^(j/16): exact (2^q >= 2^-1010 is normal)
    lookup(&t, &mut st);
    for ((st, r), &t) in st.iter_mut().zip(r.iter_mut()).zip(t.iter()) {
        let w = *r;
        let k = t - ROUND_MAGIC_16; // -16158..=0
        let rr = madd::<FMA>(k, -LN2_16_HI, w);
        *r = madd::<FMA>(k, -LN2_16_LO, rr);
        *st *= f64::from_bits((t.to_bits() << 48) & EXP_FIELD_MASK);
    }
    let mut q = [EXPM1_POLY[5]; N];
    for &cf in EXPM1_POLY[..5].iter().rev() {
        for (q, &r) in q.iter_mut().zip(r.iter()) {
            *q = madd::<FMA>(*q, r, cf);
        }
    }
    let mut g = [0.0f64; N];
    for (((g, q), &r), &st) in g.iter_mut().zip(q.iter_mut()).zip(r.iter()).zip(st.iter()) {
        *q = madd::<FMA>(st, r * *q, st); // f = 2^q 2^(j/16) (1 + r P(r)) = e^-|v| in [1e-304, 1]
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

/// [`logistic_lanes`] over a slice, 32 values at a time (a short tail is padded).
#[inline(always)]
pub(crate) fn logistic_slice<const FMA: bool>(
    v: &mut [f64],
    lookup: &impl Fn(&[f64; 32], &mut [f64; 32]),
) {
    let mut chunks = v.chunks_exact_mut(32);
    for c in &mut chunks {
        let c: &mut [f64; 32] = c.try_into().expect("chunk of 32");
        logistic_lanes::<FMA, 32>(c, lookup);
    }
    let tail = chunks.into_remainder();
    if !tail.is_empty() {
        let mut pad = [0.0f64; 32];
        pad[..tail.len()].copy_from_slice(tail);
        logistic_lanes::<FMA, 32>(&mut pad, lookup);
        let n = tail.len();
        tail.copy_from_slice(&pad[..n]);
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
