//! One force evaluation: the particles carved into blocks, the pair and gather passes (in a
//! fused evaluation of a bed that fits the threads' caches, as one sweep over chunks:
//! [`super::sweep`]), their counters and worst contacts ([`Worst`]) reduced in a fixed order,
//! and the safety verdict.

use super::gather_pass::{self, GatherPass, PairShares, GATHER_BLOCK};
use super::pair_pass::{self, PairPass};
use super::{split_front, sub, Simulation};
use crate::config::RollingModel;
use crate::contact::ContactSettings;
use crate::error::DemError;
use crate::particles::ParticleSet;
use rayon::prelude::*;
use std::time::Instant;

/// Smallest work of one pair-pass task, in owner rows + pairs (a touching pair is ~280
/// instructions, a row or a pair out of reach ~25): keeps the per-task overhead (a rayon job,
/// the pass set-up) below ~1 % of the task.
const PAIR_BLOCK_MIN_WORK: usize = 384;
/// Pair-pass tasks per force evaluation at most (beyond the minimum work): enough for work
/// stealing to even out the threads when the pairs are unevenly spread over the owners.
const PAIR_BLOCKS: usize = 64;
/// A force evaluation runs dilute (touch flags, no zero forces stored; see `PairPass::dilute`)
/// when fewer than 1 / DILUTE_BELOW of the listed pairs touched in the one before: a settled
/// bed has about half touching and keeps the plain passes (the flags' extra load and select
/// per reverse entry cost it ~1 % of its instructions); a pour's free fall, most pairs out of
/// reach in beds larger than the caches, gains from the flags.
const DILUTE_BELOW: usize = 4;

/// The work of owners `0..i` (`i` up to the grain count): their rows plus their pairs, from
/// the list's row `offsets` over `rows` rows. The coordinate both the pair-pass blocks and the
/// sweep's chunks are cut in.
pub(super) fn work_below(offsets: &[usize], rows: usize, i: usize) -> usize {
    i + offsets[i.min(rows)]
}

/// The first owner in `from..=n` whose [`work_below`] reaches `want` (`n` when none reaches
/// it): a binary search, the work being ascending in the owner.
pub(super) fn first_reaching(
    offsets: &[usize],
    rows: usize,
    from: usize,
    n: usize,
    want: usize,
) -> usize {
    let (mut a, mut b) = (from, n);
    while a < b {
        let mid = a + (b - a) / 2;
        if work_below(offsets, rows, mid) >= want {
            b = mid;
        } else {
            a = mid + 1;
        }
    }
    a
}

/// Start of each pair-pass block of owners (`starts[b]..starts[b + 1]`), cut where the work
/// ([`work_below`]: owner rows + pairs before row i) crosses multiples of the target, so that
/// blocks carry about equal work also in a pour whose lower grains have all the pairs (fixed
/// 256-owner blocks gave a 1000-grain pour 4 tasks of very unequal cost). Depends only on the
/// list, never on the thread count; the results do not depend on the blocks at all (each
/// owner's row is summed in its own order, the counters and worst contacts merge exactly).
fn pair_blocks(offsets: &[usize], rows: usize, n: usize, starts: &mut Vec<usize>) {
    let target = (work_below(offsets, rows, n) / PAIR_BLOCKS).max(PAIR_BLOCK_MIN_WORK);
    starts.clear();
    starts.push(0);
    let mut lo = 0;
    while lo < n {
        let want = work_below(offsets, rows, lo) + target;
        // at least one owner per block
        lo = first_reaching(offsets, rows, lo + 1, n, want);
        starts.push(lo);
    }
}

/// True when the CPU has AVX2 (checked once per force evaluation; cached by std).
#[inline]
pub(super) fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The worst contacts of a pass: the deepest overlap (as a fraction of min(Ri, Rj)) and the
/// highest [`contact_severity`], each with where it was (a pair index, or a particle index
/// for walls; `usize::MAX` when none). Merged deterministically (ties: the lower index), so
/// the verdict is the same for any thread count.
///
/// [`contact_severity`]: super::checks::contact_severity
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Worst {
    pub(super) overlap: f64,
    pub(super) overlap_at: usize,
    pub(super) severity: f64,
    pub(super) severity_at: usize,
}

impl Worst {
    pub(super) const NONE: Worst = Worst {
        overlap: 0.0,
        overlap_at: usize::MAX,
        severity: 0.0,
        severity_at: usize::MAX,
    };

    #[inline(always)]
    pub(super) fn note(&mut self, overlap: f64, severity: f64, at: usize) {
        if overlap > self.overlap {
            self.overlap = overlap;
            self.overlap_at = at;
        }
        if severity > self.severity {
            self.severity = severity;
            self.severity_at = at;
        }
    }

    pub(super) fn merge(self, o: Worst) -> Worst {
        let pick = |a: (f64, usize), b: (f64, usize)| {
            if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                b
            } else {
                a
            }
        };
        let (overlap, overlap_at) =
            pick((self.overlap, self.overlap_at), (o.overlap, o.overlap_at));
        let (severity, severity_at) = pick(
            (self.severity, self.severity_at),
            (o.severity, o.severity_at),
        );
        Worst {
            overlap,
            overlap_at,
            severity,
            severity_at,
        }
    }
}

impl Simulation {
    /// Evaluate all forces and torques at the current positions and velocities. With `kick`
    /// (not during set-up) the second half kick of velocity Verlet follows in the same pass,
    /// with the state check; returns the lowest index of a bad (non-finite / escaped) particle.
    /// With `prepare_next` (and `kick`), the same pass also does the next step's first half
    /// kick and drift into `x_next`, `v_next`, `w_next` (one pass over the particles less per
    /// step; `step_once` swaps them in) and leaves this step's v, omega as they were before the
    /// kick until the step is known to be good; on any failure the kick is applied to them, so
    /// the state is exactly the unfused one.
    pub(super) fn compute_forces(
        &mut self,
        update_history: bool,
        kick: bool,
        prepare_next: bool,
    ) -> Result<Option<usize>, DemError> {
        let t = self.time();
        let (off, wall_vel) = self.wall_motion(t);
        let settings = ContactSettings {
            rolling: self.s.cfg.rolling_model,
            limit_force: self.s.cfg.limit_force,
            dt: self.s.cfg.dt,
            update_history,
        };
        let epsd = settings.rolling == RollingModel::Epsd;
        let table = &self.table;
        // one material, or several with the same constants (e.g. coarse and fine grains as two
        // materials): the pair constants are the same for every particle pair
        let single_pc = table.single();
        let ParticleSet {
            x,
            v: v_mut,
            omega: omega_mut,
            f,
            torque,
            radius,
            mass,
            material,
            inv_mass,
            inv_inertia,
            ..
        } = &mut self.s.particles;
        let (x, radius, mass, material) = (&*x, &*radius, &*mass, &*material);
        let (inv_mass, inv_inertia) = (&*inv_mass, &*inv_inertia);
        let (v, omega) = (&*v_mut, &*omega_mut);
        let partners = &self.pairs.partners;

        let t_pairs = Instant::now();
        // 1. pair forces, once per pair, in blocks of owner particles i: the force and torque on
        //    i are summed in row order straight into f[i], torque[i]; the share of j goes to the
        //    per-pair buffer, gathered per particle below.
        let offsets = &self.pairs.offsets;
        let rows = offsets.len() - 1;
        let n = x.len();
        // Dilute when under a quarter of the listed pairs touched in the last evaluation (a
        // count, the same for any thread count; either way the same bits): the passes then
        // trade the zero forces of the pairs out of reach for a touch flag per pair.
        let dilute = self
            .pass_mode
            .unwrap_or(self.s.n_contacts.saturating_mul(DILUTE_BELOW) < offsets[rows]);
        let pass = PairPass {
            x,
            v,
            omega,
            radius,
            mass,
            material,
            partners,
            pair_i: &self.pair_i,
            offsets,
            rows,
            n,
            epsd,
            settings,
            table,
            single_pc,
            per: self.periodic,
            avx2: avx2_available(),
            dilute,
        };
        // 2. per particle: body forces, gather pairs, walls
        let rev_offsets = &self.rev_offsets;
        let rev_pairs = &self.rev_pairs;
        let walls = &self.walls.shapes;
        let nw = walls.len();
        let body_coef = &self.body_coef;
        let g = self.s.cfg.gravity;
        let fluid = self.s.cfg.fluid.as_ref().filter(|fl| fl.drag);
        let wm = self.s.cfg.wall_material as u32;
        let half_dt = 0.5 * self.s.cfg.dt;
        let escape = &self.escape;
        let nwb = nw.max(1);
        let fused = prepare_next && kick && self.s.x_build.len() == n;
        for buf in [&mut self.x_next, &mut self.v_next, &mut self.w_next] {
            buf.resize(n, [0.0; 3]);
        }
        // the pair buffers are set where the pass runs (after the pair pass has written them)
        let gp0 = GatherPass {
            pairs: PairShares::NONE,
            dilute,
            offsets,
            rows,
            rev_offsets,
            rev_pairs,
            walls,
            planes: self.wall_planes.as_deref(),
            body_coef,
            g,
            fluid,
            wm,
            half_dt,
            escape,
            nwb,
            x,
            radius,
            mass,
            material,
            inv_mass,
            inv_inertia,
            off,
            wall_vel,
            table,
            settings,
            kick,
            wall_gap: (self.wall_gap.len() == x.len()).then_some(&self.wall_gap[..]),
            gap_margin: {
                let dw = sub(off, self.off_build);
                self.disp_bound + (dw[0] * dw[0] + dw[1] * dw[1] + dw[2] * dw[2]).sqrt()
            },
            avx2: avx2_available(),
            wall_lanes: !self.scalar_walls && super::gather_walls::on_lanes(settings.rolling),
            fused,
            dt: self.s.cfg.dt,
            x_build: &self.s.x_build,
            per: self.periodic.as_ref(),
        };
        // A fused pass: one sweep over the particles in chunks, each chunk's pair pass (its
        // owners' rows) followed by its gather pass (`sweep`); the same bits as the two passes
        // below, which a large bed on several threads keeps.
        let mut sweep_starts = std::mem::take(&mut self.sweep_starts);
        let pool_threads = rayon::current_num_threads();
        let sweep_tasks = (fused && !self.two_passes)
            .then(|| {
                super::sweep::cut_chunks(
                    offsets,
                    rows,
                    n,
                    pool_threads,
                    &mut self.sweep_balance,
                    &self.sweep_spread,
                    &mut sweep_starts,
                )
            })
            .flatten();
        let (pairs, gathered) = if let Some(tasks) = sweep_tasks {
            let swept = super::sweep::run(
                &pass,
                &gp0,
                v,
                omega,
                super::sweep::Buffers {
                    f,
                    torque,
                    pair_out: &mut self.pair_out,
                    pair_touch: &mut self.pair_touch,
                    shear: &mut self.shear,
                    roll: &mut self.roll,
                    wall_hist: &mut self.s.wall_hist,
                    wall_mask: &mut self.wall_mask,
                    x_next: &mut self.x_next,
                    v_next: &mut self.v_next,
                    w_next: &mut self.w_next,
                },
                super::sweep::Plan {
                    starts: &sweep_starts,
                    tasks,
                    split: self.split_gathers,
                },
            );
            self.seconds.pairs += swept.pair_seconds;
            self.seconds.gather_walls += swept.gather_seconds;
            self.sweep_balance
                .learn(offsets, rows, &sweep_starts, &swept.chunk_times);
            if pool_threads > 1 {
                let work = work_below(offsets, rows, n) as f64;
                self.sweep_spread
                    .learn(t_pairs.elapsed().as_secs_f64(), work);
            }
            (swept.pairs, swept.gathered)
        } else {
            let mut starts = std::mem::take(&mut self.block_starts);
            // the blocks depend only on the list: cut once per list (build_indices empties them),
            // not in every step (a serial binary search per block, ~10 k instructions and ~250
            // mispredicted branches per step of a dense 3930-grain bed)
            if starts.last() != Some(&n) {
                pair_blocks(offsets, rows, n, &mut starts);
            }
            let mut blocks = Vec::with_capacity(starts.len());
            {
                let mut rest_f = &mut f[..];
                let mut rest_t = &mut torque[..];
                // slot 0 of pair_out is no pair's: it stays +0.0, the force the gather pass reads
                // for a pair whose touch flag is clear
                let mut rest_out = &mut self.pair_out[1..];
                let mut rest_tf = &mut self.pair_touch[..];
                let mut rest_h = &mut self.shear[..];
                let mut rest_r = &mut self.roll[..];
                for w in starts.windows(2) {
                    let (lo, hi) = (w[0], w[1]);
                    let len = offsets[hi.min(rows)] - offsets[lo.min(rows)];
                    let len_r = len.min(rest_r.len()); // rest_r is empty unless epsd
                    blocks.push((
                        lo,
                        hi,
                        split_front(&mut rest_f, hi - lo),
                        split_front(&mut rest_t, hi - lo),
                        (
                            split_front(&mut rest_out, len),
                            split_front(&mut rest_tf, len),
                        ),
                        split_front(&mut rest_h, len),
                        split_front(&mut rest_r, len_r),
                    ));
                }
            }
            self.block_starts = starts;
            let pairs = blocks
                .into_par_iter()
                .map(|(lo, hi, fb, tb, (outs, tf), hs, hr)| {
                    pass.block(lo, hi, fb, tb, outs, tf, hs, hr)
                })
                .reduce(|| pair_pass::NO_BLOCK, pair_pass::merge_blocks);

            let t_gather = Instant::now();
            self.seconds.pairs += (t_gather - t_pairs).as_secs_f64();
            let gp = GatherPass {
                pairs: PairShares::whole(&self.pair_out, &self.pair_touch),
                ..gp0
            };
            // Blocks of GATHER_BLOCK particles, each a plain sequential loop (one rayon task per
            // block, not per particle); per-particle arithmetic does not depend on the blocking.
            let gathered = f
                .par_chunks_mut(GATHER_BLOCK)
                .zip(torque.par_chunks_mut(GATHER_BLOCK))
                .zip(
                    self.s
                        .wall_hist
                        .par_chunks_mut(nwb * GATHER_BLOCK)
                        .zip(self.wall_mask.par_chunks_mut(GATHER_BLOCK)),
                )
                .zip(
                    v.par_chunks(GATHER_BLOCK)
                        .zip(omega.par_chunks(GATHER_BLOCK)),
                )
                .zip(
                    self.x_next.par_chunks_mut(GATHER_BLOCK).zip(
                        self.v_next
                            .par_chunks_mut(GATHER_BLOCK)
                            .zip(self.w_next.par_chunks_mut(GATHER_BLOCK)),
                    ),
                )
                .enumerate()
                .map(|(b, ((((fb, tb), (whb, mb)), (vb, wb)), (xn, (vn, wn))))| {
                    gp.block(b * GATHER_BLOCK, fb, tb, whb, mb, vb, wb, (xn, vn, wn))
                })
                .reduce(|| gather_pass::NO_BLOCK, gather_pass::merge_blocks);
            self.seconds.gather_walls += t_gather.elapsed().as_secs_f64();
            (pairs, gathered)
        };
        self.sweep_starts = sweep_starts;
        let ((n_contacts, worst_pair), (n_wall, worst_wall, bad, maxd2)) = (pairs, gathered);
        if kick && !fused {
            // the pass wrote the kicked velocities into the next buffers
            let p = &mut self.s.particles;
            std::mem::swap(&mut p.v, &mut self.v_next);
            std::mem::swap(&mut p.omega, &mut self.w_next);
        }
        let lim = self.s.cfg.max_overlap_fraction;
        let over = |w: &Worst| lim.is_some_and(|l| w.overlap > l);
        let sick = |w: &Worst| w.severity > 1.0;
        let setup = !self.s.forces_valid;
        // found once, at the set-up evaluation only (a serial scan of the pairs when it fails)
        let insertion = if setup {
            self.insertion_overlap(&worst_pair, &worst_wall)
        } else {
            None
        };
        let fails = bad != usize::MAX
            || over(&worst_pair)
            || over(&worst_wall)
            || sick(&worst_pair)
            || sick(&worst_wall)
            || insertion.is_some();
        self.next_maxd2 = None;
        if fused {
            if fails {
                // the step fails: give v and omega this step's kick (as the unfused pass)
                let p = &mut self.s.particles;
                p.v.par_iter_mut()
                    .zip(p.omega.par_iter_mut())
                    .zip(p.f.par_iter().zip(p.torque.par_iter()))
                    .zip(p.inv_mass.par_iter().zip(p.inv_inertia.par_iter()))
                    .for_each(|(((vi, wi), (fi, ti)), (&imi, &iii))| {
                        let im = imi * half_dt;
                        let ii = iii * half_dt;
                        for d in 0..3 {
                            vi[d] += im * fi[d];
                            wi[d] += ii * ti[d];
                        }
                    });
            } else {
                self.next_maxd2 = Some(maxd2);
            }
        }

        self.s.n_contacts = n_contacts;
        self.s.n_wall_contacts = n_wall;
        self.s.max_overlap_ratio = worst_pair.overlap.max(worst_wall.overlap);
        if !fails {
            return Ok(None);
        }
        if let Some((i, detail)) = insertion {
            return Err(self.blow_up(i, "overlap too large", detail));
        }
        if let Some(l) = lim {
            if over(&worst_pair) && worst_pair.overlap >= worst_wall.overlap {
                let k = worst_pair.overlap_at;
                let i = self.pair_i[k] as usize;
                let j = self.pairs.partners[k] as usize;
                let detail = format!(
                    "overlap with particle id {} is {:.3} x min(Ri, Rj) (limit max_overlap_fraction = \
                     {l}); {}{}",
                    self.s.particles.id[j],
                    worst_pair.overlap,
                    self.overlap_cause(),
                    self.unequal_pair_note(i, j)
                );
                return Err(self.blow_up(i, "overlap too large", detail));
            }
            if over(&worst_wall) {
                let detail = format!(
                    "overlap with a wall is {:.3} x its radius (limit max_overlap_fraction = {l}); {}",
                    worst_wall.overlap,
                    self.overlap_cause()
                );
                return Err(self.blow_up(worst_wall.overlap_at, "overlap too large", detail));
            }
        }
        if sick(&worst_pair) && worst_pair.severity >= worst_wall.severity {
            let k = worst_pair.severity_at;
            let (i, j) = (self.pair_i[k] as usize, self.pairs.partners[k] as usize);
            let detail = self.unresolved_contact_detail(i, Some(j));
            return Err(self.blow_up(i, "contact not resolved by the time step", detail));
        }
        if sick(&worst_wall) {
            let i = worst_wall.severity_at;
            let detail = self.unresolved_contact_detail(i, None);
            return Err(self.blow_up(i, "contact not resolved by the time step", detail));
        }
        Ok((bad != usize::MAX).then_some(bad))
    }
}
