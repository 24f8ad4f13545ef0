//! Cross-code checks (issue 6): turns a cpfd case file into the inputs of
//! other codes — OpenFOAM's MPPICFoam ([`mppic`]) and LIGGGHTS DEM
//! ([`liggghts`]) — and reads their results back into the common
//! `profiles.csv` ([`profiles`]); [`fronts`] measures any run's interface
//! speeds by cpfd's rule against the theory of the same case.

// Loops over the three axes index several arrays at once; clearer as indices.
#![allow(clippy::needless_range_loop)]

pub mod discharge;
pub mod error;
pub mod foam;
pub mod fronts;
pub mod hopper;
pub mod liggghts;
pub mod liggghts_hopper;
pub mod meta;
pub mod mppic;
pub mod mppic_hopper;
pub mod profiles;
pub mod scene_util;
pub mod twofluid;
pub mod twofluid_hopper;

pub use error::{Error, Result};
