//! The theory of a settling *case*: the finite-volume Kynch column
//! ([`super::column::Column`]) for a scene's own liquid, species, size
//! distributions, initial concentrations, hindrance law and close pack, so
//! that a run and its theory are built from the same case file.

use super::column::Column;
use super::kynch::discretize;
use super::mlb::{Drag, Law, Model};
use crate::scene::{Region, Scene};

/// Sub-classes per species and cells of the theory column used by the tests
/// and reports: speeds converge to < 0.1 % at K = 16 and change by < 0.5 %
/// from 300 to 1200 cells (docs/validation/sedimentation-theory.md); K = 8
/// and 400 cells are within 0.2 % of that and fast.
pub const SUB_CLASSES: usize = 8;
pub const CELLS: usize = 400;

/// The theory column of a batch-settling scene: every fill must be a box
/// from the floor of the domain to one common height (a suspension initially
/// uniform), the scene must have a fluid and a stress (θcp). The column's
/// heights are measured from the floor of the domain.
pub fn column_for_scene(scene: &Scene, sub_classes: usize, cells: usize) -> Result<Column, String> {
    let fluid = scene
        .fluid
        .as_ref()
        .ok_or("the settling theory needs a [fluid] section")?;
    let stress = scene
        .stress
        .ok_or("the settling theory needs a [stress] section (θcp of the sediment)")?;
    let floor = scene.grid.origin[2];
    let mut height: Option<f64> = None;
    let mut components = Vec::new();
    for f in &scene.fills {
        let Region::Box { min, max } = f.region;
        let top = max[2].min(floor + scene.grid.size[2]);
        if min[2] > floor + 1e-12 {
            return Err("every fill must start at the floor of the domain".into());
        }
        match height {
            None => height = Some(top - floor),
            Some(h) if (h - (top - floor)).abs() > 1e-9 => {
                return Err("every fill must reach the same height".into())
            }
            _ => {}
        }
        let sp = &scene.species[f.species];
        components.extend(discretize(
            &sp.size,
            sp.density,
            f.volume_fraction,
            f.species,
            sub_classes,
        ));
    }
    let height = height.ok_or("the scene has no fill")?;
    let g = scene.gravity.iter().map(|v| v * v).sum::<f64>().sqrt();
    let model = Model {
        liquid_density: fluid.density,
        viscosity: fluid.viscosity,
        gravity: g,
        law: Law::Solver(scene.drag.hindrance),
        drag: Drag::SchillerNaumann,
    };
    Ok(Column::new(
        &model,
        &components,
        height,
        stress.theta_cp,
        cells,
    ))
}
