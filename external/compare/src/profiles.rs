//! Solids volume fraction profiles along the gravity axis, per species, from
//! particles or parcels: the one algorithm every code's output goes through.
//!
//! A profile at time t is the solids volume of each species whose particle
//! *centres* lie in a slab, divided by the slab volume (cross-section × slab
//! height). The slabs are the case's cell layers along the axis.

use crate::error::{Error, Result};
use crate::meta::ProfileSpec;
use std::io::Write;
use std::path::Path;

/// One particle or parcel: its coordinate along the profile axis, species
/// index and the solids volume it carries [m³] (np × π d³ / 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Carrier {
    pub coord: f64,
    pub species: usize,
    pub volume: f64,
}

/// One row of `profiles.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub time: f64,
    /// Centre of the slab [m].
    pub z: f64,
    pub species: usize,
    pub volume_fraction: f64,
}

pub const CSV_HEADER: &str = "time_s,z_m,species,volume_fraction";

/// Bins `carriers` into the slabs of `spec`, one row per slab and species
/// (`nspecies` species, empty slabs included). Carriers outside [lo, hi]
/// are left out; a carrier exactly at `hi` counts in the top slab.
pub fn bin(time: f64, carriers: &[Carrier], spec: &ProfileSpec, nspecies: usize) -> Vec<Row> {
    let h = (spec.hi - spec.lo) / spec.bins as f64;
    let mut vol = vec![0.0; spec.bins * nspecies];
    for c in carriers {
        if c.species >= nspecies || !(c.coord >= spec.lo && c.coord <= spec.hi) {
            continue;
        }
        let k = (((c.coord - spec.lo) / h).floor() as usize).min(spec.bins - 1);
        vol[c.species * spec.bins + k] += c.volume;
    }
    let slab = spec.area * h;
    let mut rows = Vec::with_capacity(vol.len());
    for s in 0..nspecies {
        for k in 0..spec.bins {
            rows.push(Row {
                time,
                z: spec.lo + (k as f64 + 0.5) * h,
                species: s,
                volume_fraction: vol[s * spec.bins + k] / slab,
            });
        }
    }
    rows
}

/// Writes the rows as CSV with [`CSV_HEADER`].
pub fn write_csv<W: Write>(rows: &[Row], mut w: W) -> std::io::Result<()> {
    writeln!(w, "{CSV_HEADER}")?;
    for r in rows {
        writeln!(
            w,
            "{},{},{},{:e}",
            r.time, r.z, r.species, r.volume_fraction
        )?;
    }
    Ok(())
}

pub fn write_csv_file(rows: &[Row], path: &Path) -> Result<()> {
    let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut w = std::io::BufWriter::new(f);
    write_csv(rows, &mut w).map_err(|e| Error::io(path, e))?;
    w.flush().map_err(|e| Error::io(path, e))
}

/// Parses `profiles.csv` text.
pub fn parse_csv(text: &str) -> std::result::Result<Vec<Row>, String> {
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == CSV_HEADER => {}
        Some((_, h)) => return Err(format!("header `{h}`, expected `{CSV_HEADER}`")),
        None => return Err("empty file".into()),
    }
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 4 {
            return Err(format!("line {}: {} fields, expected 4", i + 1, f.len()));
        }
        let num = |s: &str| {
            s.parse::<f64>()
                .map_err(|_| format!("line {}: `{s}` is not a number", i + 1))
        };
        rows.push(Row {
            time: num(f[0])?,
            z: num(f[1])?,
            species: f[2]
                .parse()
                .map_err(|_| format!("line {}: bad species `{}`", i + 1, f[2]))?,
            volume_fraction: num(f[3])?,
        });
    }
    Ok(rows)
}

pub fn read_csv_file(path: &Path) -> Result<Vec<Row>> {
    let text = crate::error::read_file(path)?;
    parse_csv(&text).map_err(|m| Error::parse(path, m))
}

/// Total solids volume [m³] of one species at one time implied by the rows.
pub fn solids_volume(rows: &[Row], spec: &ProfileSpec, time: f64, species: usize) -> f64 {
    let slab = spec.area * (spec.hi - spec.lo) / spec.bins as f64;
    rows.iter()
        .filter(|r| r.time == time && r.species == species)
        .map(|r| r.volume_fraction * slab)
        .sum()
}
