//! cpfd: a CPFD / MP-PIC solver for dense particle–fluid and granular flow.
//!
//! Data flows one way: case file → [`scene::Scene`] → time loop → writers.
//! The physics modules never parse input or write files.

pub mod case;
pub mod scene;
