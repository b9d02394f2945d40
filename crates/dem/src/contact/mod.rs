//! Contact model = surface kinematics + normal + tangential + rolling sub-models.
//!
//! Conventions (LIGGGHTS): `en` is the unit normal pointing from j (or the wall) to i;
//! `vr = v_i - v_j`; the contact radius of i is c_i = R_i - dn/2; the relative tangential
//! velocity at the contact point is vt - (c_i w_i + c_j w_j) x en; the torque on i from the
//! tangential force Ft is -c_i (en x Ft), on j -c_j (en x Ft).
//!
//! Both contact kinds enter the law through one [`ContactInput`], built by
//! [`ContactInput::pair`] (two spheres) or [`ContactInput::wall`] (a sphere and a wall of
//! infinite radius and mass), as LAMMPS `GranularModel::check_contact` sets up the pair, wall
//! and region cases in one place. The passes compile the law once per rolling model and
//! history switch ([`ContactSettings::fixed`], [`ROLL_NONE`], [`ROLL_CDT`], [`ROLL_EPSD`]).

pub mod normal;
pub mod rolling;
pub mod tangential;

use crate::config::RollingModel;
use crate::material::PairConstants;
use serde::{Deserialize, Serialize};

/// Per-contact history: tangential shear displacement and (epsd) rolling spring torque.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    /// Shear displacement xi, m.
    pub shear: [f64; 3],
    /// epsd spring torque, N m.
    pub roll: [f64; 3],
}

impl ContactHistory {
    /// True if any component is non-zero (branch-free; -0.0 counts as zero).
    #[inline(always)]
    pub fn is_set(&self) -> bool {
        let (s, r) = (self.shear, self.roll);
        let bits = s[0].to_bits()
            | s[1].to_bits()
            | s[2].to_bits()
            | r[0].to_bits()
            | r[1].to_bits()
            | r[2].to_bits();
        bits << 1 != 0
    }
}

/// True if any component of one history vector is non-zero (branch-free; -0.0 counts as zero).
#[inline(always)]
pub fn vec_is_set(s: &[f64; 3]) -> bool {
    (s[0].to_bits() | s[1].to_bits() | s[2].to_bits()) << 1 != 0
}

/// Model switches shared by all contacts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactSettings {
    /// Rolling resistance model.
    pub rolling: RollingModel,
    /// Clamp Fn >= 0.
    pub limit_force: bool,
    /// Time step, s.
    pub dt: f64,
    /// Advance the histories (false during the set-up force evaluation).
    pub update_history: bool,
}

/// Compile-time rolling model of the monomorphised passes: none (see [`ContactSettings::fixed`]).
pub const ROLL_NONE: u8 = 0;
/// Compile-time rolling model: `cdt`.
pub const ROLL_CDT: u8 = 1;
/// Compile-time rolling model: `epsd`.
pub const ROLL_EPSD: u8 = 2;

impl ContactSettings {
    /// These settings with the rolling model and the history switch taken from the constants
    /// of a monomorphised pass (ROLL: [`ROLL_NONE`], [`ROLL_CDT`] or [`ROLL_EPSD`]; UPDATE: the
    /// history switch), so that the contact law inlined there has no run-time branch on them.
    /// They must be the values of `self`; the other fields are kept.
    #[inline(always)]
    pub fn fixed<const ROLL: u8, const UPDATE: bool>(self) -> Self {
        ContactSettings {
            rolling: match ROLL {
                ROLL_NONE => RollingModel::None,
                ROLL_CDT => RollingModel::Cdt,
                _ => RollingModel::Epsd,
            },
            update_history: UPDATE,
            ..self
        }
    }
}

/// One sphere's side of a contact: radius, mass, velocity and angular velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Radius, m.
    pub r: f64,
    /// Mass, kg.
    pub m: f64,
    /// Velocity, m/s.
    pub v: [f64; 3],
    /// Angular velocity, rad/s.
    pub w: [f64; 3],
}

#[inline(always)]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Geometry and kinematics of one contact (j may be a wall: c_j = 0, w_j = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactInput {
    /// Unit normal from j to i.
    pub en: [f64; 3],
    /// Overlap dn > 0, m.
    pub delta: f64,
    /// Effective radius R*, m (wall: R_i).
    pub r_eff: f64,
    /// Effective mass m*, kg (wall: m_i).
    pub m_eff: f64,
    /// Contact radius of i, R_i - dn/2.
    pub c_i: f64,
    /// Contact radius of j, R_j - dn/2 (wall: 0).
    pub c_j: f64,
    /// v_i - v_j (wall: v_i - v_wall).
    pub vr: [f64; 3],
    /// Angular velocity of i.
    pub w_i: [f64; 3],
    /// Angular velocity of j (wall: 0).
    pub w_j: [f64; 3],
    /// Rolling inertia for the epsd dashpot (1.4 x reduced m r^2).
    pub r_inertia: f64,
    /// Lever arm of the cdt torque (R* for particles, c_i for walls).
    pub roll_lever: f64,
}

impl ContactInput {
    /// Contact of sphere i with sphere j: `en` the unit normal from j to i, `delta` the overlap
    /// r_i + r_j - |x_i - x_j| > 0 (m). R* = r_i r_j / (r_i + r_j), m* = m_i m_j / (m_i + m_j);
    /// the cdt lever is R*. `epsd_inertia`: fill the epsd rolling inertia
    /// 1.4 a b / (a + b), a = m_i r_i^2, b = m_j r_j^2 (0 otherwise: only epsd reads it).
    #[inline(always)]
    pub fn pair(en: [f64; 3], delta: f64, i: &Sphere, j: &Sphere, epsd_inertia: bool) -> Self {
        let (ri, rj, mi, mj) = (i.r, j.r, i.m, j.m);
        let r_inertia = if epsd_inertia {
            let a = mi * ri * ri;
            let b = mj * rj * rj;
            1.4 * a * b / (a + b)
        } else {
            0.0
        };
        let r_eff = ri * rj / (ri + rj);
        ContactInput {
            en,
            delta,
            r_eff,
            m_eff: mi * mj / (mi + mj),
            c_i: ri - 0.5 * delta,
            c_j: rj - 0.5 * delta,
            vr: sub(i.v, j.v),
            w_i: i.w,
            w_j: j.w,
            r_inertia,
            roll_lever: r_eff,
        }
    }

    /// Contact of sphere i with a wall moving at `wall_v` (m/s): `en` the unit normal from the
    /// wall to i, `delta` the overlap (m). The wall has infinite radius and mass and does not
    /// turn: R* = r_i, m* = m_i, c_j = 0, w_j = 0; the cdt lever is the contact radius c_i and
    /// the epsd rolling inertia 1.4 m_i r_i^2.
    #[inline(always)]
    pub fn wall(en: [f64; 3], delta: f64, i: &Sphere, wall_v: [f64; 3]) -> Self {
        let (ri, mi) = (i.r, i.m);
        let c_i = ri - 0.5 * delta;
        ContactInput {
            en,
            delta,
            r_eff: ri,
            m_eff: mi,
            c_i,
            c_j: 0.0,
            vr: sub(i.v, wall_v),
            w_i: i.w,
            w_j: [0.0; 3],
            r_inertia: 1.4 * mi * ri * ri,
            roll_lever: c_i,
        }
    }
}

/// Forces of one contact.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactOutput {
    /// Force on i (the force on j is its negative), N.
    pub force_i: [f64; 3],
    /// Torque on i, N m.
    pub torque_i: [f64; 3],
    /// Torque on j, N m.
    pub torque_j: [f64; 3],
    /// Normal force (scalar), N.
    pub fn_total: f64,
}

#[inline(always)]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Evaluate the full contact law for one touching pair and update its history: the shear
/// displacement and (read and written by `epsd` only) the rolling spring torque, stored apart so
/// that a model without rolling history needs no storage for it.
#[inline(always)]
pub fn evaluate(
    pc: &PairConstants,
    s: &ContactSettings,
    c: &ContactInput,
    shear: &mut [f64; 3],
    roll: &mut [f64; 3],
) -> ContactOutput {
    let en = c.en;
    let vn = c.vr[0] * en[0] + c.vr[1] * en[1] + c.vr[2] * en[2];
    let nf = normal::hertz(pc, c.r_eff, c.m_eff, c.delta, vn, s.limit_force);
    // relative tangential velocity at the contact point
    let wr = [
        c.c_i * c.w_i[0] + c.c_j * c.w_j[0],
        c.c_i * c.w_i[1] + c.c_j * c.w_j[1],
        c.c_i * c.w_i[2] + c.c_j * c.w_j[2],
    ];
    let wxn = cross(wr, en);
    let vt = [
        c.vr[0] - vn * en[0] - wxn[0],
        c.vr[1] - vn * en[1] - wxn[1],
        c.vr[2] - vn * en[2] - wxn[2],
    ];
    let ft = tangential::history(
        shear,
        vt,
        en,
        nf.kt,
        nf.gamma_t,
        pc.mu,
        nf.fn_total,
        s.dt,
        s.update_history,
    );
    let force_i = [
        nf.fn_total * en[0] + ft[0],
        nf.fn_total * en[1] + ft[1],
        nf.fn_total * en[2] + ft[2],
    ];
    let nxf = cross(en, ft);
    let mut torque_i = [-c.c_i * nxf[0], -c.c_i * nxf[1], -c.c_i * nxf[2]];
    let mut torque_j = [-c.c_j * nxf[0], -c.c_j * nxf[1], -c.c_j * nxf[2]];
    let r_torque = match s.rolling {
        RollingModel::None => None,
        RollingModel::Cdt => {
            let w = [
                c.w_i[0] - c.w_j[0],
                c.w_i[1] - c.w_j[1],
                c.w_i[2] - c.w_j[2],
            ];
            Some(rolling::cdt(pc.mu_r, nf.fn_elastic, c.roll_lever, w, en))
        }
        RollingModel::Epsd => {
            let w = [
                c.w_i[0] - c.w_j[0],
                c.w_i[1] - c.w_j[1],
                c.w_i[2] - c.w_j[2],
            ];
            Some(rolling::epsd(
                roll,
                pc.mu_r,
                pc.rolling_damping,
                nf.kn,
                nf.fn_total,
                c.r_eff,
                w,
                en,
                c.r_inertia,
                s.dt,
                s.update_history,
            ))
        }
    };
    if let Some(rt) = r_torque {
        for d in 0..3 {
            torque_i[d] -= rt[d];
            torque_j[d] += rt[d];
        }
    }
    ContactOutput {
        force_i,
        torque_i,
        torque_j,
        fn_total: nf.fn_total,
    }
}
