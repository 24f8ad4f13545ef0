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
use cpfd::theory::interfaces::{fit_speed, line_heights, track_front, Rule, Window};
use cpfd::theory::scene::{column_for_scene, CELLS, SUB_CLASSES};

#[test]
fn davis_interfaces_fall_at_the_polydisperse_theory_speeds() {
    let (scene, _) =
        load_case(std::path::Path::new("cases/ci_settling_davis.toml")).expect("case parses");
    let (points, plateau_small, plateau_large) = match scene.monitors[0].kind {
        MonitorKind::Interfaces {
            points,
            plateau_small,
            plateau_large,
            ..
        } => (points, plateau_small, plateau_large),
        _ => panic!("the first monitor of the case is the interfaces monitor"),
    };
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

    // Theory on the same heights and times, same rule.
    let g = &scene.grid;
    let z = line_heights(g.origin[2], g.origin[2] + g.size[2], points);
    let mut col = column_for_scene(&scene, SUB_CLASSES, CELLS).unwrap();
    let profiles: Vec<[Vec<f64>; 2]> = times
        .iter()
        .map(|&t| {
            col.advance_to(t);
            [0, 1].map(|s| col.species_profile(&z, Some(s)))
        })
        .collect();
    let theory = |s: usize, phi0: f64| {
        let mut it = profiles.iter();
        track_front(
            &times,
            &z,
            |_| it.next().unwrap()[s].clone(),
            &Rule::given(phi0),
        )
    };
    let (tu, zu) = theory(0, plateau_small);
    let (tl, zl) = theory(1, plateau_large);
    // Window: 10–70 % of the drop from the fill height to the final sediment.
    let stress = scene.stress.unwrap();
    let h0 = upper[0];
    let bottom = (plateau_small + plateau_large) * h0 / stress.theta_cp;
    let window = Window::Drop {
        from: 0.1,
        to: 0.7,
        bottom,
    };
    let keep = |t: &[f64], z: &[f64]| -> (Vec<f64>, Vec<f64>) {
        t.iter()
            .zip(z)
            .filter(|(_, z)| z.is_finite())
            .map(|(t, z)| (*t, *z))
            .unzip()
    };
    let (su_t, su_z) = keep(&times, &upper);
    let (sl_t, sl_z) = keep(&times, &lower);
    let sim_up = fit_speed(&su_t, &su_z, window).expect("upper front fitted");
    let sim_low = fit_speed(&sl_t, &sl_z, window).expect("lower front fitted");
    let th_up = fit_speed(&tu, &zu, window).expect("theory upper");
    let th_low = fit_speed(&tl, &zl, window).expect("theory lower");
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
