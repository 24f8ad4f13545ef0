//! What every hopper exporter needs from a scene with internal solids: the
//! gate (the solids with a `remove_at` time), the discharge plane (the
//! case's `solids_flux` monitor along gravity), the fill mass cpfd starts
//! from, the case's mean diameter for Beverloo, and the walls as STL.
//!
//! The exporters write `hopper.json` ([`HopperMeta`]) next to `export.json`,
//! so that [`crate::discharge`] reads every code's discharged mass by the
//! same rule: the mass that has gone below the discharge plane, i.e. the
//! fill mass minus the mass still above it.

use crate::error::{Error, Result};
use crate::scene_util;
use cpfd::geometry::triangulate::{wall_surfaces, ExportSpec};
use cpfd::particles::sampling::DiameterSampler;
use cpfd::scene::{Basis, MonitorKind, Scene};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// Name of the hopper metadata file in an exported folder.
pub const HOPPER_JSON: &str = "hopper.json";

/// The hopper facts of a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HopperMeta {
    pub case_name: String,
    /// The time the gate solids are removed [s].
    pub gate_time: f64,
    /// Names of the gate solids.
    pub gates: Vec<String>,
    /// Names of the permanent solids.
    pub walls: Vec<String>,
    /// Height z of the discharge plane [m] (the case's `solids_flux` monitor).
    pub plane: f64,
    /// Name of that monitor in cpfd's monitors.csv.
    pub plane_monitor: String,
    /// Solids mass of the fill [kg]: cpfd's initial parcels.
    pub fill_mass: f64,
    /// The case's volume-mean diameter ⟨d⁴⟩/⟨d³⟩ by number [m].
    pub mean_diameter: f64,
    /// Diameter scale of the code's particles against the case's
    /// (coarse-graining; 1 when the real sizes are used).
    pub coarse_grain: f64,
    /// Particle density [kg/m³] (one species).
    pub density: f64,
}

impl HopperMeta {
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(|e| Error::Other(e.to_string()))?;
        crate::error::write_file(&dir.join(HOPPER_JSON), &(text + "\n"))
    }
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(HOPPER_JSON);
        let text = crate::error::read_file(&path)?;
        serde_json::from_str(&text).map_err(|e| Error::parse(&path, e.to_string()))
    }
}

/// Checks that `scene` is a hopper these exporters translate, and returns
/// its facts: gravity along −z, one species, solids, all gates removed at
/// the same time, and a `solids_flux` monitor along z (the discharge plane).
pub fn hopper_meta(scene: &Scene, code: &'static str) -> Result<HopperMeta> {
    let unsupported = |what: String| Error::Unsupported { code, what };
    let g = scene.gravity;
    if !(g[0] == 0.0 && g[1] == 0.0 && g[2] < 0.0) {
        return Err(unsupported(format!(
            "the hopper export needs gravity along −z, not {g:?}"
        )));
    }
    if scene.solids.is_empty() {
        return Err(unsupported(
            "the case has no [[solid]]: not a hopper".into(),
        ));
    }
    if scene.species.len() != 1 {
        return Err(unsupported(format!(
            "the hopper export handles one species, the case has {}",
            scene.species.len()
        )));
    }
    if scene.fills.is_empty() {
        return Err(unsupported("the case has no fill".into()));
    }
    let gates: Vec<&cpfd::scene::SolidBody> = scene
        .solids
        .iter()
        .filter(|s| s.remove_at.is_some())
        .collect();
    let Some(gate_time) = gates.first().and_then(|s| s.remove_at) else {
        return Err(unsupported(
            "no solid has `remove_at`: the hopper has no gate".into(),
        ));
    };
    if gates.iter().any(|s| s.remove_at != Some(gate_time)) {
        return Err(unsupported(
            "the gates open at different times; one gate time is supported".into(),
        ));
    }
    let (plane_monitor, plane) = scene
        .monitors
        .iter()
        .find_map(|m| match m.kind {
            MonitorKind::SolidsFlux {
                axis: 2, position, ..
            } => Some((m.name.clone(), position)),
            _ => None,
        })
        .ok_or_else(|| {
            unsupported(
                "the case has no `solids_flux` monitor along z: no discharge plane to count at"
                    .into(),
            )
        })?;
    let sp = &scene.species[0];
    let parcels = scene_util::initial_parcels(scene);
    let fill_mass: f64 = (0..parcels.len())
        .map(|p| {
            parcels.np[p] * sp.density * std::f64::consts::PI / 6.0 * parcels.diameter[p].powi(3)
        })
        .sum();
    let s = DiameterSampler::new(&sp.size, Basis::Number);
    Ok(HopperMeta {
        case_name: scene.name.clone(),
        gate_time,
        gates: gates.iter().map(|s| s.name.clone()).collect(),
        walls: scene
            .solids
            .iter()
            .filter(|s| s.remove_at.is_none())
            .map(|s| s.name.clone())
            .collect(),
        plane,
        plane_monitor,
        fill_mass,
        mean_diameter: s.moment(4) / s.moment(3),
        coarse_grain: 1.0,
        density: sp.density,
    })
}

/// One solid's wetted surface as written for another code.
#[derive(Debug, Clone, PartialEq)]
pub struct WallStl {
    pub name: String,
    /// File name inside the folder written to.
    pub file: String,
    pub triangles: usize,
    /// Whether the solid is a gate (removed at [`HopperMeta::gate_time`]).
    pub gate: bool,
}

/// Writes each solid of the scene as its own ASCII STL, `DIR/<name>.stl`,
/// from cpfd's own triangulation (`cpfd export-stl --split`), keeping only
/// the *wetted* triangles: those whose outer side (half a spacing along the
/// outward normal from the centroid) is inside the domain and open. A gate
/// is tested against all solids, a permanent wall against the permanent
/// solids only (so the tube wall behind the gate stays). Known defect: the
/// gate's rim triangles over the tube wall are cut by the same test, which
/// leaves a gap of up to about a spacing at the tube wall (2 of the 54 279
/// coarse-grained particles of the CI hopper slipped through it before the
/// gate opened); keeping them made LIGGGHTS 3.8 abort while setting up the
/// gate mesh, without an error message. This leaves out
/// the solids' outer faces and the clipping faces, which no particle
/// reaches; the surfaces are then open, which DEM and snappyHexMesh
/// accept.
pub fn write_stls(scene: &Scene, dir: &Path, spacing: f64, margin: f64) -> Result<Vec<WallStl>> {
    let spec = ExportSpec {
        spacing: Some(spacing),
        time: 0.0,
        margin: Some(margin),
        split: true,
    };
    let surfaces = wall_surfaces(scene, &spec).map_err(Error::Other)?;
    let (grid, geo_closed) = cpfd::geometry::Geometry::for_scene(scene);
    let mut geo_open = geo_closed.clone();
    let t_open = scene
        .solids
        .iter()
        .filter_map(|s| s.remove_at)
        .fold(0.0f64, f64::max);
    geo_open.update(&grid, t_open + 1.0);
    let g = &scene.grid;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for s in surfaces {
        let gate = scene
            .solids
            .iter()
            .any(|b| b.name == s.name && b.remove_at.is_some());
        let geo = if gate { &geo_closed } else { &geo_open };
        let mut text = format!("solid {}\n", s.name);
        let mut kept = 0;
        for t in &s.mesh.triangles {
            let v = t.map(|i| s.mesh.vertices[i as usize]);
            let e1 = [0, 1, 2].map(|a| v[1][a] - v[0][a]);
            let e2 = [0, 1, 2].map(|a| v[2][a] - v[0][a]);
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if l.is_nan() || l <= 0.0 {
                continue;
            }
            let n = n.map(|c| c / l);
            let c = [0, 1, 2].map(|a| (v[0][a] + v[1][a] + v[2][a]) / 3.0 + 0.5 * spacing * n[a]);
            let inside = (0..3).all(|a| c[a] > g.origin[a] && c[a] < g.origin[a] + g.size[a]);
            if !inside || geo.solid_distance(c) <= 0.0 {
                continue;
            }
            kept += 1;
            let _ = writeln!(
                text,
                "  facet normal {:e} {:e} {:e}\n    outer loop",
                n[0], n[1], n[2]
            );
            for p in v {
                let _ = writeln!(text, "      vertex {:e} {:e} {:e}", p[0], p[1], p[2]);
            }
            text.push_str("    endloop\n  endfacet\n");
        }
        let _ = writeln!(text, "endsolid {}", s.name);
        if kept == 0 {
            continue;
        }
        let file = format!("{}.stl", s.name);
        crate::error::write_file(&dir.join(&file), &text)?;
        out.push(WallStl {
            name: s.name,
            file,
            triangles: kept,
            gate,
        });
    }
    Ok(out)
}

/// Beverloo's law with the conical-hopper correction of Rose & Tanaka, as
/// `tests/verify_hopper.rs` states it (targets.md, "Hopper discharge"):
/// `W = C ρb √g (D0 − k d)^2.5 (tan θ tan φd)^−0.35` [kg/s].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Beverloo {
    pub c: f64,
    pub k: f64,
    /// Bulk solids fraction; ρb = fraction × ρp.
    pub bulk_fraction: f64,
    /// Orifice diameter D0 [m].
    pub orifice: f64,
    /// Cone half-angle θ from the vertical [degrees].
    pub cone_half_angle_deg: f64,
    /// φd of the Rose–Tanaka correction [degrees].
    pub phi_d_deg: f64,
    pub gravity: f64,
}

impl Beverloo {
    /// The rate [kg/s] for particles of density `rho_p` and diameter `d`.
    pub fn rate(&self, rho_p: f64, d: f64) -> f64 {
        let rho_b = self.bulk_fraction * rho_p;
        let a = self.orifice - self.k * d;
        if a <= 0.0 {
            return 0.0;
        }
        let w = self.c * rho_b * self.gravity.sqrt() * a.powf(2.5);
        let (t, p) = (
            self.cone_half_angle_deg.to_radians(),
            self.phi_d_deg.to_radians(),
        );
        w * (t.tan() * p.tan()).powf(-0.35)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The number of cases/ci_hopper_sand.toml's header and of
    /// tests/verify_hopper.rs: 0.0338 kg/s at D0 1 cm, d 364.9 µm.
    #[test]
    fn beverloo_matches_the_case_header() {
        let b = Beverloo {
            c: 0.58,
            k: 1.5,
            bulk_fraction: 0.64,
            orifice: 0.01,
            cone_half_angle_deg: 30.0,
            phi_d_deg: 45.0,
            gravity: 9.81,
        };
        let w = b.rate(2760.0, 364.9e-6);
        assert!((w - 0.0338).abs() < 0.00005, "{w}");
    }
}
