//! Prints, for a case, the vertical profile of one column of cells (by
//! default the one at the domain's x–y centre) at chosen steps: cell open
//! fraction, θp, τp, fluid pressure, fluid and mean solids velocity at the
//! cell's lower face, and the rms speed of all parcels in the cell's layer.
//! A developer's tool for finding where a run goes wrong.
//!
//! `cargo run --release --example axis_profile -- CASE STEP[,STEP..] [I J]`

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: axis_profile CASE STEP[,STEP..] [I J]");
        std::process::exit(2);
    }
    let mut at: Vec<u64> = args[2].split(',').filter_map(|s| s.parse().ok()).collect();
    at.sort_unstable();
    let (scene, _) = cpfd::case::load_case(std::path::Path::new(&args[1])).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let mut sim = cpfd::solver::Simulation::new(&scene).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(2)
    });
    let n = sim.grid.n;
    let i: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(n[0] / 2);
    let j: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(n[1] / 2);
    for &stop in &at {
        while !sim.finished() && sim.steps < stop {
            if let Err(e) = sim.step() {
                eprintln!("{e}");
                std::process::exit(1);
            }
        }
        let g = &sim.grid;
        println!(
            "# step {} t {:.5} dt {:.3e} column ({i}, {j})",
            sim.steps, sim.time, sim.dt
        );
        println!("k z open theta_p tau p uf_z us_z rms_up_layer");
        let mut layer = vec![(0.0f64, 0usize); n[2]];
        for (x, v) in sim.parcels.pos.iter().zip(&sim.parcels.vel) {
            let k = sim.grid.locate(*x)[2];
            layer[k].0 += v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            layer[k].1 += 1;
        }
        for k in (0..n[2]).rev() {
            let c = g.cell(i, j, k);
            let f = g.face(2, i, j, k);
            let (p, u) = match &sim.fluid {
                Some(fl) => (fl.p[c], fl.u[2][f]),
                None => (0.0, 0.0),
            };
            println!(
                "{k:3} {:.5} {:.3} {:.4} {:9.3e} {:9.3e} {:9.2e} {:9.2e} {:9.2e}",
                g.origin[2] + (k as f64 + 0.5) * g.h[2],
                sim.geo.cell_open[c],
                sim.theta_p[c],
                sim.tau[c],
                p,
                u,
                sim.solids_vel[2][f],
                (layer[k].0 / layer[k].1.max(1) as f64).sqrt()
            );
        }
    }
}
