//! What a checkpoint holds: the serialisable [`State`] (its field order is the bincode format
//! of checkpoints), the public [`Stats`] and [`PhaseSeconds`], and the copy of the live pair list into the state
//! before a save.

use super::Simulation;
use crate::config::{SimConfig, Vibration};
use crate::contact::ContactHistory;
use crate::error::DemError;
use crate::particles::ParticleSet;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// Counters and diagnostics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Number of particles.
    pub n_particles: usize,
    /// Pairs in the Verlet list.
    pub n_pairs: usize,
    /// Touching particle pairs at the last force evaluation.
    pub n_contacts: usize,
    /// Touching particle–wall contacts at the last force evaluation.
    pub n_wall_contacts: usize,
    /// Neighbour list builds so far.
    pub neighbor_builds: u64,
    /// Largest overlap / min(Ri, Rj) at the last force evaluation.
    pub max_overlap_ratio: f64,
    /// Verlet skin of the current list, m.
    pub skin: f64,
    /// Steps done.
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    /// Wall-clock seconds per phase of the step, spent in this process (not checkpointed).
    pub seconds: PhaseSeconds,
}

/// Wall-clock seconds per phase of the step, summed over the steps run in this process (not
/// checkpointed: a restored simulation starts from zero).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseSeconds {
    /// First half kick and drift, when not already done by the previous step's gather pass.
    pub integrate: f64,
    /// Neighbour-list rebuilds (sort, grid, history carry-over).
    pub neighbors: f64,
    /// The pair pass: the contact law of every listed pair.
    pub pairs: f64,
    /// The per-particle pass: pair forces gathered, body forces, walls, final kick, state
    /// checks and the fused first half kick and drift of the next step.
    pub gather_walls: f64,
}

impl PhaseSeconds {
    /// (name, seconds) per phase in step order; the names are the keys of the binding's
    /// `stats()["seconds"]` (read by `benchmarks/phases.py`).
    pub fn named(&self) -> [(&'static str, f64); 4] {
        [
            ("integrate", self.integrate),
            ("neighbors", self.neighbors),
            ("pairs", self.pairs),
            ("gather_walls", self.gather_walls),
        ]
    }
}

/// Serialisable state (everything but caches); see [`crate::checkpoint`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct State {
    /// Stored as JSON text: bincode cannot read serde's internally tagged enums (`Container`).
    #[serde(with = "crate::checkpoint::json_text")]
    pub cfg: SimConfig,
    pub particles: ParticleSet,
    pub next_id: u64,
    pub step: u64,
    pub rng: Rng,
    pub vibration: Option<Vibration>,
    pub vib_start: f64,
    pub base_offset: [f64; 3],
    pub pair_offsets: Vec<usize>,
    pub pair_partners: Vec<u32>,
    /// Pair histories, filled only in a saved state (live: `Simulation::shear`, `roll`).
    pub hist: Vec<ContactHistory>,
    pub wall_hist: Vec<ContactHistory>,
    pub x_build: Vec<[f64; 3]>,
    pub skin_used: f64,
    pub needs_rebuild: bool,
    pub forces_valid: bool,
    pub neighbor_builds: u64,
    pub n_contacts: usize,
    pub n_wall_contacts: usize,
    pub max_overlap_ratio: f64,
    pub last_insert_step: u64,
    pub rebuilds_since_sort: u64,
    pub failed: Option<DemError>,
}

impl Simulation {
    /// Copy the list into the serialisable state (before a checkpoint).
    pub(crate) fn state_for_save(&self) -> State {
        let mut s = self.s.clone();
        s.pair_offsets = self.pairs.offsets.clone();
        s.pair_partners = self.pairs.partners.clone();
        s.hist = (0..self.shear.len())
            .map(|k| ContactHistory {
                shear: self.shear[k],
                roll: self.roll.get(k).copied().unwrap_or_default(),
            })
            .collect();
        s
    }
}
