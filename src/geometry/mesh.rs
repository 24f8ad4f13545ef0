//! Triangle meshes: STL decoding (ASCII and binary), vertex welding, the
//! closedness check, and the signed distance to a closed mesh.
//!
//! The distance is that to the nearest triangle, found with a bounding-volume
//! hierarchy (binary tree of boxes, median split on the longest axis, ≤ 4
//! triangles per leaf; a query visits the nearer child first and prunes boxes
//! farther than the best triangle so far), so a query costs O(log n) for
//! points near the surface. Away from the surface (more than one cell of a
//! coarse 48-cell grid over the mesh), the answer comes in O(1) from that
//! grid: a lower bound (the whole coarse cells between the point and any cell
//! the surface may cross) with the exact sign (per connected region of such
//! cells) — conservative, as the tracing needs, and it avoids the
//! near-exhaustive searches from deep inside a closed surface. The sign of
//! exact queries comes from the angle-weighted
//! pseudo-normal of the nearest feature (face, edge or vertex), which is
//! exact for closed, consistently oriented meshes (Bærentzen & Aanæs 2005,
//! IEEE TVCG 11(3) 243–253).
//!
//! Nothing here touches files: the case reader reads the bytes.

#![allow(clippy::needless_range_loop)] // per-axis loops read best indexed

use std::collections::HashMap;

use super::sdf::{add, cross, dot, norm, scale, sub, Aabb};
use crate::scene::{TriMesh, Vec3};

/// Why an STL text or a mesh was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error("not an STL file: {0}")]
    Format(String),
    #[error("the STL file has no triangles")]
    Empty,
    #[error("non-finite vertex coordinate in triangle {0}")]
    NonFinite(usize),
    #[error(
        "the mesh is not watertight: {count} edge(s) belong to only one triangle (e.g. the edge {a:?}–{b:?}); \
         a solid needs a closed surface"
    )]
    Open { count: usize, a: Vec3, b: Vec3 },
    #[error(
        "the mesh is not a manifold: {count} edge(s) belong to more than two triangles (e.g. the edge {a:?}–{b:?})"
    )]
    NonManifold { count: usize, a: Vec3, b: Vec3 },
    #[error(
        "the triangles are not consistently oriented: {count} edge(s) are used twice in the same direction \
         (e.g. the edge {a:?}–{b:?}); all normals must point outwards"
    )]
    Orientation { count: usize, a: Vec3, b: Vec3 },
    #[error("the mesh encloses no volume")]
    NoVolume,
}

/// Decodes an STL file (binary or ASCII) into triangle corner triples.
///
/// Binary is recognised by its size (84 + 50 n bytes for the n triangles its
/// header announces), whatever its first bytes say; otherwise the text must
/// be ASCII STL (`solid … facet normal … outer loop vertex x y z … endsolid`,
/// several solids allowed). Normals in the file are ignored: orientation is
/// taken from the vertex order.
pub fn parse_stl(bytes: &[u8]) -> Result<Vec<[Vec3; 3]>, MeshError> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len()) {
            let mut out = Vec::with_capacity(n);
            for t in 0..n {
                let base = 84 + 50 * t + 12;
                let f = |k: usize| {
                    let o = base + 4 * k;
                    f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64
                };
                out.push([[f(0), f(1), f(2)], [f(3), f(4), f(5)], [f(6), f(7), f(8)]]);
            }
            return finish(out);
        }
    }
    let text = std::str::from_utf8(bytes).map_err(|_| {
        MeshError::Format(
            "neither binary STL (size does not match the triangle count) nor ASCII text".into(),
        )
    })?;
    let mut words = text.split_ascii_whitespace();
    match words.next() {
        Some(w) if w.eq_ignore_ascii_case("solid") => {}
        _ => {
            return Err(MeshError::Format(
                "ASCII STL must start with `solid` (and binary STL must be 84 + 50 n bytes long)"
                    .into(),
            ))
        }
    }
    let mut out = Vec::new();
    let mut corners: Vec<Vec3> = Vec::with_capacity(3);
    while let Some(w) = words.next() {
        if w.eq_ignore_ascii_case("vertex") {
            let mut v = [0.0; 3];
            for c in &mut v {
                let s = words
                    .next()
                    .ok_or_else(|| MeshError::Format("`vertex` needs three coordinates".into()))?;
                *c = s
                    .parse()
                    .map_err(|_| MeshError::Format(format!("bad vertex coordinate `{s}`")))?;
            }
            corners.push(v);
        } else if w.eq_ignore_ascii_case("endloop") {
            if corners.len() != 3 {
                return Err(MeshError::Format(format!(
                    "facet {} has {} vertices; STL facets are triangles",
                    out.len(),
                    corners.len()
                )));
            }
            out.push([corners[0], corners[1], corners[2]]);
            corners.clear();
        }
    }
    if !corners.is_empty() {
        return Err(MeshError::Format(
            "the last facet is not closed by `endloop`".into(),
        ));
    }
    finish(out)
}

fn finish(tris: Vec<[Vec3; 3]>) -> Result<Vec<[Vec3; 3]>, MeshError> {
    if tris.is_empty() {
        return Err(MeshError::Empty);
    }
    for (i, t) in tris.iter().enumerate() {
        if t.iter().flatten().any(|c| !c.is_finite()) {
            return Err(MeshError::NonFinite(i));
        }
    }
    Ok(tris)
}

/// Merges corners with bit-identical coordinates into shared vertices
/// (how STL files represent connectivity).
pub fn weld(tris: &[[Vec3; 3]]) -> TriMesh {
    let mut index: HashMap<[u64; 3], u32> = HashMap::with_capacity(tris.len());
    let mut mesh = TriMesh::default();
    for t in tris {
        let mut ids = [0u32; 3];
        for (k, v) in t.iter().enumerate() {
            // +0.0 and −0.0 are the same point.
            let key = v.map(|c| (c + 0.0).to_bits());
            ids[k] = *index.entry(key).or_insert_with(|| {
                mesh.vertices.push(*v);
                (mesh.vertices.len() - 1) as u32
            });
        }
        mesh.triangles.push(ids);
    }
    mesh
}

/// Volume enclosed by a closed mesh (positive when its normals point out).
pub fn signed_volume(m: &TriMesh) -> f64 {
    (0..m.triangles.len())
        .map(|t| {
            let [a, b, c] = m.corners(t);
            dot(a, cross(b, c)) / 6.0
        })
        .sum()
}

/// Checks that the mesh is closed, manifold and consistently oriented, and
/// turns it inside out if its normals point inwards. Triangles that
/// collapse to a point or a segment of welded vertices are dropped first
/// (they bound no area). Returns the enclosed volume [m³].
pub fn close_check_and_orient(m: &mut TriMesh) -> Result<f64, MeshError> {
    m.triangles
        .retain(|t| t[0] != t[1] && t[1] != t[2] && t[2] != t[0]);
    if m.triangles.is_empty() {
        return Err(MeshError::Empty);
    }
    // Directed edge → number of uses.
    let mut directed: HashMap<(u32, u32), u32> = HashMap::with_capacity(3 * m.triangles.len());
    for t in &m.triangles {
        for k in 0..3 {
            *directed.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    let (mut open, mut nonman, mut flipped) = (Vec::new(), Vec::new(), Vec::new());
    for (&(a, b), &n) in &directed {
        let back = directed.get(&(b, a)).copied().unwrap_or(0);
        if n + back > 2 {
            if a < b || back == 0 {
                nonman.push((a, b));
            }
        } else if n == 2 {
            flipped.push((a, b));
        } else if back == 0 {
            open.push((a, b));
        }
    }
    let first = |v: &mut Vec<(u32, u32)>| {
        v.sort_unstable();
        let (a, b) = v[0];
        (m.vertices[a as usize], m.vertices[b as usize])
    };
    if !open.is_empty() {
        let (a, b) = first(&mut open);
        return Err(MeshError::Open {
            count: open.len(),
            a,
            b,
        });
    }
    if !nonman.is_empty() {
        let (a, b) = first(&mut nonman);
        return Err(MeshError::NonManifold {
            count: nonman.len(),
            a,
            b,
        });
    }
    if !flipped.is_empty() {
        let (a, b) = first(&mut flipped);
        return Err(MeshError::Orientation {
            count: flipped.len(),
            a,
            b,
        });
    }
    let vol = signed_volume(m);
    if vol == 0.0 || !vol.is_finite() {
        return Err(MeshError::NoVolume);
    }
    if vol < 0.0 {
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
    }
    Ok(vol.abs())
}

/// Which part of a triangle a closest point lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Feature {
    Face,
    /// Edge k: from corner k to corner (k + 1) % 3.
    Edge(u8),
    Vertex(u8),
}

/// A triangle with the pseudo-normals of its features (used while
/// building; queries read the corners and the normals from separate arrays,
/// so that the search touches 72 bytes per triangle).
#[derive(Debug, Clone)]
struct Tri {
    p: [Vec3; 3],
    n: Normals,
}

/// Pseudo-normals of a triangle's face, edges (edge k from corner k to k + 1)
/// and corners.
#[derive(Debug, Clone)]
struct Normals {
    face: Vec3,
    edge: [Vec3; 3],
    vert: [Vec3; 3],
}

#[derive(Debug, Clone)]
struct Node {
    bounds: Aabb,
    /// Leaf: triangles `start .. start + count`; inner: children `start`, `start + 1`.
    start: u32,
    count: u32,
}

/// Signed distance to a closed, outward-oriented triangle mesh.
#[derive(Debug, Clone)]
pub struct MeshSdf {
    /// Triangle corners, in hierarchy (leaf) order.
    corners: Vec<[Vec3; 3]>,
    normals: Vec<Normals>,
    nodes: Vec<Node>,
    coarse: Coarse,
}

/// Coarse cells over the mesh's box: which may contain the surface, and
/// for the others a conservative distance and the sign. Points away from
/// the surface are answered from here in O(1): a nearest-triangle search
/// from deep inside a closed surface would visit most of it.
#[derive(Debug, Clone)]
struct Coarse {
    lo: Vec3,
    h: f64,
    n: [usize; 3],
    /// Per cell: 0 = may contain the surface (exact query); k ≥ 1 = the
    /// Chebyshev distance in cells to the nearest such cell.
    k: Vec<u16>,
    /// Per cell away from the surface: +1 outside, −1 inside.
    sign: Vec<i8>,
    /// The mesh's box, for points outside the coarse grid.
    bounds: Aabb,
}

/// Coarse cells along the longest side of the mesh box.
const COARSE_CELLS: f64 = 48.0;

const LEAF_SIZE: usize = 4;

fn unit(v: Vec3) -> Vec3 {
    let l = norm(v);
    if l > 0.0 {
        scale(v, 1.0 / l)
    } else {
        [0.0; 3]
    }
}

fn angle_between(a: Vec3, b: Vec3) -> f64 {
    let (la, lb) = (norm(a), norm(b));
    if la == 0.0 || lb == 0.0 {
        return 0.0;
    }
    (dot(a, b) / (la * lb)).clamp(-1.0, 1.0).acos()
}

impl MeshSdf {
    /// Builds the pseudo-normals and the hierarchy. The mesh must have passed
    /// [`close_check_and_orient`].
    pub fn new(m: &TriMesh) -> MeshSdf {
        let nt = m.triangles.len();
        let face_n: Vec<Vec3> = (0..nt)
            .map(|t| {
                let [a, b, c] = m.corners(t);
                unit(cross(sub(b, a), sub(c, a)))
            })
            .collect();
        let mut vert_n = vec![[0.0; 3]; m.vertices.len()];
        let mut edge_n: HashMap<(u32, u32), Vec3> = HashMap::with_capacity(3 * nt);
        for (t, tri) in m.triangles.iter().enumerate() {
            let p = m.corners(t);
            for k in 0..3 {
                let (i, j, l) = (k, (k + 1) % 3, (k + 2) % 3);
                let w = angle_between(sub(p[j], p[i]), sub(p[l], p[i]));
                let vn = &mut vert_n[tri[i] as usize];
                *vn = add(*vn, scale(face_n[t], w));
                let (a, b) = (tri[i].min(tri[j]), tri[i].max(tri[j]));
                let e = edge_n.entry((a, b)).or_insert([0.0; 3]);
                *e = add(*e, face_n[t]);
            }
        }
        let mut tris: Vec<Tri> = (0..nt)
            .map(|t| {
                let tri = m.triangles[t];
                let e = |k: usize| {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    edge_n[&(a.min(b), a.max(b))]
                };
                Tri {
                    p: m.corners(t),
                    n: Normals {
                        face: face_n[t],
                        edge: [e(0), e(1), e(2)],
                        vert: tri.map(|v| vert_n[v as usize]),
                    },
                }
            })
            .collect();
        let empty = Node {
            bounds: ([0.0; 3], [0.0; 3]),
            start: 0,
            count: 0,
        };
        let mut nodes = Vec::with_capacity(2 * nt / LEAF_SIZE + 1);
        nodes.push(empty);
        build(&mut tris, 0, nt, &mut nodes, 0);
        let bounds = nodes[0].bounds;
        let tri_bounds_all: Vec<Aabb> = tris.iter().map(tri_bounds).collect();
        let mut sdf = MeshSdf {
            corners: tris.iter().map(|t| t.p).collect(),
            normals: tris.into_iter().map(|t| t.n).collect(),
            nodes,
            coarse: Coarse {
                lo: bounds.0,
                h: 1.0,
                n: [0; 3],
                k: Vec::new(),
                sign: Vec::new(),
                bounds,
            },
        };
        sdf.coarse = sdf.build_coarse(bounds, &tri_bounds_all);
        sdf
    }

    fn build_coarse(&self, bounds: Aabb, tri_boxes: &[Aabb]) -> Coarse {
        let ext = (0..3)
            .map(|a| bounds.1[a] - bounds.0[a])
            .fold(0.0f64, f64::max)
            .max(f64::MIN_POSITIVE);
        let h = ext / COARSE_CELLS;
        // One cell of margin on every side.
        let lo = [0, 1, 2].map(|a| bounds.0[a] - h);
        let n = [0, 1, 2].map(|a| (((bounds.1[a] - bounds.0[a]) / h).ceil() as usize + 2).max(3));
        let idx = |i: usize, j: usize, k: usize| i + n[0] * (j + n[1] * k);
        let cell_of =
            |x: f64, a: usize| (((x - lo[a]) / h).floor().max(0.0) as usize).min(n[a] - 1);
        let total = n[0] * n[1] * n[2];
        const FAR: u16 = u16::MAX;
        let mut k = vec![FAR; total];
        let mut queue = std::collections::VecDeque::new();
        // Cells touching a triangle's box may contain the surface.
        for (a, b) in tri_boxes {
            let r0 = [0, 1, 2].map(|q| cell_of(a[q], q));
            let r1 = [0, 1, 2].map(|q| cell_of(b[q], q));
            for kk in r0[2]..=r1[2] {
                for j in r0[1]..=r1[1] {
                    for i in r0[0]..=r1[0] {
                        let c = idx(i, j, kk);
                        if k[c] != 0 {
                            k[c] = 0;
                            queue.push_back(c);
                        }
                    }
                }
            }
        }
        // Chebyshev distance to the surface cells (26-neighbour BFS).
        while let Some(c) = queue.pop_front() {
            let (i, j, kk) = (c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1]));
            for dk in -1i64..=1 {
                for dj in -1i64..=1 {
                    for di in -1i64..=1 {
                        let (ii, jj, kn) = (i as i64 + di, j as i64 + dj, kk as i64 + dk);
                        if ii < 0 || jj < 0 || kn < 0 {
                            continue;
                        }
                        let (ii, jj, kn) = (ii as usize, jj as usize, kn as usize);
                        if ii >= n[0] || jj >= n[1] || kn >= n[2] {
                            continue;
                        }
                        let d = idx(ii, jj, kn);
                        if k[d] == FAR {
                            k[d] = k[c].saturating_add(1).min(FAR - 1);
                            queue.push_back(d);
                        }
                    }
                }
            }
        }
        // Sign per 6-connected component of non-surface cells: one exact
        // query at a cell next to the surface (cheap there).
        let mut sign = vec![0i8; total];
        for start in 0..total {
            if k[start] == 0 || sign[start] != 0 {
                continue;
            }
            let mut comp = vec![start];
            sign[start] = 2; // visiting
            let mut head = 0;
            let mut probe = start;
            while head < comp.len() {
                let c = comp[head];
                head += 1;
                if k[c] < k[probe] {
                    probe = c;
                }
                let (i, j, kk) = (c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1]));
                let mut visit = |ii: usize, jj: usize, kn: usize| {
                    let d = idx(ii, jj, kn);
                    if k[d] != 0 && sign[d] == 0 {
                        sign[d] = 2;
                        comp.push(d);
                    }
                };
                if i > 0 {
                    visit(i - 1, j, kk);
                }
                if i + 1 < n[0] {
                    visit(i + 1, j, kk);
                }
                if j > 0 {
                    visit(i, j - 1, kk);
                }
                if j + 1 < n[1] {
                    visit(i, j + 1, kk);
                }
                if kk > 0 {
                    visit(i, j, kk - 1);
                }
                if kk + 1 < n[2] {
                    visit(i, j, kk + 1);
                }
            }
            let (i, j, kk) = (probe % n[0], (probe / n[0]) % n[1], probe / (n[0] * n[1]));
            let centre = [
                lo[0] + (i as f64 + 0.5) * h,
                lo[1] + (j as f64 + 0.5) * h,
                lo[2] + (kk as f64 + 0.5) * h,
            ];
            let s = if self.exact(centre) < 0.0 { -1 } else { 1 };
            for c in comp {
                sign[c] = s;
            }
        }
        Coarse {
            lo,
            h,
            n,
            k,
            sign,
            bounds,
        }
    }

    /// Conservative signed distance [m] (negative inside): exact within a
    /// coarse cell of the surface, a lower bound farther away (the distance
    /// of the coarse cells in between), with the exact sign everywhere.
    pub fn signed_distance(&self, x: Vec3) -> f64 {
        let c = &self.coarse;
        let mut ijk = [0usize; 3];
        for a in 0..3 {
            let s = ((x[a] - c.lo[a]) / c.h).floor();
            if !(s >= 0.0 && s < c.n[a] as f64) {
                // Outside the coarse grid, hence outside the mesh's box.
                return super::sdf::aabb_distance(&c.bounds, x);
            }
            ijk[a] = s as usize;
        }
        let i = ijk[0] + c.n[0] * (ijk[1] + c.n[1] * ijk[2]);
        let k = c.k[i];
        if k <= 1 {
            return self.exact(x);
        }
        // Along some axis at least k − 1 whole cells separate x from every
        // cell that may hold the surface.
        f64::from(c.sign[i]) * f64::from(k - 1) * c.h
    }

    /// Exact signed distance [m] (negative inside), by the nearest triangle.
    pub fn exact(&self, x: Vec3) -> f64 {
        let (d2, t, c, feat) = self.nearest(x);
        let tn = &self.normals[t];
        let n = match feat {
            Feature::Face => tn.face,
            Feature::Edge(k) => tn.edge[k as usize],
            Feature::Vertex(k) => tn.vert[k as usize],
        };
        let d = d2.sqrt();
        if dot(sub(x, c), n) < 0.0 {
            -d
        } else {
            d
        }
    }

    /// Nearest triangle: (squared distance, triangle, closest point, feature).
    fn nearest(&self, x: Vec3) -> (f64, usize, Vec3, Feature) {
        let mut best = (f64::INFINITY, 0usize, x, Feature::Face);
        let mut stack: [u32; 64] = [0; 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let node = &self.nodes[stack[sp] as usize];
            if box_dist2(&node.bounds, x) >= best.0 {
                continue;
            }
            if node.count > 0 {
                for t in node.start..node.start + node.count {
                    let (c, f) = closest_on_triangle(x, &self.corners[t as usize]);
                    let d = sub(x, c);
                    let d2 = dot(d, d);
                    if d2 < best.0 {
                        best = (d2, t as usize, c, f);
                    }
                }
            } else {
                let (l, r) = (node.start, node.start + 1);
                let dl = box_dist2(&self.nodes[l as usize].bounds, x);
                let dr = box_dist2(&self.nodes[r as usize].bounds, x);
                // Push the farther first so the nearer is visited first.
                let (first, second) = if dl <= dr { (r, l) } else { (l, r) };
                stack[sp] = first;
                stack[sp + 1] = second;
                sp += 2;
            }
        }
        best
    }
}

fn box_dist2(b: &Aabb, x: Vec3) -> f64 {
    let mut s = 0.0;
    for a in 0..3 {
        let d = (b.0[a] - x[a]).max(x[a] - b.1[a]).max(0.0);
        s += d * d;
    }
    s
}

fn tri_bounds(t: &Tri) -> Aabb {
    let mut lo = t.p[0];
    let mut hi = t.p[0];
    for p in &t.p[1..] {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

/// Builds the subtree over `tris[start..end]` into `nodes[slot]`. The two
/// children of a node are stored next to each other; the depth is
/// ≤ log2(n / LEAF_SIZE) + 1 (median splits), well within the query stack.
fn build(tris: &mut [Tri], start: usize, end: usize, nodes: &mut Vec<Node>, slot: usize) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut clo = [f64::INFINITY; 3];
    let mut chi = [f64::NEG_INFINITY; 3];
    for t in &tris[start..end] {
        let (a, b) = tri_bounds(t);
        let c = centroid(t);
        for k in 0..3 {
            lo[k] = lo[k].min(a[k]);
            hi[k] = hi[k].max(b[k]);
            clo[k] = clo[k].min(c[k]);
            chi[k] = chi[k].max(c[k]);
        }
    }
    nodes[slot] = Node {
        bounds: (lo, hi),
        start: start as u32,
        count: (end - start) as u32,
    };
    if end - start <= LEAF_SIZE {
        return;
    }
    let axis = (0..3)
        .max_by(|&a, &b| (chi[a] - clo[a]).total_cmp(&(chi[b] - clo[b])))
        .unwrap_or(0);
    let mid = (start + end) / 2;
    tris[start..end].select_nth_unstable_by(mid - start, |a, b| {
        centroid(a)[axis].total_cmp(&centroid(b)[axis])
    });
    let left = nodes.len();
    nodes.push(nodes[slot].clone());
    nodes.push(nodes[slot].clone());
    build(tris, start, mid, nodes, left);
    build(tris, mid, end, nodes, left + 1);
    nodes[slot].start = left as u32;
    nodes[slot].count = 0;
}

fn centroid(t: &Tri) -> Vec3 {
    scale(add(add(t.p[0], t.p[1]), t.p[2]), 1.0 / 3.0)
}

/// Closest point of a triangle to `x` and the feature it lies on
/// (Ericson, *Real-Time Collision Detection*, 2005, §5.1.5), with the
/// degenerate (zero-area) triangle handled by its edges.
fn closest_on_triangle(x: Vec3, p: &[Vec3; 3]) -> (Vec3, Feature) {
    let [a, b, c] = *p;
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(x, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = sub(x, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (add(a, scale(ab, v)), Feature::Edge(0));
    }
    let cp = sub(x, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (add(a, scale(ac, w)), Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (add(b, scale(sub(c, b), w)), Feature::Edge(1));
    }
    let denom = va + vb + vc;
    if denom <= 0.0 || !denom.is_finite() {
        // Degenerate triangle: nearest of its three edges.
        let mut best = (a, Feature::Vertex(0), f64::INFINITY);
        for k in 0..3 {
            let (s, e) = (p[k], p[(k + 1) % 3]);
            let se = sub(e, s);
            let l2 = dot(se, se);
            let t = if l2 > 0.0 {
                (dot(sub(x, s), se) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = add(s, scale(se, t));
            let d = dot(sub(x, q), sub(x, q));
            if d < best.2 {
                best = (q, Feature::Edge(k as u8), d);
            }
        }
        return (best.0, best.1);
    }
    let v = vb / denom;
    let w = vc / denom;
    (add(a, add(scale(ab, v), scale(ac, w))), Feature::Face)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A closed, outward box mesh (12 triangles).
    pub fn box_mesh(lo: Vec3, hi: Vec3) -> TriMesh {
        let v = |i: usize| {
            [
                if i & 1 == 0 { lo[0] } else { hi[0] },
                if i & 2 == 0 { lo[1] } else { hi[1] },
                if i & 4 == 0 { lo[2] } else { hi[2] },
            ]
        };
        // Quads (outward, counter-clockwise seen from outside).
        let quads = [
            [0, 2, 3, 1], // z low
            [4, 5, 7, 6], // z high
            [0, 1, 5, 4], // y low
            [2, 6, 7, 3], // y high
            [0, 4, 6, 2], // x low
            [1, 3, 7, 5], // x high
        ];
        let mut m = TriMesh {
            vertices: (0..8).map(v).collect(),
            triangles: vec![],
        };
        for q in quads {
            m.triangles.push([q[0], q[1], q[2]]);
            m.triangles.push([q[0], q[2], q[3]]);
        }
        m
    }

    /// Binary STL bytes of a mesh (test helper; the writer proper is in io).
    fn binary(m: &TriMesh) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b.extend_from_slice(&(m.triangles.len() as u32).to_le_bytes());
        for t in 0..m.triangles.len() {
            b.extend_from_slice(&[0u8; 12]);
            for v in m.corners(t) {
                for c in v {
                    b.extend_from_slice(&(c as f32).to_le_bytes());
                }
            }
            b.extend_from_slice(&[0u8; 2]);
        }
        b
    }

    fn ascii(m: &TriMesh) -> String {
        let mut s = String::from("solid test\n");
        for t in 0..m.triangles.len() {
            s.push_str(" facet normal 0 0 0\n  outer loop\n");
            for v in m.corners(t) {
                s.push_str(&format!("   vertex {} {} {}\n", v[0], v[1], v[2]));
            }
            s.push_str("  endloop\n endfacet\n");
        }
        s.push_str("endsolid test\n");
        s
    }

    #[test]
    fn binary_and_ascii_stl_give_the_same_closed_mesh() {
        let m = box_mesh([0.0; 3], [1.0, 2.0, 0.5]);
        for bytes in [binary(&m), ascii(&m).into_bytes()] {
            let mut w = weld(&parse_stl(&bytes).unwrap());
            assert_eq!(w.vertices.len(), 8);
            let vol = close_check_and_orient(&mut w).unwrap();
            approx::assert_relative_eq!(vol, 1.0);
        }
    }

    #[test]
    fn binary_header_starting_with_solid_is_still_binary() {
        let m = box_mesh([0.0; 3], [1.0; 3]);
        let mut b = binary(&m);
        b[..5].copy_from_slice(b"solid");
        assert_eq!(parse_stl(&b).unwrap().len(), 12);
    }

    #[test]
    fn open_flipped_and_garbage_meshes_are_rejected() {
        let mut m = box_mesh([0.0; 3], [1.0; 3]);
        m.triangles.pop();
        assert!(matches!(
            close_check_and_orient(&mut m.clone()),
            Err(MeshError::Open { count: 3, .. })
        ));
        let mut m = box_mesh([0.0; 3], [1.0; 3]);
        m.triangles[0].swap(1, 2);
        assert!(matches!(
            close_check_and_orient(&mut m),
            Err(MeshError::Orientation { .. })
        ));
        assert!(matches!(parse_stl(b"hello"), Err(MeshError::Format(_))));
        assert!(matches!(
            parse_stl(b"solid x\nendsolid x\n"),
            Err(MeshError::Empty)
        ));
        assert!(matches!(
            parse_stl(b"solid x\nfacet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\n"),
            Err(MeshError::Format(_))
        ));
    }

    #[test]
    fn inward_mesh_is_turned_outward() {
        let mut m = box_mesh([0.0; 3], [1.0; 3]);
        for t in &mut m.triangles {
            t.swap(1, 2);
        }
        close_check_and_orient(&mut m).unwrap();
        approx::assert_relative_eq!(signed_volume(&m), 1.0);
    }

    #[test]
    fn box_mesh_distance_equals_box_sdf() {
        use crate::geometry::sdf::Sdf;
        use crate::scene::Shape;
        let (lo, hi) = ([0.1, 0.2, 0.3], [0.9, 0.6, 0.7]);
        let mut m = box_mesh(lo, hi);
        close_check_and_orient(&mut m).unwrap();
        let ms = MeshSdf::new(&m);
        let exact = Sdf::new(&Shape::Box { min: lo, max: hi });
        let mut s = 12345u64;
        for _ in 0..20000 {
            let mut x = [0.0; 3];
            for c in &mut x {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
                *c = (s >> 11) as f64 / (1u64 << 53) as f64 * 1.4 - 0.2;
            }
            let (a, b) = (ms.exact(x), exact.eval(x));
            assert!((a - b).abs() < 1e-12, "{x:?}: mesh {a}, box {b}");
            // The fast value: exact sign, never farther than the truth,
            // exact near the surface.
            let c = ms.signed_distance(x);
            assert!(
                c.signum() == b.signum() && c.abs() <= b.abs() + 1e-12,
                "{x:?}: {c} vs {b}"
            );
            if b.abs() < 0.8 / COARSE_CELLS {
                assert!((c - b).abs() < 1e-12, "{x:?}: {c} vs {b}");
            }
        }
    }
}
