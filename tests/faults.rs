//! Faults: what a failed run leaves (readable files up to the failure and a
//! summary that says why), and the output folder's safety (a previous run
//! is not overwritten without `--force`; `--force` removes only the old
//! run's files). Run in release mode (`cargo test --release --test faults`).

mod common;
use common::cli::{cpfd, root, serial, settling_case};
use common::file_names;

use std::fs;
use std::path::Path;

use cpfd::driver::{self, RunError, RunOptions};

/// `cases/ci_settling_short.toml` with frames every 0.1 s, and `edit` applied.
fn settling(edit: impl Fn(String) -> String) -> String {
    edit(settling_case("interval = \"0.1 s\""))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// What a failed run must leave: no `.partial` or temporary file; a
/// monitors.csv of complete rows (`rows` after the header); `frames`
/// frames on disk, all listed in series.pvd and in results.h5.
fn assert_readable_up_to_the_failure(dir: &Path, rows: usize, frames: usize) {
    for n in file_names(dir) {
        assert!(
            !n.ends_with(".partial") && !n.ends_with(".tmp"),
            "leftover {n}"
        );
    }
    let csv = fs::read_to_string(dir.join("monitors.csv")).unwrap();
    assert!(csv.ends_with('\n'));
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + rows, "monitors.csv rows");
    let columns = lines[0].split(',').count();
    for l in &lines[1..] {
        assert_eq!(l.split(',').count(), columns, "incomplete row {l:?}");
        for v in l.split(',') {
            v.parse::<f64>().unwrap();
        }
    }
    let pvd = fs::read_to_string(dir.join("series.pvd")).unwrap();
    assert!(pvd.trim_end().ends_with("</VTKFile>"));
    assert_eq!(pvd.matches("<DataSet ").count(), 2 * frames);
    for i in 0..frames {
        for f in [format!("grid_{i:06}.vtu"), format!("parcels_{i:06}.vtu")] {
            assert!(
                pvd.contains(&format!("file=\"{f}\"")),
                "{f} not in series.pvd"
            );
            let text = fs::read_to_string(dir.join(&f)).unwrap();
            assert!(text.trim_end().ends_with("</VTKFile>"), "{f} incomplete");
        }
    }
    assert!(!dir.join(format!("grid_{frames:06}.vtu")).exists());
    let h5 = hdf5::File::open(dir.join("results.h5")).unwrap();
    let names = h5.group("frames").unwrap().member_names().unwrap();
    assert_eq!(names.len(), frames, "{names:?}");
    let last = h5.group(&format!("frames/{:06}", frames - 1)).unwrap();
    assert!(last
        .dataset("cells/theta_p")
        .unwrap()
        .read_raw::<f64>()
        .is_ok());
}

#[test]
fn a_run_failing_mid_way_leaves_its_output_readable_and_says_why() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let text = settling(|t| t);
    let scene = cpfd::case::parse_case(&text, "settling.toml").unwrap();
    let out = tmp.path().join("run");
    let opts = RunOptions {
        fail_after_steps: Some(250),
        ..Default::default()
    };
    let e = driver::run(&scene, &text, &out, &opts, &mut |_| {}).unwrap_err();
    assert!(matches!(e, RunError::Solver(_)), "{e}");
    // Frames at 0, 0.1 s and 0.2 s; the initial row and one per step before the failing one.
    assert_readable_up_to_the_failure(&out, 250, 3);
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    let why = s["error"].as_str().unwrap();
    assert!(
        why.contains("at step 250") && why.contains("fail_after_steps"),
        "{why}"
    );
    assert_eq!(s["steps"], 250);
    assert_eq!(s["frames_written"], 3);
    assert_eq!(s["solids_mass_balance_error"], 0.0);
    // The failed run's folder is a previous run; it cannot be continued
    // (no checkpoint), and says why.
    let e = driver::run(&scene, &text, &out, &RunOptions::default(), &mut |_| {}).unwrap_err();
    assert!(
        matches!(&e, RunError::Input(m) if m.contains("--force")),
        "{e}"
    );
    let restart = RunOptions {
        restart: true,
        ..Default::default()
    };
    let e = driver::run(&scene, &text, &out, &restart, &mut |_| {}).unwrap_err();
    assert!(
        matches!(&e, RunError::Input(m) if m.contains("has no `output.checkpoint_interval`")),
        "{e}"
    );
    // With checkpoints due from 0.5 s on, failing at 0.25 s leaves none either.
    let text = settling(|t| {
        t.replace(
            "interval = \"0.1 s\"",
            "interval = \"0.1 s\"\ncheckpoint_interval = \"0.5 s\"",
        )
    });
    let scene = cpfd::case::parse_case(&text, "settling.toml").unwrap();
    let out = tmp.path().join("run2");
    driver::run(&scene, &text, &out, &opts, &mut |_| {}).unwrap_err();
    let e = driver::run(&scene, &text, &out, &restart, &mut |_| {}).unwrap_err();
    assert!(
        matches!(&e, RunError::Input(m) if m.contains("none was written (the first is due at t = 0.5 s)")),
        "{e}"
    );
}

/// A genuine solver failure: the pressure solve capped at 5 iterations
/// does not reach 1e-10 on the first step of the settling case (it takes
/// about 20 there with the multigrid preconditioner; 20 was the cap here
/// while the solve was Jacobi-preconditioned).
#[test]
fn a_solver_failure_exits_1_with_a_failed_summary() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("capped.toml");
    fs::write(
        &case,
        settling(|t| {
            t.replace(
                "pressure_max_iterations = 2000",
                "pressure_max_iterations = 5",
            )
        }),
    )
    .unwrap();
    let out = tmp.path().join("run");
    let o = cpfd()
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("pressure solve did not converge") && !e.contains("panicked"),
        "{e}"
    );
    assert!(e.contains("status \"failed\""), "{e}");
    assert_readable_up_to_the_failure(&out, 1, 1);
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("after 5 iterations"));
}

#[test]
fn a_previous_run_is_replaced_only_with_force_and_only_its_files() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let case = tmp.path().join("short.toml");
    // 0.05 s of the settling case, checkpoints every 0.02 s.
    fs::write(
        &case,
        settling(|t| {
            t.replace("end = \"1 s\"", "end = \"0.05 s\"").replace(
                "interval = \"0.1 s\"",
                "interval = \"0.1 s\"\ncheckpoint_interval = \"0.02 s\"",
            )
        }),
    )
    .unwrap();
    let out = tmp.path().join("run");
    // A folder with other files only is fine, and they stay.
    fs::create_dir(&out).unwrap();
    fs::write(out.join("notes.txt"), "mine").unwrap();
    let run = |extra: &[&str]| {
        cpfd()
            .arg("run")
            .arg(&case)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .arg("--quiet")
            .output()
            .unwrap()
    };
    let o = run(&[]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let first = file_names(&out);
    assert!(
        first.contains(&"notes.txt".to_string()) && first.contains(&"summary.json".to_string())
    );
    // Leftovers of an older, longer run, and an old checkpoint.
    fs::write(out.join("grid_000099.vtu"), "old").unwrap();
    fs::create_dir(out.join("checkpoints")).unwrap();
    fs::write(out.join("checkpoints/checkpoint_000000000099.ckpt"), "old").unwrap();
    let before = fs::read(out.join("monitors.csv")).unwrap();
    let o = run(&[]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains(&format!(
            "output folder {} holds a previous run",
            out.display()
        )) && e.contains("--force"),
        "{e}"
    );
    assert_eq!(
        fs::read(out.join("monitors.csv")).unwrap(),
        before,
        "refused run touched the files"
    );
    // A case that fails to set up leaves the old run alone, even with --force.
    let o = cpfd()
        .arg("run")
        .arg(root().join("tests/bad_cases/fill_inside_solid.toml"))
        .arg("--out")
        .arg(&out)
        .arg("--force")
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(out.join("grid_000099.vtu").exists() && out.join("checkpoints").exists());
    let o = run(&["--force"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        file_names(&out),
        first,
        "--force left old files or removed others"
    );
    assert_eq!(fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
    assert_eq!(
        fs::read(out.join("monitors.csv")).unwrap(),
        before,
        "same case, same results"
    );
}

#[test]
fn bad_restart_requests_exit_2_with_a_message() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let case = root().join("cases/ci_settling_short.toml");
    let empty = tmp.path().join("empty");
    fs::create_dir(&empty).unwrap();
    let file = tmp.path().join("file");
    fs::write(&file, "").unwrap();
    let none = tmp.path().join("none");
    let cases: [(Vec<&std::ffi::OsStr>, &str); 5] = [
        (
            vec!["--restart".as_ref(), empty.as_os_str()],
            "the case has no `output.checkpoint_interval`",
        ),
        (
            vec!["--restart".as_ref(), none.as_os_str()],
            "no such folder",
        ),
        (
            vec!["--restart".as_ref(), empty.as_os_str(), "--force".as_ref()],
            "cannot be used with",
        ),
        (
            vec![
                "--restart".as_ref(),
                empty.as_os_str(),
                "--out".as_ref(),
                empty.as_os_str(),
            ],
            "cannot be used with",
        ),
        (vec!["--out".as_ref(), file.as_os_str()], "is not a folder"),
    ];
    for (args, expect) in cases {
        let o = cpfd().arg("run").arg(&case).args(&args).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(
            e.contains(expect) && !e.contains("panicked"),
            "{args:?}: {expect:?} not in {e}"
        );
    }
    assert_eq!(
        file_names(&empty),
        Vec::<String>::new(),
        "a refused restart wrote something"
    );
}
