//! Checkpoint state of the parcel store (see [`crate::state`]).

use super::Parcels;
use crate::state::{StateReader, StateResult, StateWriter};

impl Parcels {
    /// Writes every per-parcel array.
    pub fn save_state(&self, w: &mut StateWriter) -> std::io::Result<()> {
        // Destructured so that a new per-parcel array cannot be forgotten here.
        let Parcels {
            pos,
            vel,
            diameter,
            np,
            species,
            id,
            tag,
        } = self;
        w.tag("PARCELS")?;
        w.vec3s(pos)?;
        w.vec3s(vel)?;
        w.f64s(diameter)?;
        w.f64s(np)?;
        w.u32s(species)?;
        w.u64s(id)?;
        w.u32s(tag)
    }

    /// Replaces the parcels by the saved ones.
    pub fn restore_state(&mut self, r: &mut StateReader) -> StateResult<()> {
        r.tag("PARCELS")?;
        let mut p = Parcels::default();
        r.vec3s(&mut p.pos, None, "parcel positions")?;
        let n = Some(p.pos.len());
        r.vec3s(&mut p.vel, n, "parcel velocities")?;
        r.f64s(&mut p.diameter, n, "parcel diameters")?;
        r.f64s(&mut p.np, n, "particles per parcel")?;
        r.u32s(&mut p.species, n, "parcel species")?;
        r.u64s(&mut p.id, n, "parcel ids")?;
        r.u32s(&mut p.tag, n, "parcel tags")?;
        *self = p;
        Ok(())
    }
}
