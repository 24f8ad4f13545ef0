//! Validation (issue 3): bimodal batch sedimentation, the experiment of
//! Davis, Herbolzheimer & Acrivos (1982), in its CI-sized case file
//! `cases/ci_settling_davis.toml`.
//!
//! Reference: the polydisperse hindered-settling theory (MLB with the
//! solver's own hindrance law, Kynch's construction) for the *same* liquid,
//! beads, size distributions and concentrations, solved by the project's
//! finite-volume Kynch column (`cpfd::theory`, checked there against
//! reference/targets.md: 0.193 / 0.545 mm/s for the sieve mid-sizes). Both
//! sides are measured by the same rule — the half-plateau fronts of the
//! cross-section-averaged profiles at the monitor's heights, fitted over the
//! same window — so like is compared with like.
//!
//! Floor (issue 3): both fitted speeds within 10 % of the theory.

use cpfd::case::load_case;
use cpfd::scene::MonitorKind;
use cpfd::solver::Simulation;
use cpfd::theory::scene::compare_fronts;

#[test]
fn davis_interfaces_fall_at_the_polydisperse_theory_speeds() {
    let (scene, _) =
        load_case(std::path::Path::new("cases/ci_settling_davis.toml")).expect("case parses");
    assert!(matches!(
        scene.monitors[0].kind,
        MonitorKind::Interfaces { .. }
    ));
    let mut sim = Simulation::new(&scene).unwrap();
    let cols = sim.monitors.columns();
    assert_eq!(cols[0].0, "fronts_upper");
    assert_eq!(cols[1].0, "fronts_lower");
    let sample = 2.0;
    let (mut times, mut upper, mut lower) = (vec![], vec![], vec![]);
    let mut row = Vec::new();
    let mut next = 0.0;
    while !sim.finished() {
        if sim.time >= next - 1e-9 {
            sim.sample_monitors(&mut row);
            times.push(sim.time);
            upper.push(row[0]);
            lower.push(row[1]);
            next += sample;
        }
        sim.step().expect("step");
    }
    let mass_in = sim.balance.mass_injected;
    approx::assert_relative_eq!(sim.solids_mass(), mass_in, max_relative = 1e-12);
    assert_eq!(sim.balance.parcels_lost, 0);

    let cmp = compare_fronts(&scene, &times, &upper, Some(&lower)).expect("fronts fitted");
    let (sim_up, th_up) = (cmp.run_upper, cmp.theory_upper);
    let (sim_low, th_low) = (cmp.run_lower.unwrap(), cmp.theory_lower.unwrap());
    let err = |s: f64, t: f64| 100.0 * (s - t) / t;
    eprintln!(
        "upper interface: run {:.4} mm/s (r² {:.4}, {} points) vs theory {:.4} mm/s: {:+.2} %",
        sim_up.speed * 1e3,
        sim_up.r2,
        sim_up.points,
        th_up.speed * 1e3,
        err(sim_up.speed, th_up.speed)
    );
    eprintln!(
        "lower interface: run {:.4} mm/s (r² {:.4}, {} points) vs theory {:.4} mm/s: {:+.2} %",
        sim_low.speed * 1e3,
        sim_low.r2,
        sim_low.points,
        th_low.speed * 1e3,
        err(sim_low.speed, th_low.speed)
    );
    assert!(sim_up.points >= 5 && sim_low.points >= 5);
    assert!(err(sim_up.speed, th_up.speed).abs() < 10.0);
    assert!(err(sim_low.speed, th_low.speed).abs() < 10.0);
}
