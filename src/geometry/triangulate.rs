//! Triangulation of the solids' surface for export (STL for other codes).
//!
//! Method: **marching tetrahedra** of the signed distance on a uniform grid
//! of spacing ≤ `spacing` covering the export region, each cube split into
//! the six Kuhn tetrahedra around its main diagonal. This split is the same
//! on both sides of every cube face, and each triangle is oriented by the
//! combinatorial orientation of its tetrahedron, so the result is always a
//! closed, consistently outward-oriented 2-manifold (watertight), whatever
//! the shape. Vertices are placed *on* the exact surface (a root of the
//! distance along their grid edge, to round-off), so the facets are chords of
//! the true surface: curved walls are approximated to O(spacing²·curvature)
//! and sharp edges (the rim of a cone, a box corner) are bevelled within one
//! spacing. It is not an exact triangulation of the primitives.
//!
//! The solid is clipped to the export region (it is intersected with that
//! box), so unbounded shapes (half-spaces, complements) give closed surfaces
//! too. Only blocks of 8³ cubes that the surface may cross are evaluated.

use std::collections::HashMap;

use rayon::prelude::*;

use super::mesh::close_check_and_orient;
use super::sdf::{Aabb, Sdf};
use super::Geometry;
use crate::scene::{Scene, Shape, TriMesh, Vec3};

/// Cubes per block side.
const BLOCK: usize = 8;

impl Geometry {
    /// Surface of the union of the bodies present, clipped to `region`,
    /// with grid spacing at most `spacing` [m].
    pub fn triangulate(&self, region: Aabb, spacing: f64) -> TriMesh {
        triangulate(&|x| self.solid_distance(x), region, spacing)
    }

    /// Surface of body `i` alone (present or not), clipped to `region`.
    pub fn triangulate_body(&self, i: usize, region: Aabb, spacing: f64) -> TriMesh {
        triangulate(&|x| self.body_distance(i, x), region, spacing)
    }
}

/// What to export ([`wall_surfaces`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExportSpec {
    /// Triangulation spacing [m]; `None`: half the smallest cell spacing.
    pub spacing: Option<f64>,
    /// Export the walls present at this time [s] (gates removed by then are left out).
    pub time: f64,
    /// Margin around the domain box the walls are clipped to [m]; `None`: two spacings.
    pub margin: Option<f64>,
    /// One surface per solid instead of the union of all.
    pub split: bool,
}

/// Largest number of triangulation cubes an export may cover.
pub const MAX_EXPORT_CUBES: f64 = 4e9;

/// One exported surface: closed, outward, with the volume it encloses [m³].
#[derive(Debug, Clone)]
pub struct Surface {
    /// The solid's name (`split`) or the case name (union).
    pub name: String,
    pub mesh: TriMesh,
    pub volume: f64,
}

/// The walls of a scene as closed, outward triangle surfaces, clipped to
/// the domain grown by the margin; solids with no wall in that region give
/// no surface. Errors are bad requests (no solid, spacing not > 0 or too
/// fine); a triangulation that failed its closedness check would be a bug
/// and is reported as one.
pub fn wall_surfaces(scene: &Scene, spec: &ExportSpec) -> Result<Vec<Surface>, String> {
    if scene.solids.is_empty() {
        return Err("the case has no [[solid]]: nothing to export".into());
    }
    let (grid, mut geo) = Geometry::for_scene(scene);
    let spacing = spec.spacing.unwrap_or(0.5 * grid.min_spacing());
    if !(spacing > 0.0 && spacing.is_finite()) {
        return Err(format!("the spacing must be > 0, not {spacing}"));
    }
    geo.update(&grid, spec.time);
    let region = geo.domain_region(spec.margin.unwrap_or(2.0 * spacing));
    let cubes: f64 = (0..3)
        .map(|a| (region.1[a] - region.0[a]) / spacing + 4.0)
        .product();
    if cubes > MAX_EXPORT_CUBES {
        return Err(format!(
            "spacing {spacing:e} m is too fine: {cubes:.3e} triangulation cubes (at most {MAX_EXPORT_CUBES:e})"
        ));
    }
    let mut raw = Vec::new();
    if spec.split {
        for (i, s) in scene.solids.iter().enumerate() {
            if geo.is_present(i) {
                raw.push((s.name.clone(), geo.triangulate_body(i, region, spacing)));
            }
        }
    } else {
        raw.push((scene.name.clone(), geo.triangulate(region, spacing)));
    }
    let mut out = Vec::new();
    for (name, mut mesh) in raw {
        if mesh.triangles.is_empty() {
            continue;
        }
        let volume = close_check_and_orient(&mut mesh).map_err(|e| {
            format!("internal error: the triangulation of `{name}` is not closed: {e}")
        })?;
        out.push(Surface { name, mesh, volume });
    }
    Ok(out)
}

/// Global node id → (i, j, k) packing.
#[derive(Clone, Copy)]
struct Lattice {
    origin: Vec3,
    h: Vec3,
    nodes: [usize; 3],
}

impl Lattice {
    fn id(&self, i: usize, j: usize, k: usize) -> u64 {
        (i + self.nodes[0] * (j + self.nodes[1] * k)) as u64
    }
    fn pos(&self, i: usize, j: usize, k: usize) -> Vec3 {
        [
            self.origin[0] + i as f64 * self.h[0],
            self.origin[1] + j as f64 * self.h[1],
            self.origin[2] + k as f64 * self.h[2],
        ]
    }
}

/// Kuhn tetrahedra of the unit cube: corner indices (bit a = +1 along axis
/// a), each ordered with positive orientation.
fn kuhn_tets() -> [[usize; 4]; 6] {
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let corner = |c: usize| [(c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64];
    perms.map(|p| {
        let v1 = 1 << p[0];
        let v2 = v1 | (1 << p[1]);
        let mut t = [0, v1, v2, 7];
        let (a, b, c, d) = (corner(t[0]), corner(t[1]), corner(t[2]), corner(t[3]));
        let e1 = super::sdf::sub(b, a);
        let e2 = super::sdf::sub(c, a);
        let e3 = super::sdf::sub(d, a);
        if super::sdf::dot(e1, super::sdf::cross(e2, e3)) < 0.0 {
            t.swap(0, 1);
        }
        t
    })
}

/// `first` then the remaining of 0..4, reordered to an even permutation.
fn even_order(first: &[usize]) -> [usize; 4] {
    let mut o = [0usize; 4];
    let mut n = 0;
    for &f in first {
        o[n] = f;
        n += 1;
    }
    for k in 0..4 {
        if !first.contains(&k) {
            o[n] = k;
            n += 1;
        }
    }
    let inversions = (0..4)
        .flat_map(|i| (i + 1..4).map(move |j| (i, j)))
        .filter(|&(i, j)| o[i] > o[j])
        .count();
    if inversions % 2 == 1 {
        o.swap(2, 3);
    }
    o
}

type EdgeKey = (u64, u64);

fn key(a: u64, b: u64) -> EdgeKey {
    (a.min(b), a.max(b))
}

struct BlockOut {
    tris: Vec<[EdgeKey; 3]>,
    verts: Vec<(EdgeKey, Vec3)>,
}

/// Closed, outward surface of `{f < 0} ∩ region` (see the module documentation).
pub fn triangulate<F: Fn(Vec3) -> f64 + Sync>(f: &F, region: Aabb, spacing: f64) -> TriMesh {
    let clip = Sdf::new(&Shape::Box {
        min: region.0,
        max: region.1,
    });
    let g = |x: Vec3| f(x).max(clip.eval(x));
    // Two spacings of margin so that the clipped surface closes inside.
    let mut cubes = [0usize; 3];
    let mut origin = [0.0; 3];
    let mut h = [0.0; 3];
    for a in 0..3 {
        let lo = region.0[a] - 2.0 * spacing;
        let ext = region.1[a] - region.0[a] + 4.0 * spacing;
        cubes[a] = ((ext / spacing).ceil() as usize).max(1);
        origin[a] = lo;
        h[a] = ext / cubes[a] as f64;
    }
    let lat = Lattice {
        origin,
        h,
        nodes: [cubes[0] + 1, cubes[1] + 1, cubes[2] + 1],
    };
    let nb = cubes.map(|c| c.div_ceil(BLOCK));
    let eta = 1e-3 * h[0].min(h[1]).min(h[2]);
    let tets = kuhn_tets();
    let blocks: Vec<BlockOut> = (0..nb[0] * nb[1] * nb[2])
        .into_par_iter()
        .filter_map(|b| {
            let bi = [b % nb[0], (b / nb[0]) % nb[1], b / (nb[0] * nb[1])];
            let lo = bi.map(|v| v * BLOCK);
            let hi = [0, 1, 2].map(|a| (lo[a] + BLOCK).min(cubes[a]));
            let plo = lat.pos(lo[0], lo[1], lo[2]);
            let phi = lat.pos(hi[0], hi[1], hi[2]);
            let c = [0, 1, 2].map(|a| 0.5 * (plo[a] + phi[a]));
            let r = 0.5 * super::sdf::norm(super::sdf::sub(phi, plo));
            if g(c).abs() > r {
                return None;
            }
            let m = [hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1];
            let mut val = vec![0.0; m[0] * m[1] * m[2]];
            for k in 0..m[2] {
                for j in 0..m[1] {
                    for i in 0..m[0] {
                        let v = g(lat.pos(lo[0] + i, lo[1] + j, lo[2] + k));
                        // Zero counts as outside; keep values off zero so
                        // that no vertex falls on a grid node.
                        val[i + m[0] * (j + m[1] * k)] =
                            if v >= 0.0 { v.max(eta) } else { v.min(-eta) };
                    }
                }
            }
            let mut out = BlockOut {
                tris: Vec::new(),
                verts: Vec::new(),
            };
            let mut made: HashMap<EdgeKey, ()> = HashMap::new();
            for k in 0..m[2] - 1 {
                for j in 0..m[1] - 1 {
                    for i in 0..m[0] - 1 {
                        let corner = |c: usize| {
                            let (di, dj, dk) = (c & 1, (c >> 1) & 1, (c >> 2) & 1);
                            let (li, lj, lk) = (i + di, j + dj, k + dk);
                            let (gi, gj, gk) = (lo[0] + li, lo[1] + lj, lo[2] + lk);
                            (
                                lat.id(gi, gj, gk),
                                lat.pos(gi, gj, gk),
                                val[li + m[0] * (lj + m[1] * lk)],
                            )
                        };
                        let cs: [(u64, Vec3, f64); 8] = std::array::from_fn(corner);
                        let inside_n = cs.iter().filter(|c| c.2 < 0.0).count();
                        if inside_n == 0 || inside_n == 8 {
                            continue;
                        }
                        for t in &tets {
                            let v = t.map(|c| cs[c]);
                            let ins: Vec<usize> = (0..4).filter(|&q| v[q].2 < 0.0).collect();
                            let mut edge = |p: usize, q: usize| -> EdgeKey {
                                let kk = key(v[p].0, v[q].0);
                                if made.insert(kk, ()).is_none() {
                                    out.verts.push((kk, surface_point(&g, v[p], v[q])));
                                }
                                kk
                            };
                            match ins.len() {
                                1 => {
                                    let o = even_order(&ins);
                                    let (a, b, c, d) = (o[0], o[1], o[2], o[3]);
                                    out.tris.push([edge(a, b), edge(a, c), edge(a, d)]);
                                }
                                3 => {
                                    let outside: Vec<usize> =
                                        (0..4).filter(|q| !ins.contains(q)).collect();
                                    let o = even_order(&outside);
                                    let (a, b, c, d) = (o[0], o[1], o[2], o[3]);
                                    out.tris.push([edge(a, b), edge(a, d), edge(a, c)]);
                                }
                                2 => {
                                    let o = even_order(&ins);
                                    let (i0, j0, k0, l0) = (o[0], o[1], o[2], o[3]);
                                    let (ik, il, jl, jk) =
                                        (edge(i0, k0), edge(i0, l0), edge(j0, l0), edge(j0, k0));
                                    out.tris.push([ik, il, jl]);
                                    out.tris.push([ik, jl, jk]);
                                }
                                _ => {}
                            }
                        }
                    }
                }
            }
            Some(out)
        })
        .collect();
    let mut index: HashMap<EdgeKey, u32> = HashMap::new();
    let mut mesh = TriMesh::default();
    for b in &blocks {
        for (k, p) in &b.verts {
            index.entry(*k).or_insert_with(|| {
                mesh.vertices.push(*p);
                (mesh.vertices.len() - 1) as u32
            });
        }
    }
    for b in &blocks {
        for t in &b.tris {
            mesh.triangles.push(t.map(|k| index[&k]));
        }
    }
    mesh
}

/// The point of the grid edge between nodes `a` and `b` (one inside, one
/// outside) where the distance is zero: regula falsi (Illinois variant) on
/// the exact function, kept a little away from the nodes. Computed from the
/// node with the smaller id, so the two blocks sharing an edge agree bit for bit.
fn surface_point<G: Fn(Vec3) -> f64>(g: &G, a: (u64, Vec3, f64), b: (u64, Vec3, f64)) -> Vec3 {
    let (a, b) = if a.0 < b.0 { (a, b) } else { (b, a) };
    let (pa, pb) = (a.1, b.1);
    let at = |s: f64| [0, 1, 2].map(|q| pa[q] + s * (pb[q] - pa[q]));
    let neg = |v: f64| v < 0.0;
    let (mut s0, mut f0) = (0.0, a.2);
    let (mut s1, mut f1) = (1.0, b.2);
    let mut s = s0 - f0 * (s1 - s0) / (f1 - f0);
    let mut best = (s, f64::INFINITY);
    let mut side = 0i8;
    for _ in 0..12 {
        let fs = g(at(s));
        if fs.abs() < best.1 {
            best = (s, fs.abs());
        }
        if fs == 0.0 {
            break;
        }
        if neg(fs) == neg(f0) {
            s0 = s;
            f0 = fs;
            if side == -1 {
                f1 *= 0.5;
            }
            side = -1;
        } else {
            s1 = s;
            f1 = fs;
            if side == 1 {
                f0 *= 0.5;
            }
            side = 1;
        }
        s = s0 - f0 * (s1 - s0) / (f1 - f0);
        if !(s > s0 && s < s1) {
            // Converged to round-off.
            break;
        }
    }
    at(best.0.clamp(1e-3, 1.0 - 1e-3))
}
