//! Verification 3: a packed bed at rest on the floor of a closed box of liquid.
//!
//! References (targets.md, "Standard verification problems"): the fluid
//! pressure stays hydrostatic in the *fluid* density; the particle normal
//! stress carries the buoyant weight of the bed, `σ_base = Σ mp (1 − ρf/ρp) g / A`.

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::Simulation;

#[test]
#[ignore = "KNOWN FAILURE (issue 2 open): the bed over-compacts (θp > 1 locally) and blows up at t ≈ 0.12 s; the stress limiter measured against the local mean solids velocity does not stop collective compaction"]
fn packed_bed_stays_put_and_stress_carries_buoyant_weight() {
    let (rho_f, mu, rho_p, d) = (998.0, 1.0e-3, 2500.0, 500e-6);
    let (lx, lz, nz) = (0.02, 0.06, 24);
    let mut s = base_scene([lx, lx, lz], [2, 2, nz], Some(liquid(rho_f, mu)));
    s.species = vec![species("glass", rho_p, d)];
    // Harris–Crighton constants in the range OpenFOAM's MPPIC tutorials use (targets.md).
    s.stress = Some(StressSpec {
        ps: 10.0,
        beta: 3.0,
        theta_cp: 0.6,
        epsilon: 1e-7,
        restitution: 0.5,
    });
    s.fills = vec![Fill {
        species: 0,
        region: Region::Box {
            min: [0.0; 3],
            max: [lx, lx, 0.025],
        },
        volume_fraction: 0.57,
        velocity: [0.0; 3],
        placement: Placement::Lattice,
        parcels: ParcelCount::PerCell(16.0),
        tag: 0,
    }];
    s.time.max_dt = 1e-3;
    let mut sim = Simulation::new(&s).unwrap();
    // Let the bed find its equilibrium, then watch it.
    run_until(&mut sim, 1.0, |_| {});
    let z0: Vec<f64> = sim.parcels.pos.iter().map(|x| x[2]).collect();
    let mut vmax: f64 = 0.0;
    run_until(&mut sim, 2.0, |sim| {
        for v in &sim.parcels.vel {
            vmax = vmax.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
        }
    });
    let drift = sim
        .parcels
        .pos
        .iter()
        .zip(&z0)
        .map(|(x, z)| (x[2] - z).abs())
        .fold(0.0, f64::max);
    // Fluid pressure: hydrostatic in ρf between the lowest and highest cells.
    let g = &sim.grid;
    let p = &sim.fluid.as_ref().unwrap().p;
    let (c0, c1) = (g.cell(0, 0, 0), g.cell(0, 0, nz - 1));
    let dz = (nz - 1) as f64 * g.h[2];
    let dp = p[c0] - p[c1];
    let hydro = rho_f * G * dz;
    // Particle stress at the floor: linear extrapolation from the two lowest cells.
    let tau = &sim.tau;
    let mut base = 0.0;
    for j in 0..2 {
        for i in 0..2 {
            let (a, b) = (tau[g.cell(i, j, 0)], tau[g.cell(i, j, 1)]);
            base += (1.5 * a - 0.5 * b) / 4.0;
        }
    }
    let weight = sim.solids_mass() * (1.0 - rho_f / rho_p) * G / (lx * lx);
    eprintln!(
        "pressure drop {dp:.3} Pa vs ρf g Δz {hydro:.3} Pa ({:+.3} %); base stress {base:.2} Pa vs buoyant weight {weight:.2} Pa ({:+.2} %); max speed {vmax:.2e} m/s; max drift {drift:.2e} m",
        100.0 * (dp - hydro) / hydro,
        100.0 * (base - weight) / weight
    );
    assert!(
        (dp - hydro).abs() / hydro < 0.01,
        "fluid pressure not hydrostatic"
    );
    assert!(
        (base - weight).abs() / weight < 0.05,
        "bed stress does not carry the buoyant weight"
    );
    // At rest: no parcel faster than 1 mm/s (0.3 % of the 0.35 m/s it would
    // reach falling 6 mm freely), and none drifts more than a tenth of its diameter.
    assert!(vmax < 1e-3, "bed jitters: max parcel speed {vmax:e} m/s");
    assert!(drift < 0.1 * d, "bed drifts: {drift:e} m");
    assert_mass_balance(&sim);
}
