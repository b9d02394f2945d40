//! Both grids against brute force: radii spreads, cell borders, far offsets, thread counts,
//! buffer reuse and periodic boxes.

use super::hierarchical::MAX_LEVELS;
use super::*;

/// Test data come from the engine's own generator.
use crate::rng::Rng;

/// Standard normal deviate (Box–Muller) for log-normal test radii.
fn normal(rng: &mut Rng) -> f64 {
    let u = rng.uniform().max(1e-300);
    let v = rng.uniform();
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

fn brute(pos: &[[f64; 3]], radius: &[f64], skin: f64) -> PairList {
    let n = pos.len();
    let mut pl = PairList::new();
    for i in 0..n {
        for j in i + 1..n {
            let cut = radius[i] + radius[j] + skin;
            if dist2(&pos[i], &pos[j]) < cut * cut {
                pl.partners.push(j as u32);
            }
        }
        pl.offsets.push(pl.partners.len());
    }
    pl
}

fn check(pos: &[[f64; 3]], radius: &[f64], skin: f64) -> PairList {
    let expect = brute(pos, radius, skin);
    let mut grid = NeighborGrid::new();
    let mut got = PairList::new();
    grid.build(pos, radius, skin, &mut got);
    assert_eq!(got, expect, "hierarchical grid differs from brute force");
    // second build on the same buffers gives the same answer
    grid.build(pos, radius, skin, &mut got);
    assert_eq!(got, expect, "rebuild differs");
    let mut uni = UniformGrid::new();
    let mut got_u = PairList::new();
    uni.build(pos, radius, skin, &mut got_u);
    assert_eq!(got_u, expect, "uniform baseline differs from brute force");
    expect
}

/// Random positions in a cube sized so that the solid volume fraction is `phi`
/// (overlaps allowed: this is a geometric test, not a packing).
fn cloud(rng: &mut Rng, radius: &[f64], phi: f64, origin: f64) -> Vec<[f64; 3]> {
    let vs: f64 = radius
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
        .sum();
    let side = (vs / phi).cbrt();
    (0..radius.len())
        .map(|_| [0, 1, 2].map(|_| origin + side * rng.uniform()))
        .collect()
}

fn binary(rng: &mut Rng, n: usize, ratio: f64, n_big: usize) -> Vec<f64> {
    let r = 1e-3;
    let mut v: Vec<f64> = (0..n).map(|_| r * (0.95 + 0.1 * rng.uniform())).collect();
    for _ in 0..n_big {
        let idx = (rng.next_u64() as usize) % n;
        v[idx] = r * ratio * (0.95 + 0.1 * rng.uniform());
    }
    v
}

#[test]
fn empty_and_single() {
    let mut g = NeighborGrid::new();
    let mut pl = PairList::new();
    g.build(&[], &[], 1e-4, &mut pl);
    assert_eq!(pl.offsets, vec![0]);
    assert!(pl.is_empty());
    g.build(&[[1.0, -2.0, 3.0]], &[1e-3], 1e-4, &mut pl);
    assert_eq!(pl.offsets, vec![0, 0]);
    assert_eq!(pl.partners_of(0), &[] as &[u32]);
    g.build(&[], &[], 0.0, &mut pl);
    assert_eq!(pl.n_particles(), 0);
}

#[test]
fn uniform_radii() {
    let mut rng = Rng::seed_from_u64(1);
    let radius: Vec<f64> = (0..3000).map(|_| 1e-3 * (0.5 + rng.uniform())).collect();
    let pos = cloud(&mut rng, &radius, 0.4, 0.0);
    let pl = check(&pos, &radius, 2e-4);
    assert!(pl.len() > 3000, "test set too sparse: {}", pl.len());
}

#[test]
fn binary_ratios() {
    for (seed, ratio, n_big) in [(2, 14.0, 20), (3, 50.0, 4), (4, 100.0, 2), (5, 100.0, 1)] {
        let mut rng = Rng::seed_from_u64(seed);
        let radius = binary(&mut rng, 3000, ratio, n_big);
        // small grains dense around the big ones: big grains volume ~ comparable
        let pos = cloud(&mut rng, &radius, 0.6, -0.01);
        let pl = check(&pos, &radius, 1e-4);
        assert!(pl.len() > 100, "ratio {ratio}: only {} pairs", pl.len());
    }
}

#[test]
fn lognormal() {
    let mut rng = Rng::seed_from_u64(6);
    let radius: Vec<f64> = (0..3000)
        .map(|_| 1e-3 * (0.8 * normal(&mut rng)).exp().min(60.0))
        .collect();
    let pos = cloud(&mut rng, &radius, 0.5, 0.02);
    check(&pos, &radius, 1e-4);
    check(&pos, &radius, 0.0);
    check(&pos, &radius, 3e-3);
}

#[test]
fn coincident_and_near_coincident() {
    let mut pos = vec![[0.1, 0.1, 0.1]; 5];
    pos.push([0.1 + 1e-15, 0.1, 0.1]);
    pos.push([0.1, 0.1 - 1e-17, 0.1]);
    pos.push([0.1 + 2e-3, 0.1, 0.1]);
    let radius = vec![1e-3; pos.len()];
    let pl = check(&pos, &radius, 0.0);
    assert!(pl.len() >= 7 * 6 / 2);
    // zero radii, zero skin: nothing can be closer than 0
    let pl0 = check(&pos, &vec![0.0; pos.len()], 0.0);
    assert!(pl0.is_empty());
}

#[test]
fn exactly_on_cell_borders_and_cutoff() {
    // lattice spacing = cutoff exactly: distance == cut must NOT be a pair; with the
    // diagonal and a slightly smaller spacing it must
    let r = 0.5e-3;
    let skin = 1e-4;
    let cut = 2.0 * r + skin;
    for spacing in [cut, cut * (1.0 - 1e-12), cut * 0.5, cut * 2.0] {
        let mut pos = Vec::new();
        for a in 0..6 {
            for b in 0..6 {
                for c in 0..6 {
                    pos.push([a as f64 * spacing, b as f64 * spacing, c as f64 * spacing]);
                }
            }
        }
        let radius = vec![r; pos.len()];
        check(&pos, &radius, skin);
    }
}

#[test]
fn negative_coordinates_and_far_offsets() {
    let mut rng = Rng::seed_from_u64(7);
    let radius: Vec<f64> = (0..1500).map(|_| 1e-3 * (0.2 + rng.uniform())).collect();
    let pos = cloud(&mut rng, &radius, 0.3, -50.0);
    check(&pos, &radius, 1e-4);
    // a far outlier stretches the box past the 20-bit cell-coordinate wrap
    let mut pos2 = pos.clone();
    pos2[0] = [1e4, -1e4, 3e3];
    pos2[1] = [1e4 + 1e-3, -1e4, 3e3];
    check(&pos2, &radius, 1e-4);
}

#[test]
fn single_huge_grain_among_tiny_ones() {
    let mut rng = Rng::seed_from_u64(8);
    let n = 4000;
    let r = 1e-4;
    let mut radius = vec![r; n];
    radius[1234] = 100.0 * r;
    let mut pos: Vec<[f64; 3]> = (0..n)
        .map(|_| [0, 1, 2].map(|_| 0.025 * (rng.uniform() - 0.5)))
        .collect();
    pos[1234] = [0.0, 0.0, 0.0];
    // put tiny grains right on the big surface
    for p in pos.iter_mut().take(500) {
        let v = [normal(&mut rng), normal(&mut rng), normal(&mut rng)];
        let nv = dist2(&v, &[0.0; 3]).sqrt();
        let d = 101.0 * r + (rng.uniform() - 0.5) * 4e-5;
        *p = v.map(|x| x / nv * d);
    }
    let pl = check(&pos, &radius, 5e-5);
    let big_pairs = pl.iter().filter(|&(i, j)| i == 1234 || j == 1234).count();
    assert!(big_pairs > 200, "big grain has only {big_pairs} partners");
    let g = {
        let mut g = NeighborGrid::new();
        let mut p = PairList::new();
        g.build(&pos, &radius, 5e-5, &mut p);
        g
    };
    let occupied = g.levels().iter().filter(|l| l.count > 0).count();
    assert_eq!(occupied, 2);
}

#[test]
fn ratio_beyond_max_levels() {
    // 1:10^4 (more size classes than MAX_LEVELS): the finest grains share the last level
    let mut rng = Rng::seed_from_u64(11);
    let n = 2500;
    let mut radius: Vec<f64> = (0..n)
        .map(|_| 1e-6 * 10f64.powf(2.0 * rng.uniform()))
        .collect();
    for r in radius.iter_mut().take(5) {
        *r = 1e-2;
    }
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|_| [0, 1, 2].map(|_| 0.004 * rng.uniform()))
        .collect();
    let pl = check(&pos, &radius, 1e-6);
    assert!(pl.len() > 5 * (n - 5) / 2, "big grains must see most fines");
    let mut g = NeighborGrid::new();
    let mut p = PairList::new();
    g.build(&pos, &radius, 1e-6, &mut p);
    assert_eq!(g.levels().len(), MAX_LEVELS);
    assert!(g.levels()[0].count > 0 && g.levels()[MAX_LEVELS - 1].count == 5);
}

#[test]
fn thread_count_independent() {
    let mut rng = Rng::seed_from_u64(9);
    let radius: Vec<f64> = (0..20000)
        .map(|_| 1e-3 * (0.7 * normal(&mut rng)).exp().min(30.0))
        .collect();
    let pos = cloud(&mut rng, &radius, 0.5, 0.0);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut g = NeighborGrid::new();
            let mut p = PairList::new();
            g.build(&pos, &radius, 1e-4, &mut p);
            p
        })
    };
    let a = run(1);
    let b = run(4);
    assert_eq!(a, b);
    assert!(a.len() > 10000);
    let mut u = UniformGrid::new();
    let mut c = PairList::new();
    u.build(&pos, &radius, 1e-4, &mut c);
    assert_eq!(a, c);
}

#[test]
fn steady_state_reuses_buffers() {
    let mut rng = Rng::seed_from_u64(10);
    let radius: Vec<f64> = (0..5000).map(|_| 1e-3 * (0.5 + rng.uniform())).collect();
    let mut pos = cloud(&mut rng, &radius, 0.4, 0.0);
    let mut g = NeighborGrid::new();
    let mut p = PairList::new();
    g.build(&pos, &radius, 1e-4, &mut p);
    g.build(&pos, &radius, 1e-4, &mut p);
    let caps = (
        g.buffer_capacities(),
        p.partners.capacity(),
        p.offsets.capacity(),
    );
    for p_ in pos.iter_mut() {
        p_[0] += 1e-6; // tiny move, same structure
    }
    g.build(&pos, &radius, 1e-4, &mut p);
    assert_eq!(
        caps,
        (
            g.buffer_capacities(),
            p.partners.capacity(),
            p.offsets.capacity()
        )
    );
}

/// Brute-force minimum-image pairs.
fn brute_periodic(pos: &[[f64; 3]], radius: &[f64], skin: f64, len: [f64; 3]) -> PairList {
    let n = pos.len();
    let mut pl = PairList::new();
    for i in 0..n {
        for j in i + 1..n {
            let mut d = [0.0; 3];
            for k in 0..3 {
                d[k] = pos[i][k] - pos[j][k];
                if len[k] > 0.0 {
                    d[k] -= len[k] * (d[k] / len[k]).round();
                }
            }
            let cut = radius[i] + radius[j] + skin;
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < cut * cut {
                pl.partners.push(j as u32);
            }
        }
        pl.offsets.push(pl.partners.len());
    }
    pl
}

#[test]
fn periodic_matches_brute_force() {
    for (seed, axes) in [(21, [true, true]), (22, [true, false]), (23, [false, true])] {
        let mut rng = Rng::seed_from_u64(seed);
        let radius = binary(&mut rng, 2500, 5.0, 30);
        let lo = [-0.01, 0.02, 0.0];
        let side = 0.03;
        let len = [
            if axes[0] { side } else { 0.0 },
            if axes[1] { side } else { 0.0 },
            0.0,
        ];
        let pos: Vec<[f64; 3]> = (0..radius.len())
            .map(|_| std::array::from_fn(|d| lo[d] + side * rng.uniform()))
            .collect();
        let expect = brute_periodic(&pos, &radius, 1e-4, len);
        let mut g = NeighborGrid::new();
        let mut got = PairList::new();
        g.build_periodic(&pos, &radius, 1e-4, lo, len, &mut got);
        assert_eq!(
            got, expect,
            "periodic grid differs from brute force ({axes:?})"
        );
        let seam = expect
            .iter()
            .filter(|&(i, j)| {
                (0..2).any(|k| len[k] > 0.0 && (pos[i][k] - pos[j][k]).abs() > 0.5 * side)
            })
            .count();
        assert!(seam > 50, "too few pairs across the seam: {seam}");
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let got3 = pool.install(|| {
            let mut g = NeighborGrid::new();
            let mut p = PairList::new();
            g.build_periodic(&pos, &radius, 1e-4, lo, len, &mut p);
            p
        });
        assert_eq!(got3, expect, "periodic build depends on the thread count");
    }
}
