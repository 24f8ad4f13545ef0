//! `export.json`: what an exporter wrote, for the run scripts and the readers.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Name of the metadata file in every exported folder.
pub const EXPORT_JSON: &str = "export.json";

/// How profiles are binned: slabs normal to `axis` between `lo` and `hi`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfileSpec {
    /// 0, 1, 2 for x, y, z (the axis along gravity).
    pub axis: usize,
    pub lo: f64,
    pub hi: f64,
    /// Number of slabs (the case's cells along the axis).
    pub bins: usize,
    /// Cross-section of the simulated domain normal to the axis [m²].
    pub area: f64,
}

/// Written by every exporter next to the other code's input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExportMeta {
    /// "mppic" or "liggghts".
    pub code: String,
    pub case_name: String,
    pub case_file: String,
    /// Species names, by index as in the case.
    pub species: Vec<String>,
    /// Fluid cells (0 for a code without a fluid grid).
    pub cells: usize,
    /// Computational particles: parcels (MPPIC) or particles (DEM).
    pub parcels: usize,
    /// Real particles they stand for.
    pub real_particles: f64,
    /// Time step [s] and number of steps to the end time.
    pub dt: f64,
    pub steps: u64,
    pub end_time: f64,
    /// Interval between outputs [s].
    pub write_interval: f64,
    pub profile: ProfileSpec,
    /// What the setup leaves out or changes, in words; also in the input's header.
    pub notes: Vec<String>,
}

impl ExportMeta {
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::Other(e.to_string()))?;
        crate::error::write_file(&dir.join(EXPORT_JSON), &(text + "\n"))
    }
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(EXPORT_JSON);
        let text = crate::error::read_file(&path)?;
        serde_json::from_str(&text).map_err(|e| Error::parse(&path, e.to_string()))
    }
}
