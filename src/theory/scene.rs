//! The theory of a settling *case*: the finite-volume Kynch column
//! ([`super::column::Column`]) for a scene's own liquid, species, size
//! distributions, initial concentrations, hindrance law and close pack, so
//! that a run and its theory are built from the same case file.

use super::column::Column;
use super::kynch::discretize;
use super::mlb::{Drag, Law, Model};
use crate::scene::{Region, Scene};

/// Sub-classes per species and cells of the theory column used by the tests
/// and reports: speeds converge to < 0.1 % at K = 16 and change by < 0.5 %
/// from 300 to 1200 cells (docs/validation/sedimentation-theory.md); K = 8
/// and 400 cells are within 0.2 % of that and fast.
pub const SUB_CLASSES: usize = 8;
pub const CELLS: usize = 400;

/// The theory column of a batch-settling scene: every fill must be a box
/// from the floor of the domain to one common height (a suspension initially
/// uniform), the scene must have a fluid and a stress (θcp). The column's
/// heights are measured from the floor of the domain.
pub fn column_for_scene(scene: &Scene, sub_classes: usize, cells: usize) -> Result<Column, String> {
    let fluid = scene
        .fluid
        .as_ref()
        .ok_or("the settling theory needs a [fluid] section")?;
    let stress = scene
        .stress
        .ok_or("the settling theory needs a [stress] section (θcp of the sediment)")?;
    let floor = scene.grid.origin[2];
    let mut height: Option<f64> = None;
    let mut components = Vec::new();
    for f in &scene.fills {
        let Region::Box { min, max } = f.region;
        let top = max[2].min(floor + scene.grid.size[2]);
        if min[2] > floor + 1e-12 {
            return Err("every fill must start at the floor of the domain".into());
        }
        match height {
            None => height = Some(top - floor),
            Some(h) if (h - (top - floor)).abs() > 1e-9 => {
                return Err("every fill must reach the same height".into())
            }
            _ => {}
        }
        let sp = &scene.species[f.species];
        components.extend(discretize(
            &sp.size,
            sp.density,
            f.volume_fraction,
            f.species,
            sub_classes,
        ));
    }
    let height = height.ok_or("the scene has no fill")?;
    let g = scene.gravity.iter().map(|v| v * v).sum::<f64>().sqrt();
    let model = Model {
        liquid_density: fluid.density,
        viscosity: fluid.viscosity,
        gravity: g,
        law: Law::Solver(scene.drag.hindrance),
        drag: Drag::SchillerNaumann,
    };
    Ok(Column::new(
        &model,
        &components,
        height,
        stress.theta_cp,
        cells,
    ))
}

/// Fitted fall speeds of a run's fronts and of the theory's, measured alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontComparison {
    pub run_upper: super::interfaces::SpeedFit,
    pub theory_upper: super::interfaces::SpeedFit,
    pub run_lower: Option<super::interfaces::SpeedFit>,
    pub theory_lower: Option<super::interfaces::SpeedFit>,
}

/// The scene's `interfaces` monitor: which species it follows, at how many
/// heights, and their plateau (fill) concentrations — what every source of
/// fronts (the solver's monitor, another code's profiles, the theory) needs
/// to apply the same rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InterfacesMonitor {
    pub small: usize,
    pub large: Option<usize>,
    pub points: usize,
    pub plateau_small: f64,
    pub plateau_large: f64,
}

impl InterfacesMonitor {
    /// The first `interfaces` monitor of `scene`.
    pub fn of(scene: &Scene) -> Result<Self, String> {
        use crate::scene::MonitorKind;
        scene
            .monitors
            .iter()
            .find_map(|m| match m.kind {
                MonitorKind::Interfaces {
                    small,
                    large,
                    points,
                    plateau_small,
                    plateau_large,
                    ..
                } => Some(InterfacesMonitor {
                    small,
                    large,
                    points,
                    plateau_small,
                    plateau_large,
                }),
                _ => None,
            })
            .ok_or_else(|| "the case has no `interfaces` monitor".to_string())
    }

    /// The monitor's sample heights over the domain (as the solver places them).
    pub fn heights(&self, scene: &Scene) -> Vec<f64> {
        let g = &scene.grid;
        super::interfaces::line_heights(g.origin[2], g.origin[2] + g.size[2], self.points)
    }
}

/// Compares a run's interface heights (as the scene's `interfaces` monitor
/// wrote them at `times`, or as the same rule finds them in another code's
/// profiles; `NaN` where not found) with the theory of the same scene, on
/// the monitor's heights, with the monitor's rule, fitted over 10–70 % of
/// the drop from the fill height to the final sediment height.
pub fn compare_fronts(
    scene: &Scene,
    times: &[f64],
    upper: &[f64],
    lower: Option<&[f64]>,
) -> Result<FrontComparison, String> {
    use super::interfaces::{fit_speed, track_front, Rule, Window};
    let mon = InterfacesMonitor::of(scene)?;
    let InterfacesMonitor {
        small,
        large,
        plateau_small: p_small,
        plateau_large: p_large,
        ..
    } = mon;
    let theta_cp = scene.stress.ok_or("no [stress]")?.theta_cp;
    let mut col = column_for_scene(scene, SUB_CLASSES, CELLS)?;
    let g = &scene.grid;
    let z = mon.heights(scene);
    let mut prof_small = Vec::with_capacity(times.len());
    let mut prof_large = Vec::with_capacity(times.len());
    for &t in times {
        col.advance_to(t);
        prof_small.push(col.species_profile(&z, Some(small)));
        if let Some(l) = large {
            prof_large.push(col.species_profile(&z, Some(l)));
        }
    }
    let h0 = col_height(scene);
    let window = Window::Drop {
        from: 0.1,
        to: 0.7,
        bottom: (p_small + p_large) * h0 / theta_cp + g.origin[2],
    };
    let finite = |t: &[f64], z: &[f64]| -> (Vec<f64>, Vec<f64>) {
        t.iter()
            .zip(z)
            .filter(|(_, z)| z.is_finite())
            .map(|(t, z)| (*t, *z))
            .unzip()
    };
    let fit = |t: &[f64], z: &[f64], what: &str| {
        let (t, z) = finite(t, z);
        fit_speed(&t, &z, window).ok_or(format!("no fit of the {what}"))
    };
    let mut it = prof_small.iter();
    let (tu, zu) = track_front(
        times,
        &z,
        |_| it.next().unwrap().clone(),
        &Rule::given(p_small),
    );
    let theory_upper = fit(&tu, &zu, "theory's upper front")?;
    let run_upper = fit(times, upper, "run's upper front")?;
    let (run_lower, theory_lower) = match (large, lower) {
        (Some(_), Some(lower)) => {
            let mut it = prof_large.iter();
            let (tl, zl) = track_front(
                times,
                &z,
                |_| it.next().unwrap().clone(),
                &Rule::given(p_large),
            );
            (
                Some(fit(times, lower, "run's lower front")?),
                Some(fit(&tl, &zl, "theory's lower front")?),
            )
        }
        _ => (None, None),
    };
    Ok(FrontComparison {
        run_upper,
        theory_upper,
        run_lower,
        theory_lower,
    })
}

/// Height of the initial suspension above the floor [m] (the fills' top).
fn col_height(scene: &Scene) -> f64 {
    let floor = scene.grid.origin[2];
    scene
        .fills
        .iter()
        .map(|f| {
            let Region::Box { max, .. } = f.region;
            max[2].min(floor + scene.grid.size[2]) - floor
        })
        .fold(0.0, f64::max)
}
