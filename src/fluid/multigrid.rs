//! An aggregation multigrid preconditioner for the pressure correction.
//!
//! The pressure operator is a 7-point stencil on the cells,
//! `(L x)_c = g_c x_c + Σ_faces k_f (x_c − x_nb)` (`k_f` ≥ 0; zero through
//! walls; `g_c` the outlet faces, where `p' = 0` beyond). Jacobi-
//! preconditioned CG needs iterations in proportion to the grid's extent
//! (113 per step at 1 800 cells, 308 at 198 450 in the scaling runs of
//! docs/performance.md at 687a53c). This preconditioner is one symmetric
//! V-cycle:
//!
//! * the coarse grids merge the cells in pairs along every axis with more
//!   than two cells (2 × 2 × 2 blocks, a lone cell at an odd end), and the
//!   coarse operator is the Galerkin product `Pᵀ L P` of the piecewise-
//!   constant prolongation `P`: again a 7-point operator, whose face
//!   coefficients are the sums of the fine faces between two blocks and
//!   whose outlet terms are the sums of the block's (faces inside a block
//!   drop out). Walls, cut cells and periodic axes need no special case;
//! * damped Jacobi smoothing, the same number of sweeps before and after
//!   the coarse correction, so the cycle is a symmetric positive definite
//!   operator and CG stays CG;
//! * the coarse correction scaled by [`OVER_CORRECTION`]: piecewise-constant
//!   prolongation under-estimates smooth errors (its interpolant is a
//!   staircase), and a fixed factor is the usual remedy (Braess 1995;
//!   Notay's aggregation AMG uses the same idea);
//! * on the coarsest grid (at most [`COARSEST`] cells), Jacobi sweeps.
//!
//! Every loop is per cell with no reduction, so the result is the same bits
//! for any number of threads. The levels are allocated once per grid;
//! each solve refills their coefficients (they change with θf and β).

use super::linalg::MIN_LEN;
use rayon::prelude::*;

/// Jacobi sweeps before and after each coarse correction (the first from
/// zero, so costs no operator product).
const SWEEPS: usize = 1;
/// Damping of the Jacobi sweeps (a 7-point M-matrix has the eigenvalues of
/// D⁻¹L in [0, 2], so any ω < 1 keeps each sweep a contraction in the
/// energy norm and the cycle positive definite).
const OMEGA: f64 = 0.8;
/// Factor on the coarse correction (1.6–2 measured about alike on
/// `ci_hopper_sand`; below 2 the correction stays a contraction).
const OVER_CORRECTION: f64 = 1.8;
/// A grid of at most this many cells is not coarsened further.
const COARSEST: usize = 64;
/// Jacobi sweeps on the coarsest grid.
const COARSEST_SWEEPS: usize = 12;

/// One grid of the hierarchy: its cells, the coefficient of the face to
/// each cell's `+a` neighbour (`kp[a][c]`, wrapped on periodic axes, zero
/// past a non-periodic end) and the outlet terms.
#[derive(Debug, Clone, Default)]
struct Level {
    n: [usize; 3],
    periodic: [bool; 3],
    kp: [Vec<f64>; 3],
    ghost: Vec<f64>,
    /// ω / diagonal (0 on a cell without coefficients).
    wdiag: Vec<f64>,
    /// Right-hand side, iterate and residual of this level's cycle.
    b: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
    /// The coarse block of each fine cell along each axis is `i / 2` when
    /// the axis is merged (`i` otherwise); `merge[a]` says which.
    merge: [bool; 3],
}

impl Level {
    fn ncells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    fn with_dims(n: [usize; 3], periodic: [bool; 3]) -> Self {
        let nc = n[0] * n[1] * n[2];
        let merge = [0, 1, 2].map(|a| n[a] > 2);
        Level {
            n,
            periodic,
            kp: [vec![0.0; nc], vec![0.0; nc], vec![0.0; nc]],
            ghost: vec![0.0; nc],
            wdiag: vec![0.0; nc],
            b: vec![0.0; nc],
            x: vec![0.0; nc],
            r: vec![0.0; nc],
            merge,
        }
    }

    fn coarse_dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| {
            if self.merge[a] {
                self.n[a].div_ceil(2)
            } else {
                self.n[a]
            }
        })
    }

    /// `wdiag` from the coefficients.
    fn set_diagonal(&mut self) {
        let [nx, ny, nz] = self.n;
        let (kp, ghost) = (&self.kp, &self.ghost);
        let periodic = self.periodic;
        let om = OMEGA;
        self.wdiag
            .par_chunks_mut(nx)
            .with_min_len((MIN_LEN / nx).max(1))
            .enumerate()
            .for_each(|(row, w)| {
                let (j, k) = (row % ny, row / ny);
                let base = row * nx;
                let ym = minus(j, ny, periodic[1]).map(|jj| nx * (jj + ny * k));
                let zm = minus(k, nz, periodic[2]).map(|kk| nx * (j + ny * kk));
                for (i, w) in w.iter_mut().enumerate() {
                    let c = base + i;
                    // The +a faces (zero past a wall end) and the −a ones.
                    let mut d = ghost[c] + kp[0][c] + kp[1][c] + kp[2][c];
                    if let Some(m) = minus(i, nx, periodic[0]) {
                        d += kp[0][base + m];
                    }
                    if let Some(b) = ym {
                        d += kp[1][b + i];
                    }
                    if let Some(b) = zm {
                        d += kp[2][b + i];
                    }
                    *w = if d > 0.0 { om / d } else { 0.0 };
                }
            });
    }

    /// `r_c = f(c, x_c, (L x)_c)` over the cells, row by row.
    fn op_pass<F: Fn(usize, f64, f64) -> f64 + Sync>(&mut self, f: F) {
        let nx = self.n[0];
        let op = Op {
            n: self.n,
            periodic: self.periodic,
            kp: &self.kp,
            ghost: &self.ghost,
        };
        let x = &self.x;
        self.r
            .par_chunks_mut(nx)
            .with_min_len((MIN_LEN / nx).max(1))
            .enumerate()
            .for_each(|(row, r)| {
                op.row(x, row, r);
                let base = row * nx;
                for (i, r) in r.iter_mut().enumerate() {
                    *r = f(base + i, x[base + i], *r);
                }
            });
    }

    /// `r = b − L x` (`x` zero: `r = b`, with `zero`).
    fn residual(&mut self, zero: bool) {
        if zero {
            self.r.copy_from_slice(&self.b);
            return;
        }
        let b = std::mem::take(&mut self.b);
        self.op_pass(|c, _, lx| b[c] - lx);
        self.b = b;
    }

    /// One damped Jacobi sweep `x += ω D⁻¹ (b − L x)` (from `x` = 0 when
    /// `zero`), through `r` as the new iterate.
    fn sweep(&mut self, zero: bool) {
        if zero {
            let (wd, b) = (&self.wdiag, &self.b);
            self.x
                .par_iter_mut()
                .with_min_len(MIN_LEN)
                .enumerate()
                .for_each(|(c, x)| *x = wd[c] * b[c]);
            return;
        }
        let (b, wd) = (std::mem::take(&mut self.b), std::mem::take(&mut self.wdiag));
        self.op_pass(|c, xc, lx| xc + wd[c] * (b[c] - lx));
        (self.b, self.wdiag) = (b, wd);
        std::mem::swap(&mut self.x, &mut self.r);
    }
}

/// A level's operator, borrowed for its row kernel.
#[derive(Clone, Copy)]
struct Op<'a> {
    n: [usize; 3],
    periodic: [bool; 3],
    kp: &'a [Vec<f64>; 3],
    ghost: &'a [f64],
}

impl<'a> Op<'a> {
    #[cfg(test)]
    fn of(l: &'a Level) -> Self {
        Op {
            n: l.n,
            periodic: l.periodic,
            kp: &l.kp,
            ghost: &l.ghost,
        }
    }

    /// `(L x)` on the cells of row `row` (fixed j, k), into `y`.
    #[inline(always)]
    fn row(&self, x: &[f64], row: usize, y: &mut [f64]) {
        let [nx, ny, nz] = self.n;
        let (j, k) = (row % ny, row / ny);
        let base = row * nx;
        let rb = |jj: usize, kk: usize| nx * (jj + ny * kk);
        let yp = plus(j, ny, self.periodic[1]).map(|jj| rb(jj, k));
        let ym = minus(j, ny, self.periodic[1]).map(|jj| rb(jj, k));
        let zp = plus(k, nz, self.periodic[2]).map(|kk| rb(j, kk));
        let zm = minus(k, nz, self.periodic[2]).map(|kk| rb(j, kk));
        let [kx, ky, kz] = self.kp;
        let xr = &x[base..base + nx];
        // Term by term over the row's slices (each loop vectorises).
        for ((y, g), x) in y.iter_mut().zip(&self.ghost[base..base + nx]).zip(xr) {
            *y = g * x;
        }
        let kxr = &kx[base..base + nx];
        for i in 0..nx.saturating_sub(1) {
            y[i] += kxr[i] * (xr[i] - xr[i + 1]);
        }
        for i in 1..nx {
            y[i] += kxr[i - 1] * (xr[i] - xr[i - 1]);
        }
        if self.periodic[0] && nx > 1 {
            y[nx - 1] += kxr[nx - 1] * (xr[nx - 1] - xr[0]);
            y[0] += kxr[nx - 1] * (xr[0] - xr[nx - 1]);
        }
        let mut side = |kr: &[f64], nb: &[f64]| {
            for (((y, k), x), n) in y.iter_mut().zip(kr).zip(xr).zip(nb) {
                *y += k * (x - n);
            }
        };
        if let Some(b) = yp {
            side(&ky[base..base + nx], &x[b..b + nx]);
        }
        if let Some(b) = ym {
            side(&ky[b..b + nx], &x[b..b + nx]);
        }
        if let Some(b) = zp {
            side(&kz[base..base + nx], &x[b..b + nx]);
        }
        if let Some(b) = zm {
            side(&kz[b..b + nx], &x[b..b + nx]);
        }
    }
}

/// The index of the `−a` neighbour along an axis of `n` cells, if any.
#[inline(always)]
fn minus(i: usize, n: usize, periodic: bool) -> Option<usize> {
    if i > 0 {
        Some(i - 1)
    } else if periodic && n > 1 {
        Some(n - 1)
    } else {
        None
    }
}

/// The index of the `+a` neighbour along an axis of `n` cells, if any.
#[inline(always)]
fn plus(i: usize, n: usize, periodic: bool) -> Option<usize> {
    if i + 1 < n {
        Some(i + 1)
    } else if periodic && n > 1 {
        Some(0)
    } else {
        None
    }
}

/// `(L x)_c` on a level, cell by cell (the tests' reference for [`Op::row`]).
#[cfg(test)]
fn apply_at(
    n: [usize; 3],
    periodic: [bool; 3],
    kp: &[Vec<f64>; 3],
    ghost: &[f64],
    x: &[f64],
    c: usize,
) -> f64 {
    let ijk = [c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1])];
    let xc = x[c];
    let mut acc = ghost[c] * xc;
    let mut stride = 1;
    for a in 0..3 {
        let base = c - ijk[a] * stride;
        if let Some(p) = plus(ijk[a], n[a], periodic[a]) {
            acc += kp[a][c] * (xc - x[base + p * stride]);
        }
        if let Some(m) = minus(ijk[a], n[a], periodic[a]) {
            let nb = base + m * stride;
            acc += kp[a][nb] * (xc - x[nb]);
        }
        stride *= n[a];
    }
    acc
}

/// The hierarchy of grids, finest first.
#[derive(Debug, Clone, Default)]
pub struct Multigrid {
    levels: Vec<Level>,
}

impl Multigrid {
    /// The grids for cells `n` with the periodic axes `periodic`.
    pub fn new(n: [usize; 3], periodic: [bool; 3]) -> Self {
        let mut levels = vec![Level::with_dims(n, periodic)];
        loop {
            let last = levels.last().unwrap();
            if last.ncells() <= COARSEST || !last.merge.iter().any(|m| *m) {
                break;
            }
            let nc = last.coarse_dims();
            levels.push(Level::with_dims(nc, periodic));
        }
        // A single grid would never be used (the solve takes Jacobi then).
        if levels.len() == 1 {
            levels.clear();
        }
        Multigrid { levels }
    }

    /// Bytes held by the levels (eight arrays of f64 per cell of each).
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(|l| 8 * 8 * l.ncells()).sum()
    }

    /// Whether there is a coarse grid: a grid of at most [`COARSEST`]
    /// cells (or one no axis of which has more than two) has none, holds no
    /// levels, and is solved with the Jacobi preconditioner instead.
    pub fn is_multilevel(&self) -> bool {
        self.levels.len() > 1
    }

    /// Sets the finest operator from `fill(kp, ghost)`, which writes the
    /// `+a` face coefficients and the outlet terms of every cell, and builds
    /// the coarse ones.
    pub fn set_operator<F: FnOnce(&mut [Vec<f64>; 3], &mut [f64])>(&mut self, fill: F) {
        {
            let l0 = &mut self.levels[0];
            fill(&mut l0.kp, &mut l0.ghost);
            l0.set_diagonal();
        }
        for l in 1..self.levels.len() {
            let (fine, coarse) = self.levels.split_at_mut(l);
            let (f, c) = (&fine[l - 1], &mut coarse[0]);
            galerkin(f, c);
            c.set_diagonal();
        }
    }

    /// `z = M⁻¹ r`: one V-cycle from zero.
    pub fn precondition(&mut self, r: &[f64], z: &mut [f64]) {
        self.levels[0].b.copy_from_slice(r);
        self.cycle(0);
        z.copy_from_slice(&self.levels[0].x);
    }

    fn cycle(&mut self, l: usize) {
        if l + 1 == self.levels.len() {
            let lv = &mut self.levels[l];
            lv.sweep(true);
            for _ in 1..COARSEST_SWEEPS {
                lv.sweep(false);
            }
            return;
        }
        {
            let lv = &mut self.levels[l];
            lv.sweep(true);
            for _ in 0..SWEEPS.saturating_sub(1) {
                lv.sweep(false);
            }
            lv.residual(false);
        }
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            restrict(&fine[l], &mut coarse[0]);
        }
        self.cycle(l + 1);
        {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            prolong(&coarse[0], &mut fine[l]);
        }
        let lv = &mut self.levels[l];
        for _ in 0..SWEEPS {
            lv.sweep(false);
        }
    }
}

/// The fine cells of coarse cell `cc` along each axis: one or two indices.
#[inline(always)]
fn children(f: &Level, nc: [usize; 3], cc: usize) -> [(usize, usize); 3] {
    let bi = [cc % nc[0], (cc / nc[0]) % nc[1], cc / (nc[0] * nc[1])];
    [0, 1, 2].map(|a| {
        if f.merge[a] {
            let lo = 2 * bi[a];
            (lo, (lo + 2).min(f.n[a]))
        } else {
            (bi[a], bi[a] + 1)
        }
    })
}

/// `Pᵀ L P`: the coarse face coefficients (the fine faces from a block to
/// its `+a` neighbour block) and outlet terms, per coarse cell.
fn galerkin(f: &Level, c: &mut Level) {
    let nc = c.n;
    let n = f.n;
    let Level { kp, ghost, .. } = c;
    let [k0, k1, k2] = kp;
    k0.par_iter_mut()
        .zip(k1.par_iter_mut())
        .zip(k2.par_iter_mut())
        .zip(ghost.par_iter_mut())
        .with_min_len(MIN_LEN / 8)
        .enumerate()
        .for_each(|(cc, (((q0, q1), q2), g))| {
            let ch = children(f, nc, cc);
            let mut k = [0.0; 3];
            let mut gs = 0.0;
            for kz in ch[2].0..ch[2].1 {
                for jy in ch[1].0..ch[1].1 {
                    for ix in ch[0].0..ch[0].1 {
                        let fc = ix + n[0] * (jy + n[1] * kz);
                        gs += f.ghost[fc];
                        // A +a face leaves the block from its last cells
                        // along a (a non-merged axis: from every cell; the
                        // wrap of a merged periodic axis, N ≥ 2, too).
                        let ijk = [ix, jy, kz];
                        for a in 0..3 {
                            if ijk[a] + 1 == ch[a].1 {
                                k[a] += f.kp[a][fc];
                            }
                        }
                    }
                }
            }
            (*q0, *q1, *q2, *g) = (k[0], k[1], k[2], gs);
        });
}

/// The coarse right-hand side: each block's sum of the fine residual.
fn restrict(f: &Level, c: &mut Level) {
    let nc = c.n;
    let n = f.n;
    c.b.par_iter_mut()
        .with_min_len(MIN_LEN / 8)
        .enumerate()
        .for_each(|(cc, b)| {
            let ch = children(f, nc, cc);
            let mut s = 0.0;
            for kz in ch[2].0..ch[2].1 {
                for jy in ch[1].0..ch[1].1 {
                    for ix in ch[0].0..ch[0].1 {
                        s += f.r[ix + n[0] * (jy + n[1] * kz)];
                    }
                }
            }
            *b = s;
        });
}

/// `x += α P x_c`.
fn prolong(c: &Level, f: &mut Level) {
    let nc = c.n;
    let xc = &c.x;
    let (merge, n) = (f.merge, f.n);
    let nx = n[0];
    f.x.par_chunks_mut(nx)
        .with_min_len((MIN_LEN / nx).max(1))
        .enumerate()
        .for_each(|(row, xr)| {
            let (j, k) = (row % n[1], row / n[1]);
            let bj = if merge[1] { j / 2 } else { j };
            let bk = if merge[2] { k / 2 } else { k };
            let cr = &xc[nc[0] * (bj + nc[1] * bk)..][..nc[0]];
            if merge[0] {
                for (i, x) in xr.iter_mut().enumerate() {
                    *x += OVER_CORRECTION * cr[i / 2];
                }
            } else {
                for (x, v) in xr.iter_mut().zip(cr) {
                    *x += OVER_CORRECTION * v;
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::super::linalg::{pcg, PcgOutcome, PcgWork};
    use super::*;

    /// CG to 1e-10 on `apply` from the level-0 operator of `mg`, once with
    /// the Jacobi preconditioner and once with the V-cycle; both must
    /// converge.
    #[allow(clippy::type_complexity)]
    fn jacobi_and_multigrid(
        mg: &mut Multigrid,
        apply: impl Fn(&[f64], &mut [f64]),
        b: &[f64],
    ) -> ((PcgOutcome, Vec<f64>), (PcgOutcome, Vec<f64>)) {
        let nc = b.len();
        let d: Vec<f64> = mg.levels[0].wdiag.iter().map(|w| OMEGA / w).collect();
        let mut w = PcgWork::new(nc);
        let mut xj = vec![0.0; nc];
        let jacobi = |r: &[f64], z: &mut [f64]| {
            z.iter_mut()
                .zip(r)
                .zip(&d)
                .for_each(|((z, r), d)| *z = r / d)
        };
        let jac = pcg(&apply, jacobi, b, &mut xj, &mut w, 1e-10, 5000);
        let mut xm = vec![0.0; nc];
        let mgo = pcg(
            &apply,
            |r, z| mg.precondition(r, z),
            b,
            &mut xm,
            &mut w,
            1e-10,
            5000,
        );
        assert!(jac.converged && mgo.converged, "{jac:?} {mgo:?}");
        ((jac, xj), (mgo, xm))
    }

    /// A variable-coefficient 7-point operator with an outlet on one side
    /// and walls (zero faces) inside: CG with the V-cycle converges to the
    /// tolerance in far fewer iterations than with Jacobi, to the same
    /// solution. Reference: the operator is SPD (an outlet), so CG with any
    /// SPD preconditioner converges to its unique solution.
    #[test]
    fn v_cycle_preconditions_a_walled_operator() {
        let n = [12, 10, 30];
        let nc = n[0] * n[1] * n[2];
        let periodic = [false, true, false];
        let mut mg = Multigrid::new(n, periodic);
        let coef = |c: usize, a: usize| -> f64 {
            let ijk = [c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1])];
            // A wall across part of the column at k = 12, and a 100× jump.
            if a == 2 && ijk[2] == 12 && ijk[0] < 8 {
                return 0.0;
            }
            let s = if ijk[2] > 20 { 100.0 } else { 1.0 };
            s * (1.0 + 0.3 * ((c * 7 + a * 3) % 5) as f64)
        };
        let fill = |kp: &mut [Vec<f64>; 3], g: &mut [f64]| {
            for c in 0..nc {
                let ijk = [c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1])];
                for a in 0..3 {
                    let last = ijk[a] + 1 == n[a];
                    kp[a][c] = if last && !periodic[a] {
                        0.0
                    } else {
                        coef(c, a)
                    };
                }
                g[c] = if ijk[2] + 1 == n[2] { 2.0 } else { 0.0 };
            }
        };
        mg.set_operator(fill);
        assert!(mg.levels.len() >= 3, "{}", mg.levels.len());
        let l0 = mg.levels[0].clone();
        let apply = |x: &[f64], y: &mut [f64]| {
            for c in 0..nc {
                y[c] = apply_at(l0.n, l0.periodic, &l0.kp, &l0.ghost, x, c);
            }
            // The row kernel of the cycle computes the same operator.
            let mut yr = vec![0.0; nc];
            for row in 0..n[1] * n[2] {
                Op::of(&l0).row(x, row, &mut yr[row * n[0]..][..n[0]]);
            }
            for (a, b) in y.iter().zip(&yr) {
                assert!((a - b).abs() <= 1e-12 * (1.0 + a.abs()), "{a} vs {b}");
            }
        };
        let b: Vec<f64> = (0..nc).map(|c| ((c * 13) % 17) as f64 - 8.0).collect();
        let ((jac, xj), (mgo, xm)) = jacobi_and_multigrid(&mut mg, apply, &b);
        assert!(
            mgo.iterations * 4 < jac.iterations,
            "multigrid {} vs Jacobi {}",
            mgo.iterations,
            jac.iterations
        );
        let scale = xj.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in xm.iter().zip(&xj) {
            assert!((a - b).abs() <= 1e-7 * scale, "{a} vs {b}");
        }
    }

    /// A fully periodic grid of odd sizes (the lone block at each odd end,
    /// the wrap between blocks) with no outlet: the operator is singular
    /// (constants), the right-hand side has zero sum, and CG with the V-cycle
    /// converges to the Jacobi solution up to a constant. Reference: CG on
    /// a consistent positive semi-definite system converges in the range.
    #[test]
    fn v_cycle_preconditions_a_periodic_singular_operator() {
        let n = [7, 5, 9];
        let nc = n[0] * n[1] * n[2];
        let periodic = [true; 3];
        let mut mg = Multigrid::new(n, periodic);
        mg.set_operator(|kp, g| {
            for c in 0..nc {
                for a in 0..3 {
                    kp[a][c] = 1.0 + ((c * 5 + a) % 3) as f64;
                }
                g[c] = 0.0;
            }
        });
        assert!(mg.is_multilevel());
        let l0 = mg.levels[0].clone();
        let apply = |x: &[f64], y: &mut [f64]| {
            for row in 0..n[1] * n[2] {
                Op::of(&l0).row(x, row, &mut y[row * n[0]..][..n[0]]);
            }
        };
        let mut b: Vec<f64> = (0..nc).map(|c| ((c * 11) % 13) as f64).collect();
        let mean = b.iter().sum::<f64>() / nc as f64;
        b.iter_mut().for_each(|v| *v -= mean);
        let ((jac, xj), (mgo, xm)) = jacobi_and_multigrid(&mut mg, apply, &b);
        assert!(
            mgo.iterations < jac.iterations,
            "{} vs {}",
            mgo.iterations,
            jac.iterations
        );
        let shift = (xm.iter().sum::<f64>() - xj.iter().sum::<f64>()) / nc as f64;
        let scale = xj.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (a, b) in xm.iter().zip(&xj) {
            assert!((a - shift - b).abs() <= 1e-7 * scale, "{a} vs {b}");
        }
    }
}
