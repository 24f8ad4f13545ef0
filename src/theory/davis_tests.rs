//! The bimodal case of Davis, Herbolzheimer & Acrivos (1982) against
//! reference/targets.md ("Bimodal sedimentation"), and the theory table of
//! docs/validation/sedimentation-theory.md, printed by
//! `cargo test --lib theory::davis_tests -- --ignored --nocapture --test-threads 1`
//! (about a minute; the fast tests run without `--ignored`).

use super::column::Column;
use super::interfaces::{fit_speed, line_heights, track_front, Rule, SpeedFit, Window};
use super::kynch::{discretize, Component, Kynch};
use super::mlb::{Class, Drag, Law, Model};
use crate::scene::{Basis, Hindrance, SizeDistribution};

// Liquid and beads of the experiment (targets.md).
const RHO_F: f64 = 992.0; // kg/m³
const MU: f64 = 0.0667; // Pa s
const G: f64 = 9.81; // m/s²
const RHO_SMALL: f64 = 2440.0; // kg/m³
const RHO_LARGE: f64 = 2990.0; // kg/m³
const D_SMALL: (f64, f64) = (125e-6, 150e-6); // m, sieve range
const D_LARGE: (f64, f64) = (177e-6, 219e-6); // m, sieve range
const PHI_SMALL: f64 = 0.03;
const PHI_LARGE: f64 = 0.01;
// Not from the paper: the speeds do not depend on them (self-similar fronts;
// θcp only sets the sediment). Suspension height 30 cm, sediment packing 0.6.
const H0: f64 = 0.3; // m
const THETA_CP: f64 = 0.6;

fn model(law: Law) -> Model {
    Model {
        liquid_density: RHO_F,
        viscosity: MU,
        gravity: G,
        law,
        drag: Drag::Stokes,
    }
}

fn component(d: f64, density: f64, phi0: f64, species: usize) -> Component {
    Component {
        class: Class {
            diameter: d,
            density,
        },
        phi0,
        species,
    }
}

/// Sieve mid-sizes 137.5 / 198 µm, as targets.md computed its table.
fn mid_sizes() -> Vec<Component> {
    vec![
        component(0.5 * (D_SMALL.0 + D_SMALL.1), RHO_SMALL, PHI_SMALL, 0),
        component(0.5 * (D_LARGE.0 + D_LARGE.1), RHO_LARGE, PHI_LARGE, 1),
    ]
}

/// Sizes uniform in each sieve range (method.md §6), K sub-classes each.
fn distributed(k: usize, basis: Basis) -> Vec<Component> {
    let uniform = |(min, max)| SizeDistribution::Uniform { min, max, basis };
    let mut c = discretize(&uniform(D_SMALL), RHO_SMALL, PHI_SMALL, 0, k);
    c.extend(discretize(&uniform(D_LARGE), RHO_LARGE, PHI_LARGE, 1, k));
    c
}

/// Sample heights of the detection: a line monitor with 0.5 mm spacing.
fn heights() -> Vec<f64> {
    line_heights(0.0, H0, 601)
}

/// Fit window: 10–70 % of the drop to the final sediment height φ0 h0 / θcp.
const WINDOW: Window = Window::Drop {
    from: 0.1,
    to: 0.7,
    bottom: (PHI_SMALL + PHI_LARGE) * H0 / THETA_CP,
};

/// Upper and lower interface speeds as a measurement would report them: the
/// half-plateau rule on the Kynch profile at 201 times, fit over [`WINDOW`].
fn detected(k: &Kynch) -> (SpeedFit, SpeedFit) {
    let heights = heights();
    let times: Vec<f64> = (0..=200).map(|i| k.end_time() * i as f64 / 200.0).collect();
    let window = WINDOW;
    let fit = |species, phi0| {
        k.detected_front_speed(species, &heights, &times, &Rule::given(phi0), window)
            .expect("front detected")
    };
    (fit(0, PHI_SMALL), fit(1, PHI_LARGE))
}

const MM: f64 = 1e3; // m/s → mm/s

#[test]
fn mid_size_interfaces_match_targets_md() {
    // targets.md (computed with MLB n = 4.65, Davis et al. 1982 properties):
    // upper 0.193 mm/s (1.16 cm/min) at φ1* ≈ 0.031, lower 0.545 mm/s (3.27 cm/min).
    for law in [
        Law::Exponent(4.65),
        Law::Solver(Hindrance::GidaspowEttehadieh),
    ] {
        let k = Kynch::new(&model(law), &mid_sizes(), H0, THETA_CP).unwrap();
        let (upper, lower) = (k.interfaces()[0].speed, k.interfaces()[1].speed);
        let phi1_star = k.zones()[1].phi[0];
        assert!((upper * MM - 0.193).abs() <= 5e-4, "upper {}", upper * MM);
        assert!((upper * 6000.0 - 1.16).abs() <= 5e-3);
        assert!((lower * MM - 0.545).abs() <= 5e-4, "lower {}", lower * MM);
        assert!((lower * 6000.0 - 3.27).abs() <= 5e-3);
        assert!((phi1_star - 0.031).abs() <= 5e-4, "φ1* {phi1_star}");
        // The lower interface is the large beads' velocity in the mixture.
        assert_eq!(lower, k.zones()[2].velocity[1]);
        assert_eq!(k.interfaces()[1].class, 1);
    }
}

#[test]
fn detection_and_fit_are_unbiased_on_sharp_fronts() {
    // One size per species: the fronts are steps; the rule must return the
    // Kynch speeds up to the 0.5 mm sampling.
    let k = Kynch::new(&model(Law::Exponent(4.65)), &mid_sizes(), H0, THETA_CP).unwrap();
    let (up, low) = detected(&k);
    approx::assert_relative_eq!(up.speed, k.interfaces()[0].speed, max_relative = 2e-3);
    approx::assert_relative_eq!(low.speed, k.interfaces()[1].speed, max_relative = 2e-3);
    assert!(up.r2 > 0.9999 && low.r2 > 0.9999);
}

/// The same measurement on the finite-volume column with `cells` cells,
/// sampled every `t_end / 100` up to `t_end`.
fn detected_fv(m: &Model, c: &[Component], cells: usize, t_end: f64) -> (SpeedFit, SpeedFit) {
    let heights = heights();
    let times: Vec<f64> = (0..=100).map(|i| t_end * i as f64 / 100.0).collect();
    let mut col = Column::new(m, c, H0, THETA_CP, cells);
    let mut profiles = Vec::with_capacity(times.len());
    for &t in &times {
        col.advance_to(t);
        profiles.push([0, 1].map(|s| col.species_profile(&heights, Some(s))));
    }
    let fit = |s: usize, phi0| {
        let mut it = profiles.iter();
        let (t, z) = track_front(
            &times,
            &heights,
            |_| it.next().expect("one profile per time")[s].clone(),
            &Rule::given(phi0),
        );
        fit_speed(&t, &z, WINDOW).expect("front detected")
    };
    (fit(0, PHI_SMALL), fit(1, PHI_LARGE))
}

/// Time span of the detection: the upper front has passed 70 % of its drop.
fn t_end(mid: &Kynch) -> f64 {
    0.8 * mid.end_time()
}

#[test]
fn column_reproduces_the_kynch_solution() {
    // Two sharp fronts (mid sizes): speeds, φ1* and the sediment.
    let m = model(Law::Exponent(4.65));
    let k = Kynch::new(&m, &mid_sizes(), H0, THETA_CP).unwrap();
    let (up, low) = detected_fv(&m, &mid_sizes(), 300, t_end(&k));
    approx::assert_relative_eq!(up.speed, k.interfaces()[0].speed, max_relative = 2e-3);
    approx::assert_relative_eq!(low.speed, k.interfaces()[1].speed, max_relative = 2e-3);
    let mut col = Column::new(&m, &mid_sizes(), H0, THETA_CP, 300);
    let t = 300.0;
    col.advance_to(t);
    let z_mid = H0 - 0.5 * (k.interfaces()[0].speed + k.interfaces()[1].speed) * t;
    let phi1 = col.profile(&[z_mid])[0][0];
    approx::assert_relative_eq!(phi1, k.zones()[1].phi[0], max_relative = 1e-3);
    let total = col.species_profile(&heights(), None);
    let top = super::interfaces::sediment_top(&heights(), &total, 0.04, THETA_CP, 3).unwrap();
    assert!(
        (top - k.sediment_height(t)).abs() < 2.0 * H0 / 300.0,
        "{top}"
    );
    // Four classes (K = 2): the thin, concentrated small-only zones.
    let c = distributed(2, Basis::Number);
    let k = Kynch::new(&m, &c, H0, THETA_CP).unwrap();
    let mut col = Column::new(&m, &c, H0, THETA_CP, 1500);
    col.advance_to(t);
    let s = k.interfaces();
    let z2 = H0 - 0.5 * (s[1].speed + s[2].speed) * t; // middle of zone 2
    let p = col.profile(&[z2]);
    // Zone 2 holds the two small sub-classes only.
    for (fv, exact) in p.iter().zip(&k.zones()[2].phi).take(2) {
        approx::assert_relative_eq!(fv[0], *exact, max_relative = 2e-3);
    }
    for (a, c) in col.inventory().iter().zip(&c) {
        approx::assert_relative_eq!(*a, c.phi0 * H0, max_relative = 1e-12);
    }
}

#[test]
fn size_spread_converges_in_k() {
    // Sizes uniform by number in each sieve range, K sub-classes per species.
    // The piecewise-constant construction exists only for K ≲ 16 (kynch.rs
    // doc); the finite-volume column is used at every K.
    let m = model(Law::Solver(Hindrance::GidaspowEttehadieh));
    let mid = Kynch::new(&m, &mid_sizes(), H0, THETA_CP).unwrap();
    println!("\nGidaspow–Ettehadieh, sizes uniform by number; mm/s");
    println!(
        "{:>3} | {:>7} {:>7} | {:>7} {:>7} | {:>15} {:>15}",
        "K", "FV up", "FV low", "Ky up", "Ky low", "small fronts", "large fronts"
    );
    let mut fv = Vec::new();
    for k in [2, 4, 8, 16, 32] {
        let c = distributed(k, Basis::Number);
        let (u, l) = detected_fv(&m, &c, 300, t_end(&mid));
        let staircase = match Kynch::new(&m, &c, H0, THETA_CP) {
            Ok(sol) => {
                let (ku, kl) = detected(&sol);
                let (s0, s1) = sol.front_speeds(0).unwrap();
                let (l0, l1) = sol.front_speeds(1).unwrap();
                format!(
                    "{:>7.4} {:>7.4} | {:>7.4}–{:<7.4} {:>7.4}–{:<7.4}",
                    ku.speed * MM,
                    kl.speed * MM,
                    s0 * MM,
                    s1 * MM,
                    l0 * MM,
                    l1 * MM
                )
            }
            Err(e) => format!("none: {e}"),
        };
        println!(
            "{k:>3} | {:>7.4} {:>7.4} | {staircase}",
            u.speed * MM,
            l.speed * MM
        );
        fv.push((u.speed, l.speed));
    }
    println!("(FV: 300 cells; Ky: piecewise-constant Kynch; fronts: slowest–fastest sub-class)");
    // 16 → 32 sub-classes changes the detected speeds by less than 0.1 %.
    let (a, b) = (fv[fv.len() - 2], fv[fv.len() - 1]);
    assert!(((a.0 - b.0) / b.0).abs() < 1e-3 && ((a.1 - b.1) / b.1).abs() < 1e-3);
}

#[test]
#[ignore = "about a minute: prints the table of docs/validation/sedimentation-theory.md"]
fn print_theory_table() {
    println!("\nDavis et al. (1982) bimodal case, theory speeds in mm/s");
    println!("mid: sieve mid-sizes, piecewise-constant Kynch (exact)");
    println!("FV n/v: sizes uniform by number/volume, K = 16, finite volumes, half-plateau rule");
    println!(
        "{:<34} {:>7} {:>7} {:>7} | {:>15} {:>15} {:>15}",
        "hindrance (n)", "upper", "φ1*", "lower", "n 600c up/low", "n 1200c", "v 1200c"
    );
    for h in [
        Hindrance::GidaspowEttehadieh,
        Hindrance::RichardsonZaki,
        Hindrance::BarneaMizrahi,
    ] {
        let law = Law::Solver(h);
        let m = model(law);
        let mid = Kynch::new(&m, &mid_sizes(), H0, THETA_CP).unwrap();
        let num = distributed(16, Basis::Number);
        let vol = distributed(16, Basis::Volume);
        let pair =
            |(u, l): (SpeedFit, SpeedFit)| format!("{:.4}/{:.4}", u.speed * MM, l.speed * MM);
        let n = law.exponent().map_or(
            format!("n(0.04) = {:.1}", law.effective_exponent(0.04)),
            |n| format!("n = {n}"),
        );
        println!(
            "{:<34} {:>7.4} {:>7.4} {:>7.4} | {:>15} {:>15} {:>15}",
            format!("{h:?} ({n})"),
            mid.interfaces()[0].speed * MM,
            mid.zones()[1].phi[0],
            mid.interfaces()[1].speed * MM,
            pair(detected_fv(&m, &num, 600, t_end(&mid))),
            pair(detected_fv(&m, &num, 1200, t_end(&mid))),
            pair(detected_fv(&m, &vol, 1200, t_end(&mid))),
        );
    }
    let mut sn = model(Law::Solver(Hindrance::GidaspowEttehadieh));
    sn.drag = Drag::SchillerNaumann;
    let k = Kynch::new(&sn, &mid_sizes(), H0, THETA_CP).unwrap();
    println!(
        "GidaspowEttehadieh with Schiller–Naumann, mid sizes: upper {:.4}, lower {:.4}",
        k.interfaces()[0].speed * MM,
        k.interfaces()[1].speed * MM
    );
}
