//! Accuracy of the vectorisable `tanh` against `f64::tanh` over all of R, with every kernel.
//!
//! The scan covers a dense grid of [-45, 45] (step 2^-16, beyond ±19.1 both round to ±1), a
//! logarithmic grid of |u| from 1e-300 to 1e3, ten million random values (uniform in [-25, 25]
//! and log-uniform magnitudes), and the special values. The bounds asserted are the documented
//! ones (max absolute error 2.3e-16, relative 5.6e-16, 4 ulp; measured: see `tanh`'s doc comment),
//! so a regression of the polynomial or the range reduction fails here.
use gravelbed_surrogate::{tanh, Kernel};

/// splitmix64: a tiny deterministic generator (no dependency needed for test data).
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

fn grid() -> Vec<f64> {
    let mut v: Vec<f64> = (-(45 << 16)..=(45 << 16))
        .map(|k| k as f64 / 65536.0)
        .collect();
    let mut e = -300.0f64;
    while e <= 3.0 {
        let u = 10f64.powf(e);
        v.push(u);
        v.push(-u);
        e += 1e-4;
    }
    let mut rng = Rng(12);
    for _ in 0..5_000_000 {
        v.push(50.0 * rng.uniform() - 25.0);
    }
    for _ in 0..5_000_000 {
        let mag = 10f64.powf(-20.0 + 22.0 * rng.uniform());
        v.push(if rng.next_u64() & 1 == 0 { mag } else { -mag });
    }
    v
}

/// Distance in units in the last place between two finite values of one sign.
fn ulps(a: f64, b: f64) -> u64 {
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
}

/// (max absolute error, max relative error, max ulp distance, argument of the max abs error).
fn errors(u: &[f64], t: &[f64]) -> (f64, f64, u64, f64) {
    let (mut abs, mut rel, mut ulp, mut at) = (0.0f64, 0.0f64, 0u64, 0.0f64);
    for (&x, &y) in u.iter().zip(t) {
        let want = x.tanh();
        let e = (y - want).abs();
        if e > abs {
            abs = e;
            at = x;
        }
        if want != 0.0 {
            rel = rel.max(e / want.abs());
            ulp = ulp.max(ulps(y, want));
        }
    }
    (abs, rel, ulp, at)
}

#[test]
fn tanh_error_bound_over_a_dense_grid_with_every_kernel() {
    let u = grid();
    let scalar: Vec<f64> = u.iter().map(|&x| tanh(x)).collect();
    let (abs, rel, ulp, at) = errors(&u, &scalar);
    println!(
        "{} points: max abs error {abs:.3e} (at u = {at}), max rel error {rel:.3e}, {ulp} ulp",
        u.len()
    );
    assert!(abs <= 2.3e-16, "max abs error {abs:e} at {at}");
    assert!(rel <= 5.6e-16, "max rel error {rel:e}");
    assert!(ulp <= 4, "max error {ulp} ulp");
    for k in Kernel::available() {
        let mut v = u.clone();
        k.tanh_in_place(&mut v).unwrap();
        let same = v
            .iter()
            .zip(&scalar)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "kernel {k:?} differs from the scalar tanh");
    }
}

#[test]
fn tanh_saturates_exactly_and_keeps_special_values() {
    let mut special = vec![
        f64::NAN,
        -f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MAX,
        f64::MIN,
        0.0,
        -0.0,
        f64::MIN_POSITIVE,
        -f64::MIN_POSITIVE,
        5e-324,
        -5e-324,
        1e-310,
        19.1,
        -19.1,
        20.0,
        39.0,
        1e6,
        -1e300,
    ];
    // every value from 19.1 to 1e4 saturates to exactly 1
    special.extend((0..10_000).map(|k| 19.1 + k as f64));
    for k in Kernel::available() {
        let mut v = special.clone();
        k.tanh_in_place(&mut v).unwrap();
        for (&x, &y) in special.iter().zip(&v) {
            if x.is_nan() {
                assert!(y.is_nan(), "{k:?}: tanh(NaN) = {y}");
            } else if x.abs() >= 19.1 {
                assert_eq!(y, x.signum(), "{k:?}: tanh({x}) = {y}");
            } else {
                // zero keeps its sign, subnormals give themselves, like f64::tanh
                assert_eq!(
                    y.to_bits(),
                    x.tanh().to_bits(),
                    "{k:?}: tanh({x:e}) = {y:e}"
                );
            }
        }
    }
}
