//! Verification: the parcels realise, in one step, the solids fraction θ̂
//! that the implicit stress solve asks of them.
//!
//! Reference: the solve's own prediction. `solver::packing` solves for the
//! end-of-step fraction θ̂ that the stress field τ(θ̂) produces through the
//! parcels' motion; the parcels then move under that stress and are mapped
//! again. The realised change θ^(n+1) − θ* must be the predicted θ̂ − θ*
//! (regression slope 1), or the solve answers each step's over-packing
//! with a stress whose effect it misjudges. With the scheme before
//! 2026-12-19 (a 7-point operator and forces interpolated linearly
//! between the face gradients) this test measured slopes of 0.280 and
//! 0.252, and the checkerboard mode alone realised 0.06
//! (docs/validation/hopper.md).
//!
//! `[stress] realised_operator = true` passes; the default operator is a
//! known failure (ignored tests, run with `--include-ignored`).
//!
//! The box: periodic 8³ cells of 2.5 mm, no gravity, no fluid, sand of
//! 365 µm at θp 0.58–0.6 with 64 parcels per cell at random positions,
//! plus excess parcels in chosen cells, all at rest (so θ* = θ^n).

mod common;
use common::*;
use cpfd::scene::*;
use cpfd::solver::Simulation;

const H: f64 = 2.5e-3;
const N: usize = 8;

fn box_scene(base: f64, excess: &[[usize; 3]], extra: f64, realised: bool) -> Scene {
    let l = H * N as f64;
    let mut s = base_scene([l; 3], [N; 3], None);
    s.boundaries = [[Boundary::Periodic; 2]; 3];
    s.gravity = [0.0; 3];
    s.species = vec![species("sand", 2760.0, 365e-6)];
    let mut st = hc_stress(10.0, 3.0, 0.64);
    st.realised_operator = realised;
    s.stress = Some(st);
    let fill = |min: Vec3, max: Vec3, theta: f64, ppc: f64| Fill {
        species: 0,
        region: Region::Box { min, max },
        volume_fraction: theta,
        velocity: [0.0; 3],
        placement: Placement::Random,
        parcels: ParcelCount::PerCell(ppc),
        tag: 0,
    };
    s.fills = vec![fill([0.0; 3], [l; 3], base, 64.0)];
    for c in excess {
        let min = c.map(|i| i as f64 * H);
        s.fills.push(fill(min, min.map(|x| x + H), extra, 8.0));
    }
    s.time.max_dt = 5e-4;
    s
}

/// The slope of the realised θ^(n+1) − θ* on the asked θ̂ − θ* over all
/// cells, over the first step, and the largest asked |θ̂ − θ*|.
fn realised_slope(scene: &Scene) -> (f64, f64) {
    let mut sim = Simulation::new(scene).unwrap();
    sim.scene.time.end = 5e-4;
    sim.choose_dt();
    sim.step().unwrap();
    let pk = sim.packing.as_ref().unwrap();
    let asked: Vec<f64> = pk
        .theta
        .iter()
        .zip(&pk.theta_star)
        .map(|(a, b)| a - b)
        .collect();
    let star = pk.theta_star.clone();
    sim.map_to_grid();
    let got: Vec<f64> = sim.theta_p.iter().zip(&star).map(|(a, b)| a - b).collect();
    let sxy: f64 = asked.iter().zip(&got).map(|(a, g)| a * g).sum();
    let sxx: f64 = asked.iter().map(|a| a * a).sum();
    let amax = asked.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    (sxy / sxx, amax)
}

fn isolated_excess(realised: bool) {
    let (slope, asked) = realised_slope(&box_scene(0.6, &[[4, 4, 4]], 0.06, realised));
    eprintln!("isolated excess: asked up to {asked:.4}, realised slope {slope:.3}");
    assert!(asked > 5e-3, "the solve asked for nothing ({asked:e})");
    assert!(
        (slope - 1.0).abs() < 0.15,
        "realised {slope:.3} of the asked correction"
    );
}

fn checkerboard(realised: bool) {
    let cells: Vec<[usize; 3]> = (0..N * N * N)
        .map(|c| [c % N, (c / N) % N, c / (N * N)])
        .filter(|[i, j, k]| (i + j + k) % 2 == 0)
        .collect();
    let (slope, asked) = realised_slope(&box_scene(0.58, &cells, 0.05, realised));
    eprintln!("checkerboard: asked up to {asked:.4}, realised slope {slope:.3}");
    assert!(asked > 5e-3, "the solve asked for nothing ({asked:e})");
    assert!(
        (slope - 1.0).abs() < 0.15,
        "realised {slope:.3} of the asked correction"
    );
}

/// `[stress] realised_operator = true` (measured 1.012 when written).
#[test]
fn realised_operator_an_isolated_excess_is_realised_in_one_step() {
    isolated_excess(true);
}

/// `[stress] realised_operator = true` (measured 1.011 when written).
#[test]
fn realised_operator_the_checkerboard_is_realised_in_one_step() {
    checkerboard(true);
}

#[test]
#[ignore = "KNOWN FAILURE (issue 4, docs/validation/hopper.md): the default 7-point operator with forces interpolated between the faces realises a slope of 0.280 of what its solve asks"]
fn default_operator_an_isolated_excess_is_realised_in_one_step() {
    isolated_excess(false);
}

#[test]
#[ignore = "KNOWN FAILURE (issue 4, docs/validation/hopper.md): the default operator realises a slope of 0.252 (the checkerboard mode alone 0.06)"]
fn default_operator_the_checkerboard_is_realised_in_one_step() {
    checkerboard(false);
}
