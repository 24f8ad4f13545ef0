//! The time step: the stages a scene switches on, Δt control, per-stage timers.
//!
//! One step (method.md §4):
//! 1. map parcels to the grid: θp, θf, mean solids velocity, τp and ∇τp;
//! 2. choose Δt from the limits that hold for the scene;
//! 3. parcel forces: drag coefficient D' of the implicit update, the limited
//!    stress acceleration, and their implicit-drag sums on the faces;
//! 4. fluid predictor, pressure correction, velocity correction;
//! 5. implicit parcel update E6 with the new fluid velocity, then the move
//!    with wall interaction and open boundaries.

pub mod init;
pub mod monitors;
pub mod packing;

use crate::fluid::{sync_periodic_faces, Fluid, FluidError};
use crate::geometry::{Geometry, WallOutcome};
use crate::grid::Grid;
use crate::models::{drag, harris_crighton};
use crate::particles::mapping::{self, Deposit, FaceValidity, Mapper};
use crate::particles::Parcels;
use crate::scene::{Boundary, Scene, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

pub use init::FillReport;

/// Smallest θp used to turn the stress gradient into an acceleration.
const THETA_P_MIN: f64 = 1e-6;

/// The criterion that set a time step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DtLimit {
    MaxDt,
    FluidCfl,
    ParcelCfl,
    Viscous,
    /// The step ends when a gate (a solid with `remove_at`) opens.
    Gate,
    EndTime,
}

impl std::fmt::Display for DtLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            DtLimit::MaxDt => "time.max_dt",
            DtLimit::FluidCfl => "fluid CFL (time.cfl_fluid)",
            DtLimit::ParcelCfl => "parcel CFL (time.cfl_parcel)",
            DtLimit::Viscous => "explicit viscous stability",
            DtLimit::Gate => "a gate opening (solid.remove_at)",
            DtLimit::EndTime => "end time",
        };
        f.write_str(s)
    }
}

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverError {
    pub step: u64,
    pub time: f64,
    pub message: String,
}

impl std::fmt::Display for SolverError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "solver failed at step {} (t = {:.6e} s): {}",
            self.step, self.time, self.message
        )
    }
}

impl std::error::Error for SolverError {}

/// Wall time spent in each stage [s].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timers {
    pub mapping: f64,
    /// The implicit particle-stress solve.
    pub packing: f64,
    pub forces: f64,
    pub fluid: f64,
    pub pressure: f64,
    pub push: f64,
    pub monitors: f64,
    pub output: f64,
}

/// Parcel and mass book-keeping.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Balance {
    pub parcels_injected: u64,
    pub parcels_exited: u64,
    pub parcels_lost: u64,
    /// Solids mass [kg].
    pub mass_injected: f64,
    pub mass_exited: f64,
    pub mass_lost: f64,
}

fn mapper<'a>(
    grid: &'a Grid,
    geo: &'a Geometry,
    valid: FaceValidity,
    unit_open: [bool; 4],
) -> Mapper<'a> {
    Mapper {
        grid,
        valid,
        cell_open: &geo.cell_open,
        face_open: [&geo.face_open[0], &geo.face_open[1], &geo.face_open[2]],
        unit_open,
        inv_h: grid.h.map(|h| 1.0 / h),
    }
}

fn unit_open(geo: &Geometry) -> [bool; 4] {
    mapping::unit_open(
        &geo.cell_open,
        [&geo.face_open[0], &geo.face_open[1], &geo.face_open[2]],
    )
}

/// The simulation state and everything its step needs.
pub struct Simulation {
    pub scene: Scene,
    pub grid: Grid,
    pub geo: Geometry,
    pub parcels: Parcels,
    pub fluid: Option<Fluid>,
    pub time: f64,
    pub steps: u64,
    pub dt: f64,
    pub dt_limit: DtLimit,
    /// Cell solids fraction, total and per species.
    pub theta_p: Vec<f64>,
    pub theta_p_species: Vec<Vec<f64>>,
    /// Cell particle normal stress [Pa]: the implicit τ(θ̂) that acted during the last step.
    pub tau: Vec<f64>,
    /// Face solids fraction and mean solids velocity per axis.
    pub theta_pf: [Vec<f64>; 3],
    pub solids_vel: [Vec<f64>; 3],
    /// ∂τ/∂x_a / θp at faces [Pa/m].
    pub stress_grad: [Vec<f64>; 3],
    /// The implicit stress solve (when the scene has a particle stress).
    pub packing: Option<packing::Packing>,
    /// Cell mobility 1/(ρp (1 + Δt Dp)) of the parcels [m³/kg] for that solve.
    mobility: Vec<f64>,
    /// Diameter giving each species' mean Stokes drag per mass, (Σv/Σ(v/d²))^½ [m].
    drag_diameter: Vec<f64>,
    /// Per-parcel implicit drag coefficient D' [1/s] and non-drag acceleration [m/s²] of this step.
    dprime: Vec<f64>,
    accel: Vec<Vec3>,
    exited: Vec<bool>,
    old_pos: Vec<Vec3>,
    /// Deposition buffers: the face lattices 0–2 (5 quantities: the
    /// forces stage's drag sums) and the cells (θp and θp per species).
    dep: Deposit,
    valid: FaceValidity,
    /// Lattices with open fraction 1 everywhere (see [`Mapper::unit_open`]),
    /// updated with the geometry.
    unit_open: [bool; 4],
    pub timers: Timers,
    pub balance: Balance,
    pub fills: Vec<FillReport>,
    pub monitors: monitors::MonitorState,
    /// Density of each species [kg/m³].
    rho_species: Vec<f64>,
}

/// A problem with the scene found when building the simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SetupError(pub String);

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for SetupError {}

impl Simulation {
    pub fn new(scene: &Scene) -> Result<Self, SetupError> {
        let g = &scene.grid;
        let periodic = [0, 1, 2].map(|a| matches!(scene.boundaries[a][0], Boundary::Periodic));
        let grid = Grid::new(g.origin, g.size, g.cells, periodic);
        let geo = Geometry::new(&grid, &scene.boundaries, &scene.solids);
        if geo.cell_open.iter().all(|&o| o == 0.0) {
            return Err(SetupError(
                "the solids fill the whole domain: no open cell is left".into(),
            ));
        }
        let mut ends = [[false; 2]; 3];
        for a in 0..3 {
            for s in 0..2 {
                ends[a][s] = matches!(scene.boundaries[a][s], Boundary::PressureOutlet { .. });
            }
        }
        let fluid = scene
            .fluid
            .as_ref()
            .map(|f| Fluid::new(&grid, f, scene.boundaries, scene.gravity));
        let nsp = scene.species.len();
        let mut parcels = Parcels::default();
        let fills = init::fill_parcels(scene, &grid, &geo, &mut parcels);
        let rho_species: Vec<f64> = scene.species.iter().map(|s| s.density).collect();
        let mon = monitors::MonitorState::new(scene, fluid.is_some()).map_err(SetupError)?;
        let nc = grid.ncells();
        let faces = |v: f64| {
            [
                vec![v; grid.nfaces(0)],
                vec![v; grid.nfaces(1)],
                vec![v; grid.nfaces(2)],
            ]
        };
        let mut sim = Simulation {
            scene: scene.clone(),
            theta_p: vec![0.0; nc],
            theta_p_species: vec![vec![0.0; nc]; nsp],
            tau: vec![0.0; nc],
            theta_pf: faces(0.0),
            solids_vel: faces(0.0),
            stress_grad: faces(0.0),
            packing: None,
            mobility: vec![0.0; nc],
            drag_diameter: vec![0.0; nsp],
            dprime: Vec::new(),
            accel: Vec::new(),
            exited: Vec::new(),
            old_pos: Vec::new(),
            dep: Deposit::lattices(&[
                (grid.nfaces(0), 5),
                (grid.nfaces(1), 5),
                (grid.nfaces(2), 5),
                (nc, 1 + nsp),
            ]),
            valid: FaceValidity { ends },
            unit_open: unit_open(&geo),
            grid,
            geo,
            parcels,
            fluid,
            time: 0.0,
            steps: 0,
            dt: 0.0,
            dt_limit: DtLimit::MaxDt,
            timers: Timers::default(),
            balance: Balance::default(),
            fills,
            monitors: mon,
            rho_species,
        };
        let mut sums = vec![(0.0f64, 0.0f64); nsp];
        for (i, &s) in sim.parcels.species.iter().enumerate() {
            let di = sim.parcels.diameter[i];
            let v = sim.parcels.solids_volume(i);
            sums[s as usize].0 += v;
            sums[s as usize].1 += v / (di * di);
        }
        for (s, (v, vd)) in sums.iter().enumerate() {
            sim.drag_diameter[s] = if *vd > 0.0 { (v / vd).sqrt() } else { 0.0 };
        }
        if scene.stress.is_some() {
            sim.packing = Some(packing::Packing::new(
                &sim.grid,
                &sim.geo.cell_open,
                &sim.geo.face_open,
            ));
        }
        sim.balance.parcels_injected = sim.parcels.len() as u64;
        sim.balance.mass_injected = sim.solids_mass();
        sim.map_to_grid();
        // The stress of the initial state, until the first step's implicit
        // solve replaces it by the stress that acts during that step.
        if let Some(st) = scene.stress {
            for (t, th) in sim.tau.iter_mut().zip(&sim.theta_p) {
                *t = harris_crighton::stress(&st, *th);
            }
        }
        // No spurious ∂θf/∂t at the first step.
        if let Some(f) = sim.fluid.as_mut() {
            for a in 0..3 {
                let (new, old) = (&f.theta_ff[a], &mut f.theta_ff_old[a]);
                old.copy_from_slice(new);
            }
        }
        sim.choose_dt();
        Ok(sim)
    }

    pub fn mapper(&self) -> Mapper<'_> {
        mapper(&self.grid, &self.geo, self.valid, self.unit_open)
    }

    /// Total solids mass of the parcels present [kg].
    pub fn solids_mass(&self) -> f64 {
        let p = &self.parcels;
        (0..p.len())
            .map(|i| p.solids_volume(i) * self.rho_species[p.species[i] as usize])
            .sum()
    }

    /// Total parcel momentum [kg m/s].
    pub fn parcel_momentum(&self) -> Vec3 {
        let p = &self.parcels;
        let mut m = [0.0; 3];
        for i in 0..p.len() {
            let mass = p.solids_volume(i) * self.rho_species[p.species[i] as usize];
            for a in 0..3 {
                m[a] += mass * p.vel[i][a];
            }
        }
        m
    }

    /// Stage 1: θp, θf, mean solids velocity, τp and its gradient.
    pub fn map_to_grid(&mut self) {
        let t0 = Instant::now();
        let nsp = self.rho_species.len();
        let vol = self.grid.cell_volume();
        {
            // One pass: the three face lattices (θp, θp ū_s) and the cells
            // (θp, θp per species), from one set of axis weights per parcel.
            let m = mapper(&self.grid, &self.geo, self.valid, self.unit_open);
            let p = &self.parcels;
            let [t0, t1, t2] = &mut self.theta_pf;
            let [u0, u1, u2] = &mut self.solids_vel;
            let mut cell_out: [&mut [f64]; 16] = Default::default();
            cell_out[0] = self.theta_p.as_mut_slice();
            for (o, s) in cell_out[1..]
                .iter_mut()
                .zip(self.theta_p_species.iter_mut())
            {
                *o = s.as_mut_slice();
            }
            self.dep.run_multi(
                p.len(),
                [0, 1, 2, 3],
                |i| m.stencils(p.pos[i]),
                |i, k, _, v| {
                    let sv = p.solids_volume(i);
                    if k < 3 {
                        v[0] = sv;
                        v[1] = sv * p.vel[i][k];
                    } else {
                        v.iter_mut().for_each(|x| *x = 0.0);
                        v[0] = sv;
                        v[1 + p.species[i] as usize] = sv;
                    }
                    true
                },
                [
                    &mut [t0.as_mut_slice(), u0.as_mut_slice()],
                    &mut [t1.as_mut_slice(), u1.as_mut_slice()],
                    &mut [t2.as_mut_slice(), u2.as_mut_slice()],
                    &mut cell_out[..1 + nsp],
                ],
            );
        }
        let open = &self.geo.cell_open;
        let scale = |v: &mut Vec<f64>| {
            v.par_iter_mut()
                .zip(open.par_iter())
                .for_each(|(x, o)| *x = if *o > 0.0 { *x / (vol * o) } else { 0.0 });
        };
        scale(&mut self.theta_p);
        for s in self.theta_p_species.iter_mut() {
            scale(s);
        }
        for a in 0..3 {
            let fo = &self.geo.face_open[a];
            self.theta_pf[a]
                .par_iter_mut()
                .zip(self.solids_vel[a].par_iter_mut())
                .zip(fo.par_iter())
                .for_each(|((t, u), o)| {
                    *u = if *t > 0.0 { *u / *t } else { 0.0 };
                    *t = if *o > 0.0 { *t / (vol * o) } else { 0.0 };
                });
            if self.grid.periodic[a] {
                sync_periodic_faces(&self.grid, a, &mut self.theta_pf[a]);
                sync_periodic_faces(&self.grid, a, &mut self.solids_vel[a]);
            }
        }
        // Fluid fractions.
        if let Some(fl) = self.fluid.as_mut() {
            fl.theta_f
                .par_iter_mut()
                .zip(self.theta_p.par_iter())
                .for_each(|(f, p)| *f = 1.0 - p);
            for a in 0..3 {
                std::mem::swap(&mut fl.theta_ff[a], &mut fl.theta_ff_old[a]);
                fl.theta_ff[a]
                    .par_iter_mut()
                    .zip(self.theta_pf[a].par_iter())
                    .for_each(|(f, p)| *f = 1.0 - p);
            }
        }
        self.timers.mapping += t0.elapsed().as_secs_f64();
    }

    /// Stage 3a: the particle stress at the end of the step, τ(θ̂), from the
    /// implicit solve (see [`packing`]), and its gradient on the faces.
    fn implicit_stress(&mut self) {
        let Some(st) = self.scene.stress else {
            return;
        };
        let t0 = Instant::now();
        let dt = self.dt;
        // Mobility of the parcels of each cell, volume-weighted over species.
        {
            let rho = &self.rho_species;
            let dd = &self.drag_diameter;
            let tps = &self.theta_p_species;
            let tp = &self.theta_p;
            let fl = self.fluid.as_ref().map(|f| (f.rho, f.mu));
            let hind = self.scene.drag.hindrance;
            self.mobility.par_iter_mut().enumerate().for_each(|(c, m)| {
                let (mut num, mut den) = (0.0, 0.0);
                for (s, &rho_p) in rho.iter().enumerate() {
                    let w = if tp[c] > 0.0 { tps[s][c] } else { 1.0 };
                    if w <= 0.0 || dd[s] <= 0.0 {
                        continue;
                    }
                    let d = match fl {
                        Some((rf, mu)) => drag::drag_per_mass(
                            hind,
                            rf,
                            mu,
                            rho_p,
                            0.5 * dd[s],
                            0.0,
                            1.0 - tp[c].min(0.99),
                        ),
                        None => 0.0,
                    };
                    num += w / (rho_p * (1.0 + dt * d));
                    den += w;
                }
                *m = if den > 0.0 { num / den } else { 0.0 };
            });
        }
        let pk = self.packing.as_mut().expect("packing exists with a stress");
        let geo = &self.geo;
        pk.predict(
            &self.grid,
            &geo.cell_open,
            &geo.face_open,
            &self.theta_p,
            &self.theta_pf,
            &self.solids_vel,
            dt,
        );
        pk.solve(
            &self.grid,
            &geo.cell_open,
            &geo.face_open,
            &self.mobility,
            dt,
            &st,
        );
        self.tau.copy_from_slice(&pk.tau);
        for a in 0..3 {
            let grid = &self.grid;
            let tau = &self.tau;
            let tpf = &self.theta_pf[a];
            let n = grid.n[a];
            let h = grid.h[a];
            let periodic = grid.periodic[a];
            self.stress_grad[a]
                .par_iter_mut()
                .enumerate()
                .for_each(|(f, sg)| {
                    let ijk = grid.face_ijk(a, f);
                    let i = ijk[a];
                    let (lo, hi) = if i > 0 && i < n {
                        let mut l = ijk;
                        l[a] -= 1;
                        (l, ijk)
                    } else if periodic && i == 0 || periodic && i == n {
                        let mut l = ijk;
                        l[a] = n - 1;
                        let mut hh = ijk;
                        hh[a] = 0;
                        (l, hh)
                    } else {
                        *sg = 0.0;
                        return;
                    };
                    let g = (tau[grid.cell(hi[0], hi[1], hi[2])]
                        - tau[grid.cell(lo[0], lo[1], lo[2])])
                        / h;
                    *sg = g / tpf[f].max(THETA_P_MIN);
                });
        }
        self.timers.packing += t0.elapsed().as_secs_f64();
    }

    /// Stage 2: the next Δt and the criterion that set it.
    pub fn choose_dt(&mut self) {
        let t = self.scene.time;
        let mut dt = t.max_dt;
        let mut lim = DtLimit::MaxDt;
        let mut take = |v: f64, l: DtLimit| {
            if v.is_finite() && v > 0.0 && v < dt {
                dt = v;
                lim = l;
            }
        };
        let grid = &self.grid;
        if let Some(f) = &self.fluid {
            let rate = f.max_rate(grid);
            if rate > 0.0 {
                take(t.cfl_fluid / rate, DtLimit::FluidCfl);
            }
            let nu = f.mu / f.rho;
            let s: f64 = grid.h.iter().map(|h| 1.0 / (h * h)).sum();
            // Explicit diffusion: ν Δt Σ_a c_a/h_a² ≤ 1 with c_a = 2 inside, 3 next to a
            // no-slip wall (its ghost is h/2 away); the θf weights of neighbouring faces may
            // exceed the face's own θf, so take c = 4 on every axis.
            take(1.0 / (4.0 * nu * s), DtLimit::Viscous);
        }
        let h = grid.h;
        let rate = self
            .parcels
            .vel
            .par_iter()
            .map(|v| {
                (v[0].abs() / h[0])
                    .max(v[1].abs() / h[1])
                    .max(v[2].abs() / h[2])
            })
            .reduce(|| 0.0, f64::max);
        if rate > 0.0 {
            take(t.cfl_parcel / rate, DtLimit::ParcelCfl);
        }
        if let Some(tg) = self.geo.next_removal() {
            let to_gate = tg - self.time;
            if to_gate > 0.0 && to_gate < dt * (1.0 + 1e-9) {
                dt = to_gate;
                lim = DtLimit::Gate;
            }
        }
        let left = t.end - self.time;
        if left < dt * (1.0 + 1e-9) {
            dt = left.max(0.0);
            lim = DtLimit::EndTime;
        }
        self.dt = dt;
        self.dt_limit = lim;
    }

    /// Stage 3: per-parcel D' and acceleration, and the fluid's implicit-drag sums.
    fn parcel_forces(&mut self) {
        let t0 = Instant::now();
        let n = self.parcels.len();
        self.dprime.resize(n, 0.0);
        self.accel.resize(n, [0.0; 3]);
        let dt = self.dt;
        let g = self.scene.gravity;
        let hind = self.scene.drag.hindrance;
        let stress = self.scene.stress;
        {
            let m = mapper(&self.grid, &self.geo, self.valid, self.unit_open);
            let p = &self.parcels;
            let fl = self.fluid.as_ref();
            let rho_sp = &self.rho_species;
            let sg = &self.stress_grad;
            self.dprime
                .par_iter_mut()
                .zip(self.accel.par_iter_mut())
                .enumerate()
                .for_each(|(i, (dpr, acc))| {
                    let x = p.pos[i];
                    let rho_p = rho_sp[p.species[i] as usize];
                    let r = 0.5 * p.diameter[i];
                    let mut uf = [0.0; 3];
                    let mut gp = [0.0; 3];
                    let mut sga = [0.0; 3];
                    let mut dp = 0.0;
                    // One stencil per axis for the fluid velocity, the pressure
                    // gradient and the stress gradient.
                    if fl.is_some() || stress.is_some() {
                        let mut slip2 = 0.0;
                        let sts = m.stencils(x);
                        for a in 0..3 {
                            let st = &sts[a];
                            if let Some(f) = fl {
                                let (mut u, mut gpa) = (0.0, 0.0);
                                for q in 0..8 {
                                    u += st.w[q] * f.u[a][st.idx[q]];
                                    gpa += st.w[q] * f.grad_p[a][st.idx[q]];
                                }
                                uf[a] = u;
                                gp[a] = gpa;
                                slip2 += (u - p.vel[i][a]).powi(2);
                            }
                            if stress.is_some() {
                                let mut v = 0.0;
                                for q in 0..8 {
                                    v += st.w[q] * sg[a][st.idx[q]];
                                }
                                sga[a] = v;
                            }
                        }
                        if let Some(f) = fl {
                            let tf = sts[3].gather(&f.theta_f);
                            dp = drag::drag_per_mass(hind, f.rho, f.mu, rho_p, r, slip2.sqrt(), tf);
                        }
                    }
                    let dpr_v = dp / (1.0 + dt * dp);
                    let mut a_ns = [0.0; 3];
                    for a in 0..3 {
                        a_ns[a] = g[a] - gp[a] / rho_p;
                    }
                    // Stress gradient at the end of the step (implicit, no limiter).
                    let s = [0, 1, 2].map(|a| -sga[a] / rho_p);
                    *dpr = dpr_v;
                    *acc = [a_ns[0] + s[0], a_ns[1] + s[1], a_ns[2] + s[2]];
                });
        }
        if self.fluid.is_some() {
            let vol = self.grid.cell_volume();
            // One pass over the parcels, the three face lattices.
            let m = mapper(&self.grid, &self.geo, self.valid, self.unit_open);
            let p = &self.parcels;
            let (dpr, acc) = (&self.dprime, &self.accel);
            let rho_sp = &self.rho_species;
            let fl = self.fluid.as_mut().unwrap();
            let gpf = &fl.grad_p;
            let [b0, b1, b2] = &mut fl.beta;
            let [s0, s1, s2] = &mut fl.src;
            let [c0, c1, c2] = &mut fl.solids_coef;
            let [f0, f1, f2] = &mut fl.solids_flux;
            let [m0, m1, m2] = &mut fl.solids_mobility;
            self.dep.run_multi(
                p.len(),
                [0, 1, 2],
                |i| m.face_stencils(p.pos[i]),
                |i, a, st, v| {
                    let sv = p.solids_volume(i);
                    let mass = sv * rho_sp[p.species[i] as usize];
                    let gp = st.gather(&gpf[a]);
                    let x = p.vel[i][a] + dt * acc[i][a];
                    v[0] = mass * dpr[i] / vol;
                    v[1] = (mass * dpr[i] * x + sv * gp) / vol;
                    v[2] = sv * dt * dpr[i] / vol;
                    v[3] = sv * (1.0 - dt * dpr[i]) * x / vol;
                    v[4] = sv * (1.0 - dt * dpr[i]) * dt / (rho_sp[p.species[i] as usize] * vol);
                    true
                },
                [
                    &mut [b0, s0, c0, f0, m0].map(|v| v.as_mut_slice()),
                    &mut [b1, s1, c1, f1, m1].map(|v| v.as_mut_slice()),
                    &mut [b2, s2, c2, f2, m2].map(|v| v.as_mut_slice()),
                ],
            );
            for a in 0..3 {
                if self.grid.periodic[a] {
                    let fl = self.fluid.as_mut().unwrap();
                    sync_periodic_faces(&self.grid, a, &mut fl.beta[a]);
                    sync_periodic_faces(&self.grid, a, &mut fl.src[a]);
                    sync_periodic_faces(&self.grid, a, &mut fl.solids_coef[a]);
                    sync_periodic_faces(&self.grid, a, &mut fl.solids_flux[a]);
                    sync_periodic_faces(&self.grid, a, &mut fl.solids_mobility[a]);
                }
            }
        }
        self.timers.forces += t0.elapsed().as_secs_f64();
    }

    /// Stage 5: implicit parcel update and move.
    fn push(&mut self) {
        let t0 = Instant::now();
        let dt = self.dt;
        let n = self.parcels.len();
        self.exited.resize(n, false);
        let walls = self.scene.walls;
        {
            let m = mapper(&self.grid, &self.geo, self.valid, self.unit_open);
            let fl = self.fluid.as_ref();
            let geo = &self.geo;
            let (dpr, acc) = (&self.dprime, &self.accel);
            let rho_sp = &self.rho_species;
            let p = &mut self.parcels;
            let species = &p.species;
            let pos = &mut p.pos;
            let vel = &mut p.vel;
            let exited = &mut self.exited;
            pos.par_iter_mut()
                .zip(vel.par_iter_mut())
                .zip(exited.par_iter_mut())
                .enumerate()
                .for_each(|(i, ((x, v), ex))| {
                    let mut uf = [0.0; 3];
                    // The new pressure gradient (E6): what the forces stage gave
                    // with ∇p^n, corrected by −(∇p^{n+1} − ∇p^n)/ρp.
                    let mut ac = acc[i];
                    if let Some(f) = fl {
                        let rho_p = rho_sp[species[i] as usize];
                        let sts = m.face_stencils(*x);
                        for a in 0..3 {
                            let st = &sts[a];
                            let (mut dg, mut u) = (0.0, 0.0);
                            for q in 0..8 {
                                let k = st.idx[q];
                                dg += st.w[q] * (f.grad_p[a][k] - f.grad_p_old[a][k]);
                                u += st.w[q] * f.u[a][k];
                            }
                            uf[a] = u;
                            ac[a] -= dg / rho_p;
                        }
                    }
                    for a in 0..3 {
                        let xa = v[a] + dt * ac[a];
                        v[a] += dt * (dpr[i] * (uf[a] - xa) + ac[a]);
                    }
                    *ex = geo.move_parcel(
                        x,
                        v,
                        dt,
                        walls.normal_restitution,
                        walls.tangential_restitution,
                    ) == WallOutcome::Exited;
                });
        }
        self.timers.push += t0.elapsed().as_secs_f64();
    }

    /// Stage 3 alone (grid → parcel interpolation, drag, the fluid's
    /// implicit-drag sums): kernel entry point for `benches/kernels.rs`.
    #[doc(hidden)]
    pub fn bench_forces(&mut self) {
        self.parcel_forces();
    }

    /// Stage 5 alone (interpolation of the new fluid velocity, implicit
    /// update, move), on the D' and accelerations of the last forces stage:
    /// kernel entry point for `benches/kernels.rs`.
    #[doc(hidden)]
    pub fn bench_push(&mut self) {
        self.push();
    }

    /// Removes exited parcels and parcels with non-finite state (counted as lost).
    fn remove_exited(&mut self) {
        let mut i = 0;
        while i < self.parcels.len() {
            let p = &self.parcels;
            let finite = p.pos[i]
                .iter()
                .chain(p.vel[i].iter())
                .all(|v| v.is_finite());
            if self.exited[i] || !finite {
                let mass = p.solids_volume(i) * self.rho_species[p.species[i] as usize];
                if finite {
                    self.balance.parcels_exited += 1;
                    self.balance.mass_exited += mass;
                } else {
                    self.balance.parcels_lost += 1;
                    self.balance.mass_lost += mass;
                }
                self.parcels.swap_remove(i);
                self.exited.swap_remove(i);
            } else {
                i += 1;
            }
        }
    }

    /// Advances one step of length `self.dt` (chosen by the previous step).
    pub fn step(&mut self) -> Result<(), SolverError> {
        if self.dt <= 0.0 {
            return Ok(());
        }
        self.open_gates();
        let dt = self.dt;
        self.implicit_stress();
        self.parcel_forces();
        if self.fluid.is_some() {
            let t0 = Instant::now();
            let (tol, maxit) = (
                self.scene.time.pressure_tolerance,
                self.scene.time.pressure_max_iterations,
            );
            let grid = &self.grid;
            let geo = &self.geo;
            let g = self.scene.gravity;
            let fl = self.fluid.as_mut().unwrap();
            let res = fl.step(grid, dt, g, &geo.face_open, tol, maxit);
            self.timers.pressure += fl.pressure_seconds_last;
            self.timers.fluid += t0.elapsed().as_secs_f64() - fl.pressure_seconds_last;
            if let Err(e) = res {
                return Err(self.error(match e {
                    FluidError::PressureNotConverged { .. } | FluidError::NonFinite { .. } => {
                        e.to_string()
                    }
                }));
            }
        }
        let crossings = self.monitors.needs_old_positions();
        if crossings {
            self.old_pos.clear();
            self.old_pos.extend_from_slice(&self.parcels.pos);
        }
        self.push();
        if crossings {
            let t0 = Instant::now();
            self.monitors.record_crossings(
                &self.old_pos,
                &self.parcels,
                &self.rho_species,
                &self.exited,
            );
            self.timers.monitors += t0.elapsed().as_secs_f64();
        }
        self.remove_exited();
        self.time += dt;
        self.steps += 1;
        self.map_to_grid();
        self.choose_dt();
        if let Some(i) = self.theta_p.iter().position(|v| !v.is_finite()) {
            return Err(self.error(format!(
                "non-finite solids fraction in cell {:?}",
                self.grid.cell_ijk(i)
            )));
        }
        Ok(())
    }

    /// Removes the solids whose time has come (gates), and brings every
    /// quantity that depends on the open fractions up to date (the contract
    /// of [`Geometry::update`]): the parcels are re-mapped, the momentum's
    /// previous face fluid fraction is reset to the new one (opening space
    /// is not a fluid source), the stress solve's links are rebuilt, and Δt
    /// is chosen again.
    fn open_gates(&mut self) {
        if self.geo.next_removal().is_none_or(|t| self.time < t) {
            return;
        }
        let closed: [Vec<bool>; 3] =
            [0, 1, 2].map(|a| self.geo.face_open[a].iter().map(|o| *o <= 0.0).collect());
        if !self.geo.update(&self.grid, self.time) {
            return;
        }
        self.unit_open = unit_open(&self.geo);
        // Newly opened faces start with the fluid at rest.
        if let Some(f) = self.fluid.as_mut() {
            for a in 0..3 {
                for (u, c) in f.u[a].iter_mut().zip(&closed[a]) {
                    if *c {
                        *u = 0.0;
                    }
                }
            }
        }
        self.map_to_grid();
        if let Some(f) = self.fluid.as_mut() {
            for a in 0..3 {
                let (new, old) = (&f.theta_ff[a], &mut f.theta_ff_old[a]);
                old.copy_from_slice(new);
            }
        }
        if self.packing.is_some() {
            self.packing = Some(packing::Packing::new(
                &self.grid,
                &self.geo.cell_open,
                &self.geo.face_open,
            ));
        }
        let dt = self.dt;
        self.choose_dt();
        self.dt = self.dt.min(dt);
    }

    fn error(&self, message: String) -> SolverError {
        SolverError {
            step: self.steps,
            time: self.time,
            message,
        }
    }

    /// Has the run reached its end time?
    pub fn finished(&self) -> bool {
        self.time >= self.scene.time.end * (1.0 - 1e-12) || self.dt <= 0.0
    }
}

/// Memory held by a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Memory {
    pub parcels: usize,
    pub cells: usize,
    pub per_parcel: usize,
    pub per_cell: usize,
}

impl Memory {
    pub fn total(&self) -> usize {
        self.parcels * self.per_parcel + self.cells * self.per_cell
    }
}

impl Simulation {
    /// Bytes per parcel (store plus per-step scratch) and per cell (all
    /// cell and face arrays, deposition buffers included).
    pub fn memory_bytes(&self) -> Memory {
        let per_parcel = Parcels::BYTES_PER_PARCEL
            + 8
            + 24
            + 1
            + if self.monitors.needs_old_positions() {
                24
            } else {
                0
            };
        let nsp = self.rho_species.len();
        // Cell arrays: θp, τ, mobility, per species θp; three face arrays per axis (θp, ū_s, ∇τ).
        let mut per_cell = 8 * (3 + nsp) + 3 * 3 * 8;
        // Deposition buffers: (1 + nsp) cell quantities and 5 per face axis, CHUNKS copies.
        per_cell += crate::particles::mapping::CHUNKS * 8 * ((1 + nsp) + 3 * 5);
        if self.packing.is_some() {
            // θ*, θ̂, τ, residual, diagonal, preconditioner, five CG vectors, flag;
            // six links (12 B each) and one coefficient per face.
            per_cell += 8 * 11 + 1 + 6 * 12 + 3 * 8;
        }
        if self.fluid.is_some() {
            // Cells: p, θf, rhs, p', r, z, q, s, diag; faces: u, θf, θf°, β, src,
            // solids coefficient and flux, ∇p, û, d, K.
            per_cell += 8 * 9 + 3 * 11 * 8;
        }
        Memory {
            parcels: self.parcels.len(),
            cells: self.grid.ncells(),
            per_parcel,
            per_cell,
        }
    }
}
