//! The three peer-benchmark cases (`benchmarks/peers.py`: uniform, binary014, binary005), scaled
//! down, for instruction counts (callgrind) and before/after comparisons.
//!
//! `case_speed prep CASE SCALE STEPS CK` — build the start state as peers.py does (coarse grains
//! then fines by random sequential insertion, seed 7), run STEPS steps on 2 threads, write the
//! checkpoint CK.
//! `case_speed run CK STEPS THREADS [WARM]` — restore CK, run WARM steps (default 0, not
//! measured: warms the caches; before bc991ef the wall loop could not skip grains far from the
//! walls until the first list build after a restore, which WARM also covered), then STEPS
//! steps (the part to profile: `measured`), print particle-steps/s, builds, pairs and a hash of
//! the final state in id order (equal hashes = bit-identical results).
//! `GB_SKIN_FRAC=1.0` (prep): skin = 1.0 x the smallest radius instead of the engine's default.
//! `GB_EPSD=1` (prep): epsd rolling resistance (mu_r 0.1, damping 0.3).
//! `GB_PASS_MODE=dilute|dense` (run): force the passes' mode (`Simulation::force_pass_mode`)
//! instead of choosing it per evaluation; the same bits either way.
//! `GB_TWO_PASSES=1` (run): two passes over the bed in every evaluation instead of the one
//! sweep over chunks (`Simulation::force_two_passes`); the same bits either way.
//! SCALE multiplies the number of coarse grains (box side scaled by sqrt(SCALE), same depth).
mod common;

use common::{arg, pool, table1_material};
use gravelbed_dem::{Container, Region, RollingModel, SimConfig, Simulation};
use std::time::Instant;

struct Case {
    d_coarse: f64,
    d_fine: f64,
    fines: f64,
    n_coarse: usize,
    side: f64,
    height: f64,
    fill: f64,
    dt: f64,
}

fn case(name: &str) -> Case {
    match name {
        "uniform" => Case {
            d_coarse: 0.008,
            d_fine: 0.0,
            fines: 0.0,
            n_coarse: 4000,
            side: 0.1,
            height: 0.6,
            fill: 0.45,
            dt: 5e-5,
        },
        "binary014" => Case {
            d_coarse: 0.010,
            d_fine: 0.0014,
            fines: 0.30,
            n_coarse: 100,
            side: 0.06,
            height: 0.2,
            fill: 0.075,
            dt: 1e-5,
        },
        "binary005" => Case {
            d_coarse: 0.010,
            d_fine: 0.0005,
            fines: 0.05,
            n_coarse: 50,
            side: 0.05,
            height: 0.2,
            fill: 0.05,
            dt: 5e-6,
        },
        _ => panic!("case must be uniform, binary014 or binary005"),
    }
}

fn start(name: &str, scale: f64) -> Simulation {
    let c = case(name);
    let nc = (c.n_coarse as f64 * scale).round() as usize;
    let side = c.side * scale.sqrt();
    let binary = c.d_fine > 0.0;
    // GB_EPSD=1: epsd rolling resistance (mu_r 0.1, damping 0.3) instead of none
    let epsd = std::env::var("GB_EPSD").is_ok_and(|v| v == "1");
    let mut mat = table1_material();
    if epsd {
        mat.rolling_friction = 0.1;
        mat.rolling_damping = 0.3;
    }
    let cfg = SimConfig {
        materials: vec![mat; if binary { 2 } else { 1 }],
        wall_material: 0,
        rolling_model: if epsd {
            RollingModel::Epsd
        } else {
            RollingModel::None
        },
        container: Container::Box {
            lo: [0.0; 3],
            hi: [side, side, c.height],
            open_top: true,
            periodic: Vec::new(),
        },
        gravity: [0.0, 0.0, -9.81],
        fluid: None,
        dt: c.dt,
        seed: 7,
        limit_force: false,
        max_overlap_fraction: Some(1.5),
        // GB_SKIN_FRAC: Verlet skin as a fraction of the smallest radius (default: the engine's)
        skin: std::env::var("GB_SKIN_FRAC")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
            .map(|f| f * 0.5 * if binary { c.d_fine } else { c.d_coarse }),
    };
    let mut sim = Simulation::new(cfg).unwrap();
    let region = Region::Box {
        lo: [0.0; 3],
        hi: [side, side, c.fill],
    };
    let got = sim
        .insert_random(
            &vec![c.d_coarse / 2.0; nc],
            &vec![0; nc],
            &region,
            5000,
            [0.0; 3],
        )
        .unwrap();
    assert_eq!(got, nc);
    if binary {
        let nf = (c.fines / (1.0 - c.fines) * nc as f64 * c.d_coarse.powi(3) / c.d_fine.powi(3))
            .round() as usize;
        let got = sim
            .insert_random(
                &vec![c.d_fine / 2.0; nf],
                &vec![1; nf],
                &region,
                5000,
                [0.0; 3],
            )
            .unwrap();
        assert_eq!(got, nf);
    }
    sim
}

#[inline(never)]
fn measured(sim: &mut Simulation, steps: u64) {
    sim.run(steps).unwrap();
}

/// FNV-1a over the bits of position, velocity and angular velocity in id order.
fn state_hash(sim: &Simulation) -> u64 {
    let p = sim.particles();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for i in p.id_order() {
        for a in [p.x[i], p.v[i], p.omega[i]] {
            for c in a {
                h ^= c.to_bits();
                h = h.wrapping_mul(0x100_0000_01b3);
            }
        }
    }
    h
}

fn main() {
    let mode: String = arg(1, String::from("run"));
    if mode == "prep" {
        let name: String = arg(2, String::from("uniform"));
        let scale: f64 = arg(3, 1.0);
        let steps: u64 = arg(4, 0);
        let ck: String = arg(5, String::from("case.ck"));
        let mut sim = start(&name, scale);
        pool(2).install(|| sim.run(steps)).unwrap();
        std::fs::write(&ck, sim.checkpoint()).unwrap();
        println!(
            "{} grains, {} steps, hash {:016x}",
            sim.len(),
            sim.step(),
            state_hash(&sim)
        );
        return;
    }
    let ck: String = arg(2, String::from("case.ck"));
    let steps: u64 = arg(3, 1000);
    let threads: usize = arg(4, 1);
    let warm: u64 = arg(5, 0);
    let mut sim = Simulation::restore(&std::fs::read(&ck).unwrap()).unwrap();
    match std::env::var("GB_PASS_MODE").as_deref() {
        Ok("dilute") => sim.force_pass_mode(Some(true)),
        Ok("dense") => sim.force_pass_mode(Some(false)),
        Ok(other) => panic!("GB_PASS_MODE={other}: give dilute or dense"),
        Err(_) => {}
    }
    sim.force_two_passes(std::env::var("GB_TWO_PASSES").is_ok_and(|v| v == "1"));
    if warm > 0 {
        pool(threads).install(|| sim.run(warm)).unwrap();
    }
    let b0 = sim.stats().neighbor_builds;
    let t = Instant::now();
    pool(threads).install(|| measured(&mut sim, steps));
    let secs = t.elapsed().as_secs_f64();
    let st = sim.stats();
    println!(
        "{} grains, {steps} steps, {threads} threads: {:.3e} particle-steps/s, {:.1} ns per particle-step; \
         {} builds, {} pairs, {} contacts; hash {:016x}",
        sim.len(),
        sim.len() as f64 * steps as f64 / secs,
        secs * 1e9 / (sim.len() as f64 * steps as f64),
        st.neighbor_builds - b0,
        st.n_pairs,
        st.n_contacts,
        state_hash(&sim)
    );
    println!("seconds per phase: {:.3?}", st.seconds);
}
