//! Checkpoints and restart: a run killed with SIGKILL after a checkpoint
//! and continued with `cpfd run --restart` ends with the same results as
//! an uninterrupted run, bit for bit (monitors.csv, the .vtu frames,
//! series.pvd, every dataset and attribute of results.h5, summary.json
//! but for wall times); and the state saved by `Simulation::save_state`
//! continues, read back into a fresh simulation, exactly as the original.
//! Run in release mode (`cargo test --release --test restart`).

mod common;
use common::cli::{cpfd, root, serial, settling_case};
use common::file_names;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use cpfd::io::checkpoint::{checkpoint_dir, latest_checkpoint};
use cpfd::solver::{Simulation, Timers};
use cpfd::state::{StateReader, StateWriter};

/// `cases/ci_settling_short.toml` with frames every 0.1 s and checkpoints every 0.2 s.
fn settling() -> String {
    settling_case("interval = \"0.1 s\"\ncheckpoint_interval = \"0.2 s\"")
}

/// Sand in water above a gate across the column (a 5 mm slab, one cell
/// layer) removed at 0.45 s; checkpoints at 0.3 s (gate closed), 0.6 s and
/// 0.9 s (open). The flux monitor in the gate's place carries cumulative
/// state (the sand crosses it from the moment the gate opens).
const GATE_CASE: &str = r#"version = 1
name = "restart_gate"
seed = 3
gravity = [0, 0, -9.81]

[domain]
size = ["2 cm", "2 cm", "10 cm"]
cells = [2, 2, 20]

[boundaries]
z_high = { type = "pressure_outlet", pressure = 0 }

[fluid]
density = "998 kg/m3"
viscosity = "1.0e-3 Pa s"

[[species]]
name = "sand"
density = "2650 kg/m3"
size = { distribution = "uniform", min = "200 um", max = "400 um" }

[[fill]]
species = "sand"
region = { shape = "box", min = [0, 0, "5 cm"], max = ["2 cm", "2 cm", "8 cm"] }
volume_fraction = 0.4
parcels_per_cell = 16

[stress]
ps = "100 Pa"
beta = 3
theta_cp = 0.6
epsilon = 1e-7

[walls]
normal_restitution = 0.3
tangential_restitution = 0.9

[[solid]]
name = "gate"
shape = "box"
min = [0, 0, "4 cm"]
max = ["2 cm", "2 cm", "4.5 cm"]
remove_at = "0.45 s"

[time]
end = "1 s"
max_dt = "1 ms"

[output]
interval = "0.1 s"
checkpoint_interval = "0.3 s"

[[monitor]]
name = "below_gate"
type = "solids_mass"
min = [0, 0, 0]
max = ["2 cm", "2 cm", "4 cm"]

[[monitor]]
name = "flux_gate"
type = "solids_flux"
axis = "z"
position = "4.2 cm"

[[monitor]]
name = "p_bottom"
type = "pressure"
point = ["1 cm", "1 cm", 0]
"#;

fn write_case(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p
}

/// `cpfd run CASE <how> DIR --quiet`, `how` = `--out` or `--restart`.
fn run_cmd(case: &Path, how: &str, dir: &Path) -> Command {
    let mut c = cpfd();
    c.arg("run").arg(case).arg(how).arg(dir).arg("--quiet");
    c
}

/// Runs to the end; fails unless the exit code is 0.
fn run_ok(case: &Path, how: &str, dir: &Path) {
    let o = run_cmd(case, how, dir).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{how} {}:\n{stderr}",
        dir.display()
    );
}

/// Runs and expects exit code 2 with a message containing every one of `parts`.
fn run_refused(case: &Path, how: &str, dir: &Path, parts: &[&str]) {
    let o = run_cmd(case, how, dir).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    for p in parts {
        assert!(e.contains(p), "{p:?} not in: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

/// Starts a run in the background.
fn spawn(case: &Path, how: &str, dir: &Path) -> Child {
    run_cmd(case, how, dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// Waits until `ready(out)` holds, then kills `child` with SIGKILL; fails
/// if the child ended by itself first.
fn kill_when(mut child: Child, out: &Path, ready: impl Fn(&Path) -> bool) {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before the moment to kill it; the case runs too fast for this test");
        }
        if ready(out) {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(300), "timed out");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(9), "not killed: {status}");
}

/// Time of the newest intact checkpoint of the run in `out`.
fn checkpoint_time(out: &Path) -> Option<f64> {
    latest_checkpoint(&checkpoint_dir(out))
        .ok()?
        .0
        .map(|c| c.time)
}

/// summary.json without what may differ between runs of the same case:
/// wall times, stage timers and the restart records.
fn physics_summary(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let m = v.as_object_mut().unwrap();
    for k in [
        "wall_time",
        "stage_seconds",
        "checkpoint_seconds",
        "restarts",
    ] {
        assert!(m.remove(k).is_some(), "summary has no {k}");
    }
    v
}

/// Every attribute of `loc` as text that keeps the bits (f64 as their bit pattern).
fn attrs(loc: &hdf5::Location) -> Vec<(String, String)> {
    use hdf5::types::VarLenUnicode;
    let mut v = Vec::new();
    for n in loc.attr_names().unwrap() {
        let a = loc.attr(&n).unwrap();
        let dt = a.dtype().unwrap();
        let s = if dt.is::<VarLenUnicode>() {
            a.read_scalar::<VarLenUnicode>()
                .unwrap()
                .as_str()
                .to_owned()
        } else if dt.is::<f64>() {
            format!(
                "{:?}",
                a.read_raw::<f64>()
                    .unwrap()
                    .iter()
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            )
        } else if dt.is::<u64>() {
            format!("{:?}", a.read_raw::<u64>().unwrap())
        } else if dt.is::<u32>() {
            format!("{:?}", a.read_raw::<u32>().unwrap())
        } else {
            panic!("attribute {n}: unexpected type");
        };
        v.push((n, s));
    }
    v
}

/// Every group, dataset (shape, type, values bit for bit) and attribute of a results file.
fn h5_content(path: &Path) -> Vec<String> {
    fn walk(g: &hdf5::Group, prefix: &str, out: &mut Vec<String>) {
        out.push(format!("{prefix} attrs {:?}", attrs(g)));
        for n in g.member_names().unwrap() {
            let p = format!("{prefix}/{n}");
            if let Ok(sub) = g.group(&n) {
                walk(&sub, &p, out);
                continue;
            }
            let ds = g.dataset(&n).unwrap();
            let dt = ds.dtype().unwrap();
            let values = if dt.is::<f64>() {
                let v: Vec<u64> = ds
                    .read_raw::<f64>()
                    .unwrap()
                    .iter()
                    .map(|x| x.to_bits())
                    .collect();
                format!("f64 {v:?}")
            } else if dt.is::<u64>() {
                format!("u64 {:?}", ds.read_raw::<u64>().unwrap())
            } else if dt.is::<u32>() {
                format!("u32 {:?}", ds.read_raw::<u32>().unwrap())
            } else {
                panic!("{p}: unexpected type");
            };
            out.push(format!(
                "{p} {:?} {values} attrs {:?}",
                ds.shape(),
                attrs(&ds)
            ));
        }
    }
    let f = hdf5::File::open(path).unwrap();
    let mut out = Vec::new();
    walk(&f, "", &mut out);
    out
}

/// The two finished runs have the same files with the same content.
fn assert_same_results(a: &Path, b: &Path) {
    let names = file_names(a);
    assert_eq!(names, file_names(b), "different files");
    assert!(names.contains(&"results.h5".to_string()) && names.contains(&"series.pvd".to_string()));
    for n in &names {
        match n.as_str() {
            "summary.json" => assert_eq!(physics_summary(a), physics_summary(b)),
            "results.h5" => {
                let (ca, cb) = (h5_content(&a.join(n)), h5_content(&b.join(n)));
                assert_eq!(ca.len(), cb.len(), "results.h5: different structure");
                for (x, y) in ca.iter().zip(&cb) {
                    assert!(
                        x == y,
                        "results.h5 differs:\n{}\n{}",
                        &x[..x.len().min(300)],
                        &y[..y.len().min(300)]
                    );
                }
            }
            _ => assert!(
                fs::read(a.join(n)).unwrap() == fs::read(b.join(n)).unwrap(),
                "{n} differs"
            ),
        }
    }
}

fn restarts(dir: &Path) -> Vec<serde_json::Value> {
    let v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    v["restarts"].as_array().unwrap().clone()
}

#[test]
fn killed_run_continued_from_its_checkpoint_ends_bit_for_bit_as_an_uninterrupted_one() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), "settling.toml", &settling());
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run_ok(&case, "--out", &a);
    assert!(
        !checkpoint_dir(&a).exists(),
        "a completed run keeps no checkpoints"
    );

    // Kill once the checkpoint at 0.4 s is there and the frame at 0.5 s written
    // after it, so that output written after the checkpoint must be cut back.
    kill_when(spawn(&case, "--out", &b), &b, |out| {
        out.join("grid_000005.vtu").exists() && checkpoint_time(out).is_some_and(|t| t > 0.3)
    });
    let t_ck = checkpoint_time(&b).unwrap();
    assert!(
        (t_ck - 0.4).abs() < 1e-9,
        "newest checkpoint at {t_ck} s, expected 0.4 s"
    );
    assert!(b.join("monitors.csv.partial").exists() && !b.join("summary.json").exists());
    let kept = fs::read_dir(checkpoint_dir(&b)).unwrap().count();
    assert_eq!(kept, 2, "the newest two are kept");

    // A fresh run into the folder is refused; so is a restart with a changed case.
    run_refused(
        &case,
        "--out",
        &b,
        &["holds a previous run", "--force", "--restart"],
    );
    let changed = settling().replace("seed = 1", "seed = 2");
    let changed = write_case(tmp.path(), "changed.toml", &changed);
    run_refused(&changed, "--restart", &b, &["another case file"]);

    run_ok(&case, "--restart", &b);
    assert_same_results(&a, &b);
    let r = restarts(&b);
    assert_eq!(r.len(), 1);
    assert_eq!(r[0]["step"], 400);
    // A finished run is not continued again.
    run_refused(&case, "--restart", &b, &["the run is complete"]);
}

#[test]
fn gate_run_continued_from_before_and_after_the_gate_opens() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), "gate.toml", GATE_CASE);
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    run_ok(&case, "--out", &a);
    // The gate opened and, by the checkpoint at 0.6 s, let sand through the flux plane.
    let csv = fs::read_to_string(a.join("monitors.csv")).unwrap();
    let row = |t: f64| -> Vec<f64> {
        let time = |l: &&str| l.split(',').next().unwrap().parse::<f64>().unwrap();
        let l = csv.lines().skip(1).find(|l| time(l) >= t - 1e-9).unwrap();
        l.split(',').map(|v| v.parse().unwrap()).collect()
    };
    assert!(
        row(0.6)[2] < 0.0,
        "no sand through the gate by 0.6 s: {:?}",
        row(0.6)
    );
    assert!(row(1.0)[1] > 0.0, "no sand below the gate: {:?}", row(1.0));

    // First kill: the newest checkpoint is at 0.3 s, before the gate opens (0.45 s).
    kill_when(spawn(&case, "--out", &b), &b, |out| {
        checkpoint_time(out).is_some()
    });
    let t = checkpoint_time(&b).unwrap();
    assert!(
        (t - 0.3).abs() < 1e-9,
        "newest checkpoint at {t} s, expected 0.3 s"
    );
    // Second kill, of the continued run: the newest checkpoint (0.6 s) has the gate open.
    kill_when(spawn(&case, "--restart", &b), &b, |out| {
        checkpoint_time(out).is_some_and(|t| t > 0.5)
    });
    let t = checkpoint_time(&b).unwrap();
    assert!(
        (t - 0.6).abs() < 1e-9,
        "newest checkpoint at {t} s, expected 0.6 s"
    );

    run_ok(&case, "--restart", &b);
    assert_same_results(&a, &b);
    let r = restarts(&b);
    assert_eq!(r.len(), 2, "{r:?}");
    assert_eq!(r[0]["step"], 300);
}

/// A run that failed (here by the driver's testing aid) after a checkpoint
/// has published its files under their final names; `--restart` takes
/// them back and ends as the uninterrupted run.
#[test]
fn failed_run_continued_from_its_checkpoint_ends_as_an_uninterrupted_one() {
    use cpfd::driver::{self, RunOptions};
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let text = settling();
    let scene = cpfd::case::parse_case(&text, "settling.toml").unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let run = |out: &Path, opts: RunOptions| driver::run(&scene, &text, out, &opts, &mut |_| {});
    run(&a, RunOptions::default()).unwrap();
    let fail = RunOptions {
        fail_after_steps: Some(450),
        ..Default::default()
    };
    run(&b, fail).unwrap_err();
    assert!(b.join("monitors.csv").exists() && b.join("results.h5").exists());
    let failed: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert_eq!(failed["status"], "failed");
    let restart = RunOptions {
        restart: true,
        ..Default::default()
    };
    let s = run(&b, restart).unwrap();
    assert_eq!(s.restarts.len(), 1);
    assert_eq!(s.restarts[0].step, 400);
    assert_same_results(&a, &b);
}

/// Runs `sim` to its end time.
fn finish(sim: &mut Simulation) {
    while !sim.finished() {
        sim.step().unwrap();
    }
}

/// The saved state with the wall-clock timers zeroed (they differ between runs).
fn state_bytes(sim: &mut Simulation) -> Vec<u8> {
    sim.timers = Timers::default();
    if let Some(f) = sim.fluid.as_mut() {
        f.pressure_seconds_last = 0.0;
    }
    let mut v = Vec::new();
    sim.save_state(&mut StateWriter::new(&mut v)).unwrap();
    v
}

/// In-process: save after `k` steps, read into a fresh simulation, and both
/// continue to the end with the same bits (state and monitor values).
/// Returns the monitor values at the save.
fn assert_state_round_trip(text: &str, name: &str, k: u64, end: f64) -> Vec<f64> {
    let mut scene = cpfd::case::parse_case(text, name).unwrap();
    scene.time.end = end;
    let mut a = Simulation::new(&scene).unwrap();
    while a.steps < k {
        a.step().unwrap();
    }
    let mut saved = Vec::new();
    a.save_state(&mut StateWriter::new(&mut saved)).unwrap();
    let mut b = Simulation::new(&scene).unwrap();
    let mut r: &[u8] = &saved;
    b.restore_state(&mut StateReader::new(&mut r)).unwrap();
    assert!(r.is_empty(), "{name}: {} bytes not read", r.len());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (mut ma, mut mb) = (Vec::new(), Vec::new());
    a.sample_monitors(&mut ma);
    b.sample_monitors(&mut mb);
    assert_eq!(bits(&ma), bits(&mb), "{name}: monitors differ at the save");
    let at_save = ma.clone();
    finish(&mut a);
    finish(&mut b);
    assert!(a.steps > k, "{name}: nothing left to run after the save");
    a.sample_monitors(&mut ma);
    b.sample_monitors(&mut mb);
    assert_eq!(bits(&ma), bits(&mb), "{name}: monitors differ");
    assert!(
        state_bytes(&mut a) == state_bytes(&mut b),
        "{name}: states differ"
    );
    at_save
}

#[test]
fn saved_state_continues_bit_for_bit_in_a_fresh_simulation() {
    let _g = serial();
    let settling = fs::read_to_string(root().join("cases/ci_settling_short.toml")).unwrap();
    assert_state_round_trip(&settling, "settling", 50, 0.1);
    // Saved before the gate opens; and after.
    assert_state_round_trip(GATE_CASE, "gate (closed)", 100, 0.6);
    assert_state_round_trip(GATE_CASE, "gate (open)", 500, 0.6);
    // No fluid, the gate (open at 0.1 s) has let sand through the flux plane by the save.
    let dry: String = {
        let i = GATE_CASE.find("[fluid]").unwrap();
        let j = GATE_CASE.find("[[species]]").unwrap();
        let k = GATE_CASE.find("[[monitor]]\nname = \"p_bottom\"").unwrap();
        format!("{}{}", &GATE_CASE[..i], &GATE_CASE[j..k])
            .replace("remove_at = \"0.45 s\"", "remove_at = \"0.1 s\"")
    };
    let m = assert_state_round_trip(&dry, "dry gate", 200, 0.3);
    assert!(
        m[1] < 0.0 && m[2] != 0.0,
        "no flux through the gate at the save: {m:?}"
    );
}

/// With friction (its wall term's wall area per volume follows the gate):
/// the gate case with a `[friction]` section, saved before and after the
/// gate opens.
#[test]
fn saved_state_with_friction_continues_bit_for_bit() {
    let _g = serial();
    let friction = GATE_CASE.replace(
        "[walls]",
        "[friction]\nstatic_coefficient = 0.6\ndynamic_coefficient = 0.45\nslip_velocity = \"5 cm/s\"\n\
         packing_width = 0.05\nwall_coefficient = 0.4\njanssen_k = 0.4\n\n[walls]",
    );
    assert_state_round_trip(&friction, "friction (gate closed)", 100, 0.6);
    assert_state_round_trip(&friction, "friction (gate open)", 500, 0.6);
}

#[test]
fn state_of_another_case_is_refused() {
    let mut wide = cpfd::case::parse_case(GATE_CASE, "gate").unwrap();
    let a = Simulation::new(&wide).unwrap();
    let mut saved = Vec::new();
    a.save_state(&mut StateWriter::new(&mut saved)).unwrap();
    wide.grid.cells = [2, 2, 10];
    let mut b = Simulation::new(&wide).unwrap();
    let mut r: &[u8] = &saved;
    let e = b.restore_state(&mut StateReader::new(&mut r)).unwrap_err();
    assert!(
        e.to_string()
            .contains("cells: 80 in the stored state, 40 in this case"),
        "{e}"
    );
    let mut c = Simulation::new(&cpfd::case::parse_case(GATE_CASE, "gate").unwrap()).unwrap();
    let mut r: &[u8] = &saved[..saved.len() / 2];
    let e = c.restore_state(&mut StateReader::new(&mut r)).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
}
