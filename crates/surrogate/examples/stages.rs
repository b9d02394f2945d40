//! Cost of each stage of a prediction of the shipped sample-level surrogate, on realistic rows:
//!
//! ```text
//! python benchmarks/surrogate_case.py DIR          # the shipped model as raw float64 files
//! cargo run --release -p gravelbed-surrogate --example stages -- DIR [rows [stage [kernel [set [repeat]]]]]
//! ```
//!
//! `rows` (default 1e6) rows are drawn from the model's training rows (`set` = `train`, the
//! default: resampled; `mix`: convex mixtures of two, the protocol drawn anew, as
//! benchmarks/bench_surrogate.py draws them) with a fixed generator, then one stage runs once on
//! the calling thread: `network` (the ensemble-mean network, what `predict` evaluates),
//! `members` (the K member outputs), `checks` (the one-pass input checks), `domain` (the
//! flag-only applicability-domain search), `all` (the four), `separate` (what `predict` ran
//! before the fused pass: checks, range, domain flag and f32 network one after the other over
//! all rows), `predict` (the same in one pass over chunks, [`Predict`]; chunk rows from the
//! environment variable `PREDICT_CHUNK`, default [`predict::CHUNK_ROWS`]), `separate2` and
//! `predict2` (the same two on all cores: the global rayon pool), or `none` (only the row
//! generation, to subtract). `kernel`: `best` (default), `avx512`, `avx2`, `portable`.
//!
//! Instructions per stage, reproducible on a loaded machine (valgrind has no AVX-512, so under it
//! `best` is AVX2):
//!
//! ```text
//! valgrind --tool=callgrind --callgrind-out-file=OUT target/release/examples/stages DIR 100000 network best train 1
//! ```
//!
//! minus the same with `none`, divided by the rows. Without valgrind the example also prints the
//! wall-clock and CPU time of the stage (best of `repeat`, default 3), which is the only figure for AVX-512.
use gravelbed_surrogate::{
    check_inputs, predict, DomainIndex, FoldedNet, Kernel, Precision, Predict,
};
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

#[repr(C)]
struct Timespec {
    tv_sec: i64,
    tv_nsec: i64,
}
extern "C" {
    fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
}

/// CPU seconds used by this process (all threads; Linux CLOCK_PROCESS_CPUTIME_ID).
fn cpu_seconds() -> f64 {
    let mut t = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid out-pointer; clock 2 is CLOCK_PROCESS_CPUTIME_ID on Linux.
    unsafe { clock_gettime(2, &mut t) };
    t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64
}

fn read_f64(dir: &Path, name: &str) -> Vec<f64> {
    let b = std::fs::read(dir.join(format!("{name}.f64"))).expect("read a .f64 file");
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// xorshift64*: a fixed, fast generator (the rows must be the same in every run).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = Path::new(args.get(1).expect("DIR from benchmarks/surrogate_case.py"));
    let n: usize = args.get(2).map_or(1_000_000, |s| s.parse().expect("rows"));
    let stage = args.get(3).map_or("all", String::as_str);
    let kernel = match args.get(4).map_or("best", String::as_str) {
        "best" => Kernel::best(),
        "avx512" => Kernel::Avx512,
        "avx2" => Kernel::Avx2,
        "portable" => Kernel::Portable,
        k => panic!("unknown kernel {k}"),
    };
    let set = args.get(5).map_or("train", String::as_str);
    let repeat: usize = args.get(6).map_or(3, |s| s.parse().expect("repeat"));
    let meta: HashMap<String, String> = std::fs::read_to_string(dir.join("meta.txt"))
        .expect("meta.txt")
        .lines()
        .filter_map(|l| l.split_once(' '))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let get = |k: &str| meta[k].parse::<usize>().expect("a count in meta.txt");
    let (p, h, k, npts) = (get("inputs"), get("hidden"), get("members"), get("points"));
    let threshold: f64 = meta["threshold"].parse().unwrap();
    let tol: f64 = meta["tol"].parse().unwrap();
    let frac: Vec<usize> = meta["fraction_idx"]
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let (a, c) = (read_f64(dir, "A"), read_f64(dir, "c"));
    let mean_net = FoldedNet::new(
        &a,
        [p, h],
        &c,
        &read_f64(dir, "B_mean"),
        [h, 1],
        &read_f64(dir, "d_mean"),
    )
    .unwrap();
    let members = FoldedNet::new(
        &a,
        [p, h],
        &c,
        &read_f64(dir, "B_members"),
        [h, k],
        &read_f64(dir, "d_members"),
    )
    .unwrap();
    let index = DomainIndex::new(
        &read_f64(dir, "points"),
        [npts, p],
        &read_f64(dir, "mean"),
        &read_f64(dir, "scale"),
        &read_f64(dir, "lo"),
        &read_f64(dir, "hi"),
        threshold,
    )
    .unwrap();
    let train = read_f64(dir, "train_x");
    let (range_lo, range_hi) = (read_f64(dir, "range_lo"), read_f64(dir, "range_hi"));
    let chunk: usize = std::env::var("PREDICT_CHUNK").map_or(predict::CHUNK_ROWS, |s| {
        s.parse().expect("PREDICT_CHUNK rows")
    });
    let fused = Predict {
        net: &mean_net,
        precision: Precision::F32,
        fraction_idx: &frac,
        tol,
        range: Some((&range_lo, &range_hi)),
        domain: Some(&index),
    };
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut x = vec![0.0; n * p];
    for row in x.chunks_exact_mut(p) {
        let i = (rng.next() % npts as u64) as usize;
        let ra = &train[i * p..(i + 1) * p];
        if set == "mix" {
            let j = (rng.next() % npts as u64) as usize;
            let rb = &train[j * p..(j + 1) * p];
            let lam = rng.uniform();
            for ((v, &xa), &xb) in row.iter_mut().zip(ra).zip(rb) {
                *v = lam * xa + (1.0 - lam) * xb;
            }
            row[p - 1] = (rng.next() % 2) as f64; // the protocol, drawn anew
        } else {
            row.copy_from_slice(ra);
        }
    }
    let mut y1 = vec![0.0; n];
    let mut yk = vec![0.0; n * k];
    let mut sink = 0.0;
    let mut run = |name: &str| match name {
        "network" => {
            mean_net.forward_with(kernel, false, &x, &mut y1).unwrap();
            sink += y1[n / 2];
        }
        "network32" => {
            mean_net
                .forward_precision(Precision::F32, kernel, false, &x, &mut y1)
                .unwrap();
            sink += y1[n / 2];
        }
        "members32" => {
            members
                .forward_precision(Precision::F32, kernel, false, &x, &mut yk)
                .unwrap();
            sink += yk[n / 2];
        }
        "members" => {
            members.forward_with(kernel, false, &x, &mut yk).unwrap();
            sink += yk[n / 2];
        }
        "checks" => {
            let s = check_inputs(&x, p, &frac, tol, false).unwrap();
            assert!(s.problem.is_none(), "{:?}", s.problem);
            sink += s.col_max[0];
        }
        "domain" => {
            let (_, inside) = index.inside_with(kernel, false, &x).unwrap();
            sink += inside.iter().filter(|&&b| b).count() as f64;
        }
        "flagstats" => {
            let (_, inside, st) = index.inside_stats(&x).unwrap();
            let ins = inside.iter().filter(|&&b| b).count();
            println!(
                "flag search: {} rows, {ins} inside, {} leaves of {}: {:.2} leaves/row, {} box rejects, \
                 {} decided by the first leaf",
                n,
                index.flag_leaves(),
                index.points(),
                st.leaves as f64 / st.rows as f64,
                st.box_rejects,
                st.first_leaf
            );
            println!(
                "lifted bounds after a first-leaf miss: {} certified inside, {} certified outside, \
                 {} exact distances; {} rows searched depth first",
                st.bound_inside, st.bound_outside, st.bound_exact, st.tree_rows
            );
            sink += ins as f64;
        }
        "error32" => {
            // max |F32 - F64| of the mean and the members over these rows
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n * k]);
            mean_net.forward_with(kernel, false, &x, &mut a).unwrap();
            mean_net
                .forward_precision(Precision::F32, kernel, false, &x, &mut y1)
                .unwrap();
            members.forward_with(kernel, false, &x, &mut b).unwrap();
            members
                .forward_precision(Precision::F32, kernel, false, &x, &mut yk)
                .unwrap();
            let err = |u: &[f64], v: &[f64]| {
                u.iter()
                    .zip(v)
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0, f64::max)
            };
            println!(
                "max |f32 - f64|: mean {:.3e}, members {:.3e}",
                err(&a, &y1),
                err(&b, &yk)
            );
        }
        "separate" => {
            let s = check_inputs(&x, p, &frac, tol, false).unwrap();
            assert!(s.problem.is_none(), "{:?}", s.problem);
            let within = s.col_min.iter().zip(&range_lo).all(|(v, l)| v >= l)
                && s.col_max.iter().zip(&range_hi).all(|(v, h)| v <= h);
            let (_, inside) = index.inside_with(kernel, false, &x).unwrap();
            mean_net
                .forward_precision(Precision::F32, kernel, false, &x, &mut y1)
                .unwrap();
            sink += y1[n / 2] + inside.iter().filter(|&&b| b).count() as f64 + f64::from(within);
        }
        "predict" => {
            let s = fused.run_with(kernel, false, chunk, &x, &mut y1).unwrap();
            assert!(s.checks.problem.is_none(), "{:?}", s.checks.problem);
            sink += y1[n / 2] + (n - s.outside_domain) as f64 + s.out_of_range as f64;
        }
        "separate2" => {
            // the separate calls, each in parallel on the global pool (all cores)
            let s = check_inputs(&x, p, &frac, tol, true).unwrap();
            assert!(s.problem.is_none(), "{:?}", s.problem);
            let (_, inside) = index.inside(&x).unwrap();
            mean_net
                .forward_precision(Precision::F32, kernel, true, &x, &mut y1)
                .unwrap();
            sink += y1[n / 2] + inside.iter().filter(|&&b| b).count() as f64;
        }
        "predict2" => {
            let s = fused.run_with(kernel, true, chunk, &x, &mut y1).unwrap();
            assert!(s.checks.problem.is_none(), "{:?}", s.checks.problem);
            sink += y1[n / 2] + (n - s.outside_domain) as f64;
        }
        "none" => {}
        s => panic!("unknown stage {s}"),
    };
    let stages: Vec<&str> = if stage == "all" {
        vec!["network", "members", "checks", "domain"]
    } else {
        vec![stage]
    };
    for s in stages {
        let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..repeat {
            let (w0, c0) = (Instant::now(), cpu_seconds());
            run(s);
            wall = wall.min(w0.elapsed().as_secs_f64());
            cpu = cpu.min(cpu_seconds() - c0);
        }
        println!(
            "{s:<8} {kernel:?} {set} {n} rows, 1 thread: {:.3e} rows/s wall, {:.3e} rows/CPU-s, {:.1} ns/row CPU",
            n as f64 / wall,
            n as f64 / cpu,
            1e9 * cpu / n as f64
        );
    }
    println!("(checksum {sink:.6e})");
}
