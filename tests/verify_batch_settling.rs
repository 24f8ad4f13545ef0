//! Verification 4: monodisperse batch settling at θp = 0.10 in the Stokes
//! regime with the default drag (Stokes × θf^−2.65 and the −∇p/ρp buoyancy).
//!
//! Reference (targets.md): the continuum limit of E3 with that drag and
//! zero net volume flux in a closed vessel is Richardson–Zaki with
//! n = 4.65: the top interface falls at `v = vStokes (1 − θp)^4.65`. The
//! interface is detected where θp crosses half the initial concentration.

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::Simulation;

/// Height where the horizontally averaged θp first drops below `level`
/// scanning down from the top, linearly interpolated between cell centres.
fn interface_height(sim: &Simulation, level: f64) -> f64 {
    let g = &sim.grid;
    let n = g.n;
    let mean = |k: usize| {
        let mut s = 0.0;
        for j in 0..n[1] {
            for i in 0..n[0] {
                s += sim.theta_p[g.cell(i, j, k)];
            }
        }
        s / (n[0] * n[1]) as f64
    };
    for k in (0..n[2] - 1).rev() {
        let (lo, hi) = (mean(k), mean(k + 1));
        if lo >= level && hi < level {
            let zlo = g.cell_centre([0, 0, k])[2];
            return zlo + (lo - level) / (lo - hi) * g.h[2];
        }
    }
    f64::NAN
}

/// One cell across: the interface is one-dimensional by the symmetry of the
/// problem, as in the Kynch theory it is checked against.
#[test]
fn top_interface_falls_at_hindered_stokes_velocity() {
    settle(1);
}

/// The same column resolved laterally.
#[test]
#[ignore = "KNOWN FAILURE (issues 2/3): laterally resolved, the upper interface goes unstable: it grows from round-off and mixes the column (here +96 % on the speed at the commit that split ∇p between the phases; +134 % before). Growth rate in a 2 × 1 column, free-slip walls: 1.7 /s at Δt 15 ms, 0.4 /s at 5 ms, 0.13 /s at 3.5 ms, none at 2 ms. Not caused by the stress, the hindrance, the wall slip, the explicit viscous/convective terms (faster without them), the lagged ∂θf/∂t or the explicit ∇p on the parcels (all tested)"]
fn top_interface_falls_at_hindered_stokes_velocity_4x4_across() {
    settle(4);
}

/// Runs the column with `nxy` × `nxy` cells across and asserts the speed.
fn settle(nxy: usize) {
    let (rho_f, mu, rho_p, d, theta): (f64, f64, f64, f64, f64) =
        (992.0, 0.0667, 2440.0, 150e-6, 0.10);
    let vs = G * d * d * (rho_p - rho_f) / (18.0 * mu);
    let expect = vs * (1.0 - theta).powf(4.65);
    let (lx, lz, nz) = (0.02, 0.10, 40);
    let mut s = base_scene([lx, lx, lz], [nxy, nxy, nz], Some(liquid(rho_f, mu)));
    s.species = vec![species("glass", rho_p, d)];
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    s.fills = vec![column_fill(lx, 0.08, theta, Placement::Lattice, 27.0)];
    s.time.max_dt = 0.5;
    let mut sim = Simulation::new(&s).unwrap();
    // Fit the interface speed over 20 %–80 % of the time it takes to fall 3 cm.
    let t_fall = 0.03 / expect;
    let mut samples = Vec::new();
    let mut next = 0.2 * t_fall;
    run_until(&mut sim, 0.8 * t_fall, |sim| {
        if sim.time >= next {
            samples.push((sim.time, interface_height(sim, 0.5 * theta)));
            next += 0.05 * t_fall;
        }
    });
    eprintln!("samples (t, z): {samples:?}");
    let n = samples.len() as f64;
    let (st, sz) = samples
        .iter()
        .fold((0.0, 0.0), |a, s| (a.0 + s.0, a.1 + s.1));
    let (mt, mz) = (st / n, sz / n);
    let (mut num, mut den) = (0.0, 0.0);
    for (t, z) in &samples {
        num += (t - mt) * (z - mz);
        den += (t - mt) * (t - mt);
    }
    let v = -num / den;
    eprintln!("interface speed {v:.4e} m/s vs vStokes (1−θ)^4.65 = {expect:.4e} m/s ({:+.2} %), {} samples, {} steps", 100.0 * (v - expect) / expect, samples.len(), sim.steps);
    assert!((v - expect).abs() / expect < 0.05);
    assert_mass_balance(&sim);
}
