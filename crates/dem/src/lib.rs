//! gravelbed-dem: the pure-Rust Discrete Element engine of gravelbed.
//!
//! Spheres with translation and rotation, Hertz–Mindlin contacts with the tangential history
//! model of LIGGGHTS (`gran model hertz tangential history`), optional rolling resistance
//! (`cdt`, `epsd`), box and cylinder containers with vibrating walls, buoyancy and drag in
//! still water, random sequential insertion, exact checkpoints. Deterministic for any number
//! of rayon threads (run it inside `rayon::ThreadPool::install` to choose the count).

pub mod checkpoint;
pub mod config;
pub mod contact;
pub mod error;
pub mod fluid;
pub mod insert;
pub mod integrate;
pub mod material;
pub mod neighbors;
pub mod particles;
pub mod periodic;
pub mod pipeline;
pub mod rng;
pub mod walls;

pub use config::{
    Axis, Container, FluidParams, MaterialParams, Region, RollingModel, SimConfig, Vibration,
};
pub use error::DemError;
pub use material::rayleigh_time;
pub use particles::ParticleSet;
pub use pipeline::{max_time_step, PhaseSeconds, Simulation, Stats};

/// Version of the engine crate (recorded in snapshot provenance).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
