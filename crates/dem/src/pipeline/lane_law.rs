//! The contact law on lanes of four contacts (Hertz–Mindlin normal force, Coulomb-limited
//! tangential history, optional `cdt` rolling torque): `contact::evaluate` (no epsd) operation
//! for operation, for the pair pass ([`super::pair_lanes`]) and the walls of the gather pass
//! ([`super::gather_walls`]).
//!
//! Why: evaluated one contact at a time the law is a long chain of dependent divisions and
//! square roots (~290 instructions for a pair, four divisions and two square roots), and a
//! branch on its outcome; four independent contacts side by side fill the vector units. Every
//! value is a `[f64; 4]` and every operation is the scalar law's operation applied lane by lane
//! in the same order, so each lane gives exactly the scalar bits (IEEE add, sub, mul, div and
//! sqrt are correctly rounded per lane; Rust never contracts a*b+c into an FMA). The branches of
//! the scalar law (force limit, stick or slip, zero shear, zero rolling rate) become selects
//! between both sides, each computed with the scalar operations; the side not taken may hold
//! inf or NaN, which is never selected. Built in a pass's AVX2 copy the lane arrays become
//! 256-bit registers; in the generic copy the same code runs on SSE2 (or scalar) registers with
//! the same bits.

use crate::material::PairConstants;

/// Contacts per lane group.
pub(super) const LANES: usize = 4;

/// One value per lane.
pub(super) type V = [f64; LANES];
/// One flag per lane.
pub(super) type M = [bool; LANES];

#[inline(always)]
pub(super) fn splat(a: f64) -> V {
    [a; LANES]
}
#[inline(always)]
pub(super) fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}
#[inline(always)]
pub(super) fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}
#[inline(always)]
pub(super) fn mul(a: V, b: V) -> V {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]]
}
#[inline(always)]
pub(super) fn div(a: V, b: V) -> V {
    [a[0] / b[0], a[1] / b[1], a[2] / b[2], a[3] / b[3]]
}
#[inline(always)]
pub(super) fn neg(a: V) -> V {
    [-a[0], -a[1], -a[2], -a[3]]
}
#[inline(always)]
pub(super) fn sqrt(a: V) -> V {
    [a[0].sqrt(), a[1].sqrt(), a[2].sqrt(), a[3].sqrt()]
}
#[inline(always)]
pub(super) fn abs(a: V) -> V {
    [a[0].abs(), a[1].abs(), a[2].abs(), a[3].abs()]
}
#[inline(always)]
pub(super) fn min(a: V, b: V) -> V {
    [
        a[0].min(b[0]),
        a[1].min(b[1]),
        a[2].min(b[2]),
        a[3].min(b[3]),
    ]
}
/// a < b per lane (false for NaN, as the scalar `<`).
#[inline(always)]
pub(super) fn lt(a: V, b: V) -> M {
    [a[0] < b[0], a[1] < b[1], a[2] < b[2], a[3] < b[3]]
}
/// a > b per lane (false for NaN, as the scalar `>`).
#[inline(always)]
pub(super) fn gt(a: V, b: V) -> M {
    [a[0] > b[0], a[1] > b[1], a[2] > b[2], a[3] > b[3]]
}
/// a <= b per lane (false for NaN, as the scalar `<=`).
#[inline(always)]
pub(super) fn le(a: V, b: V) -> M {
    [a[0] <= b[0], a[1] <= b[1], a[2] <= b[2], a[3] <= b[3]]
}
/// a != b per lane (true for NaN, as the scalar `!=`).
#[inline(always)]
pub(super) fn ne(a: V, b: V) -> M {
    [a[0] != b[0], a[1] != b[1], a[2] != b[2], a[3] != b[3]]
}
#[inline(always)]
pub(super) fn and(a: M, b: M) -> M {
    [a[0] & b[0], a[1] & b[1], a[2] & b[2], a[3] & b[3]]
}
/// Per lane: `a` where `m`, else `b`.
#[inline(always)]
pub(super) fn sel(m: M, a: V, b: V) -> V {
    [
        if m[0] { a[0] } else { b[0] },
        if m[1] { a[1] } else { b[1] },
        if m[2] { a[2] } else { b[2] },
        if m[3] { a[3] } else { b[3] },
    ]
}
/// x0 y0 + x1 y1 + x2 y2, summed left to right (as the scalar dot products).
#[inline(always)]
pub(super) fn dot(a: &[V; 3], b: &[V; 3]) -> V {
    add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
}
/// a x b, in the operation order of `contact::cross`.
#[inline(always)]
pub(super) fn cross(a: &[V; 3], b: &[V; 3]) -> [V; 3] {
    [
        sub(mul(a[1], b[2]), mul(a[2], b[1])),
        sub(mul(a[2], b[0]), mul(a[0], b[2])),
        sub(mul(a[0], b[1]), mul(a[1], b[0])),
    ]
}

/// The pair constants the law reads, one lane per contact (`material::PairConstants`).
#[derive(Clone, Copy)]
pub(super) struct ConstLanes {
    pub(super) kn_coef: V,
    pub(super) kt_coef: V,
    pub(super) gn_coef: V,
    pub(super) gt_coef: V,
    pub(super) mu: V,
    pub(super) mu_r: V,
}

impl ConstLanes {
    /// The same constants in every lane (one material pair for the whole system).
    #[inline(always)]
    pub(super) fn splat(pc: &PairConstants) -> Self {
        ConstLanes {
            kn_coef: splat(pc.kn_coef),
            kt_coef: splat(pc.kt_coef),
            gn_coef: splat(pc.gn_coef),
            gt_coef: splat(pc.gt_coef),
            mu: splat(pc.mu),
            mu_r: splat(pc.mu_r),
        }
    }

    /// One pair's constants per lane.
    #[inline(always)]
    pub(super) fn gather(pc: [&PairConstants; LANES]) -> Self {
        ConstLanes {
            kn_coef: pc.map(|p| p.kn_coef),
            kt_coef: pc.map(|p| p.kt_coef),
            gn_coef: pc.map(|p| p.gn_coef),
            gt_coef: pc.map(|p| p.gt_coef),
            mu: pc.map(|p| p.mu),
            mu_r: pc.map(|p| p.mu_r),
        }
    }
}

/// `contact::evaluate` (no epsd) for four contacts, expanded in place: from the kinematics
/// named by the caller (unit normal `en` from j or the wall to i, overlap `delta`, R*, m*,
/// contact radii `c_i`, `c_j` (wall: 0), `vr` = v_i - v_j (wall: v_i - v_wall), angular
/// velocities `w_i`, `w_j` (wall: 0), the cdt `lever` (R* for pairs, c_i for walls) and the
/// shear histories `shear0` give, an expression read where the scalar law reads them) it
/// defines the caller's `vn` (normal relative speed, m/s), `force_i` (N), `torque_i`,
/// `torque_j` (N m) and the updated `shear` (m). ROLL (a `ROLL_*` constant: none
/// or cdt) and UPDATE (advance the histories) are the pass's constants. A slipping contact
/// rescales its history also without UPDATE, as the scalar law. The caller imports this
/// module's lane operations (`use super::lane_law::*`).
///
/// A macro, not a function: as a function (its inputs and outputs in structs, even inlined)
/// the pair pass compiled to a different register allocation and ran 3–20 % slower on a
/// settled bed; expanded, the pair pass is the code it was before the law had a second user.
macro_rules! lane_law {
    (
        $roll:expr, $update:expr, $pc:ident, $limit_force:expr, $dt:expr;
        $en:ident, $delta:ident, $r_eff:ident, $m_eff:ident, $c_i:ident, $c_j:ident,
        $vr:ident, $w_i:ident, $w_j:ident, $lever:ident, $shear0:expr
        => $vn:ident, $force_i:ident, $torque_i:ident, $torque_j:ident, $shear:ident
    ) => {
        // normal::hertz
        let $vn = dot(&$vr, &$en);
        let sqrtval = sqrt(mul($r_eff, $delta));
        let kn = mul($pc.kn_coef, sqrtval);
        let kt = mul($pc.kt_coef, sqrtval);
        let s = sqrt(mul(sqrtval, $m_eff));
        let gamma_n = mul($pc.gn_coef, s);
        let gamma_t = mul($pc.gt_coef, s);
        let fn_elastic = mul(kn, $delta);
        let mut fn_total = sub(fn_elastic, mul(gamma_n, $vn));
        if $limit_force {
            fn_total = sel(lt(fn_total, splat(0.0)), splat(0.0), fn_total);
        }
        // relative tangential velocity at the contact point
        let wr = [
            add(mul($c_i, $w_i[0]), mul($c_j, $w_j[0])),
            add(mul($c_i, $w_i[1]), mul($c_j, $w_j[1])),
            add(mul($c_i, $w_i[2]), mul($c_j, $w_j[2])),
        ];
        let wxn = cross(&wr, &$en);
        let vt = [
            sub(sub($vr[0], mul($vn, $en[0])), wxn[0]),
            sub(sub($vr[1], mul($vn, $en[1])), wxn[1]),
            sub(sub($vr[2], mul($vn, $en[2])), wxn[2]),
        ];
        // tangential::history
        let mut $shear = $shear0;
        if $update {
            let dt = splat($dt);
            for c in 0..3 {
                $shear[c] = add($shear[c], mul(vt[c], dt));
            }
            let rsht = dot(&$shear, &$en);
            for c in 0..3 {
                $shear[c] = sub($shear[c], mul(rsht, $en[c]));
            }
        }
        let shrmag2 = dot(&$shear, &$shear);
        let ft0 = [
            mul(neg(kt), $shear[0]),
            mul(neg(kt), $shear[1]),
            mul(neg(kt), $shear[2]),
        ];
        let ft_friction = mul($pc.mu, abs(fn_total));
        let slip = gt(mul(mul(kt, kt), shrmag2), mul(ft_friction, ft_friction));
        let mut ft = [splat(0.0); 3];
        if slip[0] | slip[1] | slip[2] | slip[3] {
            let nonzero = ne(shrmag2, splat(0.0));
            let slip_nz = and(slip, nonzero);
            let ratio = div(ft_friction, mul(kt, sqrt(shrmag2)));
            for c in 0..3 {
                let slipped = mul(ft0[c], ratio);
                let stuck = sub(ft0[c], mul(gamma_t, vt[c]));
                // slip: scaled (or zero when there is no shear); stick: damped
                ft[c] = sel(slip, sel(nonzero, slipped, splat(0.0)), stuck);
                $shear[c] = sel(slip_nz, div(neg(slipped), kt), $shear[c]);
            }
        } else {
            // every lane sticks (most groups in a dense bed): no divisions, the divider is
            // the law's bottleneck (a 256-bit vdivpd costs about two scalar divsd)
            for c in 0..3 {
                ft[c] = sub(ft0[c], mul(gamma_t, vt[c]));
            }
        }
        // evaluate: forces and torques
        let $force_i = [
            add(mul(fn_total, $en[0]), ft[0]),
            add(mul(fn_total, $en[1]), ft[1]),
            add(mul(fn_total, $en[2]), ft[2]),
        ];
        let nxf = cross(&$en, &ft);
        let (nci, ncj) = (neg($c_i), neg($c_j));
        let mut $torque_i = [mul(nci, nxf[0]), mul(nci, nxf[1]), mul(nci, nxf[2])];
        let mut $torque_j = [mul(ncj, nxf[0]), mul(ncj, nxf[1]), mul(ncj, nxf[2])];
        if $roll == $crate::contact::ROLL_CDT {
            // rolling::cdt
            let w = [
                sub($w_i[0], $w_j[0]),
                sub($w_i[1], $w_j[1]),
                sub($w_i[2], $w_j[2]),
            ];
            let wmag = sqrt(dot(&w, &w));
            let none = le(wmag, splat(0.0));
            let s = div(mul(mul($pc.mu_r, fn_elastic), $lever), wmag);
            let mut t = [mul(s, w[0]), mul(s, w[1]), mul(s, w[2])];
            let dn = dot(&t, &$en);
            for c in 0..3 {
                t[c] = sub(t[c], mul(dn, $en[c]));
                let rt = sel(none, splat(0.0), t[c]);
                $torque_i[c] = sub($torque_i[c], rt);
                $torque_j[c] = add($torque_j[c], rt);
            }
        }
    };
}
pub(super) use lane_law;
