use super::*;
use crate::scene::{RigidTransform, Shape, SolidBody, TriMesh};
use proptest::prelude::*;
use std::f64::consts::PI;
use std::sync::Arc;

fn body(shape: Shape) -> SolidBody {
    SolidBody {
        name: "s".into(),
        shape,
        remove_at: None,
    }
}

fn closed_box() -> (Grid, Geometry) {
    let g = Grid::new([0.0; 3], [1.0; 3], [4, 4, 4], [false; 3]);
    let geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[]);
    (g, geo)
}

fn geo_with(size: f64, cells: usize, shapes: Vec<Shape>) -> (Grid, Geometry) {
    let g = Grid::new([0.0; 3], [size; 3], [cells; 3], [false; 3]);
    let bodies: Vec<SolidBody> = shapes.into_iter().map(body).collect();
    let geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &bodies);
    (g, geo)
}

/// Deterministic uniform numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn dir(&mut self) -> Vec3 {
        let z = 2.0 * self.next() - 1.0;
        let th = 2.0 * PI * self.next();
        let r = (1.0 - z * z).sqrt();
        [r * th.cos(), r * th.sin(), z]
    }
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
    let (g, geo) = geo_with(
        1.0,
        4,
        vec![Shape::Box {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 1.0, 0.375],
        }],
    );
    // Cells of the second layer are half open (0.25..0.5, solid below 0.375).
    approx::assert_relative_eq!(geo.cell_open[g.cell(1, 1, 1)], 0.5);
    approx::assert_relative_eq!(geo.cell_open[g.cell(1, 1, 0)], 0.0);
    approx::assert_relative_eq!(geo.cell_open[g.cell(1, 1, 3)], 1.0);
    // Faces normal to z at z = 0.25 are closed, at 0.5 open; x-faces of the
    // second layer half open.
    approx::assert_relative_eq!(geo.face_open[2][g.face(2, 1, 1, 1)], 0.0);
    approx::assert_relative_eq!(geo.face_open[2][g.face(2, 1, 1, 2)], 1.0);
    approx::assert_relative_eq!(geo.face_open[0][g.face(0, 1, 1, 1)], 0.5);
    let mut x = [0.5, 0.5, 0.9];
    let mut v = [0.0, 0.0, -1e4];
    geo.move_parcel(&mut x, &mut v, 1.0, 0.0, 1.0);
    assert!(x[2] >= 0.375, "{x:?}");
    assert!(geo.is_open(x));
}

/// The wall area vector of a cell is the wall's area per open volume along
/// the wall's normal, out of the solid. Reference: the divergence theorem on
/// the cell's open part; a plane floor at z = 0.375 in a 0.25 cell is a
/// wall of area h² in a cell half open: h² / (h³/2) = 8 per unit length.
/// A closed domain face counts as wall too (the x = 0 side here).
#[test]
fn wall_area_vectors_point_out_of_the_solid_with_the_wall_area() {
    let (g, geo) = geo_with(
        1.0,
        4,
        vec![Shape::Box {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 1.0, 0.375],
        }],
    );
    let w = geo.wall_area_vectors(&g);
    let floor = w[g.cell(1, 1, 1)];
    approx::assert_relative_eq!(floor[0], 0.0);
    approx::assert_relative_eq!(floor[1], 0.0);
    approx::assert_relative_eq!(floor[2], 8.0, epsilon = 1e-12);
    // Against the x = 0 domain wall, one layer up: area h² in a full cell.
    let side = w[g.cell(0, 1, 2)];
    approx::assert_relative_eq!(side[0], 4.0, epsilon = 1e-12);
    approx::assert_relative_eq!(side[2], 0.0, epsilon = 1e-12);
    // No wall inside the domain's interior, and nothing in closed cells.
    assert_eq!(w[g.cell(1, 1, 2)], [0.0; 3]);
    assert_eq!(w[g.cell(1, 1, 0)], [0.0; 3]);
}

/// The hopper-like cavity used below: a cylinder over a cone over a tube,
/// cut out of a block, axis along z through (0.5, 0.5).
fn hopper() -> Shape {
    let c = |z: f64| [0.5, 0.5, z];
    Shape::Difference {
        base: Box::new(Shape::Box {
            min: [0.0; 3],
            max: [1.0; 3],
        }),
        minus: vec![
            Shape::Cylinder {
                start: c(0.55),
                end: c(1.2),
                radius: 0.4,
            },
            Shape::Frustum {
                start: c(0.25),
                end: c(0.55),
                radius_start: 0.08,
                radius_end: 0.4,
            },
            Shape::Cylinder {
                start: c(-0.2),
                end: c(0.25 + 1e-9),
                radius: 0.08,
            },
        ],
    }
}

/// A closed mesh of the sphere of radius `r` around `c`, by triangulating
/// its distance (so the mesh path is tested on a mesh with many triangles).
fn sphere_mesh(c: Vec3, r: f64, spacing: f64) -> TriMesh {
    let s = sdf::Sdf::new(&Shape::Sphere {
        center: c,
        radius: r,
    });
    let lo = [c[0] - 1.5 * r, c[1] - 1.5 * r, c[2] - 1.5 * r];
    let hi = [c[0] + 1.5 * r, c[1] + 1.5 * r, c[2] + 1.5 * r];
    let mut m = triangulate::triangulate(&|x| s.eval(x), (lo, hi), spacing);
    mesh::close_check_and_orient(&mut m).expect("closed sphere mesh");
    m
}

/// Fires `n` parcels from open points at random directions with `speed`,
/// many steps each; every end point must be open.
fn fire(geo: &Geometry, n: usize, speed: f64, dt: f64, seed: u64) -> usize {
    let mut rng = Lcg(seed);
    let mut contacts = 0;
    for _ in 0..n {
        let mut x;
        loop {
            x = [rng.next(), rng.next(), rng.next()];
            if geo.is_open(x) {
                break;
            }
        }
        let d = rng.dir();
        let mut v = [d[0] * speed, d[1] * speed, d[2] * speed];
        for _ in 0..5 {
            let before = v;
            geo.move_parcel(&mut x, &mut v, dt, 0.7, 0.9);
            assert!(
                geo.solid_distance(x) > 0.0,
                "ended inside: x {x:?}, f {}",
                geo.solid_distance(x)
            );
            assert!((0..3).all(|a| x[a] >= 0.0 && x[a] <= 1.0), "{x:?}");
            if before != v {
                contacts += 1;
            }
            // Re-aim at the walls: the worst case for tunnelling.
            let d = rng.dir();
            v = [d[0] * speed, d[1] * speed, d[2] * speed];
        }
    }
    contacts
}

#[test]
fn fast_parcels_never_end_inside_a_cone_a_cylinder_or_a_mesh() {
    for speed in [1e6, 37.0, 0.3] {
        let (_, geo) = geo_with(1.0, 10, vec![hopper()]);
        assert!(fire(&geo, 300, speed, 1.0, 1) > 0);
        let (_, geo) = geo_with(
            1.0,
            10,
            vec![Shape::Cylinder {
                start: [0.2, 0.3, 0.1],
                end: [0.8, 0.6, 0.9],
                radius: 0.2,
            }],
        );
        assert!(fire(&geo, 300, speed, 1.0, 2) > 0);
        let (_, geo) = geo_with(
            1.0,
            10,
            vec![Shape::Mesh(Arc::new(sphere_mesh([0.5; 3], 0.3, 0.04)))],
        );
        assert!(fire(&geo, 300, speed, 1.0, 3) > 0);
    }
}

#[test]
fn thin_plate_is_not_tunnelled() {
    // A plate 0.1 cell thick (twice the smallest tracing step).
    let (g, geo) = geo_with(
        1.0,
        10,
        vec![Shape::Box {
            min: [0.0, 0.0, 0.5],
            max: [1.0, 1.0, 0.51],
        }],
    );
    let _ = g;
    let mut rng = Lcg(9);
    for _ in 0..2000 {
        let mut x = [rng.next(), rng.next(), 0.2 + 0.25 * rng.next()];
        let d = rng.dir();
        let mut v = [d[0] * 1e6, d[1] * 1e6, d[2].abs().max(1e-3) * 1e6];
        geo.move_parcel(&mut x, &mut v, 1.0, 0.5, 1.0);
        assert!(x[2] < 0.5, "crossed the plate: {x:?}");
    }
}

#[test]
fn parcel_slides_down_a_slope_without_sticking() {
    // A 30° slope: half-space with normal (−sin 30°, 0, cos 30°) through the
    // domain centre; solid below it. A parcel on it, pushed into it by
    // gravity each step (en = 0), must slide down, as on a hopper wall.
    let a = 30f64.to_radians();
    let n = [-a.sin(), 0.0, a.cos()];
    let (_, geo) = geo_with(
        1.0,
        20,
        vec![Shape::HalfSpace {
            point: [0.5; 3],
            normal: n,
        }],
    );
    let mut x = [0.7, 0.5, 0.5 + 0.2 * a.tan() + 1e-4];
    let mut v = [0.0; 3];
    let dt = 1e-3;
    let g = 9.81;
    let x0 = x;
    for _ in 0..200 {
        v[2] -= g * dt;
        geo.move_parcel(&mut x, &mut v, dt, 0.0, 1.0);
        assert!(geo.solid_distance(x) > 0.0);
    }
    // Frictionless slide: along the slope s = ½ g sin a t², t = 0.2 s.
    let s = ((x0[0] - x[0]).powi(2) + (x0[2] - x[2]).powi(2)).sqrt();
    let expect = 0.5 * g * a.sin() * 0.2f64.powi(2);
    assert!(
        (s - expect).abs() < 0.05 * expect,
        "slid {s} m, expected {expect} m"
    );
    // It stayed on the slope (within a step's fall).
    assert!(geo.solid_distance(x) < 1e-3, "{}", geo.solid_distance(x));
}

#[test]
fn parcel_inside_a_cylindrical_cavity_stays_inside() {
    let (_, geo) = geo_with(
        1.0,
        10,
        vec![Shape::Complement(Box::new(Shape::Cylinder {
            start: [0.5, 0.5, -1.0],
            end: [0.5, 0.5, 2.0],
            radius: 0.3,
        }))],
    );
    let mut x = [0.5, 0.79, 0.5];
    let mut v = [5.0, 0.0, 0.0];
    for _ in 0..1000 {
        geo.move_parcel(&mut x, &mut v, 1e-2, 1.0, 1.0);
        let r = ((x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2)).sqrt();
        assert!(r < 0.3, "left the cavity: r = {r}");
    }
    // Elastic: speed kept.
    approx::assert_relative_eq!(sdf::norm(v), 5.0, epsilon = 1e-6);
}

#[test]
fn far_parcels_take_the_fast_path_and_agree_with_tracing() {
    let (_, geo) = geo_with(1.0, 10, vec![hopper()]);
    let mut rng = Lcg(4);
    let mut far = 0;
    for _ in 0..2000 {
        let x0 = [
            0.5 + 0.3 * (rng.next() - 0.5),
            0.5 + 0.3 * (rng.next() - 0.5),
            0.6 + 0.3 * rng.next(),
        ];
        let d = rng.dir();
        let v0 = [d[0] * 0.01, d[1] * 0.01, d[2] * 0.01];
        let dt = 1.0;
        if 0.01 * dt < geo.wall_clearance[geo.cell_of(x0)] {
            far += 1;
        }
        let (mut x1, mut v1) = (x0, v0);
        geo.move_parcel(&mut x1, &mut v1, dt, 0.5, 0.9);
        let (mut x2, mut v2) = (x0, v0);
        geo.move_traced(&mut x2, &mut v2, dt, 0.5, 0.9);
        for a in 0..3 {
            assert!((x1[a] - x2[a]).abs() < 1e-12 && (v1[a] - v2[a]).abs() < 1e-12);
        }
    }
    assert!(far > 100, "only {far} parcels far from walls");
}

/// Open volume summed over cells [m³].
fn open_volume(g: &Grid, geo: &Geometry) -> f64 {
    geo.cell_open.iter().sum::<f64>() * g.cell_volume()
}

#[test]
fn open_volume_of_cylinder_and_cone_cavities_matches_the_analytic_volume() {
    // Frustum cavity: radius 1.5 → 4 cm over 6 cm height, tilted, in a
    // 10 cm cube with 20³ cells (h = 5 mm: the cone is 6–16 cells across).
    let (r1, r2, hgt) = (0.015, 0.04, 0.06);
    let axis = [0.2, -0.1, 1.0];
    let l = sdf::norm(axis);
    let u = axis.map(|c| c / l);
    let c0 = [
        0.05 - u[0] * hgt / 2.0,
        0.05 - u[1] * hgt / 2.0,
        0.05 - u[2] * hgt / 2.0,
    ];
    let c1 = [c0[0] + u[0] * hgt, c0[1] + u[1] * hgt, c0[2] + u[2] * hgt];
    let cone = Shape::Frustum {
        start: c0,
        end: c1,
        radius_start: r1,
        radius_end: r2,
    };
    let exact = PI * hgt / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2);
    let g = Grid::new([0.0; 3], [0.1; 3], [20; 3], [false; 3]);
    let geo = Geometry::new(
        &g,
        &[[Boundary::Wall; 2]; 3],
        &[body(Shape::Complement(Box::new(cone)))],
    );
    let err = (open_volume(&g, &geo) - exact) / exact;
    assert!(err.abs() < 2e-3, "cone cavity open volume error {err:e}");
    // Cylinder cavity, radius 3 cm, along y through the whole box.
    let cyl = Shape::Cylinder {
        start: [0.05, -0.01, 0.05],
        end: [0.05, 0.11, 0.05],
        radius: 0.03,
    };
    let exact = PI * 0.03f64.powi(2) * 0.1;
    let geo = Geometry::new(
        &g,
        &[[Boundary::Wall; 2]; 3],
        &[body(Shape::Complement(Box::new(cyl)))],
    );
    let err = (open_volume(&g, &geo) - exact) / exact;
    assert!(
        err.abs() < 2e-3,
        "cylinder cavity open volume error {err:e}"
    );
    // Open area of the y-faces at y = 5 cm: the circle's area.
    let j = 10;
    let area: f64 = (0..20)
        .flat_map(|k| (0..20).map(move |i| (i, k)))
        .map(|(i, k)| geo.face_open[1][g.face(1, i, j, k)])
        .sum::<f64>()
        * g.h[0]
        * g.h[2];
    let exact = PI * 0.03f64.powi(2);
    assert!(((area - exact) / exact).abs() < 2e-3, "{area} vs {exact}");
}

#[test]
fn gate_opens_once_and_recomputes_the_fractions() {
    let g = Grid::new([0.0; 3], [1.0; 3], [4, 4, 4], [false; 3]);
    let gate = SolidBody {
        name: "gate".into(),
        shape: Shape::Box {
            min: [0.0, 0.0, 0.5],
            max: [1.0, 1.0, 0.75],
        },
        remove_at: Some(0.5),
    };
    let mut geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[gate]);
    let c = g.cell(1, 1, 2);
    assert_eq!(geo.cell_open[c], 0.0);
    assert!(geo.wall_clearance[g.cell(1, 1, 0)].is_finite());
    assert_eq!(geo.next_removal(), Some(0.5));
    assert!(!geo.update(&g, 0.49));
    // A parcel above the gate falls onto it.
    let mut x = [0.5, 0.5, 0.9];
    let mut v = [0.0, 0.0, -10.0];
    geo.move_parcel(&mut x, &mut v, 1.0, 0.0, 1.0);
    assert!(x[2] >= 0.75, "{x:?}");
    assert!(geo.update(&g, 0.5));
    assert!(!geo.is_present(0) && !geo.any_present());
    assert_eq!(geo.cell_open[c], 1.0);
    assert_eq!(geo.next_removal(), None);
    assert!(geo.wall_clearance.iter().all(|d| *d == f64::INFINITY));
    assert!(!geo.update(&g, 0.6));
    // Now it falls through.
    let mut v = [0.0, 0.0, -1.0];
    geo.move_parcel(&mut x, &mut v, 0.5, 0.0, 1.0);
    assert!(x[2] < 0.5, "{x:?}");
}

#[test]
fn triangulated_surfaces_are_closed_oriented_and_have_the_right_volume() {
    // The hopper walls (block minus cavity), clipped to the unit box.
    let (_, geo) = geo_with(1.0, 10, vec![hopper()]);
    let region = ([0.0; 3], [1.0; 3]);
    let mut m = geo.triangulate(region, 0.02);
    let before = m.triangles.len();
    let vol = mesh::close_check_and_orient(&mut m).expect("closed");
    assert_eq!(m.triangles.len(), before, "degenerate triangles");
    // Outward already: the check did not flip it.
    assert!(mesh::signed_volume(&m) > 0.0);
    let cavity = PI * 0.4f64.powi(2) * 0.45
        + PI * 0.3 / 3.0 * (0.08f64.powi(2) + 0.08 * 0.4 + 0.4f64.powi(2))
        + PI * 0.08f64.powi(2) * 0.25;
    let exact = 1.0 - cavity;
    assert!(((vol - exact) / exact).abs() < 3e-3, "{vol} vs {exact}");
    // Vertices lie on the clipped surface, to within the 1e-3 edge fraction
    // they are kept away from grid nodes.
    let clip = sdf::Sdf::new(&Shape::Box {
        min: region.0,
        max: region.1,
    });
    for v in &m.vertices {
        let d = geo.solid_distance(*v).max(clip.eval(*v));
        assert!(d.abs() <= 1e-3 * 0.02 * 3f64.sqrt(), "{v:?}: {d}");
    }
}

#[test]
fn mesh_from_triangulation_reproduces_the_distance() {
    let m = sphere_mesh([0.5; 3], 0.3, 0.01);
    let ms = mesh::MeshSdf::new(&m);
    let mut rng = Lcg(5);
    for _ in 0..5000 {
        let x = [rng.next(), rng.next(), rng.next()];
        let exact = sdf::norm(sdf::sub(x, [0.5; 3])) - 0.3;
        let d = ms.exact(x);
        let fast = ms.signed_distance(x);
        assert!(fast.signum() == d.signum() && fast.abs() <= d.abs() + 1e-15);
        // Chord error of a facet on a 30 cm sphere: facet edges are at most
        // the tetrahedron edge √3 h, so the sagitta is ≤ 3 h² / (8 r) = 1.25e-4 m.
        assert!((d - exact).abs() < 1.3e-4, "{x:?}: mesh {d}, exact {exact}");
    }
}

#[test]
fn rotated_box_fractions_are_the_rotated_box_volume() {
    // A 4 × 2 × 2 cm box rotated 30° about z: volume 16 cm³.
    let b =
        Shape::Transformed {
            shape: Box::new(Shape::Box {
                min: [-0.02, -0.01, -0.01],
                max: [0.02, 0.01, 0.01],
            }),
            transform: RigidTransform::translation([0.05; 3]).after(
                &RigidTransform::rotation_about([0.0, 0.0, 1.0], PI / 6.0, [0.0; 3]),
            ),
        };
    let g = Grid::new([0.0; 3], [0.1; 3], [20; 3], [false; 3]);
    let geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[body(b)]);
    let solid = (g.ncells() as f64 - geo.cell_open.iter().sum::<f64>()) * g.cell_volume();
    assert!(((solid - 16e-6) / 16e-6).abs() < 2e-3, "{solid}");
}

fn arb_shape() -> impl Strategy<Value = Shape> {
    let p = || prop::array::uniform3(0.1f64..0.9);
    prop_oneof![
        (p(), p(), 0.02f64..0.3).prop_map(|(s, e, r)| Shape::Cylinder {
            start: s,
            end: e,
            radius: r
        }),
        (p(), p(), 0.0f64..0.3, 0.02f64..0.3).prop_map(|(s, e, a, b)| Shape::Frustum {
            start: s,
            end: e,
            radius_start: a,
            radius_end: b
        }),
        (p(), 0.02f64..0.4).prop_map(|(c, r)| Shape::Sphere {
            center: c,
            radius: r
        }),
        (p(), prop::array::uniform3(-1.0f64..1.0)).prop_map(|(c, n)| Shape::HalfSpace {
            point: c,
            normal: if sdf::norm(n) > 1e-3 {
                n
            } else {
                [0.0, 0.0, 1.0]
            }
        }),
        (p(), p(), prop::array::uniform3(-1.0f64..1.0), -3.0f64..3.0).prop_map(
            |(a, b, axis, ang)| Shape::Transformed {
                shape: Box::new(Shape::Box {
                    min: [
                        a[0].min(b[0]) - 0.5,
                        a[1].min(b[1]) - 0.5,
                        a[2].min(b[2]) - 0.5
                    ],
                    max: [
                        a[0].max(b[0]) - 0.45,
                        a[1].max(b[1]) - 0.45,
                        a[2].max(b[2]) - 0.45
                    ],
                }),
                transform: RigidTransform::translation([0.5; 3]).after(
                    &RigidTransform::rotation_about(
                        if sdf::norm(axis) > 1e-3 {
                            axis
                        } else {
                            [1.0, 0.0, 0.0]
                        },
                        ang,
                        [0.0; 3]
                    )
                ),
            }
        ),
        (p(), p(), 0.05f64..0.3, 0.05f64..0.4).prop_map(|(s, e, a, b)| {
            Shape::Complement(Box::new(Shape::Frustum {
                start: s,
                end: e,
                radius_start: a,
                radius_end: b,
            }))
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// Random parcels with random velocities and steps never end inside a
    /// random primitive.
    #[test]
    fn random_parcels_never_end_inside_a_random_primitive(
        shape in arb_shape(),
        start in prop::array::uniform3(0.0f64..1.0),
        vel in prop::array::uniform3(-1.0f64..1.0),
        log_speed in -3.0f64..6.0,
        log_dt in -4.0f64..0.0,
        en in 0.0f64..1.0,
        et in 0.0f64..1.0,
    ) {
        let (s, e) = match &shape {
            Shape::Cylinder { start, end, .. } | Shape::Frustum { start, end, .. } => (*start, *end),
            Shape::Complement(b) => match b.as_ref() {
                Shape::Frustum { start, end, .. } => (*start, *end),
                _ => ([0.0; 3], [1.0; 3]),
            },
            _ => ([0.0; 3], [1.0; 3]),
        };
        prop_assume!(sdf::norm(sdf::sub(e, s)) > 1e-3);
        let (_, geo) = geo_with(1.0, 8, vec![shape]);
        prop_assume!(geo.is_open(start));
        let l = sdf::norm(vel);
        prop_assume!(l > 1e-6);
        let speed = 10f64.powf(log_speed);
        let mut v = vel.map(|c| c / l * speed);
        let mut x = start;
        let dt = 10f64.powf(log_dt);
        for _ in 0..4 {
            geo.move_parcel(&mut x, &mut v, dt, en, et);
            prop_assert!(geo.solid_distance(x) > 0.0, "inside at {:?}: {}", x, geo.solid_distance(x));
            prop_assert!((0..3).all(|a| x[a] >= 0.0 && x[a] <= 1.0), "{:?}", x);
        }
    }
}

#[test]
fn local_gate_update_equals_a_fresh_computation() {
    let g = Grid::new([0.0; 3], [1.0; 3], [12, 12, 12], [false; 3]);
    let walls = body(hopper());
    let gate = SolidBody {
        name: "gate".into(),
        shape: Shape::Cylinder {
            start: [0.5, 0.5, 0.2],
            end: [0.5, 0.5, 0.3],
            radius: 0.1,
        },
        remove_at: Some(1.0),
    };
    let mut geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[walls.clone(), gate]);
    let before = geo.cell_open.clone();
    assert!(geo.update(&g, 2.0));
    let fresh = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[walls]);
    assert_eq!(geo.cell_open, fresh.cell_open);
    assert_eq!(geo.face_open, fresh.face_open);
    assert_ne!(geo.cell_open, before);
    for (a, b) in geo.wall_clearance.iter().zip(&fresh.wall_clearance) {
        assert!(a <= b, "clearance {a} above the fresh {b}");
    }
}

#[test]
fn nearest_wall_within_a_radius() {
    let (_, geo) = geo_with(
        1.0,
        10,
        vec![Shape::Sphere {
            center: [0.5; 3],
            radius: 0.2,
        }],
    );
    // Next to the sphere: its distance and the radial normal.
    let (d, n) = geo.wall_nearby([0.75, 0.5, 0.5], 0.1).unwrap();
    approx::assert_relative_eq!(d, 0.05, epsilon = 1e-12);
    approx::assert_relative_eq!(n[0], 1.0, epsilon = 1e-6);
    // Next to the floor of the domain.
    let (d, n) = geo.wall_nearby([0.1, 0.1, 0.02], 0.05).unwrap();
    approx::assert_relative_eq!(d, 0.02, epsilon = 1e-12);
    assert_eq!(n, [0.0, 0.0, 1.0]);
    // Nothing that close.
    assert!(geo.wall_nearby([0.1, 0.1, 0.5], 0.05).is_none());
}

/// A cavity carved as two cylinders of the same radius standing on each
/// other: their common face (a *seam*, z = 0.5, on a grid plane) is open
/// space, though the union's conservative distance is 0 there. Reference:
/// the cavity is one cylinder of radius 0.3 from z = 0.1 to 0.9, so every
/// cell and face inside it is fully open, and a parcel falling straight
/// down the axis must pass the seam without a bounce.
#[test]
fn a_seam_between_carved_shapes_is_neither_a_wall_nor_a_partly_solid_cell() {
    let c = |z: f64| [0.5, 0.5, z];
    let cavity = Shape::Difference {
        base: Box::new(Shape::Box {
            min: [0.0; 3],
            max: [1.0; 3],
        }),
        minus: vec![
            Shape::Cylinder {
                start: c(0.1),
                end: c(0.5),
                radius: 0.3,
            },
            Shape::Cylinder {
                start: c(0.5),
                end: c(0.9),
                radius: 0.3,
            },
        ],
    };
    let (g, geo) = geo_with(1.0, 8, vec![cavity]);
    assert!(
        geo.solid_distance(c(0.5)) <= 0.0,
        "the seam this test is about"
    );
    // Cells (3..5, 3..5, 3..5) straddle or touch the seam well inside the
    // cavity: fully open, and so are the faces on the seam plane.
    for k in 3..5 {
        for j in 3..5 {
            for i in 3..5 {
                assert_eq!(geo.cell_open[g.cell(i, j, k)], 1.0, "cell {i} {j} {k}");
                assert_eq!(geo.face_open[2][g.face(2, i, j, 4)], 1.0, "face {i} {j}");
            }
        }
    }
    // Straight down the axis, and slightly off vertical: no bounce at the
    // seam, the parcel reaches the cavity floor region below it.
    for v0 in [[0.0, 0.0, -1.0], [1e-3, 0.0, -1.0], [0.05, -0.02, -1.0]] {
        let mut x = c(0.8);
        let mut v = v0;
        for _ in 0..50 {
            geo.move_parcel(&mut x, &mut v, 0.01, 0.3, 0.9);
            assert!(geo.is_open(x), "{x:?}");
        }
        assert!(x[2] > 0.1 && x[2] < 0.31, "stopped at {x:?} (v0 {v0:?})");
        assert!(v[2] < -0.99 * (-v0[2]), "slowed at the seam: {v:?}");
    }
}

/// A solid block whose top is flush with a grid plane (z = 0.5, like a gate
/// plug's top): the faces on that plane above the block would come out half
/// open by the leaf rule; no fluid can enter the block's closed cells through
/// them, so they are closed. Faces on the same plane beside the block stay
/// open.
#[test]
fn a_face_flush_with_a_solid_top_is_closed() {
    let block = Shape::Box {
        min: [0.25, 0.25, 0.0],
        max: [0.75, 0.75, 0.5],
    };
    let (g, geo) = geo_with(1.0, 4, vec![block]);
    for j in 0..4 {
        for i in 0..4 {
            let inside = (1..3).contains(&i) && (1..3).contains(&j);
            assert_eq!(
                geo.cell_open[g.cell(i, j, 1)],
                if inside { 0.0 } else { 1.0 }
            );
            let want = if inside { 0.0 } else { 1.0 };
            assert_eq!(geo.face_open[2][g.face(2, i, j, 2)], want, "face {i} {j}");
        }
    }
}
