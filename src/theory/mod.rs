//! Theory of polydisperse hindered settling, the continuum limit of the
//! solver, and the interface-detection rule that measures it.
//!
//! * [`mlb`]: slip and lab-frame velocities of N size/density classes
//!   (Masliyah 1979, Lockett & Bassoon 1979), with the exact map from the
//!   solver's hindrance functions (`scene::Hindrance`) to the MLB form.
//! * [`kynch`]: the Kynch shock construction for an initially uniform
//!   suspension settling in a closed vessel: zones, interface speeds,
//!   sediment, and the piecewise-constant profile at any time.
//! * [`mod@column`]: the same kinematic equations solved by finite volumes, for
//!   size distributions with many sub-classes where the piecewise-constant
//!   construction no longer exists.
//! * [`interfaces`]: half-plateau front detection in a vertical profile and
//!   the least-squares fit of a front's speed; plain slices in and out, for
//!   the solver's monitors and for comparisons with other codes.
//!
//! Pure library code: no I/O. Reference values: reference/targets.md
//! ("Bimodal sedimentation"); docs/validation/sedimentation-theory.md.

pub mod column;
pub mod interfaces;
pub mod kynch;
pub mod mlb;
pub mod scene;

pub use column::Column;
pub use interfaces::{
    bidisperse_interfaces, crossing_from_top, detect_front, fit_line, fit_speed, line_heights,
    median, sediment_top, track_front, BidisperseRule, Crossing, Front, Interfaces, LineFit,
    Plateau, Rule, SpeedFit, Window,
};
pub use kynch::{discretize, Component, Interface, Kynch, KynchError, SedimentLayer, Zone};
pub use mlb::{Class, Drag, Law, Model};

#[cfg(test)]
mod davis_tests;
