//! Export of a scene to an OpenFOAM v1912 MPPICFoam case (Debian's
//! `openfoam` package), and reading its lagrangian output back.
//!
//! What the case contains (README has the full list):
//! * `system/blockMeshDict`: the same box and cells; one patch per domain
//!   face (`xLow` … `zHigh`).
//! * the fluid as MPPICFoam's incompressible continuous phase `fluid`
//!   (`constant/transportProperties`: `rho.fluid`, `nu = μ/ρ`; kinematic
//!   pressure `p` in m²/s²).
//! * the initial parcels written straight into `0/lagrangian/kinematicCloud`
//!   (legacy `positions` format, selected by
//!   `0/uniform/lagrangian/kinematicCloud/cloudProperties`): the very
//!   parcels cpfd starts from, each with its own diameter, density, number
//!   of real particles and species (`typeId` = species index). A manual
//!   injection could not do this: it gives every parcel the one `rho0` of
//!   the cloud, and the bimodal case has two densities.
//! * drag `WenYuDrag` (Schiller–Naumann Cd of αf Re times αf^−2.65, divided by
//!   αf), `gravity` (with the hydrostatic buoyancy factor 1 − ρf/ρp).
//! * packing model `explicit` (default) or `implicit`, both with the
//!   Harris–Crighton stress with the case's Ps, β, θcp, ε; the explicit
//!   model's correction limiter `relative` with the case's e.
//! * walls `rebound` with e = normal restitution, μ = 1 − tangential
//!   restitution; outlets `escape`.

use crate::error::{write_file, Error, Result};
use crate::foam::{self, header, list_body, num, vec3};
use crate::meta::{ExportMeta, ProfileSpec};
use crate::profiles::{self, Carrier, Row};
use crate::scene_util::{self, AXES};
use cpfd::scene::{Boundary, FluidSpec, Hindrance, Scene, StressSpec, WallSlip};
use std::fmt::Write as _;
use std::path::Path;

const CODE: &str = "mppic";
/// Name of the continuous phase in field names (`U.fluid`, `alpha.fluid`).
pub const PHASE: &str = "fluid";
/// The cloud's name (MPPICFoam's default).
pub const CLOUD: &str = "kinematicCloud";

/// Which MPPICFoam packing model carries the particle normal stress.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Packing {
    /// Stress correction on the parcels, limited against the mean solids
    /// velocity with the restitution-like factor `e` (OpenFOAM's
    /// `correctionLimitingMethod relative`).
    Explicit { e: f64 },
    /// The volume-fraction diffusion equation on the mesh: the closest to
    /// this project's implicit stress, hence the default.
    #[default]
    Implicit,
}

/// Choices that are not in the case file.
#[derive(Debug, Clone, Default)]
pub struct Options {
    pub packing: Packing,
    /// Fixed time step [s]; default the case's `time.max_dt`.
    pub dt: Option<f64>,
    /// End time [s]; default the case's.
    pub end: Option<f64>,
    /// Write interval [s]; default the case's `output.interval` (or the end time).
    pub write_interval: Option<f64>,
    /// Name of the case file (for the metadata).
    pub case_file: String,
    /// `constantProperties alphaMax`: the largest particle fraction the
    /// gas sees (MPPICFoam floors the fluid fraction at 1 − alphaMax);
    /// default [`ALPHA_MAX`].
    pub alpha_max: Option<f64>,
}

/// MPPICFoam's `alphaMax` unless an export asks otherwise (its tutorials' value).
pub const ALPHA_MAX: f64 = 0.9;

pub fn patch_name(axis: usize, side: usize) -> String {
    format!("{}{}", AXES[axis], if side == 0 { "Low" } else { "High" })
}

/// Writes the MPPICFoam case for `scene` into `out` (created if needed).
pub fn export(scene: &Scene, out: &Path, opt: &Options) -> Result<ExportMeta> {
    scene_util::check_supported(scene, CODE)?;
    let fluid = scene.fluid.as_ref().ok_or_else(|| Error::Unsupported {
        code: CODE,
        what: "the case has no [fluid]; MPPICFoam needs a continuous phase".into(),
    })?;
    let (gaxis, _) = scene_util::gravity_axis(scene, CODE)?;
    let dt = opt.dt.unwrap_or(scene.time.max_dt);
    let end = opt.end.unwrap_or(scene.time.end);
    let write_interval = scene_util::write_interval(scene, end, opt.write_interval);
    let steps = (end / dt).round() as u64;
    let mut notes = vec![
        format!(
            "fixed time step {} s (the case's max_dt unless overridden); cpfd chooses its own Δt ≤ max_dt from CFL limits",
            num(dt)
        ),
        "drag WenYuDrag: Schiller–Naumann Cd evaluated at αf·Re, times αf^-2.65/αf (one more 1/αf than cpfd's E9); \
         buoyancy only hydrostatic, (1 − ρf/ρp) g, where cpfd uses −∇p/ρp; for one species both give the same \
         hindered settling exponent n = 4.65"
            .into(),
        match &scene.damping {
            None => "no isotropy, damping or stochastic collision model (cpfd has none of them)".into(),
            Some(d) => format!(
                "no isotropy or stochastic collision model (cpfd has neither); the case's [collision_damping] \
                 (restitution {}) is not exported (its counterpart would be MPPICFoam's relaxation damping \
                 with the nonEquilibrium time scale)",
                num(d.restitution)
            ),
        },
        "averagingMethod dual (OpenFOAM's mesh-point averaging) where cpfd uses trilinear hat weights".into(),
    ];
    match scene.drag.hindrance {
        Hindrance::GidaspowEttehadieh => {}
        other => notes.push(format!(
            "case hindrance {other:?} has no MPPICFoam counterpart: WenYuDrag (θf^-2.65) is used"
        )),
    }

    // Parcels: cpfd's own initial parcels.
    let parcels = scene_util::initial_parcels(scene);
    let grid = scene_util::grid(scene);
    let np = parcels.len();

    let w = |rel: &str, text: String| write_file(&out.join(rel), &text);

    w("system/blockMeshDict", block_mesh_dict(scene))?;
    write_system_constant(scene, fluid, out, control_dict(end, dt, write_interval))?;
    w(
        "constant/kinematicCloudProperties",
        cloud_properties(scene, opt.packing, opt.alpha_max, &mut notes)?,
    )?;
    w(&format!("0/U.{PHASE}"), u_field(scene, fluid))?;
    w("0/p", p_field(scene, fluid))?;

    // The initial cloud.
    let loc = format!("0/lagrangian/{CLOUD}");
    let cell_of = |x: [f64; 3]| -> usize {
        let mut ijk = [0usize; 3];
        for a in 0..3 {
            let f = ((x[a] - grid.origin[a]) / grid.h[a]).floor();
            ijk[a] = (f.max(0.0) as usize).min(grid.n[a] - 1);
        }
        grid.cell(ijk[0], ijk[1], ijk[2])
    };
    let field = |class: &str, name: &str, items: Vec<String>| {
        w(
            &format!("{loc}/{name}"),
            header(class, &loc, name) + &list_body(items),
        )
    };
    let rho: Vec<f64> = parcels
        .species
        .iter()
        .map(|&s| scene.species[s as usize].density)
        .collect();
    field(
        "Cloud<basicKinematicMPPICParcel>",
        "positions",
        parcels
            .pos
            .iter()
            .map(|&x| format!("{} {}", vec3(x), cell_of(x)))
            .collect(),
    )?;
    field(
        "vectorField",
        "U",
        parcels.vel.iter().map(|&v| vec3(v)).collect(),
    )?;
    let zero_v = vec!["(0 0 0)".to_string(); np];
    field("vectorField", "UTurb", zero_v.clone())?;
    field("vectorField", "UCorrect", zero_v)?;
    field(
        "scalarField",
        "d",
        parcels.diameter.iter().map(|&d| num(d)).collect(),
    )?;
    field(
        "scalarField",
        "dTarget",
        parcels.diameter.iter().map(|&d| num(d)).collect(),
    )?;
    field("scalarField", "rho", rho.iter().map(|&r| num(r)).collect())?;
    field(
        "scalarField",
        "nParticle",
        parcels.np.iter().map(|&n| num(n)).collect(),
    )?;
    field("scalarField", "age", vec!["0".into(); np])?;
    field("scalarField", "tTurb", vec!["0".into(); np])?;
    field("labelField", "active", vec!["1".into(); np])?;
    field(
        "labelField",
        "typeId",
        parcels.species.iter().map(|s| s.to_string()).collect(),
    )?;
    field("labelField", "origProcId", vec!["0".into(); np])?;
    field(
        "labelField",
        "origId",
        (0..np).map(|i| i.to_string()).collect(),
    )?;
    let uloc = format!("0/uniform/lagrangian/{CLOUD}");
    w(
        &format!("{uloc}/cloudProperties"),
        format!(
            "{}geometry        positions;\n\nprocessor0\n{{\n    particleCount   {np};\n}}\n",
            header("dictionary", &uloc, "cloudProperties")
        ),
    )?;

    let real: f64 = parcels.np.iter().sum();
    let meta = ExportMeta {
        code: CODE.into(),
        case_name: scene.name.clone(),
        case_file: opt.case_file.clone(),
        species: scene.species.iter().map(|s| s.name.clone()).collect(),
        cells: grid.ncells(),
        parcels: np,
        real_particles: real,
        dt,
        steps,
        end_time: end,
        write_interval,
        profile: scene_util::profile_spec(scene, gaxis, scene_util::cross_section(scene, gaxis)),
        notes,
    };
    w("README.export", readme(&meta))?;
    meta.write(out)?;
    Ok(meta)
}

/// The files every MPPICFoam case here shares: `system/controlDict` (the
/// given text), `fvSchemes`, `fvSolution`, `constant/g`,
/// `transportProperties` and the laminar `turbulenceProperties.fluid`.
pub(crate) fn write_system_constant(
    scene: &Scene,
    fluid: &FluidSpec,
    dir: &Path,
    control_dict: String,
) -> Result<()> {
    let w = |rel: &str, text: String| write_file(&dir.join(rel), &text);
    w("system/controlDict", control_dict)?;
    w("system/fvSchemes", fv_schemes())?;
    w("system/fvSolution", fv_solution())?;
    w("constant/g", foam::gravity_file(scene.gravity))?;
    w("constant/transportProperties", transport_properties(fluid))?;
    w(
        &format!("constant/turbulenceProperties.{PHASE}"),
        format!(
            "{}simulationType  laminar;\n",
            header(
                "dictionary",
                "constant",
                &format!("turbulenceProperties.{PHASE}")
            )
        ),
    )
}

fn readme(meta: &ExportMeta) -> String {
    let mut s = format!(
        "MPPICFoam (OpenFOAM v1912) case exported by cpfd-compare from {} ({}).\n\
         {} cells, {} parcels standing for {:.4e} real particles, Δt {} s, {} steps to {} s.\n\
         Run: blockMesh && MPPICFoam (after `source scripts/openfoam-env.sh`).\n\nDifferences to cpfd:\n",
        meta.case_file,
        meta.case_name,
        meta.cells,
        meta.parcels,
        meta.real_particles,
        num(meta.dt),
        meta.steps,
        num(meta.end_time)
    );
    for n in &meta.notes {
        let _ = writeln!(s, "* {n}");
    }
    s
}

pub(crate) fn block_mesh_dict(scene: &Scene) -> String {
    let g = &scene.grid;
    let lo = g.origin;
    let hi = [lo[0] + g.size[0], lo[1] + g.size[1], lo[2] + g.size[2]];
    let v = |x: usize, y: usize, z: usize| {
        vec3([
            if x == 0 { lo[0] } else { hi[0] },
            if y == 0 { lo[1] } else { hi[1] },
            if z == 0 { lo[2] } else { hi[2] },
        ])
    };
    let mut s = header("dictionary", "system", "blockMeshDict");
    s.push_str("scale   1;\n\nvertices\n(\n");
    for z in 0..2 {
        for (x, y) in [(0, 0), (1, 0), (1, 1), (0, 1)] {
            let _ = writeln!(s, "    {}", v(x, y, z));
        }
    }
    let _ = write!(
        s,
        ");\n\nblocks\n(\n    hex (0 1 2 3 4 5 6 7) ({} {} {}) simpleGrading (1 1 1)\n);\n\nedges\n(\n);\n\nboundary\n(\n",
        g.cells[0], g.cells[1], g.cells[2]
    );
    // Outward-oriented faces of the hex, per axis and side.
    let faces = [
        ["(0 4 7 3)", "(1 2 6 5)"],
        ["(0 1 5 4)", "(3 7 6 2)"],
        ["(0 3 2 1)", "(4 5 6 7)"],
    ];
    for a in 0..3 {
        for side in 0..2 {
            let name = patch_name(a, side);
            let kind = match scene.boundaries[a][side] {
                Boundary::Wall => "wall".to_string(),
                Boundary::Periodic => format!(
                    "cyclic;\n        neighbourPatch {}",
                    patch_name(a, 1 - side)
                ),
                Boundary::PressureOutlet { .. } | Boundary::VelocityInlet { .. } => {
                    "patch".to_string()
                }
            };
            let _ = write!(
                s,
                "    {name}\n    {{\n        type {kind};\n        faces ( {} );\n    }}\n",
                faces[a][side]
            );
        }
    }
    s.push_str(");\n\nmergePatchPairs\n(\n);\n");
    s
}

pub(crate) fn control_dict(end: f64, dt: f64, write_interval: f64) -> String {
    format!(
        "{}application     MPPICFoam;\nstartFrom       startTime;\nstartTime       0;\nstopAt          endTime;\n\
         endTime         {};\ndeltaT          {};\nwriteControl    runTime;\nwriteInterval   {};\npurgeWrite      0;\n\
         writeFormat     ascii;\nwritePrecision  12;\nwriteCompression off;\ntimeFormat      general;\ntimePrecision   8;\n\
         runTimeModifiable false;\n",
        header("dictionary", "system", "controlDict"),
        num(end),
        num(dt),
        num(write_interval)
    )
}

pub(crate) fn fv_schemes() -> String {
    format!(
        "{h}ddtSchemes\n{{\n    default Euler;\n}}\n\nd2dt2Schemes\n{{\n    default Euler;\n}}\n\n\
         gradSchemes\n{{\n    default         Gauss linear;\n}}\n\n\
         divSchemes\n{{\n    default         none;\n    div(alphaPhi.{P},U.{P})    Gauss linearUpwindV unlimited;\n    \
         div(((alpha.{P}*nuEff.{P})*dev2(T(grad(U.{P}))))) Gauss linear;\n    div(phiGByA,{C}:alpha) Gauss linear;\n}}\n\n\
         laplacianSchemes\n{{\n    default         Gauss linear corrected;\n}}\n\n\
         interpolationSchemes\n{{\n    default         linear;\n}}\n\n\
         snGradSchemes\n{{\n    default         corrected;\n}}\n",
        h = header("dictionary", "system", "fvSchemes"),
        P = PHASE,
        C = CLOUD
    )
}

pub(crate) fn fv_solution() -> String {
    format!(
        "{h}solvers\n{{\n    p\n    {{\n        solver          GAMG;\n        tolerance       1e-8;\n        relTol          0.01;\n        \
         smoother        GaussSeidel;\n    }}\n\n    pFinal\n    {{\n        $p;\n        relTol          0;\n    }}\n\n    \
         \"U.{P}.*\"\n    {{\n        solver          smoothSolver;\n        smoother        symGaussSeidel;\n        \
         tolerance       1e-8;\n        relTol          0;\n    }}\n\n    {C}:alpha\n    {{\n        solver          smoothSolver;\n        \
         smoother        symGaussSeidel;\n        tolerance       1e-6;\n        relTol          0;\n    }}\n}}\n\n\
         PIMPLE\n{{\n    nOuterCorrectors 1;\n    nCorrectors     2;\n    momentumPredictor yes;\n    nNonOrthogonalCorrectors 0;\n    \
         pRefCell        0;\n    pRefValue       0;\n}}\n\nrelaxationFactors\n{{\n}}\n",
        h = header("dictionary", "system", "fvSolution"),
        P = PHASE,
        C = CLOUD
    )
}

pub(crate) fn transport_properties(f: &FluidSpec) -> String {
    format!(
        "{}continuousPhase {PHASE};\n\nrho.{PHASE}       {};\n\ntransportModel  Newtonian;\n\nnu              {};\n",
        header("dictionary", "constant", "transportProperties"),
        num(f.density),
        num(f.viscosity / f.density)
    )
}

pub(crate) fn u_field(scene: &Scene, f: &FluidSpec) -> String {
    let mut s = header("volVectorField", "0", &format!("U.{PHASE}"));
    let _ = write!(
        s,
        "dimensions      [0 1 -1 0 0 0 0];\n\ninternalField   uniform {};\n\nboundaryField\n{{\n",
        vec3(f.initial_velocity)
    );
    for a in 0..3 {
        for side in 0..2 {
            let bc = match scene.boundaries[a][side] {
                Boundary::Wall => match f.wall_slip {
                    WallSlip::NoSlip => "type            noSlip;".to_string(),
                    WallSlip::FreeSlip => "type            slip;".to_string(),
                },
                Boundary::Periodic => "type            cyclic;".into(),
                Boundary::PressureOutlet { .. } => format!(
                    "type            pressureInletOutletVelocity;\n        phi             phi.{PHASE};\n        \
                     value           uniform (0 0 0);"
                ),
                Boundary::VelocityInlet { velocity } => {
                    let mut u = [0.0; 3];
                    u[a] = if side == 0 { velocity } else { -velocity };
                    format!(
                        "type            fixedValue;\n        value           uniform {};",
                        vec3(u)
                    )
                }
            };
            let _ = write!(
                s,
                "    {}\n    {{\n        {bc}\n    }}\n",
                patch_name(a, side)
            );
        }
    }
    s.push_str("}\n");
    s
}

pub(crate) fn p_field(scene: &Scene, f: &FluidSpec) -> String {
    let mut s = header("volScalarField", "0", "p");
    s.push_str(
        "// kinematic pressure p/ρf [m²/s²], as MPPICFoam solves it\n\
         dimensions      [0 2 -2 0 0 0 0];\n\ninternalField   uniform 0;\n\nboundaryField\n{\n",
    );
    for a in 0..3 {
        for side in 0..2 {
            let bc = match scene.boundaries[a][side] {
                Boundary::Wall | Boundary::VelocityInlet { .. } => {
                    "type            fixedFluxPressure;\n        value           uniform 0;".into()
                }
                Boundary::Periodic => "type            cyclic;".into(),
                Boundary::PressureOutlet { pressure } => format!(
                    "type            fixedValue;\n        value           uniform {};",
                    num(pressure / f.density)
                ),
            };
            let _ = write!(
                s,
                "    {}\n    {{\n        {bc}\n    }}\n",
                patch_name(a, side)
            );
        }
    }
    s.push_str("}\n");
    s
}

fn stress_model(st: &StressSpec) -> String {
    format!(
        "        particleStressModel\n        {{\n            type HarrisCrighton;\n            alphaPacked {};\n            \
         pSolid {};\n            beta {};\n            eps {};\n        }}\n",
        num(st.theta_cp),
        num(st.ps),
        num(st.beta),
        num(st.epsilon)
    )
}

pub(crate) fn cloud_properties(
    scene: &Scene,
    packing: Packing,
    alpha_max: Option<f64>,
    notes: &mut Vec<String>,
) -> Result<String> {
    let mut s = header("dictionary", "constant", "kinematicCloudProperties");
    let _ = write!(
        s,
        "solution\n{{\n    active          true;\n    coupled         true;\n    transient       yes;\n    \
         cellValueSourceCorrection off;\n    maxCo           0.3;\n\n    interpolationSchemes\n    {{\n        \
         rho.{P}         cell;\n        U.{P}           cellPoint;\n        mu.{P}          cell;\n        \
         alpha.{P}       cell;\n    }}\n\n    averagingMethod dual;\n\n    integrationSchemes\n    {{\n        U               Euler;\n    }}\n\n    \
         sourceTerms\n    {{\n        schemes\n        {{\n            U     semiImplicit 1;\n        }}\n    }}\n}}\n\n",
        P = PHASE
    );
    // rho0 only serves injected parcels, of which there are none: every
    // parcel is read with its own rho.
    let a = alpha_max.unwrap_or(ALPHA_MAX);
    let _ = write!(
        s,
        "constantProperties\n{{\n    rho0 {};\n    alphaMax {};\n}}\n\n",
        num(scene.species[0].density),
        num(a)
    );
    notes.push(format!(
        "alphaMax {} (the gas sees a fluid fraction of at least {}{})",
        num(a),
        // 1 − a rounded to 12 digits: 0.1, not 0.09999999999999998.
        num(((1.0 - a) * 1e12).round() / 1e12),
        if alpha_max.is_some() {
            "; set by the export's --alpha-max"
        } else {
            "; MPPICFoam's tutorial value"
        }
    ));
    s.push_str("subModels\n{\n    particleForces\n    {\n        WenYuDrag\n        {\n");
    let _ = write!(
        s,
        "            alphac alpha.{PHASE};\n        }}\n        gravity;\n    }}\n\n"
    );
    s.push_str(
        "    // The initial parcels are read from 0/lagrangian/kinematicCloud.\n    injectionModels\n    {\n    }\n\n    \
         dispersionModel none;\n\n    patchInteractionModel localInteraction;\n\n    localInteractionCoeffs\n    {\n        patches\n        (\n",
    );
    let e = scene.walls.normal_restitution;
    let mu = 1.0 - scene.walls.tangential_restitution;
    for a in 0..3 {
        for side in 0..2 {
            let kind = match scene.boundaries[a][side] {
                Boundary::Periodic => continue,
                Boundary::PressureOutlet { .. } => "type escape;".to_string(),
                Boundary::Wall | Boundary::VelocityInlet { .. } => {
                    format!(
                        "type rebound;\n                e    {};\n                mu   {};",
                        num(e),
                        num(mu)
                    )
                }
            };
            let _ = write!(
                s,
                "            {}\n            {{\n                {kind}\n            }}\n",
                patch_name(a, side)
            );
        }
    }
    s.push_str("        );\n    }\n\n    heatTransferModel none;\n    surfaceFilmModel none;\n\n");
    match &scene.stress {
        None => {
            s.push_str("    packingModel none;\n");
            notes.push("no [stress] in the case: packingModel none".into());
        }
        Some(st) => match packing {
            Packing::Explicit { e } => {
                let _ = write!(
                    s,
                    "    packingModel explicit;\n\n    explicitCoeffs\n    {{\n{}        correctionLimitingMethod\n        {{\n            \
                     type relative;\n            e {};\n        }}\n    }}\n",
                    stress_model(st),
                    num(e)
                );
                notes.push(format!(
                    "packing: explicit, Harris–Crighton Ps {} Pa, β {}, θcp {}, ε {}; correction limited relative to the mean \
                     solids velocity with e = {} (an export option: cpfd's stress is implicit and has no limiter)",
                    num(st.ps), num(st.beta), num(st.theta_cp), num(st.epsilon), num(e)
                ));
            }
            Packing::Implicit => {
                let _ = write!(
                    s,
                    "    packingModel implicit;\n\n    implicitCoeffs\n    {{\n        alphaMin 0.0001;\n        rhoMin 1.0;\n        \
                     applyLimiting true;\n        // gravity is a particle force here; applying it again in the\n        \
                     // packing equation would count it twice\n        applyGravity false;\n{}    }}\n",
                    stress_model(st)
                );
                notes.push(format!(
                    "packing: implicit (θp diffusion equation, as cpfd's implicit stress), Harris–Crighton Ps {} Pa, β {}, \
                     θcp {}, ε {}",
                    num(st.ps), num(st.beta), num(st.theta_cp), num(st.epsilon)
                ));
            }
        },
    }
    s.push_str(
        "\n    dampingModel none;\n    isotropyModel none;\n    stochasticCollisionModel none;\n    radiation off;\n}\n\n\
         cloudFunctions\n{\n}\n",
    );
    Ok(s)
}

/// The numeric time folders of an OpenFOAM case, sorted by time.
pub fn time_dirs(case: &Path) -> Result<Vec<(f64, std::path::PathBuf)>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(case).map_err(|e| Error::io(case, e))? {
        let e = e.map_err(|e| Error::io(case, e))?;
        if !e.path().is_dir() {
            continue;
        }
        if let Some(t) = e.file_name().to_str().and_then(|n| n.parse::<f64>().ok()) {
            if t.is_finite() {
                out.push((t, e.path()));
            }
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// The parcels of one time folder as profile carriers (none when the cloud
/// folder is absent, e.g. when every parcel has left).
pub fn read_cloud(time_dir: &Path, axis: usize) -> Result<Vec<Carrier>> {
    let dir = time_dir.join("lagrangian").join(CLOUD);
    if !dir.join("positions").exists() {
        return Ok(Vec::new());
    }
    let pos = foam::read_list(&dir.join("positions"), 2, 4)?;
    let d = foam::read_scalars(&dir.join("d"))?;
    let n = foam::read_scalars(&dir.join("nParticle"))?;
    let ty = foam::read_scalars(&dir.join("typeId"))?;
    if d.len() != pos.len() || n.len() != pos.len() || ty.len() != pos.len() {
        return Err(Error::parse(
            &dir,
            format!(
                "field lengths differ: positions {}, d {}, nParticle {}, typeId {}",
                pos.len(),
                d.len(),
                n.len(),
                ty.len()
            ),
        ));
    }
    Ok((0..pos.len())
        .map(|i| Carrier {
            coord: pos[i][axis],
            species: ty[i].max(0.0) as usize,
            volume: n[i] * std::f64::consts::PI / 6.0 * d[i].powi(3),
        })
        .collect())
}

/// Profiles of every time folder of an exported and run case.
pub fn profiles(case: &Path) -> Result<Vec<Row>> {
    let meta = ExportMeta::read(case)?;
    profiles_with(case, &meta.profile, meta.species.len())
}

pub fn profiles_with(case: &Path, spec: &ProfileSpec, nspecies: usize) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    for (t, dir) in time_dirs(case)? {
        let c = read_cloud(&dir, spec.axis)?;
        rows.extend(profiles::bin(t, &c, spec, nspecies));
    }
    Ok(rows)
}
