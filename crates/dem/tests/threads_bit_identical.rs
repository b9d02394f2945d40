//! Results are bit-identical for 1, 2 and 4 threads: each pair force is computed once into a
//! per-pair buffer and gathered per particle in a fixed order, and all reductions are
//! order-independent (max / integer sums). A fused evaluation runs the pair and gather passes
//! as one sweep over chunks (`pipeline::sweep`: on one thread chunks of 1024 grains, on
//! several one chunk per thread, each thread's gathers waiting for the lower chunks' pair
//! passes), else as two passes over the whole bed (`Simulation::force_two_passes`): this
//! holds the sweep, on one and on several threads, to the two passes' bits, also with every
//! chunk's gather split into its own blocks (right after its pair pass) and the others (after
//! the lower chunks'), which a thread does when a lower chunk is still being paired
//! (`Simulation::force_split_gathers`). Tolerance: exact equality of every f64 bit.
mod common;
use common::*;
use gravelbed_dem::{Container, Region, RollingModel, Simulation};

fn run(threads: usize, rolling: RollingModel, two_passes: bool, split: bool) -> Vec<u8> {
    let mut cfg = config(material(0.4, 0.35), 3e-5);
    cfg.container = Container::Cylinder {
        center: [0.0, 0.0],
        radius: 0.04,
        z_lo: 0.0,
        z_hi: 0.3,
        open_top: true,
    };
    cfg.gravity = [0.0, 0.0, -9.81];
    cfg.rolling_model = rolling;
    cfg.materials[0].rolling_friction = 0.1;
    cfg.materials[0].rolling_damping = 0.3;
    let mut sim = Simulation::new(cfg).unwrap();
    sim.force_two_passes(two_passes);
    sim.force_split_gathers(split);
    let n = 3000;
    let radii: Vec<f64> = (0..n)
        .map(|k| if k % 4 == 0 { 0.004 } else { 0.0015 })
        .collect();
    let region = Region::Cylinder {
        center: [0.0, 0.0],
        radius: 0.04,
        z_lo: 0.0,
        z_hi: 0.3,
    };
    sim.insert_random(&radii, &vec![0; n], &region, 2000, [0.0; 3])
        .unwrap();
    pour_then_vibrate(&mut sim, threads, 300, 300)
}

#[test]
fn one_two_four_threads_identical() {
    for rolling in [RollingModel::None, RollingModel::Epsd] {
        let a = run(1, rolling, false, false);
        for (threads, two_passes, split) in [
            (1, false, true),
            (2, false, false),
            (2, false, true),
            (4, false, false),
            (2, true, false),
            (4, true, false),
        ] {
            let b = run(threads, rolling, two_passes, split);
            assert!(
                a == b,
                "1 vs {threads} threads differ ({rolling:?}, two passes: {two_passes}, \
                 split gathers: {split})"
            );
        }
    }
}
