//! Building a [`DomainIndex`]: the principal axes of the standardised training rows (cyclic
//! Jacobi), the rows projected onto the kept axes, split into leaves of at most [`LANES`] rows,
//! stored column-wise with their centres and radii.

use super::{project, DomainIndex, FlagTree, LANES, RANK_TOL};
use crate::EvalError;

/// Eigen-decomposition of a symmetric n x n matrix (row-major) by cyclic Jacobi rotations:
/// returns (eigenvalues, eigenvectors as the columns of an n x n row-major matrix). Small n only
/// (the inputs of a model); deterministic.
fn jacobi_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let total: f64 = a.iter().map(|x| x * x).sum();
    for _sweep in 0..100 {
        let mut off = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                off += a[p * n + q] * a[p * n + q];
            }
        }
        if off <= 1e-32 * total || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for r in 0..n {
                    let (arp, arq) = (a[r * n + p], a[r * n + q]);
                    a[r * n + p] = c * arp - s * arq;
                    a[r * n + q] = s * arp + c * arq;
                }
                for r in 0..n {
                    let (apr, aqr) = (a[p * n + r], a[q * n + r]);
                    a[p * n + r] = c * apr - s * aqr;
                    a[q * n + r] = s * apr + c * aqr;
                }
                for r in 0..n {
                    let (vrp, vrq) = (v[r * n + p], v[r * n + q]);
                    v[r * n + p] = c * vrp - s * vrq;
                    v[r * n + q] = s * vrp + c * vrq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// Split `idx` (rows of the k-column matrix `coords`) recursively at the median of the widest
/// axis until at most LANES rows remain; leaves are appended to `out` in order.
fn split_leaves(idx: &mut [usize], coords: &[f64], k: usize, out: &mut Vec<Vec<usize>>) {
    if idx.len() <= LANES {
        out.push(idx.to_vec());
        return;
    }
    let mut widest = (0, -1.0);
    for j in 0..k {
        let (lo, hi) = idx
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &r| {
                (lo.min(coords[r * k + j]), hi.max(coords[r * k + j]))
            });
        if hi - lo > widest.1 {
            widest = (j, hi - lo);
        }
    }
    let j = widest.0;
    idx.sort_by(|&x, &y| {
        coords[x * k + j]
            .total_cmp(&coords[y * k + j])
            .then(x.cmp(&y))
    });
    // halves rounded to whole leaves keep leaves full (238 rows -> 30 leaves of 8 and one of 6 ...)
    let half = idx.len().div_ceil(2 * LANES) * LANES;
    let half = if half >= idx.len() {
        idx.len() / 2
    } else {
        half
    };
    let (left, right) = idx.split_at_mut(half);
    split_leaves(left, coords, k, out);
    split_leaves(right, coords, k, out);
}

impl DomainIndex {
    /// Build the index. `points`: the n standardised training rows (n x p row-major, n >= 1,
    /// finite); `mean`, `scale`: the standardisation (p each, scale > 0); `lo`, `hi`: the range
    /// test's bounds (raw units, p each); `threshold`: the distance threshold (>= 0).
    /// Errors name the argument (`points`, `mean`, `scale`, `lo`, `hi`, `threshold`).
    pub fn new(
        points: &[f64],
        points_shape: [usize; 2],
        mean: &[f64],
        scale: &[f64],
        lo: &[f64],
        hi: &[f64],
        threshold: f64,
    ) -> Result<Self, EvalError> {
        let [n, p] = points_shape;
        let shape = |arg, m: String| Err(EvalError::Shape { arg, message: m });
        if n == 0 || p == 0 {
            return shape(
                "points",
                format!("needs at least one row and column, got ({n}, {p})"),
            );
        }
        if points.len() != n * p {
            return shape(
                "points",
                format!("{} values do not fill ({n}, {p})", points.len()),
            );
        }
        if points.iter().any(|v| !v.is_finite()) {
            return shape("points", "must be finite".into());
        }
        for (arg, v) in [("mean", mean), ("scale", scale), ("lo", lo), ("hi", hi)] {
            if v.len() != p {
                return shape(
                    arg,
                    format!("expected {p} values (one per input), got {}", v.len()),
                );
            }
        }
        if scale.iter().any(|&s| !(s > 0.0 && s.is_finite())) {
            return shape("scale", "must be finite and > 0".into());
        }
        if threshold.is_nan() || threshold < 0.0 {
            return shape("threshold", format!("must be >= 0, got {threshold}"));
        }
        let mut mu = vec![0.0; p];
        for row in points.chunks_exact(p) {
            for (m, &v) in mu.iter_mut().zip(row) {
                *m += v;
            }
        }
        mu.iter_mut().for_each(|m| *m /= n as f64);
        let mut cov = vec![0.0; p * p];
        for row in points.chunks_exact(p) {
            for a in 0..p {
                for b in 0..p {
                    cov[a * p + b] += (row[a] - mu[a]) * (row[b] - mu[b]);
                }
            }
        }
        let (w, vecs) = jacobi_eigen(cov, p);
        let mut order: Vec<usize> = (0..p).collect();
        order.sort_by(|&x, &y| w[y].total_cmp(&w[x]).then(x.cmp(&y)));
        let wmax = w[order[0]].max(0.0);
        let mut axes: Vec<usize> = order
            .into_iter()
            .filter(|&j| w[j] > RANK_TOL * wmax)
            .collect();
        if axes.is_empty() {
            axes.push(0); // all training rows equal: any axis (the bound is then |a - a0| >= 0)
        }
        let k = axes.len();
        let mut u = vec![0.0; p * k];
        for i in 0..p {
            for (j, &ax) in axes.iter().enumerate() {
                u[i * k + j] = vecs[i * p + ax];
            }
        }
        let mut coords = vec![0.0; n * k];
        for (r, row) in points.chunks_exact(p).enumerate() {
            project(row, &mu, &u, k, &mut coords[r * k..(r + 1) * k]);
        }
        let mut idx: Vec<usize> = (0..n).collect();
        let mut groups = Vec::new();
        split_leaves(&mut idx, &coords, k, &mut groups);
        let leaves = groups.len();
        let ngroups = leaves.div_ceil(LANES);
        let mut leaf_pts = vec![f64::NAN; leaves * k * LANES];
        let mut leaf_idx = vec![usize::MAX; leaves * LANES];
        let mut cen = vec![f64::NAN; ngroups * k * LANES];
        let mut radius = vec![f64::NAN; ngroups * LANES];
        let mut reach: f64 = 0.0;
        for (l, g) in groups.iter().enumerate() {
            let mut c = vec![0.0; k];
            for (lane, &r) in g.iter().enumerate() {
                leaf_idx[l * LANES + lane] = r;
                for j in 0..k {
                    leaf_pts[(l * k + j) * LANES + lane] = coords[r * k + j];
                    c[j] += coords[r * k + j];
                }
            }
            c.iter_mut().for_each(|v| *v /= g.len() as f64);
            let mut rad: f64 = 0.0;
            for &r in g {
                let d2: f64 = (0..k).map(|j| (coords[r * k + j] - c[j]).powi(2)).sum();
                rad = rad.max(d2.sqrt());
                reach = reach.max(
                    (0..k)
                        .map(|j| coords[r * k + j].powi(2))
                        .sum::<f64>()
                        .sqrt(),
                );
            }
            reach = reach.max(c.iter().map(|v| v * v).sum::<f64>().sqrt());
            let (grp, lane) = (l / LANES, l % LANES);
            for j in 0..k {
                cen[(grp * k + j) * LANES + lane] = c[j];
            }
            radius[grp * LANES + lane] = rad * (1.0 + 1e-12);
        }
        let tol: Vec<f64> = lo
            .iter()
            .zip(hi)
            .map(|(l, h)| 1e-9 + 1e-9 * (h - l).abs())
            .collect();
        let lo_tol: Vec<f64> = lo.iter().zip(&tol).map(|(l, t)| l - t).collect();
        let hi_tol: Vec<f64> = hi.iter().zip(&tol).map(|(h, t)| h + t).collect();
        let flag = FlagTree::new(
            points,
            p,
            &lo_tol,
            &hi_tol,
            mean,
            scale,
            threshold,
            (&mu, &u, k),
        );
        Ok(DomainIndex {
            p,
            k,
            n,
            lo_tol,
            hi_tol,
            mean: mean.to_vec(),
            scale: scale.to_vec(),
            threshold,
            points: points.to_vec(),
            mu,
            u,
            leaf_pts,
            leaf_idx,
            cen,
            radius,
            leaves,
            reach,
            flag,
        })
    }
}
