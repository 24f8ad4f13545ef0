//! Output of a run: the writers of every result file, fed with plain
//! [`Frame`] views by the solver. Nothing here does physics.
//!
//! An output folder contains:
//!
//! | file | module | content |
//! |---|---|---|
//! | `grid_NNNNNN.vtu` | [`vtu`] | hexahedral grid with cell fields |
//! | `parcels_NNNNNN.vtu` | [`vtu`] | parcels as vertices with point fields |
//! | `series.pvd` | [`pvd`] | ParaView time series of the `.vtu` files |
//! | `results.h5` | [`hdf5`] | all frames, grid as root attributes |
//! | `monitors.csv` | [`monitors`] | monitor samples with units in the header |
//! | `summary.json` | [`summary`] | run summary (`status` completed or failed) |
//! | `checkpoints/checkpoint_N.ckpt` | [`checkpoint`] | the complete state at step N, for `--restart` |
//! | `*.stl` (`cpfd export-stl`) | [`stl`] | the walls as closed triangle surfaces |
//!
//! Atomicity rule: a file under its final name is always complete. Files
//! written in one go go through [`atomic::write_atomic`] (temporary file in
//! the same directory, `fsync`, rename). Files that grow during the run
//! (`results.h5`, `monitors.csv`) live under `<name>.partial` until their
//! `finish()` renames them; an interrupted run leaves only `.partial` files
//! for those. (`series.pvd` is rewritten atomically after each addition.)
//! A run that fails closes and publishes them as they are (complete rows
//! and frames up to the failure) and says so in `summary.json`.
//! [`run_dir`] recognises, clears and cuts back the files of a run as a whole.
//!
//! All errors are returned as [`IoError`], naming the file; nothing panics on
//! an I/O failure.

pub mod atomic;
pub mod checkpoint;
pub mod error;
pub mod frame;
pub mod hdf5;
pub mod monitors;
pub mod pvd;
pub mod run_dir;
pub mod stl;
pub mod summary;
pub mod vtu;

pub use self::hdf5::ResultsFile;
pub use atomic::write_atomic;
pub use error::{IoError, Result};
pub use frame::{Field, FieldData, Frame};
pub use monitors::MonitorCsv;
pub use pvd::{Part, Series};
pub use stl::{write_stl, write_stl_solids, StlFormat};
pub use summary::{sha256_hex, write_summary};
pub use vtu::{write_grid_vtu, write_parcels_vtu};
