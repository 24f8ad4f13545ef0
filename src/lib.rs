//! cpfd: a CPFD / MP-PIC solver for dense particle–fluid and granular flow.
//!
//! Data flows one way: case file → [`scene::Scene`] → time loop → writers.
//! The physics modules never parse input or write files.

pub mod io;
pub mod scene;
pub mod fluid;
pub mod geometry;
pub mod grid;
pub mod models;
pub mod particles;
pub mod solver;
