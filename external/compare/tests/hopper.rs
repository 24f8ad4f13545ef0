//! The hopper exports (LIGGGHTS, MPPICFoam) and the discharge comparison.
//!
//! Fixtures in tests/fixtures/hopper are real outputs, kept small (see its
//! README): `liggghts/` a LIGGGHTS run of cases/ci_hopper_sand.toml
//! (coarse-grain 3, E 1 MPa, the fill below 3 cm, to 0.45 s), `cpfd/` the
//! time and discharge-plane columns of cpfd's monitors.csv of the same case,
//! `mppic/` three time folders of an MPPICFoam run of tests/cases/hopper_tiny.toml.

use compare::discharge::{self, Series, Spec};
use compare::hopper::{self, HopperMeta};
use compare::{foam, liggghts_hopper, mppic, mppic_hopper, twofluid_hopper};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hopper")
}

const HOPPER: &str = "cases/ci_hopper_sand.toml";

fn scene() -> cpfd::scene::Scene {
    cpfd::case::load_case(&root().join(HOPPER)).unwrap().0
}

fn series(t: Vec<f64>, m: Vec<f64>) -> Series {
    Series {
        label: "x".into(),
        code: "test".into(),
        dir: PathBuf::from("."),
        t,
        mass_out: m,
        diameter: 364.9e-6,
        density: 2760.0,
        particles: None,
        wall_s: None,
        cpu_s: None,
        cores: None,
    }
}

/// Reference: an exactly linear discharge of 0.02 kg/s from 0.3 s has that
/// slope in every window and no spread; a flow that stops halfway has a
/// spread (window rates 0.02 and 0) and a mean rate below 0.02.
#[test]
fn the_fit_recovers_a_linear_rate_and_sees_an_unsteady_one() {
    let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.01).collect();
    let m: Vec<f64> = t.iter().map(|&t| 0.02 * (t - 0.3f64).max(0.0)).collect();
    let f = discharge::fit(&series(t.clone(), m), 0.4, 0.9, 3).unwrap();
    assert!((f.rate - 0.02).abs() < 1e-12, "{f:?}");
    assert!(f.spread < 1e-9, "{f:?}");
    let m: Vec<f64> = t
        .iter()
        .map(|&t| 0.02 * (t.min(0.65) - 0.3f64).max(0.0))
        .collect();
    let f = discharge::fit(&series(t, m), 0.4, 0.9, 2).unwrap();
    assert!(f.rate < 0.019 && f.spread > 0.5, "{f:?}");
    assert!((f.window_rates[0] - 0.02).abs() < 1e-12 && f.window_rates[1].abs() < 1e-12);
}

#[test]
fn the_fit_refuses_a_window_the_run_does_not_cover() {
    let t: Vec<f64> = (0..=50).map(|i| i as f64 * 0.01).collect();
    let m = vec![0.0; t.len()];
    let e = discharge::fit(&series(t.clone(), m.clone()), 0.4, 0.9, 3).unwrap_err();
    assert!(
        e.to_string().contains("before the end of the fit window"),
        "{e}"
    );
    let e = discharge::fit(&series(t, m), 0.40, 0.405, 3).unwrap_err();
    assert!(e.to_string().contains("samples"), "{e}");
}

/// The LIGGGHTS fixture: the first sample holds every particle (the mass
/// the exporter recorded), nothing leaves before the gate opens at 0.3 s,
/// and the rate is the one measured when the fixture was made (0.0208 kg/s
/// over 0.35–0.45 s; Beverloo at the coarse-grained 3 × 364.9 µm gives
/// 0.0248 kg/s).
#[test]
fn liggghts_fixture_reads_and_fits() {
    let dir = fixtures().join("liggghts");
    let hm_case = hopper::hopper_meta(&scene(), "test").unwrap();
    let s = discharge::read_run(&dir, &hm_case, "liggghts").unwrap();
    let own = HopperMeta::read(&dir).unwrap();
    assert_eq!(s.code, "liggghts");
    assert_eq!(s.mass_out[0], 0.0);
    assert!((s.diameter - 3.0 * own.mean_diameter).abs() < 1e-15);
    let before: Vec<f64> =
        s.t.iter()
            .zip(&s.mass_out)
            .filter(|(t, _)| **t <= 0.3)
            .map(|(_, m)| *m)
            .collect();
    assert!(before.iter().all(|m| m.abs() < 1e-12), "{before:?}");
    let f = discharge::fit(&s, 0.35, 0.45, 2).unwrap();
    assert!((f.rate - 0.0208).abs() < 0.0002, "{f:?}");
}

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cpfd-compare"))
}

/// `cpfd-compare discharge --spec SPEC --run R…`.
fn discharge_cli(spec: &Path, runs: &[&str]) -> std::process::Output {
    let mut c = cli();
    c.args(["discharge", "--spec"]).arg(spec);
    for r in runs {
        c.args(["--run", r]);
    }
    c.output().unwrap()
}

fn write_spec(dir: &Path, body: &str) -> PathBuf {
    let case = root().join(HOPPER);
    let text = format!(
        "case = \"{}\"\nt_start = 0.35\nt_end = 0.45\nwindows = 2\n\n[beverloo]\nc = 0.58\nk = 1.5\n\
         bulk_fraction = 0.64\norifice = 0.01\ncone_half_angle_deg = 30\nphi_d_deg = 45\n\n{body}",
        case.display()
    );
    let p = dir.join("spec.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The CLI passes a check inside its tolerance and exits non-zero for one
/// outside: the LIGGGHTS fixture is −17 % of its Beverloo (inside ±20 %,
/// outside ±10 %).
#[test]
fn discharge_cli_exits_non_zero_outside_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let run_l = format!("liggghts={}", fixtures().join("liggghts").display());
    let run_c = format!("cpfd={}", fixtures().join("cpfd").display());
    let spec = write_spec(
        dir.path(),
        "[[theory]]\nrun = \"liggghts\"\ntolerance = 0.20\n",
    );
    let out = dir.path().join("t.md");
    let o = cli()
        .args(["discharge", "--spec"])
        .arg(&spec)
        .args(["--run", &run_l, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.with_extension("json")).unwrap())
            .unwrap();
    let d = json["checks"][0]["difference"].as_f64().unwrap();
    assert!((-0.20..-0.10).contains(&d), "{d}");

    let spec = write_spec(
        dir.path(),
        "[[theory]]\nrun = \"liggghts\"\ntolerance = 0.10\n",
    );
    let o = discharge_cli(&spec, &[&run_l]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("outside tolerance"));

    // Over 0.35–0.45 s, cpfd's fixture discharges at 0.0217 kg/s, +4 % of
    // LIGGGHTS' (inside ±15 %), but −36 % of its Beverloo (outside ±20 %).
    let spec = write_spec(
        dir.path(),
        "[[pair]]\na = \"cpfd\"\nb = \"liggghts\"\ntolerance = 0.15\n",
    );
    let o = discharge_cli(&spec, &[&run_l, &run_c]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let spec = write_spec(dir.path(), "[[theory]]\nrun = \"cpfd\"\ntolerance = 0.20\n");
    let o = discharge_cli(&spec, &[&run_l, &run_c]);
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("FAIL"));

    // A check naming a run that was not given is an error, not a pass.
    let spec = write_spec(
        dir.path(),
        "[[pair]]\na = \"cpfd\"\nb = \"mppic\"\ntolerance = 0.15\n",
    );
    let o = discharge_cli(&spec, &[&run_c]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("was not given"));
}

#[test]
fn bad_specs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(&p, "case = \"x\"\nt_start = 0.5\nt_end = 0.4\n[beverloo]\nc = 0.58\nk = 1.5\nbulk_fraction = 0.64\norifice = 0.01\ncone_half_angle_deg = 30\nphi_d_deg = 45\n").unwrap();
    assert!(Spec::read(&p).unwrap_err().to_string().contains("t_end"));
    std::fs::write(
        &p,
        "case = \"x\"\nt_start = 0.4\nt_end = 0.5\ntolerance = 3\n",
    )
    .unwrap();
    assert!(Spec::read(&p).is_err());
    let bev = "[beverloo]\nc = 0.58\nk = 1.5\nbulk_fraction = 0.64\norifice = 0.01\ncone_half_angle_deg = 30\nphi_d_deg = 45\n";
    let head = "case = \"x\"\nt_start = 0.4\nt_end = 0.5\n";
    std::fs::write(
        &p,
        format!("{head}{bev}[[theory]]\nrun = \"a\"\ntolerance = 0\n"),
    )
    .unwrap();
    let e = Spec::read(&p).unwrap_err().to_string();
    assert!(e.contains("tolerance must be > 0"), "{e}");
    std::fs::write(&p, format!("{head}windows = 0\n{bev}")).unwrap();
    let e = Spec::read(&p).unwrap_err().to_string();
    assert!(e.contains("windows"), "{e}");
}

/// The LIGGGHTS export: every particle starts a radius clear of every wall
/// (the case's own distance function, gate closed), the particles carry the
/// mass `hopper.json` records, and the input opens the gate by re-creating
/// the one mesh wall fix without the gate's mesh.
#[test]
fn liggghts_hopper_export_places_particles_in_the_open_and_opens_the_gate() {
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    let o = liggghts_hopper::Options {
        fill_top: Some(0.02),
        ..Default::default()
    };
    let meta = liggghts_hopper::export(&scene, dir.path(), &o).unwrap();
    let hm = HopperMeta::read(dir.path()).unwrap();
    assert_eq!(hm.gates, vec!["orifice_gate".to_string()]);
    let (_, geo) = cpfd::geometry::Geometry::for_scene(&scene);
    let data = std::fs::read_to_string(dir.path().join("particles.data")).unwrap();
    let atoms = data.split("Atoms").nth(1).unwrap();
    let mut mass = 0.0;
    let mut n = 0;
    for l in atoms.lines().filter(|l| !l.trim().is_empty()) {
        let f: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
        let (d, rho, x) = (f[2], f[3], [f[4], f[5], f[6]]);
        assert!(
            geo.solid_distance(x) >= 0.5 * d,
            "particle {l} touches a wall"
        );
        mass += rho * std::f64::consts::PI / 6.0 * d.powi(3);
        n += 1;
    }
    assert_eq!(n, meta.parcels);
    assert!((mass / hm.fill_mass - 1.0).abs() < 1e-9);
    let input = std::fs::read_to_string(dir.path().join("in.liggghts")).unwrap();
    let gate_at = input.find("unfix           walls").expect("gate opening");
    let after = &input[gate_at..];
    assert!(
        after.contains("meshes mesh_hopper\n")
            && !after.lines().nth(1).unwrap().contains("orifice_gate")
    );
    assert!(input[..gate_at].contains("n_meshes 2 meshes mesh_hopper mesh_orifice_gate"));
    for m in ["meshes/hopper.stl", "meshes/orifice_gate.stl"] {
        assert!(dir.path().join(m).exists(), "{m}");
    }
}

/// The MPPICFoam export: stage 1's cellSet has the gate cells removed,
/// stage 2's has them; the initial parcels are cpfd's own that lie in kept
/// cells, each labelled with the subset-mesh index of its cell.
#[test]
fn mppic_hopper_export_labels_parcels_with_subset_cells() {
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    mppic_hopper::export(&scene, dir.path(), &Default::default()).unwrap();
    let set = |stage: &str| -> Vec<usize> {
        foam::read_scalars(&dir.path().join(stage).join("system/cellSet.fluid"))
            .unwrap()
            .into_iter()
            .map(|x| x as usize)
            .collect()
    };
    let (s1, s2) = (set("stage1"), set("stage2"));
    assert!(s1.len() < s2.len(), "{} vs {}", s1.len(), s2.len());
    let (grid, _) = cpfd::geometry::Geometry::for_scene(&scene);
    let pos = foam::read_list(
        &dir.path()
            .join("stage1/0.orig/lagrangian/kinematicCloud/positions"),
        2,
        4,
    )
    .unwrap();
    // Exactly cpfd's parcels that lie in kept cells, in order, unmoved.
    let sim = cpfd::solver::Simulation::new(&scene).unwrap();
    let kept: Vec<[f64; 3]> = sim
        .parcels
        .pos
        .iter()
        .filter(|x| {
            let c = (0..3)
                .map(|a| ((x[a] - grid.origin[a]) / grid.h[a]).floor() as usize)
                .collect::<Vec<_>>();
            s1.binary_search(&grid.cell(c[0], c[1], c[2])).is_ok()
        })
        .copied()
        .collect();
    assert_eq!(pos.len(), kept.len());
    assert!(kept.len() < sim.parcels.len());
    for (p, k) in pos.iter().zip(&kept) {
        assert!((0..3).all(|a| (p[a] - k[a]).abs() <= 1e-12 * (1.0 + k[a].abs())));
    }
    for p in &pos {
        let label = p[3] as usize;
        let block = s1[label];
        let ijk = grid.cell_ijk(block);
        for a in 0..3 {
            let lo = grid.origin[a] + ijk[a] as f64 * grid.h[a];
            assert!(
                p[a] >= lo - 1e-12 && p[a] <= lo + grid.h[a] + 1e-12,
                "{p:?} not in cell {block}"
            );
        }
    }
}

/// `--alpha-max` reaches both stages' `constantProperties alphaMax` (the
/// default is MPPICFoam's tutorial 0.9) and is said in the export notes.
#[test]
fn mppic_hopper_export_takes_the_alpha_max_it_is_given() {
    let scene = scene();
    let alpha_max = |dir: &std::path::Path, stage: &str| -> String {
        let text =
            std::fs::read_to_string(dir.join(stage).join("constant/kinematicCloudProperties"))
                .unwrap();
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with("alphaMax"))
            .unwrap();
        line.split_whitespace()
            .nth(1)
            .unwrap()
            .trim_end_matches(';')
            .to_string()
    };
    let dir = tempfile::tempdir().unwrap();
    mppic_hopper::export(&scene, dir.path(), &Default::default()).unwrap();
    for stage in ["stage1", "stage2"] {
        assert_eq!(alpha_max(dir.path(), stage), "0.9", "{stage}");
    }
    let dir = tempfile::tempdir().unwrap();
    let opt = mppic::Options {
        alpha_max: Some(0.7),
        ..Default::default()
    };
    let meta = mppic_hopper::export(&scene, dir.path(), &opt).unwrap();
    for stage in ["stage1", "stage2"] {
        assert_eq!(alpha_max(dir.path(), stage), "0.7", "{stage}");
    }
    assert!(
        meta.notes
            .iter()
            .any(|n| n.contains("alphaMax 0.7") && n.contains("--alpha-max")),
        "{:?}",
        meta.notes
    );
}

#[test]
fn hopper_exports_refuse_a_case_without_a_gate() {
    let mut scene = scene();
    for s in &mut scene.solids {
        s.remove_at = None;
    }
    let dir = tempfile::tempdir().unwrap();
    let e = liggghts_hopper::export(&scene, dir.path(), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("no gate"), "{e}");
    let e = mppic_hopper::export(&scene, dir.path(), &Default::default()).unwrap_err();
    assert!(e.to_string().contains("no gate"), "{e}");
}

/// The MPPICFoam fixture (a run of tests/cases/hopper_tiny.toml, 466
/// parcels; three of its time folders, the parcel fields the reader needs):
/// the discharged mass is the one that run's own discharge.csv gave from all
/// its folders (0 at 0 s, 0.33750 g at 0.39 s, 0.38943 g at 0.42 s).
#[test]
fn mppic_fixture_reads_the_mass_below_the_plane() {
    let dir = fixtures().join("mppic");
    let hm = HopperMeta::read(&dir).unwrap();
    assert_eq!(hm.case_name, "hopper_tiny");
    let s = discharge::read_run(&dir, &hm, "mppic").unwrap();
    assert_eq!(s.code, "mppic");
    assert_eq!(s.t, vec![0.0, 0.39, 0.42]);
    let want = [0.0, 0.000_337_502_284_557_695, 0.000_389_425_712_950_935];
    for (m, w) in s.mass_out.iter().zip(want) {
        assert!((m - w).abs() < 1e-12, "{:?}", s.mass_out);
    }
}

/// A report-only pair is tabled (pass, marked) and skipped when its run
/// is not given; a checked pair still fails.
#[test]
fn report_only_pairs_never_fail() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write_spec(
        dir.path(),
        "[[pair]]\na = \"cpfd\"\nb = \"two-phase\"\nreport_only = true\n",
    );
    let sp = Spec::read(&spec).unwrap();
    let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.01).collect();
    let mut a = series(
        t.clone(),
        t.iter().map(|&t| 0.06 * (t - 0.3f64).max(0.0)).collect(),
    );
    a.label = "cpfd".into();
    let mut b = series(
        t.clone(),
        t.iter().map(|&t| 0.01 * (t - 0.3f64).max(0.0)).collect(),
    );
    b.label = "two-phase".into();
    let rep = discharge::compare(&sp, "x", 9.81, &[a.clone(), b]).unwrap();
    assert_eq!(rep.checks.len(), 1);
    assert!(rep.checks[0].report_only && rep.checks[0].pass && rep.all_pass());
    assert!(discharge::markdown(&rep).contains("report only"));
    let rep = discharge::compare(&sp, "x", 9.81, &[a]).unwrap();
    assert!(rep.checks.is_empty());
}

/// The twoPhaseEulerFoam export starts from cpfd's own solids: ρp Σ α V of
/// stage 1's initial α is the mass of cpfd's initial parcels in the kept
/// cells (MPPICFoam's fill mass, `hopper.json`), the cells above the
/// discharge plane are the tail `twofluid_cells.json` names, and stage 2's
/// mesh has the gate cells more.
#[test]
fn two_phase_hopper_export_starts_from_cpfd_solids() {
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    let meta = twofluid_hopper::export(&scene, dir.path(), &Default::default()).unwrap();
    assert_eq!(meta.code, "two-phase");
    let hm = HopperMeta::read(dir.path()).unwrap();
    let cm = twofluid_hopper::CellsMeta::read(dir.path()).unwrap();
    assert_eq!(cm.stages.len(), 2);
    let (s1, s2) = (&cm.stages[0], &cm.stages[1]);
    assert!(s1.cells < s2.cells, "{cm:?}");
    let alpha = compare::twofluid::read_internal_field(
        &dir.path().join("stage1/0.orig/alpha.particles"),
        s1.cells,
    )
    .unwrap();
    let mass = cm.density * cm.cell_volume * alpha.iter().sum::<f64>();
    assert!(
        (mass - hm.fill_mass).abs() < 1e-9 * hm.fill_mass,
        "{mass} vs {}",
        hm.fill_mass
    );
    let mdir = tempfile::tempdir().unwrap();
    mppic_hopper::export(&scene, mdir.path(), &Default::default()).unwrap();
    let mp = HopperMeta::read(mdir.path()).unwrap();
    assert!(
        (mp.fill_mass - hm.fill_mass).abs() < 1e-12,
        "{} vs {}",
        mp.fill_mass,
        hm.fill_mass
    );
    // Nothing below the plane at the start (the gate holds the fill); the
    // alphaMax the solver gets is the case's θcp.
    assert!(alpha[..s1.first_above].iter().all(|&a| a == 0.0));
    assert!(alpha.iter().all(|&a| (0.0..=0.64).contains(&a)));
    let tp = std::fs::read_to_string(
        dir.path()
            .join("stage1/constant/turbulenceProperties.particles"),
    )
    .unwrap();
    assert!(tp.contains("alphaMax                0.64;"), "{tp}");
    assert!(tp.contains("frictionalStressModel   JohnsonJacksonSchaeffer;"));
    let cd = std::fs::read_to_string(dir.path().join("stage2/system/controlDict")).unwrap();
    assert!(
        cd.contains("startTime       0.3;") && cd.contains("writeFormat     ascii;"),
        "{cd}"
    );
}

/// The twoPhaseEulerFoam fixture (a run of tests/cases/hopper_micro.toml;
/// `alpha.particles` of three of its time folders): the mass below the
/// plane is ρp V Σ α over the cells above it at the first sample minus now,
/// as that run's own discharge.csv gave it from all its folders. (Most of
/// it is the stage-1 loss of the micro case's coarse bed, whose top is
/// thrown up and out at the start; see tests/fixtures/hopper/README.md.)
#[test]
fn two_phase_fixture_reads_the_mass_below_the_plane() {
    let dir = fixtures().join("two-phase");
    let hm = HopperMeta::read(&dir).unwrap();
    assert_eq!(hm.case_name, "hopper_micro");
    let s = discharge::read_run(&dir, &hm, "two-phase").unwrap();
    assert_eq!(s.code, "two-phase");
    assert_eq!(s.particles, None);
    // That run's discharge.csv at these times.
    let want = [
        (0.0, 0.0),
        (0.32, 0.003_219_170_014_845_795),
        (0.34, 0.003_600_053_704_962_282),
    ];
    assert_eq!(s.t, want.iter().map(|w| w.0).collect::<Vec<_>>());
    for (m, w) in s.mass_out.iter().zip(&want) {
        assert!((m - w.1).abs() < 1e-12, "{:?} vs {want:?}", s.mass_out);
    }
    // By hand: the first folder's mass above the plane from its own α.
    let cm = twofluid_hopper::CellsMeta::read(&dir).unwrap();
    let a = compare::twofluid::read_internal_field(
        &dir.join("stage1/0/alpha.particles"),
        cm.stages[0].cells,
    )
    .unwrap();
    let m0 = cm.density * cm.cell_volume * a[cm.stages[0].first_above..].iter().sum::<f64>();
    let (_, above) = twofluid_hopper::mass_above(&dir).unwrap();
    assert!((above[0] - m0).abs() < 1e-15);
}

/// Where twoPhaseEulerFoam is installed: scripts/run-twofluid-hopper.sh on
/// tests/cases/hopper_micro.toml to 0.31 s (about 15 s on one core) exits 0,
/// writes run.json and discharge.csv, and stage 2 starts from exactly stage
/// 1's last solids (the mapped fields).
#[test]
fn two_phase_hopper_runs_where_installed() {
    let have = Command::new("bash")
        .arg("-c")
        .arg("command -v twoPhaseEulerFoam >/dev/null")
        .status()
        .is_ok_and(|s| s.success());
    if !have {
        eprintln!("SKIPPED running twoPhaseEulerFoam: not installed (scripts/install-external.sh installs it)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = Command::new("bash")
        .arg(root().join("scripts/run-twofluid-hopper.sh"))
        .arg(root().join("external/compare/tests/cases/hopper_micro.toml"))
        .arg(&out)
        .args(["--end", "0.31"])
        .env("CPFD_COMPARE", env!("CARGO_BIN_EXE_cpfd-compare"))
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    let run = std::fs::read_to_string(out.join("run.json")).unwrap();
    assert!(run.contains("\"exit_code\": 0"), "{run}");
    let cm = twofluid_hopper::CellsMeta::read(&out).unwrap();
    let mass = |stage: usize, t: &str| {
        let a = compare::twofluid::read_internal_field(
            &out.join(&cm.stages[stage].dir)
                .join(t)
                .join("alpha.particles"),
            cm.stages[stage].cells,
        )
        .unwrap();
        cm.density * cm.cell_volume * a.iter().sum::<f64>()
    };
    let (m1, m2) = (mass(0, "0.3"), mass(1, "0.3"));
    assert!((m1 - m2).abs() < 1e-12 * m1, "{m1} vs {m2}");
    let hm = HopperMeta::read(&out).unwrap();
    let s = discharge::read_run(&out, &hm, "two-phase").unwrap();
    assert_eq!(s.t.last().copied(), Some(0.31));
}
