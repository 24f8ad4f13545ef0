//! The accuracy presets of `docs/accuracy-vs-cost.md` ("quick look",
//! "engineering", "converged"), measured by `scripts/study.sh` on the
//! bimodal settling case, and which of them a simulation is closest to
//! (`cpfd check`).
//!
//! A simulation's resolution is described by numbers that carry over
//! between cases: the cells along the domain's longest axis (grid spacing
//! against the domain scale), the parcels per occupied cell (the
//! statistical resolution) and `time.max_dt` against the stable step the
//! solver would choose itself at the start (1 when `max_dt` does not hold
//! the step below the solver's limits). Closeness is measured in octaves:
//! the distance is the root sum of squares of log₂ of the ratios of cells
//! and of parcels per cell. The Δt fraction is reported but not matched: all
//! three presets take the solver's own step, because the study's Δt ladder
//! (the stable step, and `max_dt` at 1/2 and 1/8 of it) changed neither
//! interface speed by more than 0.01 % — a smaller Δt costs without
//! gaining — and at the start, with the fluid at rest, the stable step is
//! the viscous limit, not the CFL limit that holds once the parcels move.

use crate::solver::Simulation;

/// One preset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    pub name: &'static str,
    /// Cells along the domain's longest axis.
    pub cells_longest: f64,
    /// Parcels per cell holding parcels.
    pub parcels_per_cell: f64,
    /// `time.max_dt` over the solver's own stable step (at most 1;
    /// reported, not matched).
    pub dt_fraction: f64,
}

/// The presets, coarsest first: the study's ladder points of the same names
/// (20 / 40 / 80 cells up the 10 cm column; 8 + 4, 64 + 27, 125 + 64 parcels
/// per cell; the solver's own Δt).
pub const PRESETS: [Preset; 3] = [
    Preset {
        name: "quick look",
        cells_longest: 20.0,
        parcels_per_cell: 12.0,
        dt_fraction: 1.0,
    },
    Preset {
        name: "engineering",
        cells_longest: 40.0,
        parcels_per_cell: 91.0,
        dt_fraction: 1.0,
    },
    Preset {
        name: "converged",
        cells_longest: 80.0,
        parcels_per_cell: 189.0,
        dt_fraction: 1.0,
    },
];

/// A simulation's resolution in the presets' terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resolution {
    pub cells_longest: f64,
    /// 0 without parcels.
    pub parcels_per_cell: f64,
    pub dt_fraction: f64,
    /// The step the solver would choose itself at the start [s] (infinite
    /// when nothing bounds it).
    pub stable_dt: f64,
}

impl Resolution {
    /// The resolution of `sim` at its current state (its parcels, θp and
    /// the step it would take).
    pub fn of(sim: &mut Simulation) -> Self {
        let g = &sim.grid;
        let longest = (0..3)
            .max_by(|&a, &b| {
                let (la, lb) = (g.n[a] as f64 * g.h[a], g.n[b] as f64 * g.h[b]);
                la.total_cmp(&lb)
            })
            .unwrap_or(0);
        let cells_longest = g.n[longest] as f64;
        let occupied = sim.theta_p.iter().filter(|&&t| t > 0.0).count();
        let parcels_per_cell = if occupied > 0 {
            sim.parcels.len() as f64 / occupied as f64
        } else {
            0.0
        };
        // The step the solver would choose without `max_dt` and end time.
        let (time, dt, limit) = (sim.scene.time, sim.dt, sim.dt_limit);
        sim.scene.time.max_dt = f64::INFINITY;
        sim.scene.time.end = f64::INFINITY;
        sim.choose_dt();
        let stable = sim.dt;
        sim.scene.time = time;
        (sim.dt, sim.dt_limit) = (dt, limit);
        let dt_fraction = if stable.is_finite() && stable > 0.0 {
            (time.max_dt / stable).min(1.0)
        } else {
            1.0
        };
        Resolution {
            cells_longest,
            parcels_per_cell,
            dt_fraction,
            stable_dt: stable,
        }
    }

    /// Distance in octaves to `p` in cells and parcels per cell (a missing
    /// parcel count counts as equal).
    pub fn distance(&self, p: &Preset) -> f64 {
        let l = |a: f64, b: f64| {
            if a > 0.0 && b > 0.0 {
                (a / b).log2()
            } else {
                0.0
            }
        };
        let d = [
            l(self.cells_longest, p.cells_longest),
            l(self.parcels_per_cell, p.parcels_per_cell),
        ];
        (d[0] * d[0] + d[1] * d[1]).sqrt()
    }

    /// The closest preset and its distance.
    pub fn closest(&self) -> (&'static Preset, f64) {
        PRESETS
            .iter()
            .map(|p| (p, self.distance(p)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("presets exist")
    }
}

/// The hopper study's time-step ladder (docs/accuracy-vs-cost.md, *The
/// hopper*: `ci_hopper_sand.toml` at 2.5 mm and 8 parcels per cell, one
/// knob at a time): `max_dt` [s] and the discharge rate's deviation from
/// Beverloo's with the conical correction [%].
pub const HOPPER_DT_LADDER: [(f64, f64); 3] = [(0.5e-3, 9.0), (0.25e-3, -31.0), (0.125e-3, -39.7)];

/// The line `cpfd check` adds for a scene with friction on a particle
/// stress (a hopper, a heap, a feeder): the presets are the settling
/// study's, in the hopper study a discharge rate is not converged in Δt at
/// the steps such cases take, and it depends on the fill height. `max_dt`
/// [s] is the case's (infinite when unset), `stable` the step the solver
/// would choose itself at the start.
pub fn frictional_flow_advice(sim: &Simulation, stable: f64) -> Option<String> {
    if sim.scene.friction.is_none() || sim.scene.stress.is_none() {
        return None;
    }
    let ms = |s: f64| format!("{} ms", (s * 1e3 * 1e4).round() / 1e4);
    let ladder: Vec<String> = HOPPER_DT_LADDER
        .iter()
        .map(|&(dt, e)| format!("{e:+.0} % at {}", ms(dt)))
        .collect();
    let max_dt = sim.scene.time.max_dt;
    let this = if max_dt.is_finite() {
        format!("this case's max_dt is {}", ms(max_dt))
    } else {
        format!(
            "this case sets no max_dt (the solver's own step, {} at the start)",
            ms(stable)
        )
    };
    Some(format!(
        "dense frictional flow (friction on a particle stress): the presets above are the settling study's; in the hopper study a discharge rate is not converged in the time step (off Beverloo's by {}; docs/accuracy-vs-cost.md, \"The hopper\"); {this}: where a discharge rate matters, run it at two steps (this one and a quarter of it, say) and report both; the rate also grows with the fill height, as a liquid's does, where a granular one does not (docs/validation/hopper.md, \"The fill height and the full-size case\"): do not read a rate off one fill height",
        ladder.join(", "),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference: the hopper time-step table of docs/accuracy-vs-cost.md
    /// (written by scripts/study.py): the ladder `cpfd check` quotes is the
    /// one the doc reports, row for row.
    #[test]
    fn hopper_ladder_matches_the_study_doc() {
        let doc = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/accuracy-vs-cost.md"),
        )
        .expect("docs/accuracy-vs-cost.md");
        let hopper = &doc[doc.find("## The hopper").expect("hopper section")..];
        let table = &hopper[hopper.find("### Time step").expect("time-step ladder")..];
        let rows: Vec<(f64, f64)> = table
            .lines()
            .skip_while(|l| !l.starts_with("|---"))
            .skip(1)
            .take_while(|l| l.starts_with('|'))
            .map(|l| {
                let c: Vec<&str> = l.split('|').map(str::trim).collect();
                let dt: f64 = c[3].split(' ').next().unwrap().parse().unwrap();
                let e: f64 = c[6].trim_end_matches(" %").parse().unwrap();
                (dt * 1e-3, e)
            })
            .collect();
        assert_eq!(rows.len(), HOPPER_DT_LADDER.len(), "{rows:?}");
        for (r, l) in rows.iter().zip(HOPPER_DT_LADDER.iter()) {
            assert!(
                (r.0 - l.0).abs() < 1e-12 && (r.1 - l.1).abs() < 0.05,
                "{r:?} vs {l:?}"
            );
        }
    }

    #[test]
    fn each_preset_is_closest_to_itself_and_the_ends_to_the_end_presets() {
        for p in &PRESETS {
            let r = Resolution {
                cells_longest: p.cells_longest,
                parcels_per_cell: p.parcels_per_cell,
                dt_fraction: p.dt_fraction,
                stable_dt: 1.0,
            };
            assert_eq!(r.closest().0.name, p.name);
            assert_eq!(r.closest().1, 0.0);
        }
        // Far beyond the ends: the end presets.
        let coarse = Resolution {
            cells_longest: 5.0,
            parcels_per_cell: 2.0,
            dt_fraction: 1.0,
            stable_dt: 1.0,
        };
        assert_eq!(coarse.closest().0.name, "quick look");
        let fine = Resolution {
            cells_longest: 400.0,
            parcels_per_cell: 1000.0,
            dt_fraction: 0.1,
            stable_dt: 1.0,
        };
        assert_eq!(fine.closest().0.name, "converged");
        // The distance is in octaves: twice the cells is one.
        let r = Resolution {
            cells_longest: 2.0 * PRESETS[1].cells_longest,
            ..coarse
        };
        let p = Preset {
            parcels_per_cell: 2.0,
            ..PRESETS[1]
        };
        assert!((r.distance(&p) - 1.0).abs() < 1e-12);
    }
}
