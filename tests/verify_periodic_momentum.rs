//! Verification 2: a fully periodic box without gravity, parcels spread
//! uniformly and given a velocity in still fluid.
//!
//! References: total momentum of fluid plus parcels is conserved to round-off
//! (the exchange terms are equal and opposite by construction); the slip
//! decays as `exp(−D (1 + Φ) t)`, `Φ = θp ρp / (θf ρf)` (targets.md), with D
//! the drag coefficient per unit mass of the Stokes regime times the
//! hindrance at the box's θf.

mod common;
use common::*;
use cpfd::models::drag::hindrance;
use cpfd::scene::*;
use cpfd::solver::Simulation;

fn periodic_suspension(theta: f64, v0: f64, ppc: f64) -> Scene {
    let mut s = base_scene([0.02, 0.02, 0.02], [4, 4, 4], Some(liquid(992.0, 0.0667)));
    s.boundaries = [[Boundary::Periodic; 2]; 3];
    s.gravity = [0.0; 3];
    s.species = vec![species("glass", 2440.0, 150e-6)];
    s.fills = vec![Fill {
        species: 0,
        region: Region::Box {
            min: [0.0; 3],
            max: [0.02; 3],
        },
        volume_fraction: theta,
        velocity: [v0, -0.5 * v0, 0.25 * v0],
        placement: Placement::Lattice,
        parcels: ParcelCount::PerCell(ppc),
        tag: 0,
    }];
    s
}

#[test]
fn momentum_conserved_and_slip_decays_exponentially() {
    let theta = 0.05;
    let v0 = 1e-3; // Re = 2e−3: Stokes regime
    let s = periodic_suspension(theta, v0, 27.0);
    let (rho_f, mu, rho_p, d) = (992.0, 0.0667, 2440.0, 150e-6);
    let h = hindrance(Hindrance::GidaspowEttehadieh, 1.0 - theta);
    let dcoef = 18.0 * mu * h / (rho_p * d * d);
    let phi = theta * rho_p / ((1.0 - theta) * rho_f);
    let rate = dcoef * (1.0 + phi);
    let mut s = s;
    s.time.max_dt = 0.01 / rate;
    let mut sim = Simulation::new(&s).unwrap();
    let total = |sim: &Simulation| {
        let (f, p) = (
            sim.fluid.as_ref().unwrap().momentum(&sim.grid),
            sim.parcel_momentum(),
        );
        [f[0] + p[0], f[1] + p[1], f[2] + p[2]]
    };
    let m0 = total(&sim);
    let norm0 = (m0[0] * m0[0] + m0[1] * m0[1] + m0[2] * m0[2]).sqrt();
    let slip0 = v0;
    let mut worst_m: f64 = 0.0;
    let mut worst_slip: f64 = 0.0;
    run_until(&mut sim, 3.0 / rate, |sim| {
        let m = total(sim);
        for a in 0..3 {
            worst_m = worst_m.max((m[a] - m0[a]).abs() / norm0);
        }
        // Mean slip along x: mass-averaged parcel velocity minus mean fluid velocity.
        let (mf, mp) = (
            sim.fluid.as_ref().unwrap().momentum(&sim.grid)[0],
            sim.parcel_momentum()[0],
        );
        let mass_p = sim.solids_mass();
        let mass_f = 992.0 * (1.0 - theta) * 0.02f64.powi(3);
        let slip = mp / mass_p - mf / mass_f;
        let expect = slip0 * (-rate * sim.time).exp();
        if sim.time * rate < 2.5 {
            worst_slip = worst_slip.max((slip - expect).abs() / expect);
        }
    });
    eprintln!(
        "momentum drift {worst_m:e}, slip deviation {:.3} %",
        100.0 * worst_slip
    );
    assert!(
        worst_m < 1e-10,
        "total momentum drifted by {worst_m:e} (relative)"
    );
    assert!(
        worst_slip < 0.02,
        "slip deviates from exp(−D(1+Φ)t) by {:.2} %",
        100.0 * worst_slip
    );
    assert_mass_balance(&sim);
}
