//! The same run on rayon pools of 1 and 2 threads gives the same bits
//! (issue 8: every optimisation keeps this). Deposits run in a fixed number
//! of chunks summed in order, reductions over fixed blocks.

mod common;

use cpfd::solver::Simulation;

/// Every parcel's position, velocity and id, the cell fields and the fluid
/// pressure after `steps` steps of `case` on a pool of `threads` threads.
/// `packed`: the fills at θp 0.58, so that the implicit stress solve works.
fn run(case: &str, steps: usize, threads: usize, packed: bool) -> (Vec<u64>, Vec<u64>) {
    let mut scene = common::case_scene(case);
    if packed {
        for f in scene.fills.iter_mut() {
            f.volume_fraction = 0.58;
        }
    }
    common::pool(threads).install(|| {
        let mut sim = Simulation::new(&scene).unwrap();
        for _ in 0..steps {
            sim.step().unwrap();
        }
        let p = &sim.parcels;
        let mut parcels: Vec<u64> = Vec::new();
        for i in 0..p.len() {
            parcels.push(p.id[i]);
            parcels.extend(p.pos[i].iter().chain(&p.vel[i]).map(|v| v.to_bits()));
        }
        let mut grid: Vec<u64> = sim
            .theta_p
            .iter()
            .chain(&sim.tau)
            .map(|v| v.to_bits())
            .collect();
        if let Some(f) = &sim.fluid {
            grid.extend(f.p.iter().chain(f.u.iter().flatten()).map(|v| v.to_bits()));
        }
        grid.push(sim.dt.to_bits());
        if packed {
            let pk = sim.packing.as_ref().unwrap();
            assert!(pk.last_newton > 0, "the stress solve did not run");
        }
        (parcels, grid)
    })
}

fn same_bits(case: &str, steps: usize, packed: bool) {
    let one = run(case, steps, 1, packed);
    let two = run(case, steps, 2, packed);
    assert!(!one.0.is_empty());
    assert!(
        one.0 == two.0,
        "{case}: parcel state differs between 1 and 2 threads"
    );
    assert!(
        one.1 == two.1,
        "{case}: grid state differs between 1 and 2 threads"
    );
}

/// 2048 parcels placed at random in 4 × 4 × 20 cells: every lattice in 3-D.
#[test]
fn settling_mono_is_bitwise_independent_of_threads() {
    same_bits("settling_mono", 30, false);
}

/// The same column packed at θp 0.58: the Newton–PCG stress solve runs.
#[test]
fn packed_column_is_bitwise_independent_of_threads() {
    same_bits("settling_mono", 10, true);
}

/// Two species, one cell across, the stress solve active.
#[test]
fn davis_is_bitwise_independent_of_threads() {
    same_bits("ci_settling_davis", 30, false);
}
