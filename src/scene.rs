//! The validated, typed description of a simulation: what the case reader
//! produces and the solver consumes. Everything here is in SI units; nothing
//! here knows about TOML or files.

/// A 3-vector of f64 (SI units as documented at each use).
pub type Vec3 = [f64; 3];

/// A fully validated scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Case name, used for the default output folder and as an attribute.
    pub name: String,
    pub grid: GridSpec,
    /// Boundary of each domain face: `boundaries[axis][0]` low side, `[1]` high side.
    pub boundaries: [[Boundary; 2]; 3],
    /// Gravitational acceleration [m/s²].
    pub gravity: Vec3,
    /// `None`: no fluid at all (granular flow in vacuum): no fluid solve, no drag.
    pub fluid: Option<FluidSpec>,
    pub species: Vec<Species>,
    pub fills: Vec<Fill>,
    pub drag: DragSpec,
    /// `None`: no interparticle normal stress (collisions off).
    pub stress: Option<StressSpec>,
    pub walls: WallSpec,
    /// Solid bodies inside the domain (in addition to the domain's own walls).
    pub solids: Vec<Solid>,
    pub time: TimeSpec,
    pub output: OutputSpec,
    pub monitors: Vec<MonitorSpec>,
    /// Seed of the random generator used for parcel placement and sizes.
    pub seed: u64,
}

/// The Cartesian grid of the box domain.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec {
    /// Lower corner of the domain [m].
    pub origin: Vec3,
    /// Extent of the domain [m] (all > 0).
    pub size: Vec3,
    /// Number of cells along x, y, z (all ≥ 1).
    pub cells: [usize; 3],
}

/// Boundary condition on one face of the domain box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// Impermeable wall: zero normal fluid velocity, parcels bounce.
    Wall,
    /// Periodic (both sides of the axis must be periodic).
    Periodic,
    /// Fixed static pressure [Pa]; fluid leaves or enters freely, parcels exit.
    PressureOutlet { pressure: f64 },
    /// Prescribed superficial fluid velocity into the domain [m/s] (normal
    /// component, positive = into the domain); parcels bounce.
    VelocityInlet { velocity: f64 },
}

/// Fluid properties (incompressible, isothermal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidSpec {
    /// Density [kg/m³].
    pub density: f64,
    /// Dynamic viscosity [Pa·s].
    pub viscosity: f64,
    /// Initial fluid velocity [m/s].
    pub initial_velocity: Vec3,
    /// Tangential condition of the fluid at walls.
    pub wall_slip: WallSlip,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallSlip {
    NoSlip,
    FreeSlip,
}

/// One particle species: a material and a size distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct Species {
    pub name: String,
    /// Material density [kg/m³].
    pub density: f64,
    pub size: SizeDistribution,
}

/// Whether a distribution gives fractions by number of particles or by
/// volume (= mass for one material, as a sieve curve does).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Basis {
    Number,
    Volume,
}

/// Particle diameter distribution; all diameters in metres.
#[derive(Debug, Clone, PartialEq)]
pub enum SizeDistribution {
    /// Every particle the same diameter.
    Fixed { diameter: f64 },
    /// Uniform in diameter between `min` and `max`.
    Uniform { min: f64, max: f64, basis: Basis },
    /// Normal in diameter, truncated to [min, max].
    Normal {
        mean: f64,
        std_dev: f64,
        min: f64,
        max: f64,
        basis: Basis,
    },
    /// Log-normal: ln d normal with median `median` and geometric standard
    /// deviation `geometric_std` (> 1), truncated to [min, max].
    LogNormal {
        median: f64,
        geometric_std: f64,
        min: f64,
        max: f64,
        basis: Basis,
    },
    /// Tabulated cumulative curve: `(diameter, fraction finer)` pairs,
    /// increasing, first fraction 0 and last 1, linear between points.
    Sieve {
        points: Vec<(f64, f64)>,
        basis: Basis,
    },
}

/// A region initially filled with parcels of one species.
#[derive(Debug, Clone, PartialEq)]
pub struct Fill {
    /// Index into `Scene::species`.
    pub species: usize,
    pub region: Region,
    /// Solids volume fraction in the region (0 < θ < 1).
    pub volume_fraction: f64,
    /// Initial parcel velocity [m/s].
    pub velocity: Vec3,
    pub parcels: ParcelCount,
    pub placement: Placement,
    /// Optional integer tag carried by the fill's parcels (for colouring).
    pub tag: u32,
}

/// Where a fill puts its parcels within each cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placement {
    /// Uniform random positions.
    Random,
    /// A regular sub-lattice of the cell (no initial θp noise).
    Lattice,
}

/// How many parcels a fill creates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParcelCount {
    /// Parcels per grid cell volume (may be fractional); each parcel carries
    /// the same solids volume; diameters drawn by volume.
    PerCell(f64),
    /// Each parcel carries this many real particles; diameters drawn by number.
    ParticlesPerParcel(f64),
}

/// A region of space.
#[derive(Debug, Clone, PartialEq)]
pub enum Region {
    /// Axis-aligned box between `min` and `max` [m].
    Box { min: Vec3, max: Vec3 },
}

impl Region {
    pub fn contains(&self, x: Vec3) -> bool {
        match self {
            Region::Box { min, max } => (0..3).all(|a| x[a] >= min[a] && x[a] <= max[a]),
        }
    }
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match self {
            Region::Box { min, max } => (*min, *max),
        }
    }
}

/// Hindrance function H(θ) multiplying the single-particle drag (method.md E9).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hindrance {
    /// Gidaspow & Ettehadieh (1983): θf^−2.65 (with E9 this is Wen–Yu).
    GidaspowEttehadieh,
    /// Richardson & Zaki (1954): θf^−4.
    RichardsonZaki,
    /// Barnea & Mizrahi (1973): (1 + θp^(1/3)) / θf² · exp(5θp / (3θf)).
    BarneaMizrahi,
    /// No hindrance: H = 1.
    None,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragSpec {
    pub hindrance: Hindrance,
}

/// Interparticle normal stress, Harris & Crighton form (method.md E12),
/// treated implicitly by the solver (no limiter, no Δt limit of its own).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StressSpec {
    /// Pressure constant Ps [Pa].
    pub ps: f64,
    /// Exponent β [-] (2–5).
    pub beta: f64,
    /// Close-pack volume fraction θcp [-].
    pub theta_cp: f64,
    /// Small constant ε of the denominator floor [-].
    pub epsilon: f64,
}

/// Parcel–wall interaction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSpec {
    /// Normal restitution coefficient (0–1).
    pub normal_restitution: f64,
    /// Fraction of the tangential velocity kept at a bounce (0–1).
    pub tangential_restitution: f64,
}

/// A solid body inside the domain.
#[derive(Debug, Clone, PartialEq)]
pub enum Solid {
    /// Axis-aligned box [m].
    Box { min: Vec3, max: Vec3 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeSpec {
    /// End time [s].
    pub end: f64,
    /// Largest time step [s].
    pub max_dt: f64,
    /// Fluid Courant number limit (|u| Δt / Δx).
    pub cfl_fluid: f64,
    /// Parcel Courant number limit (|up| Δt / Δx).
    pub cfl_parcel: f64,
    /// Pressure solver relative tolerance.
    pub pressure_tolerance: f64,
    /// Pressure solver iteration cap.
    pub pressure_max_iterations: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputSpec {
    /// Interval between field outputs [s]; `None`: only the initial and final state.
    pub interval: Option<f64>,
    /// Interval between monitor samples [s]; `None`: every step.
    pub monitor_interval: Option<f64>,
    pub vtu: bool,
    pub hdf5: bool,
}

/// A named probe written to `monitors.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorSpec {
    pub name: String,
    pub kind: MonitorKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum MonitorKind {
    /// Mass of solids [kg] of all species (or one) whose parcels are inside the box.
    SolidsMass {
        min: Vec3,
        max: Vec3,
        species: Option<usize>,
    },
    /// Cumulative solids mass [kg] that crossed the plane `x[axis] = position`
    /// in the + direction minus the − direction, and its rate [kg/s].
    SolidsFlux {
        axis: usize,
        position: f64,
        species: Option<usize>,
    },
    /// Fluid pressure [Pa] at a point (trilinear from cell centres).
    Pressure { point: Vec3 },
    /// Solids volume fraction at `points` equally spaced points from `start` to `end`.
    VolumeFractionLine {
        start: Vec3,
        end: Vec3,
        points: usize,
        species: Option<usize>,
    },
    /// Heights [m] of the settling interfaces, found by the rule of
    /// [`crate::theory::interfaces`] in the cross-section-averaged profiles
    /// sampled at `points` heights over the domain: the front of `small`
    /// (clear liquid / small only), of `large` (small only / mixture), and
    /// the sediment top.
    Interfaces {
        small: usize,
        large: Option<usize>,
        points: usize,
        /// Plateau (initial) concentrations of `small` and `large` [-].
        plateau_small: f64,
        plateau_large: f64,
        /// Concentration of the sediment [-] (θcp).
        sediment: f64,
    },
}
