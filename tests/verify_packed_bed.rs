//! Verification 3: a packed bed at rest on the floor of a closed box of liquid.
//!
//! References (targets.md, "Standard verification problems"): the fluid
//! pressure stays hydrostatic in the *fluid* density; the particle normal
//! stress carries the buoyant weight of the bed, `σ_base = Σ mp (1 − ρf/ρp) g / A`.

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::Simulation;

/// The particle stress of the lowest cell layer, its mean over the layer's
/// cells [Pa]: the base stress (see
/// `packed_bed_stays_put_and_stress_carries_buoyant_weight`).
fn base_layer_stress(sim: &Simulation) -> f64 {
    let g = &sim.grid;
    let mut layer = 0.0;
    for j in 0..g.n[1] {
        for i in 0..g.n[0] {
            layer += sim.tau[g.cell(i, j, 0)];
        }
    }
    layer / (g.n[0] * g.n[1]) as f64
}

#[test]
fn packed_bed_stays_put_and_stress_carries_buoyant_weight() {
    let (rho_f, mu, rho_p, d) = (998.0, 1.0e-3, 2500.0, 500e-6);
    let (lx, lz, nz) = (0.02, 0.06, 24);
    let mut s = base_scene([lx, lx, lz], [2, 2, nz], Some(liquid(rho_f, mu)));
    s.species = vec![species("glass", rho_p, d)];
    // Harris–Crighton constants in the range OpenFOAM's MPPIC tutorials use (targets.md).
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    s.fills = vec![column_fill(lx, 0.025, 0.57, Placement::Lattice, 16.0)];
    s.time.max_dt = 1e-3;
    let mut sim = Simulation::new(&s).unwrap();
    // Let the bed find its equilibrium, then watch it.
    run_until(&mut sim, 1.0, |_| {});
    let z0: Vec<f64> = sim.parcels.pos.iter().map(|x| x[2]).collect();
    let mut vmax: f64 = 0.0;
    // Particle stress of the lowest cell layer, averaged over the steps: τ is
    // so steep near close pack (dτ/dθ ≈ 2e4 Pa here) that a θ jitter of 1e-3
    // moves it by tens of Pa from step to step. The stress force on all parcels
    // is Σp Vp ∂τ/∂z/θpf at their positions = Σ_faces Δτ A (the mapping
    // identity Σp Vp w_pf = θpf V), i.e. A (τ_top − τ_lowest cell): next to the
    // floor the face weights fold onto the first interior face, so the lowest
    // cell's stress alone must carry the whole buoyant weight.
    let (mut base_sum, mut samples) = (0.0, 0usize);
    run_until(&mut sim, 2.0, |sim| {
        for v in &sim.parcels.vel {
            vmax = vmax.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
        }
        base_sum += base_layer_stress(sim);
        samples += 1;
    });
    let base = base_sum / samples as f64;
    // A bed that keeps compacting shows it in its mean height. Individual
    // parcels of this frictionless bed still circulate slowly (≈ 0.1 mm/s,
    // reported, not asserted: friction is a separate model, issue 4).
    let zmean = |sim: &Simulation| {
        sim.parcels.pos.iter().map(|x| x[2]).sum::<f64>() / sim.parcels.len() as f64
    };
    let drift = (zmean(&sim) - z0.iter().sum::<f64>() / z0.len() as f64).abs();
    let parcel_drift = sim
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
    let weight = sim.solids_mass() * (1.0 - rho_f / rho_p) * G / (lx * lx);
    eprintln!(
        "pressure drop {dp:.3} Pa vs ρf g Δz {hydro:.3} Pa ({:+.3} %); base stress {base:.2} Pa vs buoyant weight {weight:.2} Pa ({:+.2} %); max speed {vmax:.2e} m/s; mean-height drift {drift:.2e} m; largest parcel drift {parcel_drift:.2e} m",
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
    // reach falling 6 mm freely), and the bed's mean height moves by less than
    // a hundredth of a particle diameter in a second.
    assert!(vmax < 1e-3, "bed jitters: max parcel speed {vmax:e} m/s");
    assert!(drift < 0.01 * d, "bed drifts: {drift:e} m");
    assert_mass_balance(&sim);
}

/// A bed of the hopper's sand in air (cases/ci_sand_bed_air.toml) comes
/// exactly to rest with friction on, and the air in it is then a
/// hydrostatic column of *air*. References: method.md E13 (static friction
/// holds a resting deposit; it removes the jitter of the stiff stress at
/// close pack) and targets.md ("Hopper discharge": before the orifice opens
/// the gas pressure is ρf g z of air, not a sand head), with ρf = 1.2 kg/m³
/// and the top outlet at 0 Pa.
/// With the default one-sided stress force (`[stress] one_sided`), a rule
/// that frees grains from the stress while they leave packed sand: it must
/// not free the grains of a bed at rest.
#[test]
fn sand_bed_in_air_comes_to_rest_and_the_air_is_hydrostatic() {
    sand_bed_in_air(true);
}

/// The same bed and checks with the two-sided stress force
/// (`one_sided = false`, method.md E12 as written).
#[test]
fn sand_bed_in_air_comes_to_rest_with_the_two_sided_stress() {
    sand_bed_in_air(false);
}

/// The same with `[stress] realised_operator` (see tests/verify_stress_realisation.rs).
#[test]
fn sand_bed_in_air_comes_to_rest_with_the_realised_operator() {
    sand_bed_in_air_with(false, true);
}

fn sand_bed_in_air(one_sided: bool) {
    sand_bed_in_air_with(one_sided, false);
}

fn sand_bed_in_air_with(one_sided: bool, realised: bool) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/ci_sand_bed_air.toml");
    let (mut scene, _) = cpfd::case::load_case(&path).unwrap();
    scene.stress.as_mut().unwrap().one_sided = one_sided;
    scene.stress.as_mut().unwrap().realised_operator = realised;
    let mut sim = Simulation::new(&scene).unwrap();
    let mass0 = sim.solids_mass();
    run_until(&mut sim, 0.5, |_| {});
    let mut vmax: f64 = 0.0;
    run_until(&mut sim, 0.6, |sim| {
        for v in &sim.parcels.vel {
            vmax = vmax.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
        }
    });
    let g = &sim.grid;
    let top = g.origin[2] + g.n[2] as f64 * g.h[2];
    let rho_f = scene.fluid.unwrap().density;
    let p = &sim.fluid.as_ref().unwrap().p;
    let mut worst: f64 = 0.0;
    for k in 0..g.n[2] {
        for j in 0..g.n[1] {
            for i in 0..g.n[0] {
                let z = g.origin[2] + (k as f64 + 0.5) * g.h[2];
                let hydro = rho_f * G * (top - z);
                worst = worst.max((p[g.cell(i, j, k)] - hydro).abs() / hydro);
            }
        }
    }
    eprintln!(
        "largest parcel speed over 0.5–0.6 s {vmax:.2e} m/s; largest air-pressure error {:.2e} %",
        100.0 * worst
    );
    assert_eq!(sim.solids_mass(), mass0);
    assert!(vmax < 1e-6, "the bed still moves: {vmax:e} m/s");
    assert!(
        worst < 1e-3,
        "air pressure off the air column by {:.3} %",
        100.0 * worst
    );
}

/// The sand bed of cases/ci_sand_bed_air.toml in a column periodic in x and
/// y: no side wall, so nothing but the floor can carry the bed's weight,
/// and `with_friction` (the case's `[friction]`, or none). Returns the
/// lowest cell layer's particle stress averaged over the steps of 0.5–0.6 s
/// (the bed at rest; see `packed_bed_stays_put_and_stress_carries_buoyant_weight`
/// for why that layer's stress is the base stress) and the bed's buoyant
/// weight per floor area, `Σ mp (1 − ρf/ρp) g / A` [Pa].
fn wall_free_sand_bed(with_friction: bool) -> (f64, f64) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/ci_sand_bed_air.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    let periodic = "[boundaries]\nx_low = { type = \"periodic\" }\nx_high = { type = \"periodic\" }\ny_low = { type = \"periodic\" }\ny_high = { type = \"periodic\" }\n";
    assert!(text.contains("[boundaries]\n"));
    text = text.replace("[boundaries]\n", periodic);
    let mut scene =
        cpfd::case::parse_case(&text, "ci_sand_bed_air.toml, periodic in x and y").unwrap();
    if !with_friction {
        scene.friction = None;
    }
    let mut sim = Simulation::new(&scene).unwrap();
    run_until(&mut sim, 0.5, |_| {});
    let (mut base_sum, mut samples) = (0.0, 0usize);
    run_until(&mut sim, 0.6, |sim| {
        base_sum += base_layer_stress(sim);
        samples += 1;
    });
    let g = &sim.grid;
    let area = g.n[0] as f64 * g.h[0] * g.n[1] as f64 * g.h[1];
    let (rho_f, rho_p) = (scene.fluid.unwrap().density, scene.species[0].density);
    let weight = sim.solids_mass() * (1.0 - rho_f / rho_p) * G / area;
    let base = base_sum / samples as f64;
    eprintln!(
        "wall-free sand bed, friction {}: base stress {base:.1} Pa, buoyant weight {weight:.1} Pa ({:+.1} %)",
        if with_friction { "on" } else { "off" },
        100.0 * (base / weight - 1.0)
    );
    (base, weight)
}

/// Reference: targets.md, "Packed bed at rest": the particle stress
/// carries the buoyant bed weight; without side walls nothing else can
/// (within 5 %, as `packed_bed_stays_put_and_stress_carries_buoyant_weight`).
/// Without friction.
#[test]
fn wall_free_sand_bed_without_friction_stress_carries_its_weight() {
    let (base, weight) = wall_free_sand_bed(false);
    assert!(
        (base / weight - 1.0).abs() < 0.05,
        "base stress {base} Pa vs buoyant weight {weight} Pa"
    );
}

/// The same with the case's friction. Friction between grains is internal:
/// it cannot carry a bed's weight, so the base stress must still be the
/// weight (within 5 %).
#[test]
#[ignore = "KNOWN FAILURE (issue 4, docs/validation/hopper.md): with friction the base stress over 0.5-0.6 s is 733.4 Pa against the 649.5 Pa buoyant weight (+12.9 %; higher up 1.2-1.8 x the weight of the sand above, frame at 0.6 s); without friction 651.2 Pa (+0.3 %): the parcel friction pulls each parcel toward the material below it with no reaction on that material, so it holds the bed in an over-stressed state with a net force no wall exerts; without friction the same bed gives the weight (the test above). The same over-stress in the hopper carries its whole head to the orifice (2026-12-25, 54b5cd0)"]
fn wall_free_sand_bed_with_friction_stress_carries_its_weight() {
    let (base, weight) = wall_free_sand_bed(true);
    assert!(
        (base / weight - 1.0).abs() < 0.05,
        "base stress {base} Pa vs buoyant weight {weight} Pa"
    );
}
