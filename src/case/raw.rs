//! The file format: serde structures mirroring the TOML text one to one.
//! Nothing here is validated beyond types; see `validate.rs`.

use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;
use std::fmt;

/// A dimensional value as written: a bare SI number or a "number unit" string.
#[derive(Debug, Clone, PartialEq)]
pub enum Quantity {
    Number(f64),
    Text(String),
}

impl<'de> Deserialize<'de> for Quantity {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Quantity;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number in SI units or a string \"<number> <unit>\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Quantity, E> {
                Ok(Quantity::Number(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Quantity, E> {
                Ok(Quantity::Number(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Quantity, E> {
                Ok(Quantity::Number(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Quantity, E> {
                Ok(Quantity::Text(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

pub type QVec = [Quantity; 3];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCase {
    /// Checked before deserialisation (see `parse_case`); kept so that
    /// `deny_unknown_fields` accepts the key.
    #[allow(dead_code)]
    pub version: i64,
    pub name: Option<String>,
    pub seed: Option<u64>,
    pub gravity: QVec,
    pub domain: RawDomain,
    #[serde(default)]
    pub boundaries: RawBoundaries,
    pub fluid: Option<RawFluid>,
    #[serde(default)]
    pub species: Vec<RawSpecies>,
    #[serde(default)]
    pub fill: Vec<RawFill>,
    pub drag: Option<RawDrag>,
    pub stress: Option<RawStress>,
    pub friction: Option<RawFriction>,
    pub collision_damping: Option<RawDamping>,
    pub walls: Option<RawWalls>,
    #[serde(default)]
    pub solid: Vec<RawShape>,
    pub time: RawTime,
    pub output: Option<RawOutput>,
    #[serde(default)]
    pub monitor: Vec<RawMonitor>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDomain {
    pub origin: Option<QVec>,
    pub size: QVec,
    pub cells: [i64; 3],
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBoundaries {
    pub x_low: Option<RawBoundary>,
    pub x_high: Option<RawBoundary>,
    pub y_low: Option<RawBoundary>,
    pub y_high: Option<RawBoundary>,
    pub z_low: Option<RawBoundary>,
    pub z_high: Option<RawBoundary>,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawBoundary {
    // Empty struct variants (not unit variants) so that extra keys are
    // rejected: serde ignores extra keys of unit variants of tagged enums.
    Wall {},
    Periodic {},
    PressureOutlet { pressure: Quantity },
    VelocityInlet { velocity: Quantity },
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawWallSlip {
    NoSlip,
    FreeSlip,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFluid {
    pub density: Quantity,
    pub viscosity: Quantity,
    pub initial_velocity: Option<QVec>,
    pub wall_slip: Option<RawWallSlip>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSpecies {
    pub name: String,
    pub density: Quantity,
    pub size: RawSize,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawBasis {
    Number,
    Volume,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "distribution", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawSize {
    Fixed {
        diameter: Quantity,
    },
    Uniform {
        min: Quantity,
        max: Quantity,
        basis: Option<RawBasis>,
    },
    Normal {
        mean: Quantity,
        std_dev: Quantity,
        min: Quantity,
        max: Quantity,
        basis: Option<RawBasis>,
    },
    LogNormal {
        median: Quantity,
        geometric_std: f64,
        min: Quantity,
        max: Quantity,
        basis: Option<RawBasis>,
    },
    Sieve {
        /// `[diameter, fraction finer]` pairs.
        points: Vec<(Quantity, f64)>,
        basis: Option<RawBasis>,
    },
}

/// A fill region (boxes only).
#[derive(Debug, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawRegion {
    Box { min: QVec, max: QVec },
}

/// `rotate = { axis = [x, y, z], angle = "30 deg", about = [..] }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRotate {
    pub axis: [f64; 3],
    pub angle: Quantity,
    pub about: Option<QVec>,
}

/// The keys every shape table may have besides its own.
pub struct Common<'a> {
    pub name: Option<&'a str>,
    pub remove_at: Option<&'a Quantity>,
    pub translate: Option<&'a QVec>,
    pub rotate: Option<&'a RawRotate>,
}

/// Declares `RawShape` with the common keys (`name`, `remove_at`,
/// `translate`, `rotate`) added to every variant: serde cannot combine
/// `flatten` with `deny_unknown_fields`, and unknown keys must be errors.
macro_rules! raw_shapes {
    ($( $variant:ident { $($field:ident : $ty:ty),* $(,)? } ),* $(,)?) => {
        /// A solid's shape table, tagged by `shape`.
        #[derive(Debug, Deserialize)]
        #[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
        pub enum RawShape {
            $( $variant {
                $($field: $ty,)*
                name: Option<String>,
                remove_at: Option<Quantity>,
                translate: Option<QVec>,
                rotate: Option<RawRotate>,
            }, )*
        }

        impl RawShape {
            pub fn common(&self) -> Common<'_> {
                match self {
                    $( RawShape::$variant { name, remove_at, translate, rotate, .. } => Common {
                        name: name.as_deref(),
                        remove_at: remove_at.as_ref(),
                        translate: translate.as_ref(),
                        rotate: rotate.as_ref(),
                    }, )*
                }
            }
        }
    };
}

raw_shapes! {
    Box { min: QVec, max: QVec },
    Sphere { center: QVec, radius: Quantity },
    Cylinder { start: QVec, end: QVec, radius: Quantity },
    Frustum { start: QVec, end: QVec, radius_start: Quantity, radius_end: Quantity },
    HalfSpace { point: QVec, normal: [f64; 3] },
    Stl { file: String, unit: Option<String> },
    Union { shapes: Vec<RawShape> },
    Intersection { shapes: Vec<RawShape> },
    Difference { base: Box<RawShape>, minus: Vec<RawShape> },
    Complement { of: Box<RawShape> },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFill {
    pub species: String,
    pub region: RawRegion,
    pub volume_fraction: f64,
    pub velocity: Option<QVec>,
    pub parcels_per_cell: Option<f64>,
    pub particles_per_parcel: Option<f64>,
    pub placement: Option<RawPlacement>,
    pub tag: Option<u32>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawPlacement {
    Random,
    Lattice,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawHindrance {
    GidaspowEttehadieh,
    RichardsonZaki,
    BarneaMizrahi,
    None,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDrag {
    pub hindrance: Option<RawHindrance>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStress {
    pub ps: Quantity,
    pub beta: f64,
    pub theta_cp: f64,
    pub epsilon: f64,
    #[serde(default = "one_sided_default")]
    pub one_sided: bool,
    #[serde(default)]
    pub realised_operator: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDamping {
    pub restitution: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFriction {
    pub static_coefficient: f64,
    pub dynamic_coefficient: f64,
    pub slip_velocity: Quantity,
    pub packing_width: f64,
    pub wall_coefficient: f64,
    pub janssen_k: f64,
    #[serde(default)]
    pub frictional_shear: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWalls {
    pub normal_restitution: f64,
    pub tangential_restitution: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTime {
    pub end: Quantity,
    pub max_dt: Quantity,
    pub cfl_fluid: Option<f64>,
    pub cfl_parcel: Option<f64>,
    pub pressure_tolerance: Option<f64>,
    pub pressure_max_iterations: Option<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutput {
    pub interval: Option<Quantity>,
    pub monitor_interval: Option<Quantity>,
    pub checkpoint_interval: Option<Quantity>,
    pub vtu: Option<bool>,
    pub hdf5: Option<bool>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RawAxis {
    X,
    Y,
    Z,
}

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawMonitor {
    SolidsMass {
        name: String,
        min: QVec,
        max: QVec,
        species: Option<String>,
    },
    SolidsFlux {
        name: String,
        axis: RawAxis,
        position: Quantity,
        species: Option<String>,
    },
    Pressure {
        name: String,
        point: QVec,
    },
    VolumeFractionLine {
        name: String,
        start: QVec,
        end: QVec,
        points: i64,
        species: Option<String>,
    },
    Interfaces {
        name: String,
        small: String,
        large: Option<String>,
        points: Option<i64>,
    },
    KineticEnergy {
        name: String,
        min: QVec,
        max: QVec,
        species: Option<String>,
    },
    SolidsExtent {
        name: String,
        min: QVec,
        max: QVec,
        axis: RawAxis,
        fraction: Option<f64>,
        species: Option<String>,
    },
}

impl RawMonitor {
    pub fn name(&self) -> &str {
        match self {
            RawMonitor::SolidsMass { name, .. }
            | RawMonitor::SolidsFlux { name, .. }
            | RawMonitor::Pressure { name, .. }
            | RawMonitor::VolumeFractionLine { name, .. }
            | RawMonitor::Interfaces { name, .. }
            | RawMonitor::KineticEnergy { name, .. }
            | RawMonitor::SolidsExtent { name, .. } => name,
        }
    }
}

/// `[stress] one_sided` when the case leaves it out: on (see
/// `StressSpec::one_sided` and docs/validation/hopper.md).
fn one_sided_default() -> bool {
    true
}
