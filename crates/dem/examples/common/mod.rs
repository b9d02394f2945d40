//! Set-up shared by the speed examples (`bed_speed`, `mix_speed`, `pour_speed`) and the `pour`
//! bench: the Table-1 material, the open-top box configuration, the uniform 8 mm pour, the
//! checkpoint cache for settled beds and the best-of-3 timing of a settled bed.
//! Examples use it with `mod common;`, the bench with
//! `#[path = "../examples/common/mod.rs"] mod common;`.
// each user needs only part of this module
#![allow(dead_code)]

use gravelbed_dem::{Container, MaterialParams, Region, RollingModel, SimConfig, Simulation};
use std::time::Instant;

/// Time step of the uniform 8 mm beds, s.
pub const DT_8MM: f64 = 5e-5;

/// Steps of the uniform 8 mm pour: 0.5 s at [`DT_8MM`], by which the bed has settled.
pub const POUR_STEPS: u64 = 10_000;

/// Height of the container and of the pour region, m.
pub const BOX_HEIGHT: f64 = 0.5;

/// Table-1 gravel: E 5e6 Pa, nu 0.45, e 0.4, mu 0.35, rho 2350 kg/m^3, no rolling resistance.
pub fn table1_material() -> MaterialParams {
    MaterialParams::table1()
}

/// One Table-1 material (also the walls') in an open-top box `side` x `side` x [`BOX_HEIGHT`] m
/// with its corner at the origin, gravity -9.81 m/s^2 along z, no fluid, time step `dt` s.
pub fn box_config(side: f64, dt: f64) -> SimConfig {
    SimConfig {
        materials: vec![table1_material()],
        wall_material: 0,
        rolling_model: RollingModel::None,
        container: Container::Box {
            lo: [0.0; 3],
            hi: [side, side, BOX_HEIGHT],
            open_top: true,
            periodic: Vec::new(),
        },
        gravity: [0.0, 0.0, -9.81],
        fluid: None,
        dt,
        seed: 1,
        limit_force: false,
        max_overlap_fraction: None,
        skin: None,
    }
}

/// Side of the box, m, for `n` uniform 8 mm grains: 0.1 m for 2000, same bed depth for any `n`.
pub fn side_8mm(n: usize) -> f64 {
    0.1 * (n as f64 / 2000.0).sqrt()
}

/// A rayon pool of `threads` threads.
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// `n` uniform 8 mm grains (radius 4 mm) inserted at random, at rest, over the whole box of
/// [`side_8mm`]`(n)` ([`box_config`] with [`DT_8MM`]); not yet run. Also returns how many
/// grains were inserted.
pub fn uniform_8mm_pour(n: usize) -> (Simulation, usize) {
    let side = side_8mm(n);
    let mut sim = Simulation::new(box_config(side, DT_8MM)).unwrap();
    let region = Region::Box {
        lo: [0.0; 3],
        hi: [side, side, BOX_HEIGHT],
    };
    let k = sim
        .insert_random(&vec![0.004; n], &vec![0; n], &region, 5000, [0.0; 3])
        .unwrap();
    (sim, k)
}

/// The bed cached as checkpoint `name` in the temp directory, or `build()` written there when
/// it is missing or unreadable.
pub fn cached_bed(name: &str, build: impl FnOnce() -> Simulation) -> Simulation {
    let path = std::env::temp_dir().join(name);
    if let Ok(b) = std::fs::read(&path) {
        if let Ok(s) = Simulation::restore(&b) {
            return s;
        }
    }
    let sim = build();
    std::fs::write(&path, sim.checkpoint()).unwrap();
    sim
}

/// CPU seconds of this process (utime + stime from /proc/self/stat; Linux only, 0 elsewhere).
pub fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    let after = &stat[stat.rfind(')').unwrap_or(0) + 2..];
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = f[11].parse::<f64>().unwrap_or(0.0) + f[12].parse::<f64>().unwrap_or(0.0);
    ticks / 100.0
}

/// Positional argument `i` of the command line, or `default` when absent or unparsable.
pub fn arg<T: std::str::FromStr>(i: usize, default: T) -> T {
    std::env::args()
        .nth(i)
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Runs `steps` steps from `base` three times on `threads` threads, each from a fresh restore,
/// and prints the best wall-clock and CPU-time rates in particle-steps/s with the contact
/// counts and per-phase seconds of the last run. `what` follows the grain count in the first
/// line (e.g. " (binary 10 mm + 1.4 mm)", or "").
pub fn settled_speed(base: &Simulation, threads: usize, steps: u64, what: &str) {
    let bytes = base.checkpoint();
    let pool = pool(threads);
    let mut best = f64::INFINITY;
    let mut best_cpu = f64::INFINITY;
    let mut sim = Simulation::restore(&bytes).unwrap();
    for _ in 0..3 {
        sim = Simulation::restore(&bytes).unwrap();
        let t = Instant::now();
        let c = cpu_seconds();
        pool.install(|| sim.run(steps)).unwrap();
        best = best.min(t.elapsed().as_secs_f64());
        best_cpu = best_cpu.min(cpu_seconds() - c);
    }
    let st = sim.stats();
    println!(
        "{} grains{what}, {threads} threads: settled bed {:.3e} particle-steps/s (best of 3 x {steps} steps; {} contacts, \
         {} pairs, {} wall contacts)",
        sim.len(),
        sim.len() as f64 * steps as f64 / best,
        st.n_contacts,
        st.n_pairs,
        st.n_wall_contacts
    );
    println!(
        "CPU time: {:.3e} particle-steps per CPU-second (load-independent estimate of one core)",
        sim.len() as f64 * steps as f64 / best_cpu
    );
    println!("seconds per phase: {:.3?}", st.seconds);
}
