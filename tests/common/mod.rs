//! Scenes for the verification tests, built in code so each test states
//! every number it depends on.
#![allow(dead_code)]

pub mod cli;

use cpfd::scene::*;
use cpfd::solver::Simulation;

pub const G: f64 = 9.81;

/// The guarantees of a finished run (method.md §4–5): no parcel lost and
/// the solids mass balanced to round-off.
pub fn assert_no_loss_and_mass_balanced(summary: &cpfd::driver::Summary) {
    let b = &summary.balance;
    assert_eq!(b.parcels_lost, 0, "parcels lost");
    assert!(
        summary.solids_mass_balance_error.abs() < 1e-12 * b.mass_injected,
        "mass balance error {:e} kg",
        summary.solids_mass_balance_error
    );
}

/// The wall guarantee (method.md §4–5) for one state: a message naming the
/// first parcel found inside a wall, if any.
pub fn parcel_in_wall(sim: &Simulation) -> Option<String> {
    sim.parcels
        .pos
        .iter()
        .enumerate()
        .find(|(_, x)| !sim.geo.is_open(**x))
        .map(|(i, x)| format!("parcel {i} inside a wall at t = {}: {x:?}", sim.time))
}

/// A run folder's monitors.csv: the header and the rows of values.
pub fn read_monitors(out: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let csv = std::fs::read_to_string(out.join("monitors.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// The index of monitor `name` in a monitors.csv header (its columns are
/// "name [unit]"); panics naming it when there is none.
pub fn monitor_column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h.starts_with(&format!("{name} ")))
        .unwrap_or_else(|| panic!("no monitor column {name}"))
}

/// A closed box with walls, no particles, the given fluid.
pub fn base_scene(size: Vec3, cells: [usize; 3], fluid: Option<FluidSpec>) -> Scene {
    Scene {
        name: "test".into(),
        grid: GridSpec {
            origin: [0.0; 3],
            size,
            cells,
        },
        boundaries: [[Boundary::Wall; 2]; 3],
        gravity: [0.0, 0.0, -G],
        fluid,
        species: vec![],
        fills: vec![],
        drag: DragSpec {
            hindrance: Hindrance::GidaspowEttehadieh,
        },
        stress: None,
        friction: None,
        damping: None,
        walls: WallSpec {
            normal_restitution: 0.5,
            tangential_restitution: 1.0,
        },
        solids: vec![],
        time: TimeSpec {
            end: 1.0,
            max_dt: 1e-3,
            cfl_fluid: 0.5,
            cfl_parcel: 0.3,
            pressure_tolerance: 1e-10,
            pressure_max_iterations: 5000,
        },
        output: OutputSpec {
            interval: None,
            monitor_interval: None,
            checkpoint_interval: None,
            vtu: false,
            hdf5: false,
        },
        monitors: vec![],
        seed: 7,
    }
}

pub fn liquid(density: f64, viscosity: f64) -> FluidSpec {
    FluidSpec {
        density,
        viscosity,
        initial_velocity: [0.0; 3],
        wall_slip: WallSlip::NoSlip,
    }
}

pub fn species(name: &str, density: f64, diameter: f64) -> Species {
    Species {
        name: name.into(),
        density,
        size: SizeDistribution::Fixed { diameter },
    }
}

/// The names in a folder, sorted.
pub fn file_names(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Runs until `t_end`, calling `each` after every step.
pub fn run_until(sim: &mut Simulation, t_end: f64, mut each: impl FnMut(&Simulation)) {
    sim.scene.time.end = t_end;
    sim.choose_dt();
    while !sim.finished() {
        sim.step().expect("step failed");
        each(sim);
    }
}

/// injected = present + exited, nothing lost (criterion 5 of the core issue).
pub fn assert_mass_balance(sim: &Simulation) {
    let b = sim.balance;
    assert_eq!(b.parcels_lost, 0, "parcels lost");
    assert_eq!(
        b.parcels_injected,
        sim.parcels.len() as u64 + b.parcels_exited
    );
    let present = sim.solids_mass();
    let err = (b.mass_injected - present - b.mass_exited).abs();
    assert!(
        err <= 1e-12 * b.mass_injected.max(1e-300),
        "mass balance off by {err:e} kg"
    );
    for i in 0..sim.parcels.len() {
        assert!(
            sim.geo.is_open(sim.parcels.pos[i]),
            "parcel {} in a wall at {:?}",
            sim.parcels.id[i],
            sim.parcels.pos[i]
        );
    }
}

/// Harris–Crighton stress with ε = 1e-7, the value of targets.md's table
/// (OpenFOAM MPPIC tutorials and MFIX-PIC defaults).
pub fn hc_stress(ps: f64, beta: f64, theta_cp: f64) -> StressSpec {
    StressSpec {
        ps,
        beta,
        theta_cp,
        epsilon: 1e-7,
        one_sided: true,
        realised_operator: false,
    }
}

/// A fill of species 0 at rest in the box from the floor of an `lx` × `lx`
/// column up to `top`, `ppc` parcels per cell.
pub fn column_fill(lx: f64, top: f64, theta: f64, placement: Placement, ppc: f64) -> Fill {
    Fill {
        species: 0,
        region: Region::Box {
            min: [0.0; 3],
            max: [lx, lx, top],
        },
        volume_fraction: theta,
        velocity: [0.0; 3],
        placement,
        parcels: ParcelCount::PerCell(ppc),
        tag: 0,
    }
}

/// The scene of `cases/<name>.toml`.
pub fn case_scene(name: &str) -> Scene {
    let path = format!("{}/cases/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    cpfd::case::parse_case(&text, &path).unwrap()
}

/// A rayon pool of `threads` threads.
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}
