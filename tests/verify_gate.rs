//! A gate (a solid with `remove_at`) holds a column of particles until its
//! time, then lets it fall: no parcel is below the gate before it opens,
//! parcels reach the floor after it, the step ends exactly on the opening
//! time, no parcel is ever inside a wall, and the solids mass is exact.
//! Reference: conservation and the wall guarantee (method.md §4–5); the free
//! fall below the opened gate reaches the floor within √(2 h / g).

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::{DtLimit, Simulation};

#[test]
fn gate_holds_until_its_time_then_releases_the_column() {
    let (lx, lz) = (0.02, 0.1);
    let mut s = base_scene([lx, lx, lz], [2, 2, 20], None);
    s.species = vec![species("sand", 2650.0, 300e-6)];
    s.stress = Some(hc_stress(100.0, 3.0, 0.6));
    // A 5 mm slab across the column at z = 40–45 mm, removed at 0.1 s.
    let (gate_lo, gate_hi, t_open) = (0.040, 0.045, 0.1);
    s.solids = vec![SolidBody {
        name: "gate".into(),
        shape: Shape::Box {
            min: [0.0, 0.0, gate_lo],
            max: [lx, lx, gate_hi],
        },
        remove_at: Some(t_open),
    }];
    s.fills = vec![Fill {
        species: 0,
        region: Region::Box {
            min: [0.0, 0.0, 0.05],
            max: [lx, lx, 0.08],
        },
        volume_fraction: 0.4,
        velocity: [0.0; 3],
        placement: Placement::Random,
        parcels: ParcelCount::PerCell(8.0),
        tag: 0,
    }];
    s.time.max_dt = 1e-3;
    s.time.end = 0.4;
    let mut sim = Simulation::new(&s).unwrap();
    let mut saw_gate_step = false;
    while !sim.finished() {
        if sim.dt_limit == DtLimit::Gate {
            saw_gate_step = true;
            approx::assert_relative_eq!(sim.time + sim.dt, t_open, max_relative = 1e-12);
        }
        sim.step().unwrap();
        for x in &sim.parcels.pos {
            assert!(
                sim.geo.is_open(*x),
                "parcel inside a wall at t = {}: {x:?}",
                sim.time
            );
            if sim.time < t_open - 1e-12 {
                assert!(
                    x[2] >= gate_hi,
                    "parcel below the closed gate at t = {}: {x:?}",
                    sim.time
                );
            }
        }
    }
    assert!(saw_gate_step, "no step ended on the gate time");
    // Free fall from the gate to the floor takes √(2 · 0.045 / 9.81) ≈ 0.096 s.
    let on_floor = sim.parcels.pos.iter().filter(|x| x[2] < 0.01).count();
    assert!(
        on_floor > sim.parcels.len() / 4,
        "{on_floor} of {} parcels near the floor",
        sim.parcels.len()
    );
    assert_mass_balance(&sim);
}
