//! Measures the geometry's costs and accuracy (release build):
//!
//! `cargo run --release --example geometry_bench`
//!
//! * open-volume error of a cone-frustum cavity against the analytic volume
//!   at several grid resolutions;
//! * cost of one signed-distance query on STL meshes of several sizes;
//! * cost of one `move_parcel` far from the walls (fast path) and near them
//!   (sphere tracing), in the hopper of docs/case-format.md.
//!
//! Single-threaded timings of the calls themselves.

use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Instant;

use cpfd::geometry::mesh::{close_check_and_orient, MeshSdf};
use cpfd::geometry::sdf::Sdf;
use cpfd::geometry::{triangulate, Geometry};
use cpfd::grid::Grid;
use cpfd::scene::{Boundary, Shape, SolidBody};

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn body(shape: Shape) -> SolidBody {
    SolidBody {
        name: "s".into(),
        shape,
        remove_at: None,
    }
}

fn cone_volume_errors() {
    println!("## Open volume of a frustum cavity (r 1.5 → 4 cm, 6 cm high, axis tilted 13°) in a 10 cm cube");
    println!("| cells | h [mm] | cone diameter / h | relative error | set-up [s] |");
    println!("|---|---|---|---|---|");
    let (r1, r2, hgt) = (0.015, 0.04, 0.06);
    let axis = [0.2f64, -0.1, 1.0];
    let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let u = axis.map(|c| c / l);
    let c0 = [0, 1, 2].map(|a| 0.05 - u[a] * hgt / 2.0);
    let c1 = [0, 1, 2].map(|a| c0[a] + u[a] * hgt);
    let cone = Shape::Complement(Box::new(Shape::Frustum {
        start: c0,
        end: c1,
        radius_start: r1,
        radius_end: r2,
    }));
    let exact = PI * hgt / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2);
    for n in [10, 20, 40, 80] {
        let g = Grid::new([0.0; 3], [0.1; 3], [n; 3], [false; 3]);
        let t = Instant::now();
        let geo = Geometry::new(&g, &[[Boundary::Wall; 2]; 3], &[body(cone.clone())]);
        let dt = t.elapsed().as_secs_f64();
        let v = geo.cell_open.iter().sum::<f64>() * g.cell_volume();
        println!(
            "| {n}³ | {:.2} | {:.0}–{:.0} | {:+.2e} | {dt:.3} |",
            100.0 / n as f64,
            2.0 * r1 / g.h[0],
            2.0 * r2 / g.h[0],
            (v - exact) / exact
        );
    }
}

fn mesh_query_cost() {
    println!("\n## Signed distance to an STL mesh (sphere r = 0.3 m), per call");
    println!("| triangles | near the surface (\\|d\\| < 1 cm) [ns] | anywhere in the 1 m box [ns] | anywhere, exact nearest-triangle query [ns] | max error of the exact query vs the sphere [m] |");
    println!("|---|---|---|---|---|");
    let c = [0.5; 3];
    let exact = Sdf::new(&Shape::Sphere {
        center: c,
        radius: 0.3,
    });
    for spacing in [0.04, 0.02, 0.01, 0.005] {
        let mut m = triangulate::triangulate(&|x| exact.eval(x), ([0.1; 3], [0.9; 3]), spacing);
        close_check_and_orient(&mut m).unwrap();
        let ms = MeshSdf::new(&m);
        let mut rng = Lcg(1);
        let near: Vec<[f64; 3]> = (0..200_000)
            .map(|_| {
                let z = 2.0 * rng.next() - 1.0;
                let th = 2.0 * PI * rng.next();
                let r = (1.0 - z * z).sqrt();
                let rad = 0.3 + 0.02 * (rng.next() - 0.5);
                [
                    c[0] + rad * r * th.cos(),
                    c[1] + rad * r * th.sin(),
                    c[2] + rad * z,
                ]
            })
            .collect();
        let any: Vec<[f64; 3]> = (0..200_000)
            .map(|_| [rng.next(), rng.next(), rng.next()])
            .collect();
        let time = |pts: &[[f64; 3]], f: &dyn Fn([f64; 3]) -> f64| {
            let t = Instant::now();
            let mut s = 0.0;
            for p in pts {
                s += f(*p);
            }
            black_box(s);
            t.elapsed().as_secs_f64() / pts.len() as f64 * 1e9
        };
        let tn = time(&near, &|p| ms.signed_distance(p));
        let ta = time(&any, &|p| ms.signed_distance(p));
        let te = time(&any[..20_000], &|p| ms.exact(p));
        let err = near
            .iter()
            .chain(&any)
            .map(|p| (ms.exact(*p) - exact.eval(*p)).abs())
            .fold(0.0, f64::max);
        println!(
            "| {} | {tn:.0} | {ta:.0} | {te:.0} | {err:.1e} |",
            m.triangles.len()
        );
    }
}

fn move_parcel_cost() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/case-format.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let rest = &doc[doc
        .find("## A conical hopper with a discharge tube and an orifice gate")
        .unwrap()..];
    let a = rest.find("```toml\n").unwrap() + 8;
    let b = a + rest[a..].find("```").unwrap();
    let scene = cpfd::case::parse_case(&rest[a..b], "hopper.toml").unwrap();
    let (grid, geo) = Geometry::for_scene(&scene);
    println!(
        "\n## move_parcel in the documented hopper ({} cells of {:.0} mm), per call",
        grid.ncells(),
        grid.h[0] * 1e3
    );
    println!("| parcels | step |v| Δt | fraction traced | cost [ns] |");
    println!("|---|---|---|---|");
    let mut rng = Lcg(3);
    // Parcels in the cylinder at 30 cm, 1 cm/s·… steps.
    let mut run = |label: &str, r_max: f64, r_min: f64, z: f64, reach: f64| {
        let mut xs = Vec::new();
        while xs.len() < 100_000 {
            let r = r_min + (r_max - r_min) * rng.next();
            let th = 2.0 * PI * rng.next();
            let x = [r * th.cos(), r * th.sin(), z + 0.02 * (rng.next() - 0.5)];
            if geo.is_open(x) {
                xs.push(x);
            }
        }
        let vs: Vec<[f64; 3]> = (0..xs.len())
            .map(|_| {
                let v = [rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5];
                let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                v.map(|c| c / l * reach / 1e-3)
            })
            .collect();
        let traced = xs
            .iter()
            .zip(&vs)
            .filter(|(x, v)| {
                let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() * 1e-3;
                let c = grid.locate(**x);
                s >= geo.wall_clearance[grid.cell(c[0], c[1], c[2])]
            })
            .count();
        let t = Instant::now();
        for (x0, v0) in xs.iter().zip(&vs) {
            let (mut x, mut v) = (*x0, *v0);
            black_box(geo.move_parcel(&mut x, &mut v, 1e-3, 0.3, 0.9));
            black_box(x);
        }
        let ns = t.elapsed().as_secs_f64() / xs.len() as f64 * 1e9;
        println!(
            "| {label} | {:.1} mm | {:.2} | {ns:.0} |",
            reach * 1e3,
            traced as f64 / xs.len() as f64
        );
    };
    run(
        "axis region of the cylinder (r < 2 cm)",
        0.02,
        0.0,
        0.3,
        1e-3,
    );
    run(
        "against the cylinder wall (4.95 < r < 5 cm)",
        0.05,
        0.0495,
        0.3,
        1e-3,
    );
    run("in the cone near its wall", 0.028, 0.02, 0.15, 1e-3);
}

fn main() {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .ok();
    cone_volume_errors();
    mesh_query_cost();
    move_parcel_cost();
}
