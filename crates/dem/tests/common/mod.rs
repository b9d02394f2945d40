//! Shared helpers of the physics tests.
#![allow(dead_code)]

use gravelbed_dem::{Container, MaterialParams, RollingModel, SimConfig, Simulation, Vibration};

/// Table-1 gravel: E 5e6 Pa, nu 0.45, mu 0.35, e 0.4, rho 2350.
pub fn gravel() -> MaterialParams {
    MaterialParams::table1()
}

pub fn material(e: f64, mu: f64) -> MaterialParams {
    MaterialParams {
        restitution: e,
        friction: mu,
        ..gravel()
    }
}

/// A large closed box, no gravity.
pub fn config(mat: MaterialParams, dt: f64) -> SimConfig {
    SimConfig {
        materials: vec![mat],
        wall_material: 0,
        rolling_model: RollingModel::None,
        container: Container::Box {
            lo: [-1.0; 3],
            hi: [1.0; 3],
            open_top: false,
            periodic: Vec::new(),
        },
        gravity: [0.0, 0.0, 0.0],
        fluid: None,
        dt,
        seed: 7,
        limit_force: false,
        max_overlap_fraction: None,
        skin: None,
    }
}

/// Effective modulus of two identical materials.
pub fn y_eff(m: &MaterialParams) -> f64 {
    m.youngs_modulus / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio))
}

pub fn sphere_mass(r: f64, rho: f64) -> f64 {
    rho * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

/// Run a 1-thread pool (tests run in parallel; keep them from oversubscribing).
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Runs `sim` for `pour_steps` on `threads` threads, then with the walls vibrating along z (1 mm,
/// 0.06 s) for `vibrate_steps`, and returns its checkpoint: the run of the bit-identity tests.
pub fn pour_then_vibrate(
    sim: &mut Simulation,
    threads: usize,
    pour_steps: u64,
    vibrate_steps: u64,
) -> Vec<u8> {
    let pool = pool(threads);
    pool.install(|| sim.run(pour_steps)).unwrap();
    sim.set_vibration(Some(Vibration {
        axis: [0.0, 0.0, 1.0],
        amplitude: 0.001,
        period: 0.06,
    }));
    pool.install(|| sim.run(vibrate_steps)).unwrap();
    sim.checkpoint()
}

/// A box container with the given periodic axes.
pub fn periodic_box(
    lo: [f64; 3],
    hi: [f64; 3],
    open_top: bool,
    axes: &[gravelbed_dem::Axis],
) -> Container {
    Container::Box {
        lo,
        hi,
        open_top,
        periodic: axes.to_vec(),
    }
}

/// Total linear momentum of the particles, kg m/s.
pub fn momentum(sim: &gravelbed_dem::Simulation) -> [f64; 3] {
    let p = sim.particles();
    let mut s = [0.0; 3];
    for (v, m) in p.v.iter().zip(&p.mass) {
        for d in 0..3 {
            s[d] += m * v[d];
        }
    }
    s
}

/// A small periodic pour in a 24 x 24 mm box periodic in x and y (binary 3 / 1.5 mm radii,
/// Table-1 grains under gravity), for the determinism tests.
pub fn periodic_pour(n: usize) -> gravelbed_dem::Simulation {
    use gravelbed_dem::{Axis, Region, RollingModel, Simulation};
    let mut cfg = config(material(0.4, 0.35), 3e-5);
    cfg.container = periodic_box([0.0; 3], [0.024, 0.024, 0.2], true, &[Axis::X, Axis::Y]);
    cfg.gravity = [0.0, 0.0, -9.81];
    cfg.rolling_model = RollingModel::Epsd;
    cfg.materials[0].rolling_friction = 0.1;
    cfg.materials[0].rolling_damping = 0.3;
    let mut sim = Simulation::new(cfg).unwrap();
    let radii: Vec<f64> = (0..n)
        .map(|k| if k % 4 == 0 { 0.003 } else { 0.0015 })
        .collect();
    let region = Region::Box {
        lo: [0.0, 0.0, 0.0],
        hi: [0.024, 0.024, 0.2],
    };
    let placed = sim
        .insert_random(&radii, &vec![0; n], &region, 2000, [0.1, -0.05, -0.3])
        .unwrap();
    assert_eq!(placed, n, "the test pour did not fit");
    sim
}
