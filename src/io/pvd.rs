//! The ParaView time-series index `series.pvd`.
//!
//! Format (a VTK XML "Collection", as ParaView's own PVD writer makes it,
//! plus `group` and `name`):
//! ```xml
//! <?xml version="1.0"?>
//! <VTKFile type="Collection" version="0.1" byte_order="LittleEndian">
//!   <Collection>
//!     <DataSet timestep="0.0" group="" part="0" name="grid" file="grid_000000.vtu"/>
//!     <DataSet timestep="0.0" group="" part="1" name="parcels" file="parcels_000000.vtu"/>
//!   </Collection>
//! </VTKFile>
//! ```
//! ParaView's PVD reader offers the distinct `timestep` values (parsed with
//! `strtod`) as the time steps; for one time it selects the entries whose
//! `timestep` *string* equals it and makes each a block of a multiblock, in
//! file order, named by `name` (block 0 the grid, block 1 the parcels). So
//! the grid and parcels entries of one time are written with the identical
//! time string (Rust's shortest round-trip `{:?}` form). `part` (0 grid,
//! 1 parcels, as ParaView numbers the inputs of its writer) and `group=""`
//! are informative for other readers; pyvista reads `part`. `file` is
//! relative to the `.pvd` file's directory.
//!
//! The file is rewritten atomically after every addition, so it is always
//! complete and lists only files that were already written (add an entry
//! only after its `.vtu` has been written).

use std::path::{Path, PathBuf};

use super::atomic::write_atomic;
use super::error::{IoError, Result};
use super::vtu::write_xml_escaped;

/// Which block of the multiblock an entry is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// `part="0"`: the grid `.vtu`.
    Grid = 0,
    /// `part="1"`: the parcels `.vtu`.
    Parcels = 1,
}

impl Part {
    /// The block name written as the `name` attribute.
    pub fn name(self) -> &'static str {
        match self {
            Part::Grid => "grid",
            Part::Parcels => "parcels",
        }
    }
}

/// One `DataSet` entry of the collection.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub time: f64,
    pub part: Part,
    /// Path relative to the `.pvd` file, `/`-separated.
    pub file: String,
}

/// A growing time series, mirrored to its `.pvd` file.
#[derive(Debug)]
pub struct Series {
    path: PathBuf,
    entries: Vec<Entry>,
}

impl Series {
    /// Starts an empty series at `path` and writes the (empty, valid)
    /// collection, replacing any earlier file.
    pub fn create(path: impl Into<PathBuf>) -> Result<Self> {
        let s = Series {
            path: path.into(),
            entries: Vec::new(),
        };
        s.rewrite()?;
        Ok(s)
    }

    /// Starts a series that already lists `frames` (time, grid file,
    /// parcels file), as an interrupted run had written them, and writes it.
    pub fn resume(path: impl Into<PathBuf>, frames: &[(f64, String, String)]) -> Result<Self> {
        let mut s = Series {
            path: path.into(),
            entries: Vec::new(),
        };
        for (t, g, p) in frames {
            s.push(*t, Part::Grid, g)?;
            s.push(*t, Part::Parcels, p)?;
        }
        s.rewrite()?;
        Ok(s)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// Adds one entry and rewrites the file.
    pub fn add(&mut self, time: f64, part: Part, file: &str) -> Result<()> {
        self.push(time, part, file)?;
        self.rewrite()
    }

    /// Adds the grid and the parcels file of one output time, rewriting the
    /// file once.
    pub fn add_frame(&mut self, time: f64, grid_file: &str, parcels_file: &str) -> Result<()> {
        self.push(time, Part::Grid, grid_file)?;
        self.push(time, Part::Parcels, parcels_file)?;
        self.rewrite()
    }

    fn push(&mut self, time: f64, part: Part, file: &str) -> Result<()> {
        if !time.is_finite() {
            return Err(IoError::invalid(
                &self.path,
                format!("non-finite time {time} for {file:?}"),
            ));
        }
        if file.is_empty() || Path::new(file).is_absolute() {
            return Err(IoError::invalid(
                &self.path,
                format!("entry file {file:?} must be a relative path"),
            ));
        }
        self.entries.push(Entry {
            time,
            part,
            file: file.replace('\\', "/"),
        });
        Ok(())
    }

    fn rewrite(&self) -> Result<()> {
        write_atomic(&self.path, |w| {
            w.write_all(
                b"<?xml version=\"1.0\"?>\n\
                  <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  \
                  <Collection>\n",
            )?;
            for e in &self.entries {
                // `{:?}` prints the shortest representation that reads back
                // to the same f64 (exponent form for very small/large values).
                write!(
                    w,
                    "    <DataSet timestep=\"{:?}\" group=\"\" part=\"{}\" name=\"{}\" file=\"",
                    e.time,
                    e.part as u8,
                    e.part.name()
                )?;
                write_xml_escaped(w, &e.file)?;
                w.write_all(b"\"/>\n")?;
            }
            w.write_all(b"  </Collection>\n</VTKFile>\n")
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rewrites_after_each_addition() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("series.pvd");
        let mut s = Series::create(&p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains("<Collection>\n  </Collection>"));
        s.add_frame(0.0, "grid_000000.vtu", "parcels_000000.vtu")
            .unwrap();
        s.add(1e-7, Part::Grid, "grid_000001.vtu").unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.contains(
            r#"<DataSet timestep="0.0" group="" part="0" name="grid" file="grid_000000.vtu"/>"#
        ));
        assert!(text
            .contains(r#"<DataSet timestep="0.0" group="" part="1" name="parcels" file="parcels_000000.vtu"/>"#));
        assert!(text.contains(
            r#"<DataSet timestep="1e-7" group="" part="0" name="grid" file="grid_000001.vtu"/>"#
        ));
        assert_eq!(s.entries().len(), 3);
        assert!(s.add(f64::NAN, Part::Grid, "x.vtu").is_err());
        assert!(s.add(1.0, Part::Grid, "/abs/x.vtu").is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
