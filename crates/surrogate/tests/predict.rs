//! The fused prediction (`Predict`) against the separate calls it replaces: the same checks
//! (first problem, row, column, value, count, column extremes), the same range and domain counts
//! and the same output bits, for every kernel, chunking and thread count.
use gravelbed_surrogate::{
    check_inputs_with, DomainIndex, FoldedNet, Kernel, Precision, Predict, PredictSummary,
};

mod common;
use common::Rng;

const P: usize = 12;
const NFRAC: usize = 8;

/// A sample-like row: 8 fractions summing to 1 (a few empty classes), then 4 other inputs.
fn row(rng: &mut Rng) -> Vec<f64> {
    let mut f: Vec<f64> = (0..NFRAC)
        .map(|_| {
            let u = rng.uniform();
            if u < 0.3 {
                0.0
            } else {
                u
            }
        })
        .collect();
    f[rng.below(NFRAC)] += 0.1;
    let s: f64 = f.iter().sum();
    f.iter_mut().for_each(|v| *v /= s);
    f.extend((0..P - NFRAC).map(|_| rng.uniform() * 2.0 - 0.5));
    f
}

struct Model {
    net: FoldedNet,
    members: FoldedNet,
    domain: DomainIndex,
    lo: Vec<f64>,
    hi: Vec<f64>,
    train: Vec<f64>,
}

fn model(rng: &mut Rng) -> Model {
    let n = 150;
    let train: Vec<f64> = (0..n).flat_map(|_| row(rng)).collect();
    let mut mean = vec![0.0; P];
    let mut lo = vec![f64::INFINITY; P];
    let mut hi = vec![f64::NEG_INFINITY; P];
    for r in train.chunks_exact(P) {
        for i in 0..P {
            mean[i] += r[i] / n as f64;
            lo[i] = lo[i].min(r[i]);
            hi[i] = hi[i].max(r[i]);
        }
    }
    let scale = vec![0.3; P];
    let points: Vec<f64> = train
        .chunks_exact(P)
        .flat_map(|r| {
            (0..P)
                .map(|i| (r[i] - mean[i]) / scale[i])
                .collect::<Vec<_>>()
        })
        .collect();
    let domain = DomainIndex::new(&points, [n, P], &mean, &scale, &lo, &hi, 1.5).unwrap();
    let h = 40;
    let a: Vec<f64> = (0..P * h).map(|_| 2.0 * rng.uniform() - 1.0).collect();
    let c: Vec<f64> = (0..h).map(|_| rng.uniform() - 0.5).collect();
    let b: Vec<f64> = (0..h).map(|_| 0.1 * rng.uniform() - 0.05).collect();
    let net = FoldedNet::new(&a, [P, h], &c, &b, [h, 1], &[0.4]).unwrap();
    // block-diagonal members: 5 of 8 units
    let mut bm = vec![0.0; h * 5];
    for j in 0..h {
        bm[j * 5 + j / 8] = b[j] * 5.0;
    }
    let members = FoldedNet::new(&a, [P, h], &c, &bm, [h, 5], &[0.4; 5]).unwrap();
    // range: a little inside the training extremes, so that some rows are out of it
    let (rlo, rhi) = (
        lo.iter().map(|v| v + 0.01).collect(),
        hi.iter().map(|v| v - 0.01).collect(),
    );
    Model {
        net,
        members,
        domain,
        lo: rlo,
        hi: rhi,
        train,
    }
}

/// Query rows: training rows, mixtures of two, and mixtures pushed away (outside the domain).
fn queries(rng: &mut Rng, m: &Model, n: usize) -> Vec<f64> {
    let nt = m.train.len() / P;
    let mut x = Vec::with_capacity(n * P);
    for q in 0..n {
        let a = &m.train[rng.below(nt) * P..][..P];
        let b = &m.train[rng.below(nt) * P..][..P];
        let lam = if q % 3 == 0 { 1.0 } else { rng.uniform() };
        let push = if q % 7 == 0 { 1.5 } else { 0.0 };
        for i in 0..P {
            let v = lam * a[i] + (1.0 - lam) * b[i];
            x.push(if i >= NFRAC { v + push } else { v });
        }
    }
    x
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// What the separate calls give: the checks, the range count, the domain counts, the outputs.
fn separate(
    kernel: Kernel,
    net: &FoldedNet,
    precision: Precision,
    m: &Model,
    x: &[f64],
) -> (PredictSummary, Vec<f64>) {
    let frac: Vec<usize> = (0..NFRAC).collect();
    let checks = check_inputs_with(kernel, x, P, &frac, 1e-3, false).unwrap();
    let out_of_range = x
        .chunks_exact(P)
        .filter(|r| (0..P).any(|i| r[i] < m.lo[i] || r[i] > m.hi[i]))
        .count();
    let (ir, ins) = m.domain.inside_with(kernel, false, x).unwrap();
    let mut y = vec![0.0; x.len() / P * net.outputs()];
    net.forward_precision(precision, kernel, false, x, &mut y)
        .unwrap();
    let s = PredictSummary {
        checks,
        out_of_range,
        outside_domain: ins.iter().filter(|&&b| !b).count(),
        outside_domain_range: ir.iter().filter(|&&b| !b).count(),
    };
    (s, y)
}

fn predict<'a>(
    net: &'a FoldedNet,
    precision: Precision,
    m: &'a Model,
    frac: &'a [usize],
) -> Predict<'a> {
    Predict {
        net,
        precision,
        fraction_idx: frac,
        tol: 1e-3,
        range: Some((&m.lo, &m.hi)),
        domain: Some(&m.domain),
    }
}

#[test]
fn fused_prediction_gives_the_separate_answers_bit_for_bit() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let m = model(&mut rng);
    let frac: Vec<usize> = (0..NFRAC).collect();
    let n = 3 * 1024 + 77;
    let x = queries(&mut rng, &m, n);
    for (net, precision) in [
        (&m.net, Precision::F32),
        (&m.net, Precision::F64),
        (&m.members, Precision::F32),
    ] {
        let pr = predict(net, precision, &m, &frac);
        for kernel in Kernel::available() {
            let (want, want_y) = separate(kernel, net, precision, &m, &x);
            assert!(want.checks.problem.is_none());
            // the case tests something: rows out of range, outside the domain, and inside
            assert!(want.out_of_range > 0 && want.out_of_range < n, "{want:?}");
            assert!(want.outside_domain > want.outside_domain_range, "{want:?}");
            assert!(want.outside_domain < n, "{want:?}");
            for threads in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                for chunk in [1, 16, 100, 1024, 5000] {
                    let mut y = vec![f64::NAN; want_y.len()];
                    let got = pool
                        .install(|| pr.run_with(kernel, true, chunk, &x, &mut y))
                        .unwrap();
                    let what =
                        format!("{kernel:?} {precision:?} {threads} threads, chunks of {chunk}");
                    assert_eq!(got, want, "{what}");
                    assert_eq!(bits(&y), bits(&want_y), "{what}");
                }
            }
            let mut y = vec![0.0; want_y.len()];
            assert_eq!(pr.run_with(kernel, false, 64, &x, &mut y).unwrap(), want);
            assert_eq!(bits(&y), bits(&want_y));
        }
        // run(): the widest kernel on the current pool
        let mut y = vec![0.0; n * net.outputs()];
        let got = pr.run(&x, &mut y).unwrap();
        assert_eq!((got, bits(&y)), {
            let (s, yy) = separate(Kernel::best(), net, precision, &m, &x);
            (s, bits(&yy))
        });
    }
    // without range and domain: counts 0, the same checks and outputs
    let pr = Predict {
        range: None,
        domain: None,
        ..predict(&m.net, Precision::F32, &m, &frac)
    };
    let (want, want_y) = separate(Kernel::best(), &m.net, Precision::F32, &m, &x);
    let mut y = vec![0.0; n];
    let got = pr.run(&x, &mut y).unwrap();
    assert_eq!(got.checks, want.checks);
    assert_eq!(
        (
            got.out_of_range,
            got.outside_domain,
            got.outside_domain_range
        ),
        (0, 0, 0)
    );
    assert_eq!(bits(&y), bits(&want_y));
}

#[test]
fn fused_prediction_reports_the_first_problem_as_the_checks_do() {
    let mut rng = Rng(77);
    let m = model(&mut rng);
    let frac: Vec<usize> = (0..NFRAC).collect();
    let n = 2 * 1024 + 300;
    let clean = queries(&mut rng, &m, n);
    // problems in several chunks, of each kind, in both orders of kind and row
    let cases: Vec<Vec<(usize, usize, f64)>> = vec![
        vec![(5, 3, f64::NAN)],
        vec![(2000, 10, f64::INFINITY), (10, 2, -0.25)],
        vec![(1500, 1, -0.5), (1400, 0, 0.9)],
        vec![(1100, 4, 0.7), (2300, 5, 0.4), (30, 9, f64::NEG_INFINITY)],
        vec![(1023, 0, 0.5), (1024, 7, 0.5), (2347, 2, 1.2)],
    ];
    for case in cases {
        let mut x = clean.clone();
        for &(r, c, v) in &case {
            x[r * P + c] = v;
        }
        for kernel in Kernel::available() {
            let want = check_inputs_with(kernel, &x, P, &frac, 1e-3, false).unwrap();
            assert!(want.problem.is_some(), "{case:?}");
            for net in [&m.net, &m.members] {
                let pr = predict(net, Precision::F32, &m, &frac);
                for threads in [1, 2] {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    for chunk in [1, 333, 1024, 4096] {
                        let mut y = vec![0.0; n * net.outputs()];
                        let got = pool
                            .install(|| pr.run_with(kernel, true, chunk, &x, &mut y))
                            .unwrap();
                        assert_eq!(
                            got.checks.problem, want.problem,
                            "{case:?} {kernel:?} {threads} threads, chunks of {chunk}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn fused_prediction_refuses_misfit_arguments() {
    let mut rng = Rng(5);
    let m = model(&mut rng);
    let frac: Vec<usize> = (0..NFRAC).collect();
    let x = queries(&mut rng, &m, 10);
    let pr = predict(&m.net, Precision::F32, &m, &frac);
    let err =
        |r: Result<PredictSummary, gravelbed_surrogate::EvalError>| r.unwrap_err().to_string();
    let mut y = vec![0.0; 10];
    assert!(err(pr.run(&x[..x.len() - 1], &mut y)).starts_with("`X`"));
    assert!(err(pr.run(&x, &mut y[..9])).starts_with("`out`"));
    let short = &m.lo[..P - 1];
    let bad = Predict {
        range: Some((short, &m.hi)),
        ..pr
    };
    assert!(err(bad.run(&x, &mut y)).starts_with("`range`"));
    let bad_frac = [P];
    let bad = Predict {
        fraction_idx: &bad_frac,
        ..pr
    };
    assert!(err(bad.run(&x, &mut y)).starts_with("`fraction_idx`"));
    assert!(err(pr.run_with(Kernel::best(), true, 0, &x, &mut y)).starts_with("`chunk_rows`"));
    // no rows: no problem, no output
    let got = pr.run(&[], &mut []).unwrap();
    assert_eq!(got.checks.problem, None);
}

#[test]
fn fused_prediction_without_outputs_still_checks_every_chunk() {
    let mut rng = Rng(11);
    let m = model(&mut rng);
    let frac: Vec<usize> = (0..NFRAC).collect();
    let n = 3000;
    let mut x = queries(&mut rng, &m, n);
    x[2500 * P + 3] = -0.5; // a problem in the third chunk
    let h = 40;
    let a = vec![0.5; P * h];
    let none = FoldedNet::new(&a, [P, h], &vec![0.0; h], &[], [h, 0], &[]).unwrap();
    let mut y = vec![0.0; n];
    let want = predict(&m.net, Precision::F32, &m, &frac)
        .run_with(Kernel::best(), false, 1024, &x, &mut y)
        .unwrap();
    assert!(matches!(
        want.checks.problem,
        Some(gravelbed_surrogate::InputProblem::Negative { row: 2500, .. })
    ));
    for parallel in [false, true] {
        let got = predict(&none, Precision::F32, &m, &frac)
            .run_with(Kernel::best(), parallel, 1024, &x, &mut [])
            .unwrap();
        assert_eq!(got.checks, want.checks, "parallel {parallel}");
    }
}
