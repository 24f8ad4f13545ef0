//! Runs a scene to its end time with output: the time loop that ties the
//! solver to the writers. The solver only computes; this module decides
//! when to sample monitors and write frames, and writes the summary.

use crate::io::{self, Field, FieldData, Frame, IoError, MonitorCsv, ResultsFile, Series};
use crate::scene::Scene;
use crate::solver::{Balance, DtLimit, SetupError, Simulation, SolverError, Timers};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub const SOLVER_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// The scene cannot be run (bad input): exit code 2.
    Setup(SetupError),
    /// The solver failed during the run: exit code 1.
    Solver(SolverError),
    /// Output could not be written: exit code 1.
    Io(IoError),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Setup(e) => write!(f, "{e}"),
            RunError::Solver(e) => write!(f, "{e}"),
            RunError::Io(e) => write!(f, "{e}"),
        }
    }
}
impl std::error::Error for RunError {}
impl From<IoError> for RunError {
    fn from(e: IoError) -> Self {
        RunError::Io(e)
    }
}

/// What `summary.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub case_name: String,
    pub case_sha256: String,
    pub solver_version: String,
    pub threads: usize,
    pub simulated_time: f64,
    pub steps: u64,
    pub wall_time: f64,
    pub stage_seconds: Timers,
    pub balance: Balance,
    pub parcels_present: u64,
    pub solids_mass_present: f64,
    /// injected − present − exited − lost [kg]; zero to round-off.
    pub solids_mass_balance_error: f64,
    pub dt_min: f64,
    pub dt_max: f64,
    pub last_dt_limit: DtLimit,
    pub pressure_iterations_total: u64,
    pub pressure_iterations_max: usize,
    pub parcel_steps: u64,
    pub frames_written: usize,
}

/// Progress callback: simulated time, end time, steps.
pub type Progress<'a> = &'a mut (dyn FnMut(&Simulation) + Send);

/// Reusable buffers for building output frames (the parcels' own arrays are
/// written in place; only their density is computed per parcel).
#[derive(Default)]
struct FrameBuffers {
    u_cell: Vec<[f64; 3]>,
    density: Vec<f64>,
    no_fluid_p: Vec<f64>,
    no_fluid_theta_f: Vec<f64>,
}

fn write_frame(
    sim: &Simulation,
    buf: &mut FrameBuffers,
    out: &Path,
    index: usize,
    series: &mut Option<Series>,
    h5: &mut Option<ResultsFile>,
) -> Result<(), IoError> {
    if series.is_none() && h5.is_none() {
        // No VTU and no HDF5 output: no frame to build.
        return Ok(());
    }
    let g = &sim.grid;
    let nc = g.ncells();
    buf.u_cell.resize(nc, [0.0; 3]);
    let (p, theta_f): (&[f64], &[f64]) = match &sim.fluid {
        Some(f) => {
            f.cell_velocity(g, &mut buf.u_cell);
            (&f.p, &f.theta_f)
        }
        None => {
            // No fluid: zero velocity and pressure, θf = 1 − θp for reference.
            buf.u_cell.iter_mut().for_each(|v| *v = [0.0; 3]);
            buf.no_fluid_p.resize(nc, 0.0);
            buf.no_fluid_theta_f.clear();
            buf.no_fluid_theta_f
                .extend(sim.theta_p.iter().map(|t| 1.0 - t));
            (&buf.no_fluid_p, &buf.no_fluid_theta_f)
        }
    };
    let pr = &sim.parcels;
    buf.density.clear();
    buf.density.extend(
        pr.species
            .iter()
            .map(|&s| sim.scene.species[s as usize].density),
    );
    let u_flat: &[f64] = buf.u_cell.as_flattened();
    let species_names: Vec<String> = sim
        .scene
        .species
        .iter()
        .map(|s| format!("theta_p_{}", s.name))
        .collect();
    let mut cell_data = vec![
        Field {
            name: "theta_p",
            unit: "-",
            components: 1,
            data: FieldData::F64(&sim.theta_p),
        },
        Field {
            name: "theta_f",
            unit: "-",
            components: 1,
            data: FieldData::F64(theta_f),
        },
        Field {
            name: "p",
            unit: "Pa",
            components: 1,
            data: FieldData::F64(p),
        },
        Field {
            name: "u_f",
            unit: "m/s",
            components: 3,
            data: FieldData::F64(u_flat),
        },
        Field {
            name: "tau_p",
            unit: "Pa",
            components: 1,
            data: FieldData::F64(&sim.tau),
        },
        Field {
            name: "open_fraction",
            unit: "-",
            components: 1,
            data: FieldData::F64(&sim.geo.cell_open),
        },
    ];
    if sim.scene.species.len() > 1 {
        for (s, name) in species_names.iter().enumerate() {
            cell_data.push(Field {
                name,
                unit: "-",
                components: 1,
                data: FieldData::F64(&sim.theta_p_species[s]),
            });
        }
    }
    let frame = Frame {
        time: sim.time,
        step: sim.steps,
        case_name: &sim.scene.name,
        solver_version: SOLVER_VERSION,
        origin: g.origin,
        spacing: g.h,
        cells: g.n,
        cell_data,
        parcel_positions: &pr.pos,
        parcel_data: vec![
            Field {
                name: "velocity",
                unit: "m/s",
                components: 3,
                data: FieldData::F64(pr.vel.as_flattened()),
            },
            Field {
                name: "diameter",
                unit: "m",
                components: 1,
                data: FieldData::F64(&pr.diameter),
            },
            Field {
                name: "density",
                unit: "kg/m3",
                components: 1,
                data: FieldData::F64(&buf.density),
            },
            Field {
                name: "species",
                unit: "-",
                components: 1,
                data: FieldData::U32(&pr.species),
            },
            Field {
                name: "particles_per_parcel",
                unit: "-",
                components: 1,
                data: FieldData::F64(&pr.np),
            },
            Field {
                name: "id",
                unit: "-",
                components: 1,
                data: FieldData::U64(&pr.id),
            },
            Field {
                name: "tag",
                unit: "-",
                components: 1,
                data: FieldData::U32(&pr.tag),
            },
        ],
    };
    if let Some(series) = series.as_mut() {
        let gname = format!("grid_{index:06}.vtu");
        let pname = format!("parcels_{index:06}.vtu");
        io::write_grid_vtu(&out.join(&gname), &frame)?;
        io::write_parcels_vtu(&out.join(&pname), &frame)?;
        series.add_frame(sim.time, &gname, &pname)?;
    }
    if let Some(h5) = h5.as_mut() {
        h5.write_frame(&frame)?;
    }
    Ok(())
}

/// Default output folder of a case: `runs/<case name>`.
pub fn default_out_dir(scene: &Scene) -> PathBuf {
    PathBuf::from("runs").join(&scene.name)
}

/// Runs `scene` to its end time, writing every output file into `out`.
/// `case_text` is hashed into the summary.
///
/// The run executes on a worker thread of its own rayon pool (threads as
/// `RAYON_NUM_THREADS` or the core count): parallel loops started from a
/// worker are split in place, while each one started from outside a pool
/// must be injected into it and waited for — on small grids that hand-off,
/// repeated for every kernel of every CG iteration, cost more than the work
/// (measured: 370 µs per pressure iteration on 40 cells with one thread).
pub fn run(
    scene: &Scene,
    case_text: &str,
    out: &Path,
    progress: Progress,
) -> Result<Summary, RunError> {
    match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(|| run_in_pool(scene, case_text, out, progress)),
        Err(_) => run_in_pool(scene, case_text, out, progress),
    }
}

fn run_in_pool(
    scene: &Scene,
    case_text: &str,
    out: &Path,
    progress: Progress,
) -> Result<Summary, RunError> {
    let wall = Instant::now();
    let mut sim = Simulation::new(scene).map_err(RunError::Setup)?;
    std::fs::create_dir_all(out).map_err(|e| IoError::Io {
        path: out.to_path_buf(),
        source: e,
    })?;
    let mut series = if scene.output.vtu {
        Some(Series::create(out.join("series.pvd"))?)
    } else {
        None
    };
    let mut h5 = if scene.output.hdf5 {
        Some(ResultsFile::create(
            out.join("results.h5"),
            &scene.name,
            SOLVER_VERSION,
        )?)
    } else {
        None
    };
    let columns = sim.monitors.columns();
    let cols: Vec<(&str, &str)> = columns.iter().map(|(n, u)| (n.as_str(), *u)).collect();
    let mut csv = MonitorCsv::create(out.join("monitors.csv"), &cols)?;
    let mut buf = FrameBuffers::default();
    let mut values = Vec::with_capacity(cols.len());
    let mut frames = 0usize;
    let t_out = Instant::now();
    let writes_frames = series.is_some() || h5.is_some();
    write_frame(&sim, &mut buf, out, frames, &mut series, &mut h5)?;
    frames += usize::from(writes_frames);
    sim.sample_monitors(&mut values);
    csv.append_row(sim.time, &values)?;
    sim.timers.output += t_out.elapsed().as_secs_f64();
    let mut next_frame = scene.output.interval.map(|i| i.max(0.0));
    let mut next_monitor = scene.output.monitor_interval;
    let (mut dt_min, mut dt_max) = (f64::INFINITY, 0.0f64);
    let (mut pit_total, mut pit_max) = (0u64, 0usize);
    let mut parcel_steps = 0u64;
    while !sim.finished() {
        dt_min = dt_min.min(sim.dt);
        dt_max = dt_max.max(sim.dt);
        parcel_steps += sim.parcels.len() as u64;
        if let Err(e) = sim.step() {
            // Keep what was written: finish the growing files under their final names
            // only if they are consistent; a failed run leaves them as .partial.
            return Err(RunError::Solver(e));
        }
        if let Some(f) = &sim.fluid {
            pit_total += f.last_iterations as u64;
            pit_max = pit_max.max(f.last_iterations);
        }
        let t0 = Instant::now();
        let sample = match next_monitor {
            None => true,
            Some(_) => sim.finished() || next_monitor.is_some_and(|t| sim.time >= t * (1.0 - 1e-9)),
        };
        if sample {
            sim.sample_monitors(&mut values);
            csv.append_row(sim.time, &values)?;
            if let (Some(t), Some(i)) = (next_monitor.as_mut(), scene.output.monitor_interval) {
                while *t <= sim.time * (1.0 + 1e-12) {
                    *t += i;
                }
            }
        }
        let frame_due = match (next_frame.as_mut(), scene.output.interval) {
            (Some(t), Some(i)) if sim.time >= *t * (1.0 - 1e-9) || sim.finished() => {
                while *t <= sim.time * (1.0 + 1e-9) {
                    *t += i;
                }
                true
            }
            _ => sim.finished(),
        };
        if frame_due {
            write_frame(&sim, &mut buf, out, frames, &mut series, &mut h5)?;
            frames += usize::from(writes_frames);
        }
        sim.timers.output += t0.elapsed().as_secs_f64();
        progress(&sim);
    }
    csv.finish()?;
    if let Some(h5) = h5 {
        h5.finish()?;
    }
    let b = sim.balance;
    let present = sim.solids_mass();
    let summary = Summary {
        case_name: scene.name.clone(),
        case_sha256: io::sha256_hex(case_text.as_bytes()),
        solver_version: SOLVER_VERSION.into(),
        threads: rayon::current_num_threads(),
        simulated_time: sim.time,
        steps: sim.steps,
        wall_time: wall.elapsed().as_secs_f64(),
        stage_seconds: sim.timers,
        balance: b,
        parcels_present: sim.parcels.len() as u64,
        solids_mass_present: present,
        solids_mass_balance_error: b.mass_injected - present - b.mass_exited - b.mass_lost,
        dt_min: if dt_min.is_finite() { dt_min } else { 0.0 },
        dt_max,
        last_dt_limit: sim.dt_limit,
        pressure_iterations_total: pit_total,
        pressure_iterations_max: pit_max,
        parcel_steps,
        frames_written: frames,
    };
    io::write_summary(&out.join("summary.json"), &summary)?;
    Ok(summary)
}
