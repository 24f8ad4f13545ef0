//! Export of a hopper scene (internal solids, a gate) to OpenFOAM v1912
//! MPPICFoam, as a two-stage run, and reading the discharge back.
//!
//! MPPICFoam has no internal solids in a box mesh, so the mesh is the
//! case's blockMesh box with the cells inside the walls removed:
//! `subsetMesh` keeps the cellSet `fluid` written by the exporter (the
//! cells whose *centre* is outside every solid by the case's own distance
//! function: a staircase of the case's cells) and puts the exposed faces
//! into the wall patch `walls`. The gate is a two-stage run:
//!
//! * `stage1/`: the gate cells removed too (the gate is a staircase wall),
//!   from 0 to the gate time; cpfd's initial parcels that lie in kept
//!   cells (those in removed cells are left out);
//! * `stage2/`: the gate cells kept, from the gate time to the end. Its
//!   initial parcels are stage 1's last ones (`cpfd-compare mppic-continue`
//!   writes them with their cells in the stage-2 mesh); the air restarts at
//!   rest from the case's initial state (before the gate opens it is at
//!   rest in both codes up to the settling of the bed).
//!
//! The discharge is read from the parcels above the discharge plane in
//! every lagrangian time folder of both stages.

use crate::error::{write_file, Error, Result};
use crate::foam::{self, header, list_body, num, vec3};
use crate::hopper::{self, HopperMeta};
use crate::meta::ExportMeta;
use crate::mppic::{self, CLOUD, PHASE};
use crate::scene_util;
use cpfd::geometry::Geometry;
use cpfd::grid::Grid;
use cpfd::scene::{Boundary, Scene, WallSlip};
use std::path::Path;

const CODE: &str = "mppic";
/// The wall patch the exposed faces go to.
pub const WALL_PATCH: &str = "walls";

/// The settling export's choices (`mppic::Options`); here `write_interval`
/// is that of stage 2 (the discharge samples) and defaults to 10 ms.
pub use crate::mppic::Options;

/// Which block cells stay fluid: centre outside every solid of `geo`.
pub fn fluid_cells(grid: &Grid, geo: &Geometry) -> Vec<bool> {
    (0..grid.ncells())
        .map(|c| {
            let ijk = grid.cell_ijk(c);
            let x = [0, 1, 2].map(|a| grid.origin[a] + (ijk[a] as f64 + 0.5) * grid.h[a]);
            geo.solid_distance(x) > 0.0
        })
        .collect()
}

/// Block cell index → index in the subset mesh (subsetMesh keeps the
/// kept cells in their original order).
pub fn subset_index(keep: &[bool]) -> Vec<Option<usize>> {
    let mut k = 0;
    keep.iter()
        .map(|&f| {
            if f {
                k += 1;
                Some(k - 1)
            } else {
                None
            }
        })
        .collect()
}

fn block_cell(grid: &Grid, x: [f64; 3]) -> usize {
    let mut ijk = [0usize; 3];
    for a in 0..3 {
        let f = ((x[a] - grid.origin[a]) / grid.h[a]).floor();
        ijk[a] = (f.max(0.0) as usize).min(grid.n[a] - 1);
    }
    grid.cell(ijk[0], ijk[1], ijk[2])
}

fn cell_set(keep: &[bool]) -> String {
    let loc = "constant/polyMesh/sets";
    header("cellSet", loc, "fluid")
        + &list_body(
            keep.iter()
                .enumerate()
                .filter(|(_, k)| **k)
                .map(|(i, _)| i.to_string()),
        )
}

/// blockMeshDict with the (empty) wall patch the exposed faces go to.
fn block_mesh_dict(scene: &Scene) -> String {
    mppic::block_mesh_dict(scene).replace(
        ");\n\nmergePatchPairs",
        &format!("    {WALL_PATCH}\n    {{\n        type wall;\n        faces ( );\n    }}\n);\n\nmergePatchPairs"),
    )
}

fn add_patch(field: String, entry: &str) -> String {
    let body = field
        .trim_end()
        .strip_suffix('}')
        .unwrap_or(&field)
        .to_string();
    format!("{body}    {WALL_PATCH}\n    {{\n        {entry}\n    }}\n}}\n")
}

/// The parcels of a lagrangian cloud folder.
#[derive(Debug, Clone, Default)]
pub struct Cloud {
    pub pos: Vec<[f64; 3]>,
    pub vel: Vec<[f64; 3]>,
    pub d: Vec<f64>,
    pub rho: Vec<f64>,
    pub n: Vec<f64>,
    pub type_id: Vec<f64>,
}

pub fn read_cloud(time_dir: &Path) -> Result<Cloud> {
    let dir = time_dir.join("lagrangian").join(CLOUD);
    if !dir.join("positions").exists() {
        return Ok(Cloud::default());
    }
    let pos = foam::read_list(&dir.join("positions"), 2, 4)?;
    let d = foam::read_scalars(&dir.join("d"))?;
    let n = foam::read_scalars(&dir.join("nParticle"))?;
    let rho = foam::read_scalars(&dir.join("rho"))?;
    let np = pos.len();
    if d.len() != np || n.len() != np || rho.len() != np {
        return Err(Error::parse(
            &dir,
            format!(
                "field lengths differ: positions {np}, d {}, nParticle {}, rho {}",
                d.len(),
                n.len(),
                rho.len()
            ),
        ));
    }
    let vel = if dir.join("U").exists() {
        foam::read_list(&dir.join("U"), 1, 3)?
            .into_iter()
            .map(|v| [v[0], v[1], v[2]])
            .collect()
    } else {
        vec![[0.0; 3]; np]
    };
    let type_id = if dir.join("typeId").exists() {
        foam::read_scalars(&dir.join("typeId"))?
    } else {
        vec![0.0; np]
    };
    Ok(Cloud {
        pos: pos.iter().map(|p| [p[0], p[1], p[2]]).collect(),
        vel,
        d,
        rho,
        n,
        type_id,
    })
}

/// Writes `cloud` as the initial parcels of `case`'s time folder `time`,
/// with `cell` the subset-mesh cell of each.
fn write_cloud(case: &Path, time: &str, cloud: &Cloud, cell: &[usize]) -> Result<()> {
    let np = cloud.pos.len();
    let loc = format!("{time}/lagrangian/{CLOUD}");
    let w = |name: &str, class: &str, items: Vec<String>| {
        write_file(
            &case.join(&loc).join(name),
            &(header(class, &loc, name) + &list_body(items)),
        )
    };
    w(
        "positions",
        "Cloud<basicKinematicMPPICParcel>",
        (0..np)
            .map(|i| format!("{} {}", vec3(cloud.pos[i]), cell[i]))
            .collect(),
    )?;
    w(
        "U",
        "vectorField",
        cloud.vel.iter().map(|&v| vec3(v)).collect(),
    )?;
    let zero_v = vec!["(0 0 0)".to_string(); np];
    w("UTurb", "vectorField", zero_v.clone())?;
    w("UCorrect", "vectorField", zero_v)?;
    w(
        "d",
        "scalarField",
        cloud.d.iter().map(|&d| num(d)).collect(),
    )?;
    w(
        "dTarget",
        "scalarField",
        cloud.d.iter().map(|&d| num(d)).collect(),
    )?;
    w(
        "rho",
        "scalarField",
        cloud.rho.iter().map(|&r| num(r)).collect(),
    )?;
    w(
        "nParticle",
        "scalarField",
        cloud.n.iter().map(|&n| num(n)).collect(),
    )?;
    w("age", "scalarField", vec!["0".into(); np])?;
    w("tTurb", "scalarField", vec!["0".into(); np])?;
    w("active", "labelField", vec!["1".into(); np])?;
    w(
        "typeId",
        "labelField",
        cloud
            .type_id
            .iter()
            .map(|&t| (t as i64).to_string())
            .collect(),
    )?;
    w("origProcId", "labelField", vec!["0".into(); np])?;
    w(
        "origId",
        "labelField",
        (0..np).map(|i| i.to_string()).collect(),
    )?;
    let uloc = format!("{time}/uniform/lagrangian/{CLOUD}");
    write_file(
        &case.join(&uloc).join("cloudProperties"),
        &format!(
            "{}geometry        positions;\n\nprocessor0\n{{\n    particleCount   {np};\n}}\n",
            header("dictionary", &uloc, "cloudProperties")
        ),
    )
}

/// A stage's mesh input: the blockMeshDict and the cellSet of the kept
/// cells. blockMesh clears constant/polyMesh, so the set goes to
/// `system/cellSet.fluid`, which the run script (`subset_mesh`) copies to
/// constant/polyMesh/sets/fluid after it.
pub(crate) fn write_stage_mesh(scene: &Scene, dir: &Path, keep: &[bool]) -> Result<()> {
    write_file(&dir.join("system/blockMeshDict"), &block_mesh_dict(scene))?;
    write_file(&dir.join("system/cellSet.fluid"), &cell_set(keep))
}

/// One stage's case folder: mesh dictionaries, the cellSet, the fields in
/// `0.orig/` (copied to the start time after subsetMesh, which must not
/// see them), controlDict from `start` to `end`.
#[allow(clippy::too_many_arguments)]
fn write_stage(
    scene: &Scene,
    dir: &Path,
    keep: &[bool],
    start: f64,
    end: f64,
    dt: f64,
    write_interval: f64,
    opt: &Options,
    notes: &mut Vec<String>,
) -> Result<()> {
    let fluid = scene.fluid.as_ref().expect("checked by the caller");
    let w = |rel: &str, text: String| write_file(&dir.join(rel), &text);
    write_stage_mesh(scene, dir, keep)?;
    mppic::write_system_constant(
        scene,
        fluid,
        dir,
        mppic::control_dict(end, dt, write_interval).replace(
            "startTime       0;",
            &format!("startTime       {};", num(start)),
        ),
    )?;
    let cloud = mppic::cloud_properties(scene, opt.packing, opt.alpha_max, notes)?.replace(
        "        );\n    }\n\n    heatTransferModel",
        &format!(
            "            {WALL_PATCH}\n            {{\n                type rebound;\n                e    {};\n                mu   {};\n            }}\n        );\n    }}\n\n    heatTransferModel",
            num(scene.walls.normal_restitution),
            num(1.0 - scene.walls.tangential_restitution)
        ),
    );
    w("constant/kinematicCloudProperties", cloud)?;
    let u_wall = match fluid.wall_slip {
        WallSlip::NoSlip => "type            noSlip;",
        WallSlip::FreeSlip => "type            slip;",
    };
    w(
        &format!("0.orig/U.{PHASE}"),
        add_patch(mppic::u_field(scene, fluid), u_wall),
    )?;
    w(
        "0.orig/p",
        add_patch(
            mppic::p_field(scene, fluid),
            "type            fixedFluxPressure;\n        value           uniform 0;",
        ),
    )?;
    Ok(())
}

/// cpfd's initial parcels that lie in the kept cells of a staircase mesh.
pub(crate) struct KeptParcels {
    pub cloud: Cloud,
    /// Subset-mesh cell of each kept parcel.
    pub cells: Vec<usize>,
    /// Solids mass kept and left out [kg].
    pub mass: f64,
    pub dropped_mass: f64,
    /// cpfd's initial parcels in all.
    pub total: usize,
}

/// cpfd's own initial parcels, those in kept cells. Moving the others
/// into the nearest kept cell over-fills those cells (θp up to 1.5 at the
/// cone, which blows up MPPICFoam's packing model at the first step), so
/// they are left out.
pub(crate) fn kept_parcels(scene: &Scene, grid: &Grid, keep: &[bool]) -> KeptParcels {
    let parcels = scene_util::initial_parcels(scene);
    let idx = subset_index(keep);
    let mut k = KeptParcels {
        cloud: Cloud::default(),
        cells: Vec::new(),
        mass: 0.0,
        dropped_mass: 0.0,
        total: parcels.len(),
    };
    for p in 0..parcels.len() {
        let x = parcels.pos[p];
        let rho = scene.species[parcels.species[p] as usize].density;
        let m = parcels.np[p] * rho * std::f64::consts::PI / 6.0 * parcels.diameter[p].powi(3);
        let Some(c) = idx[block_cell(grid, x)] else {
            k.dropped_mass += m;
            continue;
        };
        k.mass += m;
        k.cells.push(c);
        k.cloud.pos.push(x);
        k.cloud.vel.push(parcels.vel[p]);
        k.cloud.d.push(parcels.diameter[p]);
        k.cloud.rho.push(rho);
        k.cloud.n.push(parcels.np[p]);
        k.cloud.type_id.push(parcels.species[p] as f64);
    }
    k
}

/// Writes `out/stage1` and `out/stage2` (see the module notes), `hopper.json`
/// and `export.json`.
/// The two meshes of a gate run (shared by the MPPICFoam and the
/// two-fluid hopper exports): the case's grid and which block cells stay
/// fluid with the gate closed (stage 1) and open (stage 2).
pub struct GateMeshes {
    pub grid: Grid,
    pub keep1: Vec<bool>,
    pub keep2: Vec<bool>,
}

impl GateMeshes {
    pub fn new(scene: &Scene, gate_time: f64) -> GateMeshes {
        let (grid, geo_closed) = Geometry::for_scene(scene);
        let mut geo_open = geo_closed.clone();
        geo_open.update(&grid, gate_time + 1e-9);
        let keep1 = fluid_cells(&grid, &geo_closed);
        let keep2 = fluid_cells(&grid, &geo_open);
        GateMeshes { grid, keep1, keep2 }
    }
    /// Cells of the stage-1 and stage-2 meshes.
    pub fn cells(&self) -> (usize, usize) {
        let n = |k: &[bool]| k.iter().filter(|k| **k).count();
        (n(&self.keep1), n(&self.keep2))
    }
    /// The export notes on the mesh, the two stages and the orifice.
    pub fn notes(&self, hm: &HopperMeta, stage2_start: &str) -> Vec<String> {
        let grid = &self.grid;
        let (n1, n2) = self.cells();
        let mut notes = vec![
            format!(
                "mesh: the case's {}×{}×{} box (blockMesh) with the cells whose centre is inside a solid removed \
                 (subsetMesh of the cellSet `fluid`; a staircase of {} m cubes): {n1} cells with the gate closed, {n2} open; \
                 exposed faces form the wall patch `{WALL_PATCH}`",
                grid.n[0],
                grid.n[1],
                grid.n[2],
                num(grid.h[0])
            ),
            format!(
                "gate: a two-stage run; stage 1 (0 – {} s) with the gate cells removed (a staircase wall), stage 2 from the gate \
                 time with them open, {stage2_start}",
                num(hm.gate_time)
            ),
        ];
        if let Some(layer) = tube_area(grid, &self.keep2, hm) {
            notes.push(format!(
                "the staircase orifice: {} open cells at the discharge plane, area {:.4e} m² (equivalent diameter {} m)",
                layer.0,
                layer.1,
                num((4.0 * layer.1 / std::f64::consts::PI).sqrt())
            ));
        }
        notes
    }
}

/// The checks every gate-run export makes: no periodic sides, and an end
/// time after the gate time.
pub(crate) fn check_gate_run(
    scene: &Scene,
    hm: &HopperMeta,
    end: f64,
    code: &'static str,
) -> Result<()> {
    for a in 0..3 {
        for s in 0..2 {
            if matches!(scene.boundaries[a][s], Boundary::Periodic) {
                return Err(Error::Unsupported {
                    code,
                    what: "periodic sides in a hopper".into(),
                });
            }
        }
    }
    if hm.gate_time >= end {
        return Err(Error::Other(format!(
            "the end time {end} s is not after the gate time {} s",
            hm.gate_time
        )));
    }
    Ok(())
}

pub fn export(scene: &Scene, out: &Path, opt: &Options) -> Result<ExportMeta> {
    let hm = hopper::hopper_meta(scene, CODE)?;
    let fluid = scene.fluid.as_ref().ok_or_else(|| Error::Unsupported {
        code: CODE,
        what: "the case has no [fluid]; MPPICFoam needs a continuous phase".into(),
    })?;
    let _ = fluid;
    let dt = opt.dt.unwrap_or(scene.time.max_dt);
    let end = opt.end.unwrap_or(scene.time.end);
    check_gate_run(scene, &hm, end, CODE)?;
    let wi = opt.write_interval.unwrap_or(0.01);
    let gm = GateMeshes::new(scene, hm.gate_time);
    let (grid, keep1, keep2) = (&gm.grid, &gm.keep1, &gm.keep2);
    let (_, n2) = gm.cells();
    let mut notes = gm.notes(
        &hm,
        "restarted from stage 1's parcels (positions, velocities) and the air at rest",
    );
    notes.insert(
        2,
        format!(
            "fixed time step {} s; walls `rebound` e {}, μ {}; cpfd's drag/packing differences as in the settling export",
            num(dt),
            num(scene.walls.normal_restitution),
            num(1.0 - scene.walls.tangential_restitution)
        ),
    );
    notes.insert(
        3,
        "no wall friction model and no frictional stress (MPPICFoam has neither); cpfd's [friction] has no counterpart".into(),
    );
    let s1 = out.join("stage1");
    let s2 = out.join("stage2");
    let mut scratch = Vec::new();
    write_stage(
        scene,
        &s1,
        keep1,
        0.0,
        hm.gate_time,
        dt,
        hm.gate_time,
        opt,
        &mut notes,
    )?;
    write_stage(
        scene,
        &s2,
        keep2,
        hm.gate_time,
        end,
        dt,
        wi,
        opt,
        &mut scratch,
    )?;

    // Stage 1's parcels: cpfd's own, those in kept cells. Moving the others
    // into the nearest kept cell over-fills those cells (θp up to 1.5 at the
    // cone, which blows up MPPICFoam's packing model at the first step), so
    // they are left out.
    let kept = kept_parcels(scene, grid, keep1);
    let (cloud, cells, mass) = (&kept.cloud, &kept.cells, kept.mass);
    write_cloud(&s1, "0.orig", cloud, cells)?;
    notes.push(format!(
        "parcels: cpfd's initial parcels in the kept cells, {} of {}; the {} in cells the staircase removed \
         ({:.5} kg of {:.5} kg) are left out (moved into the nearest kept cell they over-fill it to θp ≈ 1.5)",
        cloud.pos.len(),
        kept.total,
        kept.total - cloud.pos.len(),
        kept.dropped_mass,
        mass + kept.dropped_mass
    ));
    let mut hm = hm;
    hm.fill_mass = mass;
    let mut meta = gate_run_meta(scene, &opt.case_file, CODE, dt, end, wi, notes);
    meta.cells = n2;
    meta.parcels = cloud.pos.len();
    meta.real_particles = cloud.n.iter().sum();
    hm.write(out)?;
    meta.write(out)?;
    Ok(meta)
}

/// `export.json` of a gate run (no cells or parcels yet: the caller sets them).
pub(crate) fn gate_run_meta(
    scene: &Scene,
    case_file: &str,
    code: &str,
    dt: f64,
    end: f64,
    write_interval: f64,
    notes: Vec<String>,
) -> ExportMeta {
    ExportMeta {
        code: code.into(),
        case_name: scene.name.clone(),
        case_file: case_file.into(),
        species: scene.species.iter().map(|s| s.name.clone()).collect(),
        cells: 0,
        parcels: 0,
        real_particles: 0.0,
        dt,
        steps: (end / dt).round() as u64,
        end_time: end,
        write_interval,
        profile: scene_util::profile_spec(scene, 2, scene_util::cross_section(scene, 2)),
        notes,
    }
}

/// Stage 1's last time folder of a gate run in `out`; an error unless it
/// is the gate time (stage 1 finished).
pub(crate) fn stage1_last(out: &Path, hm: &HopperMeta) -> Result<std::path::PathBuf> {
    let s1 = out.join("stage1");
    let times = mppic::time_dirs(&s1)?;
    let (t_last, last) = times
        .last()
        .ok_or_else(|| Error::Other(format!("{}: no time folders", s1.display())))?;
    if (t_last - hm.gate_time).abs() > 1e-6 {
        return Err(Error::Other(format!(
            "{}: the last time folder is {t_last} s, not the gate time {} s (stage 1 did not finish)",
            s1.display(),
            hm.gate_time
        )));
    }
    Ok(last.clone())
}

/// Open cells and their area in the layer of the discharge plane.
fn tube_area(grid: &Grid, keep: &[bool], hm: &HopperMeta) -> Option<(usize, f64)> {
    let k = ((hm.plane - grid.origin[2]) / grid.h[2]).floor();
    if k < 0.0 || k as usize >= grid.n[2] {
        return None;
    }
    let k = k as usize;
    let n = (0..grid.n[0] * grid.n[1])
        .filter(|&ij| keep[grid.cell(ij % grid.n[0], ij / grid.n[0], k)])
        .count();
    Some((n, n as f64 * grid.h[0] * grid.h[1]))
}

/// `cpfd-compare mppic-continue OUT`: writes stage 2's initial parcels from
/// stage 1's last time folder (cells of the stage-2 mesh) and its fields at
/// rest. Returns the number of parcels carried over.
pub fn continue_stage2(scene: &Scene, out: &Path) -> Result<usize> {
    let hm = HopperMeta::read(out)?;
    let s2 = out.join("stage2");
    let last = stage1_last(out, &hm)?;
    let cloud = read_cloud(&last)?;
    let gm = GateMeshes::new(scene, hm.gate_time);
    let grid = &gm.grid;
    let idx2 = subset_index(&gm.keep2);
    let mut cells = Vec::with_capacity(cloud.pos.len());
    for (p, x) in cloud.pos.iter().enumerate() {
        let c = block_cell(grid, *x);
        cells.push(idx2[c].ok_or_else(|| {
            Error::Other(format!(
                "stage-1 parcel {p} at {x:?} is in a cell that stage 2 removes"
            ))
        })?);
    }
    let tname = num(hm.gate_time);
    write_cloud(&s2, &tname, &cloud, &cells)?;
    for f in [format!("U.{PHASE}"), "p".to_string()] {
        let src = s2.join("0.orig").join(&f);
        let text = crate::error::read_file(&src)?
            .replace("location    \"0\"", &format!("location    \"{tname}\""));
        write_file(&s2.join(&tname).join(&f), &text)?;
    }
    Ok(cloud.pos.len())
}

/// Time and mass [kg] of the parcels above `plane` in every lagrangian
/// time folder of `out/stage1` and `out/stage2` (stage 2's first folder,
/// the copy of stage 1's last, once).
pub fn mass_above(out: &Path, plane: f64) -> Result<(Vec<f64>, Vec<f64>)> {
    let (mut t, mut m) = (Vec::new(), Vec::new());
    for stage in ["stage1", "stage2"] {
        let dir = out.join(stage);
        if !dir.exists() {
            continue;
        }
        for (time, td) in mppic::time_dirs(&dir)? {
            if t.last().is_some_and(|&l: &f64| time <= l + 1e-12) {
                continue;
            }
            if !td.join("lagrangian").join(CLOUD).join("positions").exists()
                && !td.join("U.fluid").exists()
            {
                continue;
            }
            let c = read_cloud(&td)?;
            let mass: f64 = (0..c.pos.len())
                .filter(|&i| c.pos[i][2] > plane)
                .map(|i| c.n[i] * c.rho[i] * std::f64::consts::PI / 6.0 * c.d[i].powi(3))
                .sum();
            t.push(time);
            m.push(mass);
        }
    }
    Ok((t, m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subset_index_keeps_order() {
        let keep = [true, false, true, true, false];
        assert_eq!(
            subset_index(&keep),
            vec![Some(0), None, Some(1), Some(2), None]
        );
    }
}
