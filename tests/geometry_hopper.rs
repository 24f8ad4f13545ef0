//! The hopper of docs/case-format.md ("A conical hopper with a discharge
//! tube and an orifice gate") as the geometry sees it: the open volume is
//! the analytic volume of the cavity, the gate closes the tube until its
//! time, and fast parcels fired at the cone, the tube and the gate never end
//! inside a wall.

use std::f64::consts::PI;
use std::path::Path;

use cpfd::geometry::{Geometry, WallOutcome};

fn docs_hopper() -> cpfd::scene::Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/case-format.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let start = doc
        .find("## A conical hopper with a discharge tube and an orifice gate")
        .expect("hopper section");
    let rest = &doc[start..];
    let a = rest.find("```toml\n").unwrap() + "```toml\n".len();
    let b = a + rest[a..].find("```").unwrap();
    cpfd::case::parse_case(&rest[a..b], "hopper_example.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// Open volume of the documented hopper [m³]: collecting volume, tube, cone,
/// cylinder (all inside the domain).
fn analytic_open_volume(gate: bool) -> f64 {
    let bin = 0.12 * 0.12 * 0.08;
    let tube = PI * 0.005f64.powi(2) * 0.03;
    let (r1, r2, h) = (0.005, 0.05, 0.078);
    let cone = PI * h / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2);
    let cyl = PI * 0.05f64.powi(2) * (0.40 - 0.188);
    let plug = if gate {
        PI * 0.005f64.powi(2) * 0.01
    } else {
        0.0
    };
    bin + tube + cone + cyl - plug
}

#[test]
fn open_volume_gate_and_parcels_of_the_documented_hopper() {
    let scene = docs_hopper();
    let t0 = std::time::Instant::now();
    let (grid, mut geo) = Geometry::for_scene(&scene);
    let setup = t0.elapsed().as_secs_f64();
    let open = |geo: &Geometry| geo.cell_open.iter().sum::<f64>() * grid.cell_volume();
    // 24 × 24 × 80 cells of 5 mm: the tube is two cells across.
    let err0 = (open(&geo) - analytic_open_volume(true)) / analytic_open_volume(true);
    assert!(err0.abs() < 1e-3, "open volume error {err0:e}");
    // The tube is closed where the gate is, above and below open.
    let cell = |z: f64| grid.cell(11, 11, (z / grid.h[2]) as usize);
    assert_eq!(geo.cell_open[cell(0.1025)], 0.0);
    let below = geo.cell_open[cell(0.0925)];
    assert!(below > 0.0, "{below}");
    // Fast parcels from the fill region aimed down and around.
    let mut s = 7u64;
    let mut rnd = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let fire = |geo: &Geometry, rnd: &mut dyn FnMut() -> f64| {
        let mut below_gate = 0;
        for _ in 0..3000 {
            let mut x = [
                0.08 * (rnd() - 0.5),
                0.08 * (rnd() - 0.5),
                0.12 + 0.1 * rnd(),
            ];
            if !geo.is_open(x) {
                continue;
            }
            let speed = [0.5, 50.0, 1e6][(rnd() * 3.0) as usize % 3];
            let mut v = [
                speed * 0.3 * (rnd() - 0.5),
                speed * 0.3 * (rnd() - 0.5),
                -speed,
            ];
            for _ in 0..20 {
                if geo.move_parcel(&mut x, &mut v, 1e-2, 0.3, 0.9) == WallOutcome::Exited {
                    // Left through the pressure outlet at the top.
                    assert!(x[2] >= 0.4 - 1e-12, "{x:?}");
                    break;
                }
                assert!(geo.solid_distance(x) > 0.0, "inside a wall at {x:?}");
                assert!(geo.is_open(x), "outside the domain at {x:?}");
                v[2] -= speed;
            }
            if x[2] < 0.1 {
                below_gate += 1;
            }
        }
        below_gate
    };
    assert_eq!(fire(&geo, &mut rnd), 0, "parcels passed the closed gate");
    // The gate opens at 0.5 s.
    assert!(!geo.update(&grid, 0.25));
    let t1 = std::time::Instant::now();
    assert!(geo.update(&grid, 0.5));
    let regate = t1.elapsed().as_secs_f64();
    let err = (open(&geo) - analytic_open_volume(false)) / analytic_open_volume(false);
    assert!(err.abs() < 1e-3, "open volume error after the gate {err:e}");
    assert!(geo.cell_open[cell(0.1025)] > 0.0);
    assert!(fire(&geo, &mut rnd) > 0, "nothing passed the open orifice");
    eprintln!(
        "hopper: {} cells, geometry set-up {setup:.3} s, gate update {regate:.3} s, open volume error {err0:.2e} (gate closed), {err:.2e} (open)",
        grid.ncells()
    );
}
