//! Open-volume fractions of cells, open-area fractions of faces, and the
//! per-cell near-wall bound, all from the solids' signed distance `f`.
//!
//! A box (cell, or a square face) whose centre value satisfies |f| ≥ its
//! half-diagonal lies entirely on one side of the surface (f is a
//! conservative, 1-Lipschitz distance): it is fully open (f > 0) or fully
//! solid. Only boxes the surface may cut are split, into 8 (cells) or 4
//! (faces) children, down to [`CELL_DEPTH`] / [`FACE_DEPTH`] levels; a leaf
//! that is still cut counts the open fraction `clamp(½ + f/s, 0, 1)` with `s`
//! its (geometric-mean) side, which is exact for a plane normal to an axis
//! and second-order accurate otherwise. So a cell far from walls costs one
//! distance evaluation, and a cut cell at most 8³ leaf evaluations (in
//! practice about 4^depth, the leaves along the surface). Fractions within
//! [`SNAP`] of 0 or 1 are snapped. A face is closed where a cell it bounds
//! has no open volume.

use rayon::prelude::*;

use crate::grid::Grid;
use crate::scene::Vec3;

/// Subdivision levels of a cut cell: leaves of 1/8 of the cell side.
pub const CELL_DEPTH: u32 = 3;
/// Subdivision levels of a cut face: leaves of 1/16 of the face side.
pub const FACE_DEPTH: u32 = 4;

/// A face leaf whose centre distance is below this fraction of its side
/// lies in the surface itself (round-off of an exact 0).
const ON_SURFACE: f64 = 1e-9;

/// Fractions closer than this to 0 or 1 are snapped to it (round-off of
/// the leaf estimate must not leave a cell 1e-15 open).
pub const SNAP: f64 = 1e-9;

fn snap(v: f64) -> f64 {
    if v < SNAP {
        0.0
    } else if v > 1.0 - SNAP {
        1.0
    } else {
        v
    }
}

/// What the fluid and the parcels need from the solids on a grid.
#[derive(Debug, Clone)]
pub struct Fractions {
    pub cell_open: Vec<f64>,
    pub face_open: [Vec<f64>; 3],
    /// Per cell: a lower bound of `f` anywhere in the (closed) cell [m]:
    /// `f(centre) − half-diagonal`; ≤ 0 for cells the surface may cut.
    pub clearance: Vec<f64>,
}

impl Fractions {
    /// Everything open (no solids).
    pub fn open(grid: &Grid) -> Fractions {
        Fractions {
            cell_open: vec![1.0; grid.ncells()],
            face_open: [0, 1, 2].map(|a| vec![1.0; grid.nfaces(a)]),
            clearance: vec![f64::INFINITY; grid.ncells()],
        }
    }

    /// Computes all three from the conservative signed distance `f`.
    pub fn compute<F: Fn(Vec3) -> f64 + Sync>(grid: &Grid, f: &F) -> Fractions {
        let mut fr = Fractions::open(grid);
        fr.recompute(grid, f, None);
        fr
    }

    /// Recomputes the cells and faces that touch `region` (all of them for
    /// `None`), leaving the others as they are.
    pub fn recompute<F: Fn(Vec3) -> f64 + Sync>(
        &mut self,
        grid: &Grid,
        f: &F,
        region: Option<&super::sdf::Aabb>,
    ) {
        // Index range per axis of the cells touching the region.
        let range = |a: usize| -> (usize, usize) {
            match region {
                None => (0, grid.n[a]),
                Some((lo, hi)) => {
                    let i0 = ((lo[a] - grid.origin[a]) / grid.h[a]).floor().max(0.0) as usize;
                    let i1 =
                        (((hi[a] - grid.origin[a]) / grid.h[a]).floor().max(-1.0) + 1.0) as usize;
                    (i0.min(grid.n[a]), i1.min(grid.n[a]))
                }
            }
        };
        let r = [range(0), range(1), range(2)];
        let touches = |ijk: [usize; 3], face_axis: Option<usize>| {
            (0..3).all(|a| {
                let (i0, i1) = r[a];
                if face_axis == Some(a) {
                    ijk[a] >= i0 && ijk[a] <= i1
                } else {
                    ijk[a] >= i0 && ijk[a] < i1
                }
            })
        };
        let hd = half_diagonal(grid.h);
        self.cell_open
            .par_iter_mut()
            .zip(self.clearance.par_iter_mut())
            .enumerate()
            .for_each(|(c, (open, clear))| {
                let ijk = grid.cell_ijk(c);
                if !touches(ijk, None) {
                    return;
                }
                let mut lo = [0.0; 3];
                for a in 0..3 {
                    lo[a] = grid.origin[a] + ijk[a] as f64 * grid.h[a];
                }
                let d = f(grid.cell_centre(ijk));
                *open = snap(box_fraction(f, lo, grid.h, CELL_DEPTH, d));
                *clear = d - hd;
            });
        let cell_open = &self.cell_open;
        for axis in 0..3 {
            self.face_open[axis]
                .par_iter_mut()
                .enumerate()
                .for_each(|(i, open)| {
                    let ijk = grid.face_ijk(axis, i);
                    if !touches(ijk, Some(axis)) {
                        return;
                    }
                    let mut lo = [0.0; 3];
                    let mut size = grid.h;
                    for a in 0..3 {
                        lo[a] = grid.origin[a] + ijk[a] as f64 * grid.h[a];
                    }
                    size[axis] = 0.0;
                    let mut c = lo;
                    for a in 0..3 {
                        c[a] += 0.5 * size[a];
                    }
                    *open = snap(face_fraction(f, lo, size, axis, FACE_DEPTH, f(c)));
                    // A face lying on a solid's surface (a gate's top flush
                    // with a grid plane) comes out half open by the leaf
                    // rule, but no fluid can pass it into a cell without open
                    // volume: a face is closed where a cell it bounds is.
                    let mut below = ijk;
                    let closed_below = ijk[axis] > 0 && {
                        below[axis] -= 1;
                        cell_open[grid.cell(below[0], below[1], below[2])] == 0.0
                    };
                    let closed_above = ijk[axis] < grid.n[axis]
                        && cell_open[grid.cell(ijk[0], ijk[1], ijk[2])] == 0.0;
                    if closed_below || closed_above {
                        *open = 0.0;
                    }
                });
        }
    }
}

fn half_diagonal(size: Vec3) -> f64 {
    0.5 * (size[0] * size[0] + size[1] * size[1] + size[2] * size[2]).sqrt()
}

/// A leaf whose centre (distance `d`) and corners all lie strictly on one
/// side of the surface: 1 when all open, 0 when all solid, `None` when the
/// surface may cross it. A plane crossing a box always separates corners, so
/// this changes nothing at a wall; it matters at a *seam*, where two shapes
/// carved out of a solid abut and the conservative distance falls to 0
/// although both sides are open (the leaf rule alone would count such a
/// leaf half solid: a phantom wall across the seam).
fn same_side(d: f64, corners: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut open, mut solid) = (d > 0.0, d < 0.0);
    for v in corners {
        open &= v > 0.0;
        solid &= v < 0.0;
        if !open && !solid {
            // Mixed: the remaining corners need not be evaluated.
            return None;
        }
    }
    if open {
        Some(1.0)
    } else if solid {
        Some(0.0)
    } else {
        None
    }
}

/// Open fraction of the box `[lo, lo + size]` whose centre value is `d`.
fn box_fraction<F: Fn(Vec3) -> f64>(f: &F, lo: Vec3, size: Vec3, depth: u32, d: f64) -> f64 {
    let r = half_diagonal(size);
    if d >= r {
        return 1.0;
    }
    if d <= -r {
        return 0.0;
    }
    if depth == 0 {
        let corners = (0..8).map(|k| {
            let mut p = lo;
            for a in 0..3 {
                if k & (1 << a) != 0 {
                    p[a] += size[a];
                }
            }
            f(p)
        });
        if let Some(all) = same_side(d, corners) {
            return all;
        }
        let s = (size[0] * size[1] * size[2]).cbrt();
        return (0.5 + d / s).clamp(0.0, 1.0);
    }
    let half = [0.5 * size[0], 0.5 * size[1], 0.5 * size[2]];
    let mut sum = 0.0;
    for k in 0..8 {
        let mut clo = lo;
        let mut c = [0.0; 3];
        for a in 0..3 {
            if k & (1 << a) != 0 {
                clo[a] += half[a];
            }
            c[a] = clo[a] + 0.5 * half[a];
        }
        sum += box_fraction(f, clo, half, depth - 1, f(c));
    }
    sum / 8.0
}

/// Open fraction of the face rectangle `[lo, lo + size]` (`size[axis] = 0`)
/// whose centre value is `d`.
fn face_fraction<F: Fn(Vec3) -> f64>(
    f: &F,
    lo: Vec3,
    size: Vec3,
    axis: usize,
    depth: u32,
    d: f64,
) -> f64 {
    let r = half_diagonal(size);
    if d >= r {
        return 1.0;
    }
    if d <= -r {
        return 0.0;
    }
    let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
    if depth == 0 {
        let corners = (0..4).map(|k| {
            let mut p = lo;
            if k & 1 != 0 {
                p[b] += size[b];
            }
            if k & 2 != 0 {
                p[c] += size[c];
            }
            f(p)
        });
        if let Some(all) = same_side(d, corners) {
            return all;
        }
        let s = (size[b] * size[c]).sqrt();
        if d.abs() <= ON_SURFACE * s {
            // The leaf lies in the surface (a flush wall or a seam on a grid
            // plane): the two sides decide.
            let mut p = lo;
            p[b] += 0.5 * size[b];
            p[c] += 0.5 * size[c];
            let (mut above, mut below) = (p, p);
            above[axis] += 0.25 * s;
            below[axis] -= 0.25 * s;
            return match (f(above) > 0.0, f(below) > 0.0) {
                (true, true) => 1.0,
                (false, false) => 0.0,
                _ => 0.5,
            };
        }
        return (0.5 + d / s).clamp(0.0, 1.0);
    }
    let mut half = size;
    half[b] *= 0.5;
    half[c] *= 0.5;
    let mut sum = 0.0;
    for k in 0..4 {
        let mut clo = lo;
        if k & 1 != 0 {
            clo[b] += half[b];
        }
        if k & 2 != 0 {
            clo[c] += half[c];
        }
        let mut cc = clo;
        cc[b] += 0.5 * half[b];
        cc[c] += 0.5 * half[c];
        sum += face_fraction(f, clo, half, axis, depth - 1, f(cc));
    }
    sum / 4.0
}
