//! The exporters write input the other codes accept: where the codes are
//! installed (scripts/install-external.sh) these tests run blockMesh,
//! MPPICFoam and LIGGGHTS for a few steps on the exported cases; where they
//! are not, they say so and check only the files.

use compare::meta::ExportMeta;
use compare::{foam, liggghts, mppic, profiles};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(rel: &str) -> cpfd::scene::Scene {
    cpfd::case::load_case(&root().join(rel)).unwrap().0
}

const BIMODAL: &str = "external/compare/tests/cases/settling_bimodal_small.toml";
const CI: &str = "cases/ci_settling_short.toml";

/// Runs `script` with bash in `dir` after sourcing scripts/openfoam-env.sh.
fn sh(dir: &Path, script: &str) -> (bool, String) {
    let env = root().join("scripts/openfoam-env.sh");
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!("source '{}' && {script}", env.display()))
        .current_dir(dir)
        .output()
        .expect("bash runs");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}

fn installed(cmd: &str) -> bool {
    let ok = sh(&root(), &format!("command -v {cmd} >/dev/null")).0;
    if !ok {
        eprintln!("SKIPPED running {cmd}: not installed (scripts/install-external.sh installs it)");
    }
    ok
}

fn total_volume(rows: &[profiles::Row], meta: &ExportMeta, t: f64, s: usize) -> f64 {
    profiles::solids_volume(rows, &meta.profile, t, s)
}

#[test]
fn mppic_initial_parcels_are_cpfds_own() {
    let scene = load(CI);
    let dir = tempfile::tempdir().unwrap();
    mppic::export(&scene, dir.path(), &mppic::Options::default()).unwrap();
    let sim = cpfd::solver::Simulation::new(&scene).unwrap();
    let p = &sim.parcels;
    let cloud = dir.path().join("0/lagrangian/kinematicCloud");
    let pos = foam::read_list(&cloud.join("positions"), 2, 4).unwrap();
    let d = foam::read_scalars(&cloud.join("d")).unwrap();
    let n = foam::read_scalars(&cloud.join("nParticle")).unwrap();
    let ty = foam::read_scalars(&cloud.join("typeId")).unwrap();
    assert_eq!(pos.len(), p.len());
    for i in 0..p.len() {
        assert_eq!(&pos[i][..3], &p.pos[i][..], "parcel {i} position");
        // The cell label is the cell that holds the position (blockMesh order).
        let c = sim.grid.cell(
            (p.pos[i][0] / sim.grid.h[0]) as usize,
            (p.pos[i][1] / sim.grid.h[1]) as usize,
            ((p.pos[i][2] / sim.grid.h[2]) as usize).min(sim.grid.n[2] - 1),
        );
        assert_eq!(pos[i][3] as usize, c, "parcel {i} cell");
        assert_eq!(d[i], p.diameter[i]);
        assert_eq!(n[i], p.np[i]);
        assert_eq!(ty[i] as u32, p.species[i]);
    }
    let meta = ExportMeta::read(dir.path()).unwrap();
    assert_eq!(meta.parcels, p.len());
    assert_eq!(meta.cells, 320);
    assert_eq!(meta.steps, 1000);
    let text =
        std::fs::read_to_string(dir.path().join("constant/kinematicCloudProperties")).unwrap();
    for key in [
        "WenYuDrag",
        "gravity;",
        "packingModel implicit;",
        "type HarrisCrighton;",
        "alphaPacked 0.6;",
        "pSolid 10;",
        "beta 3;",
        "eps 1e-7;",
        "type escape;",
        "alphaMax 0.9;",
    ] {
        assert!(text.contains(key), "kinematicCloudProperties lacks `{key}`");
    }
}

/// Exports `case`, runs blockMesh and MPPICFoam on it, returns the folder.
fn run_mppic(
    case: &str,
    opt: mppic::Options,
) -> Option<(tempfile::TempDir, ExportMeta, Vec<profiles::Row>)> {
    let scene = load(case);
    let dir = tempfile::tempdir().unwrap();
    let meta = mppic::export(&scene, dir.path(), &opt).unwrap();
    if !installed("blockMesh") || !installed("MPPICFoam") {
        return None;
    }
    let (ok, log) = sh(dir.path(), "blockMesh");
    assert!(ok, "blockMesh failed:\n{log}");
    assert!(log.contains(&format!("nCells: {}", meta.cells)), "{log}");
    let (ok, log) = sh(dir.path(), "MPPICFoam");
    assert!(ok, "MPPICFoam failed:\n{log}");
    assert!(
        log.contains(&format!(
            "Current number of parcels       = {}",
            meta.parcels
        )),
        "MPPICFoam did not read the {} parcels:\n{log}",
        meta.parcels
    );
    let rows = mppic::profiles(dir.path()).unwrap();
    Some((dir, meta, rows))
}

#[test]
fn mppic_runs_the_ci_settling_case_for_a_few_steps() {
    let opt = mppic::Options {
        end: Some(0.005),
        write_interval: Some(0.005),
        ..Default::default()
    };
    let Some((_dir, meta, rows)) = run_mppic(CI, opt) else {
        return;
    };
    assert_eq!(meta.steps, 5);
    let times: Vec<f64> = {
        let mut t: Vec<f64> = rows.iter().map(|r| r.time).collect();
        t.dedup();
        t
    };
    assert_eq!(times, vec![0.0, 0.005]);
    // Closed bottom, nothing reaches the top in 5 ms: solids volume conserved.
    let v0 = total_volume(&rows, &meta, 0.0, 0);
    let v1 = total_volume(&rows, &meta, 0.005, 0);
    assert!((v1 / v0 - 1.0).abs() < 1e-9, "{v0} → {v1}");
    // θ = 0.1 below 8 cm at the start.
    assert!((v0 - 0.1 * 0.02 * 0.02 * 0.08).abs() < 1e-12);
}

#[test]
fn mppic_runs_the_bimodal_case_with_implicit_packing() {
    let opt = mppic::Options {
        packing: mppic::Packing::Implicit,
        end: Some(0.01),
        ..Default::default()
    };
    let Some((_dir, meta, rows)) = run_mppic(BIMODAL, opt) else {
        return;
    };
    assert_eq!(meta.species, vec!["small_glass", "large_glass"]);
    for (s, theta) in [(0, 0.03), (1, 0.01)] {
        let v0 = total_volume(&rows, &meta, 0.0, s);
        let v1 = total_volume(&rows, &meta, 0.01, s);
        assert!((v0 - theta * 1e-5).abs() < 1e-15, "species {s}: {v0}");
        assert!((v1 / v0 - 1.0).abs() < 1e-9, "species {s}: {v0} → {v1}");
    }
}

#[test]
fn liggghts_runs_both_settling_cases_for_a_few_steps() {
    for (case, particles) in [(CI, 500), (BIMODAL, 800)] {
        let scene = load(case);
        let dir = tempfile::tempdir().unwrap();
        let probe = liggghts::export(&scene, dir.path(), &liggghts::Options::default()).unwrap();
        let opt = liggghts::Options {
            target_particles: particles,
            end: Some(20.0 * probe.dt),
            write_interval: Some(10.0 * probe.dt),
            ..Default::default()
        };
        let meta = liggghts::export(&scene, dir.path(), &opt).unwrap();
        assert_eq!(meta.steps, 20);
        // The placement holds the fill's volume fraction.
        let placed: f64 = std::fs::read_to_string(dir.path().join("particles.data"))
            .unwrap()
            .split("Atoms")
            .nth(1)
            .unwrap()
            .lines()
            .filter_map(|l| {
                l.split_whitespace()
                    .nth(2)
                    .map(|d| d.parse::<f64>().unwrap())
            })
            .map(|d| std::f64::consts::PI / 6.0 * d * d * d)
            .sum();
        let fills: f64 = scene
            .fills
            .iter()
            .map(|f| {
                let (lo, hi) = f.region.bounds();
                f.volume_fraction * (hi[2] - lo[2])
            })
            .sum();
        let expect = fills * meta.profile.area;
        assert!(
            (placed / expect - 1.0).abs() < 0.05,
            "{case}: {placed} vs {expect}"
        );
        if !installed("liggghts") {
            continue;
        }
        let (ok, log) = sh(
            dir.path(),
            "liggghts -in in.liggghts -log log.liggghts -screen none -nocite",
        );
        let lg = std::fs::read_to_string(dir.path().join("log.liggghts")).unwrap_or_default();
        assert!(ok, "{case}: LIGGGHTS failed:\n{log}\n{lg}");
        assert!(lg.contains("Loop time of"), "{lg}");
        assert!(!lg.contains("ERROR"), "{lg}");
        let rows = liggghts::profiles(dir.path()).unwrap();
        let mut times: Vec<f64> = rows.iter().map(|r| r.time).collect();
        times.dedup();
        assert_eq!(times.len(), 3, "{case}: {times:?}");
        for s in 0..scene.species.len() {
            let v0 = total_volume(&rows, &meta, times[0], s);
            let v1 = total_volume(&rows, &meta, times[2], s);
            assert!(
                v0 > 0.0 && (v1 / v0 - 1.0).abs() < 1e-12,
                "{case} species {s}: {v0} → {v1}"
            );
        }
    }
}

#[test]
fn unsupported_scenes_are_refused_with_a_reason() {
    let mut scene = load(CI);
    scene.solids.push(cpfd::scene::SolidBody {
        name: "block".into(),
        shape: cpfd::scene::Shape::Box {
            min: [0.0, 0.0, 0.0],
            max: [0.01, 0.01, 0.01],
        },
        remove_at: None,
    });
    let dir = tempfile::tempdir().unwrap();
    let e = mppic::export(&scene, dir.path(), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("internal solid"), "{e}");
    let e = liggghts::export(&scene, dir.path(), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("internal solid"), "{e}");
    let mut scene = load(CI);
    scene.fluid = None;
    let e = mppic::export(&scene, dir.path(), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("[fluid]"), "{e}");
    let mut scene = load(CI);
    scene.gravity = [1.0, 0.0, -9.81];
    let e = liggghts::export(&scene, dir.path(), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("gravity"), "{e}");
}

#[test]
fn two_fluid_runs_the_bimodal_case_for_a_few_steps() {
    let scene = load(BIMODAL);
    let dir = tempfile::tempdir().unwrap();
    let opt = compare::twofluid::Options {
        end: Some(0.02),
        write_interval: Some(0.01),
        ..Default::default()
    };
    let meta = compare::twofluid::export(&scene, dir.path(), &opt).unwrap();
    assert_eq!(meta.cells, 160);
    // The initial phase fractions are the fills'.
    let rows0 = compare::twofluid::profiles(dir.path()).unwrap();
    assert_eq!(rows0.len(), 2 * 40);
    for r in &rows0 {
        let want = [0.03, 0.01][r.species];
        assert!((r.volume_fraction - want).abs() < 1e-12, "{r:?}");
    }
    if !installed("multiphaseEulerFoam") {
        return;
    }
    let (ok, log) = sh(dir.path(), "blockMesh && multiphaseEulerFoam");
    assert!(ok, "multiphaseEulerFoam failed:\n{log}");
    let rows = compare::twofluid::profiles(dir.path()).unwrap();
    let mut times: Vec<f64> = rows.iter().map(|r| r.time).collect();
    times.dedup();
    assert_eq!(times, vec![0.0, 0.01, 0.02]);
    for s in 0..2 {
        let v0 = total_volume(&rows, &meta, 0.0, s);
        let v1 = total_volume(&rows, &meta, 0.02, s);
        assert!((v1 / v0 - 1.0).abs() < 1e-4, "species {s}: {v0} → {v1}");
    }
}

/// multiphaseEulerFoam settles the Davis bimodal case (`cases/ci_settling_davis.toml`,
/// 100 s, about 15 s of one core) with both fronts within 5 % of the case's
/// MLB/Kynch theory (`cpfd::theory`, the reference `cpfd-compare fronts`
/// fits against; the compass asks interfaces within 5 % of theory). Until
/// 2026-12-25 the export's drag (`WenYu` inside `blended`, αf² too weak) and
/// v1912's MULES local-extrema bounds (which choke each phase's drift flux)
/// gave −31 / −43 %; with this export they are +2.4 / +0.5 % (2026-12-25).
#[test]
fn two_fluid_settles_the_davis_case_at_the_theory_speeds() {
    let scene = load("cases/ci_settling_davis.toml");
    if !installed("multiphaseEulerFoam") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let opt = compare::twofluid::Options {
        end: Some(100.0),
        write_interval: Some(2.0),
        ..Default::default()
    };
    compare::twofluid::export(&scene, dir.path(), &opt).unwrap();
    let (ok, log) = sh(
        dir.path(),
        "blockMesh > log.blockMesh 2>&1 && multiphaseEulerFoam > log.multiphaseEulerFoam 2>&1 || { tail -30 log.*; false; }",
    );
    assert!(ok, "multiphaseEulerFoam failed:\n{log}");
    let rows = compare::twofluid::profiles(dir.path()).unwrap();
    let fronts = compare::fronts::fronts_from_profiles(&scene, &rows).unwrap();
    let cmp = cpfd::theory::scene::compare_fronts(
        &scene,
        &fronts.times,
        &fronts.upper,
        fronts.lower.as_deref(),
    )
    .unwrap();
    let err = |run: f64, theory: f64| 100.0 * (run / theory - 1.0);
    let upper = err(cmp.run_upper.speed, cmp.theory_upper.speed);
    let lower = err(
        cmp.run_lower.unwrap().speed,
        cmp.theory_lower.unwrap().speed,
    );
    eprintln!(
        "multiphaseEulerFoam fronts against the theory: upper {upper:+.1} %, lower {lower:+.1} %"
    );
    assert!(
        upper.abs() < 5.0,
        "upper front {upper:+.1} % from the theory"
    );
    assert!(
        lower.abs() < 5.0,
        "lower front {lower:+.1} % from the theory"
    );
}
