//! [`NeighborGrid::build_periodic`]: the hierarchical grid in a laterally periodic box, run on
//! the grains plus their periodic images near the lower faces (half of the shift directions),
//! the pairs against an image mapped back to the grain.

use super::NeighborGrid;
use crate::neighbors::PairList;

/// Image shifts of a periodic build: one of each pair ±s (the first non-zero component
/// positive), so that a pair across a seam is found exactly once, grain against image.
const HALF_SHIFTS: [[i8; 3]; 13] = [
    [1, -1, -1],
    [1, -1, 0],
    [1, -1, 1],
    [1, 0, -1],
    [1, 0, 0],
    [1, 0, 1],
    [1, 1, -1],
    [1, 1, 0],
    [1, 1, 1],
    [0, 1, -1],
    [0, 1, 0],
    [0, 1, 1],
    [0, 0, 1],
];

impl NeighborGrid {
    /// [`NeighborGrid::build`] in a periodic box: all pairs (i, j), i < j, whose minimum-image
    /// separation is below r_i + r_j + skin (m). `lo` is the lower corner of the period and
    /// `len` its length per axis (0: not periodic); every centre must lie in [lo, lo + len) on
    /// the periodic axes, and each period must exceed 2 (2 r_max + skin) so that the minimum
    /// image is unique (the engine checks both).
    ///
    /// Images: each grain within the largest cutoff 2 r_max + skin of a lower face gets a copy
    /// shifted by +L beyond the upper face (and the edge and corner copies for two periodic
    /// axes), for half of the 26 shift directions only, so that a pair across a seam is seen
    /// once, as grain against image. The hierarchical grid runs on grains plus images; pairs
    /// against an image are mapped back to the grain and the rows re-sorted. Output is the same
    /// for any thread count.
    pub fn build_periodic(
        &mut self,
        pos: &[[f64; 3]],
        radius: &[f64],
        skin: f64,
        lo: [f64; 3],
        len: [f64; 3],
        pairs: &mut PairList,
    ) {
        assert_eq!(pos.len(), radius.len(), "pos and radius lengths differ");
        let n = pos.len();
        if len.iter().all(|&l| l <= 0.0) || n == 0 {
            return self.build(pos, radius, skin, pairs);
        }
        let rmax = radius.iter().copied().fold(0.0f64, f64::max);
        let reach = 2.0 * rmax + skin;
        let mut ipos = std::mem::take(&mut self.img_pos);
        let mut irad = std::mem::take(&mut self.img_radius);
        let mut src = std::mem::take(&mut self.img_src);
        let mut tmp = std::mem::take(&mut self.img_pairs);
        let mut rows = std::mem::take(&mut self.img_rows);
        ipos.clear();
        irad.clear();
        src.clear();
        ipos.extend_from_slice(pos);
        irad.extend_from_slice(radius);
        for s in HALF_SHIFTS {
            if (0..3).any(|d| s[d] != 0 && len[d] <= 0.0) {
                continue;
            }
            for (i, (x, &r)) in pos.iter().zip(radius).enumerate() {
                let near = (0..3).all(|d| match s[d] {
                    0 => true,
                    1 => x[d] - lo[d] < reach,
                    _ => lo[d] + len[d] - x[d] < reach,
                });
                if near {
                    ipos.push(std::array::from_fn(|d| x[d] + f64::from(s[d]) * len[d]));
                    irad.push(r);
                    src.push(i as u32);
                }
            }
        }
        self.build(&ipos, &irad, skin, &mut tmp);
        // rows of the result: grain-grain pairs keep their row; grain-image pairs (a, img b)
        // become (min(a, b), max(a, b)); image-image pairs repeat a grain-image pair and go
        rows.clear();
        rows.resize(n + 1, 0);
        for a in 0..n {
            for &b in tmp.partners_of(a) {
                let b = b as usize;
                if b < n {
                    rows[a + 1] += 1;
                } else {
                    let j = src[b - n] as usize;
                    if j != a {
                        rows[a.min(j) + 1] += 1;
                    }
                }
            }
        }
        for i in 0..n {
            rows[i + 1] += rows[i];
        }
        pairs.offsets.clear();
        pairs.offsets.extend_from_slice(&rows);
        pairs.partners.clear();
        pairs.partners.resize(rows[n], 0);
        for a in 0..n {
            for &b in tmp.partners_of(a) {
                let b = b as usize;
                let (row, partner) = if b < n {
                    (a, b)
                } else {
                    let j = src[b - n] as usize;
                    if j == a {
                        continue;
                    }
                    (a.min(j), a.max(j))
                };
                pairs.partners[rows[row]] = partner as u32;
                rows[row] += 1;
            }
        }
        let offsets = &pairs.offsets;
        let mut rest = &mut pairs.partners[..];
        for i in 0..n {
            let (row, tail) = std::mem::take(&mut rest).split_at_mut(offsets[i + 1] - offsets[i]);
            row.sort_unstable();
            debug_assert!(
                row.windows(2).all(|w| w[0] < w[1]),
                "a pair seen twice: period too short for the cutoff"
            );
            rest = tail;
        }
        self.img_pos = ipos;
        self.img_radius = irad;
        self.img_src = src;
        self.img_pairs = tmp;
        self.img_rows = rows;
    }
}
