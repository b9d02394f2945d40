//! Rows per second of the evaluator for the surrogate's network shapes, per kernel and thread
//! count, wall-clock and per CPU-second of the process (the fair figure on a shared machine):
//! `cargo run --release -p gravelbed-surrogate --example throughput [rows [threads,.. [name]]]`
//! (rows default 1e6, threads 1,2; name: only networks whose name contains it). Linux: the CPU
//! time comes from `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`.
use gravelbed_surrogate::{FoldedNet, Kernel};
use std::time::Instant;

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}
extern "C" {
    fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
}

/// CPU seconds used by this process (all threads).
fn cpu_seconds() -> f64 {
    let mut t = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out-pointer; clock 2 is CLOCK_PROCESS_CPUTIME_ID on Linux.
    unsafe { clock_gettime(2, &mut t) };
    t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64
}

/// A network of K members of `hidden` units; m = 1 (the ensemble mean), K (the members: B
/// block-diagonal, as `fold_network` builds it) or any other m (B dense).
fn net(p: usize, hidden: usize, k: usize, m: usize) -> FoldedNet {
    let h = hidden * k;
    let a: Vec<f64> = (0..p * h)
        .map(|i| ((i * 37 % 101) as f64 / 50.0) - 1.0)
        .collect();
    let c: Vec<f64> = (0..h).map(|j| ((j * 13 % 7) as f64 / 7.0) - 0.5).collect();
    let b: Vec<f64> = (0..h * m)
        .map(|i| {
            if m == k && m > 1 && (i / m) / hidden != i % m {
                0.0 // member (i % m) reads only its own units
            } else {
                ((i * 29 % 31) as f64 / 31.0) - 0.5
            }
        })
        .collect();
    FoldedNet::new(&a, [p, h], &c, &b, [h, m], &vec![0.3; m]).unwrap()
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(1_000_000, |s| s.parse().expect("rows"));
    let threads: Vec<usize> = match std::env::args().nth(2) {
        Some(s) => s.split(',').map(|t| t.parse().expect("threads")).collect(),
        None => vec![1, 2],
    };
    for (name, p, hidden, k, m) in [
        ("paper 3 in, 8 hidden, K=1", 3, 8, 1, 1),
        ("paper 10 in, 8 hidden, K=1", 10, 8, 1, 1),
        ("3 in, 8 hidden, K=5 mean", 3, 8, 5, 1),
        ("3 in, 8 hidden, K=5 members", 3, 8, 5, 5),
        ("v2-like 12 in, 16 hidden, K=5 mean", 12, 16, 5, 1),
        ("shipped v2 18 in, 32 hidden, K=5 mean", 18, 32, 5, 1),
        ("shipped v2 18 in, 32 hidden, K=5 members", 18, 32, 5, 5),
    ] {
        if std::env::args().nth(3).is_some_and(|f| !name.contains(&f)) {
            continue;
        }
        let f = net(p, hidden, k, m);
        let x: Vec<f64> = (0..n * p)
            .map(|i| ((i * 7919 % 1000) as f64) / 500.0 - 1.0)
            .collect();
        let mut y = vec![0.0; n * m];
        for kern in Kernel::available() {
            for &t in &threads {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .unwrap();
                let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
                for _ in 0..5 {
                    let (w0, c0) = (Instant::now(), cpu_seconds());
                    pool.install(|| f.forward_with(kern, true, &x, &mut y).unwrap());
                    wall = wall.min(w0.elapsed().as_secs_f64());
                    cpu = cpu.min(cpu_seconds() - c0);
                }
                println!(
                    "{name:<36} {kern:<8?} {t} thr  {:.3e} rows/s wall  {:.3e} rows/CPU-s",
                    n as f64 / wall,
                    n as f64 / cpu
                );
            }
        }
    }
}
