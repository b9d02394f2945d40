//! `Simulation`: state and the time step — the calculation sequence of the paper's Figure 3:
//!
//! 1. half kick and drift of every particle (velocity Verlet, [`integrate::initial`]);
//! 2. walls moved to the new time (vibration);
//! 3. neighbour list rebuilt when the two largest particle displacements since the last build
//!    sum to more than the skin ([`integrate::Top2`]; contact histories carried over to the new
//!    list);
//! 4. forces: each particle pair once (parallel over pairs, into a per-pair buffer), then per
//!    particle in a fixed order: body forces (gravity, buoyancy, drag), own pairs, reverse pairs,
//!    walls — so results are bit-identical for any number of threads;
//! 5. second half kick; blow-up checks (NaN/inf, escape from the container, overlap too large).
//!
//! Within one `run`, step 1 of the next step is done by the per-particle pass of step 4–5 (into
//! spare arrays swapped in at the next step; on a failing step the state is left exactly as
//! the unfused sequence leaves it): one pass over the particles less per step, same bits.
//!
//! Cost structure (steps 4–5 dominate): both force passes run over blocks of particles, one
//! rayon task per block with a plain loop inside (`PairPass` over blocks of about equal work,
//! owner rows + pairs; `GatherPass` over 128 grains), so that work stealing evens out the
//! threads on small beds too; the results never depend on the blocks. The pair loop
//! is monomorphised on the rolling model and history switch, and both passes have an AVX2 build
//! chosen at run time (the same IEEE operations in the same order, hence the same bits). Without
//! rolling history the pair law runs on lanes of four touching pairs (`pair_lanes`: each lane
//! the scalar law's operations, branches as selects), 4 pairs per instruction in the AVX2 build.
//! In a dilute bed (under a quarter of the listed pairs touching in the evaluation before) the
//! pair pass stores no zero force for the pairs out of reach but a 1-byte touch flag per pair,
//! and the gather pass reads a flagged pair's force and a zero slot for the others, so that a
//! free-falling bed larger than the caches does not pay a scattered 48-byte load per listed pair
//! (same sums, same bits; `tests/dilute_passes_bit_identical.rs`).
//! The wall loop skips particles that were farther than the largest displacement since the
//! last list build plus the wall displacement from every wall at that build and hold no wall
//! history.
//!
//! Default Verlet skin: 0.5 x the smallest radius present. The skin is an absolute distance, so
//! tying it to the small grains keeps the pair count of large grains low at size ratio 1:50
//! while the list still lasts several steps (a grain moves ~v dt per step, ~0.1 mm at 1 m/s and
//! dt = 1e-4 s, against skin = 2 mm for 4 mm grains). 0.5 beat 0.3 (the earlier default) by
//! 3-7 % of the instructions on the three peer-benchmark pours (fewer builds for a few more
//! pairs); 0.7 and 1.0 were no better overall (benchmarks/README.md).
//!
//! The files of this folder, one job each: `state` (what a checkpoint holds), `adding` (grains
//! in), `lists` (the Verlet list), `forces` (one force evaluation and its verdict) with its two
//! passes `pair_pass` and `gather_pass`, and `checks` (blow-up tests and their messages); this
//! file holds the `Simulation` itself and the time step.

mod adding;
mod checks;
mod forces;
mod gather_pass;
mod gather_walls;
mod lane_law;
mod lists;
mod pair_lanes;
mod pair_pass;
mod state;
mod sweep;

pub use checks::{INSERTION_OVERLAP_LIMIT, MAX_NORMAL_STEP_FRACTION};
pub(crate) use state::State;
pub use state::{PhaseSeconds, Stats};

use crate::config::{RollingModel, SimConfig, Vibration};
use crate::error::DemError;
use crate::integrate::{self, Top2};
use crate::material::{rayleigh_time, MaterialTable};
use crate::neighbors::{NeighborGrid, PairList};
use crate::particles::ParticleSet;
use crate::periodic::Periodic;
use crate::rng::Rng;
use crate::walls::{EscapeTest, Walls};
use lists::SORT_EVERY;
use pair_pass::PairForce;
use std::time::Instant;

/// Largest allowed time step as a fraction of the smallest particle's Rayleigh time.
pub const MAX_RAYLEIGH_FRACTION: f64 = 0.2;
/// Default skin as a fraction of the smallest radius.
pub const DEFAULT_SKIN_FRACTION: f64 = 0.5;

/// A DEM simulation.
pub struct Simulation {
    pub(crate) s: State,
    table: MaterialTable,
    walls: Walls,
    /// `walls` as planes when all are (a box container), for the contact pre-test.
    wall_planes: Option<Vec<crate::walls::Plane>>,
    escape: EscapeTest,
    /// The periodic axes of the container, if any (lab frame).
    periodic: Option<Periodic>,
    body_coef: Vec<f64>,
    grid: NeighborGrid,
    pairs: PairList,
    pair_i: Vec<u32>,
    rev_offsets: Vec<usize>,
    /// Reverse index: per partner j (rows `rev_offsets[j]..rev_offsets[j + 1]`), its pairs as
    /// [pair index, j] in pair order (the partner with each entry lets the gather pass run one
    /// flat loop over a block's entries).
    rev_pairs: Vec<[u32; 2]>,
    /// Slot 0 stays +0.0 (read for the pairs that did not touch, `pair_touch`); slot k + 1:
    /// pair k's share for the partner j (force on i, torque on j), written by the pair pass for
    /// the touching pairs only.
    pair_out: Vec<PairForce>,
    /// Per pair, 1 when it touched in the last pair pass, else 0: the gather pass reads the
    /// pair's `pair_out` entry only then, the zero slot otherwise (1 B a pair instead of a
    /// scattered 48 B load, for the many listed pairs of a dilute bed that do not touch).
    pair_touch: Vec<u8>,
    /// The dilute / dense choice of the passes forced (tests, benchmarks); None: by the touching
    /// fraction (`forces::DILUTE_BELOW`). Not physics: the same bits either way.
    pass_mode: Option<bool>,
    /// The scalar wall law forced for every contact (tests, benchmarks); false: the lane law
    /// where the rolling model allows it (`gather_walls`). Not physics: the same bits either way.
    scalar_walls: bool,
    /// Two passes forced for every evaluation (tests, benchmarks); false: one sweep where it
    /// pays (`sweep`). Not physics: the same bits either way.
    two_passes: bool,
    /// Every chunk of a sweep gathers its own blocks first and the others after, also where
    /// the lower chunks are paired already (tests: the split on any thread count); false: only
    /// where a lower chunk is not paired yet. Not physics: the same bits either way.
    split_gathers: bool,
    /// Owner starts of the pair-pass blocks of the current list (empty: not cut yet; emptied
    /// by `build_indices` whenever the list changes).
    block_starts: Vec<usize>,
    /// Chunk starts of the one-sweep evaluation (`sweep::cut_chunks`), cut in every fused
    /// evaluation (a few binary searches); kept only for its buffer.
    sweep_starts: Vec<usize>,
    /// Where a sweep on several threads cuts the bed, learnt from the chunks' times (speed
    /// only: not in a checkpoint, the results do not depend on it).
    sweep_balance: sweep::Balance,
    /// Whether a sweep runs on all the pool's threads or on one, learnt from the sweeps' times
    /// (speed only, like `sweep_balance`).
    sweep_spread: sweep::Spread,
    /// Shear history of each pair of the list (24 B per pair).
    shear: Vec<[f64; 3]>,
    /// epsd rolling-torque history of each pair; empty for the other rolling models, which
    /// have none (the pair pass then reads and writes half the history bytes).
    roll: Vec<[f64; 3]>,
    spare_pairs: PairList,
    spare_shear: Vec<[f64; 3]>,
    spare_roll: Vec<[f64; 3]>,
    /// Per particle, bit w set when the history of wall w may be non-zero (clear bit: the
    /// history is zero). Lets the wall loop skip the 48-byte history of walls far away instead
    /// of reading it every step. A cache rebuilt from `wall_hist` (see `build_wall_mask`).
    wall_mask: Vec<u8>,
    /// Per particle, distance of its surface from the nearest wall at the last neighbour-list
    /// build (`x_build`, walls at `off_build`), m. Between builds a particle moves at most
    /// `disp_bound`, so with the wall displacement since the build this bounds its wall
    /// distance from below and lets the wall loop skip particles far from every wall. Set at
    /// every build and on restore (`build_wall_gaps`); after an insertion its length no longer
    /// matches and nothing is skipped until the next build.
    wall_gap: Vec<f64>,
    /// Wall offset when `wall_gap` was computed (the last list build, or the restore), m.
    off_build: [f64; 3],
    /// Largest displacement of any particle since the last list build at the current
    /// positions, m (0 right after a build; infinite while unknown): the particle part of the
    /// wall-loop skip margin. Tighter than the bound the trigger allows (the skin).
    disp_bound: f64,
    /// Positions, velocities and angular velocities after the next step's first half kick and
    /// drift, prepared by the force pass of the step before within one `run` (see
    /// `compute_forces`); valid while `next_maxd2` is Some (their largest squared displacement
    /// since the list build).
    x_next: Vec<[f64; 3]>,
    v_next: Vec<[f64; 3]>,
    w_next: Vec<[f64; 3]>,
    next_maxd2: Option<Top2>,
    /// Id of the first grain added since the forces were last valid (None: none added in this
    /// process, e.g. after a restore; then every grain counts as added); see
    /// `insertion_overlap`.
    first_new_id: Option<u64>,
    seconds: PhaseSeconds,
}

/// The first `len` elements of `rest`, which keeps the others: carves a buffer into the
/// disjoint slices of the blocks or chunks that threads write.
fn split_front<'a, T>(rest: &mut &'a mut [T], len: usize) -> &'a mut [T] {
    let (a, r) = std::mem::take(rest).split_at_mut(len);
    *rest = r;
    a
}

#[inline(always)]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl Simulation {
    /// New empty simulation; validates the configuration.
    pub fn new(cfg: SimConfig) -> Result<Self, DemError> {
        cfg.validate()?;
        let rng = Rng::seed_from_u64(cfg.seed);
        let state = State {
            cfg,
            particles: ParticleSet::default(),
            next_id: 1,
            step: 0,
            rng,
            vibration: None,
            vib_start: 0.0,
            base_offset: [0.0; 3],
            pair_offsets: vec![0],
            pair_partners: Vec::new(),
            hist: Vec::new(),
            wall_hist: Vec::new(),
            x_build: Vec::new(),
            skin_used: 0.0,
            needs_rebuild: true,
            forces_valid: false,
            neighbor_builds: 0,
            n_contacts: 0,
            n_wall_contacts: 0,
            max_overlap_ratio: 0.0,
            last_insert_step: 0,
            rebuilds_since_sort: SORT_EVERY,
            failed: None,
        };
        Ok(Self::from_state(state))
    }

    /// Rebuild caches around a state (used by `new` and `restore`).
    pub(crate) fn from_state(mut s: State) -> Self {
        let hist = std::mem::take(&mut s.hist);
        let shear = hist.iter().map(|h| h.shear).collect();
        let roll = if s.cfg.rolling_model == RollingModel::Epsd {
            hist.iter().map(|h| h.roll).collect()
        } else {
            Vec::new()
        };
        let table = MaterialTable::new(&s.cfg.materials);
        let walls = Walls::from_container(&s.cfg.container);
        let wall_planes = walls.planes();
        let escape = EscapeTest::new(&s.cfg.container);
        let periodic = Periodic::from_container(&s.cfg.container);
        let body_coef = s
            .cfg
            .materials
            .iter()
            .map(|m| match &s.cfg.fluid {
                Some(f) => 1.0 - f.density / m.density,
                None => 1.0,
            })
            .collect();
        let pairs = PairList {
            offsets: s.pair_offsets.clone(),
            partners: s.pair_partners.clone(),
        };
        let mut sim = Simulation {
            s,
            table,
            walls,
            wall_planes,
            escape,
            periodic,
            body_coef,
            grid: NeighborGrid::new(),
            pairs,
            pair_i: Vec::new(),
            rev_offsets: Vec::new(),
            rev_pairs: Vec::new(),
            pair_out: Vec::new(),
            pair_touch: Vec::new(),
            pass_mode: None,
            scalar_walls: false,
            block_starts: Vec::new(),
            sweep_starts: Vec::new(),
            sweep_balance: sweep::Balance::default(),
            sweep_spread: sweep::Spread::default(),
            two_passes: false,
            split_gathers: false,
            shear,
            roll,
            spare_pairs: PairList::new(),
            spare_shear: Vec::new(),
            spare_roll: Vec::new(),
            wall_mask: Vec::new(),
            wall_gap: Vec::new(),
            off_build: [0.0; 3],
            disp_bound: f64::INFINITY,
            x_next: Vec::new(),
            v_next: Vec::new(),
            w_next: Vec::new(),
            next_maxd2: None,
            first_new_id: None,
            seconds: PhaseSeconds::default(),
        };
        sim.build_indices();
        sim.build_wall_mask();
        sim.build_wall_gaps();
        sim
    }

    // ----------------------------------------------------------------- accessors

    /// Simulated time, s (= step x dt).
    pub fn time(&self) -> f64 {
        self.s.step as f64 * self.s.cfg.dt
    }
    /// Steps done.
    pub fn step(&self) -> u64 {
        self.s.step
    }
    /// Time step, s.
    pub fn dt(&self) -> f64 {
        self.s.cfg.dt
    }
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.s.particles.len()
    }
    /// True without particles.
    pub fn is_empty(&self) -> bool {
        self.s.particles.is_empty()
    }
    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.s.cfg
    }
    /// The particles.
    pub fn particles(&self) -> &ParticleSet {
        &self.s.particles
    }
    /// Total kinetic energy (translation + rotation), J.
    pub fn kinetic_energy(&self) -> f64 {
        self.s.particles.kinetic_energy()
    }
    /// Current vibration, if any (axis normalised).
    pub fn vibration(&self) -> Option<&Vibration> {
        self.s.vibration.as_ref()
    }
    /// Displacement of all walls from their rest position, m.
    pub fn wall_offset(&self) -> [f64; 3] {
        self.wall_motion(self.time()).0
    }
    /// Counters and diagnostics.
    pub fn stats(&self) -> Stats {
        Stats {
            n_particles: self.len(),
            n_pairs: self.pairs.partners.len(),
            n_contacts: self.s.n_contacts,
            n_wall_contacts: self.s.n_wall_contacts,
            neighbor_builds: self.s.neighbor_builds,
            max_overlap_ratio: self.s.max_overlap_ratio,
            skin: self.s.skin_used,
            step: self.s.step,
            time: self.time(),
            seconds: self.seconds,
        }
    }

    /// Wall offset and velocity at time t.
    fn wall_motion(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let b = self.s.base_offset;
        match &self.s.vibration {
            None => (b, [0.0; 3]),
            Some(v) => {
                let w = 2.0 * std::f64::consts::PI / v.period;
                let ph = w * (t - self.s.vib_start);
                let a = v.amplitude * ph.sin();
                let u = v.amplitude * w * ph.cos();
                (
                    [
                        b[0] + a * v.axis[0],
                        b[1] + a * v.axis[1],
                        b[2] + a * v.axis[2],
                    ],
                    [u * v.axis[0], u * v.axis[1], u * v.axis[2]],
                )
            }
        }
    }

    /// Force the pair and gather passes to run dilute (`Some(true)`: a touch flag per pair, no
    /// zero forces stored) or dense (`Some(false)`), or let each force evaluation choose by the
    /// fraction of listed pairs that touched in the one before (`None`, the default). Speed only:
    /// the results are the same bits in every mode (`tests/dilute_passes_bit_identical.rs`);
    /// for tests and benchmarks.
    #[doc(hidden)]
    pub fn force_pass_mode(&mut self, dilute: Option<bool>) {
        self.pass_mode = dilute;
    }

    /// Evaluate every wall contact with the scalar law (true) or, without epsd, four at a time
    /// on lanes (false, the default); the results are the same bits either way
    /// (`tests/wall_lanes_bit_identical.rs`); for tests and benchmarks.
    #[doc(hidden)]
    pub fn force_scalar_walls(&mut self, scalar: bool) {
        self.scalar_walls = scalar;
    }

    /// Run every force evaluation as two passes over the whole bed (true) or, where it pays
    /// (`sweep::cut_chunks`), a fused one as one sweep over chunks (false, the default); the
    /// results are the same bits either way (`tests/threads_bit_identical.rs`); for tests and
    /// benchmarks.
    #[doc(hidden)]
    pub fn force_two_passes(&mut self, two: bool) {
        self.two_passes = two;
    }

    /// In a sweep, gather each chunk's own blocks (all their pairs owned in the chunk) right
    /// after its pair pass and the others after the lower chunks' (true), as a thread does
    /// when a lower chunk is still being paired, or only then (false, the default); the same
    /// bits either way (`tests/threads_bit_identical.rs`); for tests.
    #[doc(hidden)]
    pub fn force_split_gathers(&mut self, split: bool) {
        self.split_gathers = split;
    }

    /// Start (Some) or stop (None) the vibration of all walls at the current time. The walls
    /// continue from where they are (no jump): the current offset becomes the new rest offset.
    /// An invalid vibration (zero axis, period <= 0) is ignored; check it with
    /// [`Vibration::validate`] or use [`Simulation::try_set_vibration`].
    pub fn set_vibration(&mut self, v: Option<Vibration>) {
        let _ = self.try_set_vibration(v);
    }

    /// As [`Simulation::set_vibration`], returning an error for invalid values.
    pub fn try_set_vibration(&mut self, v: Option<Vibration>) -> Result<(), DemError> {
        if let Some(v) = &v {
            v.validate()?;
        }
        self.s.base_offset = self.wall_offset();
        self.s.vib_start = self.time();
        self.s.vibration = v.map(|mut v| {
            let n = (v.axis[0].powi(2) + v.axis[1].powi(2) + v.axis[2].powi(2)).sqrt();
            v.axis = [v.axis[0] / n, v.axis[1] / n, v.axis[2] / n];
            v
        });
        // forces of the current state used the old wall velocity: they stay (the change acts
        // from the next force evaluation), which keeps checkpoint/restore exact.
        Ok(())
    }

    /// One time step; with `more`, another follows in this `run` (its first half kick and
    /// drift is then fused into this step's force pass).
    fn step_once(&mut self, more: bool) -> Result<(), DemError> {
        let dt = self.s.cfg.dt;
        let t0 = Instant::now();
        let maxd2 = match self.next_maxd2.take() {
            Some(m) => {
                let p = &mut self.s.particles;
                std::mem::swap(&mut p.x, &mut self.x_next);
                std::mem::swap(&mut p.v, &mut self.v_next);
                std::mem::swap(&mut p.omega, &mut self.w_next);
                m
            }
            None => integrate::initial(
                &mut self.s.particles,
                dt,
                &self.s.x_build,
                self.periodic.as_ref(),
            ),
        };
        self.s.step += 1;
        let t1 = Instant::now();
        self.seconds.integrate += (t1 - t0).as_secs_f64();
        self.disp_bound = maxd2.max();
        if self.s.needs_rebuild || maxd2.exceeds(self.s.skin_used) {
            self.rebuild();
        }
        let t2 = Instant::now();
        self.seconds.neighbors += (t2 - t1).as_secs_f64();
        let bad = self.compute_forces(true, true, more)?;
        match bad {
            Some(i) => Err(self.state_error(i)),
            None => Ok(()),
        }
    }

    /// Run `steps` time steps; stops with [`DemError::BlowUp`] at the first bad step (and
    /// refuses to continue afterwards).
    pub fn run(&mut self, steps: u64) -> Result<(), DemError> {
        if let Some(f) = &self.s.failed {
            return Err(f.clone());
        }
        if !self.s.forces_valid {
            if self.s.needs_rebuild {
                self.rebuild();
            }
            self.compute_forces(false, false, false)?;
            self.check_state()?;
            self.s.forces_valid = true;
            self.first_new_id = None;
        }
        self.next_maxd2 = None;
        for k in 0..steps {
            self.step_once(k + 1 < steps)?;
        }
        Ok(())
    }
}

/// Largest allowed time step for a particle (0.2 x its Rayleigh time), s.
pub fn max_time_step(radius: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    MAX_RAYLEIGH_FRACTION * rayleigh_time(radius, density, youngs_modulus, poisson_ratio)
}
