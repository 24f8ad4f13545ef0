//! Prints one line per step of a case: time, Δt and its limit, pressure
//! iterations, the largest fluid and parcel speeds, the largest θp and τp.
//! A developer's tool for finding where a run goes wrong.
//!
//! `cargo run --release --example step_trace -- CASE [STEPS] [EVERY]`

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(path) = args.get(1) else {
        eprintln!("usage: step_trace CASE [STEPS] [EVERY]");
        std::process::exit(2);
    };
    let steps: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(u64::MAX);
    let every: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let (scene, _) = match cpfd::case::load_case(std::path::Path::new(path)) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let mut sim = match cpfd::solver::Simulation::new(&scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    println!("step time dt limit p_iter max|uf| max|up| rms|up| max_theta_p max_tau parcels");
    while !sim.finished() && sim.steps < steps {
        if let Err(e) = sim.step() {
            eprintln!("{e}");
            std::process::exit(1);
        }
        if sim.steps % every != 0 {
            continue;
        }
        let (mut uf, mut it) = (0.0f64, 0usize);
        let mut at = (0usize, [0usize; 3]);
        if let Some(f) = &sim.fluid {
            for a in 0..3 {
                for (k, v) in f.u[a].iter().enumerate() {
                    if v.abs() > uf {
                        uf = v.abs();
                        at = (a, sim.grid.face_ijk(a, k));
                    }
                }
            }
            it = f.last_iterations;
        }
        let up = sim.parcels.vel.iter().fold(0.0f64, |m, v| {
            m.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        });
        let n = sim.parcels.len().max(1) as f64;
        let rms = (sim
            .parcels
            .vel
            .iter()
            .map(|v| v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            .sum::<f64>()
            / n)
            .sqrt();
        let tp = sim.theta_p.iter().fold(0.0f64, |m, v| m.max(*v));
        let tau = sim.tau.iter().fold(0.0f64, |m, v| m.max(*v));
        println!(
            "{} {:.6e} {:.3e} {:?} {} {:.3e}@{:?} {:.3e} rms {:.3e} {:.4} {:.3e} {}",
            sim.steps,
            sim.time,
            sim.dt,
            sim.dt_limit,
            it,
            uf,
            at,
            up,
            rms,
            tp,
            tau,
            sim.parcels.len()
        );
    }
}
