//! A run restored from a checkpoint skips the wall work of grains far from every wall from its
//! first step (their clearances are recomputed from the checkpoint's list-build positions), and
//! stays bit for bit the uninterrupted run — in a settled box bed whose neighbour list is not
//! rebuilt after the restore (so the skip test runs on the restored clearances only), with the
//! walls vibrating (so a clearance taken against the wrong wall position would skip, or keep,
//! a real wall contact and change the state). Tolerance: exact equality of the final state.
mod common;
use common::*;
use gravelbed_dem::{Container, Region, Simulation, Vibration};

fn settled_box_bed() -> Simulation {
    let mut cfg = config(material(0.4, 0.5), 2e-5);
    cfg.container = Container::Box {
        lo: [0.0, 0.0, 0.0],
        hi: [0.05, 0.05, 0.1],
        open_top: true,
        periodic: Vec::new(),
    };
    cfg.gravity = [0.0, 0.0, -9.81];
    let mut sim = Simulation::new(cfg).unwrap();
    let n = 600;
    let radii: Vec<f64> = (0..n)
        .map(|k| if k % 4 == 0 { 0.003 } else { 0.002 })
        .collect();
    let region = Region::Box {
        lo: [0.0, 0.0, 0.0],
        hi: [0.05, 0.05, 0.1],
    };
    sim.insert_random(&radii, &vec![0; n], &region, 2000, [0.0; 3])
        .unwrap();
    pool(2).install(|| sim.run(25_000)).unwrap();
    sim
}

#[test]
fn restored_settled_bed_is_bit_identical() {
    let pool = pool(2);
    let mut a = settled_box_bed();
    // small enough that the list of the settled bed survives the continuation
    a.set_vibration(Some(Vibration {
        axis: [1.0, 0.0, 1.0],
        amplitude: 2e-6,
        period: 0.01,
    }));
    pool.install(|| a.run(300)).unwrap();
    let mut b = Simulation::restore(&a.checkpoint()).unwrap();
    let builds = b.stats().neighbor_builds;
    pool.install(|| a.run(400)).unwrap();
    pool.install(|| b.run(400)).unwrap();
    assert_eq!(
        b.stats().neighbor_builds,
        builds,
        "the first steps after the restore must run on the restored list (settle longer)"
    );
    pool.install(|| a.run(1100)).unwrap();
    pool.install(|| b.run(1100)).unwrap();
    assert!(a.stats().n_wall_contacts > 0, "the bed touches the walls");
    assert!(
        a.checkpoint() == b.checkpoint(),
        "states differ after restore"
    );
}
