//! Walls as seen by the fluid and the parcels.
//!
//! The domain is a box whose faces are walls, periodic or open boundaries.
//! Solids inside the domain are described by a signed distance (negative
//! inside the solid). From it each cell gets an open-volume fraction and each
//! face an open-area fraction, which the fluid operators and the parcel–grid
//! mapping use, so that a solid does not have to be a staircase of blocked
//! cells. Parcels collide with the exact surface.

use crate::grid::Grid;
use crate::scene::{Boundary, Solid, Vec3};

/// Signed distance to a solid [m]: negative inside.
pub fn solid_distance(s: &Solid, x: Vec3) -> f64 {
    match s {
        Solid::Box { min, max } => {
            let mut outside = 0.0f64;
            let mut inside = f64::NEG_INFINITY;
            for a in 0..3 {
                let c = 0.5 * (min[a] + max[a]);
                let e = 0.5 * (max[a] - min[a]);
                let q = (x[a] - c).abs() - e;
                outside += q.max(0.0).powi(2);
                inside = inside.max(q);
            }
            if inside > 0.0 {
                outside.sqrt()
            } else {
                inside
            }
        }
    }
}

/// Number of sub-samples per axis used to estimate open fractions.
const SUBSAMPLES: usize = 6;

/// The walls of a scene: the domain box and the solids inside it.
#[derive(Debug, Clone)]
pub struct Geometry {
    pub lo: Vec3,
    pub hi: Vec3,
    /// Per domain face: parcels bounce (`true`) or leave (`false`); periodic
    /// axes wrap instead.
    pub parcel_wall: [[bool; 2]; 3],
    pub periodic: [bool; 3],
    pub solids: Vec<Solid>,
    /// Open-volume fraction of each cell (1 = all fluid/particles, 0 = solid).
    pub cell_open: Vec<f64>,
    /// Open-area fraction of each face, per axis.
    pub face_open: [Vec<f64>; 3],
}

impl Geometry {
    pub fn new(grid: &Grid, boundaries: &[[Boundary; 2]; 3], solids: &[Solid]) -> Self {
        let mut parcel_wall = [[true; 2]; 3];
        let mut periodic = [false; 3];
        for a in 0..3 {
            for s in 0..2 {
                parcel_wall[a][s] = !matches!(boundaries[a][s], Boundary::PressureOutlet { .. });
            }
            periodic[a] = matches!(boundaries[a][0], Boundary::Periodic);
        }
        let mut g = Geometry {
            lo: grid.origin,
            hi: grid.max_corner(),
            parcel_wall,
            periodic,
            solids: solids.to_vec(),
            cell_open: vec![1.0; grid.ncells()],
            face_open: [
                vec![1.0; grid.nfaces(0)],
                vec![1.0; grid.nfaces(1)],
                vec![1.0; grid.nfaces(2)],
            ],
        };
        if !solids.is_empty() {
            g.compute_open_fractions(grid);
        }
        g
    }

    /// Signed distance to the nearest internal solid (∞ when there is none).
    pub fn solid_distance(&self, x: Vec3) -> f64 {
        self.solids
            .iter()
            .map(|s| solid_distance(s, x))
            .fold(f64::INFINITY, f64::min)
    }

    /// Outward normal of the solids' surface at `x` (from the distance gradient).
    pub fn solid_normal(&self, x: Vec3) -> Vec3 {
        let h = 1e-7 * (self.hi[0] - self.lo[0]).max(self.hi[2] - self.lo[2]);
        let mut n = [0.0; 3];
        for a in 0..3 {
            let mut xp = x;
            let mut xm = x;
            xp[a] += h;
            xm[a] -= h;
            n[a] = self.solid_distance(xp) - self.solid_distance(xm);
        }
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if l > 0.0 {
            [n[0] / l, n[1] / l, n[2] / l]
        } else {
            [0.0, 0.0, 1.0]
        }
    }

    fn compute_open_fractions(&mut self, grid: &Grid) {
        let m = SUBSAMPLES;
        let inv = 1.0 / m as f64;
        for c in 0..grid.ncells() {
            let ijk = grid.cell_ijk(c);
            let mut open = 0usize;
            for s in 0..m * m * m {
                let sub = [s % m, (s / m) % m, s / (m * m)];
                let mut x = [0.0; 3];
                for a in 0..3 {
                    x[a] =
                        grid.origin[a] + (ijk[a] as f64 + (sub[a] as f64 + 0.5) * inv) * grid.h[a];
                }
                if self.solid_distance(x) > 0.0 {
                    open += 1;
                }
            }
            self.cell_open[c] = open as f64 / (m * m * m) as f64;
        }
        for axis in 0..3 {
            let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
            for f in 0..grid.nfaces(axis) {
                let ijk = grid.face_ijk(axis, f);
                let mut open = 0usize;
                for s in 0..m * m {
                    let mut x = [0.0; 3];
                    x[axis] = grid.origin[axis] + ijk[axis] as f64 * grid.h[axis];
                    x[b] =
                        grid.origin[b] + (ijk[b] as f64 + ((s % m) as f64 + 0.5) * inv) * grid.h[b];
                    x[c] =
                        grid.origin[c] + (ijk[c] as f64 + ((s / m) as f64 + 0.5) * inv) * grid.h[c];
                    if self.solid_distance(x) > 0.0 {
                        open += 1;
                    }
                }
                self.face_open[axis][f] = open as f64 / (m * m) as f64;
            }
        }
    }

    /// Is `x` in the open part of the domain (inside the box, outside every solid)?
    pub fn is_open(&self, x: Vec3) -> bool {
        (0..3).all(|a| x[a] >= self.lo[a] && x[a] <= self.hi[a]) && self.solid_distance(x) > 0.0
    }
}

/// What happened to a parcel at the walls during one move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallOutcome {
    Inside,
    /// Left through an open boundary.
    Exited,
}

impl Geometry {
    /// Moves a parcel from `x0` by `dx` (= Δt up), reflecting it off the
    /// domain walls and the solids with normal restitution `en` and
    /// tangential retention `et`. The result never lies inside a wall,
    /// whatever the step length: the path is traced so that no solid can be
    /// crossed (sphere tracing on the distance), and domain faces are planes.
    pub fn move_parcel(
        &self,
        x: &mut Vec3,
        v: &mut Vec3,
        dt: f64,
        en: f64,
        et: f64,
    ) -> WallOutcome {
        let mut remaining = dt;
        // A parcel bounces at most a few times per step; the cap is a guard.
        for _ in 0..8 {
            if remaining <= 0.0 {
                break;
            }
            // Earliest hit with a domain face.
            let mut t_hit = remaining;
            let mut hit: Option<(usize, usize)> = None;
            for a in 0..3 {
                if self.periodic[a] || v[a] == 0.0 {
                    continue;
                }
                let (side, plane) = if v[a] > 0.0 {
                    (1, self.hi[a])
                } else {
                    (0, self.lo[a])
                };
                let t = ((plane - x[a]) / v[a]).max(0.0);
                if t < t_hit {
                    t_hit = t;
                    hit = Some((a, side));
                }
            }
            // Earliest hit with a solid along the segment (sphere tracing).
            let mut solid_hit = false;
            if !self.solids.is_empty() {
                let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                if speed > 0.0 {
                    let tol = 1e-9 * (self.hi[0] - self.lo[0]).abs().max(1e-12);
                    let mut t = 0.0;
                    while t < t_hit {
                        let p = [x[0] + v[0] * t, x[1] + v[1] * t, x[2] + v[2] * t];
                        let d = self.solid_distance(p);
                        if d <= tol {
                            t_hit = t;
                            hit = None;
                            solid_hit = true;
                            break;
                        }
                        t += d / speed;
                    }
                }
            }
            for a in 0..3 {
                x[a] += v[a] * t_hit;
            }
            remaining -= t_hit;
            if let Some((a, side)) = hit {
                if !self.parcel_wall[a][side] {
                    return WallOutcome::Exited;
                }
                x[a] = if side == 1 { self.hi[a] } else { self.lo[a] };
                v[a] = -en * v[a];
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                v[b] *= et;
                v[c] *= et;
            } else if solid_hit {
                let n = self.solid_normal(*x);
                let vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
                if vn < 0.0 {
                    for a in 0..3 {
                        let vna = vn * n[a];
                        v[a] = et * (v[a] - vna) - en * vna;
                    }
                } else {
                    // Grazing: step off the surface along the normal.
                    for a in 0..3 {
                        x[a] += n[a] * 1e-9;
                    }
                }
            } else {
                break;
            }
        }
        // Periodic wrap and a final guard against round-off outside the box.
        for a in 0..3 {
            let len = self.hi[a] - self.lo[a];
            if self.periodic[a] {
                if x[a] < self.lo[a] {
                    x[a] += len;
                } else if x[a] >= self.hi[a] {
                    x[a] -= len;
                }
                if !(x[a] >= self.lo[a] && x[a] < self.hi[a]) {
                    x[a] = self.lo[a];
                }
            } else {
                x[a] = x[a].clamp(self.lo[a], self.hi[a]);
            }
        }
        WallOutcome::Inside
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn closed_box() -> (Grid, Geometry) {
        let g = Grid::new([0.0; 3], [1.0; 3], [4, 4, 4], [false; 3]);
        let geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[]);
        (g, geo)
    }

    #[test]
    fn fast_parcel_never_leaves_a_closed_box() {
        let (_, geo) = closed_box();
        let mut x = [0.5, 0.5, 0.5];
        let mut v = [1e6, -3e5, 7e5];
        for _ in 0..100 {
            assert_eq!(
                geo.move_parcel(&mut x, &mut v, 1.0, 1.0, 1.0),
                WallOutcome::Inside
            );
            assert!(geo.is_open(x), "{x:?}");
        }
    }

    #[test]
    fn bounce_reverses_normal_velocity_with_restitution() {
        let (_, geo) = closed_box();
        let mut x = [0.5, 0.5, 0.1];
        let mut v = [0.0, 0.0, -1.0];
        geo.move_parcel(&mut x, &mut v, 0.2, 0.5, 1.0);
        approx::assert_relative_eq!(v[2], 0.5);
        approx::assert_relative_eq!(x[2], 0.05, epsilon = 1e-12);
    }

    #[test]
    fn solid_box_is_not_crossed_and_fractions_are_exact() {
        let g = Grid::new([0.0; 3], [1.0; 3], [4, 4, 4], [false; 3]);
        let solid = Solid::Box {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 1.0, 0.375],
        };
        let geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[solid]);
        // Cells of the second layer are half open (0.25..0.5, solid below 0.375).
        approx::assert_relative_eq!(geo.cell_open[g.cell(1, 1, 1)], 0.5);
        approx::assert_relative_eq!(geo.cell_open[g.cell(1, 1, 0)], 0.0);
        let mut x = [0.5, 0.5, 0.9];
        let mut v = [0.0, 0.0, -1e4];
        geo.move_parcel(&mut x, &mut v, 1.0, 0.0, 1.0);
        assert!(x[2] >= 0.375 - 1e-9, "{x:?}");
    }
}
