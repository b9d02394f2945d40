//! The wall contacts evaluated four at a time on lanes (the default without epsd) give the bits
//! of the scalar wall law, contact by contact: a pour of mixed sizes and two materials (the
//! walls of a third) into a box and into a cylinder, through its impacts into a bed resting and
//! sliding on the walls, then with the walls vibrating (a moving wall), with and without the cdt
//! rolling model and the force limit, on 1 and 2 threads. Tolerance: exact equality of every
//! f64 bit of the checkpoint (positions, velocities, forces, wall histories). And the same
//! verdict when grains hit a wall too fast for the time step: the same grain named (of five
//! equally bad ones, the first) with the same numbers, by the severity test and by the overlap
//! limit.
mod common;
use common::*;
use gravelbed_dem::{Container, Region, RollingModel, Simulation};

fn run(threads: usize, cylinder: bool, rolling: RollingModel, scalar: bool) -> Vec<u8> {
    let mut cfg = config(material(0.4, 0.35), 2e-5);
    let mut fine = material(0.6, 0.5);
    fine.youngs_modulus = 6e6;
    let mut wall = material(0.3, 0.25);
    wall.youngs_modulus = 8e6;
    cfg.materials = vec![cfg.materials[0].clone(), fine, wall];
    cfg.wall_material = 2;
    cfg.container = if cylinder {
        Container::Cylinder {
            center: [0.03, 0.03],
            radius: 0.03,
            z_lo: 0.0,
            z_hi: 0.3,
            open_top: true,
        }
    } else {
        Container::Box {
            lo: [0.0; 3],
            hi: [0.06, 0.06, 0.3],
            open_top: true,
            periodic: Vec::new(),
        }
    };
    cfg.gravity = [0.0, 0.0, -9.81];
    cfg.rolling_model = rolling;
    cfg.limit_force = rolling == RollingModel::Cdt;
    for m in &mut cfg.materials {
        m.rolling_friction = 0.1;
    }
    let mut sim = Simulation::new(cfg).unwrap();
    sim.force_scalar_walls(scalar);
    let n = 600;
    let radii: Vec<f64> = (0..n)
        .map(|k| if k % 4 == 0 { 0.004 } else { 0.0015 })
        .collect();
    let mats: Vec<u32> = (0..n).map(|k| u32::from(k % 4 != 0)).collect();
    // inside the cylinder's square: the same start in both containers
    let region = Region::Box {
        lo: [0.01, 0.01, 0.0],
        hi: [0.05, 0.05, 0.2],
    };
    let placed = sim
        .insert_random(&radii, &mats, &region, 2000, [0.0, 0.0, -1.5])
        .unwrap();
    assert_eq!(placed, n);
    pool(threads).install(|| sim.run(6000)).unwrap();
    // the pour exercises what it should: a bed on the floor and against the side walls
    assert!(sim.stats().n_wall_contacts > 40, "{:?}", sim.stats());
    pour_then_vibrate(&mut sim, threads, 0, 600)
}

#[test]
fn wall_lanes_and_the_scalar_wall_law_give_the_same_bits() {
    for cylinder in [false, true] {
        for rolling in [RollingModel::None, RollingModel::Cdt] {
            let scalar = run(1, cylinder, rolling, true);
            for threads in [1, 2] {
                let got = run(threads, cylinder, rolling, false);
                assert!(
                    got == scalar,
                    "lanes on {threads} threads differ from the scalar walls \
                     (cylinder {cylinder}, {rolling:?})"
                );
            }
        }
    }
}

/// The step at which grains hit the floor of a box too fast for the time step, and the error it
/// gives: which grain, and the diagnosis with its numbers.
fn blow_up(scalar: bool, overlap_limit: Option<f64>) -> String {
    let mut cfg = config(material(0.4, 0.35), 1e-5);
    cfg.container = Container::Box {
        lo: [0.0; 3],
        hi: [0.1, 0.1, 0.1],
        open_top: true,
        periodic: Vec::new(),
    };
    cfg.max_overlap_fraction = overlap_limit;
    let mut sim = Simulation::new(cfg).unwrap();
    sim.force_scalar_walls(scalar);
    // five grains side by side, the same height above the floor and the same speed down:
    // equally bad contacts (the verdict must name the first), then one grain deeper
    let r = 0.002;
    let mut pos: Vec<[f64; 3]> = (0..5)
        .map(|k| [0.01 + 0.01 * k as f64, 0.05, r + 1e-4])
        .collect();
    pos.push([0.07, 0.05, r + 5e-4]);
    let vel = vec![[0.0, 0.0, -150.0]; pos.len()];
    sim.add_particles(&pos, &vec![r; pos.len()], &vec![0; pos.len()], Some(&vel))
        .unwrap();
    format!("{:?}", sim.run(10).unwrap_err())
}

#[test]
fn wall_lanes_give_the_scalar_verdict_on_a_blow_up() {
    for limit in [None, Some(0.3)] {
        let scalar = blow_up(true, limit);
        assert!(scalar.contains("BlowUp"), "{scalar}");
        assert_eq!(blow_up(false, limit), scalar, "limit {limit:?}");
    }
}
