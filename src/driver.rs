//! Runs a scene to its end time with output: the time loop that ties the
//! solver to the writers. The solver only computes; this module decides
//! when to sample monitors, write frames and checkpoints, and writes the
//! summary.
//!
//! # The output folder
//!
//! A fresh run refuses a folder that holds a previous run
//! ([`io::run_dir::previous_run`]) unless [`RunOptions::force`], which
//! removes the old run's files first. A run that fails (solver error or
//! output error mid-run) closes and publishes what it wrote up to the
//! failure — `monitors.csv` with complete rows, the frames, a `series.pvd`
//! listing them, `results.h5` — and writes `summary.json` with
//! `"status": "failed"` and the error.
//!
//! # Checkpoints and restart
//!
//! With `output.checkpoint_interval` the driver writes the complete state
//! (the [`Simulation`]'s, [`Simulation::save_state`], and its own: output
//! schedule, frame times, the summary's counters, the length of
//! `monitors.csv`) to `checkpoints/` every interval of simulated time,
//! keeping the newest [`CHECKPOINTS_KEPT`]. [`RunOptions::restart`]
//! continues the run in the folder from its newest intact checkpoint: it
//! cuts the growing files and the frames back to what had been written at
//! that checkpoint and runs on, so that the results are bit for bit those of
//! an uninterrupted run. The checkpoint records the case file's SHA-256; a
//! changed case file is refused. A completed run removes its checkpoints.

use crate::io::checkpoint::{self, checkpoint_dir, CheckpointInfo};
use crate::io::{self, run_dir, Field, FieldData, Frame, IoError, MonitorCsv, ResultsFile, Series};
use crate::scene::Scene;
use crate::solver::{Balance, DtLimit, SetupError, Simulation, SolverError, Timers};
use crate::state::{StateError, StateReader, StateResult, StateWriter};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub const SOLVER_VERSION: &str = env!("CARGO_PKG_VERSION");

/// Checkpoints kept in a run's `checkpoints/` folder (the newest ones).
pub const CHECKPOINTS_KEPT: usize = 2;

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// The scene cannot be run (bad input): exit code 2.
    Setup(SetupError),
    /// The output folder or the run to continue does not allow the run
    /// (a previous run without `--force`, no or a foreign checkpoint to
    /// restart from, …): exit code 2.
    Input(String),
    /// The solver failed during the run: exit code 1.
    Solver(SolverError),
    /// Output could not be written: exit code 1.
    Io(IoError),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Setup(e) => write!(f, "{e}"),
            RunError::Input(m) => f.write_str(m),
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

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    Completed,
    Failed,
}

/// One continuation of the run from a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Restart {
    /// Simulated time and step of the checkpoint.
    pub time: f64,
    pub step: u64,
    /// Its file name in `checkpoints/`.
    pub checkpoint: String,
    /// Newer checkpoints that were passed over, and why (damaged).
    pub skipped: Vec<String>,
}

/// What `summary.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub status: RunStatus,
    /// Why the run failed (`None` when it completed).
    pub error: Option<String>,
    pub case_name: String,
    pub case_sha256: String,
    pub solver_version: String,
    pub threads: usize,
    pub simulated_time: f64,
    pub steps: u64,
    /// Wall time [s] of the run, over all its continuations (the work lost
    /// between a checkpoint and an interruption not counted).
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
    pub checkpoints_written: u64,
    /// Wall time spent writing checkpoints [s].
    pub checkpoint_seconds: f64,
    /// The continuations from checkpoints (`cpfd run --restart`), oldest first.
    pub restarts: Vec<Restart>,
}

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Continue the run in the output folder from its newest checkpoint.
    pub restart: bool,
    /// Replace a previous run in the output folder (its files are removed first).
    pub force: bool,
    /// Testing aid: fail after this many steps as a solver error would
    /// (before that step's output), to exercise what a failed run leaves.
    pub fail_after_steps: Option<u64>,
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
        let gname = run_dir::grid_file(index);
        let pname = run_dir::parcels_file(index);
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

/// The driver's own state besides the simulation's: the output schedule
/// and the counters of the summary. Part of every checkpoint.
#[derive(Debug, Clone, PartialEq)]
struct RunState {
    /// Simulated time of each frame written, in order.
    frame_times: Vec<f64>,
    next_frame: Option<f64>,
    next_monitor: Option<f64>,
    next_checkpoint: Option<f64>,
    dt_min: f64,
    dt_max: f64,
    pit_total: u64,
    pit_max: usize,
    parcel_steps: u64,
    checkpoints: u64,
    checkpoint_seconds: f64,
    /// Length of `monitors.csv` [bytes] at the last checkpoint.
    csv_bytes: u64,
    /// Wall time of the earlier processes of this run up to the checkpoint
    /// this one continues from [s].
    wall_before: f64,
    restarts: Vec<Restart>,
}

impl RunState {
    fn new(scene: &Scene) -> Self {
        let o = &scene.output;
        RunState {
            frame_times: Vec::new(),
            next_frame: o.interval.map(|i| i.max(0.0)),
            next_monitor: o.monitor_interval,
            next_checkpoint: o.checkpoint_interval,
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            pit_total: 0,
            pit_max: 0,
            parcel_steps: 0,
            checkpoints: 0,
            checkpoint_seconds: 0.0,
            csv_bytes: 0,
            wall_before: 0.0,
            restarts: Vec::new(),
        }
    }

    /// Writes the state, with `wall` the run's wall time so far.
    fn save(&self, w: &mut StateWriter, wall: f64) -> std::io::Result<()> {
        // Destructured so that a new field cannot be forgotten here.
        let RunState {
            frame_times,
            next_frame,
            next_monitor,
            next_checkpoint,
            dt_min,
            dt_max,
            pit_total,
            pit_max,
            parcel_steps,
            checkpoints,
            checkpoint_seconds,
            csv_bytes,
            wall_before: _,
            restarts,
        } = self;
        w.tag("DRIVER")?;
        w.f64s(frame_times)?;
        for t in [next_frame, next_monitor, next_checkpoint] {
            w.opt_f64(*t)?;
        }
        w.f64(*dt_min)?;
        w.f64(*dt_max)?;
        w.u64(*pit_total)?;
        w.usize(*pit_max)?;
        w.u64(*parcel_steps)?;
        w.u64(*checkpoints)?;
        w.f64(*checkpoint_seconds)?;
        w.u64(*csv_bytes)?;
        w.f64(wall)?;
        w.usize(restarts.len())?;
        for r in restarts {
            w.f64(r.time)?;
            w.u64(r.step)?;
            w.str(&r.checkpoint)?;
            w.usize(r.skipped.len())?;
            for s in &r.skipped {
                w.str(s)?;
            }
        }
        w.tag("END")
    }

    fn restore(r: &mut StateReader) -> StateResult<Self> {
        r.tag("DRIVER")?;
        let mut frame_times = Vec::new();
        r.f64s(&mut frame_times, None, "frame times")?;
        let mut s = RunState {
            frame_times,
            next_frame: r.opt_f64()?,
            next_monitor: r.opt_f64()?,
            next_checkpoint: r.opt_f64()?,
            dt_min: r.f64()?,
            dt_max: r.f64()?,
            pit_total: r.u64()?,
            pit_max: r.usize()?,
            parcel_steps: r.u64()?,
            checkpoints: r.u64()?,
            checkpoint_seconds: r.f64()?,
            csv_bytes: r.u64()?,
            wall_before: r.f64()?,
            restarts: Vec::new(),
        };
        let n = r.usize()?;
        for _ in 0..n {
            let (time, step, checkpoint) = (r.f64()?, r.u64()?, r.str()?);
            let k = r.usize()?;
            let skipped = (0..k).map(|_| r.str()).collect::<StateResult<_>>()?;
            s.restarts.push(Restart {
                time,
                step,
                checkpoint,
                skipped,
            });
        }
        r.tag("END")?;
        if s.frame_times.is_empty() {
            return Err(StateError::Mismatch("no frame recorded".into()));
        }
        Ok(s)
    }
}

/// The growing output files of a run and the buffers that feed them.
struct Outputs {
    out: PathBuf,
    csv: MonitorCsv,
    series: Option<Series>,
    h5: Option<ResultsFile>,
    buf: FrameBuffers,
    values: Vec<f64>,
}

fn monitor_columns(sim: &Simulation) -> Vec<(String, &'static str)> {
    sim.monitors.columns()
}

impl Outputs {
    /// Creates the files of a fresh run in `out` (which exists).
    fn create(out: &Path, scene: &Scene, sim: &Simulation) -> Result<Self, IoError> {
        let columns = monitor_columns(sim);
        let cols: Vec<(&str, &str)> = columns.iter().map(|(n, u)| (n.as_str(), *u)).collect();
        let series = if scene.output.vtu {
            Some(Series::create(out.join("series.pvd"))?)
        } else {
            None
        };
        let h5 = if scene.output.hdf5 {
            Some(ResultsFile::create(
                out.join("results.h5"),
                &scene.name,
                SOLVER_VERSION,
            )?)
        } else {
            None
        };
        Ok(Outputs {
            out: out.to_path_buf(),
            csv: MonitorCsv::create(out.join("monitors.csv"), &cols)?,
            series,
            h5,
            buf: FrameBuffers::default(),
            values: Vec::with_capacity(cols.len()),
        })
    }

    /// Reopens the files of an interrupted run in `out`, cut back to what
    /// had been written when `rs` was saved.
    fn resume(out: &Path, scene: &Scene, sim: &Simulation, rs: &RunState) -> Result<Self, IoError> {
        let frames = rs.frame_times.len();
        run_dir::cut_back_to_checkpoint(out, frames)?;
        let columns = monitor_columns(sim);
        let cols: Vec<(&str, &str)> = columns.iter().map(|(n, u)| (n.as_str(), *u)).collect();
        let series = if scene.output.vtu {
            for i in 0..frames {
                for f in [run_dir::grid_file(i), run_dir::parcels_file(i)] {
                    if !out.join(&f).is_file() {
                        return Err(IoError::Invalid {
                            path: out.join(f),
                            message: "missing: it had been written before the checkpoint".into(),
                        });
                    }
                }
            }
            let entries: Vec<(f64, String, String)> = rs
                .frame_times
                .iter()
                .enumerate()
                .map(|(i, t)| (*t, run_dir::grid_file(i), run_dir::parcels_file(i)))
                .collect();
            Some(Series::resume(out.join("series.pvd"), &entries)?)
        } else {
            None
        };
        let h5 = if scene.output.hdf5 {
            Some(ResultsFile::resume(out.join("results.h5"), frames)?)
        } else {
            None
        };
        Ok(Outputs {
            out: out.to_path_buf(),
            csv: MonitorCsv::resume(out.join("monitors.csv"), &cols, rs.csv_bytes)?,
            series,
            h5,
            buf: FrameBuffers::default(),
            values: Vec::with_capacity(cols.len()),
        })
    }

    fn frame(&mut self, sim: &Simulation, rs: &mut RunState) -> Result<(), IoError> {
        let index = rs.frame_times.len();
        write_frame(
            sim,
            &mut self.buf,
            &self.out,
            index,
            &mut self.series,
            &mut self.h5,
        )?;
        rs.frame_times.push(sim.time);
        Ok(())
    }

    fn sample(&mut self, sim: &mut Simulation) -> Result<(), IoError> {
        sim.sample_monitors(&mut self.values);
        self.csv.append_row(sim.time, &self.values)
    }

    /// Closes the growing files and publishes them under their final names.
    fn finish(self) -> Result<(), IoError> {
        let Outputs { csv, h5, .. } = self;
        let r = csv.finish();
        if let Some(h5) = h5 {
            h5.finish()?;
        }
        r
    }
}

/// Runs `scene` to its end time, writing every output file into `out`
/// (see the module documentation for `opts`). `case_text` is hashed into
/// the summary and the checkpoints.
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
    opts: &RunOptions,
    progress: Progress,
) -> Result<Summary, RunError> {
    match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(|| run_in_pool(scene, case_text, out, opts, progress)),
        Err(_) => run_in_pool(scene, case_text, out, opts, progress),
    }
}

fn input_error(out: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::Input(format!("cannot continue the run in {}: {e}", out.display()))
}

/// Checks that `out` may be written by a fresh run.
fn check_out_dir(out: &Path, opts: &RunOptions) -> Result<Option<String>, RunError> {
    if out.exists() && !out.is_dir() {
        return Err(RunError::Input(format!(
            "output folder {} exists and is not a folder",
            out.display()
        )));
    }
    let previous =
        run_dir::previous_run(out).map_err(|e| RunError::Input(format!("output folder: {e}")))?;
    if let (Some(f), false) = (&previous, opts.force) {
        let hint = if checkpoint::list_checkpoints(&checkpoint_dir(out))?.is_empty() {
            String::new()
        } else {
            format!(", or `--restart {}` to continue it", out.display())
        };
        return Err(RunError::Input(format!(
            "output folder {} holds a previous run ({f}); use --force to replace it{hint}",
            out.display()
        )));
    }
    Ok(previous)
}

/// Finds the checkpoint to continue from and reads it into `sim`.
fn restore(out: &Path, sha: &str, sim: &mut Simulation) -> Result<RunState, RunError> {
    let interval = sim.scene.output.checkpoint_interval;
    if !out.is_dir() {
        return Err(input_error(out, "no such folder"));
    }
    if run_dir::summary_status(out).as_deref() == Some("completed") {
        return Err(input_error(
            out,
            "the run is complete (summary.json); there is nothing to continue",
        ));
    }
    let dir = checkpoint_dir(out);
    let (info, bad) = checkpoint::latest_checkpoint(&dir).map_err(|e| input_error(out, e))?;
    let skipped: Vec<String> = bad.iter().map(|e| e.to_string()).collect();
    let Some(info) = info else {
        let why = if !skipped.is_empty() {
            format!("every one is damaged: {}", skipped.join("; "))
        } else if let Some(i) = interval {
            format!(
                "none was written (the first is due at t = {i} s); \
                 start the run again with --force"
            )
        } else {
            "there is none: the case has no `output.checkpoint_interval`".to_string()
        };
        return Err(input_error(
            out,
            format!("no checkpoint to continue from in {}: {why}", dir.display()),
        ));
    };
    let CheckpointInfo {
        path,
        case_sha256,
        solver_version,
        time,
        steps,
        ..
    } = &info;
    if case_sha256 != sha {
        return Err(input_error(
            out,
            format!(
                "{} was written for another case file (SHA-256 {}…, this file {}…); \
                 a run continues only with its unchanged case file",
                path.display(),
                case_sha256.chars().take(12).collect::<String>(),
                &sha[..12]
            ),
        ));
    }
    if solver_version != SOLVER_VERSION {
        return Err(input_error(
            out,
            format!(
                "{} was written by cpfd {solver_version}, this is {SOLVER_VERSION}",
                path.display()
            ),
        ));
    }
    let damaged = |e: StateError| input_error(out, format!("{}: {e}", path.display()));
    let mut payload = checkpoint::open_payload(&info).map_err(|e| input_error(out, e))?;
    let mut rd = StateReader::new(&mut payload);
    sim.restore_state(&mut rd).map_err(damaged)?;
    let mut rs = RunState::restore(&mut rd).map_err(damaged)?;
    if sim.time.to_bits() != time.to_bits() || sim.steps != *steps {
        return Err(damaged(StateError::Mismatch(
            "the header and the state disagree on the time".into(),
        )));
    }
    rs.restarts.push(Restart {
        time: *time,
        step: *steps,
        checkpoint: path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        skipped,
    });
    Ok(rs)
}

fn run_in_pool(
    scene: &Scene,
    case_text: &str,
    out: &Path,
    opts: &RunOptions,
    progress: Progress,
) -> Result<Summary, RunError> {
    let wall = Instant::now();
    let sha = io::sha256_hex(case_text.as_bytes());
    if opts.restart && opts.force {
        return Err(RunError::Input(
            "--restart continues a run and --force replaces it: give one of them".into(),
        ));
    }
    let previous = if opts.restart {
        None
    } else {
        check_out_dir(out, opts)?
    };
    let mut sim = Simulation::new(scene).map_err(RunError::Setup)?;
    let (mut rs, mut outs) = if opts.restart {
        let rs = restore(out, &sha, &mut sim)?;
        let outs = Outputs::resume(out, scene, &sim, &rs).map_err(|e| input_error(out, e))?;
        (rs, outs)
    } else {
        if previous.is_some() {
            run_dir::clear_previous_run(out)?;
        }
        std::fs::create_dir_all(out).map_err(|e| IoError::Io {
            path: out.to_path_buf(),
            source: e,
        })?;
        (RunState::new(scene), Outputs::create(out, scene, &sim)?)
    };
    let result = time_loop(&mut sim, &mut rs, &mut outs, &sha, opts, &wall, progress);
    let finished = outs.finish();
    let result = result.and_then(|_| finished.map_err(RunError::Io));
    let (status, error) = match &result {
        Ok(()) => (RunStatus::Completed, None),
        Err(e) => (RunStatus::Failed, Some(e.to_string())),
    };
    let summary = summary(scene, &sha, &sim, &rs, &wall, status, error);
    let written = io::write_summary(&out.join("summary.json"), &summary);
    result?;
    written?;
    run_dir::remove_checkpoints(out)?;
    Ok(summary)
}

/// Steps to the end time with output; on a fresh run first writes the
/// initial frame and monitor row.
fn time_loop(
    sim: &mut Simulation,
    rs: &mut RunState,
    outs: &mut Outputs,
    sha: &str,
    opts: &RunOptions,
    wall: &Instant,
    progress: Progress,
) -> Result<(), RunError> {
    let scene = sim.scene.clone();
    if rs.frame_times.is_empty() {
        let t_out = Instant::now();
        outs.frame(sim, rs)?;
        outs.sample(sim)?;
        sim.timers.output += t_out.elapsed().as_secs_f64();
    }
    while !sim.finished() {
        rs.parcel_steps += sim.parcels.len() as u64;
        sim.step().map_err(RunError::Solver)?;
        rs.dt_min = rs.dt_min.min(sim.last_dt);
        rs.dt_max = rs.dt_max.max(sim.last_dt);
        if let Some(f) = &sim.fluid {
            rs.pit_total += f.last_iterations as u64;
            rs.pit_max = rs.pit_max.max(f.last_iterations);
        }
        if let Some(n) = opts.fail_after_steps.filter(|n| sim.steps >= *n) {
            return Err(RunError::Solver(SolverError {
                step: sim.steps,
                time: sim.time,
                message: format!(
                    "stopped after {n} steps by RunOptions::fail_after_steps (a testing aid)"
                ),
            }));
        }
        let t0 = Instant::now();
        let sample = match rs.next_monitor {
            None => true,
            Some(t) => sim.finished() || sim.time >= t * (1.0 - 1e-9),
        };
        if sample {
            outs.sample(sim)?;
            if let (Some(t), Some(i)) = (rs.next_monitor.as_mut(), scene.output.monitor_interval) {
                while *t <= sim.time * (1.0 + 1e-12) {
                    *t += i;
                }
            }
        }
        let frame_due = match (rs.next_frame.as_mut(), scene.output.interval) {
            (Some(t), Some(i)) if sim.time >= *t * (1.0 - 1e-9) || sim.finished() => {
                while *t <= sim.time * (1.0 + 1e-9) {
                    *t += i;
                }
                true
            }
            _ => sim.finished(),
        };
        if frame_due {
            outs.frame(sim, rs)?;
        }
        sim.timers.output += t0.elapsed().as_secs_f64();
        let checkpoint_due = match (
            rs.next_checkpoint.as_mut(),
            scene.output.checkpoint_interval,
        ) {
            (Some(t), Some(i)) if !sim.finished() && sim.time >= *t * (1.0 - 1e-9) => {
                while *t <= sim.time * (1.0 + 1e-9) {
                    *t += i;
                }
                true
            }
            _ => false,
        };
        if checkpoint_due {
            write_checkpoint(sim, rs, outs, sha, wall)?;
        }
        progress(sim);
    }
    Ok(())
}

/// Writes the checkpoint of the current state (the growing files synced
/// first, so that the checkpoint never refers to output the disk may lose).
fn write_checkpoint(
    sim: &Simulation,
    rs: &mut RunState,
    outs: &Outputs,
    sha: &str,
    wall: &Instant,
) -> Result<(), IoError> {
    let t0 = Instant::now();
    outs.csv.sync()?;
    if let Some(h5) = &outs.h5 {
        h5.sync()?;
    }
    rs.csv_bytes = outs.csv.len();
    rs.checkpoints += 1;
    let wall_now = rs.wall_before + wall.elapsed().as_secs_f64();
    checkpoint::write_checkpoint(
        &checkpoint_dir(&outs.out),
        sha,
        SOLVER_VERSION,
        sim.time,
        sim.steps,
        CHECKPOINTS_KEPT,
        |w| {
            let mut sw = StateWriter::new(w);
            sim.save_state(&mut sw)?;
            rs.save(&mut sw, wall_now)
        },
    )?;
    rs.checkpoint_seconds += t0.elapsed().as_secs_f64();
    Ok(())
}

fn summary(
    scene: &Scene,
    sha: &str,
    sim: &Simulation,
    rs: &RunState,
    wall: &Instant,
    status: RunStatus,
    error: Option<String>,
) -> Summary {
    let b = sim.balance;
    let present = sim.solids_mass();
    Summary {
        status,
        error,
        case_name: scene.name.clone(),
        case_sha256: sha.to_string(),
        solver_version: SOLVER_VERSION.into(),
        threads: rayon::current_num_threads(),
        simulated_time: sim.time,
        steps: sim.steps,
        wall_time: rs.wall_before + wall.elapsed().as_secs_f64(),
        stage_seconds: sim.timers,
        balance: b,
        parcels_present: sim.parcels.len() as u64,
        solids_mass_present: present,
        solids_mass_balance_error: b.mass_injected - present - b.mass_exited - b.mass_lost,
        dt_min: if rs.dt_min.is_finite() {
            rs.dt_min
        } else {
            0.0
        },
        dt_max: rs.dt_max,
        last_dt_limit: sim.dt_limit,
        pressure_iterations_total: rs.pit_total,
        pressure_iterations_max: rs.pit_max,
        parcel_steps: rs.parcel_steps,
        frames_written: rs.frame_times.len(),
        checkpoints_written: rs.checkpoints,
        checkpoint_seconds: rs.checkpoint_seconds,
        restarts: rs.restarts.clone(),
    }
}
