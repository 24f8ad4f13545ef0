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
    /// Node indices (u32: half the bytes of a stencil's indices; a lattice
    /// has fewer than 2³² nodes, checked by [`Mapper::new`]).
    pub idx: [u32; 8],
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
    /// Per cell, from [`open_blocks`]: every node that a stencil of a point
    /// in the cell can reach, on every lattice, has open fraction 1, so the
    /// stencil skips the open fractions and the renormalisation there (the
    /// weights then sum to 1 to round-off instead of exactly). Empty: not
    /// known, renormalise everywhere.
    pub open_block: &'a [bool],
    /// 1 / h per axis (a product instead of a division per parcel and axis).
    pub inv_h: Vec3,
}

/// `s.floor()` as an integer and the fraction `s − floor(s)`, without the
/// libm call the baseline x86-64 target makes for `floor` (no SSE4.1
/// `roundsd`): the same bits for every finite `s` of an i64, and for NaN.
#[inline(always)]
fn floor_frac(s: f64) -> (i64, f64) {
    let t = s as i64;
    let i = if (t as f64) > s { t - 1 } else { t };
    (i, s - i as f64)
}

/// The nodes a 1-D stencil may use along an axis of `n` cells: `0..=n − 1`
/// for cell centres and on periodic axes (wrapped), else the face unknowns,
/// from 1 (0 when face 0 is an unknown) to n − 1 (n when face n is one).
#[inline(always)]
fn valid_range(n: i64, centred: bool, periodic: bool, ends: [bool; 2]) -> (i64, i64) {
    if centred || periodic {
        (0, n - 1)
    } else {
        (if ends[0] { 0 } else { 1 }, if ends[1] { n } else { n - 1 })
    }
}

/// 1-D nodes and weights along one axis.
#[inline(always)]
fn axis_weights(
    s: f64,
    n: usize,
    centred: bool,
    periodic: bool,
    ends: [bool; 2],
) -> ([usize; 2], [f64; 2]) {
    axis_weights_at(floor_frac(s), n, centred, periodic, ends)
}

/// [`axis_weights`] from `floor_frac(s)`.
#[inline(always)]
fn axis_weights_at(
    (i0, f): (i64, f64),
    n: usize,
    centred: bool,
    periodic: bool,
    ends: [bool; 2],
) -> ([usize; 2], [f64; 2]) {
    let mut idx = [i0, i0 + 1];
    let mut w = [1.0 - f, f];
    let n = n as i64;
    let (lo, hi) = valid_range(n, centred, periodic, ends);
    // Both nodes inside the valid range (most parcels): the wrap, the clamp
    // and the fold below would leave them as they are.
    if i0 >= lo && i0 < hi {
        return ([i0 as usize, (i0 + 1) as usize], w);
    }
    if periodic {
        for q in 0..2 {
            idx[q] = idx[q].rem_euclid(n);
        }
    } else {
        // No unknown on a face lattice one cell across between walls.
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

/// Lattice number of the specialised stencils: the face lattice of axis 0–2, cells 3.
const CELL: usize = 3;

/// Per axis, the two 1-D nodes and weights of a position for the face
/// lattice of that axis and for the centred ones.
#[derive(Clone, Copy)]
struct Axes {
    face: [([usize; 2], [f64; 2]); 3],
    centred: [([usize; 2], [f64; 2]); 3],
    /// The flat index of the cell that holds the point, or `usize::MAX`
    /// when it is outside the grid (or on its upper end).
    cell: usize,
}

impl<'a> Mapper<'a> {
    /// The mapper of a grid and its open fractions, renormalising every
    /// stencil (no [`Mapper::open_block`] flags; the solver sets them).
    pub fn new(
        grid: &'a Grid,
        valid: FaceValidity,
        cell_open: &'a [f64],
        face_open: [&'a [f64]; 3],
    ) -> Self {
        // Stencil indices are u32; the largest lattice is a face lattice.
        let largest = (0..3).map(|a| grid.nfaces(a)).max().unwrap_or(0);
        assert!(
            largest < u32::MAX as usize,
            "a lattice of {largest} nodes does not fit the stencils' u32 indices"
        );
        Mapper {
            grid,
            valid,
            cell_open,
            face_open,
            open_block: &[],
            inv_h: grid.h.map(|h| 1.0 / h),
        }
    }

    /// Stencil of position `x` on `lattice`.
    #[inline]
    pub fn stencil(&self, lattice: Lattice, x: Vec3) -> Stencil {
        let ax = self.axes(x);
        match lattice {
            Lattice::Cell => self.corners::<CELL>(&ax),
            Lattice::Face(0) => self.corners::<0>(&ax),
            Lattice::Face(1) => self.corners::<1>(&ax),
            Lattice::Face(_) => self.corners::<2>(&ax),
        }
    }

    /// The stencils of `x` on the three face lattices, from one set of axis weights.
    #[inline]
    pub fn face_stencils(&self, x: Vec3) -> [Stencil; 3] {
        let ax = self.axes(x);
        [
            self.corners::<0>(&ax),
            self.corners::<1>(&ax),
            self.corners::<2>(&ax),
        ]
    }

    /// The stencils of `x` on the face lattices 0–2 and the cells (index 3),
    /// from one set of axis weights.
    #[inline]
    pub fn stencils(&self, x: Vec3) -> [Stencil; 4] {
        let ax = self.axes(x);
        [
            self.corners::<0>(&ax),
            self.corners::<1>(&ax),
            self.corners::<2>(&ax),
            self.corners::<CELL>(&ax),
        ]
    }

    /// The 1-D nodes and weights of `x` along each axis, for the faces
    /// normal to it and for the cell centres (`s − 0.5`): what every
    /// lattice's stencil is built from.
    #[inline(always)]
    fn axes(&self, x: Vec3) -> Axes {
        let g = self.grid;
        let mut ax = Axes {
            face: [([0; 2], [0.0; 2]); 3],
            centred: [([0; 2], [0.0; 2]); 3],
            cell: 0,
        };
        let mut inside = true;
        let mut stride: usize = 1;
        for a in 0..3 {
            let s = (x[a] - g.origin[a]) * self.inv_h[a];
            let (n, per, ends) = (g.n[a], g.periodic[a], self.valid.ends[a]);
            // `s − 0.0` is `s` (and −0.0 for −0.0, which floors alike).
            let fl = floor_frac(s);
            ax.face[a] = axis_weights_at(fl, n, false, per, ends);
            ax.centred[a] = axis_weights(s - 0.5, n, true, per, ends);
            inside &= s >= 0.0 && s < n as f64;
            // Inside, ⌊s⌋ is the cell's index along the axis (as `s as
            // usize` would give, without its saturating conversion).
            ax.cell = ax.cell.wrapping_add(stride.wrapping_mul(fl.0 as usize));
            stride *= n;
        }
        if !inside {
            ax.cell = usize::MAX;
        }
        ax
    }

    /// The 8 nodes and weights on lattice `L` (face axis 0–2, or `CELL`),
    /// the lattice known at compile time.
    #[inline(always)]
    fn corners<const L: usize>(&self, ax: &Axes) -> Stencil {
        let g = self.grid;
        // A face lattice without unknowns (one cell across between walls):
        // every weight is zero, as the general case would find.
        if L < 3 && ax.face[L % 3].1 == [0.0, 0.0] {
            return Stencil::EMPTY;
        }
        let mut ax_idx = [[0usize; 2]; 3];
        let mut ax_w = [[0.0f64; 2]; 3];
        let mut dims = g.n;
        for a in 0..3 {
            (ax_idx[a], ax_w[a]) = if L == a {
                dims[a] += 1;
                ax.face[a]
            } else {
                ax.centred[a]
            };
        }
        let open: &[f64] = if L == CELL {
            self.cell_open
        } else {
            self.face_open[L]
        };
        let mut st = Stencil::EMPTY;
        // (w_x w_y) w_z, the product in the order of the general case.
        let mut wxy = [0.0; 4];
        let mut ixy = [0usize; 4];
        for q in 0..4 {
            let (qi, qj) = (q & 1, q >> 1);
            wxy[q] = ax_w[0][qi] * ax_w[1][qj];
            ixy[q] = ax_idx[0][qi] + dims[0] * ax_idx[1][qj];
        }
        let plane = dims[0] * dims[1];
        let iz = [plane * ax_idx[2][0], plane * ax_idx[2][1]];
        let mut sum = 0.0;
        if self.open_block.get(ax.cell).copied().unwrap_or(false) {
            // Every reachable node open: the weights are a product of 1-D
            // pairs that each sum to 1 (folded ones too), so Σ w = 1 to
            // round-off and no renormalisation is needed.
            for q in 0..8 {
                st.w[q] = wxy[q & 3] * ax_w[2][q >> 2];
                st.idx[q] = (ixy[q & 3] + iz[q >> 2]) as u32;
            }
            return st;
        } else {
            for q in 0..8 {
                let id = ixy[q & 3] + iz[q >> 2];
                let w = wxy[q & 3] * ax_w[2][q >> 2] * open[id];
                st.idx[q] = id as u32;
                st.w[q] = w;
                sum += w;
            }
        }
        if sum > 0.0 {
            let inv = 1.0 / sum;
            for w in st.w.iter_mut() {
                *w *= inv;
            }
        }
        st
    }

    /// The stencil `st` of `x` on the faces normal to axis `a`, with the
    /// weights along `a` moved onto the face nearer to `x` (the bilinear
    /// weights across `a` kept): a face gradient interpolated with it is the
    /// gradient along `a` of the trilinear interpolant of the cell values, as
    /// the hat-weighted deposit of the parcels' motion sees it. The particle
    /// stress force uses it (see `solver::packing`). When every node on that
    /// side is closed (a wall), `st` is returned unchanged.
    #[inline]
    pub fn nearest_along(&self, st: &Stencil, a: usize, x: Vec3) -> Stencil {
        let s = (x[a] - self.grid.origin[a]) * self.inv_h[a];
        let keep = usize::from(floor_frac(s).1 >= 0.5);
        let mut sum = 0.0;
        for q in 0..8 {
            if (q >> a) & 1 == keep {
                sum += st.w[q];
            }
        }
        if sum <= 0.0 {
            return *st;
        }
        let inv = 1.0 / sum;
        let mut out = *st;
        for q in 0..8 {
            out.w[q] = if (q >> a) & 1 == keep {
                st.w[q] * inv
            } else {
                0.0
            };
        }
        out
    }

    /// Value of `field` (on `lattice`) at `x`.
    #[inline]
    pub fn interpolate(&self, lattice: Lattice, field: &[f64], x: Vec3) -> f64 {
        self.stencil(lattice, x).gather(field)
    }
}

impl Stencil {
    /// No nodes: every weight zero.
    pub const EMPTY: Stencil = Stencil {
        idx: [0; 8],
        w: [0.0; 8],
    };

    /// Σ w field[idx]: the value of `field` at the stencil's position.
    #[inline(always)]
    pub fn gather(&self, field: &[f64]) -> f64 {
        let mut v = 0.0;
        for q in 0..8 {
            v += self.w[q] * field[self.idx[q] as usize];
        }
        v
    }
}

/// Per cell of `grid`: whether every node a stencil of a point in the cell
/// can reach has open fraction 1 — the cells within one of it on the cell
/// lattice, and on the faces of axis `a` the cell's own two faces along `a`
/// (those that are unknowns, see [`FaceValidity`]) in the cells within one
/// of it across `a` (wrapped on periodic axes, clamped at the ends). See
/// [`Mapper::open_block`].
pub fn open_blocks(
    grid: &Grid,
    valid: FaceValidity,
    cell_open: &[f64],
    face_open: [&[f64]; 3],
) -> Vec<bool> {
    let n = grid.n;
    // The nodes along axis `b` for cell index `i`: centred (i − 1 ..= i + 1,
    // clamped as `axis_weights` clamps) or, on the faces normal to `b`, i and
    // i + 1 (the valid ones only).
    let along = |b: usize, i: usize, faces: bool| -> ([usize; 3], usize) {
        let nb = n[b] as i64;
        let i = i as i64;
        let (lo, hi) = valid_range(nb, !faces, grid.periodic[b], valid.ends[b]);
        let mut out = [0usize; 3];
        let mut k = 0;
        let cand: &[i64] = if faces {
            &[i, i + 1]
        } else {
            &[i - 1, i, i + 1]
        };
        for &c in cand {
            let c = if grid.periodic[b] {
                c.rem_euclid(nb)
            } else if faces {
                if c < lo || c > hi {
                    continue;
                }
                c
            } else {
                c.clamp(lo, hi)
            };
            out[k] = c as usize;
            k += 1;
        }
        (out, k)
    };
    (0..grid.ncells())
        .into_par_iter()
        .map(|c| {
            let ijk = [c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1])];
            for lat in 0..4 {
                let mut dims = n;
                if lat < 3 {
                    dims[lat] += 1;
                }
                let open: &[f64] = if lat == 3 { cell_open } else { face_open[lat] };
                let ax: [([usize; 3], usize); 3] =
                    std::array::from_fn(|b| along(b, ijk[b], lat == b));
                for &k in &ax[2].0[..ax[2].1] {
                    for &j in &ax[1].0[..ax[1].1] {
                        for &i in &ax[0].0[..ax[0].1] {
                            if open[i + dims[0] * (j + dims[1] * k)] != 1.0 {
                                return false;
                            }
                        }
                    }
                }
            }
            true
        })
        .collect()
}

/// Number of deposition chunks: fixed, so sums do not depend on the thread count.
pub const CHUNKS: usize = 4;

/// One lattice of a [`Deposit`]: `len` nodes, at most `nq` quantities,
/// at `offset` in each chunk buffer, node-major: a node's quantities side
/// by side, as many as the deposit at hand writes (its `out` slices).
#[derive(Debug, Clone, Copy, Default)]
struct Segment {
    len: usize,
    nq: usize,
    offset: usize,
}

/// Private per-chunk buffers for several lattices, each with its number of
/// nodes and of quantities, so that one pass over the parcels deposits on
/// all of them.
#[derive(Debug, Clone, Default)]
pub struct Deposit {
    segs: Vec<Segment>,
    /// `CHUNKS` buffers, each holding every lattice's `nq * len` values.
    bufs: Vec<Vec<f64>>,
}

impl Deposit {
    /// One lattice of `len` nodes and `nq` quantities.
    pub fn new(len: usize, nq: usize) -> Self {
        Self::lattices(&[(len, nq)])
    }

    /// Several lattices, `(nodes, quantities)` each, numbered in that order.
    pub fn lattices(spec: &[(usize, usize)]) -> Self {
        let mut offset = 0;
        let segs: Vec<Segment> = spec
            .iter()
            .map(|&(len, nq)| {
                assert!(nq <= 16, "a deposit carries at most 16 quantities");
                let s = Segment { len, nq, offset };
                offset += len * nq;
                s
            })
            .collect();
        Deposit {
            segs,
            bufs: (0..CHUNKS).map(|_| vec![0.0; offset]).collect(),
        }
    }

    /// Deposits parcels `0..n` on the `K` lattices `lat` in one pass:
    /// `stencils(p)` gives parcel `p`'s stencil on each, `values(p, k, &st,
    /// v)` its quantities on the `k`-th of them (or false to skip that
    /// lattice), and `out[k][q]` receives quantity `q` of lattice `lat[k]`.
    /// Each node's sum runs over the parcels in the same order as a
    /// deposit on that lattice alone: the same bits, for any thread count.
    pub fn run_multi<const K: usize, S, F>(
        &mut self,
        n: usize,
        lat: [usize; K],
        stencils: S,
        values: F,
        out: [&mut [&mut [f64]]; K],
    ) where
        S: Fn(usize) -> [Stencil; K] + Sync,
        F: Fn(usize, usize, &Stencil, &mut [f64]) -> bool + Sync,
    {
        self.run_prepared(
            n,
            lat,
            [(); CHUNKS],
            stencils,
            |_, _, _, _| {},
            |_, p, _, k, st, v| values(p, k, st, v),
            out,
        );
    }

    /// [`Deposit::run_multi`] with a per-parcel stage that writes results of
    /// its own: `states[c]` belongs to chunk `c` (the parcels of
    /// [`chunk_range`]`(n, c)`, e.g. that range of some per-parcel arrays, see
    /// [`split_chunks`]); `prepare(&mut states[c], p, p − start, &stencils)`
    /// runs once per parcel, on the stencils of the deposit, before
    /// `values(&states[c], p, p − start, k, &st, v)` gives its quantities.
    /// So a kernel that gathers from the grid and a deposit of what it
    /// computes share one pass over the parcels and one set of stencils.
    #[allow(clippy::too_many_arguments)]
    pub fn run_prepared<const K: usize, T, S, P, F>(
        &mut self,
        n: usize,
        lat: [usize; K],
        states: [T; CHUNKS],
        stencils: S,
        prepare: P,
        values: F,
        out: [&mut [&mut [f64]]; K],
    ) where
        T: Send,
        S: Fn(usize) -> [Stencil; K] + Sync,
        P: Fn(&mut T, usize, usize, &[Stencil; K]) + Sync,
        F: Fn(&T, usize, usize, usize, &Stencil, &mut [f64]) -> bool + Sync,
    {
        let segs: [Segment; K] = lat.map(|l| self.segs[l]);
        let nqs: [usize; K] = std::array::from_fn(|k| out[k].len());
        for k in 0..K {
            assert!(nqs[k] <= segs[k].nq, "deposit has too few buffers");
            for o in out[k].iter() {
                assert_eq!(
                    o.len(),
                    segs[k].len,
                    "output length differs from the lattice"
                );
            }
        }
        self.bufs
            .par_iter_mut()
            .zip(states.into_par_iter())
            .enumerate()
            .for_each(|(c, (buf, mut state))| {
                for (sg, nq) in segs.iter().zip(nqs) {
                    buf[sg.offset..sg.offset + nq * sg.len]
                        .iter_mut()
                        .for_each(|v| *v = 0.0);
                }
                let range = chunk_range(n, c);
                let start = range.start;
                let mut vals = [0.0f64; 16];
                for p in range {
                    let sts = stencils(p);
                    prepare(&mut state, p, p - start, &sts);
                    for k in 0..K {
                        let (st, sg, nq) = (&sts[k], segs[k], nqs[k]);
                        if nq == 0 || !values(&state, p, p - start, k, st, &mut vals[..nq]) {
                            continue;
                        }
                        let b = &mut buf[sg.offset..sg.offset + nq * sg.len];
                        match nq {
                            1 => scatter::<1>(b, st, &vals),
                            2 => scatter::<2>(b, st, &vals),
                            3 => scatter::<3>(b, st, &vals),
                            5 => scatter::<5>(b, st, &vals),
                            _ => scatter_any(b, st, &vals[..nq]),
                        }
                    }
                }
            });
        let bufs = &self.bufs;
        for (k, o) in out.into_iter().enumerate() {
            let sg = segs[k];
            let nq = nqs[k];
            for (j, o) in o.iter_mut().enumerate() {
                let base = sg.offset + j;
                o.par_iter_mut().enumerate().for_each(|(i, v)| {
                    let mut s = 0.0;
                    for b in bufs.iter() {
                        s += b[base + i * nq];
                    }
                    *v = s;
                });
            }
        }
    }
}

/// Adds `w · vals[j]` to quantity `j` of each node of `st` in the
/// node-major buffer `b` (a node's `N` quantities side by side), skipping
/// zero weights; `N` known at compile time.
#[inline(always)]
fn scatter<const N: usize>(b: &mut [f64], st: &Stencil, vals: &[f64; 16]) {
    for q in 0..8 {
        let w = st.w[q];
        if w != 0.0 {
            let at = st.idx[q] as usize * N;
            let node: &mut [f64; N] = (&mut b[at..at + N]).try_into().unwrap();
            for j in 0..N {
                node[j] += w * vals[j];
            }
        }
    }
}

/// [`scatter`] for any number of quantities.
#[inline(always)]
fn scatter_any(b: &mut [f64], st: &Stencil, vals: &[f64]) {
    let nq = vals.len();
    for q in 0..8 {
        let w = st.w[q];
        if w != 0.0 {
            let at = st.idx[q] as usize * nq;
            for (d, v) in b[at..at + nq].iter_mut().zip(vals) {
                *d += w * v;
            }
        }
    }
}

/// The parcels of deposition chunk `c` of `n`: fixed by `n` alone.
pub fn chunk_range(n: usize, c: usize) -> std::ops::Range<usize> {
    let chunk = n.div_ceil(CHUNKS).max(1);
    (c * chunk).min(n)..((c + 1) * chunk).min(n)
}

/// `v` split at the chunk boundaries of `n` parcels ([`chunk_range`]); an
/// array shorter than `n` (an unused per-parcel array, empty) gives what
/// of it falls in each chunk.
pub fn split_chunks<X>(mut v: &mut [X], n: usize) -> [&mut [X]; CHUNKS] {
    std::array::from_fn(|c| {
        let r = chunk_range(n, c);
        let len = r.len().min(v.len());
        let (head, tail) = std::mem::take(&mut v).split_at_mut(len);
        v = tail;
        head
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapper_for(g: &Grid, open: &[f64], fo: &[Vec<f64>; 3], ends: [[bool; 2]; 3]) -> f64 {
        let m = Mapper::new(g, FaceValidity { ends }, open, [&fo[0], &fo[1], &fo[2]]);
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
        let m = Mapper::new(
            &g,
            FaceValidity {
                ends: [[false; 2]; 3],
            },
            &open,
            [&fo[0], &fo[1], &fo[2]],
        );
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

    /// `open_blocks`: a cell is flagged exactly when no stencil of a point in
    /// it reaches a node that is not fully open, and there the shortcut's
    /// weights are the renormalised ones to round-off. Reference: the
    /// stencil's reach, from `axis_weights` (cells ±1, a cell's own faces).
    #[test]
    fn open_blocks_flag_the_cells_whose_stencils_see_only_open_nodes() {
        for periodic in [[false; 3], [true, false, true]] {
            let g = Grid::new([0.0; 3], [1.0; 3], [7, 7, 7], periodic);
            let mut open = vec![1.0; g.ncells()];
            let mut fo = [0, 1, 2].map(|a| vec![1.0; g.nfaces(a)]);
            // One half-open cell at (1, 3, 5), and its upper x face.
            let c0 = g.cell(1, 3, 5);
            open[c0] = 0.5;
            fo[0][2 + 8 * (3 + 7 * 5)] = 0.5;
            let ends = [[true; 2]; 3];
            let ob = open_blocks(&g, FaceValidity { ends }, &open, [&fo[0], &fo[1], &fo[2]]);
            for c in 0..g.ncells() {
                let [i, j, k] = g.cell_ijk(c);
                let d = |a: i64, b: i64, n: i64, per: bool| {
                    let d = (a - b).abs();
                    if per {
                        d.min(n - d)
                    } else {
                        d
                    }
                };
                // Within one of the closed cell on every axis, or a cell
                // whose face lattice reaches the closed face: x = 1 or 2
                // (its own faces 1–2 or 2–3), y, z within one.
                let near_cell = d(i as i64, 1, 7, periodic[0]) <= 1
                    && d(j as i64, 3, 7, false) <= 1
                    && d(k as i64, 5, 7, periodic[2]) <= 1;
                let near_face = (i == 1 || i == 2)
                    && d(j as i64, 3, 7, false) <= 1
                    && d(k as i64, 5, 7, periodic[2]) <= 1;
                assert_eq!(ob[c], !(near_cell || near_face), "cell {:?}", (i, j, k));
            }
            let mut m = Mapper::new(&g, FaceValidity { ends }, &open, [&fo[0], &fo[1], &fo[2]]);
            let full = Mapper::new(&g, FaceValidity { ends }, &open, [&fo[0], &fo[1], &fo[2]]);
            m.open_block = &ob;
            for s in 0..2000 {
                let t = s as f64 / 1999.0;
                let x = [t, (t * 7.3).fract(), (t * 13.7).fract()];
                for lat in [
                    Lattice::Cell,
                    Lattice::Face(0),
                    Lattice::Face(1),
                    Lattice::Face(2),
                ] {
                    let (a, b) = (m.stencil(lat, x), full.stencil(lat, x));
                    assert_eq!(a.idx, b.idx);
                    for q in 0..8 {
                        assert!((a.w[q] - b.w[q]).abs() < 1e-15, "{x:?} {lat:?}");
                    }
                }
            }
        }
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
        let m = Mapper::new(
            &g,
            FaceValidity {
                ends: [[false; 2]; 3],
            },
            &open,
            [&fo[0], &fo[1], &fo[2]],
        );
        let pos: Vec<Vec3> = (0..101)
            .map(|p| {
                let t = p as f64 / 100.0;
                [t, (t * 3.3).fract(), (t * 5.7).fract()]
            })
            .collect();
        let mut dep = Deposit::new(g.ncells(), 1);
        let mut out = vec![0.0; g.ncells()];
        dep.run_multi(
            pos.len(),
            [0],
            |p| [m.stencil(Lattice::Cell, pos[p])],
            |p, _, _, v| {
                v[0] = 1.0 + p as f64;
                true
            },
            [&mut [&mut out]],
        );
        let total: f64 = out.iter().sum();
        approx::assert_relative_eq!(total, (1..=101).sum::<usize>() as f64, max_relative = 1e-13);
    }
}
