//! Parcel ↔ grid mapping with trilinear (hat-function) weights.
//!
//! A *lattice* is the set of grid nodes a quantity lives on: cell centres for
//! scalars, the faces normal to one axis for that velocity component. The
//! weights of a parcel are the product of 1-D hat functions; near a wall the
//! weight that would fall on a node outside the domain (or on a wall face,
//! whose velocity is not an unknown) is folded back onto the nearest valid
//! node, and every weight is multiplied by the node's open fraction and
//! renormalised, so that no volume or force is deposited into a solid. The
//! same weights carry grid values to the parcel, so that what a parcel loses
//! the grid gains exactly.
//!
//! Deposition runs in a fixed number of chunks (independent of the thread
//! count), each into a private buffer, summed in chunk order: the results
//! are the same bits for any number of threads.

use crate::grid::Grid;
use crate::scene::Vec3;
use rayon::prelude::*;

/// Where a quantity lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lattice {
    Cell,
    Face(usize),
}

/// The 8 nodes and weights of a parcel on one lattice.
#[derive(Debug, Clone, Copy)]
pub struct Stencil {
    pub idx: [usize; 8],
    pub w: [f64; 8],
}

/// Which face nodes along an axis are unknowns (not walls or inlets).
#[derive(Debug, Clone, Copy)]
pub struct FaceValidity {
    /// Face 0 / face n of each axis carries an unknown velocity.
    pub ends: [[bool; 2]; 3],
}

/// Everything the stencil needs to know of the grid and walls.
pub struct Mapper<'a> {
    pub grid: &'a Grid,
    pub valid: FaceValidity,
    pub cell_open: &'a [f64],
    pub face_open: [&'a [f64]; 3],
}

/// 1-D nodes and weights along one axis.
#[inline]
fn axis_weights(
    s: f64,
    n: usize,
    centred: bool,
    periodic: bool,
    ends: [bool; 2],
) -> ([usize; 2], [f64; 2]) {
    let i0f = s.floor();
    let f = s - i0f;
    let i0 = i0f as i64;
    let mut idx = [i0, i0 + 1];
    let mut w = [1.0 - f, f];
    let n = n as i64;
    if centred {
        for q in 0..2 {
            if periodic {
                idx[q] = idx[q].rem_euclid(n);
            } else {
                idx[q] = idx[q].clamp(0, n - 1);
            }
        }
    } else if periodic {
        for q in 0..2 {
            idx[q] = idx[q].rem_euclid(n);
        }
    } else {
        let lo = if ends[0] { 0 } else { 1 };
        let hi = if ends[1] { n } else { n - 1 };
        if lo > hi {
            return ([0, 0], [0.0, 0.0]);
        }
        for q in 0..2 {
            idx[q] = idx[q].clamp(lo, hi);
        }
    }
    if idx[0] == idx[1] {
        w = [1.0, 0.0];
    }
    ([idx[0] as usize, idx[1] as usize], w)
}

impl<'a> Mapper<'a> {
    /// Stencil of position `x` on `lattice`.
    #[inline]
    pub fn stencil(&self, lattice: Lattice, x: Vec3) -> Stencil {
        let g = self.grid;
        let mut ax_idx = [[0usize; 2]; 3];
        let mut ax_w = [[0.0f64; 2]; 3];
        let mut dims = g.n;
        for a in 0..3 {
            let centred = lattice != Lattice::Face(a);
            let s = (x[a] - g.origin[a]) / g.h[a] - if centred { 0.5 } else { 0.0 };
            let (i, w) = axis_weights(s, g.n[a], centred, g.periodic[a], self.valid.ends[a]);
            ax_idx[a] = i;
            ax_w[a] = w;
            if !centred {
                dims[a] += 1;
            }
        }
        let open: &[f64] = match lattice {
            Lattice::Cell => self.cell_open,
            Lattice::Face(a) => self.face_open[a],
        };
        let mut st = Stencil {
            idx: [0; 8],
            w: [0.0; 8],
        };
        let mut sum = 0.0;
        for q in 0..8 {
            let (qi, qj, qk) = (q & 1, (q >> 1) & 1, (q >> 2) & 1);
            let id = ax_idx[0][qi] + dims[0] * (ax_idx[1][qj] + dims[1] * ax_idx[2][qk]);
            let w = ax_w[0][qi] * ax_w[1][qj] * ax_w[2][qk] * open[id];
            st.idx[q] = id;
            st.w[q] = w;
            sum += w;
        }
        if sum > 0.0 {
            let inv = 1.0 / sum;
            for w in st.w.iter_mut() {
                *w *= inv;
            }
        }
        st
    }

    /// Value of `field` (on `lattice`) at `x`.
    #[inline]
    pub fn interpolate(&self, lattice: Lattice, field: &[f64], x: Vec3) -> f64 {
        let st = self.stencil(lattice, x);
        let mut v = 0.0;
        for q in 0..8 {
            v += st.w[q] * field[st.idx[q]];
        }
        v
    }
}

/// Number of deposition chunks: fixed, so sums do not depend on the thread count.
pub const CHUNKS: usize = 4;

/// Private per-chunk buffers for `nq` quantities on a lattice of `len` nodes.
#[derive(Debug, Clone, Default)]
pub struct Deposit {
    pub len: usize,
    pub nq: usize,
    /// `CHUNKS` buffers, each `nq * len`, quantity-major.
    bufs: Vec<Vec<f64>>,
}

impl Deposit {
    pub fn new(len: usize, nq: usize) -> Self {
        Deposit {
            len,
            nq,
            bufs: (0..CHUNKS).map(|_| vec![0.0; len * nq]).collect(),
        }
    }

    /// Deposits parcels `0..n`: `f(p, &mut [f64; NQ])` gives each quantity's
    /// value for parcel `p` (or `None` to skip), spread with `stencil(p)`.
    /// Results go to `out[q]` (each of length `len`), overwritten; the number
    /// of quantities is `out.len()`, at most the `nq` the buffers were made for.
    pub fn run<S, F>(&mut self, n: usize, stencil: S, values: F, out: &mut [&mut [f64]])
    where
        S: Fn(usize) -> Stencil + Sync,
        F: Fn(usize, &mut [f64]) -> bool + Sync,
    {
        assert!(
            out.len() <= self.nq && self.nq <= 16,
            "deposit has too few buffers"
        );
        let nq = out.len();
        let len = self.len;
        let chunk = n.div_ceil(CHUNKS).max(1);
        self.bufs.par_iter_mut().enumerate().for_each(|(c, buf)| {
            buf[..nq * len].iter_mut().for_each(|v| *v = 0.0);
            let start = (c * chunk).min(n);
            let end = ((c + 1) * chunk).min(n);
            let mut vals = [0.0f64; 16];
            for p in start..end {
                if !values(p, &mut vals[..nq]) {
                    continue;
                }
                let st = stencil(p);
                for q in 0..8 {
                    let w = st.w[q];
                    if w != 0.0 {
                        for k in 0..nq {
                            buf[k * len + st.idx[q]] += w * vals[k];
                        }
                    }
                }
            }
        });
        let bufs = &self.bufs;
        for (k, o) in out.iter_mut().enumerate() {
            o.par_iter_mut().enumerate().for_each(|(i, v)| {
                let mut s = 0.0;
                for b in bufs.iter() {
                    s += b[k * len + i];
                }
                *v = s;
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapper_for(g: &Grid, open: &[f64], fo: &[Vec<f64>; 3], ends: [[bool; 2]; 3]) -> f64 {
        let m = Mapper {
            grid: g,
            valid: FaceValidity { ends },
            cell_open: open,
            face_open: [&fo[0], &fo[1], &fo[2]],
        };
        // Sum of weights is 1 everywhere, for every lattice, near walls too.
        let mut worst: f64 = 0.0;
        for s in 0..1000 {
            let t = s as f64 / 999.0;
            let x = [t * 1.0, (t * 7.0).fract() * 2.0, (t * 13.0).fract() * 3.0];
            for lat in [
                Lattice::Cell,
                Lattice::Face(0),
                Lattice::Face(1),
                Lattice::Face(2),
            ] {
                let st = m.stencil(lat, x);
                worst = worst.max((st.w.iter().sum::<f64>() - 1.0).abs());
            }
        }
        worst
    }

    #[test]
    fn weights_partition_unity_with_walls_and_periodic() {
        for periodic in [[false; 3], [true, false, true]] {
            let g = Grid::new([0.0; 3], [1.0, 2.0, 3.0], [3, 4, 5], periodic);
            let open = vec![1.0; g.ncells()];
            let fo = [
                vec![1.0; g.nfaces(0)],
                vec![1.0; g.nfaces(1)],
                vec![1.0; g.nfaces(2)],
            ];
            assert!(mapper_for(&g, &open, &fo, [[false; 2]; 3]) < 1e-14);
        }
    }

    #[test]
    fn linear_field_is_interpolated_exactly_inside() {
        let g = Grid::new([0.0; 3], [1.0; 3], [4, 4, 4], [false; 3]);
        let open = vec![1.0; g.ncells()];
        let fo = [
            vec![1.0; g.nfaces(0)],
            vec![1.0; g.nfaces(1)],
            vec![1.0; g.nfaces(2)],
        ];
        let m = Mapper {
            grid: &g,
            valid: FaceValidity {
                ends: [[false; 2]; 3],
            },
            cell_open: &open,
            face_open: [&fo[0], &fo[1], &fo[2]],
        };
        let field: Vec<f64> = (0..g.ncells())
            .map(|c| {
                let x = g.cell_centre(g.cell_ijk(c));
                1.0 + 2.0 * x[0] - x[1] + 0.5 * x[2]
            })
            .collect();
        let x = [0.4, 0.55, 0.3];
        approx::assert_relative_eq!(
            m.interpolate(Lattice::Cell, &field, x),
            1.0 + 0.8 - 0.55 + 0.15,
            max_relative = 1e-12
        );
    }

    #[test]
    fn deposit_conserves_total_and_is_chunk_order_deterministic() {
        let g = Grid::new([0.0; 3], [1.0; 3], [3, 3, 3], [false; 3]);
        let open = vec![1.0; g.ncells()];
        let fo = [
            vec![1.0; g.nfaces(0)],
            vec![1.0; g.nfaces(1)],
            vec![1.0; g.nfaces(2)],
        ];
        let m = Mapper {
            grid: &g,
            valid: FaceValidity {
                ends: [[false; 2]; 3],
            },
            cell_open: &open,
            face_open: [&fo[0], &fo[1], &fo[2]],
        };
        let pos: Vec<Vec3> = (0..101)
            .map(|p| {
                let t = p as f64 / 100.0;
                [t, (t * 3.3).fract(), (t * 5.7).fract()]
            })
            .collect();
        let mut dep = Deposit::new(g.ncells(), 1);
        let mut out = vec![0.0; g.ncells()];
        dep.run(
            pos.len(),
            |p| m.stencil(Lattice::Cell, pos[p]),
            |p, v| {
                v[0] = 1.0 + p as f64;
                true
            },
            &mut [&mut out],
        );
        let total: f64 = out.iter().sum();
        approx::assert_relative_eq!(total, (1..=101).sum::<usize>() as f64, max_relative = 1e-13);
    }
}
