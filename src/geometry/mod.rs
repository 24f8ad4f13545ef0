//! Walls as seen by the fluid and the parcels.
//!
//! The domain is a box whose faces are walls, periodic or open boundaries.
//! Solids inside the domain ([`SolidBody`], from the case's `[[solid]]`
//! tables) are described once, by a conservative signed distance ([`sdf`]:
//! primitives, set operations, rigid transforms, triangle meshes), and every
//! part of the code uses that one description:
//!
//! * the fluid: each cell gets an open-volume fraction and each face an
//!   open-area fraction ([`fractions`]), so a cone is not a staircase of
//!   blocked cells;
//! * the parcels: they collide with the exact surface, normal from the
//!   distance gradient, and never end a move inside a solid ([`tracing`]);
//! * other codes: the walls can be triangulated into a closed, oriented
//!   surface for STL export ([`triangulate`]).
//!
//! Solids with `remove_at` are *gates*: [`Geometry::update`] removes them
//! when their time comes ([`gate`]).
//!
//! # What the solver uses
//!
//! | call | what | cost |
//! |---|---|---|
//! | [`Geometry::new`] / [`Geometry::for_scene`] | compile the solids, compute the fractions and near-wall bounds | once; ~0.5 s for 46 k cells of a hopper |
//! | [`cell_open`](Geometry::cell_open), [`face_open`](Geometry::face_open) | open-volume / open-area fractions in [0, 1] | fields |
//! | [`Geometry::move_parcel`] | move a parcel by v Δt, bouncing; never ends inside a solid | ~50 ns far from walls, ~1 µs at a wall |
//! | [`Geometry::update`] | once per step, with the step's start time: remove gates whose time has come; `true` when the fractions changed (see its doc for what the solver must then do) | a loop over the bodies; a few ms when a gate goes |
//! | [`Geometry::next_removal`] | the next gate time, to end a step on it | cheap |
//! | [`Geometry::solid_distance`], [`Geometry::is_open`], [`Geometry::solid_normal`], [`Geometry::wall_nearby`] | point queries (placement, wall models) | 0.1–few µs |
//!
//! [`triangulate`] and [`mesh`] serve export and the case reader.

pub mod fractions;
pub mod gate;
pub mod mesh;
pub mod sdf;
mod state;
pub mod tracing;
pub mod triangulate;

use crate::grid::Grid;
use crate::scene::{Boundary, Scene, SolidBody, Vec3};
use fractions::Fractions;
use sdf::{aabb_distance, Aabb, Sdf};

pub use tracing::WallOutcome;

/// Contact skin as a fraction of the smallest cell spacing: a parcel within
/// this distance of a surface and moving towards it is in contact.
pub const SKIN_FRACTION: f64 = 1e-6;

/// Smallest step of the parcel tracing as a fraction of the smallest cell
/// spacing. It bounds the cost of a parcel sliding along a wall (≤ 1/δ steps
/// per cell travelled) and is the thinnest solid (measured along the path)
/// a parcel is guaranteed not to cross: 5 % of a cell, far thinner than the
/// fluid can resolve.
pub const MIN_STEP_FRACTION: f64 = 0.05;

/// One solid body, compiled.
#[derive(Debug, Clone)]
struct Body {
    sdf: Sdf,
    bounds: Option<Aabb>,
    present: bool,
}

/// The walls of a scene: the domain box and the solids inside it.
#[derive(Debug, Clone)]
pub struct Geometry {
    pub lo: Vec3,
    pub hi: Vec3,
    /// Per domain face: parcels bounce (`true`) or leave (`false`); periodic
    /// axes wrap instead.
    pub parcel_wall: [[bool; 2]; 3],
    pub periodic: [bool; 3],
    /// The solid bodies of the scene, removed gates included (see
    /// [`Geometry::is_present`]).
    pub solids: Vec<SolidBody>,
    bodies: Vec<Body>,
    /// Open-volume fraction of each cell (1 = all fluid/particles, 0 = solid).
    pub cell_open: Vec<f64>,
    /// Open-area fraction of each face, per axis.
    pub face_open: [Vec<f64>; 3],
    /// Per cell: a lower bound of the distance from any point of the cell to
    /// the solids present [m] (≤ 0 where a surface may cut the cell; ∞ with
    /// no solids). A parcel that moves less than this in a step cannot touch
    /// a solid.
    pub wall_clearance: Vec<f64>,
    n: [usize; 3],
    h: Vec3,
    /// Contact skin [m].
    skin: f64,
    /// Smallest tracing step [m].
    min_step: f64,
}

impl Geometry {
    /// Compiles the solids and computes the open fractions and near-wall
    /// bounds on `grid`. Bodies with `remove_at ≤ 0` are absent from the start.
    pub fn new(grid: &Grid, boundaries: &[[Boundary; 2]; 3], solids: &[SolidBody]) -> Self {
        let mut parcel_wall = [[true; 2]; 3];
        let mut periodic = [false; 3];
        for a in 0..3 {
            for s in 0..2 {
                parcel_wall[a][s] = !matches!(boundaries[a][s], Boundary::PressureOutlet { .. });
            }
            periodic[a] = matches!(boundaries[a][0], Boundary::Periodic);
        }
        let bodies = solids
            .iter()
            .map(|s| Body {
                sdf: Sdf::new(&s.shape),
                bounds: s.shape.bounds(),
                present: s.remove_at.is_none_or(|t| t > 0.0),
            })
            .collect();
        let hmin = grid.min_spacing();
        let mut g = Geometry {
            lo: grid.origin,
            hi: grid.max_corner(),
            parcel_wall,
            periodic,
            solids: solids.to_vec(),
            bodies,
            cell_open: Vec::new(),
            face_open: [Vec::new(), Vec::new(), Vec::new()],
            wall_clearance: Vec::new(),
            n: grid.n,
            h: grid.h,
            skin: SKIN_FRACTION * hmin,
            min_step: MIN_STEP_FRACTION * hmin,
        };
        g.refresh(grid);
        g
    }

    /// The grid and the geometry of a scene, as the solver builds them.
    pub fn for_scene(scene: &Scene) -> (Grid, Geometry) {
        let g = &scene.grid;
        let periodic = [0, 1, 2].map(|a| matches!(scene.boundaries[a][0], Boundary::Periodic));
        let grid = Grid::new(g.origin, g.size, g.cells, periodic);
        let geo = Geometry::new(&grid, &scene.boundaries, &scene.solids);
        (grid, geo)
    }

    /// The domain box grown by `margin` [m] on every side (the default
    /// region walls are exported in: surfaces just outside the domain keep
    /// the other code's mesh generator from meeting a wall on its boundary).
    pub fn domain_region(&self, margin: f64) -> Aabb {
        (
            [
                self.lo[0] - margin,
                self.lo[1] - margin,
                self.lo[2] - margin,
            ],
            [
                self.hi[0] + margin,
                self.hi[1] + margin,
                self.hi[2] + margin,
            ],
        )
    }

    /// Recomputes the open fractions and near-wall bounds for the bodies present.
    fn refresh(&mut self, grid: &Grid) {
        let fr = if self.any_present() {
            Fractions::compute(grid, &|x| self.solid_distance(x))
        } else {
            Fractions::open(grid)
        };
        self.cell_open = fr.cell_open;
        self.face_open = fr.face_open;
        self.wall_clearance = fr.clearance;
    }

    /// Whether body `i` (index into [`Geometry::solids`]) is still there.
    pub fn is_present(&self, i: usize) -> bool {
        self.bodies[i].present
    }

    /// Whether any solid body is present.
    pub fn any_present(&self) -> bool {
        self.bodies.iter().any(|b| b.present)
    }

    /// Conservative signed distance to the solids present [m]: negative
    /// inside, |value| ≤ the true distance to the nearest surface, exact sign
    /// (∞ when there is none). 1-Lipschitz.
    pub fn solid_distance(&self, x: Vec3) -> f64 {
        let mut best = f64::INFINITY;
        for b in self.bodies.iter().filter(|b| b.present) {
            // See `Sdf::Union`: skip bodies whose box is farther than `best`.
            if let Some(bb) = &b.bounds {
                let db = aabb_distance(bb, x);
                if db > 0.0 && db >= best {
                    continue;
                }
            }
            best = best.min(b.sdf.eval(x));
        }
        best
    }

    /// Conservative signed distance to body `i` alone, present or not [m].
    pub fn body_distance(&self, i: usize, x: Vec3) -> f64 {
        self.bodies[i].sdf.eval(x)
    }

    /// Outward unit normal of the solids' surface near `x` (central
    /// differences of the distance over the contact skin).
    pub fn solid_normal(&self, x: Vec3) -> Vec3 {
        let h = self.skin;
        let mut n = [0.0; 3];
        for a in 0..3 {
            let mut xp = x;
            let mut xm = x;
            xp[a] += h;
            xm[a] -= h;
            n[a] = self.solid_distance(xp) - self.solid_distance(xm);
        }
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if l > 0.0 && l.is_finite() {
            [n[0] / l, n[1] / l, n[2] / l]
        } else {
            [0.0, 0.0, 1.0]
        }
    }

    /// The nearest wall within `radius` [m] of `x`: the solids present and
    /// the domain faces parcels bounce off (not periodic or outlet faces).
    /// Returns its distance [m] (for solids the conservative distance, exact
    /// close to a surface) and the unit normal pointing from the wall into
    /// the fluid, or `None` when no wall is that close. One table lookup far
    /// from the solids. Meant for wall models acting on parcels near a wall
    /// (friction).
    pub fn wall_nearby(&self, x: Vec3, radius: f64) -> Option<(f64, Vec3)> {
        let mut best: Option<(f64, Vec3)> = None;
        for a in 0..3 {
            if self.periodic[a] {
                continue;
            }
            for (side, d) in [(0, x[a] - self.lo[a]), (1, self.hi[a] - x[a])] {
                if self.parcel_wall[a][side] && d < radius && best.is_none_or(|b| d < b.0) {
                    let mut n = [0.0; 3];
                    n[a] = if side == 0 { 1.0 } else { -1.0 };
                    best = Some((d, n));
                }
            }
        }
        if self.any_present() && self.wall_clearance[self.cell_of(x)] < radius {
            let d = self.solid_distance(x);
            if d < radius && best.is_none_or(|b| d < b.0) {
                best = Some((d, self.solid_normal(x)));
            }
        }
        best
    }

    /// Per cell: the area vector of the wall inside the cell per unit of its
    /// open volume [1/m] (zero in cells without wall, and in closed cells);
    /// it points out of the solid, into the open space. The wall area is
    /// estimated by the divergence theorem as minus the sum of the cell's
    /// open face-area vectors (the wall closes the open part of the cell, so
    /// its area vector balances theirs; exact for a plane wall). Domain
    /// faces that parcels bounce off count as closed faces; periodic and
    /// outlet faces as open ones. Used by the wall friction.
    pub fn wall_area_vectors(&self, grid: &Grid) -> Vec<[f64; 3]> {
        let vol = grid.cell_volume();
        (0..grid.ncells())
            .map(|c| {
                let open = self.cell_open[c];
                if open <= 0.0 {
                    return [0.0; 3];
                }
                let ijk = grid.cell_ijk(c);
                let mut w = [0.0; 3];
                for a in 0..3 {
                    let area = vol / grid.h[a];
                    let face_open = |side: usize| {
                        let mut f = ijk;
                        f[a] += side;
                        let at_end = if side == 0 {
                            f[a] == 0
                        } else {
                            f[a] == grid.n[a]
                        };
                        if at_end && !self.periodic[a] && self.parcel_wall[a][side] {
                            0.0
                        } else {
                            self.face_open[a][grid.face(a, f[0], f[1], f[2])]
                        }
                    };
                    w[a] = (face_open(1) - face_open(0)) * area / (open * vol);
                }
                w
            })
            .collect()
    }

    /// Per axis and side: whether parcels leave the domain through that face
    /// (neither a wall they bounce off nor periodic).
    pub fn parcel_outlets(&self) -> [[bool; 2]; 3] {
        [0, 1, 2].map(|a| [0, 1].map(|s| !self.periodic[a] && !self.parcel_wall[a][s]))
    }

    /// Is `x` in the open part of the domain (inside the box, outside every solid)?
    pub fn is_open(&self, x: Vec3) -> bool {
        (0..3).all(|a| x[a] >= self.lo[a] && x[a] <= self.hi[a]) && self.solid_distance(x) > 0.0
    }

    /// Flat index of the cell containing `x` (clamped into the grid).
    #[inline]
    fn cell_of(&self, x: Vec3) -> usize {
        let mut r = [0usize; 3];
        for a in 0..3 {
            let s = ((x[a] - self.lo[a]) / self.h[a]).floor();
            r[a] = (s.max(0.0) as usize).min(self.n[a] - 1);
        }
        r[0] + self.n[0] * (r[1] + self.n[1] * r[2])
    }
}

#[cfg(test)]
mod tests;
