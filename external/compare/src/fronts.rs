//! Interface (layer-height) histories of any code's run, measured by cpfd's
//! own rule, and their fall speeds against the theory of the same case.
//!
//! * A **cpfd run folder** has `monitors.csv` with the `interfaces` monitor's
//!   columns `<name>_upper [m]` and `<name>_lower [m]`: the fronts as the
//!   solver found them, used as they are.
//! * An **external run folder** has `profiles.csv` (`time_s, z_m, species,
//!   volume_fraction`, one row per slab = cell layer). At every output time
//!   each species' slab profile is interpolated linearly onto the monitor's
//!   heights ([`cpfd::theory::scene::InterfacesMonitor::heights`]; held
//!   constant below the first and above the last slab centre, as the
//!   solver's `layer_profile` does), and the front is found with
//!   [`detect_front`] and [`Rule::given`] at the species' fill concentration
//!   — exactly what the solver's `interfaces` monitor does with its own
//!   cross-section profile.
//!
//! Both then go through [`compare_fronts`], which fits the run and the theory
//! over the same window (10–70 % of the drop to the final sediment).

use crate::error::{Error, Result};
use crate::profiles::{self, Row};
use cpfd::scene::Scene;
use cpfd::theory::interfaces::{detect_front, Rule};
use cpfd::theory::scene::{compare_fronts, FrontComparison, InterfacesMonitor};
use std::collections::BTreeMap;
use std::path::Path;

/// A run's interface heights at its sample times (`NaN` where not found).
#[derive(Debug, Clone, PartialEq)]
pub struct RunFronts {
    pub times: Vec<f64>,
    pub upper: Vec<f64>,
    /// `None` when the case's monitor has no large species.
    pub lower: Option<Vec<f64>>,
}

/// Linear interpolation of a slab profile (`zc` increasing slab centres,
/// `phi` their values) at `z`, constant beyond the end centres.
pub fn interpolate(zc: &[f64], phi: &[f64], z: f64) -> f64 {
    assert_eq!(zc.len(), phi.len());
    let n = zc.len();
    if n == 0 {
        return 0.0;
    }
    if z <= zc[0] {
        return phi[0];
    }
    if z >= zc[n - 1] {
        return phi[n - 1];
    }
    let k = zc.partition_point(|c| *c <= z).clamp(1, n - 1);
    let t = (z - zc[k - 1]) / (zc[k] - zc[k - 1]);
    phi[k - 1] + t * (phi[k] - phi[k - 1])
}

/// Fronts of `rows` (a `profiles.csv`) by the rule of the scene's
/// `interfaces` monitor, at every time in the rows.
pub fn fronts_from_profiles(scene: &Scene, rows: &[Row]) -> std::result::Result<RunFronts, String> {
    let mon = InterfacesMonitor::of(scene)?;
    let z = mon.heights(scene);
    // time -> species -> (z, phi)
    let mut by_time: BTreeMap<u64, BTreeMap<usize, Vec<(f64, f64)>>> = BTreeMap::new();
    for r in rows {
        if !r.time.is_finite() || r.time < 0.0 {
            return Err(format!("bad time {} in the profiles", r.time));
        }
        // Non-negative f64s order like their bits.
        by_time
            .entry(r.time.to_bits())
            .or_default()
            .entry(r.species)
            .or_default()
            .push((r.z, r.volume_fraction));
    }
    let on_heights = |slabs: Option<&Vec<(f64, f64)>>| -> Vec<f64> {
        let Some(slabs) = slabs else {
            return vec![0.0; z.len()];
        };
        let mut s = slabs.clone();
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (zc, phi): (Vec<f64>, Vec<f64>) = s.into_iter().unzip();
        z.iter().map(|&h| interpolate(&zc, &phi, h)).collect()
    };
    let slabs: Vec<&BTreeMap<usize, Vec<(f64, f64)>>> = by_time.values().collect();
    let times = by_time.keys().map(|b| f64::from_bits(*b)).collect();
    let out = detect_fronts(&mon, &z, times, |i, sp| on_heights(slabs[i].get(&sp)));
    if out.times.is_empty() {
        return Err("the profiles have no rows".into());
    }
    Ok(out)
}

/// The theory's interface heights at `times` (sorted), by the rule of the
/// scene's `interfaces` monitor on the theory column: the same heights
/// [`compare_fronts`] fits its theory speeds to (`NaN` where no front).
pub fn theory_fronts(scene: &Scene, times: &[f64]) -> std::result::Result<RunFronts, String> {
    use cpfd::theory::scene::{column_for_scene, CELLS, SUB_CLASSES};
    let mon = InterfacesMonitor::of(scene)?;
    let mut col = column_for_scene(scene, SUB_CLASSES, CELLS)?;
    let z = mon.heights(scene);
    let mut at = None;
    Ok(detect_fronts(&mon, &z, times.to_vec(), |i, sp| {
        if at != Some(i) {
            col.advance_to(times[i]);
            at = Some(i);
        }
        col.species_profile(&z, Some(sp))
    }))
}

/// The fronts at each of `times` (the i-th) of the profiles `profile(i,
/// species)` gives on the monitor's heights `z`, by the monitor's rule
/// (the small species' first, then the large one's, at each time).
fn detect_fronts(
    mon: &InterfacesMonitor,
    z: &[f64],
    times: Vec<f64>,
    mut profile: impl FnMut(usize, usize) -> Vec<f64>,
) -> RunFronts {
    let small_rule = Rule::given(mon.plateau_small);
    let large_rule = Rule::given(mon.plateau_large.max(f64::MIN_POSITIVE));
    let found =
        |phi: &[f64], rule: &Rule| detect_front(z, phi, rule).map_or(f64::NAN, |f| f.height);
    let mut out = RunFronts {
        upper: Vec::with_capacity(times.len()),
        lower: mon.large.map(|_| Vec::with_capacity(times.len())),
        times,
    };
    for i in 0..out.times.len() {
        out.upper.push(found(&profile(i, mon.small), &small_rule));
        if let (Some(l), Some(lower)) = (mon.large, out.lower.as_mut()) {
            lower.push(found(&profile(i, l), &large_rule));
        }
    }
    out
}

/// The interface heights of labelled runs as one CSV, `code,time_s,upper_m,lower_m`
/// (empty where not found or where the case has no large species).
pub fn series_csv(runs: &[(String, RunFronts)]) -> String {
    let mut s = String::from("code,time_s,upper_m,lower_m\n");
    let o = |v: f64| {
        if v.is_finite() {
            format!("{v:e}")
        } else {
            String::new()
        }
    };
    for (code, f) in runs {
        for (i, t) in f.times.iter().enumerate() {
            let lower = f.lower.as_ref().map_or(String::new(), |l| o(l[i]));
            s.push_str(&format!("{code},{t:e},{},{lower}\n", o(f.upper[i])));
        }
    }
    s
}

/// Splits one CSV line (fields may be quoted, `""` inside quotes).
fn split_csv(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                fields.last_mut().unwrap().push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(String::new()),
            _ => fields.last_mut().unwrap().push(c),
        }
    }
    fields
}

/// Fronts from a cpfd `monitors.csv` text: the columns `<name>_upper [m]` and
/// (if the case's monitor has a large species) `<name>_lower [m]` of the
/// scene's first `interfaces` monitor.
pub fn fronts_from_monitors(scene: &Scene, text: &str) -> std::result::Result<RunFronts, String> {
    use cpfd::scene::MonitorKind;
    let mon = InterfacesMonitor::of(scene)?;
    let name = scene
        .monitors
        .iter()
        .find(|m| matches!(m.kind, MonitorKind::Interfaces { .. }))
        .map(|m| m.name.clone())
        .ok_or("the case has no `interfaces` monitor")?;
    let mut lines = text.lines();
    let header = split_csv(lines.next().ok_or("empty monitors.csv")?);
    let col = |key: &str| -> std::result::Result<usize, String> {
        let want = format!("{name}_{key} [m]");
        header
            .iter()
            .position(|h| h.trim() == want)
            .ok_or(format!("monitors.csv has no column `{want}`"))
    };
    let iu = col("upper")?;
    let il = match mon.large {
        Some(_) => Some(col("lower")?),
        None => None,
    };
    let mut out = RunFronts {
        times: Vec::new(),
        upper: Vec::new(),
        lower: il.map(|_| Vec::new()),
    };
    for (n, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f = split_csv(line);
        let num = |i: usize| -> std::result::Result<f64, String> {
            let s = f
                .get(i)
                .ok_or(format!("monitors.csv line {}: too few fields", n + 2))?;
            s.trim()
                .parse::<f64>()
                .map_err(|_| format!("monitors.csv line {}: `{s}` is not a number", n + 2))
        };
        out.times.push(num(0)?);
        out.upper.push(num(iu)?);
        if let (Some(i), Some(lower)) = (il, out.lower.as_mut()) {
            lower.push(num(i)?);
        }
    }
    Ok(out)
}

/// Where a run's fronts came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// cpfd's `monitors.csv`.
    Monitors,
    /// Another code's `profiles.csv`.
    Profiles,
}

/// One run folder, read.
#[derive(Debug, Clone)]
pub struct Run {
    /// The code (`run.json`'s `code`, `cpfd` for a monitors.csv folder, else
    /// the folder's name).
    pub code: String,
    pub folder: String,
    pub source: Source,
    pub fronts: RunFronts,
    /// `run.json`'s `wall_time_s`, if present.
    pub wall_time: Option<f64>,
}

/// A string or number field of a flat JSON file.
fn json_field(path: &Path, key: &str) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get(key).cloned()
}

/// Reads a run folder: `monitors.csv` if present (cpfd), else `profiles.csv`.
pub fn read_run(scene: &Scene, dir: &Path) -> Result<Run> {
    let monitors = dir.join("monitors.csv");
    let profiles_csv = dir.join("profiles.csv");
    let run_json = dir.join("run.json");
    let (source, fronts, default_code) = if monitors.is_file() {
        let text = crate::error::read_file(&monitors)?;
        let f = fronts_from_monitors(scene, &text).map_err(|m| Error::parse(&monitors, m))?;
        (Source::Monitors, f, "cpfd".to_string())
    } else if profiles_csv.is_file() {
        let rows = profiles::read_csv_file(&profiles_csv)?;
        let f = fronts_from_profiles(scene, &rows).map_err(|m| Error::parse(&profiles_csv, m))?;
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        (Source::Profiles, f, name)
    } else {
        return Err(Error::Other(format!(
            "{}: neither monitors.csv nor profiles.csv",
            dir.display()
        )));
    };
    let code = json_field(&run_json, "code")
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or(default_code);
    let wall_time = json_field(&run_json, "wall_time_s").and_then(|v| v.as_f64());
    Ok(Run {
        code,
        folder: dir.display().to_string(),
        source,
        fronts,
        wall_time,
    })
}

/// One line of the table.
#[derive(Debug, Clone)]
pub struct TableRow {
    pub code: String,
    pub folder: String,
    pub source: Source,
    pub wall_time: Option<f64>,
    pub cmp: FrontComparison,
}

impl TableRow {
    /// Error of the upper speed against the theory [%].
    pub fn upper_error(&self) -> f64 {
        pct(self.cmp.run_upper.speed, self.cmp.theory_upper.speed)
    }
    /// Error of the lower speed against the theory [%], if there is one.
    pub fn lower_error(&self) -> Option<f64> {
        match (self.cmp.run_lower, self.cmp.theory_lower) {
            (Some(r), Some(t)) => Some(pct(r.speed, t.speed)),
            _ => None,
        }
    }
}

fn pct(run: f64, theory: f64) -> f64 {
    100.0 * (run - theory) / theory
}

/// Compares a run with the theory of `scene` (see [`compare_fronts`]).
pub fn compare_run(scene: &Scene, run: &Run) -> std::result::Result<TableRow, String> {
    let f = &run.fronts;
    let cmp = compare_fronts(scene, &f.times, &f.upper, f.lower.as_deref())?;
    Ok(TableRow {
        code: run.code.clone(),
        folder: run.folder.clone(),
        source: run.source,
        wall_time: run.wall_time,
        cmp,
    })
}

const MM: f64 = 1e3;

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".to_string(), |v| format!("{v:.digits$}"))
}

/// The table as markdown (speeds in mm/s).
pub fn markdown(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "| code | run | upper [mm/s] | theory [mm/s] | error | lower [mm/s] | theory [mm/s] | error | fit points (upper/lower) | wall [s] |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let c = &r.cmp;
        s.push_str(&format!(
            "| {} | `{}` | {:.4} | {:.4} | {:+.1} % | {} | {} | {} | {}/{} | {} |\n",
            r.code,
            r.folder,
            c.run_upper.speed * MM,
            c.theory_upper.speed * MM,
            r.upper_error(),
            opt(c.run_lower.map(|f| f.speed * MM), 4),
            opt(c.theory_lower.map(|f| f.speed * MM), 4),
            r.lower_error()
                .map_or("—".to_string(), |e| format!("{e:+.1} %")),
            c.run_upper.points,
            c.run_lower
                .map_or("—".to_string(), |f| f.points.to_string()),
            opt(r.wall_time, 1),
        ));
    }
    s
}

/// The table as CSV (speeds in m/s, errors in %).
pub fn csv(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "code,run,upper_m_s,theory_upper_m_s,upper_error_pct,lower_m_s,theory_lower_m_s,lower_error_pct,upper_points,lower_points,wall_time_s\n",
    );
    let o = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
    for r in rows {
        let c = &r.cmp;
        s.push_str(&format!(
            "{},\"{}\",{:e},{:e},{:.3},{},{},{},{},{},{}\n",
            r.code,
            r.folder.replace('"', "\"\""),
            c.run_upper.speed,
            c.theory_upper.speed,
            r.upper_error(),
            o(c.run_lower.map(|f| f.speed)),
            o(c.theory_lower.map(|f| f.speed)),
            r.lower_error().map_or(String::new(), |e| format!("{e:.3}")),
            c.run_upper.points,
            c.run_lower.map_or(String::new(), |f| f.points.to_string()),
            o(r.wall_time),
        ));
    }
    s
}
