//! `cpfd-compare`: exports cpfd cases to other codes and reads their results.

use clap::{Parser, Subcommand, ValueEnum};
use compare::{fronts, liggghts, mppic, profiles, twofluid};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "cpfd-compare",
    version,
    about = "Cross-code checks for cpfd (MPPICFoam, LIGGGHTS)"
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
    /// OpenFOAM v1912 multiphaseEulerFoam (liquid + one phase per species).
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
        /// MPPICFoam packing model.
        #[arg(long, value_enum, default_value = "implicit")]
        packing: PackingArg,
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
        } => {
            let (scene, _) = cpfd::case::load_case(&case).map_err(|e| e.to_string())?;
            let case_file = case.display().to_string();
            let meta = match code {
                Code::Mppic => mppic::export(
                    &scene,
                    &outdir,
                    &mppic::Options {
                        packing: match packing {
                            PackingArg::Explicit => mppic::Packing::Explicit { e: explicit_e },
                            PackingArg::Implicit => mppic::Packing::Implicit,
                        },
                        dt,
                        end,
                        write_interval,
                        case_file,
                    },
                ),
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
        Cmd::Fronts { case, runs, out } => {
            let (scene, _) = cpfd::case::load_case(&case).map_err(|e| e.to_string())?;
            let mut rows = Vec::new();
            for dir in &runs {
                let run = fronts::read_run(&scene, dir).map_err(|e| e.to_string())?;
                let row = fronts::compare_run(&scene, &run)
                    .map_err(|e| format!("{}: {e}", dir.display()))?;
                rows.push(row);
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
            Ok(())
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
