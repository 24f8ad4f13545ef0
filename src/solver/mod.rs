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
//!
//! Between 3–4 and 5 the step checks its own move: when the forces of 3, or
//! the fluid's answer in 4, would move a parcel more than 0.9 of a cell, Δt
//! is shortened and 3–4 are taken again from the same state (see
//! [`Simulation::step`]).

mod checkpoint;
mod dt_warning;
pub mod init;
pub mod monitors;
pub mod packing;
pub mod shear;

use crate::fluid::{sync_periodic_faces, Fluid, FluidError, FluidSnapshot};
use crate::geometry::{Geometry, WallOutcome};
use crate::grid::Grid;
use crate::models::{damping, drag, friction, harris_crighton};
use crate::particles::mapping::{
    self, chunk_range, split_chunks, Deposit, FaceValidity, Lattice, Mapper, Stencil, CHUNKS,
};
use crate::particles::Parcels;
use crate::scene::{Boundary, Scene, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

pub use dt_warning::DT_CLAMP_WARN_FACTOR;
pub use init::FillReport;

/// Packing factor of the friction below which it is not computed (it would
/// change the velocity by less than 1e-12 of the normal-force impulse).
const FRICTION_FACTOR_MIN: f64 = 1e-12;

/// Smallest θp used to turn the stress gradient into an acceleration.
const THETA_P_MIN: f64 = 1e-6;

/// Cap of the collision damping rate 1/τD [1/s] (over-packed cells, on the
/// ε floor of θcp − θp): far above any 1/Δt, so the relaxation is complete
/// there, and finite, so that interpolating it stays finite.
const DAMPING_RATE_MAX: f64 = 1e30;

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
    open_block: &'a [bool],
) -> Mapper<'a> {
    let mut m = Mapper::new(
        grid,
        valid,
        &geo.cell_open,
        [&geo.face_open[0], &geo.face_open[1], &geo.face_open[2]],
    );
    m.open_block = open_block;
    m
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
    /// The next step's length, chosen at the end of the last one (the step
    /// may shorten it, see [`Simulation::step`]).
    pub dt: f64,
    pub dt_limit: DtLimit,
    /// The length of the last step taken (0 before the first).
    pub last_dt: f64,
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
    /// The frictional shear solve (when `[friction] frictional_shear` is on).
    pub shear: Option<shear::Shear>,
    /// Cell mobility 1/(ρp (1 + Δt Dp)) of the parcels [m³/kg] for that solve.
    mobility: Vec<f64>,
    /// Diameter giving each species' mean Stokes drag per mass, (Σv/Σ(v/d²))^½ [m].
    drag_diameter: Vec<f64>,
    /// Per-parcel implicit drag coefficient D' [1/s] and non-drag acceleration [m/s²] of this step.
    dprime: Vec<f64>,
    accel: Vec<Vec3>,
    /// Per-parcel factor 1/S of the friction's return map (empty without
    /// friction, where it is 1): the parcel's own velocity responds to the
    /// fluid velocity and to ∇p with Δt D'/S and Δt/(ρp S) (see `parcel_forces`).
    fric_scale: Vec<f64>,
    /// Per-parcel trial end-of-step velocity without stress and friction, and
    /// its face means (see `parcel_trial`); empty without a stress.
    trial: Vec<Vec3>,
    trial_vel: [Vec<f64>; 3],
    /// The volume [m³] a uniform solids fraction of 1 maps to at each cell
    /// and face node: the normaliser that turns deposited solids volume into
    /// θp (see [`init::mapping_norms`]). The open volume away from walls.
    cell_norm: Vec<f64>,
    /// Per cell: the stencils of points in it reach only fully open nodes
    /// ([`mapping::open_blocks`], [`Mapper::open_block`]).
    open_block: Vec<bool>,
    face_norm: [Vec<f64>; 3],
    /// Wall area per open volume of each cell [1/m], weighted by the wall
    /// normal stress per τp, K + (1 − K) cos²β (empty without friction).
    wall_density: Vec<f64>,
    /// Cell collision damping rate 1/τD [1/s] of the step (empty without
    /// collision damping; see [`damping`]).
    damping_rate: Vec<f64>,
    exited: Vec<bool>,
    old_pos: Vec<Vec3>,
    /// The fluid's state before a step that may be taken again (see [`Simulation::step`]).
    fluid_snapshot: FluidSnapshot,
    /// Deposition buffers of the face lattices 0–2 (5 quantities each) and
    /// the cells ([`DEP_CELL`]; the species' θp and the damping sums).
    dep: Deposit,
    valid: FaceValidity,
    pub timers: Timers,
    pub balance: Balance,
    pub fills: Vec<FillReport>,
    pub monitors: monitors::MonitorState,
    /// Density of each species [kg/m³].
    rho_species: Vec<f64>,
}

/// A problem with the scene found when building the simulation. One that
/// concerns a key of the case is made by [`SetupError::at_key`], so that
/// the case reader can point at it ([`SetupError::key`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SetupError(pub String);

impl SetupError {
    /// An error about the case key `key` (a path such as `fill[0].region`).
    pub fn at_key(key: &str, message: &str) -> Self {
        SetupError(format!("`{key}`: {message}"))
    }

    /// The key and the message of an error made by [`SetupError::at_key`].
    pub fn key(&self) -> Option<(&str, &str)> {
        let rest = self.0.strip_prefix('`')?;
        let (key, message) = rest.split_once("`: ")?;
        Some((key, message))
    }
}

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
            let key = if scene.solids.len() == 1 {
                "solid[0]"
            } else {
                "solid"
            };
            return Err(SetupError::at_key(
                key,
                "the solids fill the whole domain: no open cell is left",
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
        init::check_fills(&fills)?;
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
            shear: None,
            mobility: vec![0.0; nc],
            drag_diameter: vec![0.0; nsp],
            dprime: Vec::new(),
            accel: Vec::new(),
            fric_scale: Vec::new(),
            cell_norm: Vec::new(),
            open_block: Vec::new(),
            face_norm: [Vec::new(), Vec::new(), Vec::new()],
            trial: Vec::new(),
            trial_vel: if scene.stress.is_some() {
                faces(0.0)
            } else {
                [Vec::new(), Vec::new(), Vec::new()]
            },
            wall_density: Vec::new(),
            damping_rate: if scene.damping.is_some() {
                vec![0.0; nc]
            } else {
                Vec::new()
            },
            exited: Vec::new(),
            last_dt: 0.0,
            old_pos: Vec::new(),
            fluid_snapshot: FluidSnapshot::default(),
            dep: Deposit::lattices(&[
                (grid.nfaces(0), 5),
                (grid.nfaces(1), 5),
                (grid.nfaces(2), 5),
                (nc, (1 + nsp).max(2)),
            ]),
            valid: FaceValidity { ends },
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
            sim.packing = Some(sim.new_packing());
        }
        if scene.friction.is_some_and(|f| f.frictional_shear) {
            sim.shear = Some(shear::Shear::new(&sim.grid));
        }
        sim.refresh_open_fractions();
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
        // The forces at rest (drag coefficient, gravity and ∇p; Δt = 0, so
        // `dprime` is D itself) for the first step's parcel CFL limit.
        sim.parcel_trial();
        sim.choose_dt();
        Ok(sim)
    }

    /// The scene asks for the realised stress operator.
    fn realised_operator(&self) -> bool {
        self.scene.stress.is_some_and(|s| s.realised_operator)
    }

    /// The implicit stress solve for the current open fractions (gates
    /// change them; the links follow).
    pub(crate) fn new_packing(&self) -> packing::Packing {
        packing::Packing::new(
            &self.grid,
            &self.geo.cell_open,
            &self.geo.face_open,
            self.geo.parcel_outlets(),
            self.realised_operator(),
        )
    }

    /// Recomputes what follows from the open fractions (at setup, after a
    /// gate opens, after a restore): the mapping normalisers and, with
    /// friction, the wall area per volume.
    pub(crate) fn refresh_open_fractions(&mut self) {
        (self.cell_norm, self.face_norm) = init::mapping_norms(&self.grid, &self.geo, self.valid);
        let g = &self.geo;
        self.open_block = mapping::open_blocks(
            &self.grid,
            self.valid,
            &g.cell_open,
            [&g.face_open[0], &g.face_open[1], &g.face_open[2]],
        );
        if let Some(fr) = self.scene.friction {
            // The wall normal stress per τp: K + (1 − K) cos²β, β between the
            // wall normal and gravity (see [`friction`]).
            let g = self.scene.gravity;
            let gn = norm(g);
            self.wall_density = self
                .geo
                .wall_area_vectors(&self.grid)
                .iter()
                .map(|w| {
                    let a = norm(*w);
                    if a <= 0.0 {
                        return 0.0;
                    }
                    let c2 = if gn > 0.0 {
                        let c = (w[0] * g[0] + w[1] * g[1] + w[2] * g[2]) / (a * gn);
                        c * c
                    } else {
                        0.0
                    };
                    a * (fr.janssen_k + (1.0 - fr.janssen_k) * c2)
                })
                .collect();
        }
    }

    pub fn mapper(&self) -> Mapper<'_> {
        mapper(&self.grid, &self.geo, self.valid, &self.open_block)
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
        // The face solids fraction and velocity serve the fluid and the
        // stress (and friction, which needs the stress) only.
        let faces = self.fluid.is_some() || self.scene.stress.is_some();
        {
            let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
            let p = &self.parcels;
            // The output slices: a fixed array (no allocation in the step) for
            // up to 15 species, a vector beyond.
            let (tp, ts) = (&mut self.theta_p, &mut self.theta_p_species);
            let mut fixed: [&mut [f64]; 16] = Default::default();
            let mut many: Vec<&mut [f64]> = Vec::new();
            let outs: &mut [&mut [f64]] = if nsp < 16 {
                fixed[0] = tp.as_mut_slice();
                for (o, s) in fixed[1..].iter_mut().zip(ts.iter_mut()) {
                    *o = s.as_mut_slice();
                }
                &mut fixed[..1 + nsp]
            } else {
                many.push(tp.as_mut_slice());
                many.extend(ts.iter_mut().map(|s| s.as_mut_slice()));
                &mut many
            };
            // θp per species on the cells; with faces, also θpf and the
            // solids momentum on the three face lattices, in the same pass.
            let cell_values = |i: usize, v: &mut [f64]| {
                let sv = p.solids_volume(i);
                v.iter_mut().for_each(|x| *x = 0.0);
                v[0] = sv;
                v[1 + p.species[i] as usize] = sv;
                true
            };
            if faces {
                let [t0, t1, t2] = &mut self.theta_pf;
                let [u0, u1, u2] = &mut self.solids_vel;
                self.dep.run_multi(
                    p.len(),
                    [0, 1, 2, DEP_CELL],
                    |i| m.stencils(p.pos[i]),
                    |i, k, _, v| {
                        if k == DEP_CELL {
                            return cell_values(i, v);
                        }
                        let sv = p.solids_volume(i);
                        v[0] = sv;
                        v[1] = sv * p.vel[i][k];
                        true
                    },
                    [
                        &mut [t0.as_mut_slice(), u0.as_mut_slice()],
                        &mut [t1.as_mut_slice(), u1.as_mut_slice()],
                        &mut [t2.as_mut_slice(), u2.as_mut_slice()],
                        outs,
                    ],
                );
            } else {
                self.dep.run_multi(
                    p.len(),
                    [DEP_CELL],
                    |i| [m.stencil(Lattice::Cell, p.pos[i])],
                    |i, _, _, v| cell_values(i, v),
                    [outs],
                );
            }
        }
        let norm = &self.cell_norm;
        let scale = |v: &mut Vec<f64>| {
            v.par_iter_mut()
                .zip(norm.par_iter())
                .for_each(|(x, n)| *x = if *n > 0.0 { *x / n } else { 0.0 });
        };
        scale(&mut self.theta_p);
        for s in self.theta_p_species.iter_mut() {
            scale(s);
        }
        for a in (0..3).filter(|_| faces) {
            let fnorm = &self.face_norm[a];
            self.theta_pf[a]
                .par_iter_mut()
                .zip(self.solids_vel[a].par_iter_mut())
                .zip(fnorm.par_iter())
                .for_each(|((t, u), n)| {
                    *u = if *t > 0.0 { *u / *t } else { 0.0 };
                    *t = if *n > 0.0 { *t / n } else { 0.0 };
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
            &self.trial_vel,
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
            let outlet = self.geo.parcel_outlets()[a];
            self.stress_grad[a]
                .par_iter_mut()
                .enumerate()
                .for_each(|(f, sg)| {
                    let ijk = grid.face_ijk(a, f);
                    let i = ijk[a];
                    // An outlet parcels leave through: stress free outside
                    // (τ = 0 one cell out, as in the implicit solve).
                    if (i == 0 && outlet[0]) || (i == n && outlet[1]) {
                        let mut c = ijk;
                        c[a] = if i == 0 { 0 } else { n - 1 };
                        let tc = tau[grid.cell(c[0], c[1], c[2])];
                        let g = if i == 0 { tc / h } else { -tc / h };
                        *sg = g / tpf[f].max(THETA_P_MIN);
                        return;
                    }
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

    /// Stage 3b: the frictional shear stress of the packed solids (see
    /// [`shear`]), from this step's τp and the trial velocities.
    fn frictional_shear(&mut self) {
        let (Some(sh), Some(fr), Some(st)) = (
            self.shear.as_mut(),
            self.scene.friction.as_ref(),
            self.scene.stress,
        ) else {
            return;
        };
        let t0 = Instant::now();
        sh.solve(&shear::ShearInput {
            grid: &self.grid,
            cell_open: &self.geo.cell_open,
            face_open: &self.geo.face_open,
            theta_p: &self.theta_p,
            theta_p_species: &self.theta_p_species,
            rho_species: &self.rho_species,
            theta_pf: &self.theta_pf,
            trial_vel: &self.trial_vel,
            tau: &self.tau,
            friction: fr,
            theta_cp: st.theta_cp,
            dt: self.dt,
        });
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
            let rate = f.max_rate(grid, &self.geo.face_open);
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
        take(self.parcel_cfl_dt(), DtLimit::ParcelCfl);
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

    /// Per axis, the largest fluid or parcel speed: a bound on the fluid's
    /// speed at the step's end (drag only relaxes the two towards each
    /// other); zero without a fluid.
    fn speed_bound(&self) -> Vec3 {
        match &self.fluid {
            Some(f) => {
                let vp = self
                    .parcels
                    .vel
                    .par_iter()
                    .map(|v| v.map(f64::abs))
                    .reduce(|| [0.0; 3], |x, y| [0, 1, 2].map(|a| x[a].max(y[a])));
                [0, 1, 2].map(|a| {
                    f.u[a]
                        .par_iter()
                        .map(|v| v.abs())
                        .reduce(|| 0.0, f64::max)
                        .max(vp[a])
                })
            }
            None => [0.0; 3],
        }
    }

    /// The parcel CFL limit: the largest Δt by which no parcel moves more
    /// than `time.cfl_parcel` of a cell along any axis, at the speed it has
    /// at the *end* of the step (E7 moves it by Δt v'), not the one at its
    /// start: from rest a parcel would otherwise fall many cells in its
    /// first step. Per axis, the implicit update E6 bounds the end speed by
    /// `(|v| + Δt |a| + Δt D |uf|)/(1 + Δt D)`, with `a` the parcel's
    /// non-drag acceleration and `D` its drag coefficient of the last step
    /// (at setup, those of the initial state) and `|uf|` the largest
    /// fluid or parcel speed (the fluid's speed at the step's end is at most
    /// the larger of the two); [`parcel_step_bound`] solves
    /// `Δt · bound ≤ cfl_parcel h` in closed form. One parallel reduction.
    fn parcel_cfl_dt(&self) -> f64 {
        let n = self.parcels.len();
        let h = self.grid.h;
        let cfl = self.scene.time.cfl_parcel;
        let g = self.scene.gravity;
        // The fluid's speed at the step's end: at most the larger of its
        // own and the parcels' (drag only relaxes the two towards each
        // other), so that a fast parcel that drags the fluid along within
        // the step is not taken to stop (a 40 µm bead at 0.23 m/s in water
        // moved 1.1 cells in a step that assumed the fluid at rest).
        let uf_max = self.speed_bound();
        // The last step's forces, when they belong to the parcels present.
        let last = self.accel.len() == n && self.dprime.len() == n;
        let (acc, dpr, fsc) = (&self.accel, &self.dprime, &self.fric_scale);
        let dt_old = self.dt;
        self.parcels
            .vel
            .par_iter()
            .enumerate()
            .map(|(i, v)| {
                let (a, d) = if last {
                    // `dprime` holds D' = D/(1 + Δt D/S) and the parcel's own
                    // velocity relaxes with D/S (see `parcel_forces`):
                    // D/S = D'/S / (1 − Δt D'/S).
                    let is = if fsc.len() == n { fsc[i] } else { 1.0 };
                    let q = (dt_old * dpr[i] * is).min(1.0 - 1e-12);
                    (acc[i], dpr[i] * is / (1.0 - q))
                } else {
                    (g, 0.0)
                };
                // Also at the start-of-step speed: the estimate of the end
                // speed takes the last step's forces, and a parcel that
                // slows within this step still moves at its start speed
                // while it slows.
                (0..3)
                    .map(|k| {
                        let l = cfl * h[k];
                        let start = if v[k] != 0.0 {
                            l / v[k].abs()
                        } else {
                            f64::INFINITY
                        };
                        parcel_step_bound(v[k].abs(), a[k].abs(), d, uf_max[k], l).min(start)
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .reduce(|| f64::INFINITY, f64::min)
    }

    /// Stage 3a: per parcel, the drag coefficient D (kept in `dprime` until
    /// [`Simulation::parcel_forces`]), the acceleration by gravity and ∇p^n
    /// (in `accel`), and — when the scene has a particle stress — the trial
    /// end-of-step velocity without the stress, `(v + Δt a + Δt D uf)/(1 + Δt D)`,
    /// whose face means (`trial_vel`) the stress solve predicts θ* from: the
    /// stress then answers the compaction this step's gravity, pressure and
    /// drag would cause, not last step's.
    fn parcel_trial(&mut self) {
        let t0 = Instant::now();
        let n = self.parcels.len();
        self.dprime.resize(n, 0.0);
        self.accel.resize(n, [0.0; 3]);
        let stress = self.scene.stress.is_some();
        if stress {
            self.trial.resize(n, [0.0; 3]);
        }
        let dt = self.dt;
        let g = self.scene.gravity;
        let hind = self.scene.drag.hindrance;
        {
            let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
            let p = &self.parcels;
            let fl = self.fluid.as_ref();
            let rho_sp = &self.rho_species;
            // The parcel's (D, a, trial velocity), from its stencils on the
            // face lattices 0–2 and the cells (one set of axis weights).
            let kernel = |i: usize, sts: &[Stencil; 4]| -> (f64, Vec3, Vec3) {
                let rho_p = rho_sp[p.species[i] as usize];
                let mut uf = [0.0; 3];
                let mut gp = [0.0; 3];
                let mut dp = 0.0;
                if let Some(f) = fl {
                    // One stencil per axis for the fluid velocity and the pressure gradient.
                    let mut slip2 = 0.0;
                    for (a, st) in sts[..3].iter().enumerate() {
                        let (mut u, mut gpa) = (0.0, 0.0);
                        for q in 0..8 {
                            u += st.w[q] * f.u[a][st.idx[q] as usize];
                            gpa += st.w[q] * f.grad_p[a][st.idx[q] as usize];
                        }
                        uf[a] = u;
                        gp[a] = gpa;
                        slip2 += (u - p.vel[i][a]).powi(2);
                    }
                    let tf = sts[3].gather(&f.theta_f);
                    let r = 0.5 * p.diameter[i];
                    dp = drag::drag_per_mass(hind, f.rho, f.mu, rho_p, r, slip2.sqrt(), tf);
                }
                let ac = [0, 1, 2].map(|a| g[a] - gp[a] / rho_p);
                let v = p.vel[i];
                let tr = [0, 1, 2].map(|a| (v[a] + dt * ac[a] + dt * dp * uf[a]) / (1.0 + dt * dp));
                (dp, ac, tr)
            };
            if stress {
                // The face means of the trial velocities in the same pass
                // (with the weights of θpf: the parcels have not moved).
                let states = chunk_states(&mut self.dprime, &mut self.accel, &mut self.trial, n);
                let [v0, v1, v2] = &mut self.trial_vel;
                self.dep.run_prepared(
                    n,
                    [0, 1, 2, DEP_CELL],
                    states,
                    |i| m.stencils(p.pos[i]),
                    |(d, acc, tr), i, l, sts| (d[l], acc[l], tr[l]) = kernel(i, sts),
                    |(_, _, tr), i, l, k, _, v| {
                        v[0] = p.solids_volume(i) * tr[l][k];
                        true
                    },
                    [
                        &mut [v0.as_mut_slice()],
                        &mut [v1.as_mut_slice()],
                        &mut [v2.as_mut_slice()],
                        &mut [],
                    ],
                );
            } else {
                self.dprime
                    .par_iter_mut()
                    .zip(self.accel.par_iter_mut())
                    .enumerate()
                    .for_each(|(i, (d, acc))| (*d, *acc, _) = kernel(i, &m.stencils(p.pos[i])));
            }
        }
        if stress {
            self.normalise_face_means();
        }
        self.timers.forces += t0.elapsed().as_secs_f64();
    }

    /// Face means (into `trial_vel`) of the parcels' velocities, with the
    /// weights of θpf (the parcels' positions of the step's mapping). The
    /// trial velocities' face means are deposited in `parcel_trial`'s pass.
    fn face_means_of_velocity(&mut self) {
        {
            let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
            let p = &self.parcels;
            let [v0, v1, v2] = &mut self.trial_vel;
            self.dep.run_multi(
                p.len(),
                [0, 1, 2],
                |i| m.face_stencils(p.pos[i]),
                |i, a, _, v| {
                    v[0] = p.solids_volume(i) * p.vel[i][a];
                    true
                },
                [
                    &mut [v0.as_mut_slice()],
                    &mut [v1.as_mut_slice()],
                    &mut [v2.as_mut_slice()],
                ],
            );
        }
        self.normalise_face_means();
    }

    /// The face sums of `trial_vel` divided by their weights θpf × the
    /// mapping normaliser (0 where no parcel is).
    fn normalise_face_means(&mut self) {
        for a in 0..3 {
            let (tpf, fnorm) = (&self.theta_pf[a], &self.face_norm[a]);
            self.trial_vel[a]
                .par_iter_mut()
                .zip(tpf.par_iter())
                .zip(fnorm.par_iter())
                .for_each(|((u, t), n)| {
                    let w = t * n;
                    *u = if w > 0.0 { *u / w } else { 0.0 };
                });
            if self.grid.periodic[a] {
                sync_periodic_faces(&self.grid, a, &mut self.trial_vel[a]);
            }
        }
    }

    /// Stage 3c: per-parcel D' and acceleration, and the fluid's implicit-drag sums.
    ///
    /// The implicit update E6 of a parcel is `v' = (xa + Δt D uf)/(1 + Δt D)`
    /// with `xa = v + Δt a` (a: every force but drag; the stress gradient is
    /// the end-of-step one from the implicit solve). Friction (E13, see
    /// [`friction`]) adds an implicit pull `D_f` toward the velocity `u_r` of
    /// the supporting material: `v' = (xa + Δt D_f u_r + Δt D uf)/(1 + Δt D + Δt D_f)`,
    /// with `D_f` set by the Coulomb return map on the trial velocity. With
    /// `S = 1 + Δt D_f` this is the frictionless form with `xa' = (xa + (S − 1) u_r)/S`
    /// in place of `xa`: the drag on the fluid is `m D'(uf − xa')` with
    /// `D' = D/(1 + Δt D/S)`, and the parcel's own velocity is
    /// `xa' + (Δt D'/S)(uf − xa')`. `accel` stores `(xa' − v)/Δt`, `dprime` D',
    /// `fric_scale` 1/S.
    fn parcel_forces(&mut self) {
        let t0 = Instant::now();
        let n = self.parcels.len();
        // Friction needs a stress (the case reader refuses it without one) and
        // runs inside the stress branch below.
        let fric = self.scene.friction;
        if fric.is_some() {
            self.fric_scale.resize(n, 1.0);
        } else {
            self.fric_scale.clear();
        }
        let dt = self.dt;
        let stress = self.scene.stress;
        let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
        let grid = &self.grid;
        let hmin = grid.min_spacing();
        let p = &self.parcels;
        let rho_sp = &self.rho_species;
        let sg = &self.stress_grad;
        let (theta_p, tau, usol) = (&self.theta_p, &self.tau, &self.solids_vel);
        let (wall_density, cell_open) = (&self.wall_density, &self.geo.cell_open);
        let trial = &self.trial;
        let shear = self.shear.as_ref().map(|s| &s.accel);
        // The parcel's (D', (xa' − v)/Δt, 1/S) from its D, its non-stress
        // acceleration and its stencils on the face lattices.
        let kernel = |i: usize, dp: f64, ac: Vec3, sts: &[Stencil; 3]| -> (f64, Vec3, f64) {
            let Some(stress) = stress else {
                return (dp / (1.0 + dt * dp), ac, 1.0);
            };
            let x = p.pos[i];
            let rho_p = rho_sp[p.species[i] as usize];
            let mut s = [0.0; 3];
            for (a, st) in sts.iter().enumerate() {
                s[a] = if stress.realised_operator {
                    -m.nearest_along(st, a, x).gather(&sg[a]) / rho_p
                } else {
                    -st.gather(&sg[a]) / rho_p
                };
            }
            if stress.one_sided {
                // Not pushed along its motion by packed sand it is leaving
                // (see `StressSpec::one_sided`); over-packing is relieved.
                let tr = trial[i];
                let along = tr[0] * s[0] + tr[1] * s[1] + tr[2] * s[2];
                let s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
                if along > s2 * dt && m.interpolate(Lattice::Cell, theta_p, x) < stress.theta_cp {
                    s = [0.0; 3];
                }
            }
            let mut acc = [0.0; 3];
            let mut sh = [0.0; 3];
            if let Some(sa) = shear {
                for (a, st) in sts.iter().enumerate() {
                    sh[a] = st.gather(&sa[a]);
                }
            }
            for a in 0..3 {
                acc[a] = ac[a] + s[a] + sh[a];
            }
            match fric.as_ref() {
                Some(fr) => {
                    let fi = FrictionInput {
                        fr,
                        theta_cp: stress.theta_cp,
                        m: &m,
                        grid,
                        hmin,
                        theta_p,
                        tau,
                        usol,
                        wall_density,
                        cell_open,
                    };
                    let tr = [0, 1, 2].map(|a| trial[i][a] + dt * (s[a] + sh[a]) / (1.0 + dt * dp));
                    let (d, inv_s) =
                        friction_update(&fi, x, p.vel[i], rho_p, dp, tr, s, dt, &mut acc);
                    (d, acc, inv_s)
                }
                None => (dp / (1.0 + dt * dp), acc, 1.0),
            }
        };
        // The per-parcel results into `dprime`, `accel` and (with friction)
        // `fric_scale`, chunk `l`-th parcel by parcel.
        let update = |(d, acc, fs): &mut (&mut [f64], &mut [Vec3], &mut [f64]),
                      i: usize,
                      l: usize,
                      sts: &[Stencil; 3]| {
            let (dd, aa, ff) = kernel(i, d[l], acc[l], sts);
            (d[l], acc[l]) = (dd, aa);
            if !fs.is_empty() {
                fs[l] = ff;
            }
        };
        let states = chunk_states(&mut self.dprime, &mut self.accel, &mut self.fric_scale, n);
        if let Some(fl) = self.fluid.as_mut() {
            // The fluid's implicit-drag sums on the three face lattices, in
            // the same pass over the parcels and with the same stencils.
            let [b0, b1, b2] = &mut fl.beta;
            let [s0, s1, s2] = &mut fl.src;
            let [c0, c1, c2] = &mut fl.solids_coef;
            let [f0, f1, f2] = &mut fl.solids_flux;
            let [m0, m1, m2] = &mut fl.solids_mobility;
            self.dep.run_prepared(
                n,
                [0, 1, 2],
                states,
                |i| m.face_stencils(p.pos[i]),
                update,
                |(dpr, acc, fsc), i, l, a, _, v| {
                    let sv = p.solids_volume(i);
                    let mass = sv * rho_sp[p.species[i] as usize];
                    let x = p.vel[i][a] + dt * acc[l][a];
                    // 1/S of the friction (1 without): the parcel's own response.
                    let is = if fsc.is_empty() { 1.0 } else { fsc[l] };
                    let dps = dpr[l] * is;
                    // Per unit volume of the face node: scaled by 1/N below.
                    v[0] = mass * dpr[l];
                    v[1] = mass * dpr[l] * x;
                    v[2] = sv * dt * dps;
                    v[3] = sv * (1.0 - dt * dps) * x;
                    v[4] = sv * (1.0 - dt * dps) * dt * is / rho_sp[p.species[i] as usize];
                    true
                },
                [
                    &mut [
                        b0.as_mut_slice(),
                        s0.as_mut_slice(),
                        c0.as_mut_slice(),
                        f0.as_mut_slice(),
                        m0.as_mut_slice(),
                    ],
                    &mut [
                        b1.as_mut_slice(),
                        s1.as_mut_slice(),
                        c1.as_mut_slice(),
                        f1.as_mut_slice(),
                        m1.as_mut_slice(),
                    ],
                    &mut [
                        b2.as_mut_slice(),
                        s2.as_mut_slice(),
                        c2.as_mut_slice(),
                        f2.as_mut_slice(),
                        m2.as_mut_slice(),
                    ],
                ],
            );
        } else {
            states.into_par_iter().enumerate().for_each(|(c, mut st)| {
                let r = chunk_range(n, c);
                let start = r.start;
                for i in r {
                    let sts = if stress.is_some() {
                        m.face_stencils(p.pos[i])
                    } else {
                        [Stencil::EMPTY; 3]
                    };
                    update(&mut st, i, i - start, &sts);
                }
            });
        }
        if self.fluid.is_some() {
            for a in 0..3 {
                {
                    // Per unit open volume of each face node (its mapping normaliser), so
                    // that a face cut by a wall sees the drag of the parcels next to it
                    // at full strength.
                    let fl = self.fluid.as_mut().unwrap();
                    let nf = &self.face_norm[a];
                    for arr in [
                        &mut fl.beta[a],
                        &mut fl.src[a],
                        &mut fl.solids_coef[a],
                        &mut fl.solids_flux[a],
                        &mut fl.solids_mobility[a],
                    ] {
                        arr.par_iter_mut()
                            .zip(nf.par_iter())
                            .for_each(|(v, n)| *v = if *n > 0.0 { *v / n } else { 0.0 });
                    }
                }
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
        let damp = self.scene.damping.is_some();
        {
            let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
            let fl = self.fluid.as_ref();
            let geo = &self.geo;
            let (dpr, acc, fsc) = (&self.dprime, &self.accel, &self.fric_scale);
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
                    // 1/S of the friction (1 without): see `parcel_forces`.
                    let is = if fsc.is_empty() { 1.0 } else { fsc[i] };
                    let rho_p = rho_sp[species[i] as usize];
                    *v = end_velocity(&m, fl, *x, *v, acc[i], dpr[i], is, rho_p, dt);
                    // With collision damping the move waits for it.
                    if !damp {
                        *ex = geo.move_parcel(
                            x,
                            v,
                            dt,
                            walls.normal_restitution,
                            walls.tangential_restitution,
                        ) == WallOutcome::Exited;
                    }
                });
        }
        if damp {
            self.collision_damping();
            let geo = &self.geo;
            let p = &mut self.parcels;
            p.pos
                .par_iter_mut()
                .zip(p.vel.par_iter_mut())
                .zip(self.exited.par_iter_mut())
                .for_each(|((x, v), ex)| {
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

    /// Collision damping ([`damping`], O'Rourke & Snider 2010), after the
    /// implicit update and before the move: the face means ū of the new
    /// parcel velocities (into `trial_vel`, whose use — the stress
    /// prediction — is over; with the weights of θpf, as the parcels have
    /// not moved yet), each parcel's collision frequency against them, the
    /// cells' collision-weighted mean frequency and damping rate 1/τD, and
    /// the implicit relaxation `v += (ū − v) x/(x + 2)`, `x = Δt/τD`, of
    /// every parcel toward ū at its position.
    fn collision_damping(&mut self) {
        let (Some(dspec), Some(st)) = (self.scene.damping, self.scene.stress) else {
            return;
        };
        let dt = self.dt;
        self.face_means_of_velocity();
        // Σ np f² (into `mobility`, whose use is over) and Σ np f per cell.
        {
            let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
            let p = &self.parcels;
            let (ubar, tp) = (&self.trial_vel, &self.theta_p);
            self.dep.run_multi(
                p.len(),
                [DEP_CELL],
                |i| [m.stencil(Lattice::Cell, p.pos[i])],
                |i, _, _, v| {
                    let x = p.pos[i];
                    let mut w2 = 0.0;
                    for (a, ub) in ubar.iter().enumerate() {
                        let u = m.interpolate(Lattice::Face(a), ub, x);
                        w2 += (p.vel[i][a] - u).powi(2);
                    }
                    let th = m.interpolate(Lattice::Cell, tp, x);
                    let f = damping::collision_frequency(th, 0.5 * p.diameter[i], w2.sqrt());
                    v[0] = p.np[i] * f * f;
                    v[1] = p.np[i] * f;
                    true
                },
                [&mut [
                    self.mobility.as_mut_slice(),
                    self.damping_rate.as_mut_slice(),
                ]],
            );
        }
        self.damping_rate
            .par_iter_mut()
            .zip(self.mobility.par_iter())
            .zip(self.theta_p.par_iter())
            .for_each(|((r, num), th)| {
                *r = if *r > 0.0 {
                    damping::inverse_time(&dspec, &st, *th, num / *r).min(DAMPING_RATE_MAX)
                } else {
                    0.0
                };
            });
        let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
        let (ubar, rate) = (&self.trial_vel, &self.damping_rate);
        let p = &mut self.parcels;
        p.vel
            .par_iter_mut()
            .zip(p.pos.par_iter())
            .for_each(|(v, x)| {
                let k = damping::relaxation(dt * m.interpolate(Lattice::Cell, rate, *x));
                if k > 0.0 {
                    for a in 0..3 {
                        let u = m.interpolate(Lattice::Face(a), &ubar[a], *x);
                        v[a] += (u - v[a]) * k;
                    }
                }
            });
    }

    /// Stage 3 alone (the trial velocities, the stress solve, the forces and
    /// the fluid's implicit-drag sums): kernel entry point for `benches/kernels.rs`.
    #[doc(hidden)]
    pub fn bench_forces(&mut self) {
        self.parcel_trial();
        self.implicit_stress();
        self.frictional_shear();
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
                // The last step's forces stay with their parcels (the next
                // Δt is chosen from them).
                for v in [&mut self.dprime, &mut self.fric_scale] {
                    if v.len() > i {
                        v.swap_remove(i);
                    }
                }
                if self.accel.len() > i {
                    self.accel.swap_remove(i);
                }
            } else {
                i += 1;
            }
        }
    }

    /// Advances one step of length `self.dt` (chosen by the previous step),
    /// or shorter when its own forces would move a parcel more than
    /// [`STEP_MOVE_LIMIT`] of a cell; `self.last_dt` is the length taken.
    pub fn step(&mut self) -> Result<(), SolverError> {
        if self.dt <= 0.0 {
            return Ok(());
        }
        self.open_gates();
        self.step_forces();
        // The step was chosen from the last step's forces (the parcel CFL
        // limit). When this step's own would move a parcel more than
        // STEP_MOVE_LIMIT of a cell — the implicit stress, and the fluid's
        // answer to it, can change that much from one step to the next —
        // the step is shortened and taken again from the same state: no
        // parcel has moved yet, and the fluid is put back from a snapshot.
        // The checks' time counts as the push's (they compute its move ahead of it).
        // The largest fluid and parcel speeds: a retry changes neither (no
        // parcel has moved, the fluid is put back).
        let t0 = Instant::now();
        let uf_max = self.speed_bound();
        self.timers.push += t0.elapsed().as_secs_f64();
        let mut redos = 0;
        loop {
            let t0 = Instant::now();
            let (bound, slow) = self.force_move_bound(uf_max);
            self.timers.push += t0.elapsed().as_secs_f64();
            let retry = redos < STEP_REDOS;
            if retry && bound > STEP_MOVE_LIMIT {
                self.shorten_step(bound);
                redos += 1;
                continue;
            }
            // The bound leaves out the new pressure gradient and fluid
            // velocity: after the fluid step a cheap bound with them, and
            // where that comes near a cell the end velocities themselves.
            let t0 = Instant::now();
            let guard = retry
                && match &self.fluid {
                    Some(f) => {
                        self.fluid_snapshot.save(f);
                        true
                    }
                    None => false,
                };
            self.timers.push += t0.elapsed().as_secs_f64();
            self.fluid_step()?;
            let t0 = Instant::now();
            let fb = if guard {
                self.fluid_move_bound(slow)
            } else {
                0.0
            };
            let moved = if guard && fb > STEP_MOVE_LIMIT {
                self.end_move()
            } else {
                0.0
            };
            self.timers.push += t0.elapsed().as_secs_f64();
            if moved > STEP_MOVE_LIMIT {
                if let Some(f) = self.fluid.as_mut() {
                    self.fluid_snapshot.restore(f);
                }
                self.shorten_step(moved);
                redos += 1;
                continue;
            }
            break;
        }
        let dt = self.dt;
        self.last_dt = dt;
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

    /// Stages 3a–3c: the trial velocities, the stress solve, the frictional
    /// shear and the parcel forces at the step `self.dt`.
    fn step_forces(&mut self) {
        self.parcel_trial();
        self.implicit_stress();
        self.frictional_shear();
        self.parcel_forces();
    }

    /// Stage 4: the fluid step (momentum predictor with the implicit drag,
    /// pressure correction), when the scene has a fluid.
    fn fluid_step(&mut self) -> Result<(), SolverError> {
        if self.fluid.is_none() {
            return Ok(());
        }
        let t0 = Instant::now();
        let (tol, maxit) = (
            self.scene.time.pressure_tolerance,
            self.scene.time.pressure_max_iterations,
        );
        let grid = &self.grid;
        let geo = &self.geo;
        let g = self.scene.gravity;
        let fl = self.fluid.as_mut().unwrap();
        let res = fl.step(grid, self.dt, g, &geo.face_open, tol, maxit);
        self.timers.pressure += fl.pressure_seconds_last;
        self.timers.fluid += t0.elapsed().as_secs_f64() - fl.pressure_seconds_last;
        if let Err(e) = res {
            return Err(self.error(match e {
                FluidError::PressureNotConverged { .. } | FluidError::NonFinite { .. } => {
                    e.to_string()
                }
            }));
        }
        Ok(())
    }

    /// The largest move, in cells along an axis, the forces just computed
    /// can give a parcel by the step's end, before the fluid step; and per
    /// axis the largest `(1 − q)|xa'|` (for [`Simulation::fluid_move_bound`]).
    /// The end speed is bounded per axis as the push forms it, `v' = xa' +
    /// q (uf − xa')` with `xa' = v + Δt a` and `q = Δt D'/S ∈ [0, 1)`: `|v'| ≤
    /// (1 − q)|xa'| + q |uf|max`, `uf_max` the largest fluid or parcel speed
    /// ([`Simulation::speed_bound`], as in the parcel CFL limit). Without a
    /// fluid (q = 0) it is the move.
    fn force_move_bound(&self, uf_max: Vec3) -> (f64, Vec3) {
        let n = self.parcels.len();
        if n == 0 || self.dprime.len() != n || self.accel.len() != n {
            return (0.0, [0.0; 3]);
        }
        let dt = self.dt;
        let h = self.grid.h;
        let (acc, dpr, fsc) = (&self.accel, &self.dprime, &self.fric_scale);
        self.parcels
            .vel
            .par_iter()
            .enumerate()
            .map(|(i, v)| {
                let is = if fsc.len() == n { fsc[i] } else { 1.0 };
                let q = (dt * dpr[i] * is).clamp(0.0, 1.0);
                let slow = [0, 1, 2].map(|k| (1.0 - q) * (v[k] + dt * acc[i][k]).abs());
                let bound = (0..3)
                    .map(|k| dt * (slow[k] + q * uf_max[k]) / h[k])
                    .fold(0.0, f64::max);
                (bound, slow)
            })
            .reduce(
                || (0.0, [0.0; 3]),
                |x, y| (x.0.max(y.0), [0, 1, 2].map(|k| x.1[k].max(y.1[k]))),
            )
    }

    /// After the fluid step, a bound on the push's largest move in cells:
    /// per axis `Δt (slow + Δt G + U) / h` with `slow` the largest `(1 −
    /// q)|xa'|` of the forces ([`Simulation::force_move_bound`]), `G` the
    /// largest change of the pressure gradient over the lightest species'
    /// density (the push corrects `xa'` by it, times 1/S ≤ 1) and `U` the
    /// largest new fluid speed: `|v'| ≤ (1 − q)(|xa'| + Δt G) + q U`.
    fn fluid_move_bound(&self, slow: Vec3) -> f64 {
        let Some(f) = &self.fluid else {
            return 0.0;
        };
        let dt = self.dt;
        let h = self.grid.h;
        let rho_min = self
            .rho_species
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        (0..3)
            .map(|k| {
                let g = f.grad_p[k]
                    .par_iter()
                    .zip(f.grad_p_old[k].par_iter())
                    .map(|(a, b)| (a - b).abs())
                    .reduce(|| 0.0, f64::max);
                let u = f.u[k].par_iter().map(|v| v.abs()).reduce(|| 0.0, f64::max);
                dt * (slow[k] + dt * g / rho_min + u) / h[k]
            })
            .fold(0.0, f64::max)
    }

    /// The largest move, in cells along an axis, of the push that follows:
    /// `Δt |v'|` with the end velocity [`end_velocity`] of the fluid step
    /// just taken (collision damping, which relaxes velocities towards the
    /// local mean, and the walls, which only stop or reflect, left out).
    fn end_move(&self) -> f64 {
        let n = self.parcels.len();
        if n == 0 || self.dprime.len() != n || self.accel.len() != n {
            return 0.0;
        }
        let dt = self.dt;
        let h = self.grid.h;
        let m = mapper(&self.grid, &self.geo, self.valid, &self.open_block);
        let fl = self.fluid.as_ref();
        let (acc, dpr, fsc) = (&self.accel, &self.dprime, &self.fric_scale);
        let (p, rho_sp) = (&self.parcels, &self.rho_species);
        p.pos
            .par_iter()
            .zip(p.vel.par_iter())
            .enumerate()
            .map(|(i, (x, v))| {
                let is = if fsc.is_empty() { 1.0 } else { fsc[i] };
                let rho_p = rho_sp[p.species[i] as usize];
                let v = end_velocity(&m, fl, *x, *v, acc[i], dpr[i], is, rho_p, dt);
                (0..3).map(|k| dt * v[k].abs() / h[k]).fold(0.0, f64::max)
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Shortens the step whose largest move would be `moved` cells, to the
    /// parcel CFL limit on its own forces (`time.cfl_parcel` of a cell at
    /// the same speeds), at most 0.9 of the step (so that it shortens) and
    /// at least 0.1 (so that a stress kick whose speed grows as the step
    /// shrinks does not collapse it), and computes its forces again.
    fn shorten_step(&mut self, moved: f64) {
        let cfl = self.scene.time.cfl_parcel;
        let f = (cfl / moved).clamp(0.1, 0.9);
        self.dt *= f;
        self.step_forces();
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
        self.refresh_open_fractions();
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
            self.packing = Some(self.new_packing());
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
        let stress = self.scene.stress.is_some();
        let friction = self.scene.friction.is_some();
        // Store; D′, the non-drag acceleration, the exit flag; crossing monitors'
        // old positions; the trial velocity (with a stress); 1/S (with friction).
        let per_parcel = Parcels::BYTES_PER_PARCEL
            + 8
            + 24
            + 1
            + if self.monitors.needs_old_positions() {
                24
            } else {
                0
            }
            + if stress { 24 } else { 0 }
            + if friction { 8 } else { 0 };
        let nsp = self.rho_species.len();
        // Cell arrays: θp, τ, mobility, per species θp; three face arrays per axis (θp, ū_s, ∇τ);
        // the mapping normalisers (cell and three face lattices).
        let mut per_cell = 8 * (3 + nsp) + 3 * 3 * 8 + 4 * 8;
        if stress {
            per_cell += 3 * 8; // face means of the trial velocity
        }
        if friction {
            per_cell += 8; // wall area density
        }
        if self.scene.damping.is_some() {
            per_cell += 8; // collision damping rate
        }
        // Deposition buffers: (1 + nsp) cell quantities and 5 per face axis, CHUNKS copies.
        per_cell += crate::particles::mapping::CHUNKS * 8 * ((1 + nsp) + 3 * 5);
        if self.packing.is_some() {
            // θ*, θ̂, τ, residual, diagonal, preconditioner, five CG vectors, flag; six
            // links (12 B each) and one coefficient per face.
            per_cell += 8 * 11 + 1 + 6 * 12 + 3 * 8;
            if self.realised_operator() {
                // Per face (3 per cell): its two cells (8 B), four transverse
                // neighbours (16 B), T's diagonal, √w and three operator
                // passes (8 B each); per cell the operator's result.
                per_cell += 3 * (8 + 16 + 5 * 8) + 8;
            }
        }
        if self.fluid.is_some() {
            // Cells: p, θf, rhs, p', r, z, q, s, diag; faces: u, θf, θf°, β, src,
            // solids coefficient, flux and mobility, ∇p, ∇p°, û, d, K.
            per_cell += 8 * 9 + 3 * 13 * 8;
        }
        if let Some(fl) = self.fluid.as_ref() {
            // The pressure multigrid's levels (about 8/7 × 64 B per cell).
            per_cell += fl.multigrid_bytes().div_ceil(self.grid.ncells().max(1));
        }
        Memory {
            parcels: self.parcels.len(),
            cells: self.grid.ncells(),
            per_parcel,
            per_cell,
        }
    }
}

/// What the friction of one parcel reads from the grid.
struct FrictionInput<'a> {
    fr: &'a crate::scene::FrictionSpec,
    theta_cp: f64,
    m: &'a Mapper<'a>,
    grid: &'a Grid,
    hmin: f64,
    theta_p: &'a [f64],
    tau: &'a [f64],
    usol: &'a [Vec<f64>; 3],
    wall_density: &'a [f64],
    cell_open: &'a [f64],
}

/// The cell lattice's number in [`Simulation::dep`] (after the face lattices 0–2).
const DEP_CELL: usize = 3;

/// Three per-parcel arrays split at the deposition chunks of `n` parcels:
/// the per-chunk states of [`Deposit::run_prepared`] (an empty array, an
/// unused output, gives empty slices).
type ChunkState<'a, A, B, C> = (&'a mut [A], &'a mut [B], &'a mut [C]);
fn chunk_states<'a, A, B, C>(
    a: &'a mut [A],
    b: &'a mut [B],
    c: &'a mut [C],
    n: usize,
) -> [ChunkState<'a, A, B, C>; CHUNKS] {
    let (mut a, mut b, mut c) = (
        split_chunks(a, n).into_iter(),
        split_chunks(b, n).into_iter(),
        split_chunks(c, n).into_iter(),
    );
    std::array::from_fn(|_| (a.next().unwrap(), b.next().unwrap(), c.next().unwrap()))
}

/// Friction (method.md E13, [`friction`]) of the parcel at `x` with velocity
/// `v`, density `rho_p`, drag coefficient `dp` [1/s], trial end-of-step
/// velocity without friction `trial`, stress force per mass `s`: the Coulomb
/// return map on the trial velocity.
/// Rewrites `acc` (all non-drag forces on entry) to `(xa' − v)/Δt` and
/// returns (D', 1/S); see [`Simulation::parcel_forces`].
#[allow(clippy::too_many_arguments)]
#[inline]
fn friction_update(
    fi: &FrictionInput,
    x: Vec3,
    v: Vec3,
    rho_p: f64,
    dp: f64,
    trial: Vec3,
    s: Vec3,
    dt: f64,
    acc: &mut Vec3,
) -> (f64, f64) {
    let no_friction = (dp / (1.0 + dt * dp), 1.0);
    let fr = fi.fr;
    if dt <= 0.0 {
        return no_friction;
    }
    // The supporting material: one cell along −ŝ (ŝ the stress force's
    // direction, from dense to less dense).
    let snorm = norm(s);
    let tp_own = fi.m.interpolate(Lattice::Cell, fi.theta_p, x);
    let mut tp = tp_own;
    let mut u_ref = [0.0; 3];
    if snorm > 0.0 {
        let xr = [0, 1, 2].map(|a| x[a] - fi.hmin * s[a] / snorm);
        let inside = (0..3).all(|a| {
            xr[a] >= fi.grid.origin[a]
                && xr[a] <= fi.grid.origin[a] + fi.grid.n[a] as f64 * fi.grid.h[a]
        });
        if inside && fi.cell_open[cell_of(fi.grid, xr)] > 0.0 {
            // The four lattices' stencils at once (one set of axis weights;
            // the same weights as four `interpolate` calls).
            let sts = fi.m.stencils(xr);
            for a in 0..3 {
                u_ref[a] = sts[a].gather(&fi.usol[a]);
            }
            // Friction is with the supporting material: a grain resting on a
            // packed bed rubs on it even where its own cell is half empty
            // (the bed's free surface).
            tp = tp.max(sts[3].gather(fi.theta_p));
        } else if inside {
            // The support is a wall: a grain resting on it rubs on it as on
            // packed material, however thin the layer it is in (the base
            // layer of a heap's flanks slid off the plate at cm/s).
            tp = tp.max(fi.theta_cp);
        }
    }
    let phi = friction::packing_factor(fr, tp, fi.theta_cp);
    if phi < FRICTION_FACTOR_MIN {
        return no_friction;
    }
    // Wall friction in the parcel's cell: μw × the wall normal stress
    // (K + (1 − K) cos²β) τ × wall area per open volume, per solids mass.
    let c = cell_of(fi.grid, x);
    let wall = if fi.wall_density.is_empty() {
        0.0
    } else {
        fi.wall_density[c] * fi.tau[c] / (rho_p * fi.theta_p[c].max(THETA_P_MIN))
    };
    // The trial end-of-step velocity without friction, relative to each reference.
    let xa = [0, 1, 2].map(|a| v[a] + dt * acc[a]);
    let w_int = norm([0, 1, 2].map(|a| trial[a] - u_ref[a]));
    let w_wall = norm(trial);
    // Normal force per mass: the stress force's magnitude.
    let cap_int = friction::coefficient(fr, w_int) * snorm * phi;
    let cap_wall = friction::wall_coefficient(fr, w_wall) * wall * phi;
    let cap = cap_int + cap_wall;
    if cap <= 0.0 {
        return no_friction;
    }
    // One reference: the capacities' weighted mean (the wall is at rest).
    let wr = cap_int / cap;
    let u_r = u_ref.map(|u| wr * u);
    let w = norm([0, 1, 2].map(|a| trial[a] - u_r[a]));
    let impulse = dt * cap / (1.0 + dt * dp);
    if snorm > 0.0 && tp_own >= fi.theta_cp {
        // Over-packed material separating from its support: the stress
        // relaxes it freely (friction must not hold grains closer than
        // close pack); Coulomb acts on the tangential part only. The correction is
        // applied to the trial velocity, with the drag coupling unchanged.
        let n = s.map(|c| c / snorm);
        let rel = [0, 1, 2].map(|a| trial[a] - u_r[a]);
        let wn = rel[0] * n[0] + rel[1] * n[1] + rel[2] * n[2];
        if wn > 0.0 {
            let wt = [0, 1, 2].map(|a| rel[a] - wn * n[a]);
            let r = friction::return_ratio(norm(wt), impulse);
            for a in 0..3 {
                acc[a] -= (1.0 - r) * wt[a] * (1.0 + dt * dp) / dt;
            }
            return no_friction;
        }
    }
    let r = friction::return_ratio(w, impulse);
    // S from r = (1 + Δt D)/(1 + Δt D + Δt D_f); 1/S = r / (1 + Δt D (1 − r)).
    let inv_s = r / (1.0 + dt * dp * (1.0 - r));
    for a in 0..3 {
        let xa_s = inv_s * xa[a] + (1.0 - inv_s) * u_r[a];
        acc[a] = (xa_s - v[a]) / dt;
    }
    (dp / (1.0 + dt * dp * inv_s), inv_s)
}

/// The implicit update E6 of a parcel at `x` with velocity `v`: `acc` is
/// `(xa' − v)/Δt` and `dpr` D′ of the forces stage, `is` 1/S of the
/// friction (1 without), with the new pressure gradient (what the forces
/// stage gave with ∇p^n, corrected by −(∇p^{n+1} − ∇p^n)/ρp) and the new
/// fluid velocity interpolated at `x`. The push and the step's move check
/// both use it.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn end_velocity(
    m: &Mapper,
    fl: Option<&Fluid>,
    x: Vec3,
    mut v: Vec3,
    acc: Vec3,
    dpr: f64,
    is: f64,
    rho_p: f64,
    dt: f64,
) -> Vec3 {
    let mut uf = [0.0; 3];
    let mut ac = acc;
    if let Some(f) = fl {
        let sts = m.face_stencils(x);
        for (a, st) in sts.iter().enumerate() {
            let (mut dg, mut u) = (0.0, 0.0);
            for q in 0..8 {
                let k = st.idx[q] as usize;
                dg += st.w[q] * (f.grad_p[a][k] - f.grad_p_old[a][k]);
                u += st.w[q] * f.u[a][k];
            }
            uf[a] = u;
            ac[a] -= dg * is / rho_p;
        }
    }
    let dps = dpr * is;
    for a in 0..3 {
        let xa = v[a] + dt * ac[a];
        v[a] += dt * (dps * (uf[a] - xa) + ac[a]);
    }
    v
}

/// The largest move, in cells along an axis, that a step's own forces, or
/// the fluid's answer to them, may give a parcel before the step is
/// shortened and taken again (see [`Simulation::step`]). Below the one cell
/// that the mapping and the wall tracing are built for (and that
/// `tests/verify_extremes.rs` holds every step to), with room for collision
/// damping, which the check leaves out.
pub const STEP_MOVE_LIMIT: f64 = 0.9;

/// At most this many shortenings of one step, each to at most 0.9 of it
/// (and to `cfl_parcel` of a cell at the step's own speeds); a step still
/// over the limit after them goes ahead as it is (the one-cell tests of
/// `tests/verify_extremes.rs` and `tests/proptest_invariants.rs` would
/// then fail).
const STEP_REDOS: usize = 4;

/// The largest Δt with `Δt (v + Δt a + Δt d u) ≤ l (1 + Δt d)`: the step
/// by which a parcel of speed `v`, acceleration `a` (every force but drag),
/// drag coefficient `d` [1/s] in fluid of speed at most `u` moves at most
/// `l` with its end-of-step speed bounded by the implicit update E6,
/// `(v + Δt a + Δt d u)/(1 + Δt d)` (all magnitudes along one axis). The
/// positive root of `(a + d u) Δt² + (v − l d) Δt − l = 0`, in the form
/// without cancellation for either sign of `v − l d`; infinite when nothing
/// bounds the step (at rest with no acceleration, or drag holding the
/// parcel to a fluid at rest).
#[inline]
fn parcel_step_bound(v: f64, a: f64, d: f64, u: f64, l: f64) -> f64 {
    let qa = a + d * u;
    let qb = v - l * d;
    let disc = (qb * qb + 4.0 * qa * l).sqrt();
    if qb >= 0.0 {
        2.0 * l / (qb + disc)
    } else if qa > 0.0 {
        (disc - qb) / (2.0 * qa)
    } else {
        f64::INFINITY
    }
}

#[inline]
fn norm(v: Vec3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Flat index of the cell containing `x` (clamped into the grid).
#[inline]
fn cell_of(grid: &Grid, x: Vec3) -> usize {
    let ijk = grid.locate(x);
    grid.cell(ijk[0], ijk[1], ijk[2])
}
