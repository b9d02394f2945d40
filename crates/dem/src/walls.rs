//! Container walls: planes and the inner side of a vertical cylinder. Walls have infinite
//! radius and mass; all walls move together by the vibration offset.

use crate::config::Container;
use serde::{Deserialize, Serialize};

/// One wall, in the container's rest frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum WallShape {
    /// Plane through `point` with unit `normal` pointing into the container.
    Plane { normal: [f64; 3], point: [f64; 3] },
    /// Inner side of a cylinder with axis z.
    CylinderInner { center: [f64; 2], radius: f64 },
}

/// A plane wall as (unit normal pointing into the container, a point of the plane).
pub type Plane = ([f64; 3], [f64; 3]);

/// Signed distance of `x` from a plane wall (positive inside), as [`WallShape::contact`]
/// computes it.
#[inline(always)]
fn plane_distance(p: &Plane, x: [f64; 3]) -> f64 {
    let (normal, point) = p;
    (x[0] - point[0]) * normal[0] + (x[1] - point[1]) * normal[1] + (x[2] - point[2]) * normal[2]
}

/// Bit w set when plane w touches the sphere (x, r): exactly when
/// [`WallShape::contact`] of that plane returns Some (the same operations). A cheap pre-test
/// that lets the engine skip the wall loop of a particle that touches no wall.
#[inline(always)]
///
/// Planes are tested four at a time with the four bits formed by hand: written as one loop
/// over the planes, LLVM vectorised it into ~60 byte-shuffling instructions per four planes
/// (the pre-test cost ~160 instructions per grain near a wall, 7 % of a dense binary step).
pub fn planes_touching(planes: &[Plane], x: [f64; 3], r: f64) -> u8 {
    let mut bits = 0u8;
    let mut w = 0u32;
    let mut quads = planes.chunks_exact(4);
    for c in &mut quads {
        let t: [bool; 4] = std::array::from_fn(|l| r - plane_distance(&c[l], x) > 0.0);
        let four = u8::from(t[0]) | u8::from(t[1]) << 1 | u8::from(t[2]) << 2 | u8::from(t[3]) << 3;
        bits |= four.wrapping_shl(w);
        w += 4;
    }
    for (k, p) in quads.remainder().iter().enumerate() {
        bits |= u8::from(r - plane_distance(p, x) > 0.0).wrapping_shl(w + k as u32);
    }
    bits
}

impl WallShape {
    /// Contact of a sphere (centre `x` in the wall's rest frame, radius `r`) with this wall:
    /// `(en, delta)` with `en` pointing from the wall to the sphere, or `None` if apart.
    #[inline(always)]
    pub fn contact(&self, x: [f64; 3], r: f64) -> Option<([f64; 3], f64)> {
        match *self {
            WallShape::Plane { normal, point } => {
                let delta = r - plane_distance(&(normal, point), x);
                if delta > 0.0 {
                    Some((normal, delta))
                } else {
                    None
                }
            }
            WallShape::CylinderInner { center, radius } => {
                let dx = x[0] - center[0];
                let dy = x[1] - center[1];
                let rho2 = dx * dx + dy * dy;
                let lim = radius - r;
                if lim > 0.0 && rho2 <= lim * lim {
                    return None;
                }
                let rho = rho2.sqrt();
                let delta = rho + r - radius;
                if delta <= 0.0 || rho == 0.0 {
                    return None;
                }
                Some(([-dx / rho, -dy / rho, 0.0], delta))
            }
        }
    }

    /// Signed distance of a point from the wall, positive inside the container.
    pub fn inside_distance(&self, x: [f64; 3]) -> f64 {
        match *self {
            WallShape::Plane { normal, point } => {
                (x[0] - point[0]) * normal[0]
                    + (x[1] - point[1]) * normal[1]
                    + (x[2] - point[2]) * normal[2]
            }
            WallShape::CylinderInner { center, radius } => {
                radius - ((x[0] - center[0]).powi(2) + (x[1] - center[1]).powi(2)).sqrt()
            }
        }
    }
}

/// The walls of a container.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Walls {
    /// Wall list (at most 6).
    pub shapes: Vec<WallShape>,
}

impl Walls {
    /// Walls of a container: box = 5 or 6 planes, less 2 per periodic axis; cylinder = side,
    /// bottom and (closed) top.
    pub fn from_container(c: &Container) -> Self {
        let mut shapes = Vec::new();
        match c {
            Container::Box {
                lo,
                hi,
                open_top,
                periodic,
            } => {
                for d in 0..3 {
                    // no walls across a periodic axis
                    if periodic.iter().any(|a| a.index() == d) {
                        continue;
                    }
                    let mut n = [0.0; 3];
                    n[d] = 1.0;
                    shapes.push(WallShape::Plane {
                        normal: n,
                        point: *lo,
                    });
                    if d < 2 || !open_top {
                        let mut n = [0.0; 3];
                        n[d] = -1.0;
                        shapes.push(WallShape::Plane {
                            normal: n,
                            point: *hi,
                        });
                    }
                }
            }
            Container::Cylinder {
                center,
                radius,
                z_lo,
                z_hi,
                open_top,
            } => {
                shapes.push(WallShape::CylinderInner {
                    center: *center,
                    radius: *radius,
                });
                shapes.push(WallShape::Plane {
                    normal: [0.0, 0.0, 1.0],
                    point: [center[0], center[1], *z_lo],
                });
                if !open_top {
                    shapes.push(WallShape::Plane {
                        normal: [0.0, 0.0, -1.0],
                        point: [center[0], center[1], *z_hi],
                    });
                }
            }
        }
        Walls { shapes }
    }

    /// The walls as planes when every wall is a plane (a box, at most 8 walls); None otherwise.
    pub fn planes(&self) -> Option<Vec<Plane>> {
        if self.shapes.len() > 8 {
            return None;
        }
        self.shapes
            .iter()
            .map(|w| match *w {
                WallShape::Plane { normal, point } => Some((normal, point)),
                WallShape::CylinderInner { .. } => None,
            })
            .collect()
    }

    /// Number of walls.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// True when there are no walls.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Smallest signed inside distance of a point over all walls (negative = outside).
    pub fn min_inside_distance(&self, x: [f64; 3]) -> f64 {
        self.shapes
            .iter()
            .map(|w| w.inside_distance(x))
            .fold(f64::INFINITY, f64::min)
    }
}

/// Fast test whether a particle has left the container (centre beyond a wall by more than
/// its radius, or far above an open top: 10 container heights).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscapeTest {
    lo: [f64; 3],
    hi: [f64; 3],
    cylinder: Option<([f64; 2], f64)>,
}

impl EscapeTest {
    /// Test for a container.
    pub fn new(c: &Container) -> Self {
        let (z_lo, z_hi) = c.z_range();
        let top = |open: bool| {
            if open {
                z_hi + 10.0 * (z_hi - z_lo)
            } else {
                z_hi
            }
        };
        match c {
            Container::Box {
                lo, hi, open_top, ..
            } => {
                // a periodic axis has no walls to leave through: wrapped positions stay in
                // [lo, hi) (lab frame; the test sees them in the wall frame, shifted by the
                // vibration), so only a jump of about a period in one step (a blow-up) is
                // reported there
                let per = c.periods();
                EscapeTest {
                    lo: std::array::from_fn(|d| lo[d] - per[d]),
                    hi: [hi[0] + per[0], hi[1] + per[1], top(*open_top)],
                    cylinder: None,
                }
            }
            Container::Cylinder {
                center,
                radius,
                z_lo,
                open_top,
                ..
            } => EscapeTest {
                lo: [center[0] - radius, center[1] - radius, *z_lo],
                hi: [center[0] + radius, center[1] + radius, top(*open_top)],
                cylinder: Some((*center, *radius)),
            },
        }
    }

    /// [`EscapeTest::escaped`] for a sphere known to be inside every wall (the engine's
    /// particles far from all walls since the last list build): only the open top remains to
    /// be crossed, so only its bound is tested (the other bounds are walls). Same answer.
    #[inline(always)]
    pub fn escaped_inside_walls(&self, x: [f64; 3], r: f64) -> bool {
        x[2] > self.hi[2] + r
    }

    /// True if the sphere (x in the wall rest frame, r) is outside.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)]
    pub fn escaped(&self, x: [f64; 3], r: f64) -> bool {
        let mut out = false;
        for d in 0..3 {
            out |= x[d] < self.lo[d] - r || x[d] > self.hi[d] + r;
        }
        if let Some((c, rc)) = self.cylinder {
            let dx = x[0] - c[0];
            let dy = x[1] - c[1];
            let lim = rc + r;
            out |= dx * dx + dy * dy > lim * lim;
        }
        out
    }
}
