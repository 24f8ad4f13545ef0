//! Gates: solids that are removed at a given time (`remove_at` in the case),
//! e.g. the plug that opens a hopper orifice or the shim pulled out of a
//! U-tube.

use super::fractions::Fractions;
use super::sdf::Aabb;
use super::Geometry;
use crate::grid::Grid;

impl Geometry {
    /// Removes every body whose `remove_at` ≤ `t` [s] and, if any was
    /// removed, recomputes [`cell_open`](Geometry::cell_open),
    /// [`face_open`](Geometry::face_open) and
    /// [`wall_clearance`](Geometry::wall_clearance) where they change (the
    /// cells around the removed bodies). Returns whether anything changed.
    /// Cheap when nothing does (a loop over the bodies), so the solver calls
    /// it once per step, with the time at the start of the step.
    ///
    /// Removal only ever *opens* space: no parcel can find itself inside a
    /// solid because of it.
    ///
    /// # What the solver must do when this returns `true`
    ///
    /// The open fractions changed under its fields. Before the next fluid
    /// solve it must:
    /// 1. rebuild anything cached from `cell_open` / `face_open` (pressure
    ///    matrix coefficients, preconditioner, face validity of the mapping);
    /// 2. give the newly opened cells and faces sensible fluid values: fluid
    ///    velocity 0 on faces that were closed, the pressure of an open
    ///    neighbour as initial guess, θf = 1 (no parcels there yet);
    /// 3. re-map the parcels to the grid (θp, θf depend on the open volume)
    ///    and then reset the lagged ∂θf/∂t state (`theta_f_old` ← `theta_f`,
    ///    `theta_ff_old` ← `theta_ff`): the sudden change of open volume is not
    ///    a fluid source, and without the reset it would appear as one;
    /// 4. recompute Δt limits that depend on the open fractions, if any.
    ///
    /// Parcels need nothing: [`Geometry::move_parcel`] reads the new state.
    pub fn update(&mut self, grid: &Grid, t: f64) -> bool {
        let mut removed: Vec<Option<Aabb>> = Vec::new();
        for (b, s) in self.bodies.iter_mut().zip(&self.solids) {
            if b.present && s.remove_at.is_some_and(|r| t >= r) {
                b.present = false;
                removed.push(b.bounds);
            }
        }
        if removed.is_empty() {
            return false;
        }
        if !self.any_present() {
            self.refresh(grid);
            return true;
        }
        // Removal only opens space: open fractions change only inside the
        // removed bodies, and the clearances elsewhere, which can only have
        // grown, remain valid lower bounds. So only the cells and faces
        // touching the removed bodies' boxes (grown by two cells, to refresh
        // the clearances next to them too) are recomputed; an unbounded body
        // means all of them.
        let region = removed
            .iter()
            .try_fold(None::<Aabb>, |acc, b| {
                let b = (*b)?;
                Some(Some(match acc {
                    None => b,
                    Some(a) => (
                        [0, 1, 2].map(|k| a.0[k].min(b.0[k])),
                        [0, 1, 2].map(|k| a.1[k].max(b.1[k])),
                    ),
                }))
            })
            .flatten()
            .map(|(lo, hi)| {
                let m = 2.0 * grid.h[0].max(grid.h[1]).max(grid.h[2]);
                ([0, 1, 2].map(|k| lo[k] - m), [0, 1, 2].map(|k| hi[k] + m))
            });
        let mut fr = Fractions {
            cell_open: std::mem::take(&mut self.cell_open),
            face_open: std::mem::take(&mut self.face_open),
            clearance: std::mem::take(&mut self.wall_clearance),
        };
        fr.recompute(grid, &|x| self.solid_distance(x), region.as_ref());
        self.cell_open = fr.cell_open;
        self.face_open = fr.face_open;
        self.wall_clearance = fr.clearance;
        true
    }

    /// The earliest removal time still to come [s], if any (lets a solver
    /// shorten a step so that the gate opens exactly on time).
    pub fn next_removal(&self) -> Option<f64> {
        self.bodies
            .iter()
            .zip(&self.solids)
            .filter(|(b, _)| b.present)
            .filter_map(|(_, s)| s.remove_at)
            .min_by(f64::total_cmp)
    }
}
