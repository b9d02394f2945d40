//! The pruned nearest-training-row search of `DomainIndex` against brute force, its independence
//! of threads, kernels and chunking (bitwise), and the one-pass input checks against a naive
//! reading of their rules.
use gravelbed_surrogate::{check_inputs, check_inputs_with, DomainIndex, InputProblem, Kernel};

mod common;
use common::Rng;

/// n training rows of p inputs on a few clusters in a `rank`-dimensional subspace (plus two
/// constant inputs, like the shipped model's empty classes), and the index over them.
fn domain(rng: &mut Rng, n: usize, p: usize, rank: usize) -> (Vec<f64>, DomainIndex) {
    let basis: Vec<f64> = (0..rank * p).map(|_| rng.normal()).collect();
    let centres: Vec<f64> = (0..4 * rank).map(|_| 3.0 * rng.normal()).collect();
    let mut pts = vec![0.0; n * p];
    for r in 0..n {
        let c = r % 4;
        for q in 0..rank {
            let w = centres[c * rank + q] + rng.normal();
            for i in 2..p {
                pts[r * p + i] += w * basis[q * p + i];
            }
        }
    }
    let ones = vec![1.0; p];
    let zeros = vec![0.0; p];
    let ix = DomainIndex::new(
        &pts,
        [n, p],
        &zeros,
        &ones,
        &vec![-1e9; p],
        &vec![1e9; p],
        2.0,
    )
    .expect("valid domain");
    (pts, ix)
}

fn brute(pts: &[f64], p: usize, z: &[f64]) -> f64 {
    pts.chunks_exact(p)
        .map(|t| t.iter().zip(z).map(|(a, b)| (a - b) * (a - b)).sum::<f64>())
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

#[test]
fn pruned_search_finds_the_brute_force_nearest_distance() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for (n, p, rank) in [
        (1, 3, 1),
        (7, 5, 2),
        (238, 18, 9),
        (300, 12, 3),
        (500, 18, 18),
    ] {
        let (pts, ix) = domain(&mut rng, n, p, rank);
        assert!(ix.dims() <= rank.max(1), "dims {} rank {rank}", ix.dims());
        // queries: training rows, points near them, far points
        let mut x = Vec::new();
        for q in 0..600 {
            let r = q % n;
            let s = [0.0, 0.3, 3.0, 30.0][q % 4];
            x.extend(pts[r * p..(r + 1) * p].iter().map(|v| v + s * rng.normal()));
        }
        let got = ix.check(&x).expect("check").distance;
        let (d, st) = ix.search_stats(&x).expect("stats");
        for (q, z) in x.chunks_exact(p).enumerate() {
            let want = brute(&pts, p, z);
            assert!(
                (got[q] - want).abs() <= 1e-12 * want.max(1.0),
                "n {n} p {p} row {q}: {} vs {want}",
                got[q]
            );
            assert_eq!(got[q].to_bits(), d[q].to_bits());
        }
        if n >= 238 && rank < p {
            assert!(
                (st.bounds as f64) < 0.6 * (n as f64) * (st.rows as f64),
                "{st:?}"
            );
        }
    }
}

#[test]
fn same_bits_for_every_thread_count_kernel_and_chunking() {
    let mut rng = Rng(42);
    let (pts, ix) = domain(&mut rng, 238, 18, 9);
    let mut x: Vec<f64> = (0..5000 * 18)
        .map(|i| pts[i % pts.len()] + rng.normal())
        .collect();
    x[7 * 18 + 3] = f64::NAN;
    x[9 * 18] = f64::INFINITY;
    let reference = ix
        .check_with(Kernel::Portable, false, &x)
        .expect("portable");
    assert!(reference.distance[7].is_nan() && reference.distance[9] == f64::INFINITY);
    let bits = |v: &[f64]| v.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
    for threads in [1, 2, 3, 8] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        for kernel in Kernel::available() {
            let got = pool
                .install(|| ix.check_with(kernel, true, &x))
                .expect("check");
            assert_eq!(
                bits(&got.distance),
                bits(&reference.distance),
                "{threads} {kernel:?}"
            );
            assert_eq!(got.inside, reference.inside);
        }
    }
    let one = ix.check(&x[1234 * 18..1235 * 18]).expect("one row");
    assert_eq!(
        one.distance[0].to_bits(),
        reference.distance[1234].to_bits()
    );
}

#[test]
fn input_checks_report_the_first_problem_in_reference_order() {
    let p = 4;
    let frac = [1usize, 2, 3];
    let n = 20_000;
    let mut x = vec![0.0; n * p];
    for r in 0..n {
        x[r * p..(r + 1) * p].copy_from_slice(&[r as f64, 0.2, 0.3, 0.5]);
    }
    let ok = check_inputs(&x, p, &frac, 1e-3, true).expect("ok");
    assert_eq!(ok.problem, None);
    assert_eq!(ok.col_min, vec![0.0, 0.2, 0.3, 0.5]);
    assert_eq!(ok.col_max, vec![(n - 1) as f64, 0.2, 0.3, 0.5]);
    // sums off in two rows far apart (different parallel chunks): the first is reported, both counted
    x[15_000 * p + 1] = 0.3;
    x[9_000 * p + 2] = 0.4;
    let s = check_inputs(&x, p, &frac, 1e-3, true).expect("sum");
    assert_eq!(s, check_inputs(&x, p, &frac, 1e-3, false).expect("serial"));
    assert!(
        matches!(
            s.problem,
            Some(InputProblem::Sum {
                row: 9000,
                count: 2,
                ..
            })
        ),
        "{s:?}"
    );
    // a negative fraction outranks the sums, a non-finite value outranks both
    x[12_000 * p + 3] = -0.1;
    let s = check_inputs(&x, p, &frac, 1e-3, true).expect("negative");
    assert_eq!(
        s.problem,
        Some(InputProblem::Negative {
            row: 12_000,
            frac: 2,
            value: -0.1
        })
    );
    x[19_000 * p] = f64::NAN;
    let s = check_inputs(&x, p, &frac, 1e-3, true).expect("nan");
    assert_eq!(
        s.problem,
        Some(InputProblem::NonFinite {
            row: 19_000,
            col: 0
        })
    );
    assert!(check_inputs(&x, p, &[4], 1e-3, true).is_err());
    assert!(check_inputs(&x[..5], p, &frac, 1e-3, true).is_err());
}

#[test]
fn tiled_input_checks_give_the_row_by_row_answer() {
    // every kernel, serial and parallel, against the row-by-row reference (the portable kernel,
    // serial), on valid rows and rows with problems in every tile position and chunk
    let mut rng = Rng(0x5eed);
    for (p, frac) in [
        (25usize, (0..16).collect::<Vec<usize>>()),
        (4, vec![3, 1, 2]),
        (6, vec![5, 0, 5, 2]),
        (3, vec![]),
        (1, vec![0]),
    ] {
        for n in [0usize, 1, 7, 8, 9, 17, 64, 4095, 4096, 4097, 9001] {
            let mut x = vec![0.0; n * p];
            for row in x.chunks_exact_mut(p) {
                for v in row.iter_mut() {
                    *v = 10.0 * rng.normal();
                }
                // fractions: a random split of 1 (a column listed twice counts twice)
                let shares: Vec<f64> = frac.iter().map(|_| rng.uniform().powi(3)).collect();
                let total: f64 = shares.iter().sum();
                frac.iter().for_each(|&i| row[i] = 0.0);
                for (&i, &sh) in frac.iter().zip(&shares) {
                    row[i] += sh / total;
                }
            }
            let mut cases = vec![x.clone()];
            for _ in 0..6 {
                let mut y = x.clone();
                for _ in 0..1 + (rng.uniform() * 3.0) as usize {
                    if n == 0 {
                        break;
                    }
                    let r = (rng.uniform() * n as f64) as usize;
                    let c = (rng.uniform() * p as f64) as usize;
                    y[r * p + c] = match (rng.uniform() * 6.0) as usize {
                        0 => f64::NAN,
                        1 => f64::INFINITY,
                        2 => f64::NEG_INFINITY,
                        3 => -0.25,
                        4 => -0.0,
                        _ => y[r * p + c] + 0.5,
                    };
                }
                cases.push(y);
            }
            for y in &cases {
                let want = check_inputs_with(Kernel::Portable, y, p, &frac, 1e-3, false).unwrap();
                for k in Kernel::available() {
                    for par in [false, true] {
                        let got = check_inputs_with(k, y, p, &frac, 1e-3, par).unwrap();
                        assert_eq!(got, want, "{k:?} parallel {par} p {p} n {n}");
                        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        if want.problem.is_none() {
                            assert_eq!(bits(&got.col_min), bits(&want.col_min));
                            assert_eq!(bits(&got.col_max), bits(&want.col_max));
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn flag_only_search_gives_the_flags_of_the_exact_one() {
    let mut rng = Rng(77);
    let (pts, ix) = domain(&mut rng, 238, 18, 9);
    let p = 18;
    // rows at distances spread around the threshold (2.0): near training rows, between, far
    let mut x = Vec::new();
    for q in 0..6001 {
        let r = q % 238;
        let s = [0.0, 0.3, 0.6, 0.9, 1.2, 3.0, 30.0][q % 7];
        x.extend(pts[r * p..(r + 1) * p].iter().map(|v| v + s * rng.normal()));
    }
    // a row exactly at the threshold from a training row (in the first input: scale 1, mean 0)
    let mut edge = pts[5 * p..6 * p].to_vec();
    edge[0] += 2.0;
    x.extend(&edge);
    x[7 * p + 3] = f64::NAN;
    x[9 * p] = f64::INFINITY;
    x[11 * p + 1] = f64::NEG_INFINITY;
    let exact = ix.check(&x).expect("check");
    let n_inside = exact.inside.iter().filter(|&&b| b).count();
    assert!(n_inside > 1000 && n_inside < 5000, "{n_inside} inside");
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        for kernel in Kernel::available() {
            let (ir, ins) = pool
                .install(|| ix.inside_with(kernel, true, &x))
                .expect("inside");
            assert_eq!(ir, exact.in_range, "{threads} threads, {kernel:?}");
            assert_eq!(ins, exact.inside, "{threads} threads, {kernel:?}");
        }
    }
    // 0 rows, 1 row, odd counts, from odd offsets
    for (start, len) in [(0, 0), (3, 1), (5, 17), (1000, 1025), (6001, 1)] {
        let xs = &x[start * p..(start + len) * p];
        let (ir, ins) = ix.inside(xs).expect("inside");
        assert_eq!(ir, exact.in_range[start..start + len]);
        assert_eq!(ins, exact.inside[start..start + len]);
    }
    assert!(ix.inside(&x[..p + 1]).is_err());
}

/// `inside` against `check` (the exact nearest distance) on every kernel, 1 and 3 threads.
fn assert_flags_match(ix: &DomainIndex, x: &[f64]) -> Vec<f64> {
    let exact = ix.check(x).expect("check");
    for kernel in Kernel::available() {
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            let (ir, ins) = pool
                .install(|| ix.inside_with(kernel, true, x))
                .expect("inside");
            assert_eq!(ir, exact.in_range, "{kernel:?} {threads}");
            for (q, (&a, &b)) in ins.iter().zip(&exact.inside).enumerate() {
                assert_eq!(
                    a, b,
                    "{kernel:?} {threads} threads, row {q}: distance {:e}",
                    exact.distance[q]
                );
            }
        }
    }
    let (ir, ins, st) = ix.inside_stats(x).expect("stats");
    assert_eq!((ir, &ins), (exact.in_range, &exact.inside));
    assert!(st.rows <= (x.len() / ix.inputs()) as u64);
    exact.distance
}

#[test]
fn flag_search_gives_the_exact_verdict_at_the_threshold() {
    // training row r moved by 2 along input 0 and by a small step s along input 1 (inputs 0 and
    // 1 are 0 in every training row; scale 1, mean 0; threshold 2): its exact squared distance is
    // (4 + s^2) + 0, scanned across 4, next_up(4) (whose square root rounds to 2: inside) and
    // the next double (outside)
    let mut rng = Rng(5);
    let (pts, ix) = domain(&mut rng, 238, 18, 9);
    let p = 18;
    let mut x = Vec::new();
    let mut e = Vec::new();
    for r in (0..238).step_by(7) {
        for k in 0..64 {
            let s = k as f64 * 1e-9;
            let mut row = pts[r * p..(r + 1) * p].to_vec();
            row[0] = if k % 2 == 0 { 2.0 } else { -2.0 };
            row[1] = s;
            x.extend(row);
            e.push(4.0 + s * s);
        }
    }
    let d = assert_flags_match(&ix, &x);
    let (_, ins) = ix.inside(&x).expect("inside");
    let mut seen = [0; 3];
    for (q, &eq) in e.iter().enumerate() {
        if d[q] == eq.sqrt() {
            // the moved row is the nearest: the verdict is sqrt(e) <= 2, exactly
            assert_eq!(ins[q], eq.sqrt() <= 2.0, "row {q}: e = {eq:e}");
            let up = 4.0f64.next_up();
            for (c, v) in seen
                .iter_mut()
                .zip([up, up.next_up(), up.next_up().next_up()])
            {
                *c += usize::from(eq == v);
            }
        }
    }
    assert!(seen.iter().all(|&c| c > 0), "{seen:?}");
}

#[test]
fn flag_search_on_tied_duplicate_and_degenerate_domains() {
    let mut rng = Rng(11);
    // inputs on a coarse grid (many ties at every split, like the zero fractions) with duplicate
    // rows (replicate seeds), two constant inputs
    let (n, p) = (300, 7);
    let mut pts = vec![0.0; n * p];
    for r in 0..n {
        let src = if r % 3 == 2 { r - 1 } else { r }; // every third row repeats the one before
        for i in 0..p {
            pts[r * p + i] = if src != r {
                pts[src * p + i]
            } else if i < 2 {
                1.5
            } else {
                (rng.uniform() * 4.0).floor() * 0.5
            };
        }
    }
    let mut x = Vec::new();
    for q in 0..4000 {
        let r = q % n;
        let s = [0.0, 0.2, 0.5, 1.0, 3.0][q % 5];
        x.extend(pts[r * p..(r + 1) * p].iter().map(|v| v + s * rng.normal()));
    }
    for threshold in [0.0, 0.4, 1.0, 2.5] {
        let ix = DomainIndex::new(
            &pts,
            [n, p],
            &vec![0.0; p],
            &vec![1.0; p],
            &vec![-1e9; p],
            &vec![1e9; p],
            threshold,
        )
        .expect("valid domain");
        let d = assert_flags_match(&ix, &x);
        let want: Vec<bool> = x
            .chunks_exact(p)
            .map(|z| brute(&pts, p, z) <= threshold)
            .collect();
        // brute force sums in another order: it may differ only within rounding of the threshold
        let (_, ins) = ix.inside(&x).expect("inside");
        for (q, (&a, &b)) in ins.iter().zip(&want).enumerate() {
            assert!(a == b || (d[q] - threshold).abs() < 1e-12, "row {q}");
        }
        let k = ins.iter().filter(|&&b| b).count();
        if threshold == 0.0 {
            assert_eq!(k, 800, "the 800 unperturbed rows are training rows");
        } else {
            assert!(k > 800 && k < 4000, "{k} inside at {threshold}");
        }
    }
    // one training row, and infinite range bounds with infinite and NaN inputs
    let one = DomainIndex::new(
        &[0.5, 0.5],
        [1, 2],
        &[0.0, 0.0],
        &[1.0, 1.0],
        &[f64::NEG_INFINITY; 2],
        &[f64::INFINITY; 2],
        f64::INFINITY,
    )
    .expect("one row");
    let x = [
        0.5,
        0.5,
        3.0,
        -7.0,
        f64::INFINITY,
        0.0,
        f64::NAN,
        0.0,
        1e308,
        -1e308,
    ];
    let d = assert_flags_match(&one, &x);
    let (_, ins) = one.inside(&x).expect("inside");
    assert_eq!(ins, [true, true, true, false, true]);
    assert!(d[2] == f64::INFINITY && d[3].is_nan());
}

/// A domain shaped like the shipped model's (25 inputs, 6 of them constant, rows near a
/// 12-dimensional subspace, non-trivial mean and scale, the range bounds those of the training
/// rows): resampled training rows, mixtures of two (one input drawn anew), rows moved to about
/// the threshold, rows out of range and non-finite rows get the flags of `check` on every kernel
/// and thread count, and every path of the flag search is taken (first leaf, lifted bounds
/// certain inside, certain outside, exact distances of the rows they leave).
#[test]
fn flag_search_paths_on_a_shaped_domain() {
    let mut rng = Rng(2026);
    let (n, p, rank) = (450, 25, 12);
    let basis: Vec<f64> = (0..rank * p).map(|_| rng.normal()).collect();
    let constant = [0, 1, 12, 13, 14, 15];
    let mut pts = vec![0.0; n * p];
    for r in 0..n {
        let c = (r % 6) as f64 - 2.5;
        for q in 0..rank {
            let w = 0.6 * c + rng.normal() / (1.0 + q as f64 * 0.3);
            for i in 0..p {
                if !constant.contains(&i) {
                    pts[r * p + i] += w * basis[q * p + i] / 2.0 + 0.05 * rng.normal();
                }
            }
        }
    }
    let mean: Vec<f64> = (0..p).map(|i| i as f64 * 0.37 - 2.0).collect();
    let scale: Vec<f64> = (0..p).map(|i| 0.01 + 0.13 * (i % 7) as f64).collect();
    let raw: Vec<f64> = pts
        .iter()
        .enumerate()
        .map(|(k, &z)| z * scale[k % p] + mean[k % p])
        .collect();
    let col = |i: usize| raw.iter().skip(i).step_by(p).copied();
    let lo: Vec<f64> = (0..p)
        .map(|i| col(i).fold(f64::INFINITY, f64::min))
        .collect();
    let hi: Vec<f64> = (0..p)
        .map(|i| col(i).fold(f64::NEG_INFINITY, f64::max))
        .collect();
    let ix = DomainIndex::new(&pts, [n, p], &mean, &scale, &lo, &hi, 2.0).expect("valid domain");
    let mut x = Vec::new();
    for q in 0..6000 {
        let a = (rng.uniform() * n as f64) as usize;
        let b = (rng.uniform() * n as f64) as usize;
        let (ra, rb) = (&raw[a * p..(a + 1) * p], &raw[b * p..(b + 1) * p]);
        let lam = rng.uniform();
        let mut row: Vec<f64> = match q % 4 {
            0 => ra.to_vec(),
            _ => ra
                .iter()
                .zip(rb)
                .map(|(u, v)| lam * u + (1.0 - lam) * v)
                .collect(),
        };
        if q % 4 == 2 {
            let i = 2 + (rng.uniform() * 10.0) as usize;
            row[i] = lo[i] + rng.uniform() * (hi[i] - lo[i]);
        }
        if q % 4 == 3 {
            // about the threshold from training row a, along a random direction (in range or not)
            let dir: Vec<f64> = (0..p).map(|_| rng.normal()).collect();
            let norm = dir.iter().map(|v| v * v).sum::<f64>().sqrt();
            let d = 2.0 * (1.0 + (rng.uniform() - 0.5) * 1e-6);
            row = (0..p)
                .map(|i| ra[i] + d * dir[i] / norm * scale[i])
                .collect();
        }
        x.extend(row);
    }
    x[5 * p + 3] = f64::NAN;
    x[6 * p + 4] = f64::INFINITY;
    x[7 * p + 7] = hi[7] + 1.0;
    assert_flags_match(&ix, &x);
    let (_, ins, st) = ix.inside_stats(&x).expect("stats");
    let k = ins.iter().filter(|&&b| b).count();
    assert!(k > 2000 && k < 5900, "{k} inside");
    assert!(st.first_leaf > 0 && st.bound_inside > 0, "{st:?}");
    assert!(st.bound_outside > 0 && st.bound_exact > 0, "{st:?}");
    assert_eq!(st.tree_rows, 0, "{st:?}");
}

/// Rows far outside every training row (|z - mu| > 1e14, within range bounds of 1e20) cannot be
/// bounded in f32: they take the exact depth-first search; the others the fast first leaf and
/// the lifted bounds; all with the flags of `check`.
#[test]
fn flag_search_falls_back_to_the_tree_for_huge_rows() {
    let mut rng = Rng(99);
    let (pts, _) = domain(&mut rng, 100, 9, 4);
    let p = 9;
    let ix = DomainIndex::new(
        &pts,
        [100, p],
        &vec![0.0; p],
        &vec![1.0; p],
        &vec![-1e20; p],
        &vec![1e20; p],
        2.0,
    )
    .expect("valid domain");
    let mut x = Vec::new();
    for q in 0..400 {
        let r = q % 100;
        let mut row = pts[r * p..(r + 1) * p].to_vec();
        row[q % p] += [0.0, 1.0, 1e15, 1e19][q % 4];
        x.extend(row);
    }
    assert_flags_match(&ix, &x);
    let (_, ins, st) = ix.inside_stats(&x).expect("stats");
    assert_eq!(st.tree_rows, 200, "{st:?}");
    assert!(st.first_leaf > 0, "{st:?}");
    assert!(ins.iter().step_by(4).all(|&b| b) && !ins.iter().skip(2).step_by(4).any(|&b| b));
}
