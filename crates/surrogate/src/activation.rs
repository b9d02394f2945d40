//! The activations, branch-free so that a loop over them vectorises: [`tanh`] (expm1-based, the
//! earlier evaluator's, kept with its accuracy tests) and the network's [`logistic`] /
//! [`logistic_with`] (Cody-Waite exponential, degree-11 polynomial, polynomial reciprocal refined
//! by multiply-adds), each in a scalar form and a form on N lanes that the kernels run; the two
//! forms perform the same operations per value and give the same bits.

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
pub(crate) fn logistic_lanes<const FMA: bool, const N: usize>(v: &mut [f64; N]) {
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

/// [`logistic_lanes`] over a slice, 32 values at a time (a short tail is padded).
#[inline(always)]
pub(crate) fn logistic_slice<const FMA: bool>(v: &mut [f64]) {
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
