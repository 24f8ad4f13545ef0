//! Writes the polydisperse settling theory of a case as CSV on stdout:
//! `time [s], upper [m], lower [m]` — the fronts of the first two species
//! found by the same half-plateau rule as the `interfaces` monitor, on the
//! theory column built from the case itself (`cpfd::theory::scene`).
//!
//! `cargo run --release --example settling_theory -- CASE.toml [END_S] [SAMPLES]`
//!
//! With `--compare RUNDIR` instead, reads the run's `monitors.csv` and prints
//! the fitted speeds of the run and of the theory, measured alike
//! (`cpfd::theory::scene::compare_fronts`, as the validation test does).

use cpfd::case::load_case;
use cpfd::theory::interfaces::{detect_front, Rule};
use cpfd::theory::scene::{column_for_scene, InterfacesMonitor, CELLS, SUB_CLASSES};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: settling_theory CASE.toml [END_S] [SAMPLES]");
        std::process::exit(2);
    };
    let (scene, _) = match load_case(std::path::Path::new(path)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    if args.get(2).map(String::as_str) == Some("--compare") {
        let Some(dir) = args.get(3) else {
            eprintln!("usage: settling_theory CASE.toml --compare RUNDIR");
            std::process::exit(2);
        };
        compare(&scene, std::path::Path::new(dir));
        return;
    }
    let end: f64 = args
        .get(2)
        .and_then(|v| v.parse().ok())
        .unwrap_or(scene.time.end);
    let samples: usize = args.get(3).and_then(|v| v.parse().ok()).unwrap_or(200);
    let mon = match InterfacesMonitor::of(&scene) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let (small, large, p_small, p_large) =
        (mon.small, mon.large, mon.plateau_small, mon.plateau_large);
    let mut col = match column_for_scene(&scene, SUB_CLASSES, CELLS) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let z = mon.heights(&scene);
    println!("time [s],upper [m],lower [m]");
    for i in 0..=samples {
        let t = end * i as f64 / samples as f64;
        col.advance_to(t);
        let up = detect_front(
            &z,
            &col.species_profile(&z, Some(small)),
            &Rule::given(p_small),
        );
        let low = large.and_then(|l| {
            detect_front(&z, &col.species_profile(&z, Some(l)), &Rule::given(p_large))
        });
        let f = |v: Option<f64>| v.map_or("NaN".to_string(), |h| format!("{h}"));
        println!(
            "{t},{},{}",
            f(up.map(|f| f.height)),
            f(low.map(|f| f.height))
        );
    }
}

fn compare(scene: &cpfd::scene::Scene, dir: &std::path::Path) {
    let text = std::fs::read_to_string(dir.join("monitors.csv")).unwrap_or_else(|e| {
        eprintln!("{}: {e}", dir.join("monitors.csv").display());
        std::process::exit(2);
    });
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |suffix: &str| header.iter().position(|h| h.contains(suffix));
    let (Some(iu), il) = (col("_upper ["), col("_lower [")) else {
        eprintln!("monitors.csv has no interfaces columns");
        std::process::exit(2);
    };
    let (mut t, mut up, mut low) = (vec![], vec![], vec![]);
    for l in lines {
        let v: Vec<f64> = l
            .split(',')
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect();
        t.push(v[0]);
        up.push(v[iu]);
        if let Some(il) = il {
            low.push(v[il]);
        }
    }
    let c = match cpfd::theory::scene::compare_fronts(scene, &t, &up, il.map(|_| low.as_slice())) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let line = |name: &str,
                r: cpfd::theory::interfaces::SpeedFit,
                th: cpfd::theory::interfaces::SpeedFit| {
        println!(
            "{name}: run {:.4} mm/s (r² {:.4}, {} points) theory {:.4} mm/s error {:+.2} %",
            r.speed * 1e3,
            r.r2,
            r.points,
            th.speed * 1e3,
            100.0 * (r.speed - th.speed) / th.speed
        )
    };
    line("upper", c.run_upper, c.theory_upper);
    if let (Some(r), Some(th)) = (c.run_lower, c.theory_lower) {
        line("lower", r, th);
    }
}
