//! cpfd: a CPFD / MP-PIC solver for dense particle–fluid and granular flow.
//!
//! Data flows one way: case file → [`scene::Scene`] → time loop → writers.
//! The physics modules never parse input or write files: [`case`] is the
//! only module that knows TOML, [`io`] the only one that writes files.

pub mod case;
pub mod driver;
pub mod fluid;
pub mod geometry;
pub mod grid;
pub mod io;
pub mod models;
pub mod particles;
pub mod presets;
pub mod scene;
pub mod solver;
pub mod state;
pub mod theory;
