//! Lifted principal-axes bounds of the flag-only search (`flag/`): for a row whose first leaf
//! did not settle it, bounds of its exact squared distance `e` to *every* training row, 16 rows a
//! vector in f32, which settle most such rows without a tree search.
//!
//! The lift. With `U` (p x [`QK`]) orthonormal, `w = z - mu`, `a = U^T w` and `r = |w - U a|` (the
//! residual norm), and `b_t`, `rho_t` the same of a training row `t`, the Pythagorean split of
//! `z - t` into the span of `U` and its complement gives
//! `|a - b_t|^2 + (r - rho_t)^2 <= e <= |a - b_t|^2 + (r + rho_t)^2`
//! (reverse and direct triangle inequality in the complement): the squared distance from the lifted
//! row `(a, r)` to the lifted training row `(b_t, rho_t)` is a lower bound, the one to its mirror
//! `(b_t, -rho_t)` an upper bound. `U` spans the first [`QK`] principal axes of the training rows
//! (re-orthonormalised by Gram-Schmidt twice), so that `rho_t` is small: for the shipped model
//! (17 nonzero axes, the first 8 hold 96 % of the variance) the lower bound leaves about one
//! training row of a mixture row outside the threshold to look at, and the upper bound certifies
//! seven in eight mixture rows inside that the first leaf missed (measured on 20000 mixtures).
//!
//! Rigour. The bounds are computed in f32 from `a`, `r` (f64, rounded to f32) and the stored
//! f32 `(b_t, rho_t)`, so they are trusted only with margins: with `D = sqrt(e_max)`, a slack
//! `Δ` on distances and a relative slack `γ` on the f32 sums, a training row is skipped when its
//! lower bound exceeds `(1 + γ)(D + Δ)^2` and the row is certified inside when some upper bound
//! is at most `(D - Δ)^2 (1 - 1e-9) / (1 + γ)`. `γ = 1e-5` is far above the relative rounding of
//! a sum of QK + 1 f32 squares (~(QK + 3) 2^-24 < 1e-6). `Δ = half + 1e-5 (1 + |w| + W + |mu|)`
//! (`W` the largest `|t - mu|`, `half` the half-width of the interval that holds `r` given the
//! rounding of `|w|^2 - |a|^2`) covers, far above their size (each below 1e-6 of the same
//! scale): the f32 rounding of `a`, `r`, `b_t`, `rho_t` (2^-24 relative), the f64 rounding of the
//! projection (p 2^-53 |w|_1) and what it does to `r` (at most the square root of the rounding of
//! `|w|^2 - |a|^2`, which is below 1e3 p 2^-53 |w|^2: under 1e-6 |w| for the p <= 256 inputs the
//! lift takes), the departure of `U` from orthonormality (checked at build below 1e-14
//! entrywise, worth sqrt(2 QK 1e-14) < 1e-6 of the norms), and the difference between the
//! row standardised by a multiplication (`z'`, what the lift is computed from) and the exact `z`
//! (3.1 2^-53 |z|). A row with `|w| > 1e14` (far outside any domain; f32 squares would be
//! meaningless) is not bounded: it takes the exact search. Rows the bounds leave ambiguous get
//! their exact distances (from the exact `z`, computed as `exact_sq` computes them) to the
//! training rows whose lower bound does not exclude them, so the verdict is exact.

/// Principal axes of the lift (padded with zero axes when the training rows span fewer).
pub(super) const QK: usize = 8;

/// Training rows per bound vector (16 f32 = one AVX-512 register).
pub(super) const QL: usize = 16;

/// Values per group of QL training rows: QK coordinates and the residual norm, QL each.
const QG: usize = (QK + 1) * QL;

/// Most training rows the lift takes (their indices are u32; the candidate buffer holds them all).
const MAX_ROWS: usize = 1 << 24;

/// Relative slack of the f32 sums (see the module documentation).
const GAMMA: f64 = 1e-5;

/// Slack on distances per unit of scale (see the module documentation).
const SLACK: f64 = 1e-5;

/// The lifted training rows and the axes.
#[derive(Debug, Clone)]
pub(super) struct LiftBound {
    /// Inputs per row.
    p: usize,
    /// The centre (p values, padded to pp with zeros).
    mu: Vec<f64>,
    /// The axes, pp x QK row-major (zero rows in padding inputs, zero columns past the span).
    ut: Vec<f64>,
    /// Groups of QL lifted training rows: `q[g * QG + j * QL + lane]`, coordinate j < QK or the
    /// residual norm (j = QK); padding lanes are +inf in coordinate 0 (never near any row).
    q: Vec<f32>,
    /// The training row (index into the rows given to `new`) of each lane (u32::MAX: padding).
    rows_of: Vec<u32>,
    /// The groups' boxes in the lift: `boxes[(2 j + s) * gp + g]` the least (s = 0) or largest
    /// (s = 1) coordinate j of group g (+inf for padding groups: never near).
    boxes: Vec<f32>,
    /// Groups rounded up to a multiple of QL (the length of a box column).
    gp: usize,
    /// `1 + W + |mu|` (the row-independent part of the scale of Δ).
    scale: f64,
}

/// The lifted row of a query and its thresholds (see [`LiftBound::query`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Query {
    /// `a` and `r` in f32 (a is QK values, r the last).
    pub(super) q: [f32; QK + 1],
    /// Training rows with a lower bound above this are outside the threshold.
    pub(super) cap_lo: f32,
    /// A training row with an upper bound at or below this is within the threshold.
    pub(super) cap_hi: f32,
}

/// What the bounds say of one row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Verdict {
    /// Some training row is certainly within the threshold.
    Inside,
    /// These many training rows (written to the candidate buffer) may be within the threshold;
    /// all the others are certainly not (0: the row is outside).
    Candidates(usize),
}

impl LiftBound {
    /// The lift of the `nt` training rows `rows` (nt x p row-major), with the centre `mu` and the
    /// principal axes `u` (p x k row-major, in decreasing variance); `None` when the axes cannot
    /// be made orthonormal to 1e-14, for more than 256 inputs (see the module documentation), or
    /// more than MAX_ROWS training rows.
    pub(super) fn new(
        rows: &[f64],
        p: usize,
        pp: usize,
        mu: &[f64],
        u: &[f64],
        k: usize,
    ) -> Option<Self> {
        if p > 256 || rows.len() / p > MAX_ROWS {
            return None;
        }
        let kq = k.min(QK);
        // columns of U, re-orthonormalised (modified Gram-Schmidt, twice)
        let mut cols: Vec<Vec<f64>> = (0..kq)
            .map(|j| (0..p).map(|i| u[i * k + j]).collect())
            .collect();
        for _ in 0..2 {
            for j in 0..kq {
                let (done, rest) = cols.split_at_mut(j);
                let cj = &mut rest[0];
                for cm in done.iter() {
                    let d: f64 = cj.iter().zip(cm).map(|(x, y)| x * y).sum();
                    for (x, y) in cj.iter_mut().zip(cm) {
                        *x -= d * y;
                    }
                }
                let nrm = cols[j].iter().map(|v| v * v).sum::<f64>().sqrt();
                if nrm.is_nan() || nrm <= 0.5 {
                    return None;
                }
                cols[j].iter_mut().for_each(|v| *v /= nrm);
            }
        }
        for j in 0..kq {
            for m in 0..kq {
                let d: f64 = (0..p).map(|i| cols[j][i] * cols[m][i]).sum();
                let want = if j == m { 1.0 } else { 0.0 };
                if (d - want).abs().is_nan() || (d - want).abs() > 1e-14 {
                    return None;
                }
            }
        }
        let mut ut = vec![0.0; pp * QK];
        for (j, c) in cols.iter().enumerate() {
            for i in 0..p {
                ut[i * QK + j] = c[i];
            }
        }
        let nt = rows.len() / p;
        let mut lifted = vec![[0.0f32; QK + 1]; nt];
        let mut wmax: f64 = 0.0;
        for (t, row) in rows.chunks_exact(p).enumerate() {
            let w: Vec<f64> = row.iter().zip(mu).map(|(v, m)| v - m).collect();
            wmax = wmax.max(w.iter().map(|v| v * v).sum::<f64>().sqrt());
            let b: Vec<f64> = cols
                .iter()
                .map(|c| c.iter().zip(&w).map(|(x, y)| x * y).sum())
                .collect();
            let rho = (0..p)
                .map(|i| {
                    let v = w[i] - cols.iter().zip(&b).map(|(c, bj)| c[i] * bj).sum::<f64>();
                    v * v
                })
                .sum::<f64>()
                .sqrt();
            for (j, &bj) in b.iter().enumerate() {
                lifted[t][j] = bj as f32;
            }
            lifted[t][QK] = rho as f32;
        }
        // groups of QL rows near each other in the lift (median splits of the widest
        // coordinate), so that a group's box bound can skip it
        let mut order: Vec<u32> = (0..nt as u32).collect();
        let mut spans = Vec::new();
        split_groups(&mut order, &lifted, 0, &mut spans);
        let groups = spans.len();
        let gp = groups.div_ceil(QL) * QL;
        let mut q = vec![0.0f32; groups * QG];
        let mut rows_of = vec![u32::MAX; groups * QL];
        let mut boxes = vec![f32::INFINITY; 2 * (QK + 1) * gp];
        for (g, &(start, len)) in spans.iter().enumerate() {
            for j in 0..=QK {
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for (lane, &t) in order[start..start + len].iter().enumerate() {
                    let v = lifted[t as usize][j];
                    q[g * QG + j * QL + lane] = v;
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
                boxes[2 * j * gp + g] = lo;
                boxes[(2 * j + 1) * gp + g] = hi;
            }
            rows_of[g * QL..g * QL + len].copy_from_slice(&order[start..start + len]);
            for lane in len..QL {
                q[g * QG + lane] = f32::INFINITY;
            }
        }
        let mut mu_pp = mu.to_vec();
        mu_pp.resize(pp, 0.0);
        let mu_norm = mu.iter().map(|v| v * v).sum::<f64>().sqrt();
        Some(LiftBound {
            p,
            mu: mu_pp,
            ut,
            q,
            rows_of,
            boxes,
            gp,
            scale: 1.0 + wmax + mu_norm,
        })
    }

    /// Groups of QL training rows.
    pub(super) fn groups(&self) -> usize {
        self.q.len() / QG
    }

    /// Squared distances from the lifted row to the boxes of groups `g0..g0 + QL` (the padding
    /// groups get +inf), one coordinate at a time.
    #[inline(always)]
    fn box_bounds(&self, g0: usize, qr: &Query) -> [f32; QL] {
        let mut s = [0.0f32; QL];
        for j in 0..=QK {
            let lo = &self.boxes[2 * j * self.gp + g0..2 * j * self.gp + g0 + QL];
            let hi = &self.boxes[(2 * j + 1) * self.gp + g0..(2 * j + 1) * self.gp + g0 + QL];
            for ((sl, &l), &h) in s.iter_mut().zip(lo).zip(hi) {
                let d = (l - qr.q[j]).max(qr.q[j] - h).max(0.0);
                *sl += d * d;
            }
        }
        s
    }

    /// The lifted row of `z` (a standardised row, pp values, padded with zeros; finite) and its
    /// thresholds for `e_max`; `None` when `|z - mu| > 1e14` (see the module documentation).
    #[inline(always)]
    pub(super) fn query(&self, z: &[f64], e_max: f64) -> Option<Query> {
        let (a, ww) = self.project_portable(z);
        self.query_of(a, ww, e_max)
    }

    /// `a = U^T (z - mu)` and `|z - mu|^2`, one input at a time.
    #[inline(always)]
    fn project_portable(&self, z: &[f64]) -> ([f64; QK], f64) {
        debug_assert!(z.len() == self.mu.len());
        // four accumulators (inputs i mod 4, in registers: the loop takes 4 inputs a step) for
        // a shorter dependency chain, each QK lanes wide (one or two vectors); any order is fine
        // here: the slack covers the rounding. The padding inputs (z = mu = 0, U = 0 rows) add 0.
        let (mut a0, mut a1, mut a2, mut a3) = ([0.0f64; QK], [0.0f64; QK], [0.0; QK], [0.0; QK]);
        let mut ww = [0.0f64; 4];
        let p4 = self.p.div_ceil(4) * 4;
        for ((zc, mc), uc) in z[..p4]
            .chunks_exact(4)
            .zip(self.mu.chunks_exact(4))
            .zip(self.ut.chunks_exact(4 * QK))
        {
            let w: [f64; 4] = std::array::from_fn(|l| zc[l] - mc[l]);
            for l in 0..4 {
                ww[l] += w[l] * w[l];
            }
            let u: &[f64; 4 * QK] = uc.try_into().expect("4 QK values");
            for j in 0..QK {
                a0[j] += w[0] * u[j];
                a1[j] += w[1] * u[QK + j];
                a2[j] += w[2] * u[2 * QK + j];
                a3[j] += w[3] * u[3 * QK + j];
            }
        }
        let a = std::array::from_fn(|j| (a0[j] + a1[j]) + (a2[j] + a3[j]));
        (a, (ww[0] + ww[1]) + (ww[2] + ww[3]))
    }

    /// The query of the projection `a` with `ww = |z - mu|^2`.
    #[inline(always)]
    fn query_of(&self, a: [f64; QK], ww: f64, e_max: f64) -> Option<Query> {
        debug_assert!(e_max >= 0.0);
        if ww.is_nan() || ww > 1e28 {
            return None;
        }
        let mut out = Query {
            q: [0.0; QK + 1],
            cap_lo: 0.0,
            cap_hi: 0.0,
        };
        let mut aa = 0.0;
        for (j, &a) in a.iter().enumerate() {
            aa += a * a;
            out.q[j] = a as f32;
        }
        // r^2 = |w|^2 - |a|^2 within eps (both sums of at most pp squares, |a| <= |w| (1 + 1e-13))
        let r2 = ww - aa;
        let eps = (4.0 * self.mu.len() as f64 + 64.0) * f64::EPSILON * ww;
        let (r_lo, r_hi) = ((r2 - eps).max(0.0).sqrt(), (r2 + eps).max(0.0).sqrt());
        out.q[QK] = (0.5 * (r_lo + r_hi)) as f32;
        let delta = 0.5 * (r_hi - r_lo) * (1.0 + 1e-9) + SLACK * (self.scale + ww.sqrt());
        let d = e_max.sqrt();
        out.cap_lo = ((1.0 + GAMMA) * (d + delta) * (d + delta) * (1.0 + 1e-6)) as f32;
        out.cap_hi = if d > delta {
            ((d - delta) * (d - delta) * (1.0 - 1e-9) / (1.0 + GAMMA) * (1.0 - 1e-6)) as f32
        } else {
            -1.0
        };
        Some(out)
    }

    /// The lower and upper bounds of group `g`'s QL training rows (f32 sums in any rounding: the
    /// slack covers them; tests).
    #[inline(always)]
    pub(super) fn group_bounds(&self, g: usize, qr: &Query) -> ([f32; QL], [f32; QL]) {
        let blk = &self.q[g * QG..(g + 1) * QG];
        let mut s = [0.0f32; QL];
        for (j, col) in blk.chunks_exact(QL).take(QK).enumerate() {
            for (sl, &c) in s.iter_mut().zip(col) {
                let d = qr.q[j] - c;
                *sl += d * d;
            }
        }
        let (mut lo, mut hi) = ([0.0f32; QL], [0.0f32; QL]);
        let rho = &blk[QK * QL..];
        for l in 0..QL {
            let (m, p) = (qr.q[QK] - rho[l], qr.q[QK] + rho[l]);
            lo[l] = s[l] + m * m;
            hi[l] = s[l] + p * p;
        }
        (lo, hi)
    }

    /// The verdict of the bounds for `qr`, one input at a time (any CPU): the candidates
    /// (training row indices) go to `cand` (length at least groups() * QL).
    #[inline(always)]
    pub(super) fn scan_portable(&self, qr: &Query, cand: &mut [u32]) -> Verdict {
        let mut n = 0;
        for g0 in (0..self.gp).step_by(QL) {
            let bb = self.box_bounds(g0, qr);
            for (g, _) in bb
                .iter()
                .enumerate()
                .filter(|&(_, &b)| b <= qr.cap_lo)
                .map(|(i, b)| (g0 + i, b))
            {
                let (lo, hi) = self.group_bounds(g, qr);
                if hi.iter().any(|&h| h <= qr.cap_hi) {
                    return Verdict::Inside;
                }
                for (l, &v) in lo.iter().enumerate() {
                    if v <= qr.cap_lo {
                        cand[n] = self.rows_of[g * QL + l];
                        n += 1;
                    }
                }
            }
        }
        Verdict::Candidates(n)
    }

    /// [`scan_portable`](Self::scan_portable) with a group of QL rows per AVX-512 register
    /// (fused multiply-adds: other roundings, the same verdict — the slack covers both).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    pub(super) fn scan_avx512(&self, qr: &Query, cand: &mut [u32]) -> Verdict {
        use std::arch::x86_64::*;
        let a: [__m512; QK + 1] = std::array::from_fn(|j| _mm512_set1_ps(qr.q[j]));
        let (lo_cap, hi_cap) = (_mm512_set1_ps(qr.cap_lo), _mm512_set1_ps(qr.cap_hi));
        let mut n = 0;
        debug_assert!(cand.len() >= self.groups() * QL);
        for g0 in (0..self.gp).step_by(QL) {
            // SAFETY: each box column has gp values, g0 + QL <= gp
            let mut gm = unsafe {
                let mut s = _mm512_setzero_ps();
                for (j, &aj) in a.iter().enumerate() {
                    let lo = _mm512_loadu_ps(self.boxes.as_ptr().add(2 * j * self.gp + g0));
                    let hi = _mm512_loadu_ps(self.boxes.as_ptr().add((2 * j + 1) * self.gp + g0));
                    let d = _mm512_max_ps(
                        _mm512_max_ps(_mm512_sub_ps(lo, aj), _mm512_sub_ps(aj, hi)),
                        _mm512_setzero_ps(),
                    );
                    s = _mm512_fmadd_ps(d, d, s);
                }
                _mm512_cmp_ps_mask::<_CMP_LE_OQ>(s, lo_cap)
            };
            while gm != 0 {
                let g = g0 + gm.trailing_zeros() as usize;
                gm &= gm - 1;
                // SAFETY: group g has QG values at g * QG
                let (lo, hi) = unsafe {
                    let b = self.q.as_ptr().add(g * QG);
                    let mut s0 = _mm512_setzero_ps();
                    let mut s1 = _mm512_setzero_ps();
                    for j in (0..QK).step_by(2) {
                        let d0 = _mm512_sub_ps(a[j], _mm512_loadu_ps(b.add(j * QL)));
                        let d1 = _mm512_sub_ps(a[j + 1], _mm512_loadu_ps(b.add((j + 1) * QL)));
                        s0 = _mm512_fmadd_ps(d0, d0, s0);
                        s1 = _mm512_fmadd_ps(d1, d1, s1);
                    }
                    let s = _mm512_add_ps(s0, s1);
                    let rho = _mm512_loadu_ps(b.add(QK * QL));
                    let m = _mm512_sub_ps(a[QK], rho);
                    let p = _mm512_add_ps(a[QK], rho);
                    (_mm512_fmadd_ps(m, m, s), _mm512_fmadd_ps(p, p, s))
                };
                if _mm512_cmp_ps_mask::<_CMP_LE_OQ>(hi, hi_cap) != 0 {
                    return Verdict::Inside;
                }
                let mut k = _mm512_cmp_ps_mask::<_CMP_LE_OQ>(lo, lo_cap);
                while k != 0 {
                    cand[n] = self.rows_of[g * QL + k.trailing_zeros() as usize];
                    n += 1;
                    k &= k - 1;
                }
            }
        }
        Verdict::Candidates(n)
    }
}

/// The exact squared distance of the standardised row `z` to the training row `t` (both padded
/// to a multiple of 4 with zeros), the operations of `exact_sq`: four partial sums by input index
/// mod 4, added `(s0 + s1) + (s2 + s3)` (zero padding adds exact zeros).
#[inline(always)]
pub(super) fn exact_padded(z: &[f64], t: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    for (zz, tt) in z.chunks_exact(4).zip(t.chunks_exact(4)) {
        for l in 0..4 {
            let d = zz[l] - tt[l];
            acc[l] += d * d;
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Split `order` (rows of `lifted`) at the median of its widest coordinate, recursively, into
/// spans of at most QL rows (whole groups of QL on the left), appended to `out` as (start, len)
/// from `offset`.
#[allow(clippy::needless_range_loop)] // (j indexes the coordinates of each lifted row)
fn split_groups(
    order: &mut [u32],
    lifted: &[[f32; QK + 1]],
    offset: usize,
    out: &mut Vec<(usize, usize)>,
) {
    if order.len() <= QL {
        out.push((offset, order.len()));
        return;
    }
    let mut widest = (0, -1.0f32);
    for j in 0..=QK {
        let (lo, hi) = order
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &t| {
                let v = lifted[t as usize][j];
                (lo.min(v), hi.max(v))
            });
        if hi - lo > widest.1 {
            widest = (j, hi - lo);
        }
    }
    let j = widest.0;
    order.sort_by(|&x, &y| {
        lifted[x as usize][j]
            .total_cmp(&lifted[y as usize][j])
            .then(x.cmp(&y))
    });
    let half = order.len().div_ceil(2 * QL) * QL;
    let half = if half >= order.len() {
        order.len() / 2
    } else {
        half
    };
    let (l, r) = order.split_at_mut(half);
    split_groups(l, lifted, offset, out);
    split_groups(r, lifted, offset + half, out);
}

#[cfg(test)]
#[path = "../../tests/common/mod.rs"]
mod common;

#[cfg(test)]
mod tests {
    use super::*;

    use super::common::Rng;

    /// n rows of p inputs near a `rank`-dimensional subspace (plus noise of size `noise`, two
    /// constant inputs), their mean, and k random (not orthonormal) axes.
    fn case(rng: &mut Rng, n: usize, p: usize, rank: usize, noise: f64, k: usize) -> [Vec<f64>; 3] {
        // (0 in the two constant inputs: without noise the rows lie in the span of the basis)
        let basis: Vec<f64> = (0..rank * p)
            .map(|q| if q % p < 2 { 0.0 } else { rng.normal() })
            .collect();
        let mut rows = vec![0.0; n * p];
        for r in 0..n {
            for q in 0..rank {
                let w = 2.0 * rng.normal();
                for i in 2..p {
                    rows[r * p + i] += w * basis[q * p + i];
                }
            }
            for i in 2..p {
                rows[r * p + i] += noise * rng.normal();
            }
            rows[r * p] = 0.7;
        }
        let mut mu = vec![0.0; p];
        for row in rows.chunks_exact(p) {
            mu.iter_mut().zip(row).for_each(|(m, v)| *m += v / n as f64);
        }
        // axes: the subspace's basis first (as principal axes would be), then random ones (the
        // lift makes them orthonormal)
        let mut u = vec![0.0; p * k];
        for j in 0..k {
            for i in 0..p {
                u[i * k + j] = if j < rank {
                    basis[j * p + i]
                } else {
                    rng.normal()
                };
            }
        }
        [rows, mu, u]
    }

    fn pad(v: &[f64], len: usize) -> Vec<f64> {
        let mut out = v.to_vec();
        out.resize(len, 0.0);
        out
    }

    /// Every training row's lower and upper bound against its exact squared distance, and the
    /// verdicts of both scans against the exact answer, for rows near, between and far from the
    /// training rows and for thresholds at exact distances (ties) and one below.
    #[test]
    fn lifted_bounds_bound_the_exact_distance_and_verdicts_are_exact() {
        let mut rng = Rng(0x5eed);
        for (n, p, rank, noise, k) in [
            (200, 13, 5, 0.1, 10),
            (70, 9, 3, 0.0, 3),
            (33, 30, 12, 0.3, 17),
        ] {
            let [rows, mu, u] = case(&mut rng, n, p, rank, noise, k);
            let (p4, pp) = (p.div_ceil(4) * 4, p.div_ceil(8) * 8);
            let lb = LiftBound::new(&rows, p, pp, &mu, &u, k).expect("orthonormal axes");
            let rows4: Vec<Vec<f64>> = rows.chunks_exact(p).map(|r| pad(r, p4)).collect();
            let mut cand = vec![0u32; lb.groups() * QL];
            let mut checked = [0usize; 4];
            for q in 0..600 {
                let r = q % n;
                let s = [0.0, 0.05, 0.3, 1.0, 3.0, 20.0][q % 6];
                let z: Vec<f64> = (0..pp)
                    .map(|i| {
                        if i < p {
                            rows[r * p + i] + s * rng.normal()
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let e: Vec<f64> = rows4.iter().map(|t| exact_padded(&z, t)).collect();
                let mut sorted = e.clone();
                sorted.sort_by(f64::total_cmp);
                let tie = sorted[q % sorted.len().min(5)];
                for e_max in [4.0, 0.25, tie, tie.next_down().max(0.0), 0.0] {
                    let qr = lb.query(&z, e_max).expect("a finite row");
                    for g in 0..lb.groups() {
                        let (lo, hi) = lb.group_bounds(g, &qr);
                        for lane in 0..QL {
                            let t = lb.rows_of[g * QL + lane];
                            if t == u32::MAX {
                                assert!(lo[lane] > qr.cap_lo && hi[lane] > qr.cap_hi);
                                continue;
                            }
                            let et = e[t as usize];
                            let (l, h) = (f64::from(lo[lane]), f64::from(hi[lane]));
                            assert!(l <= et * (1.0 + 1e-4) + 1e-4, "lower {l} > e {et}");
                            assert!(h >= et * (1.0 - 1e-4) - 1e-4, "upper {h} < e {et}");
                            if lo[lane] > qr.cap_lo {
                                assert!(et > e_max, "row {t} skipped at e {et} <= {e_max}");
                                checked[0] += 1;
                            }
                            if hi[lane] <= qr.cap_hi {
                                assert!(et <= e_max, "row {t} certified at e {et} > {e_max}");
                                checked[1] += 1;
                            }
                        }
                    }
                    let inside = e.iter().any(|&et| et <= e_max);
                    let mut verdicts = vec![lb.scan_portable(&qr, &mut cand)];
                    let mut cands = vec![cand.clone()];
                    #[cfg(target_arch = "x86_64")]
                    if std::arch::is_x86_feature_detected!("avx512f") {
                        // SAFETY: AVX-512F was just detected
                        verdicts.push(unsafe { lb.scan_avx512(&qr, &mut cand) });
                        cands.push(cand.clone());
                    }
                    for (v, c) in verdicts.iter().zip(&cands) {
                        match *v {
                            Verdict::Inside => {
                                assert!(inside, "certified inside at {e_max}");
                                checked[2] += 1;
                            }
                            Verdict::Candidates(m) => {
                                // every training row within e_max is among the candidates
                                for (t, &et) in e.iter().enumerate() {
                                    if et <= e_max {
                                        assert!(c[..m].contains(&(t as u32)), "row {t} lost");
                                    }
                                }
                                checked[3] += 1;
                            }
                        }
                    }
                }
            }
            assert!(checked.iter().all(|&c| c > 0), "{checked:?}");
        }
    }

    #[test]
    fn rows_far_outside_are_not_bounded() {
        let mut rng = Rng(3);
        let [rows, mu, u] = case(&mut rng, 40, 6, 2, 0.1, 4);
        let lb = LiftBound::new(&rows, 6, 8, &mu, &u, 4).expect("orthonormal axes");
        let mut z = vec![0.0; 8];
        z[3] = 1e15;
        assert!(lb.query(&z, 4.0).is_none());
        z[3] = 1e13;
        assert!(lb.query(&z, 4.0).is_some());
    }
}
