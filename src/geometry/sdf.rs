//! Signed distance of solid shapes: primitives, set operations, rigid
//! transforms and triangle meshes.
//!
//! Convention: `f(x) < 0` inside the solid, `> 0` outside, `0` on its
//! surface. Every node returns a **conservative** value: `|f(x)|` never
//! exceeds the true distance from `x` to the surface, and the sign is
//! exact. Every `f` is also 1-Lipschitz. Both properties are what the parcel
//! tracing (sphere tracing needs a lower bound of the free distance) and the
//! per-cell near-wall bounds (`f(centre) − half-diagonal ≤ f` anywhere in the
//! cell) rely on.
//!
//! | node | value |
//! |---|---|
//! | box, sphere, cylinder, frustum, half-space | exact |
//! | mesh | exact (nearest triangle; sign by angle-weighted pseudo-normals) |
//! | union `min fᵢ` | exact outside, a bound inside (\|f\| ≤ true depth) |
//! | intersection `max fᵢ` | exact inside, a bound outside |
//! | difference `max(f_a, −min f_bᵢ)` | a bound |
//! | complement `−f` | as exact as `f` |
//! | rigid transform `f(T⁻¹x)` | as exact as `f` |
//!
//! (The zero level set — the surface itself — is exact for all of them.)

#![allow(clippy::needless_range_loop)] // per-axis loops read best indexed

use std::sync::Arc;

use super::mesh::MeshSdf;
use crate::scene::{RigidTransform, Shape, Vec3};

/// An axis-aligned bounding box `(min, max)`.
pub type Aabb = (Vec3, Vec3);

#[inline]
pub(crate) fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub(crate) fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(crate) fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub(crate) fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub(crate) fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub(crate) fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// Distance from `x` to the box (0 inside it): a lower bound of the
/// distance to anything the box contains.
#[inline]
pub(crate) fn aabb_distance(b: &Aabb, x: Vec3) -> f64 {
    let mut s = 0.0;
    for a in 0..3 {
        let d = (b.0[a] - x[a]).max(x[a] - b.1[a]).max(0.0);
        s += d * d;
    }
    s.sqrt()
}

fn aabb_union(a: &Aabb, b: &Aabb) -> Aabb {
    (
        [a.0[0].min(b.0[0]), a.0[1].min(b.0[1]), a.0[2].min(b.0[2])],
        [a.1[0].max(b.1[0]), a.1[1].max(b.1[1]), a.1[2].max(b.1[2])],
    )
}

/// Exact signed distance to the box with centre `c` and half-extents `e`.
#[inline]
fn box_sdf(c: Vec3, e: Vec3, x: Vec3) -> f64 {
    let mut outside = 0.0f64;
    let mut inside = f64::NEG_INFINITY;
    for a in 0..3 {
        let q = (x[a] - c[a]).abs() - e[a];
        outside += q.max(0.0).powi(2);
        inside = inside.max(q);
    }
    if inside > 0.0 {
        outside.sqrt()
    } else {
        inside
    }
}

/// Squared distance from `q` to the 2-D segment `a`–`b`.
#[inline]
fn seg_dist2(q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let aq = [q[0] - a[0], q[1] - a[1]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if l2 > 0.0 {
        ((aq[0] * ab[0] + aq[1] * ab[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let d = [aq[0] - t * ab[0], aq[1] - t * ab[1]];
    d[0] * d[0] + d[1] * d[1]
}

/// Exact signed distance to a capped frustum (a cylinder when `ra == rb`)
/// with axis from `a` along the unit vector `u`, length `len`, radius `ra`
/// at `a` and `rb` at the other end. In the meridian half-plane (r ≥ 0, y
/// along the axis) the solid is the trapezoid (0,0)–(ra,0)–(rb,len)–(0,len),
/// and the 3-D distance is the 2-D distance to its three outer edges.
#[inline]
fn frustum_sdf(a: Vec3, u: Vec3, len: f64, ra: f64, rb: f64, x: Vec3) -> f64 {
    let p = sub(x, a);
    let y = dot(p, u);
    let r = (dot(p, p) - y * y).max(0.0).sqrt();
    let q = [r, y];
    let d2 = seg_dist2(q, [0.0, 0.0], [ra, 0.0])
        .min(seg_dist2(q, [ra, 0.0], [rb, len]))
        .min(seg_dist2(q, [rb, len], [0.0, len]));
    let inside = y > 0.0 && y < len && r < ra + (rb - ra) * (y / len);
    if inside {
        -d2.sqrt()
    } else {
        d2.sqrt()
    }
}

/// A compiled shape: the evaluation tree of a [`Shape`].
#[derive(Debug, Clone)]
pub enum Sdf {
    Box {
        c: Vec3,
        e: Vec3,
    },
    Sphere {
        c: Vec3,
        r: f64,
    },
    Frustum {
        a: Vec3,
        u: Vec3,
        len: f64,
        ra: f64,
        rb: f64,
    },
    HalfSpace {
        p: Vec3,
        n: Vec3,
    },
    Mesh(Arc<MeshSdf>),
    /// Children with their bounding boxes (for pruning).
    Union(Vec<(Sdf, Option<Aabb>)>),
    Intersection(Vec<Sdf>),
    Difference(Box<Sdf>, Box<Sdf>),
    Complement(Box<Sdf>),
    Transformed {
        /// World → shape coordinates.
        inv: RigidTransform,
        inner: Box<Sdf>,
    },
}

impl Sdf {
    /// Compiles a shape (builds mesh acceleration structures).
    pub fn new(shape: &Shape) -> Sdf {
        match shape {
            Shape::Box { min, max } => Sdf::Box {
                c: scale(add(*min, *max), 0.5),
                e: scale(sub(*max, *min), 0.5),
            },
            Shape::Sphere { center, radius } => Sdf::Sphere {
                c: *center,
                r: *radius,
            },
            Shape::Cylinder { start, end, radius } => Sdf::frustum(*start, *end, *radius, *radius),
            Shape::Frustum {
                start,
                end,
                radius_start,
                radius_end,
            } => Sdf::frustum(*start, *end, *radius_start, *radius_end),
            Shape::HalfSpace { point, normal } => {
                let l = norm(*normal);
                Sdf::HalfSpace {
                    p: *point,
                    n: scale(*normal, 1.0 / l),
                }
            }
            Shape::Mesh(m) => Sdf::Mesh(Arc::new(MeshSdf::new(m))),
            Shape::Union(v) => Sdf::Union(v.iter().map(|s| (Sdf::new(s), s.bounds())).collect()),
            Shape::Intersection(v) => Sdf::Intersection(v.iter().map(Sdf::new).collect()),
            Shape::Difference { base, minus } => Sdf::Difference(
                Box::new(Sdf::new(base)),
                Box::new(Sdf::Union(
                    minus.iter().map(|s| (Sdf::new(s), s.bounds())).collect(),
                )),
            ),
            Shape::Complement(s) => Sdf::Complement(Box::new(Sdf::new(s))),
            Shape::Transformed { shape, transform } => Sdf::Transformed {
                inv: transform.inverse(),
                inner: Box::new(Sdf::new(shape)),
            },
        }
    }

    fn frustum(start: Vec3, end: Vec3, ra: f64, rb: f64) -> Sdf {
        let d = sub(end, start);
        let len = norm(d);
        Sdf::Frustum {
            a: start,
            u: scale(d, 1.0 / len),
            len,
            ra,
            rb,
        }
    }

    /// Conservative signed distance [m] (see the module table).
    pub fn eval(&self, x: Vec3) -> f64 {
        match self {
            Sdf::Box { c, e } => box_sdf(*c, *e, x),
            Sdf::Sphere { c, r } => norm(sub(x, *c)) - r,
            Sdf::Frustum { a, u, len, ra, rb } => frustum_sdf(*a, *u, *len, *ra, *rb, x),
            Sdf::HalfSpace { p, n } => dot(sub(x, *p), *n),
            Sdf::Mesh(m) => m.signed_distance(x),
            Sdf::Union(v) => {
                let mut best = f64::INFINITY;
                for (s, b) in v {
                    // Outside a child's box, the distance to the box bounds
                    // the child's true distance from below: skip the child
                    // when that cannot beat `best`. (Inside the box nothing is
                    // known: the child may be deeper than `best`.)
                    if let Some(b) = b {
                        let db = aabb_distance(b, x);
                        if db > 0.0 && db >= best {
                            continue;
                        }
                    }
                    best = best.min(s.eval(x));
                }
                best
            }
            Sdf::Intersection(v) => v
                .iter()
                .map(|s| s.eval(x))
                .fold(f64::NEG_INFINITY, f64::max),
            Sdf::Difference(a, b) => a.eval(x).max(-b.eval(x)),
            Sdf::Complement(s) => -s.eval(x),
            Sdf::Transformed { inv, inner } => inner.eval(inv.apply(x)),
        }
    }
}

impl Shape {
    /// An axis-aligned box containing the shape, `None` when it is unbounded
    /// (half-spaces, complements).
    pub fn bounds(&self) -> Option<Aabb> {
        match self {
            Shape::Box { min, max } => Some((*min, *max)),
            Shape::Sphere { center, radius } => {
                Some((sub(*center, [*radius; 3]), add(*center, [*radius; 3])))
            }
            Shape::Cylinder { start, end, radius } => {
                Some(frustum_bounds(*start, *end, *radius, *radius))
            }
            Shape::Frustum {
                start,
                end,
                radius_start,
                radius_end,
            } => Some(frustum_bounds(*start, *end, *radius_start, *radius_end)),
            Shape::HalfSpace { .. } | Shape::Complement(_) => None,
            Shape::Mesh(m) => {
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                for v in &m.vertices {
                    for a in 0..3 {
                        lo[a] = lo[a].min(v[a]);
                        hi[a] = hi[a].max(v[a]);
                    }
                }
                Some((lo, hi))
            }
            Shape::Union(v) => {
                let mut it = v.iter().map(Shape::bounds);
                let first = it.next()??;
                it.try_fold(first, |acc, b| b.map(|b| aabb_union(&acc, &b)))
            }
            Shape::Intersection(v) => {
                let mut out: Option<Aabb> = None;
                for b in v.iter().filter_map(Shape::bounds) {
                    out = Some(match out {
                        None => b,
                        Some(o) => (
                            [o.0[0].max(b.0[0]), o.0[1].max(b.0[1]), o.0[2].max(b.0[2])],
                            [o.1[0].min(b.1[0]), o.1[1].min(b.1[1]), o.1[2].min(b.1[2])],
                        ),
                    });
                }
                out
            }
            Shape::Difference { base, .. } => base.bounds(),
            Shape::Transformed { shape, transform } => {
                let (lo, hi) = shape.bounds()?;
                let mut nlo = [f64::INFINITY; 3];
                let mut nhi = [f64::NEG_INFINITY; 3];
                for k in 0..8 {
                    let c = [
                        if k & 1 == 0 { lo[0] } else { hi[0] },
                        if k & 2 == 0 { lo[1] } else { hi[1] },
                        if k & 4 == 0 { lo[2] } else { hi[2] },
                    ];
                    let w = transform.apply(c);
                    for a in 0..3 {
                        nlo[a] = nlo[a].min(w[a]);
                        nhi[a] = nhi[a].max(w[a]);
                    }
                }
                Some((nlo, nhi))
            }
        }
    }
}

/// Bounding box of a frustum: the boxes of its two end discs.
fn frustum_bounds(start: Vec3, end: Vec3, ra: f64, rb: f64) -> Aabb {
    let d = sub(end, start);
    let l = norm(d);
    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    for a in 0..3 {
        let u = d[a] / l;
        let k = (1.0 - u * u).max(0.0).sqrt();
        lo[a] = (start[a] - ra * k).min(end[a] - rb * k);
        hi[a] = (start[a] + ra * k).max(end[a] + rb * k);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frustum() -> Shape {
        Shape::Frustum {
            start: [0.1, -0.2, 0.0],
            end: [0.4, 0.3, 0.5],
            radius_start: 0.05,
            radius_end: 0.2,
        }
    }

    /// Distance from `x` to the surface of `shape` by brute force: the
    /// nearest sign change of the SDF along many rays, found by bisection.
    /// Only used to check that `eval` never overestimates.
    fn ray_distance(s: &Sdf, x: Vec3, dirs: usize) -> f64 {
        let f0 = s.eval(x);
        let mut best = f64::INFINITY;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        for i in 0..dirs {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / dirs as f64;
            let r = (1.0 - z * z).sqrt();
            let th = golden * i as f64;
            let u = [r * th.cos(), r * th.sin(), z];
            // March in small steps to find the first sign change.
            let step = 2e-3;
            let mut t0 = 0.0;
            for k in 1..1000 {
                let t = k as f64 * step;
                let f = s.eval(add(x, scale(u, t)));
                if (f > 0.0) != (f0 > 0.0) {
                    let (mut lo, mut hi) = (t0, t);
                    for _ in 0..40 {
                        let m = 0.5 * (lo + hi);
                        if (s.eval(add(x, scale(u, m))) > 0.0) == (f0 > 0.0) {
                            lo = m
                        } else {
                            hi = m
                        }
                    }
                    best = best.min(hi);
                    break;
                }
                t0 = t;
            }
        }
        best
    }

    #[test]
    fn frustum_distance_matches_hand_values() {
        // Axis along z from 0 to 1, radius 1 at the bottom, 0.5 at the top.
        let s = Sdf::new(&Shape::Frustum {
            start: [0.0; 3],
            end: [0.0, 0.0, 1.0],
            radius_start: 1.0,
            radius_end: 0.5,
        });
        approx::assert_relative_eq!(s.eval([0.0, 0.0, 2.0]), 1.0);
        approx::assert_relative_eq!(s.eval([0.0, 0.0, -0.5]), 0.5);
        approx::assert_relative_eq!(s.eval([0.0, 0.0, 0.5]), -0.5);
        // On the slanted side at mid height (r = 0.75), one unit out along its normal.
        let n = [1.0, 0.5];
        let l = (1.25f64).sqrt();
        let p = [0.75 + n[0] / l, 0.0, 0.5 + n[1] / l];
        approx::assert_relative_eq!(s.eval(p), 1.0, epsilon = 1e-12);
        // A cylinder is a frustum with equal radii.
        let c = Sdf::new(&Shape::Cylinder {
            start: [0.0; 3],
            end: [0.0, 0.0, 2.0],
            radius: 0.5,
        });
        approx::assert_relative_eq!(c.eval([1.5, 0.0, 1.0]), 1.0);
        approx::assert_relative_eq!(c.eval([0.2, 0.0, 1.0]), -0.3);
        approx::assert_relative_eq!(c.eval([0.0, 0.0, 1.9]), -0.1, epsilon = 1e-12);
        approx::assert_relative_eq!(c.eval([1.5, 0.0, 3.0]), 2f64.sqrt());
    }

    #[test]
    fn transforms_move_the_shape() {
        // A box rotated 90° about z around its centre, then moved.
        let b = Shape::Box {
            min: [-1.0, -0.1, -0.1],
            max: [1.0, 0.1, 0.1],
        };
        let t = RigidTransform::translation([5.0, 0.0, 0.0]).after(
            &RigidTransform::rotation_about([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2, [0.0; 3]),
        );
        let s = Sdf::new(&Shape::Transformed {
            shape: Box::new(b),
            transform: t,
        });
        approx::assert_relative_eq!(s.eval([5.0, 0.9, 0.0]), -0.1, epsilon = 1e-12);
        approx::assert_relative_eq!(s.eval([5.0, 1.5, 0.0]), 0.5, epsilon = 1e-12);
        approx::assert_relative_eq!(s.eval([5.5, 0.0, 0.0]), 0.4, epsilon = 1e-12);
    }

    #[test]
    fn bounds_contain_the_shape() {
        let s = frustum();
        let (lo, hi) = s.bounds().unwrap();
        let sdf = Sdf::new(&s);
        let mut rng = 1u64;
        let mut next = || {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20000 {
            let x = [next() - 0.2, next() * 1.2 - 0.5, next() * 1.0 - 0.2];
            if sdf.eval(x) < 0.0 {
                assert!((0..3).all(|a| x[a] >= lo[a] - 1e-12 && x[a] <= hi[a] + 1e-12));
            }
        }
    }

    fn arb_point() -> impl Strategy<Value = Vec3> {
        prop::array::uniform3(-0.6f64..0.9)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// |f| never exceeds the distance to the nearest sign change along
        /// any of many rays (an upper bound of the true distance), for
        /// primitives and for CSG, whose values are only bounds.
        #[test]
        fn every_node_is_conservative(x in arb_point(), which in 0usize..4) {
            let cyl = Shape::Cylinder { start: [0.0, 0.0, -0.3], end: [0.0, 0.0, 0.6], radius: 0.25 };
            let shape = match which {
                0 => frustum(),
                1 => Shape::Difference {
                    base: Box::new(Shape::Box { min: [-0.5; 3], max: [0.5; 3] }),
                    minus: vec![cyl.clone(), frustum()],
                },
                2 => Shape::Intersection(vec![
                    Shape::Sphere { center: [0.1, 0.0, 0.0], radius: 0.5 },
                    Shape::Complement(Box::new(cyl.clone())),
                ]),
                _ => Shape::Union(vec![
                    cyl,
                    Shape::HalfSpace { point: [0.0, 0.0, -0.4], normal: [0.1, 0.0, 1.0] },
                ]),
            };
            let s = Sdf::new(&shape);
            let f = s.eval(x);
            let d = ray_distance(&s, x, 200);
            // The ray search finds a point on the surface, so |f| ≤ d.
            prop_assert!(f.abs() <= d + 1e-9, "f = {f}, ray distance {d}");
        }

        /// 1-Lipschitz: |f(x) − f(y)| ≤ |x − y|.
        #[test]
        fn every_node_is_lipschitz(x in arb_point(), y in arb_point()) {
            let shape = Shape::Difference {
                base: Box::new(Shape::Box { min: [-0.5; 3], max: [0.5; 3] }),
                minus: vec![frustum(), Shape::Sphere { center: [0.0; 3], radius: 0.2 }],
            };
            let s = Sdf::new(&shape);
            prop_assert!((s.eval(x) - s.eval(y)).abs() <= norm(sub(x, y)) * (1.0 + 1e-12) + 1e-15);
        }
    }
}
