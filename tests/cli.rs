//! The `cpfd` binary: exit codes (0 ok, 2 bad input, 1 solver failure), no
//! panic on any bad case file, and the files a run writes.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn cpfd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cpfd"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn bad_cases_exit_2_with_the_message_and_no_panic_nor_output() {
    let tmp = tempfile::tempdir().unwrap();
    for f in toml_files(&root().join("tests/bad_cases")) {
        let text = std::fs::read_to_string(&f).unwrap();
        let expect = common::cli::expected_messages(&text).unwrap();
        for sub in ["check", "run"] {
            let out_dir = tmp.path().join(f.file_stem().unwrap());
            let mut cmd = cpfd();
            cmd.arg(sub).arg(&f);
            if sub == "run" {
                cmd.arg("--out").arg(&out_dir);
            }
            let o = cmd.output().unwrap();
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert_eq!(
                o.status.code(),
                Some(2),
                "{} {}: exit {:?}, stderr:\n{stderr}",
                sub,
                f.display(),
                o.status.code()
            );
            for x in &expect {
                assert!(
                    stderr.contains(x.as_str()),
                    "{} {}: {x:?} not in:\n{stderr}",
                    sub,
                    f.display()
                );
            }
            assert!(
                !stderr.contains("panicked"),
                "{}: panic:\n{stderr}",
                f.display()
            );
            assert!(
                !out_dir.exists(),
                "{}: bad input left an output folder",
                f.display()
            );
        }
    }
}

#[test]
fn missing_file_and_bad_arguments_exit_2() {
    let o = cpfd()
        .args(["check", "/nonexistent/case.toml"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/case.toml"));
    let o = cpfd().args(["frobnicate"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = cpfd().args(["run"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn check_prints_what_the_run_would_be_for_every_case() {
    for f in toml_files(&root().join("cases")) {
        let o = cpfd().arg("check").arg(&f).output().unwrap();
        let s = String::from_utf8_lossy(&o.stdout);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}: {}",
            f.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        for what in [
            "grid:",
            "parcels",
            "real particles",
            "models:",
            "first time step",
            "limited by",
            "memory estimate",
            "accuracy preset: closest to",
        ] {
            assert!(
                s.contains(what),
                "{}: `{what}` missing in:\n{s}",
                f.display()
            );
        }
    }
}

#[test]
fn run_writes_every_output_file_and_balances_mass() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = cpfd()
        .args(["run", "cases/ci_settling_short.toml", "--out"])
        .arg(&out)
        .current_dir(root())
        .env("HDF5_USE_FILE_LOCKING", "FALSE")
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Not a terminal: plain progress lines.
    assert!(String::from_utf8_lossy(&o.stderr).contains("cpfd: t = "));
    for f in [
        "series.pvd",
        "results.h5",
        "monitors.csv",
        "summary.json",
        "grid_000000.vtu",
        "parcels_000004.vtu",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".partial") || n.ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["balance"]["parcels_lost"], 0);
    let injected = summary["balance"]["mass_injected"].as_f64().unwrap();
    assert!(summary["solids_mass_balance_error"].as_f64().unwrap().abs() <= 1e-12 * injected);
    for stage in ["mapping", "fluid", "pressure", "push", "output"] {
        assert!(summary["stage_seconds"][stage].as_f64().unwrap() >= 0.0);
    }
    let header = std::fs::read_to_string(out.join("monitors.csv")).unwrap();
    assert!(header
        .lines()
        .next()
        .unwrap()
        .starts_with("time [s],solids_mass_lower_half [kg],pressure_bottom [Pa]"));
}

const HOPPER_CASE: &str = r#"version = 1
name = "hopper_walls"
gravity = [0, 0, -9.81]

[domain]
origin = ["-3 cm", "-3 cm", 0]
size = ["6 cm", "6 cm", "10 cm"]
cells = [6, 6, 10]

[[solid]]
name = "walls"
shape = "difference"
base = { shape = "box", min = ["-4 cm", "-4 cm", "-1 cm"], max = ["4 cm", "4 cm", "11 cm"] }
minus = [
  { shape = "cylinder", start = [0, 0, "6 cm"], end = [0, 0, "11 cm"], radius = "2.5 cm" },
  { shape = "frustum", start = [0, 0, "3 cm"], end = [0, 0, "6 cm"], radius_start = "5 mm", radius_end = "2.5 cm" },
  { shape = "cylinder", start = [0, 0, "-1 cm"], end = [0, 0, "3 cm"], radius = "5 mm" },
]

[[solid]]
name = "gate"
shape = "cylinder"
start = [0, 0, "2.5 cm"]
end = [0, 0, "3 cm"]
radius = "6 mm"
remove_at = "0.5 s"

[time]
end = 1
max_dt = 0.01
"#;

/// `export-stl` writes closed surfaces that read back as valid solids (the
/// case reader's own STL check), per solid with `--split`, and leaves the
/// gate out after its removal time.
#[test]
fn export_stl_writes_closed_surfaces_that_read_back() {
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("hopper.toml");
    std::fs::write(&case, HOPPER_CASE).unwrap();
    let out = tmp.path().join("walls.stl");
    let o = cpfd()
        .args(["export-stl"])
        .arg(&case)
        .arg(&out)
        .args(["--spacing", "2 mm"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("closed and outward"), "{stdout}");
    // The STL is accepted as a solid by a case file next to it.
    let reread = tmp.path().join("reread.toml");
    std::fs::write(
        &reread,
        "version = 1\ngravity = [0, 0, -9.81]\n[domain]\norigin = [\"-3 cm\", \"-3 cm\", 0]\nsize = [\"6 cm\", \"6 cm\", \"10 cm\"]\ncells = [6, 6, 10]\n[[solid]]\nshape = \"stl\"\nfile = \"walls.stl\"\n[time]\nend = 1\nmax_dt = 0.01\n",
    )
    .unwrap();
    let o = cpfd().arg("check").arg(&reread).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // Split, ASCII, after the gate opened: only the walls.
    let o = cpfd()
        .args(["export-stl"])
        .arg(&case)
        .arg(&out)
        .args(["--split", "--ascii", "--time", "1 s"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(tmp.path().join("walls-walls.stl").exists());
    assert!(!tmp.path().join("walls-gate.stl").exists());
    let text = std::fs::read_to_string(tmp.path().join("walls-walls.stl")).unwrap();
    assert!(text.starts_with("solid walls\n"));
    // Bad input exits 2.
    for args in [
        vec!["--spacing", "2 s"],
        vec!["--spacing", "0 mm"],
        vec!["--spacing", "1 um"],
    ] {
        let o = cpfd()
            .args(["export-stl"])
            .arg(&case)
            .arg(&out)
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).starts_with("error: "));
    }
    let o = cpfd()
        .args(["export-stl", "/nonexistent/case.toml", "x.stl"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// A `time.max_dt` far above the stable step (100 s in
/// `ci_settling_short.toml`) is clamped, and both `check` and `run` say
/// which limit clamped it; with the case's own 1 ms neither warns.
/// Reference: `Simulation::dt_clamp_warning` (a clamp by 10× or more). At
/// rest the tightest limit is the parcel CFL on the end-of-step speed: in one
/// long step the beads reach their terminal speed, so Δt ≤ cfl_parcel h / vt
/// ≈ 57 ms, well under the viscous limit h²/(12 ν) ≈ 2 s of the 5 mm cells in
/// water (which set the first step before the parcel CFL took the
/// end-of-step speed, issue 7).
#[test]
fn dt_far_above_the_stable_one_is_reported_with_its_limit() {
    let _serial = common::cli::serial();
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root().join("cases/ci_settling_short.toml")).unwrap();
    let big = text.replace("max_dt = \"1 ms\"", "max_dt = \"100 s\"");
    assert_ne!(big, text, "ci_settling_short.toml changed: adapt the test");
    // 2.5 s: every step is clamped by a CFL limit (`check` names the
    // parcel CFL of the first step, `run` the CFL limits of the next ones).
    let case = tmp.path().join("big_dt.toml");
    std::fs::write(&case, big.replace("end = \"1 s\"", "end = \"2.5 s\"")).unwrap();
    let o = common::cli::cpfd()
        .arg("check")
        .arg(&case)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: time.max_dt = 1.0000e2 s")
            && err.contains("by the parcel CFL limit (time.cfl_parcel"),
        "check:\n{err}"
    );
    let o = common::cli::cpfd()
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(tmp.path().join("run"))
        .arg("--quiet")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: time.max_dt") && err.contains("CFL limit (time.cfl_"),
        "run:\n{err}"
    );
    let o = common::cli::cpfd()
        .arg("check")
        .arg(root().join("cases/ci_settling_short.toml"))
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"));
}

/// The standard output of `cpfd check cases/CASE.toml`, which must succeed.
fn check_stdout(case: &str) -> String {
    let o = common::cli::cpfd()
        .arg("check")
        .arg(root().join(format!("cases/{case}.toml")))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{case}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `cpfd check` names the accuracy preset (src/presets.rs,
/// docs/accuracy-vs-cost.md) a case is closest to. Reference: the presets
/// are the study's ladder points of `ci_settling_davis.toml` — the CI case
/// is the "engineering" point (40 cells up, 64 + 27 parcels per filled
/// cell); the full `settling_davis.toml` (120 cells, 125 + 64) is nearest
/// "converged" (80, 189); `ci_settling_short.toml` (20 cells, 8 parcels per
/// filled cell) nearest "quick look" (20, 12).
#[test]
fn check_names_the_closest_accuracy_preset() {
    for (case, preset) in [
        ("ci_settling_davis", "engineering"),
        ("settling_davis", "converged"),
        ("ci_settling_short", "quick look"),
    ] {
        let s = check_stdout(case);
        let line = s
            .lines()
            .find(|l| l.starts_with("accuracy preset: "))
            .unwrap_or_else(|| panic!("{case}: no preset line in:\n{s}"));
        assert!(
            line.starts_with(&format!("accuracy preset: closest to \"{preset}\" (")),
            "{case}: {line}"
        );
    }
}

/// `cpfd check` warns a frictional case that a discharge rate is not
/// converged in Δt at its step, quoting the hopper study's ladder
/// (docs/accuracy-vs-cost.md, "The hopper"; src/presets.rs), and that it
/// grows with the fill height (docs/validation/hopper.md,
/// `hopper_rate_does_not_depend_on_the_fill_height`), and says nothing of
/// it for a case without friction.
#[test]
fn check_warns_a_frictional_case_of_the_time_step() {
    for (case, expect) in [
        ("ci_hopper_sand", Some("this case's max_dt is 0.5 ms")),
        ("ci_pile_sand", Some("this case's max_dt is 1 ms")),
        ("ci_settling_davis", None),
    ] {
        let s = check_stdout(case);
        let line = s.lines().find(|l| l.starts_with("dense frictional flow"));
        match expect {
            Some(e) => {
                let line = line.unwrap_or_else(|| panic!("{case}: no advice in:\n{s}"));
                assert!(line.contains(e), "{case}: {line}");
                // The ladder's first rung as src/presets.rs holds it (its
                // own test ties it to docs/accuracy-vs-cost.md).
                let first = format!("{:+.0} % at 0.5 ms", cpfd::presets::HOPPER_DT_LADDER[0].1);
                assert!(
                    line.contains(&first)
                        && line.contains("run it at two steps")
                        && line.contains("grows with the fill height"),
                    "{case}: {line}"
                );
            }
            None => assert!(line.is_none(), "{case}: {line:?}"),
        }
    }
}

/// `cpfd check CASE | head -1`: the reader closes the pipe after the first
/// line; the process must end without a panic (Unix filters end quietly on
/// SIGPIPE; Rust's default would panic in `println!`). Twice: the pipe
/// closed before the first write, and after the first byte.
#[cfg(unix)]
#[test]
fn check_into_a_closed_pipe_ends_without_a_panic() {
    use std::io::Read;
    use std::process::Stdio;
    let case = root().join("cases/ci_hopper_sand.toml");
    for read_first in [false, true] {
        let mut child = cpfd()
            .arg("check")
            .arg(&case)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdout = child.stdout.take().unwrap();
        if read_first {
            let mut byte = [0u8; 1];
            stdout.read_exact(&mut byte).unwrap();
        }
        drop(stdout);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "stderr: {err}");
    }
}
