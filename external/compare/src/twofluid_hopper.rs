//! Export of a hopper scene (internal solids, a gate) to OpenFOAM v1912
//! `twoPhaseEulerFoam` (Eulerian sand + air with kinetic theory and a
//! frictional stress), as the same two-stage run as the MPPICFoam hopper
//! ([`crate::mppic_hopper`]: its meshes, cellSet and `walls` patch), and
//! reading the discharge back.
//!
//! * `stage1/`: the gate cells removed, 0 to the gate time. Its initial
//!   `alpha.particles` is cpfd's own initial solids fraction per cell: the
//!   volume of cpfd's initial parcels (those in kept cells, as MPPICFoam
//!   gets them) in each cell over the cell volume, so both codes start
//!   from the same solids mass in the same cells.
//! * `stage2/`: the gate cells kept, from the gate time to the end; its
//!   initial fields are stage 1's last ones mapped cell by cell
//!   (`cpfd-compare two-fluid-continue`; subsetMesh keeps the cells in
//!   block order, so the map is known), the gate cells empty and at rest.
//!
//! The discharge is ρp Σ α V over the cells above the discharge plane in
//! every time folder of both stages ([`mass_above`]); the cells above the
//! plane are a tail of each stage's cell list (`twofluid_cells.json`).

use crate::error::{read_file, write_file, Error, Result};
use crate::foam::{self, header, list_body, num, vec3};
use crate::hopper::{self, HopperMeta};
use crate::meta::ExportMeta;
use crate::mppic::{self, patch_name};
use crate::mppic_hopper::{self as mh, GateMeshes, WALL_PATCH};
use cpfd::grid::Grid;
use cpfd::particles::sampling::DiameterSampler;
use cpfd::scene::{Basis, Boundary, Scene, WallSlip};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// `export.json`'s code: twoPhaseEulerFoam, not the settling export's
/// multiphaseEulerFoam ("two-fluid"), so the reports name the solver right.
pub const CODE: &str = "two-phase";
pub const PARTICLES: &str = "particles";
pub const AIR: &str = "air";
/// Which cells of each stage lie above the discharge plane.
pub const CELLS_JSON: &str = "twofluid_cells.json";
/// Absolute pressure level [Pa]: the case's gauge pressures are added to it
/// (the solver's thermodynamics needs p > pMin).
pub const P0: f64 = 1e5;
/// Temperature of both phases [K] (no heat transfer matters: both uniform).
const T0: f64 = 300.0;

/// Choices that are not in the case file.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Largest time step [s]; default the case's max_dt (the solver adapts Δt to `max_co`).
    pub dt: Option<f64>,
    /// End time [s]; default the case's.
    pub end: Option<f64>,
    /// Stage 2's write interval (the discharge samples) [s]; default 10 ms.
    pub write_interval: Option<f64>,
    /// Courant number limit (also of the relative velocity); default 0.5.
    pub max_co: Option<f64>,
    /// `alphaMax` of the kinetic theory; default the case's θcp.
    pub alpha_max: Option<f64>,
    pub case_file: String,
}

/// One stage's cells: `cells` in all, those from `first_above` on have
/// their centre above the discharge plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageCells {
    pub dir: String,
    pub cells: usize,
    pub first_above: usize,
}

/// `twofluid_cells.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellsMeta {
    /// Every cell's volume [m³] (the staircase mesh is uniform).
    pub cell_volume: f64,
    /// Particle density [kg/m³].
    pub density: f64,
    pub plane: f64,
    pub stages: Vec<StageCells>,
}

impl CellsMeta {
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::Other(e.to_string()))?;
        write_file(&dir.join(CELLS_JSON), &(text + "\n"))
    }
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(CELLS_JSON);
        serde_json::from_str(&read_file(&path)?).map_err(|e| Error::parse(&path, e.to_string()))
    }
}

/// The index of the first subset cell above `plane`; an error unless the
/// cells above form the tail of the list (block order is z-major).
fn first_above(grid: &Grid, keep: &[bool], plane: f64) -> Result<usize> {
    let z: Vec<f64> = (0..grid.ncells())
        .filter(|&c| keep[c])
        .map(|c| grid.origin[2] + (grid.cell_ijk(c)[2] as f64 + 0.5) * grid.h[2])
        .collect();
    let first = z.iter().position(|&z| z > plane).unwrap_or(z.len());
    if z[first..].iter().any(|&z| z <= plane) {
        return Err(Error::Other(
            "the cells above the discharge plane are not a tail of the cell list".into(),
        ));
    }
    Ok(first)
}

/// The initial (or mapped) internal fields of a stage.
#[derive(Debug, Clone)]
pub struct Fields {
    pub alpha: Vec<f64>,
    pub u_particles: Vec<[f64; 3]>,
    pub u_air: Vec<[f64; 3]>,
    pub theta: Vec<f64>,
}

impl Fields {
    fn at_rest(alpha: Vec<f64>) -> Fields {
        let n = alpha.len();
        Fields {
            alpha,
            u_particles: vec![[0.0; 3]; n],
            u_air: vec![[0.0; 3]; n],
            theta: vec![0.0; n],
        }
    }
}

#[derive(Clone, Copy)]
enum Patch {
    Wall,
    Outlet { pressure: f64 },
}

/// The box faces (blockMesh patches; after subsetMesh most have no faces
/// but still need a condition) and the wall patch.
fn patches(scene: &Scene) -> Result<Vec<(String, Patch)>> {
    let mut v = Vec::new();
    for a in 0..3 {
        for s in 0..2 {
            let p = match scene.boundaries[a][s] {
                Boundary::Wall => Patch::Wall,
                Boundary::PressureOutlet { pressure } => Patch::Outlet { pressure },
                b => {
                    return Err(Error::Unsupported {
                        code: CODE,
                        what: format!("{b:?} on {} in a hopper", patch_name(a, s)),
                    })
                }
            };
            v.push((patch_name(a, s), p));
        }
    }
    v.push((WALL_PATCH.to_string(), Patch::Wall));
    Ok(v)
}

fn scalar_internal(v: &[f64]) -> String {
    format!(
        "nonuniform List<scalar>\n{}",
        list_body(v.iter().map(|&x| num(x)))
    )
}

fn vector_internal(v: &[[f64; 3]]) -> String {
    format!(
        "nonuniform List<vector>\n{}",
        list_body(v.iter().map(|&x| vec3(x)))
    )
}

/// A field file: `internal` is the text after `internalField`.
fn field(
    class: &str,
    time: &str,
    name: &str,
    dims: &str,
    internal: &str,
    patches: &[(String, Patch)],
    bc: impl Fn(Patch) -> String,
) -> String {
    let mut s = header(class, time, name);
    let _ = write!(
        s,
        "dimensions      {dims};\n\ninternalField   {internal};\n\nboundaryField\n{{\n"
    );
    for (p, kind) in patches {
        let _ = write!(s, "    {p}\n    {{\n        {}\n    }}\n", bc(*kind));
    }
    s.push_str("}\n");
    s
}

/// Writes every field of a stage into `dir/time`.
fn write_fields(scene: &Scene, dir: &Path, time: &str, f: &Fields) -> Result<()> {
    let fluid = scene.fluid.as_ref().expect("checked by the export");
    let pt = patches(scene)?;
    let w = |name: &str, text: String| write_file(&dir.join(time).join(name), &text);
    let dimless = "[0 0 0 0 0 0 0]";
    let vel = "[0 1 -1 0 0 0 0]";
    let pres = "[1 -1 -2 0 0 0 0]";
    let inlet_outlet = |phase: &str, v: &str| {
        format!(
            "type            inletOutlet;\n        phi             phi.{phase};\n        inletValue      uniform {v};\n        value           uniform {v};"
        )
    };
    let zero_grad = "type            zeroGradient;".to_string();
    let air_alpha: Vec<f64> = f.alpha.iter().map(|a| 1.0 - a).collect();
    for (phase, alpha, inflow) in [(PARTICLES, &f.alpha, "0"), (AIR, &air_alpha, "1")] {
        let name = format!("alpha.{phase}");
        w(
            &name,
            field(
                "volScalarField",
                time,
                &name,
                dimless,
                &scalar_internal(alpha),
                &pt,
                |p| match p {
                    Patch::Wall => zero_grad.clone(),
                    Patch::Outlet { .. } => inlet_outlet(phase, inflow),
                },
            ),
        )?;
    }
    let air_wall = match fluid.wall_slip {
        WallSlip::NoSlip => "type            noSlip;",
        WallSlip::FreeSlip => "type            slip;",
    };
    for (phase, u, wall) in [
        (PARTICLES, &f.u_particles, "type            noSlip;"),
        (AIR, &f.u_air, air_wall),
    ] {
        let name = format!("U.{phase}");
        w(
            &name,
            field(
                "volVectorField",
                time,
                &name,
                vel,
                &vector_internal(u),
                &pt,
                |p| {
                    match p {
                Patch::Wall => wall.to_string(),
                Patch::Outlet { .. } => format!(
                    "type            pressureInletOutletVelocity;\n        phi             phi.{phase};\n        value           uniform (0 0 0);"
                ),
            }
                },
            ),
        )?;
    }
    // p_rgh at the outlets from the case's gauge pressure (prghPressure:
    // p_rgh = p − ρ g·h there); the bottom's is the air column's weight, so
    // the air starts in hydrostatic balance as in cpfd.
    let p_bottom = pt
        .iter()
        .find_map(|(n, p)| match (n.as_str(), p) {
            ("zLow", Patch::Outlet { pressure }) => Some(*pressure),
            _ => None,
        })
        .unwrap_or(0.0);
    let p_level = format!("uniform {}", num(P0 + p_bottom));
    w(
        "p_rgh",
        field("volScalarField", time, "p_rgh", pres, &p_level, &pt, |p| {
            match p {
            Patch::Wall => format!("type            fixedFluxPressure;\n        value           {p_level};"),
            Patch::Outlet { pressure } => format!(
                "type            prghPressure;\n        p               uniform {v};\n        value           uniform {v};",
                v = num(P0 + pressure)
            ),
        }
        }),
    )?;
    w(
        "p",
        field("volScalarField", time, "p", pres, &p_level, &pt, |_| {
            format!("type            calculated;\n        value           {p_level};")
        }),
    )?;
    for phase in [PARTICLES, AIR] {
        let name = format!("T.{phase}");
        let t0 = format!("uniform {}", num(T0));
        w(
            &name,
            field(
                "volScalarField",
                time,
                &name,
                "[0 0 0 1 0 0 0]",
                &t0,
                &pt,
                |p| match p {
                    Patch::Wall => zero_grad.clone(),
                    Patch::Outlet { .. } => inlet_outlet(phase, &num(T0)),
                },
            ),
        )?;
    }
    w(
        "Theta.particles",
        field(
            "volScalarField",
            time,
            "Theta.particles",
            "[0 2 -2 0 0 0 0]",
            &scalar_internal(&f.theta),
            &pt,
            |_| zero_grad.clone(),
        ),
    )?;
    let calc = |_| "type            calculated;\n        value           uniform 0;".to_string();
    w(
        "nut.particles",
        field(
            "volScalarField",
            time,
            "nut.particles",
            "[0 2 -1 0 0 0 0]",
            "uniform 0",
            &pt,
            calc,
        ),
    )?;
    w(
        "alphat.particles",
        field(
            "volScalarField",
            time,
            "alphat.particles",
            "[1 -1 -1 0 0 0 0]",
            "uniform 0",
            &pt,
            calc,
        ),
    )?;
    Ok(())
}

/// The modelling choices shared by both stages.
struct Setup {
    d: f64,
    alpha_max: f64,
    phi_deg: f64,
    restitution: f64,
    max_co: f64,
    dt: f64,
}

fn thermo(rho: f64, mu: f64, molw: f64, cp: f64) -> String {
    format!(
        "thermoType\n{{\n    type            heRhoThermo;\n    mixture         pureMixture;\n    transport       const;\n    \
         thermo          hConst;\n    equationOfState rhoConst;\n    specie          specie;\n    energy          sensibleInternalEnergy;\n}}\n\n\
         mixture\n{{\n    specie\n    {{\n        molWeight   {molw};\n    }}\n    equationOfState\n    {{\n        rho         {};\n    }}\n    \
         thermodynamics\n    {{\n        Cp          {cp};\n        Hf          0;\n    }}\n    transport\n    {{\n        mu          {};\n        Pr          0.7;\n    }}\n}}\n",
        num(rho),
        num(mu)
    )
}

/// system/ and constant/ of one stage.
fn write_stage(
    scene: &Scene,
    dir: &Path,
    keep: &[bool],
    start: f64,
    end: f64,
    write_interval: f64,
    s: &Setup,
) -> Result<()> {
    let fluid = scene.fluid.as_ref().expect("checked by the export");
    let sp = &scene.species[0];
    let w = |rel: &str, text: String| write_file(&dir.join(rel), &text);
    mh::write_stage_mesh(scene, dir, keep)?;
    w(
        "system/controlDict",
        format!(
            "{}application     twoPhaseEulerFoam;\nstartFrom       startTime;\nstartTime       {};\nstopAt          endTime;\n\
             endTime         {};\ndeltaT          {};\nwriteControl    adjustableRunTime;\nwriteInterval   {};\npurgeWrite      0;\n\
             writeFormat     ascii;\nwritePrecision  10;\nwriteCompression off;\ntimeFormat      general;\ntimePrecision   8;\n\
             runTimeModifiable false;\nadjustTimeStep  yes;\nmaxCo           {};\nmaxDeltaT       {};\n",
            header("dictionary", "system", "controlDict"),
            num(start),
            num(end),
            num(s.dt.min(1e-4)),
            num(write_interval),
            num(s.max_co),
            num(s.dt)
        ),
    )?;
    w(
        "system/fvSchemes",
        format!(
            "{}ddtSchemes\n{{\n    default         Euler;\n}}\n\ngradSchemes\n{{\n    default         Gauss linear;\n}}\n\n\
             divSchemes\n{{\n    default                         Gauss linear;\n    \"div\\(phi,alpha.*\\)\"            Gauss vanLeer;\n    \
             \"div\\(phir,alpha.*\\)\"           Gauss vanLeer;\n    \"div\\(alphaRhoPhi.*,U.*\\)\"      Gauss limitedLinearV 1;\n    \
             \"div\\(phi.*,U.*\\)\"              Gauss limitedLinearV 1;\n    \"div\\(alphaRhoPhi.*,(h|e).*\\)\"  Gauss limitedLinear 1;\n    \
             \"div\\(alphaRhoPhi.*,K.*\\)\"      Gauss limitedLinear 1;\n    \"div\\(alphaPhi.*,p\\)\"           Gauss limitedLinear 1;\n    \
             \"div\\(alphaRhoPhi.*,Theta.*\\)\"  Gauss limitedLinear 1;\n}}\n\n\
             laplacianSchemes\n{{\n    default         Gauss linear uncorrected;\n    bounded         Gauss linear uncorrected;\n}}\n\n\
             interpolationSchemes\n{{\n    default         linear;\n}}\n\nsnGradSchemes\n{{\n    default         uncorrected;\n    bounded         uncorrected;\n}}\n",
            header("dictionary", "system", "fvSchemes")
        ),
    )?;
    w(
        "system/fvSolution",
        format!(
            "{}solvers\n{{\n    \"alpha.*\"\n    {{\n        nAlphaCorr      1;\n        nAlphaSubCycles 3;\n        smoothLimiter   0.1;\n        \
             implicitPhasePressure yes;\n        solver          smoothSolver;\n        smoother        symGaussSeidel;\n        tolerance       1e-9;\n        \
             relTol          0;\n        minIter         1;\n    }}\n\n    p_rgh\n    {{\n        solver          GAMG;\n        smoother        DIC;\n        \
             tolerance       1e-8;\n        relTol          0;\n    }}\n\n    p_rghFinal\n    {{\n        $p_rgh;\n        relTol          0;\n    }}\n\n    \
             \"U.*\"\n    {{\n        solver          smoothSolver;\n        smoother        symGaussSeidel;\n        tolerance       1e-5;\n        relTol          0;\n        minIter         1;\n    }}\n\n    \
             \"(h|e).*\"\n    {{\n        solver          smoothSolver;\n        smoother        symGaussSeidel;\n        tolerance       1e-6;\n        relTol          0;\n        minIter         1;\n        maxIter         5;\n    }}\n\n    \
             \"Theta.*\"\n    {{\n        solver          smoothSolver;\n        smoother        symGaussSeidel;\n        tolerance       1e-6;\n        relTol          0;\n        minIter         1;\n    }}\n}}\n\n\
             PIMPLE\n{{\n    nOuterCorrectors 3;\n    nCorrectors      1;\n    nNonOrthogonalCorrectors 0;\n}}\n\n\
             relaxationFactors\n{{\n    equations\n    {{\n        \".*\"            1;\n    }}\n}}\n",
            header("dictionary", "system", "fvSolution")
        ),
    )?;
    w("constant/g", foam::gravity_file(scene.gravity))?;
    w(
        "constant/thermophysicalProperties.air",
        header("dictionary", "constant", "thermophysicalProperties.air")
            + &thermo(fluid.density, fluid.viscosity, 28.9, 1007.0),
    )?;
    w(
        "constant/thermophysicalProperties.particles",
        header(
            "dictionary",
            "constant",
            "thermophysicalProperties.particles",
        ) + &thermo(sp.density, 0.0, 100.0, 6000.0),
    )?;
    w(
        "constant/turbulenceProperties.air",
        header("dictionary", "constant", "turbulenceProperties.air") + "simulationType  laminar;\n",
    )?;
    w(
        "constant/turbulenceProperties.particles",
        format!(
            "{}simulationType  RAS;\n\nRAS\n{{\n    RASModel kineticTheory;\n    turbulence      on;\n    printCoeffs     on;\n\n    \
             kineticTheoryCoeffs\n    {{\n        equilibrium             on;\n        e                       {};\n        alphaMax                {};\n        \
             alphaMinFriction        0.5;\n        residualAlpha           1e-4;\n        viscosityModel          Gidaspow;\n        conductivityModel       Gidaspow;\n        \
             granularPressureModel   Lun;\n        frictionalStressModel   JohnsonJacksonSchaeffer;\n        radialModel             SinclairJackson;\n\n        \
             JohnsonJacksonSchaefferCoeffs\n        {{\n            Fr                      0.05;\n            eta                     2;\n            p                       5;\n            \
             phi                     {};\n            alphaDeltaMin           0.05;\n        }}\n    }}\n}}\n",
            header("dictionary", "constant", "turbulenceProperties.particles"),
            num(s.restitution),
            num(s.alpha_max),
            num(s.phi_deg)
        ),
    )?;
    w(
        "constant/phaseProperties",
        format!(
            "{}phases ({PARTICLES} {AIR});\n\n{PARTICLES}\n{{\n    diameterModel constant;\n    constantCoeffs\n    {{\n        d               {};\n    }}\n    \
             alphaMax        {};\n    residualAlpha   1e-6;\n}}\n\n{AIR}\n{{\n    diameterModel constant;\n    constantCoeffs\n    {{\n        d               1;\n    }}\n    \
             residualAlpha   0;\n}}\n\nblending\n{{\n    default\n    {{\n        type            none;\n        continuousPhase {AIR};\n    }}\n}}\n\n\
             sigma\n(\n    ({PARTICLES} and {AIR}) 0\n);\n\naspectRatio\n(\n);\n\n\
             drag\n(\n    ({PARTICLES} in {AIR})\n    {{\n        type            GidaspowErgunWenYu;\n        residualRe      1e-3;\n        swarmCorrection\n        {{\n            type        none;\n        }}\n    }}\n);\n\n\
             virtualMass\n(\n);\n\nheatTransfer\n(\n    ({PARTICLES} in {AIR})\n    {{\n        type            RanzMarshall;\n        residualAlpha   1e-3;\n    }}\n);\n\n\
             lift\n(\n);\n\nwallLubrication\n(\n);\n\nturbulentDispersion\n(\n);\n\npMin            10000;\n",
            header("dictionary", "constant", "phaseProperties"),
            num(s.d),
            num(s.alpha_max)
        ),
    )?;
    Ok(())
}

/// cpfd's initial solids fraction of each stage-1 cell: the volume of its
/// initial parcels (those in kept cells) over the cell volume.
fn initial_alpha(scene: &Scene, gm: &GateMeshes) -> (Vec<f64>, mh::KeptParcels) {
    let kept = mh::kept_parcels(scene, &gm.grid, &gm.keep1);
    let (n1, _) = gm.cells();
    let vol = gm.grid.h[0] * gm.grid.h[1] * gm.grid.h[2];
    let mut alpha = vec![0.0; n1];
    for (i, &c) in kept.cells.iter().enumerate() {
        alpha[c] += kept.cloud.n[i] * std::f64::consts::PI / 6.0 * kept.cloud.d[i].powi(3) / vol;
    }
    (alpha, kept)
}

/// Writes `out/stage1` (with its initial fields in `0.orig/`) and
/// `out/stage2` (fields by [`continue_stage2`]), `hopper.json`,
/// `twofluid_cells.json` and `export.json`.
pub fn export(scene: &Scene, out: &Path, opt: &Options) -> Result<ExportMeta> {
    let hm = hopper::hopper_meta(scene, CODE)?;
    let fluid = scene.fluid.as_ref().ok_or_else(|| Error::Unsupported {
        code: CODE,
        what: "the case has no [fluid]; the two-fluid model needs the air".into(),
    })?;
    let dt = opt.dt.unwrap_or(scene.time.max_dt);
    let end = opt.end.unwrap_or(scene.time.end);
    mh::check_gate_run(scene, &hm, end, CODE)?;
    patches(scene)?;
    let wi = opt.write_interval.unwrap_or(0.01);
    let sp = &scene.species[0];
    let stress = scene.stress.as_ref().ok_or_else(|| Error::Unsupported {
        code: CODE,
        what: "the case has no [stress]: no close-packing fraction θcp for alphaMax".into(),
    })?;
    let theta_cp = stress.theta_cp;
    // Without [friction]: 0.6 [-] (φ 31°), within the 30–35° internal friction
    // angle of dry sand (docs/validation/utube.md, the repose target of issue 5).
    let mu_static = scene
        .friction
        .as_ref()
        .map_or(0.6, |f| f.static_coefficient);
    let s = Setup {
        d: hm.mean_diameter,
        alpha_max: opt.alpha_max.unwrap_or(theta_cp),
        phi_deg: mu_static.atan().to_degrees(),
        restitution: 0.8,
        max_co: opt.max_co.unwrap_or(0.5),
        dt,
    };
    let sauter = {
        let ds = DiameterSampler::new(&sp.size, Basis::Number);
        ds.moment(3) / ds.moment(2)
    };
    let gm = GateMeshes::new(scene, hm.gate_time);
    let (n1, n2) = gm.cells();
    let mut notes = gm.notes(
        &hm,
        "started from stage 1's last fields mapped cell by cell (α, both velocities, Θ; the gate cells empty and at rest), \
         the pressure restarted hydrostatic",
    );
    let (alpha, kept) = initial_alpha(scene, &gm);
    let amax = alpha.iter().fold(0.0f64, |a, &b| a.max(b));
    notes.extend([
        format!(
            "Eulerian two-fluid (twoPhaseEulerFoam v1912): sand as one phase of diameter {:.1} µm, the case's volume-mean \
             ⟨d⁴⟩/⟨d³⟩ by number (the diameter Beverloo is evaluated at; the Sauter mean ⟨d³⟩/⟨d²⟩ would be {:.1} µm), \
             ρ {} kg/m³, `rhoConst`; air `rhoConst` ρ {} kg/m³, μ {} Pa s, laminar",
            s.d * 1e6,
            sauter * 1e6,
            num(sp.density),
            num(fluid.density),
            num(fluid.viscosity)
        ),
        "drag GidaspowErgunWenYu (Ergun above αp 0.2, Wen–Yu below: Gidaspow's model, as the case's gidaspow_ettehadieh); \
         no virtual mass, lift or turbulent dispersion; blending none (air continuous)"
            .into(),
        format!(
            "particle stress: kineticTheory, equilibrium (algebraic) Θ, e {} (cpfd has no particle–particle restitution), \
             Gidaspow viscosity and conductivity, Lun granular pressure, SinclairJackson radial distribution, alphaMax {} \
             (the case's θcp {}); cpfd's Harris–Crighton stress (Ps, β, ε) has no counterpart",
            num(s.restitution),
            num(s.alpha_max),
            num(theta_cp)
        ),
        format!(
            "frictional stress JohnsonJacksonSchaeffer above alphaMinFriction 0.5: Fr 0.05, η 2, p 5 (tutorial values), \
             φ {:.1}° = atan of the case's static friction coefficient {}; cpfd's wall friction coefficient has no counterpart",
            s.phi_deg,
            num(mu_static)
        ),
        format!(
            "walls: noSlip for both phases (the particles' wall shear from their viscosity; no JohnsonJackson partial slip), \
             the air {}; outlets (bottom, top): fixed p (prghPressure) at {} Pa + the case's gauge pressure, \
             inletOutlet fractions (only air flows in), pressureInletOutletVelocity",
            match fluid.wall_slip {
                WallSlip::NoSlip => "noSlip",
                WallSlip::FreeSlip => "slip (the case's)",
            },
            num(P0)
        ),
        format!(
            "time: adaptive Δt (maxCo {}) up to {} s, 3 outer correctors, nAlphaSubCycles 3; stage 2 written every {} s (the discharge samples); \
             both phases at 300 K: the energy equations (which twoPhaseEulerFoam always solves) are capped at 5 iterations, nothing depends on T",
            num(s.max_co),
            num(dt),
            num(wi)
        ),
        format!(
            "initial α: cpfd's initial solids fraction per cell (its initial parcels in the kept cells, {} of {}, binned by centre): \
             {:.5} kg, the {:.5} kg in removed cells left out as for MPPICFoam; largest α {:.3}",
            kept.cells.len(),
            kept.total,
            kept.mass,
            kept.dropped_mass,
            amax
        ),
    ]);
    let s1 = out.join("stage1");
    let s2 = out.join("stage2");
    write_stage(scene, &s1, &gm.keep1, 0.0, hm.gate_time, hm.gate_time, &s)?;
    write_stage(scene, &s2, &gm.keep2, hm.gate_time, end, wi, &s)?;
    write_fields(scene, &s1, "0.orig", &Fields::at_rest(alpha))?;
    let vol = gm.grid.h[0] * gm.grid.h[1] * gm.grid.h[2];
    CellsMeta {
        cell_volume: vol,
        density: sp.density,
        plane: hm.plane,
        stages: vec![
            StageCells {
                dir: "stage1".into(),
                cells: n1,
                first_above: first_above(&gm.grid, &gm.keep1, hm.plane)?,
            },
            StageCells {
                dir: "stage2".into(),
                cells: n2,
                first_above: first_above(&gm.grid, &gm.keep2, hm.plane)?,
            },
        ],
    }
    .write(out)?;
    let mut hm = hm;
    hm.fill_mass = kept.mass;
    let mut meta = mh::gate_run_meta(scene, &opt.case_file, CODE, dt, end, wi, notes);
    meta.cells = n2;
    hm.write(out)?;
    meta.write(out)?;
    Ok(meta)
}

/// Stage 1's last fields mapped onto the stage-2 mesh: each stage-2 cell
/// takes its block cell's stage-1 value; the gate cells (not in stage 1)
/// are empty and at rest.
pub fn map_fields(keep1: &[bool], keep2: &[bool], f1: &Fields) -> Fields {
    let idx1 = mh::subset_index(keep1);
    let n2 = keep2.iter().filter(|k| **k).count();
    let mut f = Fields::at_rest(vec![0.0; n2]);
    let mut i2 = 0;
    for (b, &k) in keep2.iter().enumerate() {
        if !k {
            continue;
        }
        if let Some(i1) = idx1[b] {
            f.alpha[i2] = f1.alpha[i1];
            f.u_particles[i2] = f1.u_particles[i1];
            f.u_air[i2] = f1.u_air[i1];
            f.theta[i2] = f1.theta[i1];
        }
        i2 += 1;
    }
    f
}

fn read_fields(dir: &Path, n: usize) -> Result<Fields> {
    let s = |name: &str| crate::twofluid::read_internal_field(&dir.join(name), n);
    let v = |name: &str| -> Result<Vec<[f64; 3]>> {
        Ok(crate::twofluid::read_internal(&dir.join(name), n, 3)?
            .into_iter()
            .map(|e| [e[0], e[1], e[2]])
            .collect())
    };
    Ok(Fields {
        alpha: s("alpha.particles")?,
        u_particles: v("U.particles")?,
        u_air: v("U.air")?,
        theta: s("Theta.particles")?,
    })
}

/// `cpfd-compare two-fluid-continue CASE OUT`: writes stage 2's start
/// folder (the gate time) from stage 1's last time folder. Returns the
/// solids mass carried over [kg].
pub fn continue_stage2(scene: &Scene, out: &Path) -> Result<f64> {
    let hm = HopperMeta::read(out)?;
    let cm = CellsMeta::read(out)?;
    let last = mh::stage1_last(out, &hm)?;
    let gm = GateMeshes::new(scene, hm.gate_time);
    let (n1, _) = gm.cells();
    let f1 = read_fields(&last, n1)?;
    let f2 = map_fields(&gm.keep1, &gm.keep2, &f1);
    write_fields(scene, &out.join("stage2"), &num(hm.gate_time), &f2)?;
    Ok(cm.density * cm.cell_volume * f2.alpha.iter().sum::<f64>())
}

/// Time and solids mass [kg] above the discharge plane (ρp Σ α V over the
/// cells above it) in every time folder with `alpha.particles` of
/// `out/stage1` and `out/stage2` (stage 2's first folder, the mapped copy
/// of stage 1's last, once).
pub fn mass_above(out: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let cm = CellsMeta::read(out)?;
    let (mut t, mut m) = (Vec::new(), Vec::new());
    for st in &cm.stages {
        let dir = out.join(&st.dir);
        if !dir.exists() {
            continue;
        }
        for (time, td) in mppic::time_dirs(&dir)? {
            if t.last().is_some_and(|&l: &f64| time <= l + 1e-12) {
                continue;
            }
            let f = td.join("alpha.particles");
            if !f.exists() {
                continue;
            }
            let a = crate::twofluid::read_internal_field(&f, st.cells)?;
            t.push(time);
            m.push(cm.density * cm.cell_volume * a[st.first_above..].iter().sum::<f64>());
        }
    }
    Ok((t, m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mapping_keeps_stage1_cells_and_empties_the_gate() {
        let keep1 = [true, false, true, false];
        let keep2 = [true, true, true, false];
        let mut f1 = Fields::at_rest(vec![0.6, 0.5]);
        f1.u_particles[1] = [0.0, 0.0, -1.0];
        let f2 = map_fields(&keep1, &keep2, &f1);
        assert_eq!(f2.alpha, vec![0.6, 0.0, 0.5]);
        assert_eq!(f2.u_particles[2], [0.0, 0.0, -1.0]);
        assert_eq!(f2.u_particles[1], [0.0; 3]);
    }
}
