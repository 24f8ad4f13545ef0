//! `cpfd-compare fronts`: the profile-to-front conversion on a synthetic
//! `profiles.csv` (no external code needed).

use compare::fronts::{self, Source};
use compare::profiles::{self, Row};
use cpfd::scene::Scene;
use std::path::Path;

fn davis() -> Scene {
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../cases/ci_settling_davis.toml");
    cpfd::case::load_case(&case).expect("case parses").0
}

/// Slab profile (the case's 40 cell layers) of a suspension of `plateau`
/// from the floor up to `front`: each slab holds `plateau` times the part of
/// it below the front, as binned particle centres of a sharp front would.
fn slab_rows(time: f64, species: usize, front: f64, plateau: f64, h: f64, n: usize) -> Vec<Row> {
    (0..n)
        .map(|k| {
            let a = k as f64 * h;
            let filled = ((front - a) / h).clamp(0.0, 1.0);
            Row {
                time,
                z: (k as f64 + 0.5) * h,
                species,
                volume_fraction: plateau * filled,
            }
        })
        .collect()
}

const VU: f64 = 0.2e-3; // upper front speed [m/s]
const VL: f64 = 0.55e-3; // lower front speed [m/s]

fn synthetic(times: &[f64]) -> Vec<Row> {
    let (h, n) = (0.1 / 40.0, 40);
    let mut rows = Vec::new();
    for &t in times {
        rows.extend(slab_rows(t, 0, 0.08 - VU * t, 0.03, h, n));
        rows.extend(slab_rows(t, 1, 0.08 - VL * t, 0.01, h, n));
    }
    rows
}

#[test]
fn interpolation_holds_the_end_values() {
    let zc = [0.5, 1.5, 2.5];
    let phi = [1.0, 3.0, 2.0];
    assert_eq!(fronts::interpolate(&zc, &phi, 0.0), 1.0);
    assert_eq!(fronts::interpolate(&zc, &phi, 1.0), 2.0);
    assert_eq!(fronts::interpolate(&zc, &phi, 2.0), 2.5);
    assert_eq!(fronts::interpolate(&zc, &phi, 9.0), 2.0);
}

#[test]
fn fronts_of_a_synthetic_profile_are_found_within_a_slab() {
    let scene = davis();
    let h = 0.1 / 40.0;
    let times: Vec<f64> = (0..=50).map(|i| 2.0 * i as f64).collect();
    let rows = synthetic(&times);
    let f = fronts::fronts_from_profiles(&scene, &rows).unwrap();
    assert_eq!(f.times, times);
    let lower = f.lower.as_ref().unwrap();
    for (i, &t) in times.iter().enumerate() {
        let (zu, zl) = (0.08 - VU * t, 0.08 - VL * t);
        assert!(
            (f.upper[i] - zu).abs() < 0.5 * h,
            "t {t}: {} vs {zu}",
            f.upper[i]
        );
        assert!(
            (lower[i] - zl).abs() < 0.5 * h,
            "t {t}: {} vs {zl}",
            lower[i]
        );
    }
    // A front exactly on a slab centre or boundary is found exactly.
    let exact = [
        slab_rows(0.0, 0, 0.05, 0.03, h, 40),
        slab_rows(0.0, 1, 0.03125, 0.01, h, 40),
    ]
    .concat();
    let f = fronts::fronts_from_profiles(&scene, &exact).unwrap();
    assert!((f.upper[0] - 0.05).abs() < 1e-12, "{}", f.upper[0]);
    assert!((f.lower.unwrap()[0] - 0.03125).abs() < 1e-12);
}

#[test]
fn a_profiles_run_folder_is_compared_with_the_theory() {
    let scene = davis();
    let dir = tempfile::tempdir().unwrap();
    let times: Vec<f64> = (0..=50).map(|i| 2.0 * i as f64).collect();
    profiles::write_csv_file(&synthetic(&times), &dir.path().join("profiles.csv")).unwrap();
    std::fs::write(
        dir.path().join("run.json"),
        "{\n  \"code\": \"synthetic\",\n  \"wall_time_s\": 12.5\n}\n",
    )
    .unwrap();
    let run = fronts::read_run(&scene, dir.path()).unwrap();
    assert_eq!(run.code, "synthetic");
    assert_eq!(run.source, Source::Profiles);
    assert_eq!(run.wall_time, Some(12.5));
    let row = fronts::compare_run(&scene, &run).unwrap();
    // The fitted speeds are the synthetic ones (the half-slab staircase of
    // the detection averages out over the fit window).
    let (u, l) = (row.cmp.run_upper.speed, row.cmp.run_lower.unwrap().speed);
    assert!((u / VU - 1.0).abs() < 0.03, "upper {u}");
    assert!((l / VL - 1.0).abs() < 0.03, "lower {l}");
    // Theory of the Davis case: ≈ 0.19 and ≈ 0.55 mm/s.
    assert!((row.cmp.theory_upper.speed - 0.19e-3).abs() < 0.02e-3);
    assert!((row.cmp.theory_lower.unwrap().speed - 0.55e-3).abs() < 0.05e-3);
    let md = fronts::markdown(std::slice::from_ref(&row));
    assert!(md.contains("| synthetic |"), "{md}");
    let csv = fronts::csv(&[row]);
    assert_eq!(csv.lines().count(), 2);
}

#[test]
fn a_cpfd_monitors_csv_is_read_as_it_is() {
    let scene = davis();
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("time [s],fronts_upper [m],fronts_lower [m],fronts_sediment [m]\n");
    for i in 0..=50 {
        let t = 2.0 * i as f64;
        let lower = if i == 0 {
            "NaN".to_string()
        } else {
            format!("{:?}", 0.08 - VL * t)
        };
        text.push_str(&format!("{t:?},{:?},{lower},0.0\n", 0.08 - VU * t));
    }
    std::fs::write(dir.path().join("monitors.csv"), text).unwrap();
    let run = fronts::read_run(&scene, dir.path()).unwrap();
    assert_eq!(run.code, "cpfd");
    assert_eq!(run.source, Source::Monitors);
    assert!(run.fronts.lower.as_ref().unwrap()[0].is_nan());
    let row = fronts::compare_run(&scene, &run).unwrap();
    approx::assert_relative_eq!(row.cmp.run_upper.speed, VU, max_relative = 1e-9);
    approx::assert_relative_eq!(row.cmp.run_lower.unwrap().speed, VL, max_relative = 1e-9);
}

#[test]
fn the_theory_heights_fall_at_the_fitted_theory_speeds() {
    let scene = davis();
    let times: Vec<f64> = (0..=50).map(|i| 2.0 * i as f64).collect();
    let th = fronts::theory_fronts(&scene, &times).unwrap();
    assert_eq!(th.times, times);
    // At t = 0 both fronts are at the fill top (8 cm) within a monitor step.
    assert!((th.upper[0] - 0.08).abs() < 0.5e-3, "{}", th.upper[0]);
    let lower = th.lower.as_ref().unwrap();
    // 20 s in, each has fallen by about its theory speed × 20 s
    // (≈ 0.19 and ≈ 0.55 mm/s, as the comparison's theory column).
    assert!(
        (0.08 - th.upper[10] - 0.19e-3 * 20.0).abs() < 1e-3,
        "{}",
        th.upper[10]
    );
    assert!(
        (0.08 - lower[10] - 0.55e-3 * 20.0).abs() < 1.5e-3,
        "{}",
        lower[10]
    );
}

#[test]
fn the_series_option_writes_every_run_and_the_theory() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("synthetic");
    std::fs::create_dir(&run).unwrap();
    let times: Vec<f64> = (0..=50).map(|i| 2.0 * i as f64).collect();
    profiles::write_csv_file(&synthetic(&times), &run.join("profiles.csv")).unwrap();
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../cases/ci_settling_davis.toml");
    let series = dir.path().join("series.csv");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cpfd-compare"))
        .arg("fronts")
        .arg(&case)
        .arg(&run)
        .arg("--series")
        .arg(&series)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&series).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("code,time_s,upper_m,lower_m"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * times.len());
    // The run's rows are its fronts as fronts_from_profiles finds them.
    let scene = davis();
    let f = fronts::fronts_from_profiles(&scene, &synthetic(&times)).unwrap();
    for (i, r) in rows[..times.len()].iter().enumerate() {
        assert_eq!(r[0], "synthetic");
        assert_eq!(r[1].parse::<f64>().unwrap(), times[i]);
        assert_eq!(r[2].parse::<f64>().unwrap(), f.upper[i]);
        assert_eq!(r[3].parse::<f64>().unwrap(), f.lower.as_ref().unwrap()[i]);
    }
    assert!(rows[times.len()..].iter().all(|r| r[0] == "theory"));
}

#[test]
fn a_run_that_cannot_be_fitted_fails_the_command_but_the_others_are_tabled() {
    let dir = tempfile::tempdir().unwrap();
    let (good, short) = (dir.path().join("good"), dir.path().join("short"));
    std::fs::create_dir(&good).unwrap();
    std::fs::create_dir(&short).unwrap();
    let times: Vec<f64> = (0..=50).map(|i| 2.0 * i as f64).collect();
    profiles::write_csv_file(&synthetic(&times), &good.join("profiles.csv")).unwrap();
    // Two samples before the fit window starts: no fit.
    profiles::write_csv_file(&synthetic(&[0.0, 1.0]), &short.join("profiles.csv")).unwrap();
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../cases/ci_settling_davis.toml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cpfd-compare"))
        .arg("fronts")
        .arg(&case)
        .arg(&good)
        .arg(&short)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("| good |"), "{stdout}");
    assert!(!stdout.contains("| short |"), "{stdout}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("short"));
}
