//! Property-based stability (issue 7): random valid small scenes — grid
//! size and aspect, particle size and density, fluid on or off (liquid or
//! gas), particle stress on or off, parcels at random points, on cell faces,
//! edges and grid nodes or on the domain's corners, random fill velocity,
//! `time.max_dt` from 0.1 ms to 1 s — each run for 30 steps, must keep the
//! invariants of `verify_extremes.rs`: every parcel and grid value finite, no
//! parcel lost, the solids mass equal to the injected mass to 1e-12, no
//! parcel in a wall, and every step within the solver's own limits (Δt ≤
//! `time.max_dt`; parcel CFL of the step's start velocities ≤
//! `time.cfl_parcel`).
//!
//! Reference: the conservation and wall-containment properties of the
//! scheme (method.md §4: parcels carry fixed solids volume; the wall
//! treatment returns a parcel into the open domain; the implicit drag and
//! stress updates are unconditionally stable).
//!
//! Cost: 64 cases of at most 6 × 6 × 6 cells and 900 parcels (release mode:
//! a few seconds).

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::Simulation;
use proptest::prelude::*;

#[derive(Debug, Clone)]
struct Case {
    cells: [usize; 3],
    cell_size: [f64; 3],
    diameter: f64,
    density: f64,
    fluid: Option<(f64, f64)>,
    stress: bool,
    theta: f64,
    /// 0 random, 1 lattice, 2 moved onto grid nodes/faces/edges, 3 onto the domain corners.
    placement: u8,
    velocity: [f64; 3],
    max_dt: f64,
    ppc: f64,
}

prop_compose! {
    fn case()(
        cells in [1usize..=6, 1usize..=6, 1usize..=6],
        cell_size in [1e-3f64..2e-2, 1e-3f64..2e-2, 1e-3f64..2e-2],
        // 2 µm – 5 mm, log-uniform.
        diameter in (-5.7f64..-2.3).prop_map(|e| 10f64.powf(e)),
        density in 500.0f64..12000.0,
        // None, water, air, the water–glycerol of the Davis experiment.
        fluid in prop_oneof![
            Just(None),
            Just(Some((998.0, 1e-3))),
            Just(Some((1.2, 1.8e-5))),
            Just(Some((992.0, 0.0667))),
        ],
        stress in any::<bool>(),
        theta in 0.001f64..0.55,
        placement in 0u8..4,
        velocity in [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0],
        // 0.1 ms – 1 s, log-uniform.
        max_dt in (-4.0f64..0.0).prop_map(|e| 10f64.powf(e)),
        ppc in 1.0f64..8.0,
    ) -> Case {
        Case { cells, cell_size, diameter, density, fluid, stress, theta, placement, velocity, max_dt, ppc }
    }
}

fn build(c: &Case) -> Simulation {
    let l = [0, 1, 2].map(|a| c.cell_size[a] * c.cells[a] as f64);
    let fluid = c.fluid.map(|(rho, mu)| liquid(rho, mu));
    let mut s = base_scene(l, c.cells, fluid);
    s.species = vec![species("s", c.density, c.diameter)];
    if c.stress {
        s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    }
    let mut f = column_fill(
        l[0],
        l[2],
        c.theta,
        if c.placement == 1 {
            Placement::Lattice
        } else {
            Placement::Random
        },
        c.ppc,
    );
    f.region = Region::Box {
        min: [0.0; 3],
        max: [l[0], l[1], 0.5 * l[2]],
    };
    f.velocity = c.velocity;
    s.fills = vec![f];
    s.time.max_dt = c.max_dt;
    let mut sim = Simulation::new(&s).expect("a valid scene");
    if c.placement >= 2 {
        let n = c.cells;
        let targets: Vec<Vec3> = if c.placement == 2 {
            // Every half-cell node of the lower half: faces, edges, nodes, centres.
            let mut t = Vec::new();
            for k in 0..=n[2] {
                for j in 0..=2 * n[1] {
                    for i in 0..=2 * n[0] {
                        t.push([
                            0.5 * c.cell_size[0] * i as f64,
                            0.5 * c.cell_size[1] * j as f64,
                            0.5 * c.cell_size[2] * k as f64,
                        ]);
                    }
                }
            }
            t
        } else {
            (0..8)
                .map(|c8| [0, 1, 2].map(|a| if c8 >> a & 1 == 1 { l[a] } else { 0.0 }))
                .collect()
        };
        for i in 0..sim.parcels.len() {
            sim.parcels.pos[i] = targets[i % targets.len()];
        }
        sim.map_to_grid();
        sim.choose_dt();
    }
    sim
}

fn invariants(sim: &Simulation) -> Result<(), TestCaseError> {
    let p = &sim.parcels;
    prop_assert!(p.pos.iter().chain(&p.vel).flatten().all(|v| v.is_finite()));
    prop_assert!(sim.theta_p.iter().chain(&sim.tau).all(|v| v.is_finite()));
    if let Some(f) = &sim.fluid {
        prop_assert!(f.p.iter().all(|v| v.is_finite()));
        prop_assert!(f.u.iter().flatten().all(|v| v.is_finite()));
    }
    let b = sim.balance;
    prop_assert_eq!(b.parcels_lost, 0);
    prop_assert_eq!(b.parcels_injected, p.len() as u64 + b.parcels_exited);
    let err = (b.mass_injected - sim.solids_mass() - b.mass_exited).abs();
    prop_assert!(err <= 1e-12 * b.mass_injected, "mass off by {:e} kg", err);
    for i in 0..p.len() {
        prop_assert!(
            sim.geo.is_open(p.pos[i]),
            "parcel in a wall at {:?}",
            p.pos[i]
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_small_cases_keep_the_invariants(c in case()) {
        let mut sim = build(&c);
        invariants(&sim)?;
        prop_assert!(sim.parcels.len() > 0);
        let h = sim.grid.h;
        sim.scene.time.end = 1e9;
        for _ in 0..30 {
            let dt = sim.dt;
            prop_assert!(dt > 0.0 && dt <= c.max_dt);
            let cfl = sim
                .parcels
                .vel
                .iter()
                .map(|v| (0..3).map(|a| v[a].abs() * dt / h[a]).fold(0.0, f64::max))
                .fold(0.0, f64::max);
            prop_assert!(cfl <= sim.scene.time.cfl_parcel * (1.0 + 1e-9), "parcel CFL {}", cfl);
            sim.step().map_err(|e| TestCaseError::fail(e.to_string()))?;
            invariants(&sim)?;
        }
    }

    /// The same random cases: no parcel moves more than one cell along any
    /// axis in a step (the bound of `verify_extremes.rs`' requested-Δt test;
    /// the closed boxes keep every parcel, so the arrays stay aligned).
    /// Reference: `Simulation::step` shortens a step whose own forces, or
    /// the fluid's answer to them, would move a parcel more than 0.9 of a
    /// cell. Before that check (2026-12-17) fine particles (5–8 µm, θ
    /// 0.3–0.4, with the stress) in a liquid at max_dt 1 s moved 1.1–3.6
    /// cells in a step, and a 9 µm bead lighter than its liquid 6 cells
    /// (2026-12-20, a check after the fluid step only where the forces
    /// alone came within a quarter of a cell).
    #[test]
    fn random_small_cases_move_no_parcel_more_than_a_cell(c in case()) {
        let mut sim = build(&c);
        let h = sim.grid.h;
        sim.scene.time.end = 1e9;
        for _ in 0..30 {
            let before = sim.parcels.pos.clone();
            sim.step().map_err(|e| TestCaseError::fail(e.to_string()))?;
            let cells = before
                .iter()
                .zip(sim.parcels.pos.iter())
                .map(|(x0, x1)| (0..3).map(|a| (x1[a] - x0[a]).abs() / h[a]).fold(0.0, f64::max))
                .fold(0.0, f64::max);
            prop_assert!(cells <= 1.0, "a parcel moved {} cells in a step", cells);
        }
    }
}
