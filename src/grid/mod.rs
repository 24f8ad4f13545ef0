//! The staggered (MAC) Cartesian grid.
//!
//! Cells are numbered `(i, j, k)` with flat index `i + nx (j + ny k)`.
//! Scalars (θp, θf, p, τp) live at cell centres. The velocity component along
//! axis `a` lives on the faces normal to `a`: face `i` along x is the low
//! face of cell `i`, so there are `nx + 1` x-faces per row.
//!
//! ```text
//!   x-faces:  0     1     2          nx
//!             |  c0 |  c1 |  ...  |
//!   centres:     0.5   1.5          (in units of Δx from the origin)
//! ```
//!
//! On a periodic axis face `n` is the same face as face `0`; storage keeps
//! both and the solver keeps them equal.

use crate::scene::Vec3;

/// Uniform Cartesian grid of the box domain.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub n: [usize; 3],
    pub h: Vec3,
    pub origin: Vec3,
    pub periodic: [bool; 3],
}

impl Grid {
    pub fn new(origin: Vec3, size: Vec3, n: [usize; 3], periodic: [bool; 3]) -> Self {
        let h = [
            size[0] / n[0] as f64,
            size[1] / n[1] as f64,
            size[2] / n[2] as f64,
        ];
        Grid {
            n,
            h,
            origin,
            periodic,
        }
    }
    #[inline]
    pub fn ncells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }
    #[inline]
    pub fn cell_volume(&self) -> f64 {
        self.h[0] * self.h[1] * self.h[2]
    }
    #[inline]
    pub fn cell(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.n[0] * (j + self.n[1] * k)
    }
    /// Index triple of a flat cell index.
    #[inline]
    pub fn cell_ijk(&self, c: usize) -> [usize; 3] {
        let i = c % self.n[0];
        let r = c / self.n[0];
        [i, r % self.n[1], r / self.n[1]]
    }
    /// Number of faces normal to `axis` along each direction.
    #[inline]
    pub fn face_dims(&self, axis: usize) -> [usize; 3] {
        let mut d = self.n;
        d[axis] += 1;
        d
    }
    #[inline]
    pub fn nfaces(&self, axis: usize) -> usize {
        let d = self.face_dims(axis);
        d[0] * d[1] * d[2]
    }
    /// Flat index of face `(i, j, k)` normal to `axis` (index `axis` runs to n).
    #[inline]
    pub fn face(&self, axis: usize, i: usize, j: usize, k: usize) -> usize {
        let d = self.face_dims(axis);
        i + d[0] * (j + d[1] * k)
    }
    #[inline]
    pub fn face_ijk(&self, axis: usize, f: usize) -> [usize; 3] {
        let d = self.face_dims(axis);
        let i = f % d[0];
        let r = f / d[0];
        [i, r % d[1], r / d[1]]
    }
    /// Centre of cell `(i, j, k)`.
    #[inline]
    pub fn cell_centre(&self, ijk: [usize; 3]) -> Vec3 {
        [
            self.origin[0] + (ijk[0] as f64 + 0.5) * self.h[0],
            self.origin[1] + (ijk[1] as f64 + 0.5) * self.h[1],
            self.origin[2] + (ijk[2] as f64 + 0.5) * self.h[2],
        ]
    }
    /// Centre of the face `ijk` normal to `axis`.
    #[inline]
    pub fn face_centre(&self, axis: usize, ijk: [usize; 3]) -> Vec3 {
        let mut x = self.cell_centre(ijk);
        x[axis] -= 0.5 * self.h[axis];
        x
    }
    /// Upper corner of the domain.
    pub fn max_corner(&self) -> Vec3 {
        [
            self.origin[0] + self.n[0] as f64 * self.h[0],
            self.origin[1] + self.n[1] as f64 * self.h[1],
            self.origin[2] + self.n[2] as f64 * self.h[2],
        ]
    }
    /// Smallest cell spacing.
    pub fn min_spacing(&self) -> f64 {
        self.h[0].min(self.h[1]).min(self.h[2])
    }
    /// Cell index containing `x`, clamped into the grid.
    #[inline]
    pub fn locate(&self, x: Vec3) -> [usize; 3] {
        let mut r = [0usize; 3];
        for a in 0..3 {
            let s = ((x[a] - self.origin[a]) / self.h[a]).floor();
            r[a] = (s.max(0.0) as usize).min(self.n[a] - 1);
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_round_trip() {
        let g = Grid::new([0.0; 3], [1.0, 2.0, 3.0], [3, 4, 5], [false; 3]);
        for c in 0..g.ncells() {
            let [i, j, k] = g.cell_ijk(c);
            assert_eq!(g.cell(i, j, k), c);
        }
        for a in 0..3 {
            for f in 0..g.nfaces(a) {
                let [i, j, k] = g.face_ijk(a, f);
                assert_eq!(g.face(a, i, j, k), f);
            }
        }
        assert_eq!(g.nfaces(0), 4 * 4 * 5);
    }
}
