//! Model only what the scene requires (issue 7): a stage the scene does not
//! ask for spends no time at all — its timer in `summary.json`'s
//! `stage_seconds` is exactly zero — while the stages it does ask for are
//! timed (non-zero), so the zeros are not an untimed stage's.
//!
//! Reference: the stages of a step (src/solver/mod.rs): the fluid predictor
//! and pressure correction run only with a `[fluid]`, the implicit stress
//! solve (`packing`; friction runs inside the stress's force kernel and
//! needs a stress) only with a `[stress]`, the monitors only with
//! `[[monitor]]`s.

mod common;
use common::*;
use cpfd::driver::{self, RunOptions};
use cpfd::scene::*;

/// A small bed of 500 µm glass settling in a 2 × 2 × 8-cell box for 0.1 s,
/// run through the driver; returns `summary.json`'s `stage_seconds`.
fn stage_seconds(fluid: bool, stress: bool, monitors: bool) -> serde_json::Value {
    let fl = fluid.then(|| liquid(998.0, 1e-3));
    let mut s = base_scene([0.01, 0.01, 0.04], [2, 2, 8], fl);
    s.species = vec![species("glass", 2500.0, 500e-6)];
    if stress {
        s.stress = Some(hc_stress(10.0, 3.0, 0.6));
    }
    s.fills = vec![column_fill(0.01, 0.02, 0.3, Placement::Lattice, 8.0)];
    s.time.end = 0.1;
    if monitors {
        s.monitors = vec![MonitorSpec {
            name: "bed".into(),
            kind: MonitorKind::SolidsMass {
                min: [0.0; 3],
                max: [0.01, 0.01, 0.01],
                species: None,
            },
        }];
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    driver::run(&s, "", &out, &RunOptions::default(), &mut |_| {}).expect("run");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    eprintln!(
        "fluid {fluid}, stress {stress}, monitors {monitors}: {}",
        v["stage_seconds"]
    );
    v["stage_seconds"].clone()
}

fn secs(v: &serde_json::Value, stage: &str) -> f64 {
    v[stage]
        .as_f64()
        .unwrap_or_else(|| panic!("no stage `{stage}`"))
}

#[test]
fn a_case_without_fluid_spends_no_time_in_the_fluid_stages() {
    let t = stage_seconds(false, true, false);
    assert_eq!(secs(&t, "fluid"), 0.0);
    assert_eq!(secs(&t, "pressure"), 0.0);
    assert_eq!(secs(&t, "monitors"), 0.0);
    for stage in ["mapping", "packing", "forces", "push"] {
        assert!(secs(&t, stage) > 0.0, "{stage} not timed");
    }
}

#[test]
fn a_case_without_stress_and_friction_spends_no_time_in_the_stress_solve() {
    let t = stage_seconds(true, false, true);
    assert_eq!(secs(&t, "packing"), 0.0);
    for stage in ["mapping", "forces", "fluid", "pressure", "push", "monitors"] {
        assert!(secs(&t, stage) > 0.0, "{stage} not timed");
    }
    // Neither fluid nor stress: only mapping, forces (gravity) and the move.
    let t = stage_seconds(false, false, false);
    for stage in ["packing", "fluid", "pressure", "monitors"] {
        assert_eq!(secs(&t, stage), 0.0, "{stage}");
    }
}
