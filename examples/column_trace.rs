//! Prints, for a one-column case, the lowest cells' θp, τp, fluid pressure,
//! fluid and mean solids velocity at their lower faces, step by step.
//! A developer's tool for finding where a run goes wrong.
//!
//! `cargo run --release --example column_trace -- CASE FIRST LAST [CELLS]`

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: column_trace CASE FIRST LAST [CELLS]");
        std::process::exit(2);
    }
    let first: u64 = args[2].parse().unwrap_or(0);
    let last: u64 = args[3].parse().unwrap_or(0);
    let ncell: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(4);
    let (scene, _) = cpfd::case::load_case(std::path::Path::new(&args[1])).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let mut sim = cpfd::solver::Simulation::new(&scene).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    while !sim.finished() && sim.steps < last {
        if let Err(e) = sim.step() {
            eprintln!("{e}");
            std::process::exit(1);
        }
        if sim.steps < first {
            continue;
        }
        let g = &sim.grid;
        let mut line = format!("{:4} dt {:.2e}", sim.steps, sim.dt);
        for k in 0..ncell.min(g.n[2]) {
            let c = g.cell(0, 0, k);
            let f = g.face(2, 0, 0, k + 1);
            let (p, u) = match &sim.fluid {
                Some(fl) => (fl.p[c], fl.u[2][f]),
                None => (0.0, 0.0),
            };
            line += &format!(
                " | th {:.4} tau {:9.3e} p {:9.3e} uf {:9.2e} us {:9.2e}",
                sim.theta_p[c], sim.tau[c], p, u, sim.solids_vel[2][f]
            );
        }
        println!("{line}");
    }
}
