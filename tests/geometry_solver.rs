//! Parcels in the solver, in the hopper of docs/case-format.md: placed
//! outside the walls, never inside one at any step while they fall onto the
//! closed gate and slide down the cone, and out through the orifice once the
//! gate is removed (the test calls `Geometry::update` each step, as the
//! solver will). No fluid and no particle stress: this tests the walls, not
//! the granular physics.

use std::path::Path;

use cpfd::scene::ParcelCount;
use cpfd::solver::Simulation;

fn docs_hopper() -> cpfd::scene::Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/case-format.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let rest = &doc[doc
        .find("## A conical hopper with a discharge tube and an orifice gate")
        .unwrap()..];
    let a = rest.find("```toml\n").unwrap() + "```toml\n".len();
    let b = a + rest[a..].find("```").unwrap();
    cpfd::case::parse_case(&rest[a..b], "hopper_example.toml").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn parcels_never_enter_the_hopper_walls_and_leave_when_the_gate_opens() {
    let mut scene = docs_hopper();
    scene.fluid = None;
    scene.stress = None;
    scene.fills[0].parcels = ParcelCount::PerCell(0.25);
    scene.time.end = 0.75;
    let mut sim = Simulation::new(&scene).unwrap_or_else(|e| panic!("{e}"));
    let n0 = sim.parcels.len();
    assert!(n0 > 1000, "{n0} parcels");
    let check = |sim: &Simulation| {
        for (i, x) in sim.parcels.pos.iter().enumerate() {
            let d = sim.geo.solid_distance(*x);
            assert!(
                d > 0.0,
                "step {}: parcel {i} inside a wall at {x:?} (distance {d:e})",
                sim.steps
            );
        }
    };
    check(&sim);
    let mut opened_at = None;
    while !sim.finished() {
        if sim.geo.update(&sim.grid, sim.time) {
            opened_at = Some(sim.time);
        }
        sim.step().unwrap_or_else(|e| panic!("{e}"));
        check(&sim);
        if opened_at.is_none() {
            // The gate holds: nothing below its bottom (z = 10 cm).
            assert!(
                sim.parcels.pos.iter().all(|x| x[2] > 0.1),
                "a parcel passed the closed gate at t = {}",
                sim.time
            );
        }
    }
    let t_open = opened_at.expect("the gate opened");
    assert!((t_open - 0.5).abs() < 2.0 * scene.time.max_dt, "{t_open}");
    let below = sim.parcels.pos.iter().filter(|x| x[2] < 0.08).count();
    assert!(below > 0, "nothing came out of the orifice");
    assert_eq!(sim.balance.parcels_lost, 0);
    assert_eq!(
        sim.parcels.len() as u64 + sim.balance.parcels_exited,
        n0 as u64
    );
    eprintln!(
        "{n0} parcels, {} steps, {below} below the tube after the gate opened at {t_open:.4} s; push {:.2} s",
        sim.steps, sim.timers.push
    );
}
