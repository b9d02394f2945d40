//! The per-row search of a [`DomainIndex`] (the method is in the parent module): range test,
//! standardisation, projection, leaf bounds LANES at a time, exact distances of the rows that
//! can still be nearest; one generic body, compiled for the portable target, AVX2 and AVX-512F.

use super::{DomainIndex, SearchStats, LANES, MARGIN};

/// a = U^T (z - mu) with U p x k row-major (the inner loop runs over the k axes, so it vectorises
/// without reassociating any sum: a_j accumulates over i in order).
#[inline(always)]
pub(super) fn project(z: &[f64], mu: &[f64], u: &[f64], k: usize, a: &mut [f64]) {
    a.iter_mut().for_each(|v| *v = 0.0);
    for ((&zi, &mi), ui) in z.iter().zip(mu).zip(u.chunks_exact(k)) {
        let w = zi - mi;
        for (aj, &uij) in a.iter_mut().zip(ui) {
            *aj += w * uij;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn rows_avx2(ix: &DomainIndex, x: &[f64], ir: &mut [bool], dist: &mut [f64]) {
    rows_generic(ix, x, ir, dist, None)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) fn rows_avx512(ix: &DomainIndex, x: &[f64], ir: &mut [bool], dist: &mut [f64]) {
    rows_generic(ix, x, ir, dist, None)
}

/// Exact squared distance sum_i (z_i - t_i)^2, four partial sums (i mod 4) added at the end in a
/// fixed order (a shorter dependency chain than one running sum; the same bits every time).
#[inline(always)]
fn exact_sq(z: &[f64], t: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut zc = z.chunks_exact(4);
    let mut tc = t.chunks_exact(4);
    for (zz, tt) in (&mut zc).zip(&mut tc) {
        for l in 0..4 {
            let d = zz[l] - tt[l];
            acc[l] += d * d;
        }
    }
    for (l, (&zi, &ti)) in zc.remainder().iter().zip(tc.remainder()).enumerate() {
        let d = zi - ti;
        acc[l] += d * d;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Squared subspace distances from `a` to the LANES columns of `block` (k x LANES, column-wise).
#[inline(always)]
fn block_sq(a: &[f64], block: &[f64]) -> [f64; LANES] {
    let mut s = [0.0f64; LANES];
    for (&aj, t) in a.iter().zip(block.chunks_exact(LANES)) {
        let t: &[f64; LANES] = t.try_into().expect("LANES values");
        for lane in 0..LANES {
            let q = aj - t[lane];
            s[lane] += q * q;
        }
    }
    s
}

/// Subspace bounds of the LANES rows of leaf `l`, then the exact distance of those whose bound
/// can still beat `best` (the nearest bound first); returns the exact distances computed.
#[inline(always)]
fn visit_leaf(
    ix: &DomainIndex,
    l: usize,
    z: &[f64],
    a: &[f64],
    margin: f64,
    best: &mut f64,
) -> u64 {
    let (p, k) = (ix.p, ix.k);
    let s = block_sq(a, &ix.leaf_pts[l * k * LANES..(l + 1) * k * LANES]);
    let mut lane0 = 0;
    let mut smin = s[0];
    for (lane, &v) in s.iter().enumerate().skip(1) {
        if v < smin {
            smin = v;
            lane0 = lane;
        }
    }
    // (smin is never NaN for a finite row: padding lanes are NaN but a leaf has >= 1 row)
    if smin > *best + margin {
        return 0;
    }
    let idx = &ix.leaf_idx[l * LANES..(l + 1) * LANES];
    let r = idx[lane0];
    let mut exact = 1;
    let e = exact_sq(z, &ix.points[r * p..(r + 1) * p]);
    if e < *best {
        *best = e;
    }
    for lane in 0..LANES {
        if lane != lane0 && s[lane] <= *best + margin {
            let r = idx[lane];
            let e = exact_sq(z, &ix.points[r * p..(r + 1) * p]);
            exact += 1;
            if e < *best {
                *best = e;
            }
        }
    }
    exact
}

/// The per-row search (module documentation), for rows of `x`.
#[inline(always)]
pub(super) fn rows_generic(
    ix: &DomainIndex,
    x: &[f64],
    in_range: &mut [bool],
    dist: &mut [f64],
    mut stats: Option<&mut SearchStats>,
) {
    let (p, k) = (ix.p, ix.k);
    let ngroups = ix.leaves.div_ceil(LANES);
    let mut z = vec![0.0f64; p];
    let mut a = vec![0.0f64; k];
    let mut lb2 = vec![0.0f64; ngroups * LANES];
    let mut dcs = vec![0.0f64; ngroups * LANES];
    for ((row, ir), d) in x
        .chunks_exact(p)
        .zip(in_range.iter_mut())
        .zip(dist.iter_mut())
    {
        let mut inr = true;
        for ((&m, &lo), &hi) in row.iter().zip(&ix.lo_tol).zip(&ix.hi_tol) {
            inr &= (m >= lo) & (m <= hi);
        }
        *ir = inr;
        let mut finite = true;
        for (zi, ((&m, &mu), &sc)) in z.iter_mut().zip(row.iter().zip(&ix.mean).zip(&ix.scale)) {
            *zi = (m - mu) / sc;
            finite &= m.is_finite();
        }
        if !finite {
            *d = if row.iter().any(|v| v.is_nan()) {
                f64::NAN
            } else {
                f64::INFINITY
            };
            continue;
        }
        project(&z, &ix.mu, &ix.u, k, &mut a);
        let an: f64 = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        let margin = MARGIN * (1.0 + (an + ix.reach) * (an + ix.reach));
        // squared distances to the leaf centres and the leaves' lower bounds, LANES at a time
        for (g, (lbg, dcg)) in lb2
            .chunks_exact_mut(LANES)
            .zip(dcs.chunks_exact_mut(LANES))
            .enumerate()
        {
            let acc = block_sq(&a, &ix.cen[g * k * LANES..(g + 1) * k * LANES]);
            let rad: &[f64; LANES] = ix.radius[g * LANES..(g + 1) * LANES]
                .try_into()
                .expect("LANES values");
            for ((lb, dc), (&s, &r)) in lbg.iter_mut().zip(dcg.iter_mut()).zip(acc.iter().zip(rad))
            {
                let q = s.sqrt() - r;
                let q = if q > 0.0 { q } else { 0.0 };
                *lb = q * q;
                *dc = s;
            }
        }
        let mut first = 0;
        for l in 1..ix.leaves {
            if dcs[l] < dcs[first] {
                first = l;
            }
        }
        let mut best = f64::INFINITY;
        let mut visited = 1u64;
        let mut exact = visit_leaf(ix, first, &z, &a, margin, &mut best);
        for (l, &lb) in lb2.iter().enumerate().take(ix.leaves) {
            if l != first && lb <= best + margin {
                visited += 1;
                exact += visit_leaf(ix, l, &z, &a, margin, &mut best);
            }
        }
        *d = best.sqrt();
        if let Some(st) = stats.as_deref_mut() {
            st.rows += 1;
            st.leaves_visited += visited;
            st.bounds += visited * LANES as u64;
            st.exact += exact;
        }
    }
}
