//! Tests of the pair pass: the lane law ([`PairPass::block_lanes`], generic and AVX2 builds)
//! gives the bits of the pair-by-pair law ([`PairPass::block_impl`]) on random dense pairs: two
//! materials, histories zero, small (stick) and large (slip), spins zero or not, every model
//! switch.
use super::*;
use crate::config::MaterialParams;
use crate::rng::Rng;

struct Bed {
    x: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    omega: Vec<[f64; 3]>,
    radius: Vec<f64>,
    mass: Vec<f64>,
    material: Vec<u32>,
    partners: Vec<u32>,
    offsets: Vec<usize>,
    shear: Vec<[f64; 3]>,
}

/// 80 grains of 1 or 3 mm radius in a 12 mm box: most listed pairs overlap; the list holds
/// every pair i < j closer than 1.3 (R_i + R_j).
fn bed(seed: u64) -> Bed {
    let mut rng = Rng::seed_from_u64(seed);
    let n = 80;
    let mut b = Bed {
        x: Vec::new(),
        v: Vec::new(),
        omega: Vec::new(),
        radius: Vec::new(),
        mass: Vec::new(),
        material: Vec::new(),
        partners: Vec::new(),
        offsets: vec![0],
        shear: Vec::new(),
    };
    for k in 0..n {
        let r = if k % 3 == 0 { 0.003 } else { 0.001 };
        b.x.push([0.0; 3].map(|_| rng.range(0.0, 0.012)));
        b.v.push([0.0; 3].map(|_| rng.range(-0.5, 0.5)));
        let spin = rng.uniform() < 0.7;
        b.omega
            .push([0.0; 3].map(|_| if spin { rng.range(-50.0, 50.0) } else { 0.0 }));
        b.radius.push(r);
        b.mass
            .push(2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r);
        b.material.push((k % 2) as u32);
    }
    for i in 0..n {
        for j in i + 1..n {
            let d = sub(b.x[i], b.x[j]);
            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let reach = 1.3 * (b.radius[i] + b.radius[j]);
            if r2 < reach * reach {
                b.partners.push(j as u32);
                let u = rng.uniform();
                let scale = if u < 0.3 {
                    0.0
                } else if u < 0.65 {
                    1e-7
                } else {
                    1e-3
                };
                b.shear.push([0.0; 3].map(|_| scale * rng.range(-1.0, 1.0)));
            }
        }
        b.offsets.push(b.partners.len());
    }
    b
}

fn materials() -> Vec<MaterialParams> {
    let a = MaterialParams::table1();
    let mut b = a.clone();
    b.friction = 0.6;
    b.restitution = 0.7;
    b.youngs_modulus = 2e7;
    b.rolling_friction = 0.2;
    vec![a, b]
}

type Out = (
    usize,
    Worst,
    Vec<[f64; 3]>,
    Vec<[f64; 3]>,
    Vec<[f64; 6]>,
    Vec<[f64; 3]>,
);

fn bits(o: &Out) -> Vec<u64> {
    let mut v = vec![o.0 as u64, o.1.overlap_at as u64, o.1.severity_at as u64];
    v.push(o.1.overlap.to_bits());
    v.push(o.1.severity.to_bits());
    for a in o.2.iter().chain(o.3.iter()).chain(o.5.iter()) {
        v.extend(a.iter().map(|c| c.to_bits()));
    }
    for a in &o.4 {
        v.extend(a.iter().map(|c| c.to_bits()));
    }
    v
}

/// One block over all owners, with the pair-by-pair law (`reference`) or the pass's own
/// choice (the lane law for ROLL none / cdt), in the AVX2 build or not, dilute (touch flags)
/// or dense (zero forces stored).
fn run(
    b: &Bed,
    table: &MaterialTable,
    s: ContactSettings,
    reference: bool,
    avx2: bool,
    dilute: bool,
) -> Out {
    let n = b.x.len();
    let np = b.partners.len();
    let owners: Vec<u32> = (0..n)
        .flat_map(|i| std::iter::repeat_n(i as u32, b.offsets[i + 1] - b.offsets[i]))
        .collect();
    let pass = PairPass {
        x: &b.x,
        v: &b.v,
        omega: &b.omega,
        radius: &b.radius,
        mass: &b.mass,
        material: &b.material,
        partners: &b.partners,
        pair_i: &owners,
        offsets: &b.offsets,
        rows: n,
        n,
        epsd: false,
        settings: s,
        table,
        single_pc: table.single(),
        per: None,
        avx2,
        dilute,
    };
    let mut fb = vec![[7.0; 3]; n];
    let mut tb = vec![[7.0; 3]; n];
    let mut outs = vec![
        PairForce {
            fi: [7.0; 3],
            tj: [7.0; 3]
        };
        np
    ];
    // flags start set, outputs at 7.0: a flag the pass forgets to clear shows as a force
    let mut tf = vec![1u8; np];
    let mut hs = b.shear.clone();
    let mut hr: Vec<[f64; 3]> = Vec::new();
    let (nc, w) = if reference {
        match (s.rolling, s.update_history) {
            (RollingModel::None, true) => pass.block_impl::<ROLL_NONE, true, false>(
                0, n, &mut fb, &mut tb, &mut outs, &mut tf, &mut hs, &mut hr,
            ),
            (RollingModel::None, false) => pass.block_impl::<ROLL_NONE, false, false>(
                0, n, &mut fb, &mut tb, &mut outs, &mut tf, &mut hs, &mut hr,
            ),
            (RollingModel::Cdt, true) => pass.block_impl::<ROLL_CDT, true, false>(
                0, n, &mut fb, &mut tb, &mut outs, &mut tf, &mut hs, &mut hr,
            ),
            (RollingModel::Cdt, false) => pass.block_impl::<ROLL_CDT, false, false>(
                0, n, &mut fb, &mut tb, &mut outs, &mut tf, &mut hs, &mut hr,
            ),
            _ => unreachable!(),
        }
    } else {
        pass.block(0, n, &mut fb, &mut tb, &mut outs, &mut tf, &mut hs, &mut hr)
    };
    // rows without partners: not the pass's output (the gather pass ignores them; the lane
    // pass zeroes them, the pair-by-pair pass leaves them)
    for i in 0..n {
        if b.offsets[i] == b.offsets[i + 1] {
            fb[i] = [0.0; 3];
            tb[i] = [0.0; 3];
        }
    }
    // what the gather pass reads: dilute, the stored share where the touch flag is set and
    // +0.0 where it is clear; dense, every stored share
    let o = outs
        .iter()
        .zip(&tf)
        .map(|(p, &t)| match (dilute, t) {
            (true, 0) => [0.0; 6],
            (true, 1) | (false, _) => [p.fi[0], p.fi[1], p.fi[2], p.tj[0], p.tj[1], p.tj[2]],
            (true, _) => panic!("touch flag {t}"),
        })
        .collect();
    (nc, w, fb, tb, o, hs)
}

#[test]
fn lane_law_gives_the_bits_of_the_pair_by_pair_law() {
    let avx2 = cfg!(target_arch = "x86_64") && super::super::forces::avx2_available();
    for (seed, mats) in [(1u64, 1usize), (2, 2), (3, 2)] {
        let all = materials();
        let table = MaterialTable::new(&all[..mats]);
        let b = bed(seed);
        for rolling in [RollingModel::None, RollingModel::Cdt] {
            for update_history in [true, false] {
                for limit_force in [false, true] {
                    let s = ContactSettings {
                        rolling,
                        limit_force,
                        dt: 1e-5,
                        update_history,
                    };
                    let want = run(&b, &table, s, true, false, false);
                    // the bed exercises what it should: touching and not, slip and stick
                    assert!(want.0 > 40 && want.0 < b.partners.len(), "{}", want.0);
                    assert!(bits(&run(&b, &table, s, true, false, true)) == bits(&want));
                    for dilute in [false, true] {
                        let got = run(&b, &table, s, false, false, dilute);
                        assert!(
                            bits(&got) == bits(&want),
                            "generic {s:?} seed {seed} {dilute}"
                        );
                        if avx2 {
                            let got = run(&b, &table, s, false, true, dilute);
                            assert!(bits(&got) == bits(&want), "avx2 {s:?} seed {seed} {dilute}");
                        }
                    }
                }
            }
        }
    }
}
