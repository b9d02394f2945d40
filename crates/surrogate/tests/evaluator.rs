//! The evaluator against a naive triple loop with `f64::tanh`, and its determinism: the same bits
//! for every thread count, kernel, chunking and position of a row.
use gravelbed_surrogate::{EvalError, FoldedNet, Kernel, Precision, CHUNK_ROWS};

/// splitmix64: a tiny deterministic generator (no dependency needed for test data).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 * (1.0 / (1u64 << 53) as f64))
    }
    fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

struct Case {
    p: usize,
    h: usize,
    m: usize,
    a: Vec<f64>,
    c: Vec<f64>,
    b: Vec<f64>,
    d: Vec<f64>,
}

impl Case {
    fn random(rng: &mut Rng, p: usize, h: usize, m: usize) -> Case {
        // weights of the size trained surrogates have after folding (scaled inputs, |A| ~ 1)
        Case {
            p,
            h,
            m,
            a: rng.vec(p * h, -2.0, 2.0),
            c: rng.vec(h, -2.0, 2.0),
            b: rng.vec(h * m, -0.5, 0.5),
            d: rng.vec(m, -1.0, 1.0),
        }
    }
    fn net(&self) -> FoldedNet {
        FoldedNet::new(
            &self.a,
            [self.p, self.h],
            &self.c,
            &self.b,
            [self.h, self.m],
            &self.d,
        )
        .unwrap()
    }
    /// A copy with A changed by `f`.
    fn clone_with_a(&self, f: impl Fn(&mut Vec<f64>)) -> Case {
        let mut a = self.a.clone();
        f(&mut a);
        Case {
            p: self.p,
            h: self.h,
            m: self.m,
            a,
            c: self.c.clone(),
            b: self.b.clone(),
            d: self.d.clone(),
        }
    }
    /// y = tanh(X A + c) B + d, the definition, one row at a time.
    fn naive(&self, x: &[f64]) -> Vec<f64> {
        let n = x.len() / self.p;
        let mut y = vec![0.0; n * self.m];
        for r in 0..n {
            for k in 0..self.m {
                let mut s = self.d[k];
                for j in 0..self.h {
                    let mut t = self.c[j];
                    for i in 0..self.p {
                        t += x[r * self.p + i] * self.a[i * self.h + j];
                    }
                    s += t.tanh() * self.b[j * self.m + k];
                }
                y[r * self.m + k] = s;
            }
        }
        y
    }
}

fn eval(net: &FoldedNet, x: &[f64]) -> Vec<f64> {
    let mut y = vec![f64::NAN; x.len() / net.inputs() * net.outputs()];
    net.forward(x, &mut y).unwrap();
    y
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn matches_the_naive_triple_loop_on_random_networks() {
    let mut rng = Rng(7);
    let mut worst = 0.0f64;
    // (inputs, hidden units in all members = K * h, outputs): the paper's networks (3 or 10
    // inputs, 8 hidden, K = 1 or 5, mean or members), a v2-like one and wide ones up to 200
    let shapes = [
        (3, 8, 1),
        (10, 8, 1),
        (3, 40, 5),
        (3, 40, 1),
        (10, 40, 5),
        (12, 80, 1),
        (12, 80, 5),
        (20, 120, 3),
        (40, 200, 5),
        (40, 200, 1),
        (5, 1, 2),
    ];
    for (p, h, m) in shapes {
        let case = Case::random(&mut rng, p, h, m);
        let net = case.net();
        for n in [0, 1, 15, 16, 17, 100, CHUNK_ROWS + 37] {
            let x = rng.vec(n * p, -3.0, 3.0);
            let got = eval(&net, &x);
            let err = max_abs_diff(&got, &case.naive(&x));
            assert!(err <= 1e-9, "p {p} H {h} m {m} n {n}: max error {err:e}");
            worst = worst.max(err);
        }
    }
    println!("max |fast - naive| over all shapes: {worst:e}");
    // the activation is accurate to a few ulp, so the outputs agree far better than 1e-9
    assert!(worst < 1e-13, "{worst:e}");
}

#[test]
fn far_outside_rows_saturate_and_nan_rows_stay_nan() {
    let mut rng = Rng(11);
    let case = Case::random(&mut rng, 10, 40, 5);
    let net = case.net();
    let mut x = rng.vec(64 * 10, -3.0, 3.0);
    for v in &mut x[10..200] {
        *v *= 1e6; // rows 1..20: pre-activations of order 1e6, every unit at +-1
    }
    let got = eval(&net, &x);
    assert!(got.iter().all(|v| v.is_finite()));
    assert!(max_abs_diff(&got, &case.naive(&x)) <= 1e-12);
    let mut xn = x.clone();
    xn[3 * 10 + 4] = f64::NAN; // row 3
    xn[40 * 10] = f64::INFINITY; // row 40: inf * A gives +-inf pre-activations, tanh -> +-1
    let gn = eval(&net, &xn);
    let want = case.naive(&xn);
    for r in 0..64 {
        let (row, wrow) = (&gn[r * 5..r * 5 + 5], &want[r * 5..r * 5 + 5]);
        if r == 3 {
            assert!(row.iter().all(|v| v.is_nan()), "NaN row gave {row:?}");
        } else if r == 40 {
            // inf * A[i, j] is +-inf: the same NaN pattern as the definition (inf - inf
            // cannot occur with one infinite input and nonzero weights), finite outputs
            assert!(row.iter().all(|v| v.is_finite()), "inf row gave {row:?}");
            assert!(max_abs_diff(row, wrow) <= 1e-12);
        } else {
            // the other rows of the block are untouched by the bad ones
            assert_eq!(bits(row), bits(&got[r * 5..r * 5 + 5]), "row {r}");
        }
    }
}

#[test]
fn same_bits_for_every_thread_count_kernel_and_chunking() {
    let mut rng = Rng(3);
    // a member-like block-diagonal B (each unit feeds one output, as `fold_network` builds it)
    // next to the dense one, and odd unit counts (not a multiple of the kernels' unit tiles)
    let mut cases = vec![
        Case::random(&mut rng, 12, 80, 5),
        Case::random(&mut rng, 7, 37, 3),
    ];
    let mut bd = Case::random(&mut rng, 18, 160, 5);
    for j in 0..160 {
        for k in 0..5 {
            if j / 32 != k {
                bd.b[j * 5 + k] = 0.0;
            }
        }
    }
    cases.push(bd);
    for case in &cases {
        let (p, m) = (case.p, case.m);
        let net = case.net();
        let n = 3 * CHUNK_ROWS + 123; // several parallel chunks and a short last tile
        let x = rng.vec(n * p, -3.0, 3.0);
        let best = Kernel::best();
        let mut reference = vec![0.0; n * m];
        net.forward_with(best, false, &x, &mut reference).unwrap();
        assert!(max_abs_diff(&reference, &case.naive(&x)) <= 1e-13);
        for threads in [1, 2, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for kernel in Kernel::available() {
                let mut y = vec![0.0; n * m];
                pool.install(|| net.forward_with(kernel, true, &x, &mut y))
                    .unwrap();
                if kernel.fused() == best.fused() {
                    assert_eq!(bits(&y), bits(&reference), "{threads} threads, {kernel:?}");
                } else {
                    // the portable kernel without FMA: the same operations, rounded separately
                    let err = max_abs_diff(&y, &reference);
                    assert!(err <= 1e-14, "{threads} threads, {kernel:?}: {err:e}");
                }
            }
            let y = pool.install(|| eval(&net, &x));
            assert_eq!(bits(&y), bits(&reference), "{threads} threads, forward()");
        }
        // a row gives the same bits wherever it sits: evaluated alone, or from an odd offset
        for (start, len) in [(0, 1), (5, 1), (17, 40), (CHUNK_ROWS - 3, 9), (n - 7, 7)] {
            let part = eval(&net, &x[start * p..(start + len) * p]);
            assert_eq!(
                bits(&part),
                bits(&reference[start * m..(start + len) * m]),
                "rows {start}..{}",
                start + len
            );
        }
    }
}

#[test]
fn skipping_zero_inputs_changes_no_bit() {
    // The first layer skips the inputs that are zero in every row of a block (512 rows). A row's
    // bits must not depend on whether its zeros were skipped: the same row evaluated inside a
    // block where those columns are nonzero elsewhere (not skipped), alone (skipped), with +0
    // or -0, and with every kernel; a NaN in a mostly-zero column still gives NaN, and a
    // non-finite weight turns skipping off (0 * inf is NaN in the definition).
    let mut rng = Rng(11);
    let mut case = Case::random(&mut rng, 25, 160, 5);
    for j in 0..160 {
        for k in 0..5 {
            if j / 32 != k {
                case.b[j * 5 + k] = 0.0;
            }
        }
    }
    let (p, m) = (case.p, case.m);
    let net = case.net();
    let n = 3 * 512 + 77;
    let mut x = rng.vec(n * p, 0.0, 1.0);
    for (r, row) in x.chunks_exact_mut(p).enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            // columns 0..6 always zero, 6..12 zero but in a few rows (other blocks keep them),
            // 12..16 zero in the first block only, and some -0
            let zero =
                i < 6 || (i < 12 && r % 97 != 0) || (i < 16 && r < 512) || (i == 20 && r % 3 == 0);
            if zero {
                *v = if (r + i) % 5 == 0 { -0.0 } else { 0.0 };
            }
        }
    }
    let best = Kernel::best();
    let mut reference = vec![0.0; n * m];
    net.forward_with(best, false, &x, &mut reference).unwrap();
    assert!(max_abs_diff(&reference, &case.naive(&x)) <= 1e-13);
    for r in (0..n).step_by(13) {
        let alone = eval(&net, &x[r * p..(r + 1) * p]);
        assert_eq!(
            bits(&alone),
            bits(&reference[r * m..(r + 1) * m]),
            "row {r}"
        );
        let mut flipped = x[r * p..(r + 1) * p].to_vec();
        flipped
            .iter_mut()
            .filter(|v| **v == 0.0)
            .for_each(|v| *v = -*v);
        let alone = eval(&net, &flipped);
        assert_eq!(
            bits(&alone),
            bits(&reference[r * m..(r + 1) * m]),
            "row {r}, -0"
        );
    }
    for kernel in Kernel::available() {
        let mut y = vec![0.0; n * m];
        net.forward_with(kernel, true, &x, &mut y).unwrap();
        if kernel.fused() == best.fused() {
            assert_eq!(bits(&y), bits(&reference), "{kernel:?}");
        } else {
            assert!(max_abs_diff(&y, &reference) <= 1e-14, "{kernel:?}");
        }
    }
    let mut xn = x.clone();
    xn[700 * p + 2] = f64::NAN; // a column zero in every other row of its block
    let y = eval(&net, &xn);
    assert!(y[700 * m..701 * m].iter().all(|v| v.is_nan()));
    assert_eq!(bits(&y[..700 * m]), bits(&reference[..700 * m]));
    let inf = case.clone_with_a(|a| a[3 * 160 + 7] = f64::INFINITY); // input 3 is always 0
    let y = eval(&inf.net(), &x[..10 * p]);
    assert!(
        y.chunks_exact(m).all(|row| row[0].is_nan()),
        "0 * inf must give NaN (unit 7 feeds output 0)"
    );
}

#[test]
fn shape_errors_name_the_argument() {
    let arg = |e: EvalError| match e {
        EvalError::Shape { arg, .. } => arg,
        other => panic!("not a shape error: {other}"),
    };
    let (a, c, b, d) = (vec![0.0; 6], vec![0.0; 2], vec![0.0; 2], vec![0.0; 1]);
    assert!(FoldedNet::new(&a, [3, 2], &c, &b, [2, 1], &d).is_ok());
    assert_eq!(
        arg(FoldedNet::new(&a, [3, 3], &c, &b, [2, 1], &d).unwrap_err()),
        "A"
    );
    assert_eq!(
        arg(FoldedNet::new(&[], [0, 2], &c, &b, [2, 1], &d).unwrap_err()),
        "A"
    );
    assert_eq!(
        arg(FoldedNet::new(&a, [3, 2], &c[..1], &b, [2, 1], &d).unwrap_err()),
        "c"
    );
    assert_eq!(
        arg(FoldedNet::new(&a, [3, 2], &c, &b, [1, 2], &d).unwrap_err()),
        "B"
    );
    assert_eq!(
        arg(FoldedNet::new(&a, [3, 2], &c, &b[..1], [2, 1], &d).unwrap_err()),
        "B"
    );
    assert_eq!(
        arg(FoldedNet::new(&a, [3, 2], &c, &b, [2, 1], &[0.0; 2]).unwrap_err()),
        "d"
    );
    let net = FoldedNet::new(&a, [3, 2], &c, &b, [2, 1], &d).unwrap();
    let msg = net.check_input_shape([4, 2]).unwrap_err().to_string();
    assert!(msg.starts_with("`X`") && msg.contains("(n, 3)"), "{msg}");
    assert!(net.check_input_shape([4, 3]).is_ok());
    let mut y = [0.0; 2];
    assert_eq!(arg(net.forward(&[0.0; 7], &mut y).unwrap_err()), "X");
    assert_eq!(arg(net.forward(&[0.0; 9], &mut y).unwrap_err()), "out");
    assert!(net.forward(&[0.0; 6], &mut y).is_ok());
}

// ---- the f32 kernels (Precision::F32) ----

fn eval32(net: &FoldedNet, kernel: Kernel, parallel: bool, x: &[f64]) -> Vec<f64> {
    let mut y = vec![f64::NAN; x.len() / net.inputs() * net.outputs()];
    net.forward_precision(Precision::F32, kernel, parallel, x, &mut y)
        .unwrap();
    y
}

/// The largest |A| x |x| + |c| sum over hidden units, times sum |B|: what f32 rounding of the
/// first layer scales with (relative 2^-24 per term) and what the error bound below is relative to.
fn f32_scale(case: &Case, x: &[f64]) -> f64 {
    let mut worst = 0.0f64;
    for row in x.chunks_exact(case.p) {
        for j in 0..case.h {
            let s: f64 = case.c[j].abs()
                + (0..case.p)
                    .map(|i| (row[i] * case.a[i * case.h + j]).abs())
                    .sum::<f64>();
            worst = worst.max(s);
        }
    }
    let bsum = (0..case.m)
        .map(|k| {
            (0..case.h)
                .map(|j| case.b[j * case.m + k].abs())
                .sum::<f64>()
        })
        .fold(0.0, f64::max);
    worst * bsum
}

#[test]
fn f32_matches_the_naive_triple_loop_within_its_rounding() {
    // Error model: each hidden value is off by <= ~(p + 2) 2^-24 |pre-activation terms| / 4 (the
    // logistic's slope is <= 1/4 ... tanh's <= 1: the folded tanh carries a factor 2 on both sides)
    // plus the activation's own ~2^-23; an output sums them with |B|. Asserted: error <= 2^-24
    // (p + 8) x f32_scale, and measured far below it.
    let mut rng = Rng(17);
    let shapes = [
        (3, 8, 1),
        (10, 8, 5),
        (12, 80, 5),
        (25, 160, 1),
        (25, 160, 5),
        (7, 37, 3),
    ];
    for (p, h, m) in shapes {
        let case = Case::random(&mut rng, p, h, m);
        let net = case.net();
        for n in [1, 15, 16, 17, 100, CHUNK_ROWS + 37] {
            let x = rng.vec(n * p, -3.0, 3.0);
            let want = case.naive(&x);
            let bound = (p as f64 + 8.0) * f64::from(f32::EPSILON) / 2.0 * f32_scale(&case, &x);
            for kernel in Kernel::available() {
                let err = max_abs_diff(&eval32(&net, kernel, false, &x), &want);
                assert!(
                    err <= bound,
                    "p {p} H {h} m {m} n {n} {kernel:?}: {err:e} > {bound:e}"
                );
            }
        }
    }
}

#[test]
fn f32_same_bits_for_every_thread_count_chunking_and_position() {
    let mut rng = Rng(5);
    let mut bd = Case::random(&mut rng, 25, 160, 5);
    for j in 0..160 {
        for k in 0..5 {
            if j / 32 != k {
                bd.b[j * 5 + k] = 0.0;
            }
        }
    }
    for case in [bd, Case::random(&mut rng, 7, 37, 3)] {
        let (p, m) = (case.p, case.m);
        let net = case.net();
        let n = 3 * CHUNK_ROWS + 123;
        let x = rng.vec(n * p, -3.0, 3.0);
        let mut per_kernel = Vec::new();
        for kernel in Kernel::available() {
            let reference = eval32(&net, kernel, false, &x);
            for threads in [1, 2, 4] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let y = pool.install(|| eval32(&net, kernel, true, &x));
                assert_eq!(bits(&y), bits(&reference), "{threads} threads, {kernel:?}");
            }
            for (start, len) in [(0, 1), (5, 1), (17, 40), (CHUNK_ROWS - 3, 9), (n - 7, 7)] {
                let part = eval32(&net, kernel, false, &x[start * p..(start + len) * p]);
                assert_eq!(
                    bits(&part),
                    bits(&reference[start * m..(start + len) * m]),
                    "{kernel:?} rows {start}..{}",
                    start + len
                );
            }
            per_kernel.push((kernel, reference));
        }
        // AVX2 and the portable kernel with FMA perform the same operations (a division for the
        // reciprocal); AVX-512 uses vrcp14ps + Newton and the portable kernel without FMA rounds
        // separately: they differ by f32 rounding only
        let (k0, y0) = &per_kernel[per_kernel.len() - 1];
        for (k, y) in &per_kernel {
            let err = max_abs_diff(y, y0);
            assert!(err <= 1e-5, "{k:?} vs {k0:?}: {err:e}");
            if *k == Kernel::Avx2 || (k.fused() && *k == Kernel::Portable) {
                let avx2 = per_kernel.iter().find(|(kk, _)| *kk == Kernel::Avx2);
                if let Some((_, ya)) = avx2 {
                    assert_eq!(bits(y), bits(ya), "{k:?} vs Avx2");
                }
            }
        }
    }
}

#[test]
fn f32_skipping_zero_inputs_changes_no_bit_and_nan_propagates() {
    let mut rng = Rng(13);
    let case = Case::random(&mut rng, 25, 160, 1);
    let (p, m) = (case.p, case.m);
    let net = case.net();
    let n = 2 * 512 + 33;
    let mut x = rng.vec(n * p, 0.0, 1.0);
    for (r, row) in x.chunks_exact_mut(p).enumerate() {
        for (i, v) in row.iter_mut().enumerate() {
            if i < 6 || (i < 12 && r % 97 != 0) || (i < 16 && r < 512) {
                *v = if (r + i) % 5 == 0 { -0.0 } else { 0.0 };
            }
        }
    }
    for kernel in Kernel::available() {
        let reference = eval32(&net, kernel, false, &x);
        for r in (0..n).step_by(13) {
            let alone = eval32(&net, kernel, false, &x[r * p..(r + 1) * p]);
            assert_eq!(
                bits(&alone),
                bits(&reference[r * m..(r + 1) * m]),
                "{kernel:?} row {r}"
            );
        }
        let mut xn = x.clone();
        xn[700 * p + 2] = f64::NAN;
        xn[800 * p + 20] = f64::INFINITY; // +-inf pre-activations: saturated, finite outputs
        let y = eval32(&net, kernel, false, &xn);
        assert!(y[700 * m..701 * m].iter().all(|v| v.is_nan()), "{kernel:?}");
        assert!(
            y[800 * m..801 * m].iter().all(|v| v.is_finite()),
            "{kernel:?}"
        );
        assert_eq!(
            bits(&y[..700 * m]),
            bits(&reference[..700 * m]),
            "{kernel:?}"
        );
    }
    // far outside: pre-activations of order 1e6 saturate in f32 as in f64
    let far: Vec<f64> = x[..64 * p].iter().map(|v| v * 1e6).collect();
    for kernel in Kernel::available() {
        let err = max_abs_diff(&eval32(&net, kernel, false, &far), &case.naive(&far));
        assert!(err <= 1e-5, "{kernel:?}: {err:e}");
    }
}

#[test]
fn f32_units_in_lanes_kernel_for_every_input_and_unit_count() {
    // the AVX-512 f32 kernel converts a row 8 inputs at a time (the last register masked), tests
    // zeros with a 64-bit mask (beyond 64 inputs none is skipped) and runs up to 3 unit vectors
    // per pass: input counts around 8, 16, 64 and unit counts around 16, 48 cover every branch
    let mut rng = Rng(29);
    for (p, h, m) in [
        (1, 5, 1),
        (8, 16, 2),
        (9, 17, 1),
        (16, 40, 1),
        (17, 48, 5),
        (33, 49, 3),
        (63, 40, 1),
        (64, 33, 2),
        (65, 40, 1),
        (70, 100, 5),
    ] {
        let case = Case::random(&mut rng, p, h, m);
        let net = case.net();
        let n = 2 * CHUNK_ROWS + 45;
        let mut x = rng.vec(n * p, -3.0, 3.0);
        // zeros: whole inputs in some blocks of 8 rows, single values elsewhere, a -0
        for (r, row) in x.chunks_exact_mut(p).enumerate() {
            for (i, v) in row.iter_mut().enumerate() {
                if (i % 3 == 0 && (r / 8) % 2 == 0) || (r * 7 + i) % 11 == 0 {
                    *v = if (r + i) % 4 == 0 { -0.0 } else { 0.0 };
                }
            }
        }
        let want = case.naive(&x);
        let bound = (p as f64 + 8.0) * f64::from(f32::EPSILON) / 2.0 * f32_scale(&case, &x);
        for kernel in Kernel::available() {
            let reference = eval32(&net, kernel, false, &x);
            let err = max_abs_diff(&reference, &want);
            assert!(
                err <= bound,
                "p {p} H {h} m {m} {kernel:?}: {err:e} > {bound:e}"
            );
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(2)
                .build()
                .unwrap();
            let y = pool.install(|| eval32(&net, kernel, true, &x));
            assert_eq!(
                bits(&y),
                bits(&reference),
                "p {p} H {h} {kernel:?} 2 threads"
            );
            for r in (0..n).step_by(37) {
                let alone = eval32(&net, kernel, false, &x[r * p..(r + 1) * p]);
                assert_eq!(
                    bits(&alone),
                    bits(&reference[r * m..(r + 1) * m]),
                    "p {p} H {h} {kernel:?} row {r}"
                );
            }
        }
    }
}
