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
    /// `None`: no static/dynamic friction (method.md E13). Needs `stress`.
    pub friction: Option<FrictionSpec>,
    /// `None`: no collision damping. Needs `stress` (its close pack).
    pub damping: Option<DampingSpec>,
    pub walls: WallSpec,
    /// Solid bodies inside the domain (in addition to the domain's own walls).
    pub solids: Vec<SolidBody>,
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
    /// One-sided stress force (`[stress] one_sided`, on unless the case
    /// sets it false): the stress gradient does not act on a parcel that
    /// moves along it faster than it would move the parcel in one step
    /// (`v · s > |s|² Δt`, the trial velocity `v`, the force per mass `s`)
    /// while the parcel's cell is below close pack: packed sand stops grains
    /// that move into it and relieves over-packing, but it does not push
    /// grains that are already leaving it (a hopper's throat). See
    /// docs/validation/hopper.md.
    pub one_sided: bool,
    /// The realised stress operator (`[stress] realised_operator`, opt-in):
    /// the stress solve uses the operator that the parcels' motion realises
    /// (transverse weights 1/6, 2/3, 1/6 on the face fluxes), and each
    /// parcel feels the gradient of its nearer face along each axis, so that
    /// the parcels reach the solve's θ̂ in one step (default: the 7-point
    /// operator and forces interpolated between the faces, of which the
    /// parcels realise a quarter or less). See `solver::packing` and
    /// docs/validation/hopper.md.
    pub realised_operator: bool,
}

/// Static/dynamic friction near close pack (method.md E13); see
/// [`crate::models::friction`] for the model and the meaning of each constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionSpec {
    /// Static coefficient between particles [-] (≥ `dynamic_coefficient`).
    pub static_coefficient: f64,
    /// Dynamic coefficient between particles [-], reached when sliding fast.
    pub dynamic_coefficient: f64,
    /// Relative speed [m/s] over which the coefficient decays from static to dynamic.
    pub slip_velocity: f64,
    /// Width [-] of the exponential decay of friction as θp falls below θcp.
    pub packing_width: f64,
    /// Particle–wall friction coefficient μw [-] (static; decays like the internal one).
    pub wall_coefficient: f64,
    /// Janssen coefficient K [-]: the ratio of the stress pressing on a wall to the particle normal stress.
    pub janssen_k: f64,
    /// The frictional shear stress of packed, yielding solids: the Coulomb
    /// shear stress sin φ τp carried between sliding layers, one slider per
    /// link of the solids' velocity lattice (see `solver::shear`): on or off.
    pub frictional_shear: bool,
}

/// Collision damping (O'Rourke & Snider 2010): parcels relax toward the
/// local mean solids velocity over the collision damping time; see
/// [`crate::models::damping`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingSpec {
    /// Restitution coefficient e of particle–particle collisions [-] (0 ≤ e < 1).
    pub restitution: f64,
}

/// Parcel–wall interaction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSpec {
    /// Normal restitution coefficient (0–1).
    pub normal_restitution: f64,
    /// Fraction of the tangential velocity kept at a bounce (0–1).
    pub tangential_restitution: f64,
}

/// A solid body inside the domain: a shape, optionally removed at a given
/// time (a *gate*: it opens a hopper orifice, pulls a shim).
#[derive(Debug, Clone, PartialEq)]
pub struct SolidBody {
    /// Unique name (`solid<i>` when the case gives none); names the body in
    /// messages and in per-body STL export.
    pub name: String,
    pub shape: Shape,
    /// Time [s] at which the body disappears; `None`: it stays for the whole run.
    pub remove_at: Option<f64>,
}

/// The shape of a solid, as a tree of primitives, set operations and rigid
/// transforms. All lengths in metres. The *solid* is the set of points the
/// shape contains; the fluid and the parcels live outside it.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Axis-aligned box between `min` and `max` (rotate it with [`Shape::Transformed`]).
    Box { min: Vec3, max: Vec3 },
    /// Ball of radius `radius` around `center`.
    Sphere { center: Vec3, radius: f64 },
    /// Finite circular cylinder whose axis runs from `start` to `end`
    /// (flat end caps), radius > 0.
    Cylinder { start: Vec3, end: Vec3, radius: f64 },
    /// Frustum of a circular cone with flat caps: radius `radius_start` at
    /// `start`, `radius_end` at `end` (both ≥ 0, not both 0; a 0 gives a cone).
    Frustum {
        start: Vec3,
        end: Vec3,
        radius_start: f64,
        radius_end: f64,
    },
    /// Half-space: the points `x` with `(x − point)·normal ≤ 0`; `normal` is a
    /// unit vector pointing out of the solid (into the fluid).
    HalfSpace { point: Vec3, normal: Vec3 },
    /// A closed, consistently oriented triangle mesh (from an STL file).
    Mesh(std::sync::Arc<TriMesh>),
    /// Points in any of the shapes.
    Union(Vec<Shape>),
    /// Points in all of the shapes.
    Intersection(Vec<Shape>),
    /// Points of `base` that are in none of `minus`.
    Difference { base: Box<Shape>, minus: Vec<Shape> },
    /// Every point *not* in the shape (e.g. the walls around a cavity).
    Complement(Box<Shape>),
    /// The shape moved by a rigid transform.
    Transformed {
        shape: Box<Shape>,
        transform: RigidTransform,
    },
}

/// A rigid motion `x ↦ rotation · x + translation` (rotation orthonormal,
/// determinant +1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    /// Row-major rotation matrix.
    pub rotation: [[f64; 3]; 3],
    /// Translation [m].
    pub translation: Vec3,
}

impl RigidTransform {
    pub const IDENTITY: RigidTransform = RigidTransform {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// Rotation by `angle` [rad] about the axis through `about` with
    /// direction `axis` (any non-zero length; right-hand rule).
    pub fn rotation_about(axis: Vec3, angle: f64, about: Vec3) -> RigidTransform {
        let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let [x, y, z] = [axis[0] / l, axis[1] / l, axis[2] / l];
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        let r = [
            [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
        ];
        // x' = R (x − about) + about
        let ra = mat_vec(&r, about);
        RigidTransform {
            rotation: r,
            translation: [about[0] - ra[0], about[1] - ra[1], about[2] - ra[2]],
        }
    }

    /// Pure translation by `d` [m].
    pub fn translation(d: Vec3) -> RigidTransform {
        RigidTransform {
            translation: d,
            ..RigidTransform::IDENTITY
        }
    }

    /// `self` after `first`: x ↦ self(first(x)).
    #[allow(clippy::needless_range_loop)] // matrix product reads best indexed
    pub fn after(&self, first: &RigidTransform) -> RigidTransform {
        let mut r = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = (0..3)
                    .map(|k| self.rotation[i][k] * first.rotation[k][j])
                    .sum();
            }
        }
        let t = self.apply(first.translation);
        RigidTransform {
            rotation: r,
            translation: t,
        }
    }

    /// The image of point `x`.
    pub fn apply(&self, x: Vec3) -> Vec3 {
        let r = mat_vec(&self.rotation, x);
        [
            r[0] + self.translation[0],
            r[1] + self.translation[1],
            r[2] + self.translation[2],
        ]
    }

    /// The inverse motion.
    #[allow(clippy::needless_range_loop)] // transpose reads best indexed
    pub fn inverse(&self) -> RigidTransform {
        let mut rt = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                rt[i][j] = self.rotation[j][i];
            }
        }
        let t = mat_vec(&rt, self.translation);
        RigidTransform {
            rotation: rt,
            translation: [-t[0], -t[1], -t[2]],
        }
    }
}

fn mat_vec(r: &[[f64; 3]; 3], x: Vec3) -> Vec3 {
    [
        r[0][0] * x[0] + r[0][1] * x[1] + r[0][2] * x[2],
        r[1][0] * x[0] + r[1][1] * x[1] + r[1][2] * x[2],
        r[2][0] * x[0] + r[2][1] * x[1] + r[2][2] * x[2],
    ]
}

/// A triangle mesh with shared vertices [m]. Triangles list vertex indices
/// counter-clockwise seen from outside (normals point out of the solid).
/// Meshes in a [`Scene`] are closed (every edge shared by exactly two
/// triangles, used once in each direction) and oriented outwards.
#[derive(Clone, PartialEq, Default)]
pub struct TriMesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

impl std::fmt::Debug for TriMesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "TriMesh {{ {} vertices, {} triangles }}",
            self.vertices.len(),
            self.triangles.len()
        )
    }
}

impl TriMesh {
    /// The corner points of triangle `t`.
    pub fn corners(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }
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
    /// Interval of simulated time between checkpoints of the complete state
    /// [s] (for `cpfd run --restart`); `None`: no checkpoints.
    pub checkpoint_interval: Option<f64>,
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
    /// Kinetic energy [J] of the solids (all species or one) whose parcels
    /// are inside the box: Σ ½ m_parcel |u_p|², and their mass-weighted rms
    /// speed [m/s].
    KineticEnergy {
        min: Vec3,
        max: Vec3,
        species: Option<usize>,
    },
    /// Extent of the solids inside the box along `axis` [m]: the coordinate
    /// below which the fraction `fraction` of their mass lies (`low`) and the
    /// one above which `fraction` lies (`high`); NaN when the box holds none.
    SolidsExtent {
        min: Vec3,
        max: Vec3,
        axis: usize,
        fraction: f64,
        species: Option<usize>,
    },
}
