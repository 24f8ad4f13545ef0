//! Hopper discharge of every code by one rule, its fitted rate, and the
//! comparison against each other and against Beverloo.
//!
//! **The discharged mass** M(t) is the solids mass that has gone below the
//! discharge plane (the case's `solids_flux` monitor along z, `hopper.json`):
//!
//! * cpfd: minus its `solids_flux` monitor (the cumulative mass crossing
//!   the plane upwards minus downwards) from `monitors.csv`;
//! * LIGGGHTS: the first sample of the mass above the plane minus the
//!   current one (`discharge.txt`, written by the exported input every few
//!   ms; particles that left the box below count as discharged);
//! * MPPICFoam: the same, from the parcels (nParticle · ρ · πd³/6) above
//!   the plane in each lagrangian time folder;
//! * twoPhaseEulerFoam: the same, from ρp Σ α V over the cells above the
//!   plane in each time folder (the plane is a cell face there).
//!
//! **The rate** is the least-squares slope of M(t) over the samples in the
//! spec's window `[t_start, t_end]`; the same window is also cut into
//! `windows` equal parts, fitted alike, and their largest deviation from
//! the whole window's rate is the *spread* (the steadiness of the flow).
//!
//! **Beverloo** ([`crate::hopper::Beverloo`]) is evaluated at each code's
//! own particle diameter: the case's volume-mean diameter times the
//! coarse-graining factor of the run (1 for cpfd and MPPICFoam).

use crate::error::{read_file, Error, Result};
use crate::hopper::{Beverloo, HopperMeta};
use crate::meta::ExportMeta;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One run's discharged mass against time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Series {
    pub label: String,
    /// "cpfd", "liggghts", "mppic" or "two-phase" (twoPhaseEulerFoam).
    pub code: String,
    pub dir: PathBuf,
    pub t: Vec<f64>,
    pub mass_out: Vec<f64>,
    /// The diameter Beverloo is evaluated at [m] and the particle density [kg/m³].
    pub diameter: f64,
    pub density: f64,
    /// Computational particles (parcels or DEM particles), when known.
    pub particles: Option<usize>,
    /// Wall and CPU time of the run [s] and the cores it used, when recorded.
    pub wall_s: Option<f64>,
    pub cpu_s: Option<f64>,
    pub cores: Option<f64>,
}

/// Least-squares slope of y(t).
pub fn slope(t: &[f64], y: &[f64]) -> Option<f64> {
    let n = t.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let mt = t.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let num: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let den: f64 = t.iter().map(|a| (a - mt) * (a - mt)).sum();
    (den > 0.0).then(|| num / den)
}

/// A fitted discharge rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fit {
    pub rate: f64,
    pub window_rates: Vec<f64>,
    /// max |window rate − rate| / rate.
    pub spread: f64,
    pub samples: usize,
}

/// Fewest samples a window (and each sub-window) must hold.
pub const MIN_SAMPLES: usize = 3;

/// The rate of `s` over `[t0, t1]` and over `windows` equal parts of it.
pub fn fit(s: &Series, t0: f64, t1: f64, windows: usize) -> Result<Fit> {
    let pick = |a: f64, b: f64| -> (Vec<f64>, Vec<f64>) {
        s.t.iter()
            .zip(&s.mass_out)
            .filter(|(t, _)| **t >= a - 1e-9 && **t <= b + 1e-9)
            .map(|(t, m)| (*t, *m))
            .unzip()
    };
    let last = s.t.last().copied().unwrap_or(f64::NEG_INFINITY);
    if last < t1 - 1e-9 {
        return Err(Error::Other(format!(
            "{} ({}): the run ends at {last} s, before the end of the fit window {t1} s",
            s.label,
            s.dir.display()
        )));
    }
    let (t, m) = pick(t0, t1);
    if t.len() < MIN_SAMPLES * windows.max(1) {
        return Err(Error::Other(format!(
            "{}: {} samples in the fit window {t0}–{t1} s, fewer than {}",
            s.label,
            t.len(),
            MIN_SAMPLES * windows.max(1)
        )));
    }
    let rate = slope(&t, &m).ok_or_else(|| Error::Other(format!("{}: no slope", s.label)))?;
    let mut window_rates = Vec::new();
    let k = windows.max(1);
    for w in 0..k {
        let a = t0 + (t1 - t0) * w as f64 / k as f64;
        let b = t0 + (t1 - t0) * (w + 1) as f64 / k as f64;
        let (tw, mw) = pick(a, b);
        window_rates.push(
            slope(&tw, &mw).ok_or_else(|| {
                Error::Other(format!("{}: too few samples in {a}–{b} s", s.label))
            })?,
        );
    }
    let spread = window_rates
        .iter()
        .fold(0.0f64, |x, r| x.max((r - rate).abs()))
        / rate.abs();
    Ok(Fit {
        rate,
        window_rates,
        spread,
        samples: t.len(),
    })
}

/// cpfd's `monitors.csv`: the column `<monitor> [kg]` of the discharge
/// plane monitor, negated (downward crossings count negative there).
pub fn read_cpfd(dir: &Path, hm: &HopperMeta, label: &str) -> Result<Series> {
    let path = dir.join("monitors.csv");
    let text = read_file(&path)?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines
        .next()
        .ok_or_else(|| Error::parse(&path, "empty file"))?
        .split(',')
        .collect();
    let want = format!("{} [kg]", hm.plane_monitor);
    let ic = head
        .iter()
        .position(|h| *h == want)
        .ok_or_else(|| Error::parse(&path, format!("no column `{want}`")))?;
    let it = head
        .iter()
        .position(|h| *h == "time [s]")
        .ok_or_else(|| Error::parse(&path, "no column `time [s]`"))?;
    let (mut t, mut m) = (Vec::new(), Vec::new());
    for (n, l) in lines.enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = l.split(',').collect();
        let num = |i: usize| -> Result<f64> {
            f.get(i)
                .and_then(|v| v.trim().parse::<f64>().ok())
                .ok_or_else(|| {
                    Error::parse(
                        &path,
                        format!("line {}: bad value in column {}", n + 2, i + 1),
                    )
                })
        };
        t.push(num(it)?);
        // 0 − x, not −x: no "-0" for the samples before the gate opens.
        m.push(0.0 - num(ic)?);
    }
    let (mut wall, mut particles) = (None, None);
    let mut cores = None;
    if let Ok(s) = read_file(&dir.join("summary.json")) {
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&s) {
            wall = v["wall_time"].as_f64();
            particles = v["balance"]["parcels_injected"]
                .as_u64()
                .map(|p| p as usize);
            cores = v["threads"].as_f64();
        }
    }
    // A run.json next to it (written by a timing script) has the CPU time.
    let (w2, cpu, c2) = run_json(dir);
    Ok(Series {
        label: label.into(),
        code: "cpfd".into(),
        dir: dir.into(),
        t,
        mass_out: m,
        diameter: hm.mean_diameter,
        density: hm.density,
        particles,
        wall_s: w2.or(wall),
        cpu_s: cpu,
        cores: c2.or(cores),
    })
}

/// wall, CPU time and cores of a `run.json`, when there is one.
fn run_json(dir: &Path) -> (Option<f64>, Option<f64>, Option<f64>) {
    let Ok(s) = read_file(&dir.join("run.json")) else {
        return (None, None, None);
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&s) else {
        return (None, None, None);
    };
    (
        v["wall_time_s"].as_f64(),
        v["cpu_time_s"].as_f64(),
        v["cores"].as_f64(),
    )
}

/// Parses `discharge.txt` of the exported LIGGGHTS hopper input: a title
/// line, then `t_s mass_above_kg count_above` rows.
pub fn parse_liggghts_discharge(text: &str) -> std::result::Result<(Vec<f64>, Vec<f64>), String> {
    let (mut t, mut m) = (Vec::new(), Vec::new());
    for (n, l) in text.lines().enumerate() {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with("t_s") {
            continue;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.len() < 2 {
            return Err(format!("line {}: `{l}` has fewer than 2 columns", n + 1));
        }
        let p = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| format!("line {}: bad number `{s}`", n + 1))
        };
        t.push(p(f[0])?);
        m.push(p(f[1])?);
    }
    if t.is_empty() {
        return Err("no samples".into());
    }
    let m0 = m[0];
    Ok((t, m.into_iter().map(|x| m0 - x).collect()))
}

fn read_liggghts(dir: &Path, hm: &HopperMeta, meta: &ExportMeta, label: &str) -> Result<Series> {
    let path = dir.join("discharge.txt");
    let (t, m) =
        parse_liggghts_discharge(&read_file(&path)?).map_err(|e| Error::parse(&path, e))?;
    let (wall, cpu, cores) = run_json(dir);
    Ok(Series {
        label: label.into(),
        code: "liggghts".into(),
        dir: dir.into(),
        t,
        mass_out: m,
        diameter: hm.mean_diameter * hm.coarse_grain,
        density: hm.density,
        particles: Some(meta.parcels),
        wall_s: wall,
        cpu_s: cpu,
        cores,
    })
}

/// The series of a code whose reader gives the mass above the plane at
/// each output time: discharged = the first sample's mass minus the current.
#[allow(clippy::too_many_arguments)]
fn from_mass_above(
    dir: &Path,
    hm: &HopperMeta,
    label: &str,
    code: &str,
    particles: Option<usize>,
    t: Vec<f64>,
    m: Vec<f64>,
) -> Result<Series> {
    if t.is_empty() {
        return Err(Error::Other(format!(
            "{}: no time folders with the solids",
            dir.display()
        )));
    }
    let m0 = m[0];
    let (wall, cpu, cores) = run_json(dir);
    Ok(Series {
        label: label.into(),
        code: code.into(),
        dir: dir.into(),
        t,
        mass_out: m.into_iter().map(|x| m0 - x).collect(),
        diameter: hm.mean_diameter * hm.coarse_grain,
        density: hm.density,
        particles,
        wall_s: wall,
        cpu_s: cpu,
        cores,
    })
}

fn read_mppic(dir: &Path, hm: &HopperMeta, meta: &ExportMeta, label: &str) -> Result<Series> {
    let (t, m) = crate::mppic_hopper::mass_above(dir, hm.plane)?;
    from_mass_above(dir, hm, label, "mppic", Some(meta.parcels), t, m)
}

/// twoPhaseEulerFoam: ρp ∫ α dV over the cells above the plane
/// ([`crate::twofluid_hopper::mass_above`]); no particles to count.
fn read_twofluid(dir: &Path, hm: &HopperMeta, label: &str) -> Result<Series> {
    let (t, m) = crate::twofluid_hopper::mass_above(dir)?;
    from_mass_above(dir, hm, label, crate::twofluid_hopper::CODE, None, t, m)
}

/// Reads a run folder: an exported and run LIGGGHTS or MPPICFoam folder
/// (`export.json`, `hopper.json`) or a cpfd run folder (`monitors.csv`) of
/// the hopper `hm` (the facts of the case file).
pub fn read_run(dir: &Path, hm: &HopperMeta, label: &str) -> Result<Series> {
    if dir.join(crate::meta::EXPORT_JSON).exists() {
        let meta = ExportMeta::read(dir)?;
        let own = HopperMeta::read(dir)?;
        if own.case_name != hm.case_name {
            return Err(Error::Other(format!(
                "{}: exported from case `{}`, not `{}`",
                dir.display(),
                own.case_name,
                hm.case_name
            )));
        }
        match meta.code.as_str() {
            "liggghts" => read_liggghts(dir, &own, &meta, label),
            "mppic" => read_mppic(dir, &own, &meta, label),
            "two-phase" => read_twofluid(dir, &own, label),
            c => Err(Error::Other(format!(
                "{}: no hopper discharge reader for code `{c}`",
                dir.display()
            ))),
        }
    } else if dir.join("monitors.csv").exists() {
        read_cpfd(dir, hm, label)
    } else {
        Err(Error::Other(format!(
            "{}: neither export.json (LIGGGHTS, MPPICFoam, twoPhaseEulerFoam) nor monitors.csv (cpfd)",
            dir.display()
        )))
    }
}

/// `discharge.csv`: `time_s,discharged_mass_kg`.
pub fn series_csv(s: &Series) -> String {
    let mut out = String::from("time_s,discharged_mass_kg\n");
    for (t, m) in s.t.iter().zip(&s.mass_out) {
        out.push_str(&format!("{t},{m}\n"));
    }
    out
}

/// A comparison spec file (TOML), one per setup.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// The case file, relative to the spec file.
    pub case: String,
    /// The fit window [s].
    pub t_start: f64,
    pub t_end: f64,
    /// Sub-windows for the spread.
    #[serde(default = "three")]
    pub windows: usize,
    pub beverloo: BeverlooSpec,
    /// Pairs of runs (by label) whose rates must agree.
    #[serde(default)]
    pub pair: Vec<PairSpec>,
    /// Runs whose rate must agree with Beverloo at their own diameter.
    #[serde(default)]
    pub theory: Vec<TheorySpec>,
}

fn three() -> usize {
    3
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeverlooSpec {
    pub c: f64,
    pub k: f64,
    pub bulk_fraction: f64,
    /// Orifice diameter [m].
    pub orifice: f64,
    pub cone_half_angle_deg: f64,
    pub phi_d_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairSpec {
    /// The run under test and the reference: |rate_a / rate_b − 1| ≤ tolerance.
    pub a: String,
    pub b: String,
    /// Needed (> 0) unless `report_only`.
    #[serde(default)]
    pub tolerance: f64,
    /// The difference is tabled but not checked (no target for the pair).
    #[serde(default)]
    pub report_only: bool,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TheorySpec {
    pub run: String,
    pub tolerance: f64,
}

impl Spec {
    pub fn read(path: &Path) -> Result<Spec> {
        let text = read_file(path)?;
        let s: Spec = toml::from_str(&text).map_err(|e| Error::parse(path, e.to_string()))?;
        if s.t_start.is_nan() || s.t_end.is_nan() || s.t_end <= s.t_start {
            return Err(Error::parse(path, "t_end must be after t_start"));
        }
        let bad = |t: f64| t.is_nan() || t <= 0.0;
        if let Some(p) = s.pair.iter().find(|p| !p.report_only && bad(p.tolerance)) {
            return Err(Error::parse(
                path,
                format!("pair {}–{}: tolerance must be > 0", p.a, p.b),
            ));
        }
        if let Some(t) = s.theory.iter().find(|t| bad(t.tolerance)) {
            return Err(Error::parse(
                path,
                format!("theory {}: tolerance must be > 0", t.run),
            ));
        }
        if s.windows == 0 {
            return Err(Error::parse(path, "windows must be ≥ 1"));
        }
        Ok(s)
    }
    /// The case file's path.
    pub fn case_path(&self, spec_path: &Path) -> PathBuf {
        spec_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.case)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRow {
    pub label: String,
    pub code: String,
    pub dir: String,
    pub diameter_m: f64,
    pub particles: Option<usize>,
    pub fit: Fit,
    pub beverloo: f64,
    pub vs_beverloo: f64,
    pub wall_s: Option<f64>,
    pub cpu_s: Option<f64>,
    pub cores: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// "pair" or "beverloo".
    pub kind: String,
    pub a: String,
    pub b: String,
    pub rate_a: f64,
    pub rate_b: f64,
    /// rate_a / rate_b − 1.
    pub difference: f64,
    pub tolerance: f64,
    /// Tabled only: `pass` is then always true.
    #[serde(default)]
    pub report_only: bool,
    pub pass: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub case: String,
    pub t_start: f64,
    pub t_end: f64,
    pub runs: Vec<RunRow>,
    pub checks: Vec<Check>,
}

impl Report {
    pub fn all_pass(&self) -> bool {
        self.checks.iter().all(|c| c.pass)
    }
}

/// Fits every run and makes the spec's checks. A label named by the spec
/// but not given is an error.
pub fn compare(spec: &Spec, case_name: &str, gravity: f64, runs: &[Series]) -> Result<Report> {
    let bev = Beverloo {
        c: spec.beverloo.c,
        k: spec.beverloo.k,
        bulk_fraction: spec.beverloo.bulk_fraction,
        orifice: spec.beverloo.orifice,
        cone_half_angle_deg: spec.beverloo.cone_half_angle_deg,
        phi_d_deg: spec.beverloo.phi_d_deg,
        gravity,
    };
    let mut rows = Vec::new();
    for s in runs {
        let f = fit(s, spec.t_start, spec.t_end, spec.windows)?;
        let w = bev.rate(s.density, s.diameter);
        rows.push(RunRow {
            label: s.label.clone(),
            code: s.code.clone(),
            dir: s.dir.display().to_string(),
            diameter_m: s.diameter,
            particles: s.particles,
            vs_beverloo: f.rate / w - 1.0,
            fit: f,
            beverloo: w,
            wall_s: s.wall_s,
            cpu_s: s.cpu_s,
            cores: s.cores,
        });
    }
    let find = |l: &str| -> Result<&RunRow> {
        rows.iter().find(|r| r.label == l).ok_or_else(|| {
            Error::Other(format!(
                "the spec checks the run `{l}`, which was not given (--run {l}=DIR)"
            ))
        })
    };
    let mut checks = Vec::new();
    for p in &spec.pair {
        // A report-only pair of runs not given is left out, not an error.
        let given = |l: &str| rows.iter().any(|r| r.label == l);
        if p.report_only && !(given(&p.a) && given(&p.b)) {
            continue;
        }
        let (a, b) = (find(&p.a)?, find(&p.b)?);
        let d = a.fit.rate / b.fit.rate - 1.0;
        checks.push(Check {
            kind: "pair".into(),
            a: a.label.clone(),
            b: b.label.clone(),
            rate_a: a.fit.rate,
            rate_b: b.fit.rate,
            difference: d,
            tolerance: p.tolerance,
            report_only: p.report_only,
            pass: p.report_only || d.abs() <= p.tolerance,
        });
    }
    for th in &spec.theory {
        let a = find(&th.run)?;
        checks.push(Check {
            kind: "beverloo".into(),
            a: a.label.clone(),
            b: format!("Beverloo at d = {:.1} µm", a.diameter_m * 1e6),
            rate_a: a.fit.rate,
            rate_b: a.beverloo,
            difference: a.vs_beverloo,
            tolerance: th.tolerance,
            report_only: false,
            pass: a.vs_beverloo.abs() <= th.tolerance,
        });
    }
    Ok(Report {
        case: case_name.into(),
        t_start: spec.t_start,
        t_end: spec.t_end,
        runs: rows,
        checks,
    })
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("–".into(), |x| format!("{x:.prec$}"))
}

/// The report as Markdown.
pub fn markdown(r: &Report) -> String {
    let mut s = format!(
        "Hopper discharge, case `{}`: rate = least-squares slope of the mass below the discharge plane over {}–{} s\n\n\
         | run | code | particles | d [µm] | rate [kg/s] | sub-window rates [kg/s] | spread | Beverloo(d) [kg/s] | vs Beverloo | wall [s] | CPU [s] | cores |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
        r.case, r.t_start, r.t_end
    );
    for x in &r.runs {
        s.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.5} | {} | {:.1} % | {:.5} | {:+.1} % | {} | {} | {} |\n",
            x.label,
            x.code,
            x.particles.map_or("–".into(), |p| p.to_string()),
            x.diameter_m * 1e6,
            x.fit.rate,
            x.fit
                .window_rates
                .iter()
                .map(|w| format!("{w:.5}"))
                .collect::<Vec<_>>()
                .join(", "),
            100.0 * x.fit.spread,
            x.beverloo,
            100.0 * x.vs_beverloo,
            opt(x.wall_s, 1),
            opt(x.cpu_s, 1),
            opt(x.cores, 0)
        ));
    }
    s.push_str("\n| check | a | b | rate a [kg/s] | rate b [kg/s] | a/b − 1 | tolerance | result |\n|---|---|---|---|---|---|---|---|\n");
    for c in &r.checks {
        s.push_str(&format!(
            "| {} | {} | {} | {:.5} | {:.5} | {:+.1} % | {} | {} |\n",
            c.kind,
            c.a,
            c.b,
            c.rate_a,
            c.rate_b,
            100.0 * c.difference,
            if c.report_only {
                "report only".to_string()
            } else {
                format!("±{:.0} %", 100.0 * c.tolerance)
            },
            if c.report_only {
                "—"
            } else if c.pass {
                "pass"
            } else {
                "FAIL"
            }
        ));
    }
    s
}
