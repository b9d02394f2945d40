//! [`UniformGrid`]: the single uniform grid of LIGGGHTS / LAMMPS `neighbor bin`, kept as the
//! reference that the tests and `benches/neighbors.rs` compare [`super::NeighborGrid`] against.

use super::{dist2, ifloor, pack, PairList, CHUNK, SAFETY};
use rayon::prelude::*;

/// Baseline for benchmarks and tests: one uniform grid binned at the largest cutoff
/// `2 r_max + skin` (what LIGGGHTS' `neighbor bin` does for polydisperse systems): a dense bin
/// array (counting sort, positions gathered in bin order), full 27-cell stencil, one pass,
/// parallel over fixed chunks of particles.
/// Same output as [`NeighborGrid::build`](super::NeighborGrid::build); its cost per particle grows like the cube of the size
/// ratio, because every bin holds ~(d_max / d_min)³ small grains. Falls back to a sorted-key
/// binary search when the dense bin array would exceed 8 N bins.
#[derive(Debug, Default)]
pub struct UniformGrid {
    cell_of: Vec<usize>,
    bin_start: Vec<u32>,
    bin_cursor: Vec<u32>,
    sorted: Vec<u32>,
    spos: Vec<[f64; 4]>,
    keys: Vec<(u64, u32)>,
    chunk_rows: Vec<(Vec<u32>, Vec<u32>)>,
}

impl UniformGrid {
    /// Empty grid.
    pub fn new() -> Self {
        Self::default()
    }

    /// Same contract as [`NeighborGrid::build`](super::NeighborGrid::build).
    pub fn build(&mut self, pos: &[[f64; 3]], radius: &[f64], skin: f64, pairs: &mut PairList) {
        assert_eq!(pos.len(), radius.len());
        let n = pos.len();
        pairs.offsets.clear();
        pairs.partners.clear();
        pairs.offsets.push(0);
        if n == 0 {
            return;
        }
        let rmax = radius.iter().cloned().fold(0.0, f64::max);
        let cell = ((2.0 * rmax + skin) * (1.0 + SAFETY)).max(f64::MIN_POSITIVE);
        let inv = 1.0 / cell;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in pos {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        let dims = [
            ((hi[0] - lo[0]) * inv).floor() + 1.0,
            ((hi[1] - lo[1]) * inv).floor() + 1.0,
            ((hi[2] - lo[2]) * inv).floor() + 1.0,
        ];
        let cidx = |p: &[f64; 3]| {
            [
                ifloor((p[0] - lo[0]) * inv),
                ifloor((p[1] - lo[1]) * inv),
                ifloor((p[2] - lo[2]) * inv),
            ]
        };
        let dense = dims[0] * dims[1] * dims[2] <= 8.0 * n as f64 + 64.0;
        let dims = dims.map(|x| x as i64);
        let lin = |c: [i64; 3]| ((c[0] * dims[1] + c[1]) * dims[2] + c[2]) as usize;
        if dense {
            let nb = (dims[0] * dims[1] * dims[2]) as usize;
            self.cell_of.clear();
            self.cell_of.extend(pos.iter().map(|p| lin(cidx(p))));
            self.bin_start.clear();
            self.bin_start.resize(nb + 1, 0);
            for &c in &self.cell_of {
                self.bin_start[c + 1] += 1;
            }
            for b in 0..nb {
                self.bin_start[b + 1] += self.bin_start[b];
            }
            self.sorted.clear();
            self.sorted.resize(n, 0);
            self.bin_cursor.clear();
            self.bin_cursor.extend_from_slice(&self.bin_start[..nb]);
            for (i, &c) in self.cell_of.iter().enumerate() {
                self.sorted[self.bin_cursor[c] as usize] = i as u32;
                self.bin_cursor[c] += 1;
            }
            // positions gathered in bin order (LIGGGHTS gets similar locality from atom sorting)
            self.spos.clear();
            self.spos.extend(self.sorted.iter().map(|&i| {
                [
                    pos[i as usize][0],
                    pos[i as usize][1],
                    pos[i as usize][2],
                    radius[i as usize],
                ]
            }));
        } else {
            self.keys.clear();
            self.keys.extend(
                pos.iter()
                    .enumerate()
                    .map(|(i, p)| (pack(0, cidx(p)), i as u32)),
            );
            self.keys.par_sort_unstable();
        }
        let nchunks = n.div_ceil(CHUNK);
        if self.chunk_rows.len() < nchunks {
            self.chunk_rows.resize_with(nchunks, Default::default);
        }
        let mut chunk_rows = std::mem::take(&mut self.chunk_rows);
        {
            let this = &*self;
            chunk_rows[..nchunks]
                .par_iter_mut()
                .enumerate()
                .for_each(|(ci, (part, lens))| {
                    part.clear();
                    lens.clear();
                    for i in ci * CHUNK..((ci + 1) * CHUNK).min(n) {
                        let before = part.len();
                        let c = cidx(&pos[i]);
                        let (xi, ri) = (pos[i], radius[i]);
                        let mut visit = |j: u32, xj: &[f64; 4]| {
                            if j as usize > i {
                                let cut = ri + xj[3] + skin;
                                let d2 = dist2(&xi, &[xj[0], xj[1], xj[2]]);
                                if d2 < cut * cut {
                                    part.push(j);
                                }
                            }
                        };
                        for dx in -1..=1 {
                            for dy in -1..=1 {
                                for dz in -1..=1 {
                                    let cc = [c[0] + dx, c[1] + dy, c[2] + dz];
                                    if dense {
                                        if (0..3).any(|d| cc[d] < 0 || cc[d] >= dims[d]) {
                                            continue;
                                        }
                                        let b = lin(cc);
                                        let (s, e) = (this.bin_start[b], this.bin_start[b + 1]);
                                        for k in s as usize..e as usize {
                                            visit(this.sorted[k], &this.spos[k]);
                                        }
                                    } else {
                                        let k = pack(0, cc);
                                        let s = this.keys.partition_point(|e| e.0 < k);
                                        for &(kk, j) in &this.keys[s..] {
                                            if kk != k {
                                                break;
                                            }
                                            let q = &pos[j as usize];
                                            visit(j, &[q[0], q[1], q[2], radius[j as usize]]);
                                        }
                                    }
                                }
                            }
                        }
                        part[before..].sort_unstable();
                        lens.push((part.len() - before) as u32);
                    }
                });
        }
        for (part, lens) in &chunk_rows[..nchunks] {
            for &l in lens {
                let last = *pairs.offsets.last().unwrap();
                pairs.offsets.push(last + l as usize);
            }
            pairs.partners.extend_from_slice(part);
        }
        self.chunk_rows = chunk_rows;
    }
}
