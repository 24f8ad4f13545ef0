//! Numerical parcels: one array per quantity (structure of arrays).

pub mod mapping;
pub mod sampling;
mod state;

use crate::scene::Vec3;

/// The parcel store. Every `Vec` has one entry per parcel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Parcels {
    /// Position [m].
    pub pos: Vec<Vec3>,
    /// Velocity [m/s].
    pub vel: Vec<Vec3>,
    /// Diameter of the real particles [m].
    pub diameter: Vec<f64>,
    /// Real particles per parcel [-] (may be fractional).
    pub np: Vec<f64>,
    /// Species index.
    pub species: Vec<u32>,
    /// Unique, stable identifier.
    pub id: Vec<u64>,
    /// User tag from the fill (e.g. an initial layer number).
    pub tag: Vec<u32>,
}

impl Parcels {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    /// Volume of one real particle of parcel `p` [m³].
    #[inline]
    pub fn particle_volume(&self, p: usize) -> f64 {
        let d = self.diameter[p];
        std::f64::consts::PI / 6.0 * d * d * d
    }
    /// Solids volume carried by parcel `p` [m³].
    #[inline]
    pub fn solids_volume(&self, p: usize) -> f64 {
        self.np[p] * self.particle_volume(p)
    }
    pub fn push(
        &mut self,
        pos: Vec3,
        vel: Vec3,
        diameter: f64,
        np: f64,
        species: u32,
        id: u64,
        tag: u32,
    ) {
        self.pos.push(pos);
        self.vel.push(vel);
        self.diameter.push(diameter);
        self.np.push(np);
        self.species.push(species);
        self.id.push(id);
        self.tag.push(tag);
    }
    /// Removes parcel `p` by moving the last one into its place.
    pub fn swap_remove(&mut self, p: usize) {
        self.pos.swap_remove(p);
        self.vel.swap_remove(p);
        self.diameter.swap_remove(p);
        self.np.swap_remove(p);
        self.species.swap_remove(p);
        self.id.swap_remove(p);
        self.tag.swap_remove(p);
    }
    /// Bytes of storage per parcel held by this store.
    pub const BYTES_PER_PARCEL: usize = 24 + 24 + 8 + 8 + 4 + 8 + 4;
}
