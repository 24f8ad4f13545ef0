//! Checkpoint state of the walls (see [`crate::state`]): which gates are
//! still present, and the open fractions and clearances as they are now.
//! The fractions are stored rather than recomputed because
//! [`Geometry::update`] refreshes only the cells around a removed gate (the
//! clearances elsewhere stay valid lower bounds, not the values a fresh
//! computation would give), and the run must continue on the same numbers.

use super::Geometry;
use crate::state::{StateError, StateReader, StateResult, StateWriter};

impl Geometry {
    pub fn save_state(&self, w: &mut StateWriter) -> std::io::Result<()> {
        // Destructured so that a new field cannot be forgotten here; the
        // rest is compiled from the scene.
        let Geometry {
            lo: _,
            hi: _,
            parcel_wall: _,
            periodic: _,
            solids: _,
            bodies,
            cell_open,
            face_open,
            wall_clearance,
            n: _,
            h: _,
            skin: _,
            min_step: _,
        } = self;
        w.tag("GEOMETRY")?;
        let present: Vec<bool> = bodies.iter().map(|b| b.present).collect();
        w.bools(&present)?;
        w.f64s(cell_open)?;
        w.f64s3(face_open)?;
        w.f64s(wall_clearance)
    }

    /// Reads what [`Geometry::save_state`] wrote into the geometry of the same scene.
    pub fn restore_state(&mut self, r: &mut StateReader) -> StateResult<()> {
        r.tag("GEOMETRY")?;
        let mut present = Vec::new();
        r.bools(&mut present, Some(self.bodies.len()), "solids")?;
        for (b, p) in self.bodies.iter_mut().zip(present) {
            if p && !b.present {
                return Err(StateError::Mismatch(
                    "a solid removed at the start is present in the stored state".into(),
                ));
            }
            b.present = p;
        }
        r.f64s_same(&mut self.cell_open, "cell open fractions")?;
        r.f64s3_same(&mut self.face_open, "face open fractions")?;
        r.f64s_same(&mut self.wall_clearance, "wall clearances")
    }
}
