//! The per-ISA passes of the flag-only search and the entry point per kernel that hands them to
//! the driver ([`flag_rows_impl`]): the range test and standardisation of a row (`prologue_*`),
//! the exact f64 distances of a leaf's LANES rows (`leaf_hit_*`, lane by lane `exact_sq`'s
//! operations in its order on every ISA), the fast first leaf's f32 sums (`leaf32_*`), a row
//! rounded to f32 (`to_f32_*`) and the squared distance to a box (`box_sq_*`), each portable, and
//! for AVX2 and AVX-512 where the vector form pays. The margins that the f32 sums and the box
//! bounds need are in the module documentation of `flag` (`mod.rs`). An entry point and the
//! passes it uses stay in this one module: so they share a codegen unit, and the passes without
//! `#[inline]` are inlined into it as before the split.

use super::{flag_rows_impl, FlagStats, FlagTree};
use crate::domain::{DomainIndex, LANES};

/// The range test and `z = (x - mean) / scale` of one row, one input at a time.
#[inline(always)]
fn prologue_portable<const FAST: bool>(t: &FlagTree, row: &[f64], z: &mut [f64]) -> bool {
    let mut inr = true;
    for ((((zi, &m), (&lo, &hi)), (&mu, &sc)), &inv) in z
        .iter_mut()
        .zip(row)
        .zip(t.lo_tol.iter().zip(&t.hi_tol))
        .zip(t.mean.iter().zip(&t.scale))
        .zip(&t.inv_scale)
    {
        inr &= (m >= lo) & (m <= hi);
        *zi = if FAST { (m - mu) * inv } else { (m - mu) / sc };
    }
    inr
}

/// Whether some lane of a leaf block (p4 x LANES, column-wise) has its squared distance to `z`
/// at most `limit`, lane by lane the operations of `exact_sq`: four partial sums by input index
/// mod 4, added `(s0 + s1) + (s2 + s3)`. In f64 ([`leaf_hit_portable`]) these are the exact
/// distances; in f32 ([`leaf32_portable`], `z` the row rounded to f32) the fast first leaf's sums,
/// whose rounding the margin of its threshold covers.
#[inline(always)]
fn leaf_sums_within<T>(block: &[T], z: &[T], limit: T) -> bool
where
    T: Copy + Default + PartialOrd + std::ops::Add<Output = T> + std::ops::Sub<Output = T>,
    T: std::ops::Mul<Output = T> + std::ops::AddAssign,
{
    let mut acc = [[T::default(); LANES]; 4];
    for (zz, bb) in z.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, (a, t)) in acc.iter_mut().zip(bb.chunks_exact(LANES)).enumerate() {
            for (lane, &tl) in t.iter().enumerate() {
                let d = zz[q] - tl;
                a[lane] += d * d;
            }
        }
    }
    let [a0, a1, a2, a3] = &acc;
    let mut hit = false;
    for (((&s0, &s1), &s2), &s3) in a0.iter().zip(a1).zip(a2).zip(a3) {
        hit |= (s0 + s1) + (s2 + s3) <= limit;
    }
    hit
}

/// The exact squared distances of a leaf's LANES rows: some lane within `e_max`.
#[inline(always)]
fn leaf_hit_portable(block: &[f64], z: &[f64], e_max: f64) -> bool {
    leaf_sums_within(block, z, e_max)
}

/// The fast first leaf's f32 sums of a leaf's LANES rows (`z32`: the row in f32, p4 values
/// used): whether some lane has `s <= thr` (any rounding of the sums: the margin of the fast
/// threshold covers it).
#[inline(always)]
fn leaf32_portable(block: &[f32], z32: &[f32], thr: f32) -> bool {
    leaf_sums_within(block, z32, thr)
}

/// `z` rounded to f32 into `z32` (same length or longer), and `|z|^2` (f64, any order).
#[inline(always)]
fn to_f32_portable(z: &[f64], z32: &mut [f32]) -> f64 {
    let mut ss = 0.0;
    for (o, &v) in z32.iter_mut().zip(z) {
        *o = v as f32;
        ss += v * v;
    }
    ss
}

/// Squared distance from `z` to the box `bx` (least values, then largest, p4 each), and the
/// per-input distances into `off` if given.
#[inline(always)]
fn box_sq_portable(bx: &[f64], z: &[f64], mut off: Option<&mut [f64]>) -> f64 {
    let (lo, hi) = bx.split_at(bx.len() / 2);
    let mut s = 0.0;
    for (i, ((&l, &h), &zi)) in lo.iter().zip(hi).zip(z).enumerate() {
        let q = (l - zi).max(zi - h).max(0.0);
        if let Some(o) = off.as_deref_mut() {
            o[i] = q;
        }
        s += q * q;
    }
    s
}

/// [`flag_rows_impl`] one input at a time (any CPU), with optional counters.
pub(crate) fn flag_rows_generic(
    ix: &DomainIndex,
    x: &[f64],
    ir: &mut [bool],
    ins: &mut [bool],
    stats: Option<&mut FlagStats>,
) {
    flag_rows_impl(
        ix,
        x,
        ir,
        ins,
        stats,
        prologue_portable::<false>,
        prologue_portable::<true>,
        leaf_hit_portable,
        leaf32_portable,
        to_f32_portable,
        box_sq_portable,
        |lb, z, e| lb.query(z, e),
        |lb, qr, cand| lb.scan_portable(qr, cand),
    )
}

/// [`prologue_portable`], 4 inputs a vector (the last one masked), up to p4.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn prologue_avx2<const FAST: bool>(t: &FlagTree, row: &[f64], z: &mut [f64]) -> bool {
    use std::arch::x86_64::*;
    let p = row.len();
    debug_assert!(z.len() >= t.p4 && t.mean.len() >= t.p4);
    let mut ok = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    let step = |i: usize, m: __m256d, ok: &mut __m256d, z: &mut [f64]| {
        // SAFETY: i + 4 <= p4 <= pp, the length of the padded arrays and of z
        unsafe {
            let lo = _mm256_loadu_pd(t.lo_tol.as_ptr().add(i));
            let hi = _mm256_loadu_pd(t.hi_tol.as_ptr().add(i));
            let inr = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(m, lo),
                _mm256_cmp_pd::<_CMP_LE_OQ>(m, hi),
            );
            *ok = _mm256_and_pd(*ok, inr);
            let mu = _mm256_loadu_pd(t.mean.as_ptr().add(i));
            let w = _mm256_sub_pd(m, mu);
            let zi = if FAST {
                _mm256_mul_pd(w, _mm256_loadu_pd(t.inv_scale.as_ptr().add(i)))
            } else {
                _mm256_div_pd(w, _mm256_loadu_pd(t.scale.as_ptr().add(i)))
            };
            _mm256_storeu_pd(z.as_mut_ptr().add(i), zi);
        }
    };
    let full = p / 4 * 4;
    for i in (0..full).step_by(4) {
        // SAFETY: i + 4 <= p
        let m = unsafe { _mm256_loadu_pd(row.as_ptr().add(i)) };
        step(i, m, &mut ok, z);
    }
    if full < p {
        let lanes = _mm256_set_epi64x(3, 2, 1, 0);
        let mask = _mm256_cmpgt_epi64(_mm256_set1_epi64x((p - full) as i64), lanes);
        // SAFETY: the mask loads only lanes full..p, which are in `row`
        let m = unsafe { _mm256_maskload_pd(row.as_ptr().add(full), mask) };
        step(full, m, &mut ok, z);
    }
    _mm256_movemask_pd(ok) == 0xf
}

/// [`leaf_hit_portable`] with each lane pair of rows in one AVX2 register pair.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn leaf_hit_avx2(block: &[f64], z: &[f64], e_max: f64) -> bool {
    use std::arch::x86_64::*;
    let mut acc = [[_mm256_setzero_pd(); 2]; 4];
    for (zz, bb) in z.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, a) in acc.iter_mut().enumerate() {
            let zq = _mm256_set1_pd(zz[q]);
            // SAFETY: bb has 4 LANES = 32 values
            let (t0, t1) = unsafe {
                (
                    _mm256_loadu_pd(bb.as_ptr().add(q * LANES)),
                    _mm256_loadu_pd(bb.as_ptr().add(q * LANES + 4)),
                )
            };
            let (d0, d1) = (_mm256_sub_pd(zq, t0), _mm256_sub_pd(zq, t1));
            a[0] = _mm256_add_pd(a[0], _mm256_mul_pd(d0, d0));
            a[1] = _mm256_add_pd(a[1], _mm256_mul_pd(d1, d1));
        }
    }
    let em = _mm256_set1_pd(e_max);
    let [a0, a1, a2, a3] = acc;
    let mut hit = 0;
    for h in 0..2 {
        let e = _mm256_add_pd(_mm256_add_pd(a0[h], a1[h]), _mm256_add_pd(a2[h], a3[h]));
        hit |= _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(e, em));
    }
    hit != 0
}

/// [`box_sq_portable`], 4 inputs a vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn box_sq_avx2(bx: &[f64], z: &[f64], mut off: Option<&mut [f64]>) -> f64 {
    use std::arch::x86_64::*;
    let p4 = bx.len() / 2;
    debug_assert!(z.len() >= p4 && p4.is_multiple_of(4));
    let mut s = _mm256_setzero_pd();
    for i in (0..p4).step_by(4) {
        // SAFETY: i + 4 <= p4 <= z.len(), bx has 2 p4 values, off (if given) p4
        unsafe {
            let zi = _mm256_loadu_pd(z.as_ptr().add(i));
            let l = _mm256_loadu_pd(bx.as_ptr().add(i));
            let h = _mm256_loadu_pd(bx.as_ptr().add(p4 + i));
            let q = _mm256_max_pd(
                _mm256_max_pd(_mm256_sub_pd(l, zi), _mm256_sub_pd(zi, h)),
                _mm256_setzero_pd(),
            );
            if let Some(o) = off.as_deref_mut() {
                debug_assert!(o.len() >= p4);
                _mm256_storeu_pd(o.as_mut_ptr().add(i), q);
            }
            s = _mm256_add_pd(s, _mm256_mul_pd(q, q));
        }
    }
    let h = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd::<1>(s));
    _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) fn flag_rows_avx2(ix: &DomainIndex, x: &[f64], ir: &mut [bool], ins: &mut [bool]) {
    // (the closures inherit this function's target features)
    flag_rows_impl(
        ix,
        x,
        ir,
        ins,
        None,
        |t, row, z| prologue_avx2::<false>(t, row, z),
        |t, row, z| prologue_avx2::<true>(t, row, z),
        |b, z, e| leaf_hit_avx2(b, z, e),
        leaf32_portable,
        to_f32_portable,
        |bx, z, off| box_sq_avx2(bx, z, off),
        |lb, z, e| lb.query(z, e),
        |lb, qr, cand| lb.scan_portable(qr, cand),
    )
}

/// [`prologue_portable`], 8 inputs a vector (the last one masked), up to pp.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn prologue_avx512<const FAST: bool>(t: &FlagTree, row: &[f64], z: &mut [f64]) -> bool {
    use std::arch::x86_64::*;
    let p = row.len();
    debug_assert!(z.len() >= t.pp && t.mean.len() >= t.pp);
    let mut ok = 0xffu8;
    for i in (0..t.pp).step_by(8) {
        let k: u8 = if i + 8 <= p {
            0xff
        } else {
            ((1u32 << (p - i)) - 1) as u8
        };
        // SAFETY: the mask loads only lanes i.. with i < p, which are in `row` (pp - p < 8);
        // the padded arrays and z have pp values
        unsafe {
            let m = _mm512_maskz_loadu_pd(k, row.as_ptr().add(i));
            let lo = _mm512_loadu_pd(t.lo_tol.as_ptr().add(i));
            let hi = _mm512_loadu_pd(t.hi_tol.as_ptr().add(i));
            ok &= _mm512_cmp_pd_mask::<_CMP_GE_OQ>(m, lo) & _mm512_cmp_pd_mask::<_CMP_LE_OQ>(m, hi);
            let mu = _mm512_loadu_pd(t.mean.as_ptr().add(i));
            let w = _mm512_sub_pd(m, mu);
            let zi = if FAST {
                _mm512_mul_pd(w, _mm512_loadu_pd(t.inv_scale.as_ptr().add(i)))
            } else {
                _mm512_div_pd(w, _mm512_loadu_pd(t.scale.as_ptr().add(i)))
            };
            _mm512_storeu_pd(z.as_mut_ptr().add(i), zi);
        }
    }
    ok == 0xff
}

/// [`leaf_hit_portable`] with the LANES rows in one AVX-512 register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn leaf_hit_avx512(block: &[f64], z: &[f64], e_max: f64) -> bool {
    use std::arch::x86_64::*;
    let mut acc = [_mm512_setzero_pd(); 4];
    for (zz, bb) in z.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, a) in acc.iter_mut().enumerate() {
            // SAFETY: bb has 4 LANES = 32 values
            let t = unsafe { _mm512_loadu_pd(bb.as_ptr().add(q * LANES)) };
            let d = _mm512_sub_pd(_mm512_set1_pd(zz[q]), t);
            *a = _mm512_add_pd(*a, _mm512_mul_pd(d, d));
        }
    }
    let e = _mm512_add_pd(_mm512_add_pd(acc[0], acc[1]), _mm512_add_pd(acc[2], acc[3]));
    _mm512_cmp_pd_mask::<_CMP_LE_OQ>(e, _mm512_set1_pd(e_max)) != 0
}

/// [`leaf32_portable`] with the LANES rows in one 256-bit register and fused multiply-adds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn leaf32_avx512(block: &[f32], z32: &[f32], thr: f32) -> bool {
    use std::arch::x86_64::*;
    let mut acc = [_mm256_setzero_ps(); 4];
    for (zz, bb) in z32.chunks_exact(4).zip(block.chunks_exact(4 * LANES)) {
        for (q, a) in acc.iter_mut().enumerate() {
            // SAFETY: bb has 4 LANES = 32 values
            let t = unsafe { _mm256_loadu_ps(bb.as_ptr().add(q * LANES)) };
            let d = _mm256_sub_ps(_mm256_set1_ps(zz[q]), t);
            *a = _mm256_fmadd_ps(d, d, *a);
        }
    }
    let e = _mm256_add_ps(_mm256_add_ps(acc[0], acc[1]), _mm256_add_ps(acc[2], acc[3]));
    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(e, _mm256_set1_ps(thr))) != 0
}

/// [`to_f32_portable`], 8 inputs a vector.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn to_f32_avx512(z: &[f64], z32: &mut [f32]) -> f64 {
    use std::arch::x86_64::*;
    assert!(z.len().is_multiple_of(8) && z32.len() >= z.len());
    let mut ss = _mm512_setzero_pd();
    for i in (0..z.len()).step_by(8) {
        // SAFETY: i + 8 <= z.len() <= z32.len()
        unsafe {
            let v = _mm512_loadu_pd(z.as_ptr().add(i));
            ss = _mm512_fmadd_pd(v, v, ss);
            _mm256_storeu_ps(z32.as_mut_ptr().add(i), _mm512_cvtpd_ps(v));
        }
    }
    _mm512_reduce_add_pd(ss)
}

/// [`box_sq_portable`], 8 inputs a vector (the last one masked).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn box_sq_avx512(bx: &[f64], z: &[f64], mut off: Option<&mut [f64]>) -> f64 {
    use std::arch::x86_64::*;
    let p4 = bx.len() / 2;
    debug_assert!(z.len() >= p4 && p4.is_multiple_of(4));
    let mut s = _mm512_setzero_pd();
    for i in (0..p4).step_by(8) {
        let k: u8 = if i + 8 <= p4 { 0xff } else { 0x0f };
        // SAFETY: the masks load and store only lanes < p4 (p4 is a multiple of 4) of z, of
        // the halves of bx and of off (if given)
        unsafe {
            let zi = _mm512_maskz_loadu_pd(k, z.as_ptr().add(i));
            let l = _mm512_maskz_loadu_pd(k, bx.as_ptr().add(i));
            let h = _mm512_maskz_loadu_pd(k, bx.as_ptr().add(p4 + i));
            let q = _mm512_max_pd(
                _mm512_max_pd(_mm512_sub_pd(l, zi), _mm512_sub_pd(zi, h)),
                _mm512_setzero_pd(),
            );
            if let Some(o) = off.as_deref_mut() {
                debug_assert!(o.len() >= p4);
                _mm512_mask_storeu_pd(o.as_mut_ptr().add(i), k, q);
            }
            s = _mm512_add_pd(s, _mm512_mul_pd(q, q));
        }
    }
    _mm512_reduce_add_pd(s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(crate) fn flag_rows_avx512(ix: &DomainIndex, x: &[f64], ir: &mut [bool], ins: &mut [bool]) {
    // (the closures inherit this function's target features)
    flag_rows_impl(
        ix,
        x,
        ir,
        ins,
        None,
        |t, row, z| prologue_avx512::<false>(t, row, z),
        |t, row, z| prologue_avx512::<true>(t, row, z),
        |b, z, e| leaf_hit_avx512(b, z, e),
        |b, z, e| leaf32_avx512(b, z, e),
        |z, z32| to_f32_avx512(z, z32),
        |bx, z, off| box_sq_avx512(bx, z, off),
        |lb, z, e| lb.query(z, e),
        |lb, qr, cand| lb.scan_avx512(qr, cand),
    )
}
