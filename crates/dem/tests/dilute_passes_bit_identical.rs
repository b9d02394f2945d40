//! The dilute passes (a touch flag per pair, no zero force stored for the pairs out of reach)
//! give the bits of the dense passes (every pair's force stored and gathered): a pour of mixed
//! sizes through its dilute free fall into a dense bed, under vibration, with and without the
//! epsd rolling model (its pair-by-pair law writes both), on 1 and 2 threads, each mode forced
//! for the whole run and chosen per evaluation (the default). Tolerance: exact equality of every
//! f64 bit of the checkpoint.
mod common;
use common::*;
use gravelbed_dem::{Container, Region, RollingModel, Simulation};

fn run(threads: usize, rolling: RollingModel, mode: Option<bool>) -> Vec<u8> {
    let mut cfg = config(material(0.4, 0.35), 3e-5);
    cfg.container = Container::Box {
        lo: [0.0; 3],
        hi: [0.06, 0.06, 0.3],
        open_top: true,
        periodic: Vec::new(),
    };
    cfg.gravity = [0.0, 0.0, -9.81];
    cfg.rolling_model = rolling;
    cfg.materials[0].rolling_friction = 0.1;
    cfg.materials[0].rolling_damping = 0.3;
    let mut sim = Simulation::new(cfg).unwrap();
    sim.force_pass_mode(mode);
    let n = 1500;
    let radii: Vec<f64> = (0..n)
        .map(|k| if k % 4 == 0 { 0.004 } else { 0.0015 })
        .collect();
    // the lower 0.12 m: a dilute start that turns dense within the run
    let region = Region::Box {
        lo: [0.0; 3],
        hi: [0.06, 0.06, 0.12],
    };
    sim.insert_random(&radii, &vec![0; n], &region, 2000, [0.0; 3])
        .unwrap();
    pour_then_vibrate(&mut sim, threads, 1500, 300)
}

#[test]
fn dilute_and_dense_passes_give_the_same_bits() {
    for rolling in [RollingModel::None, RollingModel::Epsd] {
        let dense = run(1, rolling, Some(false));
        for (threads, mode) in [(1, Some(true)), (2, Some(true)), (1, None), (2, None)] {
            let got = run(threads, rolling, mode);
            assert!(
                got == dense,
                "{mode:?} on {threads} threads differs from the dense passes ({rolling:?})"
            );
        }
    }
}
