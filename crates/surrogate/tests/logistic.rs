//! Accuracy of the evaluator's activation, the division-free `logistic`, against the logistic
//! computed from `f64::exp` over all of R, with every kernel, and its special values.
//!
//! The reference is 1 / (1 + e^-v) for v >= 0 and e^v / (1 + e^v) for v < 0 (each within about
//! 1.5 ulp of the true value). The bounds asserted are the documented ones (`logistic_with`: max
//! absolute error 3.4e-16 (3 ulp of values near 1), and relative 1e-15 down to v = -700), so a regression of the
//! polynomials or the range reduction fails here.
use gravelbed_surrogate::{logistic, logistic_with, Kernel};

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

fn reference(v: f64) -> f64 {
    if v >= 0.0 {
        1.0 / (1.0 + (-v).exp())
    } else {
        let e = v.exp();
        e / (1.0 + e)
    }
}

/// A dense grid of [-60, 60] (step 2^-14), log grids of |v| from 1e-300 to 720 and random values.
fn grid() -> Vec<f64> {
    let mut v: Vec<f64> = (-(60 << 14)..=(60 << 14))
        .map(|k| k as f64 / 16384.0)
        .collect();
    let mut e = -300.0f64;
    while e <= 2.857 {
        let u = 10f64.powf(e);
        v.push(u);
        v.push(-u);
        e += 1e-4;
    }
    let mut rng = Rng(21);
    for _ in 0..2_000_000 {
        v.push(80.0 * rng.uniform() - 40.0);
        v.push(-700.0 * rng.uniform());
    }
    v
}

#[test]
fn logistic_error_bound_over_a_dense_grid_with_every_kernel() {
    let v = grid();
    for fused in [true, false] {
        let (mut abs, mut rel, mut at) = (0.0f64, 0.0f64, 0.0f64);
        for &x in &v {
            let got = if fused {
                logistic_with::<true>(x)
            } else {
                logistic_with::<false>(x)
            };
            let want = reference(x);
            let e = (got - want).abs();
            if e > abs {
                abs = e;
                at = x;
            }
            if x >= -700.0 {
                rel = rel.max(e / want);
            }
        }
        println!(
            "fused {fused}: {} points: max abs error {abs:.3e} (at v = {at}), max rel error {rel:.3e}",
            v.len()
        );
        assert!(
            abs <= 3.4e-16,
            "fused {fused}: max abs error {abs:e} at {at}"
        );
        assert!(rel <= 1e-15, "fused {fused}: max rel error {rel:e}");
    }
    let scalar: Vec<f64> = v.iter().map(|&x| logistic(x)).collect();
    for k in Kernel::available() {
        let mut y = v.clone();
        k.logistic_in_place(&mut y).unwrap();
        if k.fused() {
            let same = y
                .iter()
                .zip(&scalar)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "kernel {k:?} differs from the scalar logistic");
        } else {
            let worst = y
                .iter()
                .zip(&scalar)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= 6.7e-16,
                "kernel {k:?}: {worst:e} from the fused logistic"
            );
        }
    }
}

#[test]
fn logistic_special_values() {
    for k in Kernel::available() {
        let mut y = vec![
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            40.0,
            1e6,
            -1e6,
            -700.0,
        ];
        k.logistic_in_place(&mut y).unwrap();
        assert!(y[0].is_nan() && y[1].is_nan(), "{k:?}: {y:?}");
        assert_eq!(y[2], 1.0, "{k:?}");
        assert!(
            y[3] > 0.0 && y[3] < 1e-303,
            "{k:?}: logistic(-inf) = {}",
            y[3]
        );
        assert_eq!((y[4], y[5]), (0.5, 0.5), "{k:?}");
        assert_eq!((y[6], y[7]), (1.0, 1.0), "{k:?}");
        assert!(y[8] > 0.0 && y[8] < 1e-303, "{k:?}");
        assert!((y[9] / (-700f64).exp() - 1.0).abs() < 1e-15, "{k:?}");
    }
}

#[test]
fn f32_logistic_error_bound_with_every_kernel() {
    // the f32 activation (crates/surrogate kernel32) against the f64 reference on f32 inputs: a
    // dense grid of [-40, 40] (step 2^-12), -100..100 coarser, and the special values
    let mut v: Vec<f32> = (-(40 << 12)..=(40 << 12))
        .map(|k| k as f32 / 4096.0)
        .collect();
    v.extend((-1000..=1000).map(|k| k as f32 / 10.0));
    for kernel in Kernel::available() {
        let mut got = v.clone();
        kernel.logistic32_in_place(&mut got).unwrap();
        let mut worst = 0.0f64;
        for (&u, &g) in v.iter().zip(&got) {
            let want = reference(f64::from(u));
            worst = worst.max((f64::from(g) - want).abs());
        }
        println!("{kernel:?}: max |logistic32 - logistic| = {worst:e}");
        assert!(worst <= 1.2e-7, "{kernel:?}: {worst:e}");
        let mut special = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.0,
            -0.0,
            200.0,
            -200.0,
        ];
        kernel.logistic32_in_place(&mut special).unwrap();
        assert!(special[0].is_nan(), "{kernel:?}");
        assert_eq!(special[1], 1.0, "{kernel:?}");
        assert!(special[2] >= 0.0 && special[2] < 2e-38, "{kernel:?}");
        assert!((special[3] - 0.5).abs() < 1e-7 && (special[4] - 0.5).abs() < 1e-7);
        assert_eq!(special[5], 1.0, "{kernel:?}");
        assert!(special[6] >= 0.0 && special[6] < 2e-38, "{kernel:?}");
    }
    // the scalar form is the AVX2 kernel's value
    if Kernel::Avx2.is_available() {
        let mut one = [1.5f32, -3.25];
        Kernel::Avx2.logistic32_in_place(&mut one).unwrap();
        assert_eq!(
            one[0].to_bits(),
            gravelbed_surrogate::logistic32(1.5).to_bits()
        );
        assert_eq!(
            one[1].to_bits(),
            gravelbed_surrogate::logistic32(-3.25).to_bits()
        );
    }
}
