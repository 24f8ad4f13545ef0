//! The CI-sized hopper (cases/ci_hopper_sand.toml): sand in air settles
//! behind a gate, then discharges through a 1 cm orifice. Checked against
//! the references of ../shared/reference/targets.md ("Hopper discharge"):
//!
//! * before the gate opens, the gas pressure along the axis is the
//!   hydrostatic pressure of *air*, `ρf g (H − z)` above the top's 0 Pa, within 1 %;
//! * the discharge rate is constant while the fill is above one silo
//!   diameter: rates fitted over successive windows differ by less than 5 %;
//! * the rate is within ±20 % of Beverloo with the conical-hopper correction
//!   (Rose & Tanaka): `W = C ρb √g (D0 − k d)^2.5 (tan θ tan φd)^−0.35`,
//!   C 0.58, k 1.5, ρb = 0.64 × 2760 kg/m³, d the case's volume-mean
//!   diameter (364.9 µm, from its sieve curve), θ 30°, φd 45°;
//! * no parcel is ever inside a wall or lost, checked after every step, and
//!   the solids mass balances to round-off;
//! * a cone-shaped depression forms at the top during discharge, and the
//!   sand near the cone's walls moves much slower than at its axis
//!   (`FlowPattern`).
//!
//! The first test (in CI) runs the case until 0.15 s after the gate
//! opens and checks the guarantees and the flow pattern; the air pressure
//! before opening is a test of its own (a KNOWN FAILURE, ≈ 1 min); the
//! next runs the case to its end and checks the discharge targets too, a
//! KNOWN FAILURE at this commit (see its `ignore` reason for the measured
//! numbers) that takes ≈ 10 min. A last one
//! (also a known failure, ≈ 4 min) runs it and `ci_hopper_sand_tall` (the
//! same bin filled almost three times as high) and checks that the rate
//! does not depend on the fill height.

mod common;

use std::path::Path;

const G: f64 = 9.81;

fn beverloo_cone(d0: f64, d: f64) -> f64 {
    let rho_b = 0.64 * 2760.0;
    let w = 0.58 * rho_b * G.sqrt() * (d0 - 1.5 * d).powf(2.5);
    let (theta, phi_d) = (30f64.to_radians(), 45f64.to_radians());
    w * (theta.tan() * phi_d.tan()).powf(-0.35)
}

/// Least-squares slope of `y(t)` [per s].
fn slope(t: &[f64], y: &[f64]) -> f64 {
    let n = t.len() as f64;
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let num: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let den: f64 = t.iter().map(|a| (a - mt) * (a - mt)).sum();
    num / den
}

/// What a hopper run returns: the scene, the summary, the monitor rows
/// (header, values) and the flow pattern.
type HopperRun = (
    cpfd::scene::Scene,
    cpfd::driver::Summary,
    Vec<String>,
    Vec<Vec<f64>>,
    FlowPattern,
);

/// Runs cases/ci_hopper_sand.toml to `end` (None: its own end time),
/// checking after every step that no parcel is inside a wall; returns the
/// scene, the summary and the monitor rows (header, values).
fn run_hopper(end: Option<f64>, tag: &str) -> HopperRun {
    run_hopper_case("ci_hopper_sand.toml", end, tag)
}

/// [`run_hopper`] of another case file in cases/ (the flow pattern is
/// measured with `ci_hopper_sand`'s cone, which its variants share).
fn run_hopper_case(case: &str, end: Option<f64>, tag: &str) -> HopperRun {
    std::env::set_var("HDF5_USE_FILE_LOCKING", "FALSE");
    let case = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases")
        .join(case);
    let (mut scene, text) = cpfd::case::load_case(&case).unwrap_or_else(|e| panic!("{e}"));
    if let Some(e) = end {
        scene.time.end = e;
    }
    let out = std::env::temp_dir().join(format!("cpfd_verify_hopper_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut bad: Vec<String> = Vec::new();
    let mut steps = 0u64;
    let mut pattern = FlowPattern::default();
    let mut check = |sim: &cpfd::solver::Simulation| {
        steps += 1;
        if bad.len() < 5 {
            bad.extend(common::parcel_in_wall(sim));
        }
        pattern.sample(sim);
    };
    let opts = cpfd::driver::RunOptions::default();
    let summary =
        cpfd::driver::run(&scene, &text, &out, &opts, &mut check).unwrap_or_else(|e| panic!("{e}"));
    assert!(bad.is_empty(), "{bad:?}");
    assert!(steps > 100, "{steps}");
    common::assert_no_loss_and_mass_balanced(&summary);

    let (header, rows) = common::read_monitors(&out);
    let _ = std::fs::remove_dir_all(&out);
    (scene, summary, header, rows, pattern)
}

/// The flow pattern of `ci_hopper_sand` (its cone: z 1 – 2.732 cm, radius
/// 5 mm → 1.5 cm; the bin's radius 1.5 cm), as `scripts/hopper_flow.py`
/// measures it: the depth of the surface depression (the 98th percentile of
/// the parcels' heights above the cone in the outer ring r > 1.25 cm minus
/// that in the inner one r < 2.5 mm) just before the gate opens and at the
/// latest step sampled, and there the mean downward speed in the middle
/// 80 % of the cone's height near the axis (r < 0.3 R(z)) and near the
/// wall (0.7 R(z) < r < R(z)).
#[derive(Debug, Default, Clone, Copy)]
struct FlowPattern {
    depression_closed: f64,
    depression: f64,
    axis_speed: f64,
    wall_speed: f64,
    time: f64,
}

impl FlowPattern {
    /// The cone's bottom and top heights and its radii there [m]
    /// (cases/ci_hopper_sand.toml).
    const CONE: (f64, f64, f64, f64) = (0.01, 0.02732, 0.005, 0.015);

    fn sample(&mut self, sim: &cpfd::solver::Simulation) {
        let t = sim.time;
        let closed = t < 0.3 && t + sim.dt >= 0.3;
        // From 0.4 s on, every 10 ms (the percentiles sort the parcels).
        let open = t >= 0.4 && t - self.time >= 0.01;
        if !(closed || open) {
            return;
        }
        let (z0, z1, r0, r1) = Self::CONE;
        let pos = &sim.parcels.pos;
        let vel = &sim.parcels.vel;
        let pct = |mut z: Vec<f64>| -> f64 {
            if z.len() < 5 {
                return f64::NAN;
            }
            z.sort_by(|a, b| a.partial_cmp(b).unwrap());
            z[((z.len() - 1) as f64 * 0.98).round() as usize]
        };
        let ring = |lo: f64, hi: f64| {
            pos.iter()
                .filter(|x| {
                    let r = x[0].hypot(x[1]);
                    x[2] > z1 && r >= lo && r < hi
                })
                .map(|x| x[2])
                .collect::<Vec<f64>>()
        };
        let depth = pct(ring(0.0125, r1)) - pct(ring(0.0, 0.0025));
        if closed {
            self.depression_closed = depth;
            return;
        }
        let (mut axis, mut na, mut wall, mut nw) = (0.0, 0, 0.0, 0);
        for (x, v) in pos.iter().zip(vel.iter()) {
            let h = z1 - z0;
            if x[2] <= z0 + 0.1 * h || x[2] >= z1 - 0.1 * h {
                continue;
            }
            let rz = r0 + (x[2] - z0) / h * (r1 - r0);
            let q = x[0].hypot(x[1]) / rz;
            if q < 0.3 {
                axis -= v[2];
                na += 1;
            } else if q > 0.7 && q < 1.0 {
                wall -= v[2];
                nw += 1;
            }
        }
        self.depression = depth;
        self.axis_speed = axis / na.max(1) as f64;
        self.wall_speed = wall / nw.max(1) as f64;
        self.time = t;
    }
}

/// Reference: the wall guarantee and exact solids mass (method.md §4–5); the
/// gate holds every grain until it opens (0.3 s) and sand leaves through
/// the orifice after it. (Whether the air is hydrostatic before it opens is
/// `hopper_air_is_hydrostatic_before_the_gate_opens`.)
#[test]
fn hopper_gate_holds_then_sand_flows_and_no_parcel_enters_a_wall() {
    let (_, summary, header, rows, pattern) = run_hopper(Some(0.45), "short");
    let col = |name: &str| common::monitor_column(&header, name);
    let (it, iflux) = (col("time"), col("orifice_flux"));
    let before = rows
        .iter()
        .filter(|r| r[it] < 0.3 - 1e-9)
        .map(|r| r[iflux].abs())
        .fold(0.0, f64::max);
    assert_eq!(before, 0.0, "sand crossed the tube below the closed gate");
    let after = -rows.last().unwrap()[iflux];
    eprintln!(
        "discharged by 0.45 s: {after:.5} kg; exited {:.5} kg",
        summary.balance.mass_exited
    );
    assert!(
        after > 1e-3,
        "only {after} kg discharged in 0.15 s after the gate opened"
    );
    assert!(summary.balance.mass_exited > 0.0);
    // Issue 4's flow pattern (targets.md: a cone-shaped depression forms at
    // the top, and the sand near the cone's walls moves much slower than at
    // the centre). Measured by this test at 6471289: the depression 1.9 mm
    // before opening and 6.9 mm at 0.44 s, the wall / axis speed 0.21 (with
    // scripts/hopper_flow.py at 62ca078: 7.0 mm, 0.15–0.17). Required: the
    // depression deepens by at least one cell (2.5 mm), and the wall sand
    // moves at under half the axis speed.
    eprintln!("flow pattern: {pattern:?}");
    assert!(pattern.time > 0.44, "{pattern:?}");
    assert!(
        pattern.depression - pattern.depression_closed >= 2.5e-3,
        "no depression formed: {pattern:?}"
    );
    // The axis must flow at all (measured 0.24 m/s) for the ratio to mean anything.
    assert!(
        pattern.axis_speed > 0.05,
        "the cone's axis is not flowing: {pattern:?}"
    );
    assert!(
        pattern.wall_speed < 0.5 * pattern.axis_speed,
        "the sand at the cone's wall is not much slower than at its axis: {pattern:?}"
    );
}

/// Target (issue 4): before the gate opens, the air is hydrostatic (see
/// `assert_air_is_hydrostatic_before_the_gate`).
#[test]
#[ignore = "KNOWN FAILURE (issue 4, docs/validation/hopper.md): with the one-sided stress force (the default since 2026-12-25) the air at z = 4 cm is -1.06 % from the air column over 0.28-0.30 s (1.25 cm: -0.77 %, 7 cm: -0.07 %, 10 cm: +0.20 %): the Darcy signature of the bed's upper half creeping up at 3-5 um/s; the two-sided force gives -0.23 % (2026-12-25, 2222709); 1 min"]
fn hopper_air_is_hydrostatic_before_the_gate_opens() {
    let (scene, _, header, rows, _) = run_hopper(Some(0.3), "hydrostatic");
    assert_air_is_hydrostatic_before_the_gate(&scene, &header, &rows);
}

#[test]
#[ignore = "KNOWN FAILURE (issue 4, docs/validation/hopper.md): with the one-sided stress force (the default since 2026-12-25) the rate over 0.40-0.895 s (the fill above one diameter) is 0.03384 kg/s, +0.2 % of Beverloo x cone (0.03379), but not steady: windows 0.03684, 0.03351, 0.03253 kg/s, spread 8.9 % (> 5 %), the rate falling as the bin empties. With the two-sided force: steady (spread 3.2 %) but +78 to +87 %; about 10 min"]
fn hopper_discharges_at_a_constant_beverloo_rate() {
    let (_, _, header, rows, _) = run_hopper(None, "full");
    let col = |name: &str| common::monitor_column(&header, name);
    let (it, ih, iflux) = (col("time"), col("in_hopper"), col("orifice_flux"));

    // Discharged mass (downward crossings of the plane in the tube)
    // while the fill is above one silo diameter (3 cm above the cone top,
    // z = 2.732 cm: the bin holds more than the cone plus π R² D ρ).
    let r_bin = 0.015;
    let rho_bulk = 0.64 * 2760.0;
    let cone =
        std::f64::consts::PI * 0.01732 / 3.0 * (0.005f64.powi(2) + 0.005 * r_bin + r_bin * r_bin);
    let m_one_d = rho_bulk * (cone + std::f64::consts::PI * r_bin * r_bin * 2.0 * r_bin);
    let t0 = 0.3 + 0.1; // the gate time, then the start-up transient
    let flowing: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r[it] >= t0 && r[ih] > m_one_d)
        .map(|r| (r[it], -r[iflux]))
        .collect();
    assert!(
        flowing.len() > 20,
        "only {} samples with the fill above one diameter",
        flowing.len()
    );
    let (t_end, _) = *flowing.last().unwrap();
    let windows = 3;
    let span = (t_end - t0) / windows as f64;
    let mut rates = Vec::new();
    for w in 0..windows {
        let (a, bnd) = (t0 + w as f64 * span, t0 + (w + 1) as f64 * span);
        let (t, m): (Vec<f64>, Vec<f64>) = flowing
            .iter()
            .filter(|(t, _)| *t >= a && *t <= bnd)
            .copied()
            .unzip();
        rates.push(slope(&t, &m));
    }
    let all: (Vec<f64>, Vec<f64>) = flowing.iter().copied().unzip();
    let rate = slope(&all.0, &all.1);
    let spread = rates.iter().fold(0.0f64, |m, r| m.max((r - rate).abs())) / rate;
    let w_bev = beverloo_cone(0.01, 364.9e-6);
    eprintln!(
        "discharge {t0:.2}–{t_end:.2} s: rate {rate:.5} kg/s, windows {rates:?}, spread {:.2} %, Beverloo (cone) {w_bev:.5} kg/s ({:+.1} %)",
        100.0 * spread,
        100.0 * (rate / w_bev - 1.0)
    );
    assert!(
        spread < 0.05,
        "window rates {rates:?} differ from the mean {rate} by {:.1} %",
        100.0 * spread
    );
    assert!(
        (rate / w_bev - 1.0).abs() < 0.2,
        "rate {rate} kg/s vs Beverloo {w_bev} kg/s"
    );
}

/// Least-squares rate [kg/s] of the discharged mass (`-orifice_flux`) over
/// `lo`–`hi` s from the monitor rows.
fn rate_between(header: &[String], rows: &[Vec<f64>], lo: f64, hi: f64) -> f64 {
    let col = |name: &str| common::monitor_column(header, name);
    let (it, iflux) = (col("time"), col("orifice_flux"));
    let (t, m): (Vec<f64>, Vec<f64>) = rows
        .iter()
        .filter(|r| r[it] >= lo - 1e-9 && r[it] <= hi + 1e-9)
        .map(|r| (r[it], -r[iflux]))
        .unzip();
    assert!(t.len() > 10, "{} samples in {lo}-{hi} s", t.len());
    slope(&t, &m)
}

/// Reference: a granular discharge rate does not depend on the fill height
/// once the fill is over about 1.2 silo diameters (targets.md, "Hopper
/// discharge"; Beverloo's law has no height in it; in a bin the wall
/// friction carries the weight of the sand above a few diameters, Janssen).
/// `ci_hopper_sand` holds 5.0 cm (1.7 bin diameters) of fill above its cone,
/// `ci_hopper_sand_tall` 14.8 cm (4.9) in the same bin; over 0.35–0.45 s
/// (the fill of the shorter still above 1.5 diameters) the two rates must
/// agree within 10 % (the steadiness target's 5 % per window, twice, for
/// two independent runs; their parcel noise is about 1.3 %, the seed
/// ladder of docs/accuracy-vs-cost.md).
#[test]
#[ignore = "KNOWN FAILURE (issue 4, docs/validation/hopper.md): 0.03710 kg/s (ci_hopper_sand) against 0.06929 kg/s (ci_hopper_sand_tall) over 0.35-0.45 s, +86.8 %: the rate grows with the fill as a liquid's would (about as its square root); at rest the stress at the tall fill's base is 3.4 kPa, 1.3 x the sand's weight and 4.3 x Janssen's 0.79 kPa (2026-12-25, 56771d8); about 4 min"]
fn hopper_rate_does_not_depend_on_the_fill_height() {
    let mut rates = Vec::new();
    for (case, tag) in [
        ("ci_hopper_sand.toml", "height_short"),
        ("ci_hopper_sand_tall.toml", "height_tall"),
    ] {
        let (_, _, header, rows, _) = run_hopper_case(case, Some(0.45), tag);
        let rate = rate_between(&header, &rows, 0.35, 0.45);
        eprintln!("{case}: {rate:.5} kg/s over 0.35-0.45 s");
        rates.push(rate);
    }
    let change = rates[1] / rates[0] - 1.0;
    assert!(
        change.abs() < 0.10,
        "the taller fill discharges at {:.5} kg/s against {:.5} kg/s ({:+.1} %)",
        rates[1],
        rates[0],
        100.0 * change
    );
}

/// Target: before the gate opens, the gas pressure along the axis is the
/// hydrostatic pressure of *air*, `ρf g (H − z)` above the top's 0 Pa, within
/// 1 % (targets.md, "Hopper discharge"), as the mean of the monitor over the
/// last 20 ms before the gate time (0.3 s).
fn assert_air_is_hydrostatic_before_the_gate(
    scene: &cpfd::scene::Scene,
    header: &[String],
    rows: &[Vec<f64>],
) {
    let col = |name: &str| common::monitor_column(header, name);
    let it = col("time");
    let t_open = 0.3;
    let h_top = scene.grid.origin[2] + scene.grid.size[2];
    let rho_f = scene.fluid.unwrap().density;
    for (name, z) in [
        ("p_z1_25cm", 0.0125),
        ("p_z4cm", 0.04),
        ("p_z7cm", 0.07),
        ("p_z10cm", 0.10),
    ] {
        let ip = col(name);
        let before: Vec<f64> = rows
            .iter()
            .filter(|r| r[it] > t_open - 0.02 && r[it] < t_open - 1e-9)
            .map(|r| r[ip])
            .collect();
        assert!(!before.is_empty());
        let p = before.iter().sum::<f64>() / before.len() as f64;
        let hydro = rho_f * G * (h_top - z);
        let err = (p - hydro) / hydro;
        eprintln!(
            "pressure at z = {z} m before opening: {p:.5} Pa, air column {hydro:.5} Pa ({:+.2} %)",
            100.0 * err
        );
        assert!(
            err.abs() < 0.01,
            "{name}: {p} Pa vs {hydro} Pa ({:+.2} %)",
            100.0 * err
        );
    }
}
