//! Stability at the extremes (issue 7): scenes where MP-PIC codes are known
//! to break. Each must finish with finite values, the solids mass exact, no
//! parcel lost and none inside a wall (`invariants`), or be refused before
//! it starts. Scenes are built in code; each test states its own reference.
//!
//! The over-packed fill: a fill above close pack must relax, not explode.
//! Reference: the implicit stress's discrete maximum principle
//! (src/solver/packing.rs) — the end-of-step fraction of the stress solve
//! cannot exceed its predicted start, and a bed at rest is brought below
//! close pack.

mod common;
use common::*;
use cpfd::particles::mapping::Lattice;
use cpfd::scene::*;
use cpfd::solver::{DtLimit, Simulation};

fn overpacked(fluid: Option<FluidSpec>, dt: f64, damping: Option<DampingSpec>) -> Simulation {
    let (lx, lz) = (0.02, 0.06);
    let mut s = base_scene([lx, lx, lz], [2, 2, 24], fluid);
    s.species = vec![species("glass", 2500.0, 500e-6)];
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    // θp 0.66 with θcp 0.6: 10 % above close pack.
    s.fills = vec![column_fill(lx, 0.02, 0.66, Placement::Lattice, 27.0)];
    s.time.max_dt = dt;
    s.damping = damping;
    let mut sim = Simulation::new(&s).unwrap();
    run_until(&mut sim, 0.5, |_| {});
    sim
}

fn check(sim: &Simulation, what: &str) {
    let max_tp = sim.theta_p.iter().cloned().fold(0.0, f64::max);
    let vmax = max_speed(sim);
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
    let sim = overpacked(Some(liquid(998.0, 1e-3)), 1e-3, None);
    check(&sim, "water, Δt ≤ 1 ms");
}

/// Without a fluid, at Δt ≤ 5 ms, with the collision damping of glass
/// beads ([`GLASS_DAMPING`]): nothing else dissipates the energy the
/// over-packed bed releases (without it the bed was still at θp 0.6215
/// after 0.5 s, parcels at up to 1.6 m/s). The same checks ([`check`]);
/// they pass at restitution 0.5, 0.9 and 0.97 alike.
#[test]
fn fill_above_close_pack_relaxes_without_fluid_at_large_dt() {
    let sim = overpacked(None, 5e-3, Some(GLASS_DAMPING));
    check(&sim, "no fluid, Δt ≤ 5 ms");
}

// ---------------------------------------------------------------------------
// The shared invariants and helpers of the remaining extremes.

/// Collision damping (O'Rourke & Snider 2010; see `cpfd::models::damping`)
/// at restitution 0.9, within the 0.9–0.97 measured for glass spheres:
/// without a fluid nothing else dissipates the grains' motion but the walls.
const GLASS_DAMPING: DampingSpec = DampingSpec { restitution: 0.9 };

/// Largest parcel speed [m/s].
fn max_speed(sim: &Simulation) -> f64 {
    sim.parcels
        .vel
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max)
}

/// Kinetic energy of the parcels [J].
fn kinetic_energy(sim: &Simulation) -> f64 {
    let p = &sim.parcels;
    (0..p.len())
        .map(|i| {
            let m = p.solids_volume(i) * sim.scene.species[p.species[i] as usize].density;
            let v = p.vel[i];
            0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        })
        .sum()
}

/// The invariants of issue 7: every parcel position and velocity and every
/// grid field finite, no parcel lost, injected = present + exited in count
/// and (to 1e-12) in mass, no parcel inside a wall.
fn invariants(sim: &Simulation, what: &str) {
    let p = &sim.parcels;
    assert!(
        p.pos
            .iter()
            .chain(p.vel.iter())
            .flatten()
            .all(|v| v.is_finite()),
        "{what}: non-finite parcel state"
    );
    assert!(
        sim.theta_p
            .iter()
            .chain(sim.tau.iter())
            .all(|v| v.is_finite()),
        "{what}: non-finite θp or τ"
    );
    if let Some(f) = &sim.fluid {
        assert!(
            f.p.iter().all(|v| v.is_finite()) && f.u.iter().flatten().all(|v| v.is_finite()),
            "{what}: non-finite fluid state"
        );
    }
    assert!(sim.dt.is_finite() && sim.dt >= 0.0, "{what}: Δt {}", sim.dt);
    assert_mass_balance(sim);
}

/// Largest speed of a parcel relative to the fluid interpolated to it [m/s].
fn max_slip(sim: &Simulation) -> f64 {
    let m = sim.mapper();
    let fl = sim.fluid.as_ref().unwrap();
    let p = &sim.parcels;
    (0..p.len())
        .map(|i| {
            (0..3)
                .map(|a| {
                    (m.interpolate(Lattice::Face(a), &fl.u[a], p.pos[i]) - p.vel[i][a]).powi(2)
                })
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// Settling: the mean vertical parcel velocity [m/s] (negative: down).
fn mean_vz(sim: &Simulation) -> f64 {
    let n = sim.parcels.len() as f64;
    sim.parcels.vel.iter().map(|v| v[2]).sum::<f64>() / n
}

// ---------------------------------------------------------------------------
// Very fine particles: Δt·Dp ≫ 1.

/// The scene of [`fine_particles`]: the box, the water, the beads' fill
/// (with the particle stress when `stress`), `time.max_dt` = `max_dt`.
fn fine_scene(max_dt: f64, stress: bool) -> Scene {
    let (lx, lz) = (0.01, 0.04);
    let mut s = base_scene([lx, lx, lz], [2, 2, 8], Some(liquid(998.0, 1e-3)));
    s.species = vec![species("fines", 2500.0, 5e-6)];
    if stress {
        s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    }
    s.fills = vec![column_fill(lx, 0.03, 0.01, Placement::Lattice, 8.0)];
    s.time.max_dt = max_dt;
    s
}

/// Glass beads of 5 µm (ρp 2500 kg/m³) in water (998 kg/m³, 1 mPa s),
/// θp 0.01 on a lattice (no initial θp noise), with the particle stress,
/// for 20 s, at `time.max_dt` = `max_dt`; returns (smallest Δt · Dp, mean
/// settling speed / vt, largest slip / vt) with Stokes' `vt = g d² (ρp −
/// ρf)/(18 μ)` and Dp = 18 μ/(ρp d²) = 2.9 × 10⁵ /s.
fn fine_particles(max_dt: f64) -> (Simulation, f64, f64, f64) {
    let (rho_f, mu, rho_p, d) = (998.0, 1e-3, 2500.0, 5e-6);
    let mut sim = Simulation::new(&fine_scene(max_dt, true)).unwrap();
    let vt = G * d * d * (rho_p - rho_f) / (18.0 * mu);
    let dp = 18.0 * mu / (rho_p * d * d);
    let (mut worst_slip, mut dt_min) = (0.0f64, f64::INFINITY);
    sim.scene.time.end = 20.0;
    sim.choose_dt();
    while !sim.finished() {
        let end = sim.dt_limit == DtLimit::EndTime;
        sim.step().expect("step");
        if !end {
            dt_min = dt_min.min(sim.last_dt);
        }
        worst_slip = worst_slip.max(max_slip(&sim) / vt);
    }
    let vz = -mean_vz(&sim) / vt;
    eprintln!(
        "fine particles, max_dt {max_dt} s: {} steps, smallest Δt {dt_min:.3e} s (Δt·Dp ≥ {:.2e}), mean settling {vz:.4} vt, largest slip {worst_slip:.4} vt",
        sim.steps,
        dt_min * dp,
    );
    (sim, dt_min * dp, vz, worst_slip)
}

/// The checks of the fine particles. Reference: the implicit drag update
/// (method.md E6) relaxes the slip to its terminal value within a step at
/// any Δt·Dp, where an explicit update diverges at Δt·Dp > 2: the slip of
/// every parcel stays at or below Stokes' vt (hindrance and the mixture's
/// buoyancy only slow it), and the suspension settles at no less than
/// 0.9 vt (Richardson–Zaki's θf^4.65 at θp 0.01 gives 0.954 vt; the
/// solver's Gidaspow–Ettehadieh law and the closed box's return flow give a
/// similar factor).
fn check_fine(sim: &Simulation, dt_dp: f64, vz: f64, slip: f64, min_dt_dp: f64) {
    invariants(sim, "fine particles");
    assert!(dt_dp > min_dt_dp, "Δt·Dp only {dt_dp}");
    assert!(slip <= 1.0, "slip faster than Stokes: {slip} vt");
    assert!(vz > 0.9 && vz <= 1.0, "settles at {vz} vt");
}

/// 5 µm beads in water at Δt = 10 ms: Δt·Dp = 2.9 × 10³ (see [`check_fine`]).
#[test]
fn very_fine_particles_at_dt_dp_three_thousand() {
    let (sim, dt_dp, vz, slip) = fine_particles(1e-2);
    check_fine(&sim, dt_dp, vz, slip, 1e3);
}

/// 5 µm beads in water at the largest Δt the case allows: `time.max_dt` 1 s,
/// far above every limit of the solver (the fluid at rest sets none below
/// it), Δt·Dp ≈ 3 × 10⁵ (see [`check_fine`]).
#[test]
#[ignore = "KNOWN FAILURE (issue 7): at Δt = 1 s (Δt·Dp 2.9e5) lateral velocities grow ~×10 per step from round-off (1e-22 m/s at step 1, 1e-13 at step 5) into convection: after 20 s with the one-sided stress force (the default since 2026-12-25): 44 steps, the shortest 0.1 s, largest slip 984 vt, mean settling 38 vt; with the two-sided force (2026-12-20, with the steps shortened where they would move a parcel most of a cell: 30 steps, the shortest 136 ms) the largest slip is 302 vt, mean settling 14 vt (Stokes vt 20 µm/s; before the shortening: 44 steps, 843 vt, 111 vt; before the end-of-step parcel CFL bound: 45 steps, 940 vt, 40 vt); at Δt = 10 ms the same lateral mode grows at ≈0.8/s (2e-11 m/s after 20 s, harmless), at 1 ms it stays at round-off. The mode and its growth per step: fine_suspension_is_linearly_stable"]
fn very_fine_particles_at_the_largest_step() {
    let (sim, dt_dp, vz, slip) = fine_particles(1.0);
    check_fine(&sim, dt_dp, vz, slip, 1e5);
}

/// The fine suspension of [`fine_scene`] (without the stress, which plays
/// no part: the growth is the same with it), after two steps at a fixed Δt
/// `dt`, with the pressure solve converged to 1e-14.
fn fine_base(dt: f64) -> Simulation {
    let mut s = fine_scene(dt, false);
    s.time.pressure_tolerance = 1e-14;
    s.time.pressure_max_iterations = 100_000;
    let mut sim = Simulation::new(&s).unwrap();
    sim.scene.time.end = 1e6;
    for _ in 0..2 {
        sim.dt = dt;
        sim.step().expect("step");
    }
    sim
}

/// The state a step maps: parcel positions [1e-9 m] and velocities
/// [1e-12 m/s], fluid face velocities [1e-12 m/s] and cell pressures
/// [1e-8 Pa], in those units (so that a unit vector is a small perturbation).
const LIN_SCALES: [f64; 4] = [1e-9, 1e-12, 1e-12, 1e-8];

fn lin_state(sim: &Simulation) -> Vec<f64> {
    let f = sim.fluid.as_ref().unwrap();
    let p = &sim.parcels;
    let mut v: Vec<f64> = p.pos.iter().flatten().map(|x| x / LIN_SCALES[0]).collect();
    v.extend(p.vel.iter().flatten().map(|x| x / LIN_SCALES[1]));
    v.extend(f.u.iter().flatten().map(|x| x / LIN_SCALES[2]));
    v.extend(f.p.iter().map(|x| x / LIN_SCALES[3]));
    v
}

/// Adds `e` (in the units of [`lin_state`]) to the state of `sim` and
/// brings what is derived from it (θp, θf, ∇p) up to date.
fn lin_perturb(sim: &mut Simulation, e: &[f64]) {
    let mut k = 0;
    let mut take = |x: &mut f64, s: f64| {
        *x += e[k] * s;
        k += 1;
    };
    let p = &mut sim.parcels;
    p.pos
        .iter_mut()
        .flatten()
        .for_each(|x| take(x, LIN_SCALES[0]));
    p.vel
        .iter_mut()
        .flatten()
        .for_each(|x| take(x, LIN_SCALES[1]));
    let f = sim.fluid.as_mut().unwrap();
    f.u.iter_mut()
        .flatten()
        .for_each(|x| take(x, LIN_SCALES[2]));
    f.p.iter_mut().for_each(|x| take(x, LIN_SCALES[3]));
    sim.map_to_grid();
    let grid = sim.grid.clone();
    sim.fluid.as_mut().unwrap().update_pressure_gradient(&grid);
}

/// Growth factor per step of the fastest-growing linear perturbation of
/// the fine suspension at Δt `dt`: power iteration on the one-step map
/// linearised about [`fine_base`] (each product by central differences
/// of two perturbed steps), the geometric mean of the last 20 of 60
/// iterations (a complex pair of eigenvalues makes single ratios swing).
fn fine_growth_per_step(dt: f64) -> f64 {
    let n = lin_state(&fine_base(dt)).len();
    // A fixed, deterministic start with every component excited.
    let mut v: Vec<f64> = (0..n)
        .map(|i| ((i * 7919) % 1000) as f64 / 1000.0 - 0.5)
        .collect();
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nv = norm(&v);
    v.iter_mut().for_each(|x| *x /= nv);
    let mut log_growth = Vec::new();
    for _ in 0..60 {
        let mut out = [Vec::new(), Vec::new()];
        for (o, sign) in out.iter_mut().zip([1.0, -1.0]) {
            let mut sim = fine_base(dt);
            let e: Vec<f64> = v.iter().map(|x| sign * x).collect();
            lin_perturb(&mut sim, &e);
            sim.dt = dt;
            sim.step().expect("step");
            *o = lin_state(&sim);
        }
        let w: Vec<f64> = out[0]
            .iter()
            .zip(&out[1])
            .map(|(a, b)| 0.5 * (a - b))
            .collect();
        let nw = norm(&w);
        log_growth.push(nw.ln());
        v = w.iter().map(|x| x / nw).collect();
    }
    let tail = &log_growth[40..];
    (tail.iter().sum::<f64>() / tail.len() as f64).exp()
}

/// The linear stability of the fine suspension (issue 7): the fastest
/// growth per step of a perturbation of the state (see
/// [`fine_growth_per_step`]) must not exceed 1 (to 1e-6) at Δt = 1 s or
/// 50 ms; with Δt·Dp ≫ 1 the coupled step is meant to be stable at any Δt.
#[test]
#[ignore = "KNOWN FAILURE (issue 7): growth per step 8.71 at Δt = 1 s (a real eigenvalue −8.71), 1.057 at 50 ms (a complex pair, 1.11/s at 1.48 rad/s), 1.007 at 10 ms (0.70/s, 1.40 rad/s), ≤ 1 at 1–2 ms (eigenvalues of numerical Jacobians of the whole step; this test's power iteration gives 8.710 and 1.054). A buoyancy mode of the suspension's bulk (vertical velocity up one diagonal of the 2×2 columns, down the other, largest mid-depth): none with ρp = ρf; at 10 ms its rate halves with g halved (0.35/s, 0.93 rad/s) and with ρp − ρf cut to a third (0.36/s, 0.80 rad/s), and hardly changes with μ cut ten- and a hundredfold (Dp down, vt up as much: 0.79/s, 0.82/s), without hindrance or without the stress; the same with periodic side walls; gone with nearest-node weights (no linear response of θp to a parcel's displacement); not the lumping of the parcels' response onto the faces in the fluid equations (tried: a defect correction to the consistent, interpolated coupling gave 1.23/s at 50 ms), nor the pressure tolerance"]
fn fine_suspension_is_linearly_stable() {
    let growth = [1.0, 0.05].map(|dt| (dt, fine_growth_per_step(dt)));
    for (dt, g) in growth {
        eprintln!("fine suspension, Δt {dt} s: growth {g:.6} per step");
    }
    for (dt, g) in growth {
        assert!(g <= 1.0 + 1e-6, "Δt {dt} s: growth {g} per step");
    }
}

// ---------------------------------------------------------------------------
// Large particles: Re > 1000.

/// Glass spheres of 8 mm (2500 kg/m³) in air (1.2 kg/m³, 18 µPa s), thrown
/// down at 5 m/s from the top of a 0.4 m column at θp 0.005, with the stress,
/// onto the floor. Particle Reynolds number ρf |u − v| d / μ ≈ 2700 at the
/// start, in Schiller–Naumann's upper range (E9, Re ≤ 1000: Cd 0.44 above).
///
/// Reference: the parcels start and stay in the Newton regime (Re > 1000
/// asserted at the start), and land: after 1 s every parcel lies in the
/// bottom 10 cm and moves slower than the 5 m/s + free fall over 0.4 m
/// (5.7 m/s) it could have at most without a fluid.
#[test]
fn large_particles_in_air_at_high_reynolds_number() {
    let (rho_f, mu, rho_p, d) = (1.2, 1.8e-5, 2500.0, 8e-3);
    let (lx, lz) = (0.1, 0.4);
    let mut s = base_scene([lx, lx, lz], [4, 4, 16], Some(liquid(rho_f, mu)));
    s.species = vec![species("pebbles", rho_p, d)];
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    let mut f = column_fill(lx, lz, 0.005, Placement::Random, 2.0);
    f.region = Region::Box {
        min: [0.0, 0.0, 0.3],
        max: [lx, lx, lz],
    };
    f.velocity = [0.0, 0.0, -5.0];
    s.fills = vec![f];
    let mut sim = Simulation::new(&s).unwrap();
    let re_of = |sim: &Simulation| -> f64 {
        let m = sim.mapper();
        let fl = sim.fluid.as_ref().unwrap();
        let p = &sim.parcels;
        (0..p.len())
            .map(|i| {
                let slip2: f64 = (0..3)
                    .map(|a| {
                        let u = m.interpolate(Lattice::Face(a), &fl.u[a], p.pos[i]);
                        (u - p.vel[i][a]).powi(2)
                    })
                    .sum();
                rho_f * slip2.sqrt() * p.diameter[i] / mu
            })
            .fold(f64::INFINITY, f64::min)
    };
    let re0 = re_of(&sim);
    let mut vmax = 0.0f64;
    run_until(&mut sim, 1.0, |s| vmax = vmax.max(max_speed(s)));
    let ztop = sim.parcels.pos.iter().map(|x| x[2]).fold(0.0, f64::max);
    eprintln!(
        "large particles: smallest Re at the start {re0:.0}, {} parcels, {} steps, fastest {vmax:.3} m/s, highest parcel after 1 s at {ztop:.4} m",
        sim.parcels.len(),
        sim.steps
    );
    invariants(&sim, "large particles");
    assert!(re0 > 1000.0, "Re {re0}");
    assert!(vmax < 5.0 + (2.0 * G * 0.4f64).sqrt(), "{vmax} m/s");
    assert!(ztop < 0.1, "parcels still up at {ztop} m");
}

// ---------------------------------------------------------------------------
// Density ratios.

/// A settling column with fluid (and, with `stress`, the particle stress):
/// θp 0.3 on a lattice below 2 of 4 cm, 2 s.
fn density_ratio_column(rho_f: f64, mu: f64, rho_p: f64, d: f64, stress: bool) -> Simulation {
    let (lx, lz) = (0.01, 0.04);
    let mut s = base_scene([lx, lx, lz], [2, 2, 16], Some(liquid(rho_f, mu)));
    s.species = vec![species("solid", rho_p, d)];
    if stress {
        s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    }
    s.fills = vec![column_fill(lx, 0.02, 0.3, Placement::Lattice, 8.0)];
    s.time.max_dt = 1e-2;
    let mut sim = Simulation::new(&s).unwrap();
    run_until(&mut sim, 2.0, |_| {});
    sim
}

/// ρp/ρf = 1.01: 200 µm beads of 1008 kg/m³ in water (998 kg/m³), without
/// the particle stress (whose Harris–Crighton pressure at θp 0.3, 0.9 Pa,
/// exceeds the bed's buoyant weight, 0.6 Pa, and would lift it).
/// Reference: the net weight is 1 % of the buoyancy, so a parcel can at most
/// slip through the fluid at the Stokes speed of the density difference,
/// `vt = g d² (ρp − ρf)/(18 μ)` = 0.22 mm/s (hindrance and the mixture's
/// buoyancy only slow it); with a fluid of nearly the parcels' density,
/// pressure and drag dominate and an unstable coupling would show as slips
/// far above it. The column settles (mean vertical velocity downward).
#[test]
fn density_ratio_near_one() {
    let (rho_f, mu, rho_p, d) = (998.0, 1e-3, 1008.0, 200e-6);
    let sim = density_ratio_column(rho_f, mu, rho_p, d, false);
    let vt = G * d * d * (rho_p - rho_f) / (18.0 * mu);
    let slip = max_slip(&sim);
    eprintln!(
        "ρp/ρf = {:.3}: {} steps, largest slip {:.3} vt, mean settling {:.3} vt",
        rho_p / rho_f,
        sim.steps,
        slip / vt,
        -mean_vz(&sim) / vt
    );
    invariants(&sim, "ρp/ρf ≈ 1");
    assert!(slip <= vt, "largest slip {} vt", slip / vt);
    assert!(mean_vz(&sim) < 0.0, "the heavier beads do not settle");
}

/// ρp/ρf = 10⁴: 500 µm spheres of 12000 kg/m³ (tungsten carbide) in air
/// (1.2 kg/m³, 18 µPa s), falling 2 cm onto the floor.
/// Reference: the drag response time (≈ 9 s) is long against the fall
/// (0.06 s), so the column falls nearly freely, lands and stays down:
/// after 2 s every parcel is below 2 cm + the bed's height and slower than
/// free fall from the top, √(2 g 4 cm) = 0.89 m/s.
#[test]
fn density_ratio_near_ten_thousand() {
    let (rho_f, mu, rho_p, d) = (1.2, 1.8e-5, 12000.0, 500e-6);
    let sim = density_ratio_column(rho_f, mu, rho_p, d, true);
    let vmax = max_speed(&sim);
    let ztop = sim.parcels.pos.iter().map(|x| x[2]).fold(0.0, f64::max);
    eprintln!(
        "ρp/ρf = {:.0}: {} steps, fastest parcel {vmax:.3e} m/s, highest parcel {ztop:.4} m",
        rho_p / rho_f,
        sim.steps
    );
    invariants(&sim, "ρp/ρf ≈ 10⁴");
    assert!(vmax < (2.0 * G * 0.04f64).sqrt(), "{vmax} m/s");
    assert!(ztop < 0.02 + 0.01, "a parcel at {ztop} m");
}

// ---------------------------------------------------------------------------
// Parcel counts: one, none.

/// One parcel (one fill cell, one parcel per cell) of 500 µm glass in water,
/// with the stress, dropped from 3.5 cm.
/// Reference: the stress of one parcel (θp ≈ 5e-6 in its cell) is zero to
/// round-off, so the parcel falls at about its Schiller–Naumann terminal
/// speed (≈ 7 cm/s) and comes to rest on the floor: after 2 s it lies
/// within one diameter of the floor, and its speed is below g Δt (9.8 mm/s
/// at Δt 1 ms): a parcel resting on a wall keeps only the rebound (normal
/// restitution 0.5) of one step's fall, and the slowly decaying stir of the
/// fluid it left behind.
#[test]
fn a_single_parcel() {
    let (lx, lz) = (0.02, 0.04);
    let mut s = base_scene([lx, lx, lz], [2, 2, 8], Some(liquid(998.0, 1e-3)));
    s.species = vec![species("glass", 2500.0, 500e-6)];
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    let mut f = column_fill(lx, lz, 0.001, Placement::Random, 1.0);
    f.region = Region::Box {
        min: [0.0, 0.0, 0.035],
        max: [0.01, 0.01, 0.04],
    };
    s.fills = vec![f];
    let mut sim = Simulation::new(&s).unwrap();
    assert_eq!(sim.parcels.len(), 1);
    run_until(&mut sim, 2.0, |_| {});
    let x = sim.parcels.pos[0];
    let v = max_speed(&sim);
    eprintln!(
        "one parcel: {} steps, at {x:?} m, velocity {:?} m/s",
        sim.steps, sim.parcels.vel[0]
    );
    invariants(&sim, "one parcel");
    assert!(x[2] < 500e-6, "not on the floor: z {}", x[2]);
    assert!(v < G * 1e-3, "still moving at {v} m/s");
}

/// No parcels at all, with and without a fluid, with the stress.
/// Reference: nothing can happen: the run reaches its end with zero solids
/// mass, θp = 0 everywhere, and the fluid (at rest, under gravity only)
/// stays at rest to round-off (|u| < 1e-12 m/s).
#[test]
fn no_parcels() {
    for fluid in [Some(liquid(998.0, 1e-3)), None] {
        let has_fluid = fluid.is_some();
        let mut s = base_scene([0.02, 0.02, 0.04], [2, 2, 8], fluid);
        s.species = vec![species("glass", 2500.0, 500e-6)];
        s.stress = Some(hc_stress(10.0, 3.0, 0.6));
        s.time.max_dt = 1e-2;
        let mut sim = Simulation::new(&s).unwrap();
        run_until(&mut sim, 0.5, |_| {});
        eprintln!("no parcels (fluid {has_fluid}): {} steps", sim.steps);
        invariants(&sim, "no parcels");
        assert!(sim.steps >= 50, "{} steps", sim.steps);
        assert_eq!(sim.parcels.len(), 0);
        assert!(sim.theta_p.iter().all(|&t| t == 0.0));
        if let Some(f) = &sim.fluid {
            let umax = f.u.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(umax < 1e-12, "fluid moves at {umax} m/s");
        }
    }
}

// ---------------------------------------------------------------------------
// Parcels exactly on grid nodes.

/// Every parcel of a fill moved exactly onto a cell face, a cell edge, a
/// grid node, a domain face, a domain edge or a domain corner (all 8
/// corners, x = 0 and x = L included), with fluid and stress, 0.5 s.
/// Reference: the mapping's stencils and the wall treatment must accept a
/// parcel on every boundary of its cell (no index past the end, no parcel
/// pushed through the wall, no NaN from a zero distance); the invariants
/// say so. The exact positions are checked to be on the lattice before the
/// run.
#[test]
fn parcels_exactly_on_faces_edges_and_corners() {
    for fluid in [Some(liquid(998.0, 1e-3)), None] {
        let has_fluid = fluid.is_some();
        let (l, n) = ([0.02, 0.02, 0.04], [2usize, 2, 4]);
        let mut s = base_scene(l, n, fluid);
        s.species = vec![species("glass", 2500.0, 500e-6)];
        s.stress = Some(hc_stress(10.0, 3.0, 0.6));
        s.fills = vec![column_fill(l[0], l[2], 0.02, Placement::Random, 16.0)];
        s.time.max_dt = 1e-3;
        let mut sim = Simulation::new(&s).unwrap();
        // Node coordinates of each axis: every face plane, and the cell centres.
        let planes: Vec<Vec<f64>> = (0..3)
            .map(|a| {
                let h = l[a] / n[a] as f64;
                (0..=2 * n[a]).map(|k| 0.5 * h * k as f64).collect()
            })
            .collect();
        let mut targets = Vec::new();
        for &x in &planes[0] {
            for &y in &planes[1] {
                for &z in &planes[2] {
                    targets.push([x, y, z]);
                }
            }
        }
        let np = sim.parcels.len();
        assert!(
            np >= targets.len(),
            "{np} parcels for {} nodes",
            targets.len()
        );
        for i in 0..np {
            sim.parcels.pos[i] = targets[i % targets.len()];
        }
        // The 8 domain corners are among them, exactly.
        for c in 0..8 {
            let corner = [0, 1, 2].map(|a| if c >> a & 1 == 1 { l[a] } else { 0.0 });
            assert!(sim.parcels.pos.contains(&corner), "corner {corner:?}");
        }
        sim.map_to_grid();
        sim.choose_dt();
        run_until(&mut sim, 0.5, |_| {});
        eprintln!(
            "on faces/edges/corners (fluid {has_fluid}): {} parcels, {} steps, fastest {:.3e} m/s",
            sim.parcels.len(),
            sim.steps,
            max_speed(&sim)
        );
        invariants(&sim, "on faces, edges, corners");
    }
}

// ---------------------------------------------------------------------------
// Thin grids.

/// A column collapse (θp 0.5 in the left half, 2 cm high) in a box one and
/// two cells thick in y, with fluid and stress, and one cell thick without
/// fluid, 0.5 s.
/// Reference: with one or two cells in y the stencils reach the walls on
/// both sides of every cell (the mapping's boundary weights fold back onto
/// the same cell); the invariants must hold and the column must spread
/// (the bed's top falls below the initial 2 cm: gravity drives the collapse).
#[test]
fn grid_one_or_two_cells_thick() {
    for (ny, fluid) in [
        (1usize, Some(liquid(998.0, 1e-3))),
        (2, Some(liquid(998.0, 1e-3))),
        (1, None),
    ] {
        let has_fluid = fluid.is_some();
        let (lx, ly, lz) = (0.04, 0.005 * ny as f64, 0.04);
        let mut s = base_scene([lx, ly, lz], [8, ny, 8], fluid);
        s.species = vec![species("glass", 2500.0, 500e-6)];
        s.stress = Some(hc_stress(10.0, 3.0, 0.6));
        let mut f = column_fill(lx, 0.02, 0.5, Placement::Random, 8.0);
        f.region = Region::Box {
            min: [0.0; 3],
            max: [0.5 * lx, ly, 0.02],
        };
        s.fills = vec![f];
        s.time.max_dt = 1e-3;
        let mut sim = Simulation::new(&s).unwrap();
        run_until(&mut sim, 0.5, |_| {});
        let xmax = sim.parcels.pos.iter().map(|x| x[0]).fold(0.0, f64::max);
        eprintln!(
            "{ny} cell(s) thick (fluid {has_fluid}): {} steps, front at x = {xmax:.4} m, fastest {:.3e} m/s",
            sim.steps,
            max_speed(&sim)
        );
        invariants(&sim, "thin grid");
        assert!(
            xmax > 0.5 * lx,
            "the column did not spread: front at {xmax}"
        );
    }
}

// ---------------------------------------------------------------------------
// Δt far above the stable one.

/// The scene of the Δt tests: 500 µm glass in water, 5 mm cells, a fill of
/// θp 0.1 up to 3 of 4 cm, with the stress, `time.max_dt` 100 s (the stable
/// step is milliseconds), 10 s. Runs it and returns the simulation, the
/// limits that set the steps (in order of first appearance) and, per step,
/// the largest distance a parcel moved, in cells.
fn dt_far_above_stable() -> (Simulation, Vec<DtLimit>, Vec<f64>) {
    let (sim, limits, moved, _) = dt_far_above_stable_seeded(None);
    (sim, limits, moved)
}

/// [`dt_far_above_stable`] with the random fill drawn from `seed` (None: the
/// common scene's seed); also returns how many steps were shortened within
/// the step (taken shorter than the Δt chosen before it, see
/// `Simulation::step`).
fn dt_far_above_stable_seeded(seed: Option<u64>) -> (Simulation, Vec<DtLimit>, Vec<f64>, usize) {
    let (l, n) = ([0.02, 0.02, 0.04], [4, 4, 8]);
    let mut s = base_scene(l, n, Some(liquid(998.0, 1e-3)));
    s.species = vec![species("glass", 2500.0, 500e-6)];
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    s.fills = vec![column_fill(l[0], 0.03, 0.1, Placement::Random, 8.0)];
    s.time.max_dt = 100.0;
    s.time.end = 10.0;
    if let Some(seed) = seed {
        s.seed = seed;
    }
    let mut sim = Simulation::new(&s).unwrap();
    let h = 0.005;
    // At rest the parcel CFL limit holds for the speed gravity gives within
    // the step: Δt · g Δt = 0.3 h without drag; drag and buoyancy only
    // slow the fall, so the step is at least that.
    let free_fall = (0.3 * h / G).sqrt();
    assert_eq!(sim.dt_limit, DtLimit::ParcelCfl);
    assert!(
        sim.dt >= free_fall * (1.0 - 1e-12) && sim.dt < 10.0 * free_fall,
        "Δt {}",
        sim.dt
    );
    let w = sim.dt_clamp_warning().expect("a warning at the first step");
    eprintln!("first step: {w}");
    assert!(w.contains("time.max_dt") && w.contains("time.cfl_parcel"));
    let mut limits = Vec::new();
    let mut moved = Vec::new();
    let mut shortened = 0;
    while !sim.finished() {
        let old = sim.parcels.pos.clone();
        let chosen = sim.dt;
        sim.step().expect("step");
        if sim.last_dt < chosen {
            shortened += 1;
        }
        let cells = old
            .iter()
            .zip(&sim.parcels.pos)
            .map(|(a, b)| (0..3).map(|k| (b[k] - a[k]).abs() / h).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        moved.push(cells);
        if !limits.contains(&sim.dt_limit) {
            limits.push(sim.dt_limit);
            if let Some(w) = sim.dt_clamp_warning() {
                eprintln!("step {}: {w}", sim.steps);
                let key = match sim.dt_limit {
                    DtLimit::FluidCfl => "time.cfl_fluid",
                    DtLimit::ParcelCfl => "time.cfl_parcel",
                    _ => "viscous",
                };
                assert!(w.contains("time.max_dt") && w.contains(key), "{w}");
            }
        }
    }
    eprintln!(
        "Δt far above stable: {} steps ({shortened} shortened), limits seen {limits:?}, largest move in one step {:.2} cells (first step {:.2}, after it {:.2})",
        sim.steps,
        moved.iter().cloned().fold(0.0, f64::max),
        moved[0],
        moved[1..].iter().cloned().fold(0.0, f64::max)
    );
    (sim, limits, moved, shortened)
}

/// `time.max_dt` 100 s where the stable step is milliseconds: the solver
/// clamps every step to its stability limits and says so —
/// [`Simulation::dt_clamp_warning`] names the key and the limit.
/// Reference: the limits of `choose_dt` (src/solver/mod.rs): at rest the
/// parcel CFL limit on the speed gravity gives within the step, at least
/// the free-fall Δt² g = 0.3 h, Δt = 12.4 ms here (explicit viscous
/// diffusion allows h²/(12 ν) = 2.079 s); once the parcels move, the same limit on their speed by the
/// end of each step (tens of milliseconds); the run ends with the
/// invariants; no warning when `time.max_dt` is itself the limit.
#[test]
fn requested_dt_far_above_the_stable_one_is_clamped_with_a_warning() {
    let (sim, limits, _) = dt_far_above_stable();
    invariants(&sim, "Δt clamped");
    // Every step but the last is set by the parcel CFL limit: with the
    // speed the parcels gain within a step counted, it is tighter than the
    // fluid CFL limit (0.5 of a cell at the fluid's speed, which the
    // parcels drive and which stays below theirs here).
    assert_eq!(limits, [DtLimit::ParcelCfl, DtLimit::EndTime]);
    assert!(sim.steps > 100, "{} steps in 10 s", sim.steps);
    // No warning when the request is already stable.
    let mut s = sim.scene.clone();
    s.time.max_dt = 1e-3;
    let sim = Simulation::new(&s).unwrap();
    assert_eq!(sim.dt_limit, DtLimit::MaxDt);
    assert_eq!(sim.dt_clamp_warning(), None);
}

/// The same run: no parcel may cross more than one cell in a step.
/// Reference: the parcel CFL limit (`time.cfl_parcel` 0.3) keeps each move
/// within 0.3 of a cell at the speed the implicit update E6 can give the
/// parcel by the step's end, `(|v| + Δt |a| + Δt D |uf|)/(1 + Δt D)`, from
/// the forces of the step before; this allows for those forces changing
/// from one step to the next up to a full cell.
#[test]
fn requested_dt_far_above_the_stable_one_moves_no_parcel_more_than_a_cell() {
    let (_, _, moved) = dt_far_above_stable();
    let worst = moved.iter().cloned().fold(0.0, f64::max);
    assert!(worst < 1.0, "a parcel moved {worst} cells in one step");
}

/// The same bound over other random fills of the same scene (seeds 1–9).
/// Reference: the parcel CFL limit takes the step before's forces, and
/// nothing bounds how much the implicit stress, and the fluid's answer to
/// it, change from one step to the next; so `Simulation::step` bounds the
/// step's own move from its forces and, after the fluid step, from the new
/// pressure gradient and fluid speed (the end velocities themselves where
/// that bound passes 0.9 of a cell), and shortens a step that would move a
/// parcel more than 0.9 of a cell. Without that check (2026-12-20, before it) seeds 1–9 moved a
/// parcel up to 0.66, 1.04, 0.58, 0.50, 1.26, 1.08, 0.60, 0.70 and 0.69
/// cells: floor parcels of the settled bed, at rest before a step of
/// 0.11–0.15 s, at 2–4 cm/s upward after it.
#[test]
fn requested_dt_far_above_the_stable_one_moves_no_parcel_more_than_a_cell_for_any_fill() {
    let mut worst = Vec::new();
    let mut shortened = Vec::new();
    for seed in 1..=9 {
        let (_, _, moved, n) = dt_far_above_stable_seeded(Some(seed));
        worst.push(moved.iter().cloned().fold(0.0, f64::max));
        shortened.push(n);
    }
    eprintln!("largest move per seed 1-9 [cells]: {worst:.2?}; steps shortened: {shortened:?}");
    assert!(
        worst.iter().all(|w| *w < 1.0),
        "largest moves per seed 1-9: {worst:.2?} cells"
    );
    // The check acts: with the one-sided stress force (the default since
    // 2026-12-25) seeds 1–9 had 2, 6, 3, 1, 0, 2, 3, 0 and 2 steps shortened;
    // with the two-sided one, seed 5 moved 1.26 cells without the check.
    assert!(
        shortened.iter().sum::<usize>() > 0,
        "no step shortened on any seed: {shortened:?}"
    );
}

// ---------------------------------------------------------------------------
// A long run.

/// What a long run of a bed at rest measured.
struct LongRun {
    steps: u64,
    /// Largest kinetic energy over steps 1000–2000 and over the last half [J].
    ke_early: f64,
    ke_late: f64,
    /// Largest relative deviation of the solids mass from its start.
    mass_drift: f64,
    /// Largest movement of the bed's top after step 2000 [m].
    top_drift: f64,
}

/// 10⁵ steps of a small bed at rest: 500 µm glass at θp 0.5, 1 cm deep, in a
/// 1 × 1 × 2 cm box of 2 × 2 × 4 cells (5 mm), with the stress, Δt 1 ms
/// (100 s). The kinetic energy is sampled every step, mass and top every
/// 1000 steps. On one thread: the arrays are tiny, and a thread pool's
/// start-up per parallel loop would cost more than the work.
fn long_bed(fluid: Option<FluidSpec>, damping: Option<DampingSpec>) -> (Simulation, LongRun) {
    pool(1).install(|| long_bed_here(fluid, damping))
}

fn long_bed_here(fluid: Option<FluidSpec>, damping: Option<DampingSpec>) -> (Simulation, LongRun) {
    let l = [0.01, 0.01, 0.02];
    let mut s = base_scene(l, [2, 2, 4], fluid);
    s.species = vec![species("glass", 2500.0, 500e-6)];
    s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    s.fills = vec![column_fill(l[0], 0.01, 0.5, Placement::Lattice, 8.0)];
    s.time.max_dt = 1e-3;
    s.damping = damping;
    let mut sim = Simulation::new(&s).unwrap();
    let m0 = sim.solids_mass();
    let steps = 100_000u64;
    let top = |s: &Simulation| s.parcels.pos.iter().map(|x| x[2]).fold(0.0, f64::max);
    let mut r = LongRun {
        steps: 0,
        ke_early: 0.0,
        ke_late: 0.0,
        mass_drift: 0.0,
        top_drift: 0.0,
    };
    let mut top_settled = 0.0;
    run_until(&mut sim, steps as f64 * 1e-3, |s| {
        let k = s.steps;
        if (1000..2000).contains(&k) {
            r.ke_early = r.ke_early.max(kinetic_energy(s));
        }
        if k == 2000 {
            top_settled = top(s);
        }
        if k > steps / 2 {
            r.ke_late = r.ke_late.max(kinetic_energy(s));
        }
        if k % 1000 == 0 {
            r.mass_drift = r.mass_drift.max((s.solids_mass() - m0).abs() / m0);
            if k > 2000 {
                r.top_drift = r.top_drift.max((top(s) - top_settled).abs());
            }
        }
    });
    r.steps = sim.steps;
    eprintln!(
        "long run ({}): {} steps, KE max over steps 1000–2000 {:.3e} J, over the last half {:.3e} J, mass drift {:.1e}, top drift {:.2e} m",
        if sim.fluid.is_some() { "water" } else { "no fluid" },
        r.steps, r.ke_early, r.ke_late, r.mass_drift, r.top_drift
    );
    (sim, r)
}

/// The long run's checks. Reference: nothing changes the solids mass (no
/// parcel may be lost or leave), so it stays at its injected value to
/// round-off (1e-12 relative) at every one of 100 samples; the bed, once
/// settled (the first 1000 steps), is at rest — its kinetic energy may not
/// grow (the largest over the last half of the run at most that over steps
/// 1000–2000) and its top stays where it settled to within 0.1 mm.
fn check_long_run(sim: &Simulation, r: &LongRun, what: &str) {
    assert_eq!(r.steps, 100_000);
    invariants(sim, what);
    assert!(r.mass_drift <= 1e-12, "{what}: mass drift {}", r.mass_drift);
    assert!(
        r.ke_late <= r.ke_early,
        "{what}: KE grew: {} → {} J",
        r.ke_early,
        r.ke_late
    );
    assert!(
        r.top_drift < 1e-4,
        "{what}: the bed's top moved by {} m",
        r.top_drift
    );
}

/// 10⁵ steps of the bed in water (998 kg/m³, 1 mPa s): see [`long_bed`]
/// and [`check_long_run`].
#[test]
fn long_run_in_water_conserves_mass_and_stays_at_rest() {
    let (sim, r) = long_bed(Some(liquid(998.0, 1e-3)), None);
    check_long_run(&sim, &r, "water");
}

/// 10⁵ steps of the bed without a fluid, with the collision damping of
/// glass beads ([`GLASS_DAMPING`]; nothing else dissipates but the walls):
/// see [`long_bed`] and [`check_long_run`].
/// Measured 2026-12-25 with the one-sided stress force (the default since
/// then): kinetic energy max 8.06e-11 J over steps 1000–2000 and 4.2e-15 J
/// over the last half, mass exact, the top moved 0.0145 mm after step 2000
/// (limit 0.1 mm). With the two-sided force (2026-12-20) the top crept up
/// 0.163 mm over 10–85 s at ~4 µm/s, then stopped, and this test was a
/// known failure.
#[test]
fn long_run_without_fluid_conserves_mass_and_stays_at_rest() {
    let (sim, r) = long_bed(None, Some(GLASS_DAMPING));
    check_long_run(&sim, &r, "no fluid");
}
