//! The HDF5 results file `results.h5`.
//!
//! Layout:
//! ```text
//! /                       attributes: format = "cpfd-results", format_version = 1 (u32),
//!                                     case_name, solver_version (strings),
//!                                     origin [3] f64 [m], spacing [3] f64 [m],
//!                                     cells [3] u64 (nx, ny, nz)
//! /frames/000000          one group per output, numbered 0, 1, 2, … in write order
//!     attributes: time f64 [s], step u64, case_name, solver_version, n_parcels u64
//!     cells/<name>        per-cell field, shape [nz, ny, nx] (scalar) or
//!                         [nz, ny, nx, ncomp] (C order: x fastest, so the flat
//!                         index i + nx*(j + ny*k) of the solver is kept as is)
//!     parcels/position    [n, 3] f64 [m]
//!     parcels/<name>      per-parcel field, shape [n] or [n, ncomp]
//!                         (so no parcel field may be called `position`)
//! ```
//! Every dataset carries a string attribute `unit`. Element types: f64, u32,
//! u64 as in the [`Frame`](super::frame::Frame). With zero parcels the
//! parcel datasets exist with a zero-length first dimension.
//!
//! Atomicity: the file grows during the run, so it is created as
//! `results.h5.partial` and flushed after each frame (a crashed run leaves a
//! readable `.partial` of all completed frames). [`ResultsFile::finish`]
//! closes it, `fsync`s it and renames it to `results.h5`, so the final name
//! only ever holds a complete file. Dropping a `ResultsFile` without
//! `finish` leaves the `.partial` file.
//!
//! Caveat: the HDF5 library keeps the file open and `flock`ed until
//! `finish`, and opens it without `O_CLOEXEC`; a child process spawned in the
//! meantime inherits the descriptor and the lock (HDF5 readers then get
//! EAGAIN until the child exits; `HDF5_USE_FILE_LOCKING=FALSE` avoids that).

use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5::types::VarLenUnicode;
use hdf5::{Group, H5Type, Location};

use super::atomic::{partial_path, publish_partial};
use super::error::{IoError, Result};
use super::frame::{Field, FieldData, Frame};

/// Value of the root attribute `format`.
pub const FORMAT_NAME: &str = "cpfd-results";
/// Value of the root attribute `format_version`.
pub const FORMAT_VERSION: u32 = 1;

/// An open results file (under its `.partial` name until [`finish`](Self::finish)).
pub struct ResultsFile {
    file: hdf5::File,
    partial: PathBuf,
    path: PathBuf,
    frames: hdf5::Group,
    n_frames: usize,
    /// Grid of the first frame; every later frame must match it.
    grid: Option<([f64; 3], [f64; 3], [usize; 3])>,
}

impl ResultsFile {
    /// Creates `<path>.partial` (truncating any leftover) with the root
    /// attributes `format`, `format_version`, `case_name`, `solver_version`.
    /// The grid attributes are added by the first [`write_frame`](Self::write_frame).
    pub fn create(path: impl Into<PathBuf>, case_name: &str, solver_version: &str) -> Result<Self> {
        let path = path.into();
        let partial = partial_path(&path);
        let h = |e| IoError::hdf5(&partial, e);
        let file = hdf5::File::create(&partial).map_err(h)?;
        str_attr(&file, "format", FORMAT_NAME, &partial)?;
        scalar_attr(&file, "format_version", &FORMAT_VERSION, &partial)?;
        str_attr(&file, "case_name", case_name, &partial)?;
        str_attr(&file, "solver_version", solver_version, &partial)?;
        let frames = file.create_group("frames").map_err(h)?;
        file.flush().map_err(h)?;
        Ok(ResultsFile {
            file,
            partial,
            path,
            frames,
            n_frames: 0,
            grid: None,
        })
    }

    /// Reopens the file of an interrupted run to continue it:
    /// `<path>.partial` (or `<path>` if the run had already published it,
    /// which is then moved back to `.partial`), keeping frames `0..n_frames`
    /// (which must all be there) and removing any later ones.
    pub fn resume(path: impl Into<PathBuf>, n_frames: usize) -> Result<Self> {
        let path = path.into();
        let partial = partial_path(&path);
        if !partial.exists() && path.exists() {
            std::fs::rename(&path, &partial).map_err(|e| IoError::io(&partial, e))?;
        }
        let h = |e| IoError::hdf5(&partial, e);
        let file = hdf5::File::open_rw(&partial).map_err(h)?;
        let format = file
            .attr("format")
            .and_then(|a| a.read_scalar::<VarLenUnicode>())
            .map_err(h)?;
        if format.as_str() != FORMAT_NAME {
            return Err(IoError::invalid(
                &partial,
                format!("not a {FORMAT_NAME} file"),
            ));
        }
        let frames = file.group("frames").map_err(h)?;
        for name in frames.member_names().map_err(h)? {
            match name.parse::<usize>() {
                Ok(i) if i >= n_frames => frames.unlink(&name).map_err(h)?,
                Ok(_) => {}
                Err(_) => {
                    return Err(IoError::invalid(
                        &partial,
                        format!("unexpected group /frames/{name}"),
                    ))
                }
            }
        }
        for i in 0..n_frames {
            if !frames.link_exists(&format!("{i:06}")) {
                return Err(IoError::invalid(
                    &partial,
                    format!(
                        "frame {i:06} is missing; {n_frames} had been written at the checkpoint"
                    ),
                ));
            }
        }
        // The first frame wrote the grid attributes.
        let grid = if file.attr_names().map_err(h)?.iter().any(|n| n == "origin") {
            let v3 = |n: &str| -> Result<[f64; 3]> {
                let v = file.attr(n).and_then(|a| a.read_raw::<f64>()).map_err(h)?;
                v.try_into().map_err(|_| {
                    IoError::invalid(&partial, format!("attribute {n} is not 3 values"))
                })
            };
            let c = file
                .attr("cells")
                .and_then(|a| a.read_raw::<u64>())
                .map_err(h)?;
            let cells: [u64; 3] = c
                .try_into()
                .map_err(|_| IoError::invalid(&partial, "attribute cells is not 3 values"))?;
            Some((v3("origin")?, v3("spacing")?, cells.map(|c| c as usize)))
        } else {
            None
        };
        file.flush().map_err(h)?;
        Ok(ResultsFile {
            file,
            partial,
            path,
            frames,
            n_frames,
            grid,
        })
    }

    /// The final path (`results.h5`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of frames written so far.
    pub fn n_frames(&self) -> usize {
        self.n_frames
    }

    /// Writes `frame` as group `/frames/NNNNNN` and flushes the file.
    /// Returns the group name. All frames must share the grid of the first.
    pub fn write_frame(&mut self, frame: &Frame<'_>) -> Result<String> {
        let p = self.partial.clone();
        frame.validate().map_err(|m| IoError::invalid(&p, m))?;
        let h = |e| IoError::hdf5(&p, e);
        for f in frame.cell_data.iter().chain(&frame.parcel_data) {
            if f.name.contains('/') || f.name == "." {
                return Err(IoError::invalid(
                    &p,
                    format!("field name {:?} is not a valid HDF5 link name", f.name),
                ));
            }
        }
        let grid = (frame.origin, frame.spacing, frame.cells);
        match self.grid {
            None => {
                array_attr(&self.file, "origin", &frame.origin, &p)?;
                array_attr(&self.file, "spacing", &frame.spacing, &p)?;
                let cells = frame.cells.map(|c| c as u64);
                array_attr(&self.file, "cells", &cells, &p)?;
                self.grid = Some(grid);
            }
            Some(g) if g != grid => {
                return Err(IoError::invalid(
                    &p,
                    format!("frame grid {grid:?} differs from the file's grid {g:?}"),
                ))
            }
            Some(_) => {}
        }

        let name = format!("{:06}", self.n_frames);
        let g = self.frames.create_group(&name).map_err(h)?;
        if let Err(e) = write_group(&g, frame, &p) {
            // Do not leave a half-filled group behind (best effort).
            drop(g);
            let _ = self.frames.unlink(&name);
            return Err(e);
        }
        self.file.flush().map_err(h)?;
        self.n_frames += 1;
        Ok(name)
    }

    /// Flushes the file and `fsync`s it, so that what it holds survives a
    /// crash of the machine (before a checkpoint refers to it).
    pub fn sync(&self) -> Result<()> {
        self.file
            .flush()
            .map_err(|e| IoError::hdf5(&self.partial, e))?;
        std::fs::File::open(&self.partial)
            .and_then(|f| f.sync_all())
            .map_err(|e| IoError::io(&self.partial, e))
    }

    /// Closes the file and renames `<path>.partial` to `<path>`.
    pub fn finish(self) -> Result<()> {
        let ResultsFile {
            file,
            partial,
            path,
            frames,
            ..
        } = self;
        drop(frames);
        file.flush().map_err(|e| IoError::hdf5(&partial, e))?;
        file.close().map_err(|e| IoError::hdf5(&partial, e))?;
        publish_partial(&partial, &path)
    }
}

/// Attributes, `cells/` and `parcels/` of one frame group.
fn write_group(g: &Group, frame: &Frame<'_>, p: &Path) -> Result<()> {
    let h = |e| IoError::hdf5(p, e);
    scalar_attr(g, "time", &frame.time, p)?;
    scalar_attr(g, "step", &frame.step, p)?;
    str_attr(g, "case_name", frame.case_name, p)?;
    str_attr(g, "solver_version", frame.solver_version, p)?;
    scalar_attr(g, "n_parcels", &(frame.n_parcels() as u64), p)?;

    let [nx, ny, nz] = frame.cells;
    let cells = g.create_group("cells").map_err(h)?;
    for f in &frame.cell_data {
        field_dataset(&cells, f, &[nz, ny, nx], p)?;
    }
    let parcels = g.create_group("parcels").map_err(h)?;
    let n = frame.n_parcels();
    let pos = parcels
        .new_dataset::<f64>()
        .shape([n, 3])
        .create("position")
        .map_err(h)?;
    if n > 0 {
        pos.write_raw(frame.parcel_positions.as_flattened())
            .map_err(h)?;
    }
    str_attr(&pos, "unit", "m", p)?;
    for f in &frame.parcel_data {
        field_dataset(&parcels, f, &[n], p)?;
    }
    Ok(())
}

fn field_dataset(group: &Group, f: &Field<'_>, shape: &[usize], p: &Path) -> Result<()> {
    let mut dims = shape.to_vec();
    if f.components > 1 {
        dims.push(f.components);
    }
    let ds = match f.data {
        FieldData::F64(d) => dataset(group, f.name, dims, d, p)?,
        FieldData::U32(d) => dataset(group, f.name, dims, d, p)?,
        FieldData::U64(d) => dataset(group, f.name, dims, d, p)?,
    };
    str_attr(&ds, "unit", f.unit, p)
}

fn dataset<T: H5Type>(
    group: &Group,
    name: &str,
    dims: Vec<usize>,
    data: &[T],
    p: &Path,
) -> Result<hdf5::Dataset> {
    let h = |e| IoError::hdf5(p, e);
    let ds = group
        .new_dataset::<T>()
        .shape(dims)
        .create(name)
        .map_err(h)?;
    if !data.is_empty() {
        ds.write_raw(data).map_err(h)?;
    }
    Ok(ds)
}

fn str_attr(loc: &Location, name: &str, value: &str, p: &Path) -> Result<()> {
    let v = VarLenUnicode::from_str(value)
        .map_err(|e| IoError::invalid(p, format!("attribute {name} = {value:?}: {e}")))?;
    scalar_attr(loc, name, &v, p)
}

fn scalar_attr<T: H5Type>(loc: &Location, name: &str, value: &T, p: &Path) -> Result<()> {
    let h = |e| IoError::hdf5(p, e);
    loc.new_attr::<T>()
        .create(name)
        .map_err(h)?
        .write_scalar(value)
        .map_err(h)
}

fn array_attr<T: H5Type>(loc: &Location, name: &str, value: &[T], p: &Path) -> Result<()> {
    loc.new_attr_builder()
        .with_data(value)
        .create(name)
        .map(|_| ())
        .map_err(|e| IoError::hdf5(p, e))
}
