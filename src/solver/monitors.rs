//! Monitors: named probes sampled during a run. This module computes the
//! values; writing them is the output layer's job.

use crate::grid::Grid;
use crate::particles::mapping::Lattice;
use crate::particles::Parcels;
use crate::scene::{MonitorKind, Scene, Vec3};
use crate::state::{StateReader, StateResult, StateWriter};
use crate::theory::interfaces;

/// Cross-section average of a cell field at heights `z`: each cell layer's
/// open-volume-weighted mean, interpolated linearly between layer centres
/// (constant beyond the first and last centre).
fn layer_profile(g: &Grid, open: &[f64], field: &[f64], z: &[f64]) -> Vec<f64> {
    let nz = g.n[2];
    let layers: Vec<f64> = (0..nz)
        .map(|k| {
            let (mut s, mut w) = (0.0, 0.0);
            for j in 0..g.n[1] {
                for i in 0..g.n[0] {
                    let c = g.cell(i, j, k);
                    s += open[c] * field[c];
                    w += open[c];
                }
            }
            if w > 0.0 {
                s / w
            } else {
                0.0
            }
        })
        .collect();
    z.iter()
        .map(|&zz| {
            let s = (zz - g.origin[2]) / g.h[2] - 0.5;
            if s <= 0.0 {
                layers[0]
            } else if s >= (nz - 1) as f64 {
                layers[nz - 1]
            } else {
                let k = s.floor() as usize;
                let f = s - k as f64;
                layers[k] * (1.0 - f) + layers[k + 1] * f
            }
        })
        .collect()
}

fn in_box(x: Vec3, min: &Vec3, max: &Vec3) -> bool {
    (0..3).all(|a| x[a] >= min[a] && x[a] <= max[a])
}

/// The coordinates below which the mass fraction `f` of `(x, mass)` lies and
/// above which `f` lies (the lowest and highest `x` for `f` = 0); NaN for
/// none. Sorts `xm` by `x`.
fn mass_quantiles(xm: &mut [(f64, f64)], f: f64) -> (f64, f64) {
    if xm.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    xm.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = xm.iter().map(|e| e.1).sum();
    let first_past = |it: &mut dyn Iterator<Item = &(f64, f64)>| {
        let mut acc = 0.0;
        let mut last = f64::NAN;
        for &(x, m) in it {
            last = x;
            acc += m;
            if acc > f * total {
                break;
            }
        }
        last
    };
    let low = first_past(&mut xm.iter());
    let high = first_past(&mut xm.iter().rev());
    (low, high)
}

/// Running state of the monitors (the cumulative fluxes).
#[derive(Debug, Clone)]
pub struct MonitorState {
    specs: Vec<(String, MonitorKind)>,
    /// Cumulative signed mass through each flux monitor [kg] (0 for others).
    cumulative: Vec<f64>,
    /// Cumulative mass and time at the previous sample, for the rate.
    last_cumulative: Vec<f64>,
    last_time: f64,
}

impl MonitorState {
    pub fn new(scene: &Scene, has_fluid: bool) -> Result<Self, String> {
        for m in &scene.monitors {
            if matches!(m.kind, MonitorKind::Pressure { .. }) && !has_fluid {
                return Err(format!(
                    "monitor `{}`: a pressure monitor needs a [fluid] section",
                    m.name
                ));
            }
        }
        let n = scene.monitors.len();
        Ok(MonitorState {
            specs: scene
                .monitors
                .iter()
                .map(|m| (m.name.clone(), m.kind.clone()))
                .collect(),
            cumulative: vec![0.0; n],
            last_cumulative: vec![0.0; n],
            last_time: 0.0,
        })
    }

    /// Column names and units, after the time column.
    pub fn columns(&self) -> Vec<(String, &'static str)> {
        let mut c = Vec::new();
        for (name, kind) in &self.specs {
            match kind {
                MonitorKind::SolidsMass { .. } => c.push((name.clone(), "kg")),
                MonitorKind::SolidsFlux { .. } => {
                    c.push((name.clone(), "kg"));
                    c.push((format!("{name}_rate"), "kg/s"));
                }
                MonitorKind::Pressure { .. } => c.push((name.clone(), "Pa")),
                MonitorKind::VolumeFractionLine { points, .. } => {
                    for i in 0..*points {
                        c.push((format!("{name}_{i:03}"), "-"));
                    }
                }
                MonitorKind::Interfaces { large, .. } => {
                    c.push((format!("{name}_upper"), "m"));
                    if large.is_some() {
                        c.push((format!("{name}_lower"), "m"));
                    }
                    c.push((format!("{name}_sediment"), "m"));
                }
                MonitorKind::KineticEnergy { .. } => {
                    c.push((name.clone(), "J"));
                    c.push((format!("{name}_rms_speed"), "m/s"));
                }
                MonitorKind::SolidsExtent { .. } => {
                    c.push((format!("{name}_low"), "m"));
                    c.push((format!("{name}_high"), "m"));
                }
            }
        }
        c
    }

    pub fn needs_old_positions(&self) -> bool {
        self.specs
            .iter()
            .any(|(_, k)| matches!(k, MonitorKind::SolidsFlux { .. }))
    }

    /// Adds the mass of parcels that crossed each flux plane during the move
    /// from `old` to the parcels' current positions (exited parcels count
    /// at the position they reached).
    pub fn record_crossings(&mut self, old: &[Vec3], p: &Parcels, rho: &[f64], _exited: &[bool]) {
        for (m, (_, kind)) in self.specs.iter().enumerate() {
            if let MonitorKind::SolidsFlux {
                axis,
                position,
                species,
            } = kind
            {
                let mut acc = 0.0;
                for i in 0..p.len() {
                    if let Some(s) = species {
                        if p.species[i] as usize != *s {
                            continue;
                        }
                    }
                    let (a, b) = (old[i][*axis] - position, p.pos[i][*axis] - position);
                    let mass = p.solids_volume(i) * rho[p.species[i] as usize];
                    if a < 0.0 && b >= 0.0 {
                        acc += mass;
                    } else if a >= 0.0 && b < 0.0 {
                        acc -= mass;
                    }
                }
                self.cumulative[m] += acc;
            }
        }
    }
}

impl MonitorState {
    /// Checkpoint state (see [`crate::state`]): the cumulative fluxes and
    /// the previous sample they are rated against.
    pub fn save_state(&self, w: &mut StateWriter) -> std::io::Result<()> {
        // Destructured so that a new field cannot be forgotten here.
        let MonitorState {
            specs: _,
            cumulative,
            last_cumulative,
            last_time,
        } = self;
        w.tag("MONITORS")?;
        w.f64s(cumulative)?;
        w.f64s(last_cumulative)?;
        w.f64(*last_time)
    }

    pub fn restore_state(&mut self, r: &mut StateReader) -> StateResult<()> {
        r.tag("MONITORS")?;
        r.f64s_same(&mut self.cumulative, "monitor fluxes")?;
        r.f64s_same(
            &mut self.last_cumulative,
            "monitor fluxes at the last sample",
        )?;
        self.last_time = r.f64()?;
        Ok(())
    }
}

impl super::Simulation {
    /// Appends the current monitor values (matching [`MonitorState::columns`]) to `out`.
    /// Timed in the `monitors` stage; without monitors nothing runs.
    pub fn sample_monitors(&mut self, out: &mut Vec<f64>) {
        out.clear();
        if self.monitors.specs.is_empty() {
            self.monitors.last_time = self.time;
            return;
        }
        let t0 = std::time::Instant::now();
        let dt_sample = self.time - self.monitors.last_time;
        let p = &self.parcels;
        for (m, (_, kind)) in self.monitors.specs.iter().enumerate() {
            match kind {
                MonitorKind::SolidsMass { min, max, species } => {
                    let mut s = 0.0;
                    for i in 0..p.len() {
                        if species.is_some_and(|sp| sp != p.species[i] as usize) {
                            continue;
                        }
                        if in_box(p.pos[i], min, max) {
                            s += p.solids_volume(i) * self.rho_species[p.species[i] as usize];
                        }
                    }
                    out.push(s);
                }
                MonitorKind::SolidsFlux { .. } => {
                    let c = self.monitors.cumulative[m];
                    out.push(c);
                    let rate = if dt_sample > 0.0 {
                        (c - self.monitors.last_cumulative[m]) / dt_sample
                    } else {
                        0.0
                    };
                    out.push(rate);
                }
                MonitorKind::Pressure { point } => {
                    let f = self.fluid.as_ref().expect("checked at setup");
                    let mp = self.mapper();
                    out.push(mp.interpolate(Lattice::Cell, &f.p, *point));
                }
                MonitorKind::VolumeFractionLine {
                    start,
                    end,
                    points,
                    species,
                } => {
                    let field = match species {
                        Some(s) => &self.theta_p_species[*s],
                        None => &self.theta_p,
                    };
                    let mp = self.mapper();
                    for i in 0..*points {
                        let t = if *points > 1 {
                            i as f64 / (*points - 1) as f64
                        } else {
                            0.5
                        };
                        let x = [0, 1, 2].map(|a| start[a] + t * (end[a] - start[a]));
                        out.push(mp.interpolate(Lattice::Cell, field, x));
                    }
                }
                MonitorKind::Interfaces {
                    small,
                    large,
                    points,
                    plateau_small,
                    plateau_large,
                    sediment,
                } => {
                    let g = &self.grid;
                    let z = interfaces::line_heights(g.origin[2], g.max_corner()[2], *points);
                    let small_p =
                        layer_profile(g, &self.geo.cell_open, &self.theta_p_species[*small], &z);
                    let large_p = match large {
                        Some(l) => {
                            layer_profile(g, &self.geo.cell_open, &self.theta_p_species[*l], &z)
                        }
                        None => vec![0.0; z.len()],
                    };
                    let rule = interfaces::BidisperseRule {
                        small: interfaces::Rule::given(*plateau_small),
                        large: interfaces::Rule::given(plateau_large.max(f64::MIN_POSITIVE)),
                        suspension: plateau_small + plateau_large,
                        sediment: *sediment,
                        sediment_persist: 3,
                    };
                    let found = interfaces::bidisperse_interfaces(&z, &small_p, &large_p, &rule);
                    out.push(found.upper.map_or(f64::NAN, |f| f.height));
                    if large.is_some() {
                        out.push(found.lower.map_or(f64::NAN, |f| f.height));
                    }
                    out.push(found.sediment_top.unwrap_or(f64::NAN));
                }
                MonitorKind::KineticEnergy { min, max, species } => {
                    let (mut m_sum, mut e) = (0.0, 0.0);
                    for i in 0..p.len() {
                        if species.is_some_and(|sp| sp != p.species[i] as usize)
                            || !in_box(p.pos[i], min, max)
                        {
                            continue;
                        }
                        let mass = p.solids_volume(i) * self.rho_species[p.species[i] as usize];
                        let v = p.vel[i];
                        m_sum += mass;
                        e += 0.5 * mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
                    }
                    out.push(e);
                    out.push(if m_sum > 0.0 {
                        (2.0 * e / m_sum).sqrt()
                    } else {
                        0.0
                    });
                }
                MonitorKind::SolidsExtent {
                    min,
                    max,
                    axis,
                    fraction,
                    species,
                } => {
                    let mut xm: Vec<(f64, f64)> = (0..p.len())
                        .filter(|&i| {
                            !species.is_some_and(|sp| sp != p.species[i] as usize)
                                && in_box(p.pos[i], min, max)
                        })
                        .map(|i| {
                            (
                                p.pos[i][*axis],
                                p.solids_volume(i) * self.rho_species[p.species[i] as usize],
                            )
                        })
                        .collect();
                    let (low, high) = mass_quantiles(&mut xm, *fraction);
                    out.push(low);
                    out.push(high);
                }
            }
        }
        self.monitors
            .last_cumulative
            .copy_from_slice(&self.monitors.cumulative);
        self.monitors.last_time = self.time;
        self.timers.monitors += t0.elapsed().as_secs_f64();
    }
}

#[cfg(test)]
mod tests {
    use super::mass_quantiles;

    /// Reference: the definition (first coordinate whose cumulative mass
    /// from each end exceeds the fraction).
    #[test]
    fn mass_quantiles_pick_the_coordinate_past_the_fraction_from_each_end() {
        let mut xm: Vec<(f64, f64)> = (0..100).rev().map(|i| (i as f64, 1.0)).collect();
        assert_eq!(mass_quantiles(&mut xm, 0.0), (0.0, 99.0));
        assert_eq!(mass_quantiles(&mut xm, 0.05), (5.0, 94.0));
        // A heavy parcel carries the quantile.
        let mut w = vec![(0.0, 1.0), (1.0, 10.0), (2.0, 1.0)];
        assert_eq!(mass_quantiles(&mut w, 0.2), (1.0, 1.0));
        assert!(mass_quantiles(&mut [], 0.1).0.is_nan());
    }
}
