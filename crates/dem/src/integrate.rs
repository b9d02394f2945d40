//! Velocity Verlet for translation and rotation (LIGGGHTS `fix nve/sphere`):
//! v += dt/2 F/m, w += dt/2 T/I, x += dt v  (initial);  v += dt/2 F/m, w += dt/2 T/I (final).

use crate::particles::ParticleSet;
use crate::periodic::Periodic;
use rayon::prelude::*;

/// Minimum particles per rayon task (keeps small systems from drowning in overhead).
pub const PAR_MIN_LEN: usize = 1024;
/// Particles per rayon task of the first half kick and drift.
const BLOCK: usize = 512;

/// The two largest squared displacements of any particles since the last neighbour-list
/// build, m² (`.0 >= .1`; NaN is ignored, as by `f64::max`). The list stays valid while the
/// two largest displacements sum to at most the skin: a pair left out of the list was at least
/// r_i + r_j + skin apart at the build and has closed in by at most d_i + d_j <= d1 + d2 since.
/// One fast grain (a rattler, a fine falling through the pores of a resting bed) then no longer
/// triggers a rebuild at skin/2, as the rule "largest displacement > skin/2" does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Top2(pub f64, pub f64);

impl Top2 {
    /// Nothing moved.
    pub const ZERO: Top2 = Top2(0.0, 0.0);
    /// Unknown displacements (forces a rebuild).
    pub const UNKNOWN: Top2 = Top2(f64::INFINITY, f64::INFINITY);

    /// Note one particle's squared displacement.
    #[inline(always)]
    pub fn note(&mut self, d2: f64) {
        // rarely true in a bed at rest: one well-predicted branch per particle
        if d2 > self.1 {
            if d2 > self.0 {
                self.1 = self.0;
                self.0 = d2;
            } else {
                self.1 = d2;
            }
        }
    }

    /// The two largest of both (the same for any split of the particles).
    #[inline]
    pub fn merge(self, o: Top2) -> Top2 {
        let (hi, lo) = if o.0 > self.0 { (o, self) } else { (self, o) };
        Top2(hi.0, hi.1.max(lo.0))
    }

    /// Largest displacement, m.
    #[inline]
    pub fn max(self) -> f64 {
        self.0.sqrt()
    }

    /// True when the two largest displacements sum to more than `skin` (m): the neighbour
    /// list may miss a pair that touches, and must be rebuilt.
    #[inline]
    pub fn exceeds(self, skin: f64) -> bool {
        self.0.sqrt() + self.1.sqrt() > skin
    }
}

/// First half kick and drift. Returns the two largest squared displacements since `x_build`
/// ([`Top2::UNKNOWN`] when `x_build` does not match the particle count). With periodic axes
/// `per`, positions are wrapped into the period and displacements are minimum images.
pub fn initial(p: &mut ParticleSet, dt: f64, x_build: &[[f64; 3]], per: Option<&Periodic>) -> Top2 {
    let half = 0.5 * dt;
    let n = p.len();
    if x_build.len() != n {
        kick_drift(p, dt);
        if let Some(pb) = per {
            p.x.par_iter_mut()
                .with_min_len(PAR_MIN_LEN)
                .for_each(|x| pb.wrap(x));
        }
        return if n > 0 { Top2::UNKNOWN } else { Top2::ZERO };
    }
    let ParticleSet {
        x,
        v,
        omega,
        f,
        torque,
        inv_mass,
        inv_inertia,
        ..
    } = p;
    // blocks of plain loops (one rayon task per block, not per particle)
    x.par_chunks_mut(BLOCK)
        .zip(v.par_chunks_mut(BLOCK))
        .zip(omega.par_chunks_mut(BLOCK))
        .enumerate()
        .map(|(b, ((xb, vb), wb))| {
            let lo = b * BLOCK;
            let hi = lo + xb.len();
            let rest = f[lo..hi]
                .iter()
                .zip(torque[lo..hi].iter())
                .zip(inv_mass[lo..hi].iter().zip(inv_inertia[lo..hi].iter()))
                .zip(x_build[lo..hi].iter());
            let mut m = Top2::ZERO;
            for (((xi, vi), wi), (((fi, ti), (&im, &ii)), b)) in xb
                .iter_mut()
                .zip(vb.iter_mut())
                .zip(wb.iter_mut())
                .zip(rest)
            {
                let im = im * half;
                let ii = ii * half;
                let mut d2 = 0.0;
                for d in 0..3 {
                    vi[d] += im * fi[d];
                    xi[d] += dt * vi[d];
                    wi[d] += ii * ti[d];
                    let dx = xi[d] - b[d];
                    d2 += dx * dx;
                }
                if let Some(pb) = per {
                    pb.wrap(xi);
                    let dd = pb.min_image([xi[0] - b[0], xi[1] - b[1], xi[2] - b[2]]);
                    d2 = dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2];
                }
                m.note(d2);
            }
            m
        })
        .reduce(|| Top2::ZERO, Top2::merge)
}

fn kick_drift(p: &mut ParticleSet, dt: f64) {
    let half = 0.5 * dt;
    let ParticleSet {
        x,
        v,
        omega,
        f,
        torque,
        inv_mass,
        inv_inertia,
        ..
    } = p;
    x.par_iter_mut()
        .zip(v.par_iter_mut())
        .zip(omega.par_iter_mut())
        .zip(f.par_iter().zip(torque.par_iter()))
        .zip(inv_mass.par_iter().zip(inv_inertia.par_iter()))
        .with_min_len(PAR_MIN_LEN)
        .for_each(|((((xi, vi), wi), (fi, ti)), (&im, &ii))| {
            for d in 0..3 {
                vi[d] += im * half * fi[d];
                xi[d] += dt * vi[d];
                wi[d] += ii * half * ti[d];
            }
        });
}

/// Second half kick (the engine fuses it into the per-particle force pass; this stand-alone
/// version is for tests and external drivers).
pub fn final_kick(p: &mut ParticleSet, dt: f64) {
    let half = 0.5 * dt;
    let ParticleSet {
        v,
        omega,
        f,
        torque,
        inv_mass,
        inv_inertia,
        ..
    } = p;
    v.par_iter_mut()
        .zip(omega.par_iter_mut())
        .zip(f.par_iter().zip(torque.par_iter()))
        .zip(inv_mass.par_iter().zip(inv_inertia.par_iter()))
        .with_min_len(PAR_MIN_LEN)
        .for_each(|(((vi, wi), (fi, ti)), (&im, &ii))| {
            for d in 0..3 {
                vi[d] += im * half * fi[d];
                wi[d] += ii * half * ti[d];
            }
        });
}
