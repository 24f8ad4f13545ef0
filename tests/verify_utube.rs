//! The U-tube experiment and the angle of repose (issue 5; method.md §6,
//! ../shared/reference/targets.md "Angle of repose, U-tube"), on the CI-sized
//! cases cases/ci_utube_sand.toml and cases/ci_pile_sand.toml:
//!
//! * guarantees (method.md §4–5): no parcel is ever inside a wall (checked
//!   after every step), none is lost, and the solids mass balances to
//!   round-off;
//! * U-tube: the deposit comes to rest — the parcels' kinetic energy at the
//!   end is below `REST_FRACTION` of its peak and the sand level in the long
//!   arm moved less than one cell over the last `STILL_WINDOW` — and it fills
//!   the bend only partly: the levels in the two arms differ by more than
//!   `LEVEL_CELLS` cells (a liquid levels out like a manometer: difference
//!   0); with friction off, the control, the same measurement is reported;
//! * pile: the angle of repose on the free surface (the θp = ½ θcp contour,
//!   a line fitted over the middle half of each slope) is in 25°–40° (dry
//!   sand 30–35°, targets.md) when the heap has formed, and measured again at
//!   least five formation times later it has changed by less than 2°.
//!
//! The angle of repose is a KNOWN FAILURE at this commit (its `ignore`
//! reason gives the measured numbers, docs/validation/utube.md the
//! pictures); the CI tests check what holds: the guarantees, the sand
//! reaching the bend and the plate, the deposit coming to rest and filling
//! the bend only partly, the frictionless controls levelling out and
//! slumping.
//! Each friction-on case runs once for all the tests that read it;
//! CPFD_VERIFY_OUT=DIR keeps the outputs (scripts/plot_utube.py, plot_pile.py).

mod common;

use std::path::Path;

use cpfd::solver::Simulation;

/// Kinetic energy at rest, as a fraction of its peak (the rms speed a
/// factor 30 below the peak's).
const REST_FRACTION: f64 = 1e-3;
/// The window over which a deposit at rest may not fall [s].
const STILL_WINDOW: f64 = 0.2;
/// A level difference this many cells is clearly resolved.
const LEVEL_CELLS: f64 = 4.0;

struct Run {
    summary: cpfd::driver::Summary,
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
    /// (time, free surface: (x, z) of each x column, see [`surface`]) at
    /// every `every` seconds and at the end.
    surfaces: Vec<(f64, Surface)>,
    h: f64,
}

type Surface = Vec<(f64, Option<f64>)>;

impl Run {
    fn col(&self, name: &str) -> usize {
        common::monitor_column(&self.header, name)
    }
    fn series(&self, name: &str) -> Vec<f64> {
        let c = self.col(name);
        self.rows.iter().map(|r| r[c]).collect()
    }
}

#[derive(Debug, Clone, Copy)]
struct Angle {
    left: f64,
    right: f64,
    apex_z: f64,
}

impl Angle {
    fn mean(&self) -> f64 {
        0.5 * (self.left + self.right)
    }
}

/// Height of the free surface over each x column: the highest z (below
/// `z_max`) where the y-averaged θp crosses `level` from below, linear
/// between cell centres; None where the column holds no such cell.
fn surface(sim: &Simulation, level: f64, z_max: f64) -> Surface {
    let g = &sim.grid;
    let zc = |k: usize| g.origin[2] + (k as f64 + 0.5) * g.h[2];
    (0..g.n[0])
        .map(|i| {
            let th = |k: usize| {
                (0..g.n[1])
                    .map(|j| sim.theta_p[g.cell(i, j, k)])
                    .sum::<f64>()
                    / g.n[1] as f64
            };
            let x = g.origin[0] + (i as f64 + 0.5) * g.h[0];
            let top = (0..g.n[2]).rev().find(|&k| zc(k) < z_max);
            let z = top.and_then(|top| {
                (0..=top).rev().find(|&k| th(k) >= level).map(|k| {
                    if k == top {
                        zc(k)
                    } else {
                        let (a, b) = (th(k), th(k + 1));
                        zc(k) + g.h[2] * (a - level) / (a - b)
                    }
                })
            });
            (x, z)
        })
        .collect()
}

/// Least-squares slope of y(x).
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let num: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let den: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    num / den
}

/// The angle of repose of a heap on the plate `x0 .. x1` whose top is
/// `plate_top`: the surface (θp = ½ θcp) is fitted by a line over the middle
/// half of each slope, between the apex (the highest column) and the plate
/// edge, away from apex and toe. None if a side has fewer than 3 columns
/// or no heap stands a cell above the plate.
fn repose_angle(surface: &Surface, [x0, x1, plate_top]: [f64; 3], h: f64) -> Option<Angle> {
    let s: Vec<(f64, f64)> = surface
        .iter()
        .filter(|(x, _)| *x > x0 && *x < x1)
        .map(|(x, z)| (*x, z.unwrap_or(plate_top)))
        .collect();
    let &(xa, za) = s.iter().max_by(|a, b| a.1.total_cmp(&b.1))?;
    if za < plate_top + h {
        return None;
    }
    let side = |edge: f64| -> Option<f64> {
        let (lo, hi) = (xa + 0.25 * (edge - xa), xa + 0.75 * (edge - xa));
        let (lo, hi) = (lo.min(hi), lo.max(hi));
        let (x, z): (Vec<f64>, Vec<f64>) = s
            .iter()
            .filter(|(x, _)| *x >= lo && *x <= hi)
            .copied()
            .unzip();
        (x.len() >= 3).then(|| slope(&x, &z).abs().atan().to_degrees())
    };
    Some(Angle {
        left: side(x0)?,
        right: side(x1)?,
        apex_z: za,
    })
}

/// Runs a case (friction on or off), checking after every step that no
/// parcel is inside a wall, and recording the free surface (θp = ½ θcp,
/// below `z_max`) every `every` s and at the end.
fn run_case(case: &str, friction: bool, z_max: f64, every: f64) -> Run {
    std::env::set_var("HDF5_USE_FILE_LOCKING", "FALSE");
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("cases")
        .join(case);
    let (mut scene, text) = cpfd::case::load_case(&path).unwrap_or_else(|e| panic!("{e}"));
    assert!(scene.friction.is_some(), "{case} has no [friction] section");
    if !friction {
        scene.friction = None;
    }
    let theta_cp = scene.stress.as_ref().expect("[stress]").theta_cp;
    let tag = format!("{}_{}", case.trim_end_matches(".toml"), friction);
    // CPFD_VERIFY_OUT=DIR keeps the output in DIR/<case>_<friction> (for
    // scripts/plot_utube.py and plot_pile.py).
    let keep = std::env::var_os("CPFD_VERIFY_OUT").map(std::path::PathBuf::from);
    let out = match &keep {
        Some(d) => d.join(&tag),
        None => {
            std::env::temp_dir().join(format!("cpfd_verify_utube_{tag}_{}", std::process::id()))
        }
    };
    let _ = std::fs::remove_dir_all(&out);
    let mut bad: Vec<String> = Vec::new();
    let mut steps = 0u64;
    let mut surfaces = Vec::new();
    let t_end = scene.time.end;
    let mut next = 0.0;
    let mut check = |sim: &Simulation| {
        steps += 1;
        if bad.len() < 5 {
            bad.extend(common::parcel_in_wall(sim));
        }
        if sim.time >= next - 1e-9 || sim.time >= t_end - 1e-9 {
            surfaces.push((sim.time, surface(sim, 0.5 * theta_cp, z_max)));
            next += every;
        }
    };
    let opts = cpfd::driver::RunOptions::default();
    let summary =
        cpfd::driver::run(&scene, &text, &out, &opts, &mut check).unwrap_or_else(|e| panic!("{e}"));
    assert!(bad.is_empty(), "{bad:?}");
    assert!(steps > 100, "{steps}");
    common::assert_no_loss_and_mass_balanced(&summary);
    let (header, rows) = common::read_monitors(&out);
    if keep.is_none() {
        let _ = std::fs::remove_dir_all(&out);
    }
    assert!(
        rows.iter().flatten().all(|v| !v.is_infinite()),
        "infinite monitor value"
    );
    Run {
        summary,
        header,
        rows,
        surfaces,
        h: scene.grid.size[2] / scene.grid.cells[2] as f64,
    }
}

/// The CI U-tube with friction, run once for the tests that read it.
fn utube_run() -> &'static Run {
    static RUN: std::sync::OnceLock<Run> = std::sync::OnceLock::new();
    RUN.get_or_init(|| run_case("ci_utube_sand.toml", true, UTUBE_TOP, 0.05))
}

/// The CI pile with friction, run once for the tests that read it.
fn pile_run() -> &'static Run {
    static RUN: std::sync::OnceLock<Run> = std::sync::OnceLock::new();
    RUN.get_or_init(|| run_case("ci_pile_sand.toml", true, BIN_FLOOR, 0.1))
}

/// The tube floor of both U-tube cases [m] (the bend's bottom).
const TUBE_FLOOR: f64 = 0.005;

/// What a U-tube run ended with.
#[derive(Debug)]
struct Deposit {
    ke_peak: f64,
    ke_end: f64,
    rms_end: f64,
    /// Sand levels over the long and the short arm at the end [m]: the mean
    /// height of the θp = ½ θcp contour over the arm's columns (the tube floor
    /// where a column holds no sand).
    level_long: f64,
    level_short: f64,
    /// How far the long arm's level fell over the last STILL_WINDOW [m].
    fall_last: f64,
}

/// The U-tube cases' domain top [m] (the free surface is looked for below).
const UTUBE_TOP: f64 = 0.16;
/// The arms' x ranges in both U-tube cases [m].
const LONG_ARM: [f64; 2] = [0.005, 0.025];
const SHORT_ARM: [f64; 2] = [0.105, 0.125];

/// The level of the sand over the columns `x0 .. x1` of a surface: the mean
/// height of the θp = ½ θcp contour (the tube floor where there is none).
fn level(s: &Surface, [x0, x1]: [f64; 2]) -> f64 {
    let z: Vec<f64> = s
        .iter()
        .filter(|(x, _)| *x > x0 && *x < x1)
        .map(|(_, z)| z.unwrap_or(TUBE_FLOOR))
        .collect();
    z.iter().sum::<f64>() / z.len() as f64
}

fn deposit(r: &Run) -> Deposit {
    let t = r.series("time");
    let ke = r.series("ke");
    let rms = r.series("ke_rms_speed");
    let n = t.len();
    let t_end = t[n - 1];
    let (_, last) = r.surfaces.last().unwrap();
    let before = r
        .surfaces
        .iter()
        .filter(|(ts, _)| *ts >= t_end - STILL_WINDOW - 1e-9)
        .map(|(_, sf)| level(sf, LONG_ARM))
        .fold(f64::NEG_INFINITY, f64::max);
    let d = Deposit {
        ke_peak: ke.iter().copied().fold(0.0, f64::max),
        ke_end: ke[n - 1],
        rms_end: rms[n - 1],
        level_long: level(last, LONG_ARM),
        level_short: level(last, SHORT_ARM),
        fall_last: before - level(last, LONG_ARM),
    };
    let profile: Vec<String> = last
        .iter()
        .map(|(x, z)| {
            format!(
                "{:.1}:{}",
                x * 100.0,
                z.map_or("-".into(), |z| format!("{:.2}", z * 100.0))
            )
        })
        .collect();
    eprintln!("final surface (x cm: z cm): {}", profile.join(" "));
    eprintln!(
        "U-tube at {t_end:.3} s: KE peak {:.4e} J, end {:.4e} J ({:.2e} of peak, rms speed {:.2e} m/s); levels long arm {:.4} m, short arm {:.4} m (difference {:.4} m); long-arm level fell {:.2e} m over the last {STILL_WINDOW} s; wall {:.0} s",
        d.ke_peak,
        d.ke_end,
        d.ke_end / d.ke_peak,
        d.rms_end,
        d.level_long,
        d.level_short,
        d.level_long - d.level_short,
        d.fall_last,
        r.summary.wall_time
    );
    let (tl, ll) = (r.series("time"), r.series("long_arm_low"));
    for (a, b) in tl.iter().zip(&ll).step_by(10) {
        eprintln!("  t {a:.3} s: front (1 % quantile) in the long arm at z = {b:.4} m");
    }
    d
}

/// Reference: method.md §4–5 (walls, mass); the shim holds every grain
/// until it is pulled (0.1 s), after which the sand reaches the bend.
#[test]
fn ci_utube_sand_falls_into_the_bend_and_no_parcel_enters_a_wall() {
    let r = utube_run();
    let (t, bend) = (r.series("time"), r.series("m_bend"));
    let before = t
        .iter()
        .zip(&bend)
        .filter(|(t, _)| **t < 0.1 - 1e-9)
        .map(|(_, m)| *m)
        .fold(0.0, f64::max);
    assert_eq!(before, 0.0, "sand passed the shim before it was pulled");
    let d = deposit(r);
    assert!(
        *bend.last().unwrap() > 0.0,
        "no sand reached the bend: {d:?}"
    );
    assert!(d.ke_peak.is_finite() && d.ke_end.is_finite());
}

/// Reference: method.md §6 and the issue (the final deposit is static:
/// kinetic energy below REST_FRACTION of its peak, no longer falling).
#[test]
fn ci_utube_deposit_comes_to_rest() {
    let r = utube_run();
    let d = deposit(r);
    assert!(
        d.ke_end < REST_FRACTION * d.ke_peak,
        "kinetic energy {:e} J at the end, {:e} of its peak",
        d.ke_end,
        d.ke_end / d.ke_peak
    );
    assert!(d.fall_last < r.h, "the level still fell {} m", d.fall_last);
}

/// Reference: method.md §6 and targets.md (the deposit fills the bend only
/// partly; a liquid would level out, difference 0).
#[test]
fn ci_utube_levels_differ_between_the_arms() {
    let r = utube_run();
    let d = deposit(r);
    assert!(
        d.level_long - d.level_short > LEVEL_CELLS * r.h,
        "levels {} m and {} m",
        d.level_long,
        d.level_short
    );
}

/// Reference: the control of method.md §6 — without friction the sand
/// levels out like a liquid in a manometer (difference below one cell).
#[test]
fn ci_utube_without_friction_levels_out() {
    let r = run_case("ci_utube_sand.toml", false, UTUBE_TOP, 0.05);
    let d = deposit(&r);
    assert!(
        (d.level_long - d.level_short).abs() < r.h,
        "levels {} m and {} m",
        d.level_long,
        d.level_short
    );
}

/// The plate of both pile cases: x0, x1 and its top [m].
const PLATE: [f64; 3] = [0.02, 0.08, 0.01];
/// The bin's floor in both pile cases, below which the heap is looked for [m].
const BIN_FLOOR: f64 = 0.05;
/// The pile cases' gate time [s].
const GATE: f64 = 0.1;

/// The formation time of the heap: from the gate's opening until the kinetic
/// energy of the sand over the plate has fallen below REST_FRACTION of its
/// peak for good; and the angle records at its end and at the run's end.
fn pile_angles(r: &Run) -> (f64, Option<Angle>, f64, Option<Angle>) {
    let (t, ke) = (r.series("time"), r.series("ke_plate"));
    let peak = ke.iter().copied().fold(0.0, f64::max);
    let last_moving = (0..t.len())
        .rev()
        .find(|&i| ke[i] >= REST_FRACTION * peak)
        .expect("the sand never moved");
    assert!(
        last_moving + 1 < t.len(),
        "the heap never came to rest: kinetic energy {:e} J at the end, {:e} of its peak",
        ke[t.len() - 1],
        ke[t.len() - 1] / peak
    );
    let t_formed = t[last_moving + 1];
    let angle = |(ta, sf): &(f64, Surface)| (*ta, repose_angle(sf, PLATE, r.h));
    let (t1, a1) = r
        .surfaces
        .iter()
        .find(|(ta, _)| *ta >= t_formed - 1e-9)
        .map(angle)
        .expect("no surface recorded after the heap formed");
    let (t2, a2) = angle(r.surfaces.last().unwrap());
    for rec in r.surfaces.iter().step_by(5) {
        let (ta, a) = angle(rec);
        eprintln!("  t {ta:.2} s: {a:?}");
    }
    let apex = |a: Option<Angle>| a.map_or(f64::NAN, |a| a.apex_z);
    eprintln!(
        "pile: heap top z = {:.4} m when formed, {:.4} m at the end",
        apex(a1),
        apex(a2)
    );
    eprintln!(
        "pile: formed {:.2} s after the gate opened (KE below {REST_FRACTION} of its peak {peak:.3e} J); angle at {t1:.2} s {a1:?}, at {t2:.2} s {a2:?} ({:.1} formation times after the opening); wall {:.0} s",
        t_formed - GATE,
        (t2 - GATE) / (t_formed - GATE),
        r.summary.wall_time
    );
    (t_formed - GATE, a1, t2 - GATE, a2)
}

/// Reference: method.md §4–5 (walls, mass); sand leaves the bin and builds
/// a heap on the plate.
#[test]
fn ci_pile_forms_and_no_parcel_enters_a_wall() {
    let r = pile_run();
    let on = r.series("on_plate");
    assert!(*on.last().unwrap() > 0.0, "no sand on the plate");
    assert!(
        r.summary.balance.mass_exited > 0.0,
        "no sand fell off the plate"
    );
    let _ = pile_angles(r);
}

/// Reference: method.md §2 (friction is what gives a pile its angle of
/// repose): without it the heap slumps below the 25° of the range.
#[test]
fn ci_pile_without_friction_slumps() {
    let r = run_case("ci_pile_sand.toml", false, BIN_FLOOR, 0.1);
    let most = r.series("on_plate").into_iter().fold(0.0, f64::max);
    assert!(most > 0.0, "no sand reached the plate");
    let (_, _, _, end) = pile_angles(&r);
    if let Some(a) = end {
        assert!(a.mean() < 25.0, "the frictionless heap stands at {a:?}");
    }
}

/// Reference: targets.md "Angle of repose" (dry sand 30–35°; accepted
/// 25°–40°), held for at least five formation times within 2°. Measured
/// 2026-12-25 with the one-sided stress force as the default: the heap
/// forms 1.48 s after the gate opens at 28.5° / 27.8° (left / right) and
/// stands at 30.0° / 28.0° at 9 s (6.0 formation times). With the
/// two-sided force (306ae57) it formed at 17.8° / 21.8° and crept to
/// 28.0° / 25.0° by 6 s.
#[test]
fn ci_pile_angle_of_repose_is_25_to_40_degrees_and_holds() {
    let r = pile_run();
    let (tf, a1, t2, a2) = pile_angles(r);
    assert!(
        t2 >= 5.0 * tf,
        "the run ends {t2} s after the opening, < 5 × {tf} s"
    );
    let (a1, a2) = (
        a1.expect("no heap when formed"),
        a2.expect("no heap at the end"),
    );
    for a in [a1, a2] {
        for side in [a.left, a.right] {
            assert!((25.0..=40.0).contains(&side), "angle {side}° ({a:?})");
        }
    }
    assert!(
        (a2.mean() - a1.mean()).abs() < 2.0,
        "angle {} ° when formed, {} ° at the end",
        a1.mean(),
        a2.mean()
    );
}
