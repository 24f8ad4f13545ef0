//! Implicit particle normal stress: the `∇τp^{n+1}` of the parcel update E6.
//!
//! The Harris–Crighton stress (E12) is singular at close pack, so an
//! explicit stress gradient needs a time step that vanishes there, and a
//! velocity limiter that (as OpenFOAM's explicit packing model and MFIX-PIC
//! do) measures the parcel's motion against the local mean solids velocity
//! gives no resistance at all to a collective compaction. Here the stress is
//! evaluated at the end of the step instead, from the particle continuity
//! equation: with the stress-free predicted solids fraction
//!
//! ```text
//! θ*  = θp^n − Δt ∇·(θp ū_s^n)                      (ū_s: mean solids velocity on faces)
//! ```
//!
//! and the solids flux that the stress gradient itself drives during the step,
//! `−Δt² M ∇τ(θ̂)` with the mobility `M = 1/(ρp (1 + Δt Dp))` of the implicit
//! parcel update (E6), the end-of-step fraction θ̂ satisfies the nonlinear,
//! monotone diffusion equation
//!
//! ```text
//! open_c (θ̂_c − θ*_c) + Σ_faces w_f (τ(θ̂_c) − τ(θ̂_nb)) = 0,   w_f = fo_f Δt² M_f / h_a²
//! ```
//!
//! (no flux through walls; at an outlet that parcels leave through, the
//! material outside is taken as stress free, `τ = 0` one cell out, and θ*
//! counts the solids leaving — otherwise the outlet would hold the material
//! above it like a floor: a hopper's discharge tube packed solid and jammed).
//! It is solved by Newton's method in τ
//! (`θ(τ)` is concave, so after the first step the iterates approach the root
//! from below and never overshoot it), each Newton system
//! `(open/τ'(θ) + L) δτ = −F` being symmetric positive definite and solved by
//! Jacobi-preconditioned CG. The parcels then feel `−∇τ(θ̂)/(ρp θp)`, with no
//! limiter: the backward-Euler treatment damps the stiff close-pack mode for
//! any Δt (a bed at rest settles in a couple of steps instead of jittering),
//! and θ̂ cannot overshoot because the discrete diffusion is monotone.
//!
//! With `[stress] realised_operator` the diffusion operator is the one the
//! parcels' motion realises (see [`Realised::apply`]): the face fluxes
//! weighted over the neighbouring rows across each face, a 27-point
//! stencil, and each parcel feels its nearer face's gradient along each
//! axis. It is symmetric positive semi-definite but not an M-matrix
//! (the transverse weights couple a cell positively to the rows beside its
//! neighbours), so the monotonicity argument above does not carry over;
//! Newton converges the same way in the tests and runs measured.
//!
//! This is the approach of OpenFOAM's implicit packing model (a diffusion
//! equation for the volume fraction with coefficient Δt dτ/dθ / ρp) taken to
//! convergence on the full nonlinear stress of the predicted fraction, so
//! that the parcel velocity enters and the stiff mode is damped. Newton
//! starts from the last step's stress where a cell has one (from either
//! side of the root: the concavity argument above holds after the first
//! step from any start) and from τ(θ*) elsewhere.

use crate::fluid::linalg::{pcg, PcgWork, MIN_LEN};
use crate::grid::Grid;
use crate::models::harris_crighton;
use crate::scene::StressSpec;
use crate::state::{StateReader, StateResult, StateWriter};
use rayon::prelude::*;

// The constants below are project choices (numerical, not physical); the
// unit tests and tests/verify_packed_bed.rs exercise them.

/// The solve runs only when some cell's predicted fraction reaches this
/// fraction of θcp; below it the stress (< 0.05 Ps for β ≥ 2) is taken from θ*.
const DENSE_FRACTION: f64 = 0.3;
/// Cells below this fraction of θcp are not unknowns (their stress is that of
/// θ*, at most ~1e-6 Ps): dτ/dθ → 0 as θ → 0 for β > 1.
const ACTIVE_FRACTION: f64 = 1e-3;
/// Newton stops when every cell's residual is below this [-] (a solids-fraction error).
const NEWTON_TOLERANCE: f64 = 1e-9;
const NEWTON_MAX_ITERATIONS: usize = 40;
/// Relative residual of each (inexact) Newton system.
const CG_TOLERANCE: f64 = 1e-6;
const CG_MAX_ITERATIONS: usize = 500;
/// The largest decrease of τ in one Newton step (a factor), so that an
/// over-packed start (τ on the ε floor, ~10⁷ Ps) is brought down in a few
/// steps without leaving the physical range.
const MAX_DECREASE: f64 = 1e-3;

/// Cut cells whose open volume is below this fraction of a cell are
/// slivers for the stress: their predicted θ is merged with their
/// neighbours' (see [`Packing::predict`]).
pub const SMALL_CELL: f64 = 0.2;

/// The transverse weight of the stress operator: the hat-weighted deposit
/// of a motion that is bilinear across the face gives a row `∫ w_j w_k` =
/// 1/6 of its neighbours' faces (2/3 its own). See [`Realised::apply`].
const TRANSVERSE: f64 = 1.0 / 6.0;

const NONE: u32 = u32::MAX;

/// The Jacobi preconditioner of the Newton systems, into `inv_pre`: the
/// inverse of the operator's diagonal, `diag + ghost + Σ_links coef(face)`.
fn jacobi(
    inv_pre: &mut [f64],
    links: &[[Option<Link>; 6]],
    diag: &[f64],
    gw: &[f64],
    coef: impl Fn(usize) -> f64 + Sync,
) {
    inv_pre
        .par_iter_mut()
        .with_min_len(MIN_LEN)
        .enumerate()
        .for_each(|(c, p)| {
            let mut d = diag[c] + gw[c];
            for l in links[c].iter().flatten() {
                d += coef(l.face as usize);
            }
            *p = if d > 0.0 { 1.0 / d } else { 0.0 };
        });
}

/// The data of the realised stress operator (see [`Realised::apply`]).
#[derive(Debug, Clone)]
struct Realised {
    /// Per face (all axes back to back): the low and high cell of a link
    /// (`NONE` where the face is not one).
    face_cells: Vec<[u32; 2]>,
    /// Per face: the faces of the same axis one row away across it, along
    /// the next and the one after the next axis (low, high, low, high), or
    /// `NONE` where that face is not a link (a wall, the domain's end).
    face_nb: Vec<[u32; 4]>,
    /// Per face: the diagonal entry of the transverse weights `T ⊗ T`.
    t_diag: Vec<f64>,
    /// √w_f [1/√Pa] per face (0 off the links), set by each solve.
    sw: Vec<f64>,
    /// Scratch: face differences, and their once and twice transversely
    /// weighted sums.
    g: Vec<f64>,
    t1: Vec<f64>,
    t2: Vec<f64>,
    /// The operator's result per cell.
    out: Vec<f64>,
}

impl Realised {
    /// The faces' cells, transverse neighbours and `T ⊗ T` diagonals of a
    /// solve with `links` (`nf` faces at `face_offset`, `nc` cells).
    fn new(
        grid: &Grid,
        links: &[[Option<Link>; 6]],
        face_offset: [usize; 3],
        nf: usize,
        nc: usize,
    ) -> Self {
        let mut face_cells = vec![[NONE; 2]; nf];
        for (c, l) in links.iter().enumerate() {
            for a in 0..3 {
                if let Some(h) = l[2 * a + 1] {
                    face_cells[h.face as usize] = [c as u32, h.cell];
                }
            }
        }
        let mut face_nb = vec![[NONE; 4]; nf];
        let mut t_diag = vec![0.0; nf];
        for a in 0..3 {
            let d = grid.face_dims(a);
            for f in 0..grid.nfaces(a) {
                let gf = face_offset[a] + f;
                if face_cells[gf][0] == NONE {
                    continue;
                }
                let ijk = grid.face_ijk(a, f);
                let mut td = 1.0;
                for (k, b) in [(a + 1) % 3, (a + 2) % 3].into_iter().enumerate() {
                    let mut t = 1.0 - 2.0 * TRANSVERSE;
                    for (side, step) in [-1i64, 1].into_iter().enumerate() {
                        let n = d[b] as i64;
                        let j = ijk[b] as i64 + step;
                        let j = if grid.periodic[b] { j.rem_euclid(n) } else { j };
                        let mut m = ijk;
                        let nb = if (0..n).contains(&j) {
                            m[b] = j as usize;
                            let g = face_offset[a] + grid.face(a, m[0], m[1], m[2]);
                            (face_cells[g][0] != NONE).then_some(g as u32)
                        } else {
                            None
                        };
                        match nb {
                            Some(g) => face_nb[gf][2 * k + side] = g,
                            // The deposit folds a weight that would fall
                            // on a wall or outside back onto its own row.
                            None => t += TRANSVERSE,
                        }
                    }
                    td *= t;
                }
                t_diag[gf] = td;
            }
        }
        Realised {
            face_cells,
            face_nb,
            t_diag,
            sw: vec![0.0; nf],
            g: vec![0.0; nf],
            t1: vec![0.0; nf],
            t2: vec![0.0; nf],
            out: vec![0.0; nc],
        }
    }

    /// The stress operator `(L v)_c`, into `out`: the net solids flux out
    /// of cell c that the stress field v drives, per unit of Δt² M / h², as
    /// the parcels realise it. A parcel feels the face gradient of its
    /// nearer face along each axis, bilinearly weighted across it, and
    /// deposits its motion with hat weights; for parcels spread evenly this
    /// is `L = Dᵀ S (T ⊗ T) S D`, with D the face differences, S = √w_f and
    /// T the transverse weights `[1/6, 2/3, 1/6]` along each of the two
    /// other axes (folded onto a face's own row at walls and at the
    /// domain's ends, as the deposit folds them). Symmetric positive
    /// semi-definite; with T = 1 it is the 7-point diffusion operator. A
    /// 7-point operator alone asks the parcels for what they cannot
    /// deliver: they realised a quarter of an isolated excess in one step
    /// and 6 % of the checkerboard (docs/validation/hopper.md). With
    /// `mask`, cells that are not unknowns count as v = 0.
    fn apply(&mut self, links: &[[Option<Link>; 6]], active: &[bool], v: &[f64], mask: bool) {
        let (fc, sw) = (&self.face_cells, &self.sw);
        let val = |c: u32| -> f64 {
            let c = c as usize;
            if mask && !active[c] {
                0.0
            } else {
                v[c]
            }
        };
        self.g
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(f, g)| {
                let [lo, hi] = fc[f];
                *g = if lo == NONE {
                    0.0
                } else {
                    sw[f] * (val(hi) - val(lo))
                };
            });
        let nb = &self.face_nb;
        let centre = 1.0 - 2.0 * TRANSVERSE;
        // One transverse pass: out_f = centre x_f + Σ_side (1/6) x_nb (or x_f, folded).
        let pass = |x: &[f64], out: &mut [f64], k: usize| {
            out.par_iter_mut()
                .with_min_len(MIN_LEN)
                .enumerate()
                .for_each(|(f, o)| {
                    let mut acc = centre * x[f];
                    for side in 0..2 {
                        let n = nb[f][2 * k + side];
                        acc += TRANSVERSE * if n == NONE { x[f] } else { x[n as usize] };
                    }
                    *o = acc;
                });
        };
        pass(&self.g, &mut self.t1, 0);
        pass(&self.t1, &mut self.t2, 1);
        let t2 = &self.t2;
        self.out
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(c, o)| {
                let mut acc = 0.0;
                for a in 0..3 {
                    if let Some(l) = links[c][2 * a] {
                        let f = l.face as usize;
                        acc += sw[f] * t2[f];
                    }
                    if let Some(l) = links[c][2 * a + 1] {
                        let f = l.face as usize;
                        acc -= sw[f] * t2[f];
                    }
                }
                *o = acc;
            });
    }
}

/// Neighbour of a cell across one of its six faces.
#[derive(Debug, Clone, Copy)]
struct Link {
    cell: u32,
    /// Index of the face coefficient (axis-major: offset of the axis + face).
    face: u32,
}

/// Scratch and results of the implicit stress solve.
#[derive(Debug, Clone)]
pub struct Packing {
    /// Six links per cell (None: wall, outlet, or solid).
    links: Vec<[Option<Link>; 6]>,
    /// Per cell: the sides (bit `2a + side`) on a domain face that parcels
    /// leave through.
    outlets: Vec<u8>,
    /// Per cell: Σ of the outlet faces' coefficients w_f [1/Pa] (ghost τ = 0).
    ghost_w: Vec<f64>,
    face_offset: [usize; 3],
    /// Face coefficients w_f [1/Pa], all axes back to back.
    w: Vec<f64>,
    /// The realised operator's data (`[stress] realised_operator`), if the
    /// solve uses it.
    realised: Option<Realised>,
    /// θ* (predicted), θ̂ (iterate) and τ(θ̂).
    pub theta_star: Vec<f64>,
    pub theta: Vec<f64>,
    pub tau: Vec<f64>,
    active: Vec<bool>,
    res: Vec<f64>,
    diag: Vec<f64>,
    /// 1 / (diag + Σ w): the Jacobi preconditioner of the CG.
    inv_pre: Vec<f64>,
    x: Vec<f64>,
    pcg: PcgWork,
    /// Newton and total CG iterations of the last solve, and its largest residual.
    pub last_newton: usize,
    pub last_cg: usize,
    pub last_residual: f64,
}

/// The domain face on side `side` (0 low, 1 high) of axis `a` of the
/// boundary cell `ijk`.
fn side_face(grid: &Grid, ijk: [usize; 3], a: usize, side: usize) -> usize {
    let mut f = ijk;
    f[a] += side;
    grid.face(a, f[0], f[1], f[2])
}

impl Packing {
    /// `outlet[a][side]`: parcels leave through that domain face (not a
    /// wall, not periodic); `realised`: the solve will use the realised
    /// operator (`[stress] realised_operator`), whose arrays are only
    /// allocated then.
    pub fn new(
        grid: &Grid,
        cell_open: &[f64],
        face_open: &[Vec<f64>; 3],
        outlet: [[bool; 2]; 3],
        realised: bool,
    ) -> Self {
        let nc = grid.ncells();
        let face_offset = [0, grid.nfaces(0), grid.nfaces(0) + grid.nfaces(1)];
        let mut links = vec![[None; 6]; nc];
        let mut outlets = vec![0u8; nc];
        for (c, l) in links.iter_mut().enumerate() {
            if cell_open[c] <= 0.0 {
                continue;
            }
            let ijk = grid.cell_ijk(c);
            for a in 0..3 {
                let n = grid.n[a];
                for side in 0..2 {
                    let on_face = if side == 0 {
                        ijk[a] == 0
                    } else {
                        ijk[a] + 1 == n
                    };
                    if on_face
                        && outlet[a][side]
                        && !grid.periodic[a]
                        && face_open[a][side_face(grid, ijk, a, side)] > 0.0
                    {
                        outlets[c] |= 1 << (2 * a + side);
                    }
                    let (nb, face) = if side == 0 {
                        if ijk[a] > 0 {
                            let mut t = ijk;
                            t[a] -= 1;
                            (Some(t), ijk)
                        } else if grid.periodic[a] && n > 1 {
                            let mut t = ijk;
                            t[a] = n - 1;
                            (Some(t), ijk)
                        } else {
                            (None, ijk)
                        }
                    } else if ijk[a] + 1 < n {
                        let mut t = ijk;
                        t[a] += 1;
                        (Some(t), t)
                    } else if grid.periodic[a] && n > 1 {
                        let mut t = ijk;
                        t[a] = 0;
                        (Some(t), t)
                    } else {
                        (None, ijk)
                    };
                    if let Some(t) = nb {
                        let f = grid.face(a, face[0], face[1], face[2]);
                        let nbc = grid.cell(t[0], t[1], t[2]);
                        if face_open[a][f] > 0.0 && cell_open[nbc] > 0.0 {
                            l[2 * a + side] = Some(Link {
                                cell: nbc as u32,
                                face: (face_offset[a] + f) as u32,
                            });
                        }
                    }
                }
            }
        }
        let nf = face_offset[2] + grid.nfaces(2);
        let realised = realised.then(|| Realised::new(grid, &links, face_offset, nf, nc));
        Packing {
            links,
            outlets,
            ghost_w: vec![0.0; nc],
            face_offset,
            w: vec![0.0; nf],
            realised,
            theta_star: vec![0.0; nc],
            theta: vec![0.0; nc],
            tau: vec![0.0; nc],
            active: vec![false; nc],
            res: vec![0.0; nc],
            diag: vec![0.0; nc],
            inv_pre: vec![0.0; nc],
            x: vec![0.0; nc],
            pcg: PcgWork::new(nc),
            last_newton: 0,
            last_cg: 0,
            last_residual: 0.0,
        }
    }

    /// The predicted fraction θ* from θp^n and the face solids flux θpf ū_s.
    pub fn predict(
        &mut self,
        grid: &Grid,
        cell_open: &[f64],
        face_open: &[Vec<f64>; 3],
        theta_p: &[f64],
        theta_pf: &[Vec<f64>; 3],
        solids_vel: &[Vec<f64>; 3],
        dt: f64,
    ) {
        let (links, outlets) = (&self.links, &self.outlets);
        let off = self.face_offset;
        self.theta_star
            .par_iter_mut()
            .enumerate()
            .for_each(|(c, ts)| {
                if cell_open[c] <= 0.0 {
                    *ts = 0.0;
                    return;
                }
                let mut div = 0.0;
                let ijk = grid.cell_ijk(c);
                for a in 0..3 {
                    for side in 0..2 {
                        let f = if let Some(l) = links[c][2 * a + side] {
                            l.face as usize - off[a]
                        } else if outlets[c] & (1 << (2 * a + side)) != 0 {
                            side_face(grid, ijk, a, side)
                        } else {
                            continue;
                        };
                        let flux = face_open[a][f] * theta_pf[a][f] * solids_vel[a][f];
                        // Outward flux: + on the high face, − on the low face;
                        // nothing comes in through an outlet.
                        let out = if side == 1 { flux } else { -flux };
                        div += if links[c][2 * a + side].is_some() {
                            out
                        } else {
                            out.max(0.0)
                        } / grid.h[a];
                    }
                }
                *ts = (theta_p[c] - dt * div / cell_open[c]).clamp(0.0, 1.0 - 1e-9);
            });
        // Slivers: a cut cell a few per cent open holds a parcel or two, so
        // its θp is sampling noise; it takes the open-volume-weighted mean of
        // itself and its linked neighbours (cell merging for the stress).
        {
            let (ts, x) = (&self.theta_star, &mut self.x);
            x.par_iter_mut().enumerate().for_each(|(c, xc)| {
                let o = cell_open[c];
                if o <= 0.0 || o >= SMALL_CELL {
                    return;
                }
                let (mut num, mut den) = (o * ts[c], o);
                for l in links[c].iter().flatten() {
                    let nb = l.cell as usize;
                    num += cell_open[nb] * ts[nb];
                    den += cell_open[nb];
                }
                *xc = num / den;
            });
            let x = &self.x;
            self.theta_star
                .par_iter_mut()
                .enumerate()
                .for_each(|(c, t)| {
                    let o = cell_open[c];
                    if o > 0.0 && o < SMALL_CELL {
                        *t = x[c];
                    }
                });
        }
    }

    /// Solves for θ̂ and τ(θ̂), given θ* (from [`Packing::predict`]) and the
    /// cell mobility `mobility` = 1/(ρp (1 + Δt Dp)) [m³/kg·…] averaged over
    /// the parcels of each cell.
    pub fn solve(
        &mut self,
        grid: &Grid,
        cell_open: &[f64],
        face_open: &[Vec<f64>; 3],
        mobility: &[f64],
        dt: f64,
        st: &StressSpec,
    ) {
        let nc = grid.ncells();
        let act_min = ACTIVE_FRACTION * st.theta_cp;
        let dense = DENSE_FRACTION * st.theta_cp;
        self.last_newton = 0;
        self.last_cg = 0;
        self.last_residual = 0.0;
        let mut any = false;
        for c in 0..nc {
            self.active[c] = cell_open[c] > 0.0 && self.theta_star[c] >= act_min;
            any |= self.active[c] && self.theta_star[c] >= dense;
        }
        // Warm start: active cells start from the last solve's stress, θ̂ its
        // inverse; cells without one (τ = 0) from θ̂ = θ*, τ = τ(θ*). A resting
        // bed is compressed by about the same amount every step, so the last
        // stress nearly solves this step's equation (its residual is the
        // change of θ* since the last solve), while τ(θ*) overshoots it by the
        // whole compression: on ci_hopper_sand to 0.45 s the packing stage
        // took 14.1 s instead of 35.4 s, at the same discharge rate (0.0613
        // against 0.0610 kg/s). Inactive cells, which the solve leaves alone,
        // keep θ* exactly.
        {
            let (theta, tau, ts) = (&mut self.theta, &mut self.tau, &self.theta_star);
            let active = &self.active;
            tau.par_iter_mut()
                .zip(theta.par_iter_mut())
                .zip(ts.par_iter())
                .zip(active.par_iter())
                .for_each(|(((t, th), &star), &act)| {
                    if any && act && *t > 0.0 {
                        *th = harris_crighton::inverse(st, *t, star);
                    } else {
                        *th = star;
                        *t = harris_crighton::stress(st, star);
                    }
                });
        }
        if !any {
            return;
        }
        // Face coefficients.
        for a in 0..3 {
            let h2 = grid.h[a] * grid.h[a];
            let off = self.face_offset[a];
            for c in 0..nc {
                if let Some(l) = self.links[c][2 * a + 1] {
                    let f = l.face as usize - off;
                    let m = 0.5 * (mobility[c] + mobility[l.cell as usize]);
                    self.w[l.face as usize] = face_open[a][f] * dt * dt * m / h2;
                }
            }
        }
        if let Some(op) = self.realised.as_mut() {
            op.sw
                .par_iter_mut()
                .zip(self.w.par_iter())
                .zip(op.face_cells.par_iter())
                .for_each(|((s, w), fc)| *s = if fc[0] == NONE { 0.0 } else { w.sqrt() });
        }
        {
            let (outlets, ghost_w) = (&self.outlets, &mut self.ghost_w);
            ghost_w.par_iter_mut().enumerate().for_each(|(c, gw)| {
                *gw = 0.0;
                if outlets[c] == 0 {
                    return;
                }
                let ijk = grid.cell_ijk(c);
                for a in 0..3 {
                    for side in 0..2 {
                        if outlets[c] & (1 << (2 * a + side)) != 0 {
                            let f = side_face(grid, ijk, a, side);
                            *gw +=
                                face_open[a][f] * dt * dt * mobility[c] / (grid.h[a] * grid.h[a]);
                        }
                    }
                }
            });
        }
        for it in 1..=NEWTON_MAX_ITERATIONS {
            // Residual and the Jacobian's diagonal term open/τ'.
            let worst = self.residual(cell_open);
            self.last_residual = worst;
            if worst <= NEWTON_TOLERANCE {
                break;
            }
            self.last_newton = it;
            {
                let (diag, theta, active) = (&mut self.diag, &self.theta, &self.active);
                diag.par_iter_mut().enumerate().for_each(|(c, d)| {
                    *d = if active[c] {
                        cell_open[c] / harris_crighton::stress_derivative(st, theta[c])
                    } else {
                        0.0
                    };
                });
            }
            self.last_cg += self.cg();
            // Update τ, then θ = θ(τ).
            let (x, tau, theta, active) = (&self.x, &mut self.tau, &mut self.theta, &self.active);
            tau.par_iter_mut()
                .zip(theta.par_iter_mut())
                .enumerate()
                .for_each(|(c, (t, th))| {
                    if !active[c] {
                        return;
                    }
                    let new = (*t + x[c]).max(MAX_DECREASE * *t);
                    *th = harris_crighton::inverse(st, new, *th);
                    *t = harris_crighton::stress(st, *th);
                });
        }
    }

    /// max |F_c| / open_c over the cells, of `res`.
    fn worst_residual(&self, cell_open: &[f64]) -> f64 {
        self.res
            .iter()
            .zip(cell_open)
            .map(|(r, o)| if *o > 0.0 { r.abs() / o } else { 0.0 })
            .fold(0.0, f64::max)
    }

    /// F_c = open_c (θ̂_c − θ*_c) + ghost_c τ_c + Σ w (τ_c − τ_nb) on active
    /// cells, into `res` (zero elsewhere); with the realised operator its
    /// (L τ)_c in place of the sum. Returns max |F_c| / open_c.
    fn residual(&mut self, cell_open: &[f64]) -> f64 {
        if let Some(op) = self.realised.as_mut() {
            op.apply(&self.links, &self.active, &self.tau, false);
        }
        let lt = self.realised.as_ref().map(|op| &op.out);
        let (links, w, tau, theta, ts, active) = (
            &self.links,
            &self.w,
            &self.tau,
            &self.theta,
            &self.theta_star,
            &self.active,
        );
        let gw = &self.ghost_w;
        self.res.par_iter_mut().enumerate().for_each(|(c, r)| {
            if !active[c] {
                *r = 0.0;
                return;
            }
            let mut f = cell_open[c] * (theta[c] - ts[c]) + gw[c] * tau[c];
            if let Some(lt) = lt {
                f += lt[c];
            } else {
                for l in links[c].iter().flatten() {
                    f += w[l.face as usize] * (tau[c] - tau[l.cell as usize]);
                }
            }
            *r = f;
        });
        self.worst_residual(cell_open)
    }

    /// y = (diag + L) x over active cells (x = 0 on inactive ones).
    fn apply(
        links: &[[Option<Link>; 6]],
        w: &[f64],
        gw: &[f64],
        diag: &[f64],
        active: &[bool],
        x: &[f64],
        y: &mut [f64],
    ) {
        y.par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(c, yc)| {
                if !active[c] {
                    *yc = 0.0;
                    return;
                }
                let mut acc = (diag[c] + gw[c]) * x[c];
                for l in links[c].iter().flatten() {
                    let nb = l.cell as usize;
                    let xn = if active[nb] { x[nb] } else { 0.0 };
                    acc += w[l.face as usize] * (x[c] - xn);
                }
                *yc = acc;
            });
    }

    /// Jacobi-PCG for (diag + ghost + L) x = −res (L the 7-point or the
    /// realised operator); returns the iterations. `res` is negated in place
    /// to serve as the right-hand side (the next Newton iteration computes
    /// it afresh).
    fn cg(&mut self) -> usize {
        let (links, w, diag, active) = (&self.links, &self.w, &self.diag, &self.active);
        let gw = &self.ghost_w;
        match &self.realised {
            Some(op) => jacobi(&mut self.inv_pre, links, diag, gw, |f| {
                op.t_diag[f] * op.sw[f] * op.sw[f]
            }),
            None => jacobi(&mut self.inv_pre, links, diag, gw, |f| w[f]),
        }
        self.res
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .for_each(|f| *f = -*f);
        let inv = &self.inv_pre;
        let mut realised = self.realised.as_mut();
        let out = pcg(
            |s, q| match realised.as_deref_mut() {
                Some(op) => {
                    op.apply(links, active, s, true);
                    let lt = &op.out;
                    q.par_iter_mut()
                        .with_min_len(MIN_LEN)
                        .enumerate()
                        .for_each(|(c, y)| {
                            *y = if active[c] {
                                (diag[c] + gw[c]) * s[c] + lt[c]
                            } else {
                                0.0
                            };
                        });
                }
                None => Self::apply(links, w, gw, diag, active, s, q),
            },
            |r, z| {
                z.par_iter_mut()
                    .with_min_len(MIN_LEN)
                    .enumerate()
                    .for_each(|(c, z)| *z = r[c] * inv[c])
            },
            &self.res,
            &mut self.x,
            &mut self.pcg,
            CG_TOLERANCE,
            CG_MAX_ITERATIONS,
        );
        out.iterations
    }
}

impl Packing {
    /// Checkpoint state (see [`crate::state`]): the last solve's results.
    /// The links and face offsets are built from the open fractions by
    /// [`Packing::new`]; everything else is scratch that each solve rewrites
    /// before reading it (the face coefficients of every link included).
    pub fn save_state(&self, wr: &mut StateWriter) -> std::io::Result<()> {
        // Destructured so that a new field cannot be forgotten here.
        let Packing {
            links: _,
            outlets: _,
            ghost_w: _,
            face_offset: _,
            w: _,
            realised: _,
            theta_star,
            theta,
            tau,
            active: _,
            res: _,
            diag: _,
            inv_pre: _,
            x: _,
            pcg: _,
            last_newton,
            last_cg,
            last_residual,
        } = self;
        wr.tag("PACKING")?;
        wr.f64s(theta_star)?;
        wr.f64s(theta)?;
        wr.f64s(tau)?;
        wr.usize(*last_newton)?;
        wr.usize(*last_cg)?;
        wr.f64(*last_residual)
    }

    /// Reads what [`Packing::save_state`] wrote into a solve built by
    /// [`Packing::new`] on the restored open fractions.
    pub fn restore_state(&mut self, rd: &mut StateReader) -> StateResult<()> {
        rd.tag("PACKING")?;
        rd.f64s_same(&mut self.theta_star, "predicted solids fraction")?;
        rd.f64s_same(&mut self.theta, "end-of-step solids fraction")?;
        rd.f64s_same(&mut self.tau, "implicit particle stress")?;
        self.last_newton = rd.usize()?;
        self.last_cg = rd.usize()?;
        self.last_residual = rd.f64()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> StressSpec {
        StressSpec {
            ps: 10.0,
            beta: 3.0,
            theta_cp: 0.6,
            epsilon: 1e-7,
            one_sided: false,
            realised_operator: false,
        }
    }

    fn column(n: usize) -> (Grid, Vec<f64>, [Vec<f64>; 3]) {
        let g = Grid::new(
            [0.0; 3],
            [0.01, 0.01, 0.01 * n as f64],
            [1, 1, n],
            [false; 3],
        );
        let open = vec![1.0; g.ncells()];
        let fo = [
            vec![1.0; g.nfaces(0)],
            vec![1.0; g.nfaces(1)],
            vec![1.0; g.nfaces(2)],
        ];
        (g, open, fo)
    }

    /// An over-packed layer relaxes below close pack, conserving solids
    /// volume (the discrete diffusion has no flux through the walls), and the
    /// result satisfies the discrete equation.
    #[test]
    fn over_packed_column_relaxes_and_conserves_volume() {
        let (g, open, fo) = column(8);
        let st = spec();
        let mut pk = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
        let theta0 = [0.7, 0.65, 0.55, 0.4, 0.1, 0.05, 0.02, 0.01];
        pk.theta_star.copy_from_slice(&theta0);
        let mob = vec![1.0 / 2500.0; 8];
        pk.solve(&g, &open, &fo, &mob, 1e-2, &st);
        let before: f64 = theta0.iter().sum();
        let after: f64 = pk.theta.iter().sum();
        approx::assert_relative_eq!(before, after, max_relative = 1e-8);
        assert!(pk.last_residual <= NEWTON_TOLERANCE, "{}", pk.last_residual);
        for &t in &pk.theta {
            assert!(t < st.theta_cp, "{:?}", pk.theta);
        }
        // Monotone: the profile still decreases upwards.
        for k in 1..8 {
            assert!(pk.theta[k] <= pk.theta[k - 1] + 1e-12, "{:?}", pk.theta);
        }
    }

    /// The warm start: a resting layer whose prediction θ* is 1e-5 above the
    /// last solve's (a bed compressed by about the same amount every step)
    /// starts from the last stress, reaches the same solution as a cold start to the
    /// Newton tolerance, in fewer iterations, and keeps the solids volume.
    /// Reference: the discrete equation has one solution; the start only
    /// changes the path to it.
    #[test]
    fn warm_start_reaches_the_same_solution_in_fewer_iterations() {
        let (g, open, fo) = column(8);
        let st = spec();
        let mob = vec![1.0 / 2500.0; 8];
        let mut warm = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
        warm.theta_star
            .copy_from_slice(&[0.7, 0.65, 0.55, 0.4, 0.1, 0.05, 0.02, 0.01]);
        warm.solve(&g, &open, &fo, &mob, 1e-2, &st);
        // The next step's prediction: nearly the same (a resting layer is
        // compressed by about the same amount every step), here by 1e-5 more.
        let next: Vec<f64> = warm
            .theta_star
            .iter()
            .map(|t| if *t > 0.3 { t + 1e-5 } else { *t })
            .collect();
        warm.theta_star.copy_from_slice(&next);
        warm.solve(&g, &open, &fo, &mob, 1e-2, &st);
        let mut cold = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
        cold.theta_star.copy_from_slice(&next);
        cold.solve(&g, &open, &fo, &mob, 1e-2, &st);
        assert!(
            warm.last_newton < cold.last_newton,
            "{} vs {}",
            warm.last_newton,
            cold.last_newton
        );
        assert!(
            warm.last_residual <= NEWTON_TOLERANCE,
            "{}",
            warm.last_residual
        );
        for (w, c) in warm.theta.iter().zip(&cold.theta) {
            approx::assert_abs_diff_eq!(w, c, epsilon = 1e-8);
        }
        let before: f64 = next.iter().sum();
        approx::assert_relative_eq!(before, warm.theta.iter().sum::<f64>(), max_relative = 1e-8);
    }

    /// An outlet below a packed column does not hold it: the solids that the
    /// face flux carries out leave θ* (exact bookkeeping: the predicted
    /// volume is the old one minus Δt × the outflow), and the stress pushes
    /// material out through the outlet (ghost τ = 0), so the solved column
    /// holds less than θ* and its bottom stress is below that of the same
    /// column on a wall. Reference: the discrete equation of the module
    /// documentation with the ghost term; a wall keeps the volume (previous
    /// test).
    #[test]
    fn an_outlet_lets_a_packed_column_out() {
        let (g, open, fo) = column(4);
        let st = spec();
        let mut tpf = [vec![0.0; 4], vec![0.0; 4], vec![0.0; g.nfaces(2)]];
        let mut us = tpf.clone();
        tpf[2].iter_mut().for_each(|t| *t = 0.59);
        us[2].iter_mut().for_each(|u| *u = -0.1);
        let tp = [0.59, 0.59, 0.59, 0.3];
        let dt = 1e-3;
        let mob = vec![1.0 / 2500.0; 4];
        let mut outlet = [[false; 2]; 3];
        outlet[2][0] = true;
        let mut wall = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
        let mut out = Packing::new(&g, &open, &fo, outlet, false);
        for pk in [&mut wall, &mut out] {
            pk.predict(&g, &open, &fo, &tp, &tpf, &us, dt);
            pk.solve(&g, &open, &fo, &mob, dt, &st);
            assert!(pk.last_residual <= NEWTON_TOLERANCE, "{}", pk.last_residual);
        }
        let sum = |v: &[f64]| v.iter().sum::<f64>();
        // θ*: the wall keeps the volume; the outlet loses Δt θpf |u| / h.
        approx::assert_relative_eq!(sum(&wall.theta_star), sum(&tp), max_relative = 1e-12);
        let lost = dt * 0.59 * 0.1 / g.h[2];
        approx::assert_relative_eq!(sum(&out.theta_star), sum(&tp) - lost, max_relative = 1e-12);
        // The solve pushes more out through the outlet, and never in.
        assert!(sum(&out.theta) < sum(&out.theta_star));
        assert!(
            out.tau[0] < wall.tau[0],
            "{} vs {}",
            out.tau[0],
            wall.tau[0]
        );
    }

    /// A sliver (a cut cell under `SMALL_CELL` open) takes the open-volume
    /// weighted mean θ* of itself and its linked neighbours; other cells keep
    /// their own. Reference: the merging rule of `Packing::predict`.
    #[test]
    fn a_sliver_takes_the_merged_prediction() {
        let (g, mut open, fo) = column(3);
        open[2] = 0.05;
        let mut pk = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
        let tp = [0.6, 0.62, 0.2];
        let zero = [vec![0.0; 3], vec![0.0; 3], vec![0.0; g.nfaces(2)]];
        pk.predict(&g, &open, &fo, &tp, &zero, &zero, 1e-3);
        assert_eq!(&pk.theta_star[..2], &tp[..2]);
        let merged = (0.05 * 0.2 + 1.0 * 0.62) / 1.05;
        approx::assert_relative_eq!(pk.theta_star[2], merged, max_relative = 1e-14);
    }

    /// With no dense cell the solve does nothing: τ = τ(θ*).
    #[test]
    fn dilute_cells_are_left_alone() {
        let (g, open, fo) = column(4);
        let st = spec();
        let mut pk = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
        pk.theta_star.copy_from_slice(&[0.05, 0.02, 0.0, 0.01]);
        pk.solve(&g, &open, &fo, &[1e-3; 4], 1e-3, &st);
        assert_eq!(pk.last_newton, 0);
        assert_eq!(pk.theta, pk.theta_star);
    }

    /// The predicted fraction moves solids with the face flux and conserves them.
    #[test]
    fn prediction_is_conservative() {
        let (g, open, fo) = column(4);
        let mut pk = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
        let tp = [0.5, 0.5, 0.2, 0.0];
        let mut tpf = [vec![0.0; 4], vec![0.0; 4], vec![0.0; g.nfaces(2)]];
        let mut us = tpf.clone();
        for f in 1..3 {
            tpf[2][f] = 0.4;
            us[2][f] = -0.01;
        }
        pk.predict(&g, &open, &fo, &tp, &tpf, &us, 0.1);
        let s0: f64 = tp.iter().sum();
        let s1: f64 = pk.theta_star.iter().sum();
        approx::assert_relative_eq!(s0, s1, max_relative = 1e-12);
        // The bottom cell gains what crosses face 1: 0.1 × 0.4 × 0.01 / 0.01.
        approx::assert_relative_eq!(pk.theta_star[0], 0.5 + 0.04, max_relative = 1e-12);
    }
}
