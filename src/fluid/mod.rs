//! The fluid: volume-averaged incompressible Navier–Stokes on the staggered
//! grid (method.md E1, E2), advanced by a projection (SIMPLE-family pressure
//! correction) with the interphase drag implicit.
//!
//! Momentum of face `f` along axis `a` (per unit volume):
//!
//! ```text
//! ρ (θf u − θf° u°)/Δt = −θf ∂p/∂x_a − β (u − X̄) + θf ρ g_a + C + V
//! ```
//!
//! `β = Σ w np mp D'/Ω` and `β X̄` come from the parcels (`beta`, `src`),
//! `D' = Dp/(1 + Δt Dp)` is the drag coefficient of the implicit parcel
//! update E6, so that the drag momentum the fluid loses is exactly what the
//! parcels gain. Each phase feels its own share of the pressure gradient:
//! the fluid `θf ∇p` at its faces, each parcel `Vp ∇p` interpolated to it
//! (the two-fluid form of E2–E3). The alternative of E2 as written — the
//! full `∇p` on the fluid minus the parcels' pressure force deposited back —
//! is the same for smooth fields, but trilinear interpolation followed by
//! deposition filters out a face-to-face (checkerboard) pressure mode, which
//! the fluid then feels fully while the parcels do not feel it at all: in a
//! dense bed in a gas that mode grew without bound (a 1-D bed of sand in air
//! blew up within 50 steps at Δt = 0.1 ms; it is at rest in this form).
//!
//! Convection `C` (first-order upwind, conservative) and viscosity `V`
//! (conservative Laplacian, no-slip or free-slip at walls) are explicit, so
//! the momentum operator is diagonal. Continuity is that of the mixture
//! volume flux, `∇·((θf + C) u + S) = 0`, with the solids' face flux written
//! as `C u + S` in terms of the new fluid velocity (the implicit parcel update
//! is linear in it); the correction `u = û − d (θf + C) ∇p'`,
//! `d = 1/(ρθf/Δt + β)`, includes the parcels' reaction to the new pressure,
//! and the pressure operator their own response to it (`solids_mobility`).
//! It is solved for `p'` by conjugate gradients preconditioned with one
//! aggregation-multigrid V-cycle ([`multigrid`]; Jacobi on grids too small
//! to coarsen).

pub mod linalg;
pub mod multigrid;
mod state;

use crate::grid::Grid;
use crate::scene::{Boundary, FluidSpec, Vec3, WallSlip};
use linalg::{pcg, PcgWork, Reducer, MIN_LEN};
use rayon::prelude::*;

/// Smallest fluid fraction used in the fluid operators [-].
pub const THETA_F_FLOOR: f64 = 0.05;

/// Why the fluid step failed.
#[derive(Debug, Clone, PartialEq)]
pub enum FluidError {
    PressureNotConverged {
        iterations: usize,
        residual: f64,
        tolerance: f64,
    },
    NonFinite {
        what: &'static str,
        index: usize,
    },
}

impl std::fmt::Display for FluidError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FluidError::PressureNotConverged { iterations, residual, tolerance } => write!(
                f,
                "pressure solve did not converge: relative residual {residual:.3e} after {iterations} iterations (tolerance {tolerance:.1e})"
            ),
            FluidError::NonFinite { what, index } => write!(f, "non-finite {what} at index {index}"),
        }
    }
}

/// Fluid state and the work arrays of its step.
#[derive(Debug, Clone)]
pub struct Fluid {
    pub rho: f64,
    pub mu: f64,
    pub slip: WallSlip,
    pub bc: [[Boundary; 2]; 3],
    /// Face velocities per axis [m/s] (interstitial).
    pub u: [Vec<f64>; 3],
    /// Cell pressure [Pa].
    pub p: Vec<f64>,
    /// Cell fluid fraction.
    pub theta_f: Vec<f64>,
    /// Face fluid fraction, now and at the previous step.
    pub theta_ff: [Vec<f64>; 3],
    pub theta_ff_old: [Vec<f64>; 3],
    /// Implicit drag coefficient per face [kg/(m³ s)], set by the parcels.
    pub beta: [Vec<f64>; 3],
    /// Explicit parcel source β X̄ per face [N/m³], set by the parcels.
    pub src: [Vec<f64>; 3],
    /// The solids volume flux through each face at the end of the step,
    /// written as `solids_coef · u_f + solids_flux` in terms of the new fluid
    /// velocity (the implicit parcel update E6 is linear in it), set by the
    /// parcels: `solids_coef` = Σ w Vp Δt D'/Ω [-], `solids_flux` =
    /// Σ w Vp (1 − Δt D')(up + Δt a)/Ω [m/s]. The pressure correction makes
    /// the *mixture* volume flux divergence-free with them, so the fluid
    /// sees this step's parcel motion rather than the previous step's.
    pub solids_coef: [Vec<f64>; 3],
    pub solids_flux: [Vec<f64>; 3],
    /// How the solids flux answers the pressure correction: the parcels feel
    /// the *new* pressure gradient (E6: −∇p^{n+1}/ρp), so their flux changes
    /// by −`solids_mobility` ∇p', `solids_mobility` = Σ w Vp (1 − Δt D') Δt / (ρp Ω)
    /// [m³ s/kg], set by the parcels.
    pub solids_mobility: [Vec<f64>; 3],
    /// The pressure gradient before this step's correction [Pa/m]: the parcels
    /// add −(∇p^{n+1} − ∇p^n)/ρp to what they were given with ∇p^n.
    pub grad_p_old: [Vec<f64>; 3],
    /// Pressure gradient at faces [Pa/m] (kept for the parcels).
    pub grad_p: [Vec<f64>; 3],
    uhat: [Vec<f64>; 3],
    d: [Vec<f64>; 3],
    kf: [Vec<f64>; 3],
    rhs: Vec<f64>,
    pp: Vec<f64>,
    pcg: PcgWork,
    diag: Vec<f64>,
    /// The pressure solve's multigrid preconditioner.
    mg: multigrid::Multigrid,
    red: Reducer,
    /// Iterations and final relative residual of the last pressure solve.
    pub last_iterations: usize,
    pub last_residual: f64,
    /// Wall time of the last pressure solve [s].
    pub pressure_seconds_last: f64,
}

/// The fields a fluid step overwrites and later steps read (the velocity,
/// the pressure and its gradients), so that a step can be taken again from
/// the same state. The buffers are kept: after the first save no
/// allocation.
#[derive(Debug, Clone, Default)]
pub struct FluidSnapshot {
    u: [Vec<f64>; 3],
    p: Vec<f64>,
    grad_p: [Vec<f64>; 3],
    grad_p_old: [Vec<f64>; 3],
}

impl FluidSnapshot {
    /// Copies `f`'s state into the snapshot.
    pub fn save(&mut self, f: &Fluid) {
        // `Vec::clone_from` reuses the buffer.
        for a in 0..3 {
            self.u[a].clone_from(&f.u[a]);
            self.grad_p[a].clone_from(&f.grad_p[a]);
            self.grad_p_old[a].clone_from(&f.grad_p_old[a]);
        }
        self.p.clone_from(&f.p);
    }

    /// Puts the saved state back into `f` (the fluid it was saved from).
    pub fn restore(&self, f: &mut Fluid) {
        for a in 0..3 {
            f.u[a].copy_from_slice(&self.u[a]);
            f.grad_p[a].copy_from_slice(&self.grad_p[a]);
            f.grad_p_old[a].copy_from_slice(&self.grad_p_old[a]);
        }
        f.p.copy_from_slice(&self.p);
    }
}

/// Is face `i` (along its own axis, 0..=n) an unknown of the fluid solve?
#[inline]
pub fn face_is_unknown(bc: &[[Boundary; 2]; 3], axis: usize, i: usize, n: usize) -> bool {
    if i > 0 && i < n {
        return true;
    }
    let side = if i == 0 { 0 } else { 1 };
    match bc[axis][side] {
        Boundary::Periodic => i == 0,
        Boundary::PressureOutlet { .. } => true,
        Boundary::Wall | Boundary::VelocityInlet { .. } => false,
    }
}

/// Copies face 0 onto its alias, face n, along periodic axis `a`.
pub fn sync_periodic_faces(grid: &Grid, a: usize, field: &mut [f64]) {
    let d = grid.face_dims(a);
    let n = grid.n[a];
    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
    for kc in 0..d[c] {
        for kb in 0..d[b] {
            let mut lo = [0; 3];
            lo[b] = kb;
            lo[c] = kc;
            let mut hi = lo;
            hi[a] = n;
            field[grid.face(a, hi[0], hi[1], hi[2])] = field[grid.face(a, lo[0], lo[1], lo[2])];
        }
    }
}

/// What the pressure-correction operator couples a cell to across one of
/// its faces: the single description of the boundaries that the operator
/// (its general path), the Jacobi diagonal and the multigrid's finest level
/// all read.
#[derive(Clone, Copy)]
enum Across {
    /// A cell of the grid (the periodic image past an end), through `face`.
    Cell { face: usize, cell: usize },
    /// A pressure outlet: `p' = 0` beyond `face`.
    Outlet { face: usize },
    /// A wall, or a periodic axis one cell long (the cell is its own image:
    /// no coupling).
    Closed,
}

/// The ends of one axis as the pressure-correction operator sees them.
#[derive(Clone, Copy)]
struct AxisEnds {
    /// Cells along the axis.
    n: usize,
    /// The index step along the axis: the same for the cells and for the
    /// faces normal to it (whose lattice only grows along the axis).
    stride: usize,
    periodic: bool,
    /// The low / high end is a pressure outlet.
    outlet: [bool; 2],
}

impl AxisEnds {
    fn of(grid: &Grid, bc: &[[Boundary; 2]; 3]) -> [AxisEnds; 3] {
        let stride = [1, grid.n[0], grid.n[0] * grid.n[1]];
        [0, 1, 2].map(|a| AxisEnds {
            n: grid.n[a],
            stride: stride[a],
            periodic: matches!(bc[a][0], Boundary::Periodic),
            outlet: [0, 1].map(|s| matches!(bc[a][s], Boundary::PressureOutlet { .. })),
        })
    }

    /// [`Across`] the face on `side` (0 low, 1 high) of cell `c`, the
    /// `ia`-th along this axis, whose low face on it is `f_lo`.
    #[inline(always)]
    fn across(&self, ia: usize, c: usize, f_lo: usize, side: usize) -> Across {
        let (n, s) = (self.n, self.stride);
        if side == 0 && ia > 0 {
            Across::Cell {
                face: f_lo,
                cell: c - s,
            }
        } else if side == 1 && ia + 1 < n {
            Across::Cell {
                face: f_lo + s,
                cell: c + s,
            }
        } else if self.periodic {
            // The image at the other end; face n is the alias of face 0.
            match (n > 1, side) {
                (false, _) => Across::Closed,
                (true, 0) => Across::Cell {
                    face: f_lo,
                    cell: c + (n - 1) * s,
                },
                (true, _) => Across::Cell {
                    face: f_lo - (n - 1) * s,
                    cell: c - (n - 1) * s,
                },
            }
        } else if self.outlet[side] {
            Across::Outlet {
                face: f_lo + side * s,
            }
        } else {
            Across::Closed
        }
    }
}

impl Fluid {
    pub fn new(grid: &Grid, spec: &FluidSpec, bc: [[Boundary; 2]; 3], gravity: Vec3) -> Self {
        let nc = grid.ncells();
        let faces = |v: f64| {
            [
                vec![v; grid.nfaces(0)],
                vec![v; grid.nfaces(1)],
                vec![v; grid.nfaces(2)],
            ]
        };
        let mut f = Fluid {
            rho: spec.density,
            mu: spec.viscosity,
            slip: spec.wall_slip,
            bc,
            u: faces(0.0),
            p: vec![0.0; nc],
            theta_f: vec![1.0; nc],
            theta_ff: faces(1.0),
            theta_ff_old: faces(1.0),
            beta: faces(0.0),
            src: faces(0.0),
            solids_coef: faces(0.0),
            solids_flux: faces(0.0),
            solids_mobility: faces(0.0),
            grad_p_old: faces(0.0),
            grad_p: faces(0.0),
            uhat: faces(0.0),
            d: faces(0.0),
            kf: faces(0.0),
            rhs: vec![0.0; nc],
            pp: vec![0.0; nc],
            pcg: PcgWork::new(nc),
            diag: vec![0.0; nc],
            mg: multigrid::Multigrid::new(
                grid.n,
                [0, 1, 2].map(|a| matches!(bc[a][0], Boundary::Periodic)),
            ),
            red: Reducer::default(),
            last_iterations: 0,
            last_residual: 0.0,
            pressure_seconds_last: 0.0,
        };
        for a in 0..3 {
            for fi in 0..grid.nfaces(a) {
                let ijk = grid.face_ijk(a, fi);
                if face_is_unknown(&bc, a, ijk[a], grid.n[a]) {
                    f.u[a][fi] = spec.initial_velocity[a];
                }
            }
        }
        f.apply_fixed_faces(grid);
        f.sync_periodic(grid);
        f.init_hydrostatic(grid, gravity);
        f
    }

    /// Hydrostatic pressure of the fluid alone, referenced to the first
    /// pressure outlet, or to a zero volume average in a closed domain.
    fn init_hydrostatic(&mut self, grid: &Grid, g: Vec3) {
        let rho = self.rho;
        let mut reference: Option<(Vec3, f64)> = None;
        'outer: for a in 0..3 {
            for s in 0..2 {
                if let Boundary::PressureOutlet { pressure } = self.bc[a][s] {
                    let mut x = grid.origin;
                    let hi = grid.max_corner();
                    for b in 0..3 {
                        x[b] = 0.5 * (grid.origin[b] + hi[b]);
                    }
                    x[a] = if s == 0 { grid.origin[a] } else { hi[a] };
                    reference = Some((x, pressure));
                    break 'outer;
                }
            }
        }
        let periodic_g = (0..3).any(|a| matches!(self.bc[a][0], Boundary::Periodic) && g[a] != 0.0);
        for c in 0..grid.ncells() {
            let x = grid.cell_centre(grid.cell_ijk(c));
            let mut v = 0.0;
            for a in 0..3 {
                if !(matches!(self.bc[a][0], Boundary::Periodic) && periodic_g) {
                    v += rho * g[a] * x[a];
                }
            }
            self.p[c] = v;
        }
        match reference {
            Some((x, p0)) => {
                let v0: f64 = (0..3).map(|a| rho * g[a] * x[a]).sum();
                self.p.iter_mut().for_each(|p| *p += p0 - v0);
            }
            None => {
                let m = self.red.sum(&self.p) / grid.ncells() as f64;
                self.p.iter_mut().for_each(|p| *p -= m);
            }
        }
        self.update_pressure_gradient(grid);
    }

    /// Keeps face n equal to face 0 on periodic axes.
    pub fn sync_periodic(&mut self, grid: &Grid) {
        for a in 0..3 {
            if matches!(self.bc[a][0], Boundary::Periodic) {
                sync_periodic_faces(grid, a, &mut self.u[a]);
                sync_periodic_faces(grid, a, &mut self.grad_p[a]);
            }
        }
    }

    /// Sets wall faces to zero and inlet faces to the prescribed flux.
    fn apply_fixed_faces(&mut self, grid: &Grid) {
        for a in 0..3 {
            let n = grid.n[a];
            for s in 0..2 {
                let i = if s == 0 { 0 } else { n };
                if face_is_unknown(&self.bc, a, i, n) || matches!(self.bc[a][s], Boundary::Periodic)
                {
                    continue;
                }
                let sign = if s == 0 { 1.0 } else { -1.0 };
                let vel = match self.bc[a][s] {
                    Boundary::VelocityInlet { velocity } => sign * velocity,
                    _ => 0.0,
                };
                let d = grid.face_dims(a);
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                for kc in 0..d[c] {
                    for kb in 0..d[b] {
                        let mut ijk = [0; 3];
                        ijk[a] = i;
                        ijk[b] = kb;
                        ijk[c] = kc;
                        let f = grid.face(a, ijk[0], ijk[1], ijk[2]);
                        // Superficial inlet velocity → interstitial.
                        self.u[a][f] = vel / self.theta_ff[a][f].max(THETA_F_FLOOR);
                    }
                }
            }
        }
    }

    /// Cell on the high side of face `ijk` (along `a`) and on its low side,
    /// with periodic wrap; `None` outside a non-periodic domain.
    #[inline]
    fn face_cells(&self, grid: &Grid, a: usize, ijk: [usize; 3]) -> (Option<usize>, Option<usize>) {
        let n = grid.n[a];
        let periodic = matches!(self.bc[a][0], Boundary::Periodic);
        let hi = if ijk[a] < n {
            Some(ijk)
        } else if periodic {
            let mut t = ijk;
            t[a] = 0;
            Some(t)
        } else {
            None
        };
        let lo = if ijk[a] > 0 {
            let mut t = ijk;
            t[a] -= 1;
            Some(t)
        } else if periodic {
            let mut t = ijk;
            t[a] = n - 1;
            Some(t)
        } else {
            None
        };
        (
            lo.map(|t| grid.cell(t[0], t[1], t[2])),
            hi.map(|t| grid.cell(t[0], t[1], t[2])),
        )
    }

    /// Pressure at the boundary face if it is an outlet.
    #[inline]
    fn outlet_pressure(&self, a: usize, side: usize) -> Option<f64> {
        match self.bc[a][side] {
            Boundary::PressureOutlet { pressure } => Some(pressure),
            _ => None,
        }
    }

    /// ∂p/∂x_a at every face (0 on fixed faces).
    pub fn update_pressure_gradient(&mut self, grid: &Grid) {
        for a in 0..3 {
            let n = grid.n[a];
            let h = grid.h[a];
            let bc = self.bc;
            let mut gp = std::mem::take(&mut self.grad_p[a]);
            let p = &self.p;
            let this = &*self;
            gp.par_iter_mut().enumerate().for_each(|(f, g)| {
                let ijk = grid.face_ijk(a, f);
                *g = 0.0;
                if !face_is_unknown(&bc, a, ijk[a], n) && !matches!(bc[a][0], Boundary::Periodic) {
                    return;
                }
                match this.face_cells(grid, a, ijk) {
                    (Some(lo), Some(hi)) => *g = (p[hi] - p[lo]) / h,
                    (None, Some(hi)) => {
                        if let Some(pb) = this.outlet_pressure(a, 0) {
                            *g = (p[hi] - pb) / (0.5 * h);
                        }
                    }
                    (Some(lo), None) => {
                        if let Some(pb) = this.outlet_pressure(a, 1) {
                            *g = (pb - p[lo]) / (0.5 * h);
                        }
                    }
                    (None, None) => {}
                }
            });
            self.grad_p[a] = gp;
        }
    }

    /// Explicit convection + viscosity of face `f` along `a` [N/m³].
    fn explicit_terms(&self, grid: &Grid, a: usize, ijk: [usize; 3]) -> f64 {
        let rho = self.rho;
        let mu = self.mu;
        let u = &self.u[a];
        let ua = |t: [usize; 3]| u[grid.face(a, t[0], t[1], t[2])];
        let f = grid.face(a, ijk[0], ijk[1], ijk[2]);
        let u0 = u[f];
        let mut e = 0.0;
        // Along the face's own axis: fluxes at the cell centres on either side.
        {
            let n = grid.n[a];
            let h = grid.h[a];
            let periodic = matches!(self.bc[a][0], Boundary::Periodic);
            let (clo, chi) = self.face_cells(grid, a, ijk);
            let mut up = ijk;
            up[a] += 1;
            let mut dn = ijk;
            let have_dn = if ijk[a] > 0 {
                dn[a] -= 1;
                true
            } else if periodic {
                dn[a] = n - 1;
                true
            } else {
                false
            };
            if up[a] > n {
                return 0.0;
            }
            let u_up = ua(up);
            if let (Some(chi), true) = (chi, have_dn) {
                let clo = clo.unwrap();
                let u_dn = ua(dn);
                let th_hi = self.theta_f[chi].max(THETA_F_FLOOR);
                let th_lo = self.theta_f[clo].max(THETA_F_FLOOR);
                let f_hi = rho * th_hi * 0.5 * (u0 + u_up);
                let f_lo = rho * th_lo * 0.5 * (u_dn + u0);
                let c_hi = if f_hi > 0.0 { f_hi * u0 } else { f_hi * u_up };
                let c_lo = if f_lo > 0.0 { f_lo * u_dn } else { f_lo * u0 };
                e -= (c_hi - c_lo) / h;
                e += mu * (th_hi * (u_up - u0) - th_lo * (u0 - u_dn)) / (h * h);
            } else {
                return 0.0;
            }
        }
        // Across the other two axes: fluxes through the edges of the control volume.
        for b in [(a + 1) % 3, (a + 2) % 3] {
            let nb = grid.n[b];
            let h = grid.h[b];
            let periodic_b = matches!(self.bc[b][0], Boundary::Periodic);
            let th0 = self.theta_ff[a][f].max(THETA_F_FLOOR);
            // Low-a and high-a cells of this a-face, along a (for the b-face velocities).
            let n_a = grid.n[a];
            let a_lo = if ijk[a] > 0 { ijk[a] - 1 } else { n_a - 1 };
            let a_hi = if ijk[a] < n_a { ijk[a] } else { 0 };
            for (sgn, side) in [(1.0f64, 1usize), (-1.0, 0)] {
                // Neighbour a-face across the edge, and the b-face index of the edge.
                let (nbr, edge_b): (Option<[usize; 3]>, usize) = if side == 1 {
                    let mut t = ijk;
                    if ijk[b] + 1 < nb {
                        t[b] += 1;
                        (Some(t), ijk[b] + 1)
                    } else if periodic_b {
                        t[b] = 0;
                        (Some(t), nb)
                    } else {
                        (None, nb)
                    }
                } else {
                    let mut t = ijk;
                    if ijk[b] > 0 {
                        t[b] -= 1;
                        (Some(t), ijk[b])
                    } else if periodic_b {
                        t[b] = nb - 1;
                        (Some(t), 0)
                    } else {
                        (None, 0)
                    }
                };
                // Edge velocity along b: mean of the two b-faces at the edge.
                let mut t1 = ijk;
                t1[a] = a_lo;
                t1[b] = edge_b;
                let mut t2 = ijk;
                t2[a] = a_hi;
                t2[b] = edge_b;
                let vb = 0.5
                    * (self.u[b][grid.face(b, t1[0], t1[1], t1[2])]
                        + self.u[b][grid.face(b, t2[0], t2[1], t2[2])]);
                match nbr {
                    Some(t) => {
                        let fn_ = grid.face(a, t[0], t[1], t[2]);
                        let un = u[fn_];
                        let th = 0.5 * (th0 + self.theta_ff[a][fn_].max(THETA_F_FLOOR));
                        let flux = rho * th * vb;
                        // Outward flux through this edge (sgn = +1 high side).
                        let adv = if sgn * flux > 0.0 {
                            flux * u0
                        } else {
                            flux * un
                        };
                        e -= sgn * adv / h;
                        e += mu * th * (un - u0) / (h * h);
                    }
                    None => {
                        // Domain boundary across b.
                        match self.bc[b][side] {
                            Boundary::Wall | Boundary::VelocityInlet { .. } => {
                                if self.slip == WallSlip::NoSlip {
                                    e += mu * th0 * (0.0 - u0) / (0.5 * h * h);
                                }
                                // Inlet: the inflow carries no tangential momentum.
                                if matches!(self.bc[b][side], Boundary::VelocityInlet { .. }) {
                                    let flux = rho * th0 * vb;
                                    if sgn * flux > 0.0 {
                                        e -= sgn * flux * u0 / h;
                                    }
                                }
                            }
                            Boundary::PressureOutlet { .. } => {
                                let flux = rho * th0 * vb;
                                // Zero gradient: outflow carries u0, inflow carries none.
                                if sgn * flux > 0.0 {
                                    e -= sgn * flux * u0 / h;
                                }
                            }
                            Boundary::Periodic => {}
                        }
                    }
                }
                let _ = nb;
            }
        }
        e
    }

    /// One fluid step: momentum predictor with implicit drag, pressure
    /// correction, velocity correction. `theta_*` and `beta`/`src` must
    /// have been set for this step.
    pub fn step(
        &mut self,
        grid: &Grid,
        dt: f64,
        gravity: Vec3,
        face_open: &[Vec<f64>; 3],
        tol: f64,
        max_iter: usize,
    ) -> Result<(), FluidError> {
        let rho = self.rho;
        // Predictor.
        for a in 0..3 {
            let n = grid.n[a];
            let mut uhat = std::mem::take(&mut self.uhat[a]);
            let mut d = std::mem::take(&mut self.d[a]);
            let this = &*self;
            uhat.par_iter_mut()
                .zip(d.par_iter_mut())
                .enumerate()
                .for_each(|(f, (uh, dd))| {
                    let ijk = grid.face_ijk(a, f);
                    if !face_is_unknown(&this.bc, a, ijk[a], n) {
                        *uh = this.u[a][f];
                        *dd = 0.0;
                        return;
                    }
                    // A face closed by a solid carries no fluid.
                    if face_open[a][f] <= 0.0 {
                        *uh = 0.0;
                        *dd = 0.0;
                        return;
                    }
                    let th = this.theta_ff[a][f].max(THETA_F_FLOOR);
                    let th_old = this.theta_ff_old[a][f].max(THETA_F_FLOOR);
                    let e = this.explicit_terms(grid, a, ijk);
                    let rhs = rho * th_old * this.u[a][f] / dt
                        + e
                        + th * rho * gravity[a]
                        + this.src[a][f]
                        - th * this.grad_p[a][f];
                    let diag = rho * th / dt + this.beta[a][f];
                    *uh = rhs / diag;
                    *dd = 1.0 / diag;
                });
            self.uhat[a] = uhat;
            self.d[a] = d;
        }
        // Pressure-correction coefficients K = A θf d / h (2/h at an outlet face).
        let vol = grid.cell_volume();
        for a in 0..3 {
            let area = vol / grid.h[a];
            let h = grid.h[a];
            let n = grid.n[a];
            let mut kf = std::mem::take(&mut self.kf[a]);
            let this = &*self;
            kf.par_iter_mut().enumerate().for_each(|(f, k)| {
                let ijk = grid.face_ijk(a, f);
                let boundary = ijk[a] == 0 || ijk[a] == n;
                let dist = if boundary && !matches!(this.bc[a][0], Boundary::Periodic) {
                    0.5 * h
                } else {
                    h
                };
                // The mixture flux answers ∇p' through the fluid, whose own
                // momentum feels (θf + C)∇p' once the parcels' reaction to the new
                // pressure is included, and through the solids directly.
                let c = this.theta_ff[a][f].max(THETA_F_FLOOR) + this.solids_coef[a][f];
                *k = area * face_open[a][f] * (c * c * this.d[a][f] + this.solids_mobility[a][f])
                    / dist;
            });
            self.kf[a] = kf;
        }
        // Right-hand side: −(net outflow of the mixture flux with û).
        {
            let mut rhs = std::mem::take(&mut self.rhs);
            let this = &*self;
            rhs.par_iter_mut().enumerate().for_each(|(c, r)| {
                let ijk = grid.cell_ijk(c);
                let mut out = 0.0;
                for a in 0..3 {
                    let area = vol / grid.h[a];
                    let mut hi = ijk;
                    hi[a] += 1;
                    if hi[a] == grid.n[a] && matches!(this.bc[a][0], Boundary::Periodic) {
                        hi[a] = 0;
                    }
                    let f_lo = grid.face(a, ijk[0], ijk[1], ijk[2]);
                    let f_hi = grid.face(a, hi[0], hi[1], hi[2]);
                    let flux = |f: usize| {
                        area * face_open[a][f]
                            * ((this.theta_ff[a][f].max(THETA_F_FLOOR) + this.solids_coef[a][f])
                                * this.uhat[a][f]
                                + this.solids_flux[a][f])
                    };
                    out += flux(f_hi) - flux(f_lo);
                }
                *r = -out;
            });
            self.rhs = rhs;
        }
        let has_dirichlet = (0..3)
            .any(|a| (0..2).any(|s| matches!(self.bc[a][s], Boundary::PressureOutlet { .. })));
        if !has_dirichlet {
            let m = self.red.sum(&self.rhs) / grid.ncells() as f64;
            self.rhs.iter_mut().for_each(|r| *r -= m);
        }
        let t0 = std::time::Instant::now();
        let solved = self.solve_pressure(grid, tol, max_iter, has_dirichlet);
        self.pressure_seconds_last = t0.elapsed().as_secs_f64();
        solved?;
        // Correct pressure and velocity.
        let pp = &self.pp;
        self.p
            .par_iter_mut()
            .zip(pp.par_iter())
            .for_each(|(p, q)| *p += q);
        for a in 0..3 {
            let n = grid.n[a];
            let h = grid.h[a];
            let this_bc = self.bc;
            let uhat = &self.uhat[a];
            let d = &self.d[a];
            let periodic = matches!(this_bc[a][0], Boundary::Periodic);
            let mut u = std::mem::take(&mut self.u[a]);
            let this = &*self;
            u.par_iter_mut().enumerate().for_each(|(f, uf)| {
                let ijk = grid.face_ijk(a, f);
                if !face_is_unknown(&this_bc, a, ijk[a], n) {
                    return;
                }
                let (lo, hi) = this.face_cells(grid, a, ijk);
                let g = match (lo, hi) {
                    (Some(lo), Some(hi)) => (pp[hi] - pp[lo]) / h,
                    (None, Some(hi)) => pp[hi] / (0.5 * h),
                    (Some(lo), None) => -pp[lo] / (0.5 * h),
                    (None, None) => 0.0,
                };
                let _ = periodic;
                let c = this.theta_ff[a][f].max(THETA_F_FLOOR) + this.solids_coef[a][f];
                *uf = uhat[f] - d[f] * c * g;
            });
            self.u[a] = u;
        }
        self.apply_fixed_faces(grid);
        self.sync_periodic(grid);
        for a in 0..3 {
            let (old, new) = (&mut self.grad_p_old[a], &self.grad_p[a]);
            old.copy_from_slice(new);
        }
        self.update_pressure_gradient(grid);
        for a in 0..3 {
            if let Some(i) = self.u[a].iter().position(|v| !v.is_finite()) {
                return Err(FluidError::NonFinite {
                    what: "fluid velocity",
                    index: i,
                });
            }
        }
        Ok(())
    }

    /// y = L x, L the pressure-correction operator Σ K (x_c − x_nb). Runs
    /// over rows of cells along x, so that a cell's (i, j, k) costs no
    /// integer division (the CG's hot loop).
    fn apply_operator(&self, grid: &Grid, x: &[f64], y: &mut [f64]) {
        let kf = &self.kf;
        let (nx, ny, nz) = (grid.n[0], grid.n[1], grid.n[2]);
        let plane = nx * ny;
        let [kx, ky, kz] = [&kf[0], &kf[1], &kf[2]];
        // Per axis: the face lattice's dimensions and the ends.
        let face_dims = [0, 1, 2].map(|a| grid.face_dims(a));
        let ends = AxisEnds::of(grid, &self.bc);
        y.par_chunks_mut(nx)
            .with_min_len((MIN_LEN / nx).max(1))
            .enumerate()
            .for_each(|(row, yr)| {
                let (j, k) = (row % ny, row / ny);
                // A row away from every boundary across x: its cells
                // 1..nx−1 have all six neighbours in the grid, and the sum
                // below is the general one's, term for term (the same bits)
                // without its per-face boundary tests.
                let inner = j > 0 && j + 1 < ny && k > 0 && k + 1 < nz && nx >= 3;
                if inner {
                    let base = row * nx;
                    let fx = (nx + 1) * row;
                    let fy = nx * (j + (ny + 1) * k);
                    // The row, its four neighbour rows and its faces, as
                    // slices of the row's length (no bounds test per cell).
                    let xr = &x[base..base + nx];
                    let (ylo, yhi) = (&x[base - nx..base], &x[base + nx..base + 2 * nx]);
                    let (zlo, zhi) = (&x[base - plane..][..nx], &x[base + plane..][..nx]);
                    let kxr = &kx[fx..fx + nx + 1];
                    let (kyl, kyh) = (&ky[fy..fy + nx], &ky[fy + nx..fy + 2 * nx]);
                    let (kzl, kzh) = (&kz[base..base + nx], &kz[base + plane..][..nx]);
                    let m = 1..nx - 1;
                    let cells = yr[m.clone()]
                        .iter_mut()
                        .zip(xr.windows(3))
                        .zip(kxr[1..nx].windows(2))
                        .zip(ylo[m.clone()].iter().zip(&yhi[m.clone()]))
                        .zip(zlo[m.clone()].iter().zip(&zhi[m.clone()]))
                        .zip(kyl[m.clone()].iter().zip(&kyh[m.clone()]))
                        .zip(kzl[m.clone()].iter().zip(&kzh[m]));
                    for ((((((yc, xw), kxw), (yl, yh)), (zl, zh)), (kl, kh)), (ml, mh)) in cells {
                        let xc = xw[1];
                        let mut acc = 0.0;
                        acc += kxw[0] * (xc - xw[0]);
                        acc += kxw[1] * (xc - xw[2]);
                        acc += kl * (xc - yl);
                        acc += kh * (xc - yh);
                        acc += ml * (xc - zl);
                        acc += mh * (xc - zh);
                        *yc = acc;
                    }
                }
                // The general sum: every cell of a boundary row, the two
                // end cells of an inner one.
                for i in (0..nx).step_by(if inner { nx - 1 } else { 1 }) {
                    let yc = &mut yr[i];
                    let c = row * nx + i;
                    let ijk = [i, j, k];
                    let xc = x[c];
                    let mut acc = 0.0;
                    for a in 0..3 {
                        let fd = face_dims[a];
                        let f_lo = i + fd[0] * (j + fd[1] * k);
                        let ka = &kf[a];
                        for side in 0..2 {
                            match ends[a].across(ijk[a], c, f_lo, side) {
                                Across::Cell { face, cell } => acc += ka[face] * (xc - x[cell]),
                                Across::Outlet { face } => acc += ka[face] * xc,
                                Across::Closed => {}
                            }
                        }
                    }
                    *yc = acc;
                }
            });
    }

    /// One pressure-correction solve on the current coefficients and
    /// right-hand side (set by the last [`Fluid::step`]); returns the CG
    /// iterations. Kernel entry point for `benches/kernels.rs`.
    #[doc(hidden)]
    pub fn bench_pressure_solve(
        &mut self,
        grid: &Grid,
        tol: f64,
        max_iter: usize,
    ) -> Result<usize, FluidError> {
        let dirichlet = (0..3)
            .any(|a| (0..2).any(|s| matches!(self.bc[a][s], Boundary::PressureOutlet { .. })));
        self.solve_pressure(grid, tol, max_iter, dirichlet)?;
        Ok(self.last_iterations)
    }

    /// Bytes held by the pressure solve's multigrid levels.
    pub fn multigrid_bytes(&self) -> usize {
        self.mg.bytes()
    }

    /// The pressure operator as the multigrid's finest level: per cell, into
    /// `kp[a]`, the coefficient of the face to its `+a` neighbour (the
    /// periodic image past the last cell; zero past a wall end) and into
    /// `ghost` the sum over its outlet faces.
    fn multigrid_links(&self, grid: &Grid, kp: &mut [Vec<f64>; 3], ghost: &mut [f64]) {
        let kf = &self.kf;
        let n = grid.n;
        let ends = AxisEnds::of(grid, &self.bc);
        let [k0, k1, k2] = kp;
        let nx = n[0];
        k0.par_chunks_mut(nx)
            .zip(k1.par_chunks_mut(nx))
            .zip(k2.par_chunks_mut(nx))
            .zip(ghost.par_chunks_mut(nx))
            .with_min_len((MIN_LEN / nx).max(1))
            .enumerate()
            .for_each(|(row, (((r0, r1), r2), rg))| {
                let (j, kk) = (row % n[1], row / n[1]);
                for i in 0..nx {
                    let ijk = [i, j, kk];
                    let c = row * nx + i;
                    let mut k = [0.0; 3];
                    let mut gs = 0.0;
                    for a in 0..3 {
                        let f_lo = grid.face(a, i, j, kk);
                        let ka = &kf[a];
                        let at = |side| ends[a].across(ijk[a], c, f_lo, side);
                        // The +a neighbour's coefficient (the −a one is
                        // that neighbour's +a link); outlets on either side.
                        match at(1) {
                            Across::Cell { face, .. } => k[a] = ka[face],
                            Across::Outlet { face } => gs += ka[face],
                            Across::Closed => {}
                        }
                        if let Across::Outlet { face } = at(0) {
                            gs += ka[face];
                        }
                    }
                    (r0[i], r1[i], r2[i], rg[i]) = (k[0], k[1], k[2], gs);
                }
            });
    }

    /// The diagonal of the pressure operator L into `diag` (1 where it is
    /// zero): the Jacobi preconditioner.
    fn jacobi_diagonal(&self, grid: &Grid, diag: &mut [f64]) {
        let kf = &self.kf;
        let ends = AxisEnds::of(grid, &self.bc);
        diag.par_iter_mut().enumerate().for_each(|(c, dg)| {
            let ijk = grid.cell_ijk(c);
            let mut s = 0.0;
            for a in 0..3 {
                let f_lo = grid.face(a, ijk[0], ijk[1], ijk[2]);
                for side in 0..2 {
                    match ends[a].across(ijk[a], c, f_lo, side) {
                        Across::Cell { face, .. } | Across::Outlet { face } => s += kf[a][face],
                        Across::Closed => {}
                    }
                }
            }
            *dg = if s > 0.0 { s } else { 1.0 };
        });
    }

    fn solve_pressure(
        &mut self,
        grid: &Grid,
        tol: f64,
        max_iter: usize,
        dirichlet: bool,
    ) -> Result<(), FluidError> {
        // The multigrid V-cycle preconditions the solve on grids with a
        // coarse level (src/fluid/multigrid.rs), Jacobi (the diagonal of L,
        // computed only then) on the smallest ones.
        let mut mg = std::mem::take(&mut self.mg);
        let use_mg = mg.is_multilevel();
        if use_mg {
            mg.set_operator(|kp, ghost| self.multigrid_links(grid, kp, ghost));
        } else {
            let mut diag = std::mem::take(&mut self.diag);
            self.jacobi_diagonal(grid, &mut diag);
            self.diag = diag;
        }
        let mut x = std::mem::take(&mut self.pp);
        let mut work = std::mem::take(&mut self.pcg);
        let diag = &self.diag;
        let this = &*self;
        let out = pcg(
            |s, q| this.apply_operator(grid, s, q),
            |r, z| {
                if use_mg {
                    mg.precondition(r, z)
                } else {
                    z.par_iter_mut()
                        .with_min_len(MIN_LEN)
                        .zip(r.par_iter())
                        .zip(diag.par_iter())
                        .for_each(|((z, r), d)| *z = r / d)
                }
            },
            &self.rhs,
            &mut x,
            &mut work,
            tol,
            max_iter,
        );
        self.mg = mg;
        self.last_iterations = out.iterations;
        self.last_residual = out.residual;
        if !out.bnorm.is_finite() {
            self.pp = x;
            self.pcg = work;
            return Err(FluidError::NonFinite {
                what: "pressure right-hand side",
                index: 0,
            });
        }
        // A breakdown (sᵀLs ≤ 0) at round-off is accepted within √tol.
        let ok = out.converged || out.breakdown && out.residual <= tol.sqrt();
        if !dirichlet && out.bnorm > 0.0 {
            let m = work.red.sum(&x) / grid.ncells() as f64;
            x.iter_mut().for_each(|v| *v -= m);
        }
        self.pp = x;
        self.pcg = work;
        if ok {
            Ok(())
        } else {
            Err(FluidError::PressureNotConverged {
                iterations: out.iterations,
                residual: out.residual,
                tolerance: tol,
            })
        }
    }

    /// Largest |u_a| / h_a over the open faces [1/s]: the Courant number
    /// per Δt of the explicit upwind convection, whose fluxes are those of
    /// whole cells, so a cut face counts at its full speed. (Weighting the
    /// speed by the face's open-area fraction, as this did before, let a jet
    /// in a sliver of cut cells along a wall run at Courant numbers above 5:
    /// the 1.5 cm hopper blew up from it, umax 4 → 28 → 5000 m/s in
    /// 15 steps.)
    pub fn max_rate(&self, grid: &Grid, face_open: &[Vec<f64>; 3]) -> f64 {
        let mut m: f64 = 0.0;
        for a in 0..3 {
            let ma = self.u[a]
                .par_iter()
                .zip(face_open[a].par_iter())
                .map(|(v, o)| if *o > 0.0 { v.abs() } else { 0.0 })
                .reduce(|| 0.0, f64::max);
            m = m.max(ma / grid.h[a]);
        }
        m
    }

    /// Velocity at the cell centre (mean of the two faces per axis).
    pub fn cell_velocity(&self, grid: &Grid, out: &mut [Vec3]) {
        out.par_iter_mut().enumerate().for_each(|(c, v)| {
            let ijk = grid.cell_ijk(c);
            for a in 0..3 {
                let mut hi = ijk;
                hi[a] += 1;
                v[a] = 0.5
                    * (self.u[a][grid.face(a, ijk[0], ijk[1], ijk[2])]
                        + self.u[a][grid.face(a, hi[0], hi[1], hi[2])]);
            }
        });
    }

    /// Total fluid momentum Σ ρ θf u Ω per axis [kg m/s] over unknown faces
    /// (face n of a periodic axis is an alias and not counted).
    pub fn momentum(&self, grid: &Grid) -> Vec3 {
        let vol = grid.cell_volume();
        let mut m = [0.0; 3];
        for a in 0..3 {
            let n = grid.n[a];
            let periodic = matches!(self.bc[a][0], Boundary::Periodic);
            let mut s = 0.0;
            for f in 0..grid.nfaces(a) {
                let i = grid.face_ijk(a, f)[a];
                if periodic && i == n {
                    continue;
                }
                s += self.rho * self.theta_ff[a][f].max(THETA_F_FLOOR) * self.u[a][f] * vol;
            }
            m[a] = s;
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::WallSlip;

    /// The pressure operator's sum per cell as it was written before its
    /// fast paths (grid.face / grid.cell per term): the reference the
    /// operator must equal to the bit.
    fn reference(f: &Fluid, grid: &Grid, x: &[f64]) -> Vec<f64> {
        (0..grid.ncells())
            .map(|c| {
                let ijk = grid.cell_ijk(c);
                let xc = x[c];
                let mut acc = 0.0;
                for a in 0..3 {
                    let n = grid.n[a];
                    let periodic = matches!(f.bc[a][0], Boundary::Periodic);
                    let mut hi = ijk;
                    hi[a] += 1;
                    let f_lo = grid.face(a, ijk[0], ijk[1], ijk[2]);
                    let f_hi = grid.face(a, hi[0], hi[1], hi[2]);
                    let nb = |t: [usize; 3]| x[grid.cell(t[0], t[1], t[2])];
                    if ijk[a] > 0 {
                        let mut t = ijk;
                        t[a] -= 1;
                        acc += f.kf[a][f_lo] * (xc - nb(t));
                    } else if periodic {
                        let mut t = ijk;
                        t[a] = n - 1;
                        acc += f.kf[a][f_lo] * (xc - nb(t));
                    } else if matches!(f.bc[a][0], Boundary::PressureOutlet { .. }) {
                        acc += f.kf[a][f_lo] * xc;
                    }
                    if ijk[a] + 1 < n {
                        let mut t = ijk;
                        t[a] += 1;
                        acc += f.kf[a][f_hi] * (xc - nb(t));
                    } else if periodic {
                        let mut t = ijk;
                        t[a] = 0;
                        let f0 = grid.face(a, t[0], t[1], t[2]);
                        acc += f.kf[a][f0] * (xc - nb(t));
                    } else if matches!(f.bc[a][1], Boundary::PressureOutlet { .. }) {
                        acc += f.kf[a][f_hi] * xc;
                    }
                }
                acc
            })
            .collect()
    }

    /// Grids thin and wide with walls, periodic axes (one cell long too)
    /// and outlets.
    fn operator_cases() -> Vec<([usize; 3], [[Boundary; 2]; 3])> {
        let (wall, per, out) = (
            Boundary::Wall,
            Boundary::Periodic,
            Boundary::PressureOutlet { pressure: 0.0 },
        );
        vec![
            ([5, 4, 6], [[wall, wall], [wall, wall], [wall, out]]),
            ([6, 5, 7], [[per, per], [wall, wall], [out, out]]),
            ([4, 6, 5], [[out, wall], [per, per], [per, per]]),
            ([1, 1, 9], [[wall, wall], [wall, wall], [wall, out]]),
            ([2, 3, 4], [[per, per], [out, wall], [wall, wall]]),
            ([1, 1, 8], [[per, per], [per, per], [wall, out]]),
            ([3, 1, 4], [[wall, out], [per, per], [out, wall]]),
        ]
    }

    /// A fluid on the grid `n` with boundaries `bc`, its face coefficients
    /// and a vector `x` filled with a fixed pseudo-random sequence.
    fn operator_fixture(n: [usize; 3], bc: [[Boundary; 2]; 3]) -> (Grid, Fluid, Vec<f64>) {
        let spec = FluidSpec {
            density: 1000.0,
            viscosity: 1e-3,
            initial_velocity: [0.0; 3],
            wall_slip: WallSlip::NoSlip,
        };
        let periodic = [0, 1, 2].map(|a| matches!(bc[a][0], Boundary::Periodic));
        let grid = Grid::new([0.0; 3], [1.0, 2.0, 3.0], n, periodic);
        let mut f = Fluid::new(&grid, &spec, bc, [0.0, 0.0, -9.81]);
        let mut r = 0.123_f64;
        let mut next = || {
            r = (r * 3.7 + 0.31).fract();
            r
        };
        for a in 0..3 {
            f.kf[a].iter_mut().for_each(|k| *k = 0.5 + next());
        }
        let x: Vec<f64> = (0..grid.ncells()).map(|_| next() - 0.5).collect();
        (grid, f, x)
    }

    /// The Jacobi preconditioner is L's diagonal, `(L e_c)_c`, and the
    /// multigrid's finest level (the `+a` links and the outlet sums) is L
    /// itself: `L x` rebuilt from the links equals the operator's to
    /// round-off. Reference: the operator, checked against the per-cell sum
    /// above. (Before the three shared `AxisEnds::across`, the diagonal
    /// counted the face of a periodic axis one cell long twice, a coupling
    /// of the cell to itself that L does not have.)
    #[test]
    fn jacobi_diagonal_and_multigrid_links_are_the_operator() {
        for (n, bc) in operator_cases() {
            let (grid, f, x) = operator_fixture(n, bc);
            let nc = grid.ncells();
            let mut diag = vec![0.0; nc];
            f.jacobi_diagonal(&grid, &mut diag);
            let (mut e, mut y) = (vec![0.0; nc], vec![0.0; nc]);
            for c in 0..nc {
                e[c] = 1.0;
                f.apply_operator(&grid, &e, &mut y);
                e[c] = 0.0;
                let want = if y[c] > 0.0 { y[c] } else { 1.0 };
                assert_eq!(diag[c], want, "grid {n:?}, cell {c}");
            }
            let mut kp = [0, 1, 2].map(|_| vec![0.0; nc]);
            let mut ghost = vec![0.0; nc];
            f.multigrid_links(&grid, &mut kp, &mut ghost);
            let mut from_links: Vec<f64> = (0..nc).map(|c| ghost[c] * x[c]).collect();
            for c in 0..nc {
                let ijk = grid.cell_ijk(c);
                for a in 0..3 {
                    let mut t = ijk;
                    t[a] = (t[a] + 1) % n[a];
                    let nb = grid.cell(t[0], t[1], t[2]);
                    let k = kp[a][c];
                    if k != 0.0 {
                        from_links[c] += k * (x[c] - x[nb]);
                        from_links[nb] += k * (x[nb] - x[c]);
                    }
                }
            }
            f.apply_operator(&grid, &x, &mut y);
            for c in 0..nc {
                assert!(
                    (from_links[c] - y[c]).abs() <= 1e-12 * (1.0 + y[c].abs()),
                    "grid {n:?}, cell {c}: links {} vs operator {}",
                    from_links[c],
                    y[c]
                );
            }
        }
    }

    /// The operator's inner-row and boundary paths give the reference sum's
    /// bits, with walls, periodic axes and outlets, on grids thin and wide.
    #[test]
    fn pressure_operator_is_bitwise_the_per_cell_sum() {
        for (n, bc) in operator_cases() {
            let (grid, f, x) = operator_fixture(n, bc);
            let mut y = vec![0.0; grid.ncells()];
            f.apply_operator(&grid, &x, &mut y);
            let want = reference(&f, &grid, &x);
            for (c, (a, b)) in y.iter().zip(&want).enumerate() {
                assert_eq!(a.to_bits(), b.to_bits(), "grid {n:?}, cell {c}: {a} vs {b}");
            }
        }
    }
}
