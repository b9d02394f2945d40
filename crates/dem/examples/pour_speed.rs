//! Particle-steps per second of a uniform 8 mm pour (Table-1 materials) and of the settled bed.
//! `cargo run --release --example pour_speed -- [n_grains] [threads]`
mod common;

use common::{arg, pool, uniform_8mm_pour, POUR_STEPS};
use std::time::Instant;

fn main() {
    let n: usize = arg(1, 2000);
    let threads: usize = arg(2, 2);
    let (mut sim, k) = uniform_8mm_pour(n);
    let pool = pool(threads);
    let t = Instant::now();
    pool.install(|| sim.run(POUR_STEPS)).unwrap();
    let pour = t.elapsed().as_secs_f64();
    let b0 = sim.stats().neighbor_builds;
    let t = Instant::now();
    pool.install(|| sim.run(4000)).unwrap();
    let bed = t.elapsed().as_secs_f64();
    let st = sim.stats();
    println!(
        "{k} grains, {threads} threads: pour (0.5 s) {:.3e} particle-steps/s; settled bed {:.3e} particle-steps/s \
         ({} contacts, {} pairs, {} rebuilds in 4000 steps, KE {:.2e} J)",
        k as f64 * POUR_STEPS as f64 / pour,
        k as f64 * 4000.0 / bed,
        st.n_contacts,
        st.n_pairs,
        st.neighbor_builds - b0,
        sim.kinetic_energy()
    );
    println!("seconds per phase: {:.3?}", st.seconds);
}
