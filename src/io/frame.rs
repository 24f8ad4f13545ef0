//! The plain-data view of one output instant that the solver hands to the
//! writers. Writers only read it; nothing here owns simulation state.
//!
//! Conventions:
//! * the grid is uniform Cartesian: `cells = [nx, ny, nz]`, lower corner
//!   `origin`, cell size `spacing` (all SI, metres);
//! * cell `(i, j, k)` has flat index `i + nx * (j + ny * k)` (x fastest);
//! * a field with `components > 1` is interleaved: `xyzxyz…`, so
//!   `data.len() == n * components` with `n` the number of cells or parcels.

use std::collections::HashSet;

/// The values of one field, borrowed from the solver.
#[derive(Debug, Clone, Copy)]
pub enum FieldData<'a> {
    F64(&'a [f64]),
    U32(&'a [u32]),
    U64(&'a [u64]),
}

impl FieldData<'_> {
    /// Number of scalar values (`n * components`).
    pub fn len(&self) -> usize {
        match self {
            FieldData::F64(d) => d.len(),
            FieldData::U32(d) => d.len(),
            FieldData::U64(d) => d.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One named field (per cell or per parcel).
#[derive(Debug, Clone, Copy)]
pub struct Field<'a> {
    /// Array name as it appears in the output files.
    pub name: &'a str,
    /// SI unit, e.g. `"m/s"`; `"1"` or `""` for dimensionless.
    pub unit: &'a str,
    /// Values per cell/parcel (1 scalar, 3 vector, …).
    pub components: usize,
    /// `n * components` values, interleaved.
    pub data: FieldData<'a>,
}

/// Everything written at one output time.
#[derive(Debug, Clone)]
pub struct Frame<'a> {
    /// Simulation time [s].
    pub time: f64,
    /// Time step counter.
    pub step: u64,
    pub case_name: &'a str,
    pub solver_version: &'a str,
    /// Lower corner of the grid [m].
    pub origin: [f64; 3],
    /// Cell size [m].
    pub spacing: [f64; 3],
    /// Number of cells along x, y, z.
    pub cells: [usize; 3],
    /// Per-cell fields (flat index `i + nx * (j + ny * k)`).
    pub cell_data: Vec<Field<'a>>,
    /// Parcel centre positions [m].
    pub parcel_positions: &'a [[f64; 3]],
    /// Per-parcel fields, in the order of `parcel_positions`.
    pub parcel_data: Vec<Field<'a>>,
}

impl Frame<'_> {
    /// Number of grid cells `nx * ny * nz`.
    pub fn n_cells(&self) -> usize {
        self.cells[0] * self.cells[1] * self.cells[2]
    }

    /// Number of parcels.
    pub fn n_parcels(&self) -> usize {
        self.parcel_positions.len()
    }

    /// Checks the invariants every writer relies on: a non-empty grid with
    /// finite positive spacing, field lengths `n * components`, at least one
    /// component, non-empty names unique within cell and within parcel data.
    /// Returns a description of the first violation.
    pub fn validate(&self) -> Result<(), String> {
        if self.cells.contains(&0) {
            return Err(format!(
                "grid has zero cells along an axis: {:?}",
                self.cells
            ));
        }
        if self.spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(format!(
                "grid spacing must be finite and > 0: {:?}",
                self.spacing
            ));
        }
        if self.origin.iter().any(|o| !o.is_finite()) {
            return Err(format!("grid origin must be finite: {:?}", self.origin));
        }
        check_fields("cell", &self.cell_data, self.n_cells())?;
        check_fields("parcel", &self.parcel_data, self.n_parcels())
    }
}

fn check_fields(kind: &str, fields: &[Field<'_>], n: usize) -> Result<(), String> {
    let mut names = HashSet::with_capacity(fields.len());
    for f in fields {
        if f.name.is_empty() {
            return Err(format!("{kind} field with an empty name"));
        }
        if !names.insert(f.name) {
            return Err(format!("duplicate {kind} field name {:?}", f.name));
        }
        if f.components == 0 {
            return Err(format!("{kind} field {:?} has 0 components", f.name));
        }
        let expected = n.checked_mul(f.components);
        if expected != Some(f.data.len()) {
            return Err(format!(
                "{kind} field {:?}: {} values, expected {n} × {} components",
                f.name,
                f.data.len(),
                f.components
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame<'a>(cell: &'a [f64], pos: &'a [[f64; 3]], vel: &'a [f64]) -> Frame<'a> {
        Frame {
            time: 0.0,
            step: 0,
            case_name: "t",
            solver_version: "0",
            origin: [0.0; 3],
            spacing: [1.0; 3],
            cells: [2, 1, 1],
            cell_data: vec![Field {
                name: "p",
                unit: "Pa",
                components: 1,
                data: FieldData::F64(cell),
            }],
            parcel_positions: pos,
            parcel_data: vec![Field {
                name: "v",
                unit: "m/s",
                components: 3,
                data: FieldData::F64(vel),
            }],
        }
    }

    #[test]
    fn validate_accepts_consistent_and_rejects_bad_lengths() {
        let pos = [[0.5; 3]];
        assert!(frame(&[1.0, 2.0], &pos, &[0.0; 3]).validate().is_ok());
        assert!(frame(&[1.0], &pos, &[0.0; 3]).validate().is_err());
        assert!(frame(&[1.0, 2.0], &pos, &[0.0; 2]).validate().is_err());
        let mut f = frame(&[1.0, 2.0], &pos, &[0.0; 3]);
        f.cells = [0, 1, 1];
        assert!(f.validate().is_err());
        let mut f = frame(&[1.0, 2.0], &[], &[]);
        assert!(f.validate().is_ok());
        f.cell_data.push(f.cell_data[0]);
        assert!(f.validate().is_err());
    }
}
