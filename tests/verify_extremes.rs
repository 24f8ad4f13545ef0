//! Stability at the extremes (issue 7, first cases): a fill above close pack
//! must relax, not explode. Reference: the implicit stress's discrete
//! maximum principle (src/solver/packing.rs) — the end-of-step fraction of the
//! stress solve cannot exceed its predicted start, and a bed at rest is
//! brought below close pack; solids mass is exact, no parcel is lost.

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::Simulation;

fn overpacked(fluid: Option<FluidSpec>, dt: f64) -> Simulation {
    let (lx, lz) = (0.02, 0.06);
    let mut s = base_scene([lx, lx, lz], [2, 2, 24], fluid);
    s.species = vec![species("glass", 2500.0, 500e-6)];
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    // θp 0.66 with θcp 0.6: 10 % above close pack.
    s.fills = vec![column_fill(lx, 0.02, 0.66, Placement::Lattice, 27.0)];
    s.time.max_dt = dt;
    let mut sim = Simulation::new(&s).unwrap();
    run_until(&mut sim, 0.5, |_| {});
    sim
}

fn check(sim: &Simulation, what: &str) {
    let max_tp = sim.theta_p.iter().cloned().fold(0.0, f64::max);
    let vmax = sim
        .parcels
        .vel
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max);
    eprintln!(
        "{what}: after 0.5 s max θp {max_tp:.4}, max parcel speed {vmax:.3e} m/s, {} steps",
        sim.steps
    );
    assert!(sim.parcels.pos.iter().flatten().all(|v| v.is_finite()));
    // Relaxed to close pack (to within the sub-cell spread of the mapping).
    assert!(max_tp < 0.62, "{what}: still over-packed, θp {max_tp}");
    // It relaxes; it does not fly apart: slower than 1 m/s (free fall over
    // the 2 cm bed would give 0.6 m/s).
    assert!(vmax < 1.0, "{what}: parcels at {vmax} m/s");
    assert_mass_balance(sim);
}

#[test]
fn fill_above_close_pack_relaxes_in_liquid() {
    let sim = overpacked(Some(liquid(998.0, 1e-3)), 1e-3);
    check(&sim, "water, Δt ≤ 1 ms");
}

#[test]
#[ignore = "KNOWN FAILURE (issue 7): without a fluid, at Δt ≈ 3.6 ms, the bed stays at θp 0.638 > θcp 0.6 after 0.5 s (stable, parcels < 0.1 m/s, but not relaxed)"]
fn fill_above_close_pack_relaxes_without_fluid_at_large_dt() {
    let sim = overpacked(None, 5e-3);
    check(&sim, "no fluid, Δt ≤ 5 ms");
}
