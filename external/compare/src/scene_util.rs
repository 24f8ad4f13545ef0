//! What every exporter needs from a scene: the checks of what can be
//! exported, the initial parcels exactly as cpfd makes them, and the profile
//! slabs.

use crate::error::{Error, Result};
use crate::meta::ProfileSpec;
use cpfd::geometry::Geometry;
use cpfd::grid::Grid;
use cpfd::particles::Parcels;
use cpfd::scene::{Boundary, Scene};

/// Box domains only for now. Internal solids (the hopper) need the geometry
/// export of the hopper issue (STL for LIGGGHTS, snappyHexMesh or a
/// cell-blocking mesh for OpenFOAM); each exporter calls this first and
/// gets the solids handed to its own geometry writer once that exists.
pub fn check_supported(scene: &Scene, code: &'static str) -> Result<()> {
    if !scene.solids.is_empty() {
        return Err(Error::Unsupported {
            code,
            what: format!(
                "the case has {} internal solid(s); only box domains are exported so far \
                 (solids need the STL geometry export)",
                scene.solids.len()
            ),
        });
    }
    if scene.species.is_empty() || scene.fills.is_empty() {
        return Err(Error::Unsupported {
            code,
            what: "the case has no species or no fill: nothing to compare".into(),
        });
    }
    Ok(())
}

/// The axis gravity acts along (it must be along one axis) and its sign.
pub fn gravity_axis(scene: &Scene, code: &'static str) -> Result<(usize, f64)> {
    let g = scene.gravity;
    let nz: Vec<usize> = (0..3).filter(|&a| g[a] != 0.0).collect();
    match nz.as_slice() {
        [a] => Ok((*a, g[*a].signum())),
        _ => Err(Error::Unsupported {
            code,
            what: format!("gravity {g:?} is not along one axis"),
        }),
    }
}

/// The grid cpfd builds for the scene.
pub fn grid(scene: &Scene) -> Grid {
    let g = &scene.grid;
    let periodic = [0, 1, 2].map(|a| matches!(scene.boundaries[a][0], Boundary::Periodic));
    Grid::new(g.origin, g.size, g.cells, periodic)
}

/// The initial parcels cpfd itself starts from (same fills, same seed, same
/// placement and size sampling: `cpfd::solver::init::fill_parcels`).
pub fn initial_parcels(scene: &Scene) -> Parcels {
    let grid = grid(scene);
    let geo = Geometry::new(&grid, &scene.boundaries, &scene.solids);
    let mut parcels = Parcels::default();
    cpfd::solver::init::fill_parcels(scene, &grid, &geo, &mut parcels);
    parcels
}

/// Profile slabs: the cell layers along `axis`, over the cross-section `area`.
pub fn profile_spec(scene: &Scene, axis: usize, area: f64) -> ProfileSpec {
    let g = &scene.grid;
    ProfileSpec {
        axis,
        lo: g.origin[axis],
        hi: g.origin[axis] + g.size[axis],
        bins: g.cells[axis],
        area,
    }
}

/// Cross-section of the domain normal to `axis` [m²].
pub fn cross_section(scene: &Scene, axis: usize) -> f64 {
    let s = scene.grid.size;
    (0..3).filter(|&a| a != axis).map(|a| s[a]).product()
}

/// Axis names for messages and patch names.
pub const AXES: [char; 3] = ['x', 'y', 'z'];

/// The output interval the exports use: the case's (or the override), made
/// to divide the end time so that the end time is an output time.
pub fn write_interval(scene: &Scene, end: f64, over: Option<f64>) -> f64 {
    let wi = over.or(scene.output.interval).unwrap_or(end).min(end);
    let n = (end / wi * (1.0 - 1e-9)).ceil().max(1.0);
    end / n
}
