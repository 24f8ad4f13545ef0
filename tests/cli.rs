//! The `cpfd` binary: exit codes (0 ok, 2 bad input, 1 solver failure), no
//! panic on any bad case file, and the files a run writes.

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
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect:"))
            .unwrap()
            .trim()
            .to_string();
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
            assert!(
                stderr.contains(&expect),
                "{} {}: {expect:?} not in:\n{stderr}",
                sub,
                f.display()
            );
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
