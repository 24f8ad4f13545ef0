//! `cpfd-compare`: exports cpfd cases to other codes and reads their results.

use clap::{Parser, Subcommand, ValueEnum};
use compare::{
    discharge, fronts, hopper, liggghts, liggghts_hopper, mppic, mppic_hopper, profiles, twofluid,
    twofluid_hopper,
};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "cpfd-compare",
    version,
    about = "Cross-code checks for cpfd (MPPICFoam, LIGGGHTS, multiphaseEulerFoam, twoPhaseEulerFoam)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum Code {
    /// OpenFOAM v1912 MPPICFoam.
    Mppic,
    /// LIGGGHTS 3.8 DEM with the liquid as external forces.
    Liggghts,
    /// OpenFOAM v1912 multiphaseEulerFoam (liquid + one phase per species);
    /// for a hopper case twoPhaseEulerFoam (sand + air, kinetic theory).
    TwoFluid,
}

#[derive(Clone, Copy, ValueEnum)]
enum From {
    /// MPPICFoam lagrangian time folders.
    Openfoam,
    Liggghts,
    /// multiphaseEulerFoam phase fractions.
    TwoFluid,
}

#[derive(Clone, Copy, ValueEnum)]
enum PackingArg {
    Explicit,
    Implicit,
}

#[derive(Subcommand)]
enum Cmd {
    /// Turn a cpfd case file into another code's input folder.
    Export {
        #[arg(long, value_enum)]
        code: Code,
        /// The cpfd case file.
        case: PathBuf,
        /// Folder to write (created; files in it are overwritten).
        outdir: PathBuf,
        /// Override the end time [s] (e.g. a few steps for a smoke test).
        #[arg(long)]
        end: Option<f64>,
        /// Override the time step [s].
        #[arg(long)]
        dt: Option<f64>,
        /// Override the output interval [s].
        #[arg(long)]
        write_interval: Option<f64>,
        /// MPPICFoam packing model (default: implicit for box cases; explicit
        /// for hopper cases, where the implicit model blows up at the first
        /// step of the θp 0.6 fill).
        #[arg(long, value_enum)]
        packing: Option<PackingArg>,
        /// MPPICFoam explicit packing: the factor e of its relative
        /// correction limiter (cpfd's own stress needs none).
        #[arg(long, default_value_t = 0.5)]
        explicit_e: f64,
        /// LIGGGHTS: about how many particles the simulated slab holds.
        #[arg(long, default_value_t = 3000)]
        particles: usize,
        /// LIGGGHTS: Young's modulus used in the run [Pa].
        #[arg(long)]
        youngs: Option<f64>,
        /// LIGGGHTS hopper: diameter scale of the DEM particles against the case's.
        #[arg(long, default_value_t = 3.0)]
        coarse_grain: f64,
        /// Hopper: simulate only cpfd's fill below this height [m].
        #[arg(long)]
        fill_top: Option<f64>,
        /// Two-fluid hopper: Courant number limit of the adaptive Δt (default 0.5).
        #[arg(long)]
        max_co: Option<f64>,
        /// Two-fluid hopper: the kinetic theory's alphaMax (default the case's θcp).
        /// MPPICFoam: `constantProperties alphaMax`, the largest particle
        /// fraction the gas sees (the fluid fraction is floored at 1 −
        /// alphaMax; default 0.9).
        #[arg(long)]
        alpha_max: Option<f64>,
    },
    /// Convert a run folder's output into profiles.csv
    /// (time_s, z_m, species, volume_fraction).
    Profiles {
        #[arg(long, value_enum)]
        from: From,
        /// The exported and run folder (has export.json).
        rundir: PathBuf,
        /// Output file; default RUNDIR/profiles.csv.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Hopper, MPPICFoam: after stage 1 ran, write stage 2's initial parcels
    /// (stage 1's last ones, in the stage-2 mesh) and fields.
    MppicContinue {
        /// The cpfd case file the folder was exported from.
        case: PathBuf,
        /// The exported folder (has stage1/, stage2/).
        outdir: PathBuf,
    },
    /// Hopper, twoPhaseEulerFoam: after stage 1 ran, write stage 2's start
    /// fields (stage 1's last ones mapped onto the stage-2 mesh).
    TwoFluidContinue {
        /// The cpfd case file the folder was exported from.
        case: PathBuf,
        /// The exported folder (has stage1/, stage2/).
        outdir: PathBuf,
    },
    /// Hopper: write RUNDIR/discharge.csv (time_s, discharged_mass_kg), the
    /// mass below the discharge plane by the rule every code shares.
    DischargeSeries {
        /// A run folder: exported and run (LIGGGHTS, MPPICFoam, twoPhaseEulerFoam) or cpfd's.
        rundir: PathBuf,
        /// The case file (needed for a cpfd run folder).
        #[arg(long)]
        case: Option<PathBuf>,
    },
    /// Hopper: discharge rates of runs fitted by one rule, compared pairwise
    /// and with Beverloo as a comparison spec file states; exits non-zero
    /// when a check fails.
    Discharge {
        /// The comparison spec (TOML; names the case, the fit window, the
        /// Beverloo constants, the pairs and tolerances).
        #[arg(long)]
        spec: PathBuf,
        /// A run as LABEL=DIR (the labels the spec's checks use).
        #[arg(long = "run", required = true)]
        runs: Vec<String>,
        /// Write the table here (Markdown) and next to it the same name with `.json`.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Interface (layer) fall speeds of runs against the theory of the case:
    /// cpfd run folders (monitors.csv, the `interfaces` monitor) or other
    /// codes' run folders (profiles.csv, measured by the same rule).
    Fronts {
        /// The cpfd case file all runs were made from.
        case: PathBuf,
        /// Run folders.
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Also write the table here: markdown if the name ends in `.md`,
        /// else CSV.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write every run's interface heights against time here (CSV
        /// `code,time_s,upper_m,lower_m`), and the theory's as code `theory`
        /// at all the runs' times.
        #[arg(long)]
        series: Option<PathBuf>,
    },
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.cmd {
        Cmd::Export {
            code,
            case,
            outdir,
            end,
            dt,
            write_interval,
            packing,
            explicit_e,
            particles,
            youngs,
            coarse_grain,
            fill_top,
            max_co,
            alpha_max,
        } => {
            let (scene, _) = cpfd::case::load_case(&case).map_err(|e| e.to_string())?;
            let case_file = case.display().to_string();
            let default_packing = if scene.solids.is_empty() {
                PackingArg::Implicit
            } else {
                PackingArg::Explicit
            };
            let mppic_packing = match packing.unwrap_or(default_packing) {
                PackingArg::Explicit => mppic::Packing::Explicit { e: explicit_e },
                PackingArg::Implicit => mppic::Packing::Implicit,
            };
            let meta = match code {
                Code::Mppic if !scene.solids.is_empty() => mppic_hopper::export(
                    &scene,
                    &outdir,
                    &mppic_hopper::Options {
                        packing: mppic_packing,
                        dt,
                        end,
                        write_interval,
                        case_file,
                        alpha_max,
                    },
                ),
                Code::Mppic => mppic::export(
                    &scene,
                    &outdir,
                    &mppic::Options {
                        packing: mppic_packing,
                        dt,
                        end,
                        write_interval,
                        case_file,
                        alpha_max,
                    },
                ),
                Code::Liggghts if !scene.solids.is_empty() => {
                    let mut o = liggghts_hopper::Options {
                        coarse_grain,
                        fill_top,
                        dt,
                        end,
                        write_interval,
                        case_file,
                        ..Default::default()
                    };
                    if let Some(e) = youngs {
                        o.material.youngs = e;
                    }
                    liggghts_hopper::export(&scene, &outdir, &o)
                }
                Code::Liggghts => {
                    let mut o = liggghts::Options {
                        target_particles: particles,
                        dt,
                        end,
                        write_interval,
                        case_file,
                        ..Default::default()
                    };
                    if let Some(e) = youngs {
                        o.material.youngs = e;
                    }
                    liggghts::export(&scene, &outdir, &o)
                }
                Code::TwoFluid if !scene.solids.is_empty() => twofluid_hopper::export(
                    &scene,
                    &outdir,
                    &twofluid_hopper::Options {
                        dt,
                        end,
                        write_interval,
                        max_co,
                        alpha_max,
                        case_file,
                    },
                ),
                Code::TwoFluid => twofluid::export(
                    &scene,
                    &outdir,
                    &twofluid::Options {
                        dt,
                        end,
                        write_interval,
                        case_file,
                    },
                ),
            }
            .map_err(|e| e.to_string())?;
            let what = match meta.code.as_str() {
                "mppic" => format!("{} parcels", meta.parcels),
                "liggghts" => format!("{} particles", meta.parcels),
                "two-phase" => "two-stage twoPhaseEulerFoam run (sand + air)".to_string(),
                _ => "Eulerian phases".to_string(),
            };
            println!(
                "wrote {} input for `{}` to {}: {} cells, {what}, dt {} s, {} steps",
                meta.code,
                meta.case_name,
                outdir.display(),
                meta.cells,
                meta.dt,
                meta.steps
            );
            for n in &meta.notes {
                println!("  * {n}");
            }
            Ok(())
        }
        Cmd::Profiles { from, rundir, out } => {
            let rows = match from {
                From::Openfoam => mppic::profiles(&rundir),
                From::Liggghts => liggghts::profiles(&rundir),
                From::TwoFluid => twofluid::profiles(&rundir),
            }
            .map_err(|e| e.to_string())?;
            let out = out.unwrap_or_else(|| rundir.join("profiles.csv"));
            profiles::write_csv_file(&rows, &out).map_err(|e| e.to_string())?;
            let times: std::collections::BTreeSet<u64> =
                rows.iter().map(|r| r.time.to_bits()).collect();
            println!(
                "wrote {} ({} rows, {} times)",
                out.display(),
                rows.len(),
                times.len()
            );
            Ok(())
        }
        Cmd::MppicContinue { case, outdir } => {
            let (scene, _) = cpfd::case::load_case(&case).map_err(|e| e.to_string())?;
            let n = mppic_hopper::continue_stage2(&scene, &outdir).map_err(|e| e.to_string())?;
            println!("stage 2 of {}: {n} parcels from stage 1", outdir.display());
            Ok(())
        }
        Cmd::TwoFluidContinue { case, outdir } => {
            let (scene, _) = cpfd::case::load_case(&case).map_err(|e| e.to_string())?;
            let m = twofluid_hopper::continue_stage2(&scene, &outdir).map_err(|e| e.to_string())?;
            println!(
                "stage 2 of {}: {m:.5} kg of solids from stage 1",
                outdir.display()
            );
            Ok(())
        }
        Cmd::DischargeSeries { rundir, case } => {
            let hm = match case {
                Some(c) => {
                    let (scene, _) = cpfd::case::load_case(&c).map_err(|e| e.to_string())?;
                    hopper::hopper_meta(&scene, "cpfd").map_err(|e| e.to_string())?
                }
                None => hopper::HopperMeta::read(&rundir).map_err(|e| e.to_string())?,
            };
            let s = discharge::read_run(&rundir, &hm, "run").map_err(|e| e.to_string())?;
            let out = rundir.join("discharge.csv");
            compare::error::write_file(&out, &discharge::series_csv(&s))
                .map_err(|e| e.to_string())?;
            println!(
                "wrote {} ({} samples, {:.5} kg discharged by {} s)",
                out.display(),
                s.t.len(),
                s.mass_out.last().copied().unwrap_or(0.0),
                s.t.last().copied().unwrap_or(0.0)
            );
            Ok(())
        }
        Cmd::Discharge { spec, runs, out } => {
            let sp = discharge::Spec::read(&spec).map_err(|e| e.to_string())?;
            let case = sp.case_path(&spec);
            let (scene, _) =
                cpfd::case::load_case(&case).map_err(|e| format!("{}: {e}", case.display()))?;
            let hm = hopper::hopper_meta(&scene, "cpfd").map_err(|e| e.to_string())?;
            let mut series = Vec::new();
            for r in &runs {
                let (label, dir) = r
                    .split_once('=')
                    .ok_or_else(|| format!("--run {r:?}: expected LABEL=DIR"))?;
                series.push(
                    discharge::read_run(std::path::Path::new(dir), &hm, label)
                        .map_err(|e| e.to_string())?,
                );
            }
            let g = -scene.gravity[2];
            let rep =
                discharge::compare(&sp, &scene.name, g, &series).map_err(|e| e.to_string())?;
            let md = discharge::markdown(&rep);
            print!("{md}");
            if let Some(out) = out {
                compare::error::write_file(&out, &md).map_err(|e| e.to_string())?;
                let json = serde_json::to_string_pretty(&rep).map_err(|e| e.to_string())?;
                compare::error::write_file(&out.with_extension("json"), &(json + "\n"))
                    .map_err(|e| e.to_string())?;
                println!("wrote {} and its .json", out.display());
            }
            if rep.all_pass() {
                Ok(())
            } else {
                let failed: Vec<String> = rep
                    .checks
                    .iter()
                    .filter(|c| !c.pass)
                    .map(|c| {
                        format!(
                            "{} {}–{} ({:+.1} %, tolerance ±{:.0} %)",
                            c.kind,
                            c.a,
                            c.b,
                            100.0 * c.difference,
                            100.0 * c.tolerance
                        )
                    })
                    .collect();
                Err(format!(
                    "{} check(s) outside tolerance: {}",
                    failed.len(),
                    failed.join("; ")
                ))
            }
        }
        Cmd::Fronts {
            case,
            runs,
            out,
            series,
        } => {
            let (scene, _) = cpfd::case::load_case(&case).map_err(|e| e.to_string())?;
            let mut read = Vec::new();
            for dir in &runs {
                read.push(fronts::read_run(&scene, dir).map_err(|e| e.to_string())?);
            }
            if let Some(series) = series {
                let mut all: Vec<(String, fronts::RunFronts)> = read
                    .iter()
                    .map(|r| (r.code.clone(), r.fronts.clone()))
                    .collect();
                let mut times: Vec<f64> = read
                    .iter()
                    .flat_map(|r| r.fronts.times.iter().copied())
                    .collect();
                times.sort_by(f64::total_cmp);
                times.dedup();
                all.push(("theory".into(), fronts::theory_fronts(&scene, &times)?));
                compare::error::write_file(&series, &fronts::series_csv(&all))
                    .map_err(|e| e.to_string())?;
                println!("wrote {}", series.display());
            }
            // A run that cannot be fitted is reported, the others still
            // tabled, and the command then fails.
            let mut rows = Vec::new();
            let mut failed = Vec::new();
            for (run, dir) in read.iter().zip(&runs) {
                match fronts::compare_run(&scene, run) {
                    Ok(row) => rows.push(row),
                    Err(e) => failed.push(format!("{}: {e}", dir.display())),
                }
            }
            let md = fronts::markdown(&rows);
            print!("{md}");
            if let Some(out) = out {
                let text = if out.extension().is_some_and(|e| e == "md") {
                    md
                } else {
                    fronts::csv(&rows)
                };
                compare::error::write_file(&out, &text).map_err(|e| e.to_string())?;
                println!("wrote {}", out.display());
            }
            if failed.is_empty() {
                Ok(())
            } else {
                Err(failed.join("; "))
            }
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
