//! Kernel benchmarks of issue 8 (criterion):
//!
//! * `deposit`: parcel → grid mapping (θp per species, face θp and mean
//!   solids velocity), `Simulation::map_to_grid`; `deposit_shuffled` the
//!   same with the parcels in a random order instead of the fills' cell order;
//! * `forces`: grid → parcel interpolation (fluid velocity, ∇p, ∇τ, θf),
//!   drag, and the deposit of the fluid's implicit-drag sums;
//! * `push`: interpolation of the new fluid velocity and ∇p, the implicit
//!   parcel update and the move with wall interaction;
//! * `pressure_pcg`: one pressure solve (CG with the multigrid V-cycle,
//!   tolerance 1e-10);
//! * `packing_solve`: the implicit particle-stress solve (Newton + PCG) on a
//!   synthetic sediment;
//! * `stream`: STREAM-like copy and triad over three arrays much larger than
//!   the last-level cache (`CPFD_STREAM_MIB` MiB each, default 512), on one
//!   thread (`copy_1t`, `triad_1t`) and on the rayon pool when it has more
//!   (`copy_2t`, …).
//!
//! Group names carry the pool's thread count (`particles_1t/deposit`), so
//! runs with different `RAYON_NUM_THREADS` keep separate results.
//!
//! The particle kernels and the pressure solve run on `cases/bench_settling.toml`
//! (524 288 parcels, 10 240 cells) after two steps. Everything runs inside a
//! rayon pool (`RAYON_NUM_THREADS` threads), entered once per iteration, as
//! `cpfd run` runs its time loop.
//!
//! `cargo bench --bench kernels`; `scripts/bench.sh` runs it and reads the
//! estimates from `$CARGO_TARGET_DIR/criterion`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use cpfd::grid::Grid;
use cpfd::scene::StressSpec;
use cpfd::solver::packing::Packing;
use cpfd::solver::Simulation;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rayon::prelude::*;

fn case(name: &str) -> cpfd::scene::Scene {
    let path = format!("{}/cases/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("bench case");
    cpfd::case::parse_case(&text, &path).expect("valid bench case")
}

fn pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().build().expect("rayon pool")
}

/// The bench case after two steps (fluid moving, drag sums set).
fn settling_sim() -> Simulation {
    let mut sim = Simulation::new(&case("bench_settling")).expect("simulation");
    for _ in 0..2 {
        sim.step().expect("step");
    }
    sim
}

/// Permutes every per-parcel array by one random permutation (Fisher–Yates
/// driven by a 64-bit LCG).
fn shuffle(p: &mut cpfd::particles::Parcels, seed: u64) {
    let n = p.len();
    let mut perm: Vec<usize> = (0..n).collect();
    let mut x = seed;
    for i in (1..n).rev() {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        perm.swap(i, (x >> 33) as usize % (i + 1));
    }
    fn apply<T: Copy>(v: &mut Vec<T>, perm: &[usize]) {
        *v = perm.iter().map(|&i| v[i]).collect();
    }
    apply(&mut p.pos, &perm);
    apply(&mut p.vel, &perm);
    apply(&mut p.diameter, &perm);
    apply(&mut p.np, &perm);
    apply(&mut p.species, &perm);
    apply(&mut p.id, &perm);
    apply(&mut p.tag, &perm);
}

fn particle_kernels(c: &mut Criterion) {
    let p = pool();
    let mut sim = p.install(settling_sim);
    let n = sim.parcels.len() as u64;
    let mut g = c.benchmark_group(format!("particles_{}t", p.current_num_threads()));
    g.throughput(Throughput::Elements(n));
    g.bench_function("deposit", |b| b.iter(|| p.install(|| sim.map_to_grid())));
    // The same parcels in a random order: what sorting by cell is worth
    // where a flow mixes them (the fills create them in cell order).
    let ordered = sim.parcels.clone();
    shuffle(&mut sim.parcels, 0x5eed);
    g.bench_function("deposit_shuffled", |b| {
        b.iter(|| p.install(|| sim.map_to_grid()))
    });
    sim.parcels = ordered;
    p.install(|| sim.map_to_grid());
    g.bench_function("forces", |b| b.iter(|| p.install(|| sim.bench_forces())));
    let saved = sim.parcels.clone();
    g.bench_function("push", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                sim.parcels.clone_from(&saved);
                let t0 = Instant::now();
                p.install(|| sim.bench_push());
                total += t0.elapsed();
            }
            total
        })
    });
    g.finish();
}

fn pressure(c: &mut Criterion) {
    let p = pool();
    let mut sim = p.install(settling_sim);
    let cells = sim.grid.ncells() as u64;
    let (tol, maxit) = (
        sim.scene.time.pressure_tolerance,
        sim.scene.time.pressure_max_iterations,
    );
    let grid = sim.grid.clone();
    let fl = sim.fluid.as_mut().expect("bench case has a fluid");
    let mut g = c.benchmark_group(format!("pressure_{}t", p.current_num_threads()));
    g.throughput(Throughput::Elements(cells));
    g.bench_function("pcg", |b| {
        b.iter(|| {
            p.install(|| {
                black_box(
                    fl.bench_pressure_solve(&grid, tol, maxit)
                        .expect("converges"),
                )
            })
        })
    });
    g.finish();
}

/// A sediment in the bench case's grid: θ 0.55–0.62 in the lowest 12 layers
/// (a few cells over-packed), a 0.3 transition layer, suspension at 0.1 above.
fn sediment() -> (Grid, Vec<f64>, [Vec<f64>; 3], Vec<f64>) {
    let g = Grid::new([0.0; 3], [0.04, 0.04, 0.1], [16, 16, 40], [false; 3]);
    let open = vec![1.0; g.ncells()];
    let fo = [0, 1, 2].map(|a| vec![1.0; g.nfaces(a)]);
    let theta: Vec<f64> = (0..g.ncells())
        .map(|c| {
            let [i, j, k] = g.cell_ijk(c);
            let wobble = 0.035 * ((i as f64 * 0.9).sin() * (j as f64 * 1.3).cos());
            match k {
                0..=11 => 0.585 + wobble,
                12 => 0.3,
                _ => 0.1,
            }
        })
        .collect();
    (g, open, fo, theta)
}

fn packing(c: &mut Criterion) {
    let p = pool();
    let (g, open, fo, theta) = sediment();
    let st = StressSpec {
        ps: 10.0,
        beta: 3.0,
        theta_cp: 0.6,
        epsilon: 1e-7,
        one_sided: false,
        realised_operator: false,
    };
    // 1/(ρp (1 + Δt Dp)): glass in water, Δt 1 ms, Dp ≈ 40 1/s.
    let mob = vec![1.0 / (2500.0 * 1.04); g.ncells()];
    let mut pk = Packing::new(&g, &open, &fo, [[false; 2]; 3], false);
    let mut grp = c.benchmark_group(format!("packing_{}t", p.current_num_threads()));
    grp.throughput(Throughput::Elements(g.ncells() as u64));
    grp.bench_function("solve", |b| {
        b.iter(|| {
            p.install(|| {
                pk.theta_star.copy_from_slice(&theta);
                pk.solve(&g, &open, &fo, &mob, 1e-3, &st);
                black_box(pk.last_cg)
            })
        })
    });
    grp.finish();
}

fn stream(c: &mut Criterion) {
    let mib: usize = std::env::var("CPFD_STREAM_MIB")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(512);
    let n = mib * (1 << 20) / 8;
    let a: Vec<f64> = vec![1.0; n];
    let mut b = vec![2.0; n];
    let cc = vec![0.5; n];
    let s = 3.0;
    let mut g = c.benchmark_group("stream");
    // STREAM's counting: copy moves 2 arrays, triad 3 (write-allocate not counted).
    g.throughput(Throughput::Bytes((2 * n * 8) as u64));
    g.bench_function("copy_1t", |bch| {
        bch.iter(|| {
            b.copy_from_slice(&a);
            black_box(&b);
        })
    });
    g.throughput(Throughput::Bytes((3 * n * 8) as u64));
    g.bench_function("triad_1t", |bch| {
        bch.iter(|| {
            for ((x, y), z) in b.iter_mut().zip(&a).zip(&cc) {
                *x = y + s * z;
            }
            black_box(&b);
        })
    });
    // The same on the rayon pool, when it has more than one thread.
    let p = pool();
    let t = p.current_num_threads();
    if t > 1 {
        g.throughput(Throughput::Bytes((2 * n * 8) as u64));
        g.bench_function(format!("copy_{t}t"), |bch| {
            bch.iter(|| {
                p.install(|| {
                    b.par_chunks_mut(1 << 16)
                        .zip(a.par_chunks(1 << 16))
                        .for_each(|(x, y)| x.copy_from_slice(y))
                });
                black_box(&b);
            })
        });
        g.throughput(Throughput::Bytes((3 * n * 8) as u64));
        g.bench_function(format!("triad_{t}t"), |bch| {
            bch.iter(|| {
                p.install(|| {
                    b.par_chunks_mut(1 << 16)
                        .zip(a.par_chunks(1 << 16))
                        .zip(cc.par_chunks(1 << 16))
                        .for_each(|((x, y), z)| {
                            for ((x, y), z) in x.iter_mut().zip(y).zip(z) {
                                *x = y + s * z;
                            }
                        })
                });
                black_box(&b);
            })
        });
    }
    g.finish();
}

fn config() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4))
}

criterion_group! {
    name = kernels;
    config = config();
    targets = particle_kernels, pressure, packing, stream
}
criterion_main!(kernels);
