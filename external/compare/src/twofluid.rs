//! Export of a settling scene to OpenFOAM v1912 `multiphaseEulerFoam` (the
//! Eulerian multi-fluid solver of Debian's package): the liquid and one
//! continuous "solid" phase per species, and reading the phase fractions
//! back into profiles.
//!
//! What a multi-fluid model can and cannot take from the case:
//! * each species is one phase of one diameter; a size range becomes the
//!   diameter with the same volume-weighted Stokes velocity, √(⟨d⁵⟩/⟨d³⟩) by
//!   number (e.g. 138.6 µm for 125–150 µm);
//! * drag between each solid phase and the liquid: `GidaspowSchillerNaumann`
//!   on its own, Schiller–Naumann at αf·Re times αf^−2.65, which with v1912's
//!   drag coefficient α_s·α_f·K is Wen and Yu's β = 18 μ α_s αf^−2.65 / d²
//!   in the Stokes limit, the per-particle drag of the case's hindrance law.
//!   Not `WenYu` inside `blended` (what this export wrote until 2026-12-25):
//!   `blended` weights its solid-in-liquid branch by αf once more and
//!   `WenYu` takes Re without αf, so β was αf² too small (measured on
//!   ci_settling_davis: fronts +9.3 / +10.9 % against the theory, with the
//!   limiter below); the residual slip 1 mm/s keeps the model's Re ≥ 10⁻³
//!   clamp out of the settling (at the real 0.2 mm/s it would cut the small
//!   beads' drag 2.5-fold), the residual fraction 10⁻⁶ keeps the drag of a
//!   nearly empty cell its own; no drag between the two solid phases;
//! * the phase fractions' MULES limiter gets `extremaCoeff 1`: v1912's
//!   multiphaseEulerFoam carries each phase's drift relative to the mixture
//!   in MULES' limited correction flux, and the default local-extrema bounds
//!   (extremaCoeff 0) choke it in a uniform suspension (measured: the
//!   fractions moved at 0.134 / 0.311 mm/s through the column's middle while
//!   the phase fluxes said 0.199 / 0.605 mm/s; fronts −40 / −45 %). The global
//!   bounds [0, 1] still hold;
//! * v1912's multiphaseEulerFoam has no granular pressure or close-pack
//!   limit: the sediment is not held at θcp (the case's [stress] has no
//!   counterpart), so only the suspension above the sediment is comparable;
//! * the solid phases get the liquid's kinematic viscosity (the solver needs
//!   one; in a dilute suspension it hardly matters);
//! * initial fractions: each fill's θ times its overlap with the cell.

use crate::error::{write_file, Error, Result};
use crate::foam::{self, header, num, vec3};
use crate::meta::ExportMeta;
use crate::mppic::patch_name;
use crate::profiles::Row;
use crate::scene_util;
use cpfd::particles::sampling::DiameterSampler;
use cpfd::scene::{Basis, Boundary, Scene, WallSlip};
use std::fmt::Write as _;
use std::path::Path;

const CODE: &str = "two-fluid";
pub const LIQUID: &str = "liquid";

#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Largest time step [s]; default the case's max_dt (the solver adapts Δt to Courant 0.5).
    pub dt: Option<f64>,
    pub end: Option<f64>,
    pub write_interval: Option<f64>,
    pub case_file: String,
}

/// Phase name of a species (OpenFOAM word: letters, digits, `_`).
pub fn phase_name(species: &str) -> String {
    let s: String = species
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s == LIQUID {
        format!("{s}_solid")
    } else {
        s
    }
}

/// The one diameter of a species' phase: √(⟨d⁵⟩/⟨d³⟩) by number.
pub fn phase_diameter(sp: &cpfd::scene::Species) -> f64 {
    let s = DiameterSampler::new(&sp.size, Basis::Number);
    (s.moment(5) / s.moment(3)).sqrt()
}

pub fn export(scene: &Scene, out: &Path, opt: &Options) -> Result<ExportMeta> {
    scene_util::check_supported(scene, CODE)?;
    let fluid = scene.fluid.as_ref().ok_or_else(|| Error::Unsupported {
        code: CODE,
        what: "the case has no [fluid]".into(),
    })?;
    let (gaxis, _) = scene_util::gravity_axis(scene, CODE)?;
    let dt = opt.dt.unwrap_or(scene.time.max_dt);
    let end = opt.end.unwrap_or(scene.time.end);
    let write_interval = scene_util::write_interval(scene, end, opt.write_interval);
    let grid = scene_util::grid(scene);
    let phases: Vec<String> = scene.species.iter().map(|s| phase_name(&s.name)).collect();
    let nu = fluid.viscosity / fluid.density;
    let w = |rel: &str, text: String| write_file(&out.join(rel), &text);

    // Mesh, time, schemes: shared with the MPPICFoam export where they agree.
    let mp = crate::mppic::block_mesh_dict(scene);
    w("system/blockMeshDict", mp)?;
    w(
        "system/controlDict",
        format!(
            "{}application     multiphaseEulerFoam;\nstartFrom       startTime;\nstartTime       0;\nstopAt          endTime;\n\
             endTime         {};\ndeltaT          {};\nwriteControl    adjustable;\nwriteInterval   {};\npurgeWrite      0;\n\
             writeFormat     ascii;\nwritePrecision  10;\nwriteCompression off;\ntimeFormat      general;\ntimePrecision   8;\n\
             runTimeModifiable false;\nadjustTimeStep  yes;\nmaxCo           0.5;\nmaxAlphaCo      0.5;\nmaxDeltaT       {};\n",
            header("dictionary", "system", "controlDict"),
            num(end),
            num(dt),
            num(write_interval),
            num(dt)
        ),
    )?;
    w(
        "system/fvSchemes",
        format!(
            "{}ddtSchemes\n{{\n    default         Euler;\n}}\n\ngradSchemes\n{{\n    default         Gauss linear;\n}}\n\n\
             divSchemes\n{{\n    \"div\\(phi,alpha.*\\)\"    Gauss vanLeer;\n    \"div\\(phir,alpha.*,alpha.*\\)\"   Gauss vanLeer;\n    \
             \"div\\(alphaPhi.*,U.*\\)\" Gauss limitedLinearV 1;\n    div(Rc)                 Gauss linear;\n    \
             \"div\\(phi.*,U.*\\)\"      Gauss limitedLinearV 1;\n}}\n\nlaplacianSchemes\n{{\n    default         Gauss linear corrected;\n}}\n\n\
             interpolationSchemes\n{{\n    default         linear;\n}}\n\nsnGradSchemes\n{{\n    default         corrected;\n}}\n",
            header("dictionary", "system", "fvSchemes")
        ),
    )?;
    w(
        "system/fvSolution",
        format!(
            "{}solvers\n{{\n    \"alpha.*\"\n    {{\n        nAlphaSubCycles 3;\n        extremaCoeff    1;\n    }}\n\n    p_rgh\n    {{\n        solver          GAMG;\n        \
             tolerance       1e-8;\n        relTol          0.01;\n        smoother        GaussSeidel;\n    }}\n\n    p_rghFinal\n    {{\n        \
             $p_rgh;\n        relTol          0;\n    }}\n\n    \"pcorr.*\"\n    {{\n        $p_rgh;\n        tolerance       1e-6;\n        relTol          0;\n    }}\n\n    \
             \"U.*\"\n    {{\n        solver          smoothSolver;\n        smoother        GaussSeidel;\n        tolerance       1e-8;\n        relTol          0;\n    }}\n}}\n\n\
             PIMPLE\n{{\n    nCorrectors     3;\n    nNonOrthogonalCorrectors 0;\n    pRefCell        0;\n    pRefValue       0;\n}}\n\n\
             relaxationFactors\n{{\n    \"U.*\"           1;\n}}\n",
            header("dictionary", "system", "fvSolution")
        ),
    )?;
    w("constant/g", foam::gravity_file(scene.gravity))?;
    w(
        "constant/turbulenceProperties",
        format!(
            "{}simulationType  laminar;\n",
            header("dictionary", "constant", "turbulenceProperties")
        ),
    )?;
    // Phases and interfacial models.
    let mut tp = header("dictionary", "constant", "transportProperties");
    tp.push_str("phases\n(\n");
    let phase = |name: &str, rho: f64, d: f64| {
        format!(
            "    {name}\n    {{\n        rho             {};\n        nu              {};\n        kappa           0;\n        \
             Cp              4195;\n        diameterModel   constant;\n        constantCoeffs\n        {{\n            d               {};\n        }}\n    }}\n",
            num(rho),
            num(nu),
            num(d)
        )
    };
    // The liquid's "diameter" enters no drag (each pair is a solid phase
    // dispersed in the liquid); the solver needs one.
    tp.push_str(&phase(LIQUID, fluid.density, 1.0));
    let mut notes = vec![
        "multi-fluid: one phase per species with one diameter √(⟨d⁵⟩/⟨d³⟩) by number".to_string(),
        "drag GidaspowSchillerNaumann (Schiller–Naumann at αf·Re × αf^-2.65: Wen–Yu's β = 18 μ α_s αf^-2.65/d² in the Stokes \
         limit, as cpfd's hindrance law per particle) of each solid phase in the liquid, residual slip 1 mm/s, residual fraction 1e-6; \
         no drag between solid phases"
            .into(),
        "MULES extremaCoeff 1 on the phase fractions: with the default local-extrema bounds v1912's limiter chokes each \
         phase's drift flux in a uniform suspension (the fronts fell 40–45 % slower than the phases' own fluxes)"
            .into(),
        "no granular pressure in v1912 multiphaseEulerFoam: the case's [stress] has no counterpart, the sediment is not held at θcp".into(),
        format!("adaptive Δt (Courant 0.5) up to {} s", num(dt)),
    ];
    for (sp, name) in scene.species.iter().zip(&phases) {
        let d = phase_diameter(sp);
        notes.push(format!(
            "phase {name}: ρ {} kg/m³, d {:.4e} m",
            num(sp.density),
            d
        ));
        tp.push_str(&phase(name, sp.density, d));
    }
    tp.push_str(");\n\nsigmas\n(\n");
    for name in &phases {
        let _ = writeln!(tp, "    ({name} {LIQUID}) 0");
    }
    tp.push_str(");\n\ninterfaceCompression\n(\n);\n\nvirtualMass\n(\n);\n\ndrag\n(\n");
    for name in &phases {
        let _ = write!(
            tp,
            "    ({name} {LIQUID})\n    {{\n        type GidaspowSchillerNaumann;\n        \
             residualPhaseFraction 1e-6;\n        residualSlip 1e-3;\n    }}\n"
        );
    }
    tp.push_str(
        ");\n\n// A dummy the solver reads.\ntransportModel  Newtonian;\nnu              0;\n",
    );
    w("constant/transportProperties", tp)?;

    // Initial fractions from the fills.
    let nc = grid.ncells();
    let mut alpha = vec![vec![0.0; nc]; scene.species.len()];
    for f in &scene.fills {
        let (lo, hi) = f.region.bounds();
        for c in 0..nc {
            let ijk = grid.cell_ijk(c);
            let mut frac = 1.0;
            for a in 0..3 {
                let c0 = grid.origin[a] + ijk[a] as f64 * grid.h[a];
                let c1 = c0 + grid.h[a];
                frac *= ((c1.min(hi[a]) - c0.max(lo[a])) / grid.h[a]).max(0.0);
            }
            alpha[f.species][c] += f.volume_fraction * frac;
        }
    }
    let liquid: Vec<f64> = (0..nc)
        .map(|c| 1.0 - alpha.iter().map(|a| a[c]).sum::<f64>())
        .collect();
    let outlet_inflow = |name: &str| if name == LIQUID { 1.0 } else { 0.0 };
    let scalar_field = |name: &str, values: Option<&[f64]>, kind: &str| -> String {
        let mut s = header("volScalarField", "0", name);
        let dims = if kind == "p" {
            "[1 -1 -2 0 0 0 0]"
        } else {
            "[0 0 0 0 0 0 0]"
        };
        let _ = write!(s, "dimensions      {dims};\n\n");
        match values {
            Some(v) => {
                let _ = write!(
                    s,
                    "internalField   nonuniform List<scalar>\n{}",
                    foam::list_body(v.iter().map(|&x| num(x)))
                );
                s.push_str(";\n\n");
            }
            None => s.push_str("internalField   uniform 0;\n\n"),
        }
        s.push_str("boundaryField\n{\n");
        for a in 0..3 {
            for side in 0..2 {
                let bc = match (scene.boundaries[a][side], kind) {
                    (Boundary::Periodic, _) => "type            cyclic;".to_string(),
                    (Boundary::PressureOutlet { pressure }, "p") => {
                        format!("type            fixedValue;\n        value           uniform {};", num(pressure))
                    }
                    (_, "p") => "type            fixedFluxPressure;\n        value           uniform 0;".into(),
                    (Boundary::PressureOutlet { .. }, "alpha") => format!(
                        "type            inletOutlet;\n        phi             phi.{};\n        inletValue      uniform {};\n        value           uniform {};",
                        name.trim_start_matches("alpha."),
                        num(outlet_inflow(name.trim_start_matches("alpha."))),
                        num(outlet_inflow(name.trim_start_matches("alpha.")))
                    ),
                    _ => "type            zeroGradient;".into(),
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
    };
    let vector_field = |name: &str, phase: Option<&str>| -> String {
        let mut s = header("volVectorField", "0", name);
        let _ = write!(
            s,
            "dimensions      [0 1 -1 0 0 0 0];\n\ninternalField   uniform {};\n\nboundaryField\n{{\n",
            vec3(fluid.initial_velocity)
        );
        for a in 0..3 {
            for side in 0..2 {
                let bc = match scene.boundaries[a][side] {
                    Boundary::Periodic => "type            cyclic;".to_string(),
                    Boundary::Wall => match fluid.wall_slip {
                        WallSlip::NoSlip => "type            noSlip;".into(),
                        WallSlip::FreeSlip => "type            slip;".into(),
                    },
                    Boundary::PressureOutlet { .. } => match phase {
                        Some(p) => format!(
                            "type            pressureInletOutletVelocity;\n        phi             phi.{p};\n        value           uniform (0 0 0);"
                        ),
                        None => "type            zeroGradient;".into(),
                    },
                    Boundary::VelocityInlet { velocity } => {
                        let mut u = [0.0; 3];
                        if phase == Some(LIQUID) || phase.is_none() {
                            u[a] = if side == 0 { velocity } else { -velocity };
                        }
                        format!("type            fixedValue;\n        value           uniform {};", vec3(u))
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
    };
    w(
        &format!("0/alpha.{LIQUID}"),
        scalar_field(&format!("alpha.{LIQUID}"), Some(&liquid), "alpha"),
    )?;
    w(
        &format!("0/U.{LIQUID}"),
        vector_field(&format!("U.{LIQUID}"), Some(LIQUID)),
    )?;
    for (name, a) in phases.iter().zip(&alpha) {
        w(
            &format!("0/alpha.{name}"),
            scalar_field(&format!("alpha.{name}"), Some(a), "alpha"),
        )?;
        w(
            &format!("0/U.{name}"),
            vector_field(&format!("U.{name}"), Some(name)),
        )?;
    }
    w("0/U", vector_field("U", None))?;
    w("0/alphas", scalar_field("alphas", None, "alphas"))?;
    w("0/p_rgh", scalar_field("p_rgh", None, "p"))?;
    w("0/p", scalar_field("p", None, "p"))?;

    let meta = ExportMeta {
        code: CODE.into(),
        case_name: scene.name.clone(),
        case_file: opt.case_file.clone(),
        species: scene.species.iter().map(|s| s.name.clone()).collect(),
        cells: nc,
        parcels: 0,
        real_particles: 0.0,
        dt,
        steps: (end / dt).round() as u64,
        end_time: end,
        write_interval,
        profile: scene_util::profile_spec(scene, gaxis, scene_util::cross_section(scene, gaxis)),
        notes,
    };
    meta.write(out)?;
    Ok(meta)
}

/// The internal field of a volScalarField file (uniform or nonuniform).
pub fn read_internal_field(path: &Path, ncells: usize) -> Result<Vec<f64>> {
    Ok(read_internal(path, ncells, 1)?
        .into_iter()
        .map(|e| e[0])
        .collect())
}

/// The internal field of a volScalarField (`width` 1) or volVectorField
/// (`width` 3) file, uniform or nonuniform, one entry of `width` numbers
/// per cell.
pub fn read_internal(path: &Path, ncells: usize, width: usize) -> Result<Vec<Vec<f64>>> {
    let text = crate::error::read_file(path)?;
    let i = text
        .find("internalField")
        .ok_or_else(|| Error::parse(path, "no internalField"))?;
    let rest = text[i + "internalField".len()..].trim_start();
    if let Some(r) = rest.strip_prefix("uniform") {
        let end = r.find(';').unwrap_or(r.len());
        let v = foam::parse_list(&format!("1{{{}}}", &r[..end]), 1)
            .map_err(|m| Error::parse(path, format!("bad uniform value: {m}")))?;
        if v[0].len() != width {
            return Err(Error::parse(
                path,
                format!("uniform value has {} numbers, expected {width}", v[0].len()),
            ));
        }
        return Ok(vec![v[0].clone(); ncells]);
    }
    let list = if width == 1 {
        "List<scalar>"
    } else {
        "List<vector>"
    };
    let r = rest
        .strip_prefix("nonuniform")
        .and_then(|r| r.trim_start().strip_prefix(list))
        .ok_or_else(|| {
            Error::parse(
                path,
                format!("internalField is neither uniform nor nonuniform {list}"),
            )
        })?;
    let end = r.find(';').unwrap_or(r.len());
    let v = foam::parse_list(&r[..end], 1).map_err(|m| Error::parse(path, m))?;
    if v.len() != ncells {
        return Err(Error::parse(
            path,
            format!("{} values for {ncells} cells", v.len()),
        ));
    }
    if let Some(bad) = v.iter().position(|e| e.len() != width) {
        return Err(Error::parse(
            path,
            format!("entry {bad} has {} numbers, expected {width}", v[bad].len()),
        ));
    }
    Ok(v)
}

/// Profiles of every time folder: each slab's mean phase fraction (the
/// solids volume in the slab over its volume, as for the parcel codes).
pub fn profiles(case: &Path) -> Result<Vec<Row>> {
    let meta = ExportMeta::read(case)?;
    let spec = meta.profile;
    let (scene_cells, nlayer) = (meta.cells, spec.bins);
    let per_layer = scene_cells / nlayer;
    if spec.axis != 2 {
        return Err(Error::Other(
            "two-fluid profiles are read along z only".into(),
        ));
    }
    let h = (spec.hi - spec.lo) / nlayer as f64;
    let mut rows = Vec::new();
    for (t, dir) in crate::mppic::time_dirs(case)? {
        for (s, name) in meta.species.iter().enumerate() {
            let f = dir.join(format!("alpha.{}", phase_name(name)));
            if !f.exists() {
                continue;
            }
            let a = read_internal_field(&f, scene_cells)?;
            for k in 0..nlayer {
                let mean =
                    a[k * per_layer..(k + 1) * per_layer].iter().sum::<f64>() / per_layer as f64;
                rows.push(Row {
                    time: t,
                    z: spec.lo + (k as f64 + 0.5) * h,
                    species: s,
                    volume_fraction: mean,
                });
            }
        }
    }
    Ok(rows)
}
