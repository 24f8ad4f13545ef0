//! `cpfd`: the command-line front end. Thin: it reads the case, hands the
//! scene to the driver and maps errors to exit codes
//! (0 success, 1 the solver failed, 2 bad input).

use clap::{Parser, Subcommand};
use cpfd::case::load_case;
use cpfd::case::units::{parse_quantity, Dimension};
use cpfd::driver::{self, RunError, RunOptions};
use cpfd::geometry::triangulate::{wall_surfaces, ExportSpec};
use cpfd::io::{write_stl, StlFormat};
use cpfd::presets::Resolution;
use cpfd::scene::{Boundary, Hindrance, Scene};
use cpfd::solver::{SetupError, Simulation};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "cpfd",
    version,
    about = "CPFD / MP-PIC solver for dense particle–fluid and granular flow"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case to its end time.
    Run {
        /// The case file (TOML).
        case: PathBuf,
        /// Output folder (default: runs/<case name>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace a previous run in the output folder (its files are removed first).
        #[arg(long)]
        force: bool,
        /// Continue the interrupted run in DIR from its newest checkpoint
        /// (needs the unchanged case file; see `output.checkpoint_interval`).
        #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "force"])]
        restart: Option<PathBuf>,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Validate a case and print what the run would be, without running it.
    Check {
        /// The case file (TOML).
        case: PathBuf,
    },
    /// Write the case's solids as a closed, outward-oriented STL surface
    /// (marching tetrahedra of the walls' distance; see `cpfd::geometry::triangulate`).
    ExportStl {
        /// The case file (TOML).
        case: PathBuf,
        /// The STL file to write.
        out: PathBuf,
        /// Triangulation grid spacing, a length such as "0.5 mm" (default: half the smallest cell spacing).
        #[arg(long)]
        spacing: Option<String>,
        /// Export the walls present at this time, e.g. "1 s" (default 0: gates included).
        #[arg(long)]
        time: Option<String>,
        /// Margin around the domain box the walls are clipped to, a length (default: two spacings).
        #[arg(long)]
        margin: Option<String>,
        /// ASCII instead of binary STL.
        #[arg(long)]
        ascii: bool,
        /// One file per solid, OUT with `-<solid name>` before the extension, instead of their union.
        #[arg(long)]
        split: bool,
    },
}

const EXIT_SOLVER: u8 = 1;
const EXIT_INPUT: u8 = 2;

/// A closed pipe on stdout or stderr (`cpfd check CASE | head`) ends the
/// process quietly, as it ends any Unix filter, instead of a panic in the
/// printing macros (Rust ignores SIGPIPE by default). A run ended this way
/// is like one killed: its files under their final names are complete.
#[cfg(unix)]
fn default_sigpipe() {
    // SAFETY: called first in `main`, before any other thread exists; it only
    // restores the signal's default disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    #[cfg(unix)]
    default_sigpipe();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_INPUT } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Run {
            case,
            out,
            force,
            restart,
            quiet,
        } => run(case, out, force, restart, quiet),
        Command::Check { case } => check(case),
        Command::ExportStl {
            case,
            out,
            spacing,
            time,
            margin,
            ascii,
            split,
        } => export_stl(
            &case,
            &out,
            ExportOptions {
                spacing,
                time,
                margin,
                ascii,
                split,
            },
        ),
    }
}

fn load(case: &Path) -> Result<(Scene, String), ExitCode> {
    load_case(case).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(EXIT_INPUT)
    })
}

fn run(
    case: PathBuf,
    out: Option<PathBuf>,
    force: bool,
    restart: Option<PathBuf>,
    quiet: bool,
) -> ExitCode {
    let (scene, text) = match load(&case) {
        Ok(v) => v,
        Err(c) => return c,
    };
    let opts = RunOptions {
        restart: restart.is_some(),
        force,
        fail_after_steps: None,
    };
    let out = restart
        .or(out)
        .unwrap_or_else(|| driver::default_out_dir(&scene));
    let end = scene.time.end;
    let tty = std::io::stderr().is_terminal();
    let bar = if !quiet && tty {
        let b = ProgressBar::new(1_000_000);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} t = {msg} (ETA {eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let start = Instant::now();
    let mut last_log = Instant::now();
    let mut last_fraction = 0.0;
    // Each Δt limit that clamps a step far below `time.max_dt` is reported once.
    let mut warned = Vec::new();
    let mut progress = |sim: &Simulation| {
        if !warned.contains(&sim.dt_limit) {
            if let Some(w) = sim.dt_clamp_warning() {
                warned.push(sim.dt_limit);
                let line = format!("cpfd: warning: {w}");
                match &bar {
                    Some(b) => b.println(line),
                    None => eprintln!("{line}"),
                }
            }
        }
        let frac = (sim.time / end).clamp(0.0, 1.0);
        if let Some(b) = &bar {
            b.set_position((frac * 1e6) as u64);
            b.set_message(format!(
                "{:.4e} s / {:.4e} s, step {}, Δt {:.2e} s ({})",
                sim.time, end, sim.steps, sim.dt, sim.dt_limit
            ));
        } else if !quiet
            && (frac - last_fraction >= 0.1 || last_log.elapsed() > Duration::from_secs(30))
        {
            last_fraction = frac;
            last_log = Instant::now();
            eprintln!(
                "cpfd: t = {:.4e} s of {:.4e} s ({:.0} %), step {}, Δt {:.2e} s limited by {}, {} parcels, wall {:.1} s",
                sim.time,
                end,
                100.0 * frac,
                sim.steps,
                sim.dt,
                sim.dt_limit,
                sim.parcels.len(),
                start.elapsed().as_secs_f64()
            );
        }
    };
    let result = driver::run(&scene, &text, &out, &opts, &mut progress);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    match result {
        Ok(s) => {
            if !quiet {
                for r in &s.restarts {
                    for why in &r.skipped {
                        eprintln!("cpfd: note: skipped a checkpoint: {why}");
                    }
                }
                eprintln!(
                    "cpfd: {} done: {} steps to t = {:.4e} s in {:.2} s wall; {} parcels present, {} exited, {} lost; output in {}",
                    s.case_name,
                    s.steps,
                    s.simulated_time,
                    s.wall_time,
                    s.parcels_present,
                    s.balance.parcels_exited,
                    s.balance.parcels_lost,
                    out.display()
                );
            }
            ExitCode::SUCCESS
        }
        Err(RunError::Setup(e)) => {
            eprintln!("error: {}", setup_error(&case, &text, &e));
            ExitCode::from(EXIT_INPUT)
        }
        Err(RunError::Input(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_INPUT)
        }
        Err(e) => {
            eprintln!("error: {e}");
            if out.join("summary.json").is_file() {
                eprintln!(
                    "cpfd: {} holds the output up to the failure (summary.json: status \"failed\")",
                    out.display()
                );
            }
            ExitCode::from(EXIT_SOLVER)
        }
    }
}

/// A setup error as the case reader's errors read: at the key's line when
/// it concerns one.
fn setup_error(case: &Path, text: &str, e: &SetupError) -> String {
    match e.key() {
        Some((key, message)) => {
            cpfd::case::locate(text, &case.display().to_string(), key, message).to_string()
        }
        None => format!("{}: {e}", case.display()),
    }
}

fn check(case: PathBuf) -> ExitCode {
    let (scene, text) = match load(&case) {
        Ok(v) => v,
        Err(c) => return c,
    };
    let mut sim = match Simulation::new(&scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {}", setup_error(&case, &text, &e));
            return ExitCode::from(EXIT_INPUT);
        }
    };
    let g = &sim.grid;
    println!("case `{}` ({}): valid", scene.name, case.display());
    println!(
        "grid: {} × {} × {} = {} cells, spacing {:.4e} × {:.4e} × {:.4e} m, domain {:?} m to {:?} m",
        g.n[0], g.n[1], g.n[2], g.ncells(), g.h[0], g.h[1], g.h[2], g.origin, g.max_corner()
    );
    let names = ["x", "y", "z"];
    for a in 0..3 {
        let b = |s: usize| match scene.boundaries[a][s] {
            Boundary::Wall => "wall".to_string(),
            Boundary::Periodic => "periodic".to_string(),
            Boundary::PressureOutlet { pressure } => format!("pressure outlet {pressure} Pa"),
            Boundary::VelocityInlet { velocity } => format!("velocity inlet {velocity} m/s"),
        };
        println!("boundaries {}: low {}, high {}", names[a], b(0), b(1));
    }
    for (i, sp) in scene.species.iter().enumerate() {
        let (mut parcels, mut real, mut vol) = (0usize, 0.0, 0.0);
        for f in sim.fills.iter().filter(|f| f.species == i) {
            parcels += f.parcels;
            real += f.real_particles;
            vol += f.solids_volume;
        }
        println!(
            "species `{}`: {} parcels, {:.4e} real particles ({:.1} per parcel), solids {:.4e} m³ = {:.4e} kg",
            sp.name,
            parcels,
            real,
            if parcels > 0 { real / parcels as f64 } else { 0.0 },
            vol,
            vol * sp.density
        );
    }
    println!("models:");
    match &scene.fluid {
        Some(f) => println!(
            "  fluid: ρ {} kg/m³, μ {} Pa·s (projection, implicit drag)",
            f.density, f.viscosity
        ),
        None => println!("  fluid: none (no fluid solve, no drag)"),
    }
    if scene.fluid.is_some() {
        let h = match scene.drag.hindrance {
            Hindrance::GidaspowEttehadieh => "Gidaspow–Ettehadieh θf^−2.65 (Wen–Yu)",
            Hindrance::RichardsonZaki => "Richardson–Zaki θf^−4",
            Hindrance::BarneaMizrahi => "Barnea–Mizrahi",
            Hindrance::None => "none",
        };
        println!("  drag: E9 Schiller–Naumann, hindrance {h}");
    }
    match &scene.stress {
        Some(s) => println!(
            "  particle stress: Harris–Crighton Ps {} Pa, β {}, θcp {}, ε {:e}, implicit",
            s.ps, s.beta, s.theta_cp, s.epsilon
        ),
        None => println!("  particle stress: off"),
    }
    match &scene.friction {
        Some(f) => println!(
            "  friction (E13): static {}, dynamic {} (slip velocity {} m/s), packing width {}, wall μw {}, Janssen K {}",
            f.static_coefficient,
            f.dynamic_coefficient,
            f.slip_velocity,
            f.packing_width,
            f.wall_coefficient,
            f.janssen_k
        ),
        None => println!("  friction: off"),
    }
    println!(
        "  walls: normal restitution {}, tangential {}; {} internal solid(s)",
        scene.walls.normal_restitution,
        scene.walls.tangential_restitution,
        scene.solids.len()
    );
    println!("  monitors: {}", scene.monitors.len());
    println!(
        "first time step: {:.4e} s, limited by {}",
        sim.dt, sim.dt_limit
    );
    if let Some(w) = sim.dt_clamp_warning() {
        eprintln!("cpfd: warning: {w}");
    }
    let mem = sim.memory_bytes();
    println!(
        "memory estimate: {:.1} MiB ({} B per parcel, {} B per cell)",
        mem.total() as f64 / (1024.0 * 1024.0),
        mem.per_parcel,
        mem.per_cell
    );
    let r = Resolution::of(&mut sim);
    let (p, d) = r.closest();
    println!(
        "accuracy preset: closest to \"{}\" ({:.0} cells along the longest axis, {:.1} parcels per occupied cell; the preset {:.0} and {:.0}; {:.2} octaves away; max_dt {:.3} × the solver's stable step at the start, the presets' {:.0}); see docs/accuracy-vs-cost.md",
        p.name,
        r.cells_longest,
        r.parcels_per_cell,
        p.cells_longest,
        p.parcels_per_cell,
        d,
        r.dt_fraction,
        p.dt_fraction
    );
    if let Some(advice) = cpfd::presets::frictional_flow_advice(&sim, r.stable_dt) {
        println!("{advice}");
    }
    ExitCode::SUCCESS
}

struct ExportOptions {
    spacing: Option<String>,
    time: Option<String>,
    margin: Option<String>,
    ascii: bool,
    split: bool,
}

/// A non-negative quantity option such as `--spacing "0.5 mm"`.
fn quantity(s: &Option<String>, d: Dimension, what: &str) -> Result<Option<f64>, String> {
    s.as_ref()
        .map(|t| match parse_quantity(t, d) {
            Ok(v) if v >= 0.0 => Ok(v),
            Ok(_) => Err(format!("--{what} {t:?} must be ≥ 0")),
            Err(e) => Err(format!("--{what} {t:?}: {}", e.message(d))),
        })
        .transpose()
}

fn export_stl(case: &Path, out: &Path, o: ExportOptions) -> ExitCode {
    let (scene, _) = match load(case) {
        Ok(v) => v,
        Err(c) => return c,
    };
    let spec = (|| -> Result<ExportSpec, String> {
        Ok(ExportSpec {
            spacing: quantity(&o.spacing, Dimension::Length, "spacing")?,
            time: quantity(&o.time, Dimension::Time, "time")?.unwrap_or(0.0),
            margin: quantity(&o.margin, Dimension::Length, "margin")?,
            split: o.split,
        })
    })();
    let surfaces = match spec.and_then(|s| wall_surfaces(&scene, &s)) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {}: {e}", case.display());
            return ExitCode::from(EXIT_INPUT);
        }
    };
    if surfaces.is_empty() {
        eprintln!(
            "error: {}: no wall inside the export region",
            case.display()
        );
        return ExitCode::from(EXIT_INPUT);
    }
    let format = if o.ascii {
        StlFormat::Ascii
    } else {
        StlFormat::Binary
    };
    for s in &surfaces {
        let path = if o.split {
            let stem = out.file_stem().unwrap_or_default().to_string_lossy();
            let ext = out
                .extension()
                .map_or("stl".into(), |e| e.to_string_lossy());
            out.with_file_name(format!("{stem}-{}.{ext}", s.name))
        } else {
            out.to_path_buf()
        };
        if let Err(e) = write_stl(&path, &s.mesh, &s.name, format) {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_SOLVER);
        }
        println!(
            "{}: `{}`, {} triangles, closed and outward, enclosing {:.6e} m³",
            path.display(),
            s.name,
            s.mesh.triangles.len(),
            s.volume
        );
    }
    ExitCode::SUCCESS
}
