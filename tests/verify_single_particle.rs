//! Verification 1: a single particle settling in a large box of liquid.
//!
//! Reference: Stokes' law `vt = g d² (ρp − ρf) / (18 μ)` and the exponential
//! approach `v(t) = vt (1 − exp(−t/τp))`, `τp = ρp d²/(18 μ)` (targets.md,
//! "Standard verification problems"); above Re ≈ 0.1 the terminal velocity of
//! the Schiller–Naumann law (method.md E9) solved for the force balance.

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::Simulation;

fn one_particle(fluid: FluidSpec, rho_p: f64, d: f64, max_dt: f64) -> Simulation {
    // A 8 × 8 × 24 cm box with 2 cm cells: the fluid cell around the parcel
    // holds 10⁵–10⁸ times the particle's mass, so the particle barely stirs it.
    let mut s = base_scene([0.08, 0.08, 0.24], [4, 4, 12], Some(fluid));
    s.species = vec![species("bead", rho_p, d)];
    s.drag.hindrance = Hindrance::None;
    s.time.max_dt = max_dt;
    let mut sim = Simulation::new(&s).unwrap();
    sim.parcels
        .push([0.041, 0.039, 0.2], [0.0; 3], d, 1.0, 0, 0, 0);
    sim.balance.parcels_injected = 1;
    sim.balance.mass_injected = sim.solids_mass();
    sim.map_to_grid();
    sim.choose_dt();
    sim
}

#[test]
fn stokes_terminal_velocity_and_response_time() {
    // Glass bead in the water–glycerol of the Davis experiment: Re ≈ 6e−4,
    // so the Schiller–Naumann correction 0.15 Re^0.687 is below 0.1 %.
    let (rho_f, mu, rho_p, d) = (992.0, 0.0667, 2440.0, 150e-6);
    let vt = G * d * d * (rho_p - rho_f) / (18.0 * mu);
    let tau = rho_p * d * d / (18.0 * mu);
    let re = rho_f * vt * d / mu;
    assert!(
        0.15 * re.powf(0.687) < 1e-3,
        "not in the Stokes regime: Re = {re}"
    );
    let mut sim = one_particle(liquid(rho_f, mu), rho_p, d, tau / 200.0);
    let mut worst: f64 = 0.0;
    run_until(&mut sim, 5.0 * tau, |s| {
        let t = s.time;
        let v = -s.parcels.vel[0][2];
        let expect = vt * (1.0 - (-t / tau).exp());
        if t > 0.5 * tau {
            worst = worst.max((v - expect).abs() / vt);
        }
    });
    eprintln!(
        "Stokes approach: worst deviation {:.3} % of vt",
        100.0 * worst
    );
    assert!(
        worst < 0.01,
        "approach deviates by {:.3} % of vt",
        100.0 * worst
    );
    // Then the terminal velocity itself, with large steps (Δt ≫ τp: implicit drag).
    sim.scene.time.max_dt = 20.0 * tau;
    run_until(&mut sim, 400.0 * tau, |_| {});
    let v = -sim.parcels.vel[0][2];
    eprintln!(
        "Stokes terminal: {v:e} vs {vt:e} m/s ({:.3} %)",
        100.0 * (v - vt) / vt
    );
    assert!(
        (v - vt).abs() / vt < 0.01,
        "terminal velocity {v:e} m/s vs Stokes {vt:e} m/s"
    );
    assert_mass_balance(&sim);
}

#[test]
fn schiller_naumann_terminal_velocity_at_re_50() {
    // A 0.5 mm glass bead in water: E9 terminal velocity from the force balance.
    let (rho_f, mu, rho_p, d) = (998.0, 1.0e-3, 2500.0, 0.55e-3);
    let r = d / 2.0;
    let gp = G * (1.0 - rho_f / rho_p);
    // Solve Dp(v) v = g' by bisection.
    let dp = |v: f64| {
        let re = 2.0 * rho_f * v * r / mu;
        9.0 * mu * (1.0 + 0.15 * re.powf(0.687)) / (2.0 * rho_p * r * r)
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if dp(m) * m < gp {
            lo = m
        } else {
            hi = m
        }
    }
    let vt = 0.5 * (lo + hi);
    let re = rho_f * vt * d / mu;
    assert!((30.0..80.0).contains(&re), "Re = {re}");
    let mut sim = one_particle(liquid(rho_f, mu), rho_p, d, 2e-4);
    run_until(&mut sim, 0.5, |_| {});
    let v = -sim.parcels.vel[0][2];
    eprintln!(
        "E9 terminal at Re {re:.1}: {v:e} vs {vt:e} m/s ({:.3} %)",
        100.0 * (v - vt) / vt
    );
    assert!(
        (v - vt).abs() / vt < 0.01,
        "terminal velocity {v:e} m/s vs E9 {vt:e} m/s at Re {re:.1}"
    );
    assert_mass_balance(&sim);
}
