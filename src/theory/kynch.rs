//! Kynch shock construction for a polydisperse suspension settling from rest,
//! initially uniform in a closed vessel with a flat bottom.
//!
//! Velocities are positive downward; heights `z` are measured up from the
//! bottom; the suspension initially fills `0 ≤ z ≤ h0`.
//!
//! # Zones (Kynch 1952; for N classes Greenspan & Ungarish 1982, Davis,
//! Herbolzheimer & Acrivos 1982)
//!
//! From the top: clear liquid (zone 0), a zone with only the slowest class
//! (zone 1), …, zone `N` with every class at the initial composition, and the
//! sediment at the bottom. Zone `k` holds the `k` classes that are slowest
//! *there*; its top, interface `k`, is the front of the fastest of them and
//! falls at that class's velocity in zone `k`, `sk = wk^(k)` (the class is
//! absent above, so its jump condition gives the class velocity). The
//! concentrations of zone `k − 1` follow from flux continuity of every class
//! `j < k` across interface `k`:
//!
//! ```text
//! φj^(k−1) (wj^(k−1) − sk) = φj^(k) (wj^(k) − sk)
//! ```
//!
//! solved from zone N upward (three-scalar Newton, see `jump`; velocities from
//! [`super::mlb`]). For two classes this gives the small-only zone at φ1*,
//! which is not φ1^0: above the lower interface the small beads settle faster
//! (less hindrance, a lighter mixture), so they recede from the interface more
//! slowly, and carrying the same flux relative to it takes a higher
//! concentration: φ1* ≈ 0.031 > φ1^0 = 0.03 in the Davis case.
//!
//! The construction requires each interface to be the fastest front in its
//! zone and the slower classes to stay slower than it above it; otherwise
//! (e.g. a light large class overtaken by a dense small one after a change of
//! mixture density) the zone structure is different and [`Kynch::new`]
//! returns an error.
//!
//! # Sediment (assumptions)
//!
//! The sediment is rigid at the total packing `θcp` (a parameter), every class
//! at rest in it, no consolidation. While zone `m` lies on it, its top rises
//! at `R = Σj φj^(m) wj^(m) / (θcp − φ^(m))` and the layer deposited has
//! `φj^sed = φj^(m) (wj^(m) + R) / R` (flux balance per class, `Σ φj^sed = θcp`).
//! When interface `m` reaches the sediment top, zone `m − 1` lies on it and a
//! new layer starts; so the sediment is stratified, the fast classes
//! underneath. The bottom shock is taken as admissible: true for dilute
//! suspensions, whose flux `φ w(φ)` lies above the chord to `(θcp, 0)`.
//! At the end the sediment height is `φ0 h0 / θcp` (checked in a test).
//!
//! # Continuous size distributions
//!
//! A species with a spread of sizes is represented by `K` sub-classes
//! ([`discretize`]): equal volume fractions, each at the diameter whose `d²`
//! is the volume-weighted mean of `d²` over its volume-quantile bin (so the
//! species' volume-mean Stokes velocity is right for every `K`). Each species
//! then has a staircase of `K` fronts spreading linearly in time;
//! [`Kynch::front_speeds`] gives its extreme fronts (the slowest sub-class is
//! the top edge of the species), and the speed a measurement reports is found
//! by applying the half-plateau rule ([`super::interfaces`]) to
//! [`Kynch::profile_at`] ([`Kynch::detected_front_speed`]).
//!
//! **Limit of the construction.** Across a sub-class front the remaining
//! classes speed up (one class less hinders them); the class just slower than
//! the front gains `δw ∝ φ` of the vanishing class while its speed gap to the
//! front is `Δw ∝ 1/K`. The jump condition concentrates it by
//! `1 / (1 − δw/Δw)`, so the slow sub-classes pile up in thin zones near the
//! top of their species (for the Davis case at K = 16 the topmost zone holds
//! the slowest sub-class at 3.9× its share). As K grows δw/Δw grows, and
//! beyond K ≈ 16–20 for the Davis case some class would have to be faster than
//! the front it stays above: no piecewise-constant solution of this form
//! exists and [`Kynch::new`] returns [`KynchError::OrderChanges`]. The
//! species' *total* profile still converges; it is computed for any K by the
//! finite-volume [`super::column::Column`], which agrees with this
//! construction wherever both exist (tests in `davis_tests.rs`).

use super::interfaces::{fit_speed, track_front, Rule, SpeedFit, Window};
use super::mlb::{Class, Model};
use crate::particles::sampling::DiameterSampler;
use crate::scene::{Basis, SizeDistribution};

/// One class in the initial suspension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Component {
    pub class: Class,
    /// Initial volume fraction [-].
    pub phi0: f64,
    /// Species the class belongs to (a label for summing profiles).
    pub species: usize,
}

/// Sub-points per bin used to average `d²` in [`discretize`].
const BIN_POINTS: usize = 64;

/// `k` sub-classes of equal volume fraction `phi / k` for a species of
/// density `density` [kg/m³] with size distribution `dist` (see the module
/// doc). A fixed size gives one class whatever `k`.
pub fn discretize(
    dist: &SizeDistribution,
    density: f64,
    phi: f64,
    species: usize,
    k: usize,
) -> Vec<Component> {
    if let SizeDistribution::Fixed { diameter } = dist {
        return vec![Component {
            class: Class {
                diameter: *diameter,
                density,
            },
            phi0: phi,
            species,
        }];
    }
    let k = k.max(1);
    let sampler = DiameterSampler::new(dist, Basis::Volume);
    (0..k)
        .map(|j| {
            let mean_d2 = (0..BIN_POINTS)
                .map(|i| {
                    let u = (j as f64 + (i as f64 + 0.5) / BIN_POINTS as f64) / k as f64;
                    sampler.sample(u).powi(2)
                })
                .sum::<f64>()
                / BIN_POINTS as f64;
            Component {
                class: Class {
                    diameter: mean_d2.sqrt(),
                    density,
                },
                phi0: phi / k as f64,
                species,
            }
        })
        .collect()
}

/// Why a Kynch solution does not exist or was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KynchError {
    #[error("invalid input: {0}")]
    Invalid(&'static str),
    #[error("class {class} does not settle in zone {zone} (velocity {velocity:e} m/s)")]
    NotSettling {
        class: usize,
        zone: usize,
        velocity: f64,
    },
    #[error(
        "class {class} is not slower than interface {interface} on both sides of it: \
         the zone structure differs from the one constructed here"
    )]
    OrderChanges { class: usize, interface: usize },
    #[error("the jump conditions of zone {zone} did not converge")]
    NoConvergence { zone: usize },
    #[error("zone {zone} is at or above the sediment packing")]
    ClosePack { zone: usize },
}

/// A uniform zone of the solution.
#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    /// Volume fraction of each component (0 for the absent ones) [-].
    pub phi: Vec<f64>,
    /// Velocity each component has (or would have) in the zone [m/s, down].
    pub velocity: Vec<f64>,
}

/// A front between zone `k − 1` (above) and zone `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interface {
    /// Component absent above the front.
    pub class: usize,
    /// Fall speed [m/s].
    pub speed: f64,
    /// Time [s] and height [m] at which it reaches the sediment top.
    pub t_meet: f64,
    pub z_meet: f64,
}

/// A sediment layer, deposited while zone `zone` lay on the sediment.
#[derive(Debug, Clone, PartialEq)]
pub struct SedimentLayer {
    pub zone: usize,
    pub t_start: f64,
    pub t_end: f64,
    pub z_bottom: f64,
    pub z_top: f64,
    /// Rise rate of the sediment top [m/s].
    pub rise_rate: f64,
    /// Volume fraction of each component in the layer [-].
    pub phi: Vec<f64>,
}

/// The piecewise-constant Kynch solution.
#[derive(Debug, Clone)]
pub struct Kynch {
    components: Vec<Component>,
    height: f64,
    zones: Vec<Zone>,
    interfaces: Vec<Interface>,
    layers: Vec<SedimentLayer>,
}

/// Tolerance on the scaled residual of the jump conditions (see `jump`).
const JUMP_TOLERANCE: f64 = 1e-13;
const JUMP_MAX_ITERATIONS: usize = 100;

impl Kynch {
    /// Solves the settling of `components` filling `0 ≤ z ≤ height` [m]
    /// uniformly at t = 0, onto a sediment packed at `theta_cp` [-].
    pub fn new(
        model: &Model,
        components: &[Component],
        height: f64,
        theta_cp: f64,
    ) -> Result<Self, KynchError> {
        let n = components.len();
        if n == 0 {
            return Err(KynchError::Invalid("no components"));
        }
        if !(height > 0.0 && height.is_finite()) {
            return Err(KynchError::Invalid("height must be positive"));
        }
        if !(model.viscosity > 0.0 && model.gravity > 0.0) {
            return Err(KynchError::Invalid(
                "viscosity and gravity must be positive",
            ));
        }
        if components
            .iter()
            .any(|c| !(c.phi0 > 0.0 && c.phi0.is_finite() && c.class.diameter > 0.0))
        {
            return Err(KynchError::Invalid(
                "every component needs a positive volume fraction and diameter",
            ));
        }
        let phi0: Vec<f64> = components.iter().map(|c| c.phi0).collect();
        if !(theta_cp < 1.0 && theta_cp > phi0.iter().sum::<f64>()) {
            return Err(KynchError::Invalid(
                "theta_cp must lie between the total solids fraction and 1",
            ));
        }
        let classes: Vec<Class> = components.iter().map(|c| c.class).collect();
        let zone = |phi: Vec<f64>| Zone {
            velocity: model.settling_velocities(&classes, &phi),
            phi,
        };

        // Zones from the bottom (N) up; interfaces[k − 1] is the top of zone k.
        let mut zones = vec![zone(phi0)];
        let mut interfaces = Vec::with_capacity(n);
        let mut present = vec![true; n];
        for k in (1..=n).rev() {
            let below = zones.last().expect("zone k exists");
            let mut fastest = usize::MAX;
            for j in (0..n).filter(|&j| present[j]) {
                let w = below.velocity[j];
                if w <= 0.0 {
                    return Err(KynchError::NotSettling {
                        class: j,
                        zone: k,
                        velocity: w,
                    });
                }
                if fastest == usize::MAX || w > below.velocity[fastest] {
                    fastest = j;
                }
            }
            let s = below.velocity[fastest];
            present[fastest] = false;
            for j in (0..n).filter(|&j| present[j]) {
                if below.velocity[j] >= s {
                    return Err(KynchError::OrderChanges {
                        class: j,
                        interface: k,
                    });
                }
            }
            let above = jump(model, &classes, below, &present, s, k)?;
            interfaces.push(Interface {
                class: fastest,
                speed: s,
                t_meet: f64::INFINITY,
                z_meet: 0.0,
            });
            zones.push(above);
        }
        zones.reverse();
        interfaces.reverse();

        // Sediment: zone m lies on it from the time interface m + 1 reaches it.
        let mut layers = Vec::with_capacity(n);
        let (mut t, mut zs) = (0.0, 0.0);
        for m in (1..=n).rev() {
            let z = &zones[m];
            let total: f64 = z.phi.iter().sum();
            if total >= theta_cp {
                return Err(KynchError::ClosePack { zone: m });
            }
            let flux: f64 = z.phi.iter().zip(&z.velocity).map(|(p, w)| p * w).sum();
            let rise = flux / (theta_cp - total);
            let phi: Vec<f64> = z
                .phi
                .iter()
                .zip(&z.velocity)
                .map(|(p, w)| p * (w + rise) / rise)
                .collect();
            let s = interfaces[m - 1].speed;
            let t_end = (height - zs + rise * t) / (s + rise);
            let z_end = zs + rise * (t_end - t);
            interfaces[m - 1].t_meet = t_end;
            interfaces[m - 1].z_meet = z_end;
            layers.push(SedimentLayer {
                zone: m,
                t_start: t,
                t_end,
                z_bottom: zs,
                z_top: z_end,
                rise_rate: rise,
                phi,
            });
            (t, zs) = (t_end, z_end);
        }

        Ok(Kynch {
            components: components.to_vec(),
            height,
            zones,
            interfaces,
            layers,
        })
    }

    pub fn components(&self) -> &[Component] {
        &self.components
    }

    /// Zones `0..=N`: zone 0 is clear liquid, zone N the initial mixture.
    pub fn zones(&self) -> &[Zone] {
        &self.zones
    }

    /// Interfaces `1..=N` (index `k − 1` is the top of zone `k`), speeds
    /// increasing downward.
    pub fn interfaces(&self) -> &[Interface] {
        &self.interfaces
    }

    /// Sediment layers from the bottom up.
    pub fn sediment_layers(&self) -> &[SedimentLayer] {
        &self.layers
    }

    /// Initial height of the suspension [m].
    pub fn height(&self) -> f64 {
        self.height
    }

    /// Time at which the last (slowest) front reaches the sediment [s].
    pub fn end_time(&self) -> f64 {
        self.interfaces[0].t_meet
    }

    /// Height of the sediment top at time `t` [m].
    pub fn sediment_height(&self, t: f64) -> f64 {
        for l in &self.layers {
            if t < l.t_end {
                return l.z_bottom + l.rise_rate * (t - l.t_start).max(0.0);
            }
        }
        self.layers.last().map_or(0.0, |l| l.z_top)
    }

    /// Slowest and fastest front speed [m/s] of the sub-classes of `species`
    /// (`None` if it has no component). The slowest front is the top edge of
    /// the species: for the small species the upper interface as first
    /// defined, for the large one the top of the lower interface.
    pub fn front_speeds(&self, species: usize) -> Option<(f64, f64)> {
        let speeds = self
            .interfaces
            .iter()
            .filter(|i| self.components[i.class].species == species)
            .map(|i| i.speed);
        speeds.fold(None, |acc, s| match acc {
            None => Some((s, s)),
            Some((lo, hi)) => Some((f64::min(lo, s), f64::max(hi, s))),
        })
    }

    /// Volume fractions of every component at heights `heights` [m] at time
    /// `t` [s]: `result[component][height]`.
    pub fn profile_at(&self, t: f64, heights: &[f64]) -> Vec<Vec<f64>> {
        let mut out = vec![vec![0.0; heights.len()]; self.components.len()];
        let zs = self.sediment_height(t);
        for (iz, &z) in heights.iter().enumerate() {
            let phi = if z < zs {
                let layer = self
                    .layers
                    .iter()
                    .find(|l| z < l.z_top)
                    .unwrap_or_else(|| self.layers.last().expect("N ≥ 1 layers"));
                &layer.phi
            } else if z >= self.height {
                &self.zones[0].phi
            } else {
                let count = self
                    .interfaces
                    .iter()
                    .take_while(|i| z < self.height - i.speed * t)
                    .count();
                &self.zones[count].phi
            };
            for (c, p) in phi.iter().enumerate() {
                out[c][iz] = *p;
            }
        }
        out
    }

    /// Volume fraction of the components of `species` (all of them if
    /// `None`) summed, at `heights` at time `t`.
    pub fn species_profile_at(&self, t: f64, heights: &[f64], species: Option<usize>) -> Vec<f64> {
        sum_species(&self.components, &self.profile_at(t, heights), species)
    }

    /// The speed a measurement would report: the front of `species`
    /// detected with `rule` in [`Kynch::species_profile_at`] sampled at
    /// `heights` at each of `times`, then fitted over `window`.
    pub fn detected_front_speed(
        &self,
        species: usize,
        heights: &[f64],
        times: &[f64],
        rule: &Rule,
        window: Window,
    ) -> Option<SpeedFit> {
        let (t, z) = track_front(
            times,
            heights,
            |t| self.species_profile_at(t, heights, Some(species)),
            rule,
        );
        fit_speed(&t, &z, window)
    }
}

/// Sum of the per-component profiles `all[component][height]` over the
/// components of `species` (all if `None`).
pub(crate) fn sum_species(
    components: &[Component],
    all: &[Vec<f64>],
    species: Option<usize>,
) -> Vec<f64> {
    let mut out = vec![0.0; all.first().map_or(0, Vec::len)];
    for (c, profile) in components.iter().zip(all) {
        if species.is_none_or(|s| c.species == s) {
            for (o, p) in out.iter_mut().zip(profile) {
                *o += p;
            }
        }
    }
    out
}

/// Concentrations above interface `k` (falling at `s`) from flux continuity
/// of the `present` classes, `φj (s − wj(φ)) = Cj = φj^(k) (s − wj^(k))`.
///
/// Given the zone's total fraction Φ, mixture density ρmix and back-flow
/// `Q = Σ φl ul`, every class is explicit: `φj = Cj / (s − uj(Φ, ρmix) + Q)`.
/// So the N-dimensional system is solved as three scalar equations for
/// `(Φ, ρmix, Q)` by damped Newton, keeping every `s − wj > 0`. (A plain
/// fixed-point iteration on φj diverges once the sub-classes are close in
/// speed: the hindrance change across an interface is then comparable to the
/// speed gap to the next class.)
fn jump(
    model: &Model,
    classes: &[Class],
    below: &Zone,
    present: &[bool],
    s: f64,
    k: usize,
) -> Result<Zone, KynchError> {
    let idx: Vec<usize> = (0..classes.len()).filter(|&j| present[j]).collect();
    if idx.is_empty() {
        let phi = vec![0.0; classes.len()];
        let velocity = model.settling_velocities(classes, &phi);
        return Ok(Zone { phi, velocity });
    }
    let c: Vec<f64> = idx
        .iter()
        .map(|&j| below.phi[j] * (s - below.velocity[j]))
        .collect();
    let rho_f = model.liquid_density;
    // φ of the present classes for x = (Φ, ρmix, Q); None off the admissible branch.
    let phis = |x: [f64; 3]| -> Option<Vec<f64>> {
        idx.iter()
            .zip(&c)
            .map(|(&j, cj)| {
                let gap = s - model.slip(&classes[j], x[0], x[1]) + x[2];
                (gap > 0.0).then(|| cj / gap)
            })
            .collect()
    };
    // Scaled residuals of Φ = Σφ, ρmix = ρf(1 − Φ) + Σρφ, Q = Σφu.
    let residual = |x: [f64; 3]| -> Option<[f64; 3]> {
        if !(x[0] > 0.0 && x[0] < 1.0) {
            return None;
        }
        let p = phis(x)?;
        let total: f64 = p.iter().sum();
        let rho: f64 = rho_f * (1.0 - total)
            + idx
                .iter()
                .zip(&p)
                .map(|(&j, p)| classes[j].density * p)
                .sum::<f64>();
        let q: f64 = idx
            .iter()
            .zip(&p)
            .map(|(&j, p)| p * model.slip(&classes[j], x[0], x[1]))
            .sum();
        Some([(total - x[0]) / x[0], (rho - x[1]) / rho_f, (q - x[2]) / s])
    };
    let norm = |r: [f64; 3]| r.iter().map(|v| v * v).sum::<f64>().sqrt();

    // Start from zone k without the vanishing class.
    let mut phi0 = vec![0.0; classes.len()];
    for &j in &idx {
        phi0[j] = below.phi[j];
    }
    let total0: f64 = phi0.iter().sum();
    let rho0 = model.mixture_density(classes, &phi0);
    let q0: f64 = model
        .slip_velocities(classes, &phi0)
        .iter()
        .zip(&phi0)
        .map(|(u, p)| u * p)
        .sum();
    let mut x = [total0, rho0, q0];
    let mut r = residual(x).ok_or(KynchError::OrderChanges {
        class: idx[0],
        interface: k,
    })?;
    let scale = [total0, rho_f, s];
    for _ in 0..JUMP_MAX_ITERATIONS {
        if norm(r) <= JUMP_TOLERANCE {
            let p = phis(x).expect("admissible");
            let mut phi = vec![0.0; classes.len()];
            for (&j, p) in idx.iter().zip(p) {
                phi[j] = p;
            }
            let velocity = model.settling_velocities(classes, &phi);
            if let Some(&j) = idx.iter().find(|&&j| velocity[j] >= s) {
                return Err(KynchError::OrderChanges {
                    class: j,
                    interface: k,
                });
            }
            return Ok(Zone { phi, velocity });
        }
        // Finite-difference Jacobian of the scaled residual.
        let mut jac = [[0.0; 3]; 3];
        for a in 0..3 {
            let h = 1e-7 * scale[a].max(x[a].abs());
            let mut xp = x;
            xp[a] += h;
            let rp = residual(xp).ok_or(KynchError::NoConvergence { zone: k - 1 })?;
            for b in 0..3 {
                jac[b][a] = (rp[b] - r[b]) / h;
            }
        }
        let step = solve3(jac, r.map(|v| -v)).ok_or(KynchError::NoConvergence { zone: k - 1 })?;
        // Halve the step until the residual is defined and decreases.
        let mut lambda = 1.0;
        loop {
            let trial = [0, 1, 2].map(|a| x[a] + lambda * step[a]);
            if let Some(rt) = residual(trial) {
                if norm(rt) < norm(r) || norm(rt) <= JUMP_TOLERANCE {
                    (x, r) = (trial, rt);
                    break;
                }
            }
            lambda *= 0.5;
            if lambda < 1e-12 {
                return Err(KynchError::NoConvergence { zone: k - 1 });
            }
        }
    }
    Err(KynchError::NoConvergence { zone: k - 1 })
}

/// Solves the 3×3 system `a x = b` by Gaussian elimination with partial
/// pivoting; `None` if singular.
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> Option<[f64; 3]> {
    for col in 0..3 {
        let piv = (col..3).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col] == 0.0 || !a[piv][col].is_finite() {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let pivot_row = a[col];
        for row in col + 1..3 {
            let f = a[row][col] / pivot_row[col];
            for (x, p) in a[row].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..3).rev() {
        let mut v = b[row];
        for c in row + 1..3 {
            v -= a[row][c] * x[c];
        }
        x[row] = v / a[row][row];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::mlb::Law;
    use approx::assert_relative_eq;

    fn model(n: f64) -> Model {
        // Liquid of the Davis case (reference/targets.md).
        Model::mlb(992.0, 0.0667, 9.81, n)
    }

    fn two_classes() -> Vec<Component> {
        vec![
            Component {
                class: Class {
                    diameter: 137.5e-6,
                    density: 2440.0,
                },
                phi0: 0.03,
                species: 0,
            },
            Component {
                class: Class {
                    diameter: 198e-6,
                    density: 2990.0,
                },
                phi0: 0.01,
                species: 1,
            },
        ]
    }

    #[test]
    fn one_class_is_kynch_with_a_rigid_sediment() {
        let m = model(4.65);
        let c = &two_classes()[1..];
        let (h0, cp) = (0.3, 0.6);
        let k = Kynch::new(&m, c, h0, cp).unwrap();
        let w = m.stokes_velocity(&c[0].class) * (1.0f64 - 0.01).powf(4.65);
        assert_relative_eq!(k.interfaces()[0].speed, w, max_relative = 1e-13);
        let rise = 0.01 * w / (cp - 0.01);
        assert_relative_eq!(k.sediment_layers()[0].rise_rate, rise, max_relative = 1e-13);
        assert_relative_eq!(k.end_time(), h0 / (w + rise), max_relative = 1e-13);
        assert_relative_eq!(k.sediment_height(1e9), 0.01 * h0 / cp, max_relative = 1e-13);
        assert_eq!(k.zones()[0].phi, vec![0.0]);
    }

    #[test]
    fn jump_conditions_hold_across_every_interface() {
        let m = model(4.65);
        let k = Kynch::new(&m, &two_classes(), 0.3, 0.6).unwrap();
        for (i, f) in k.interfaces().iter().enumerate() {
            let (above, below) = (&k.zones()[i], &k.zones()[i + 1]);
            for j in 0..2 {
                let a = above.phi[j] * (above.velocity[j] - f.speed);
                let b = below.phi[j] * (below.velocity[j] - f.speed);
                assert!(
                    (a - b).abs() < 1e-15 * f.speed,
                    "interface {}: {a} vs {b}",
                    i + 1
                );
            }
        }
    }

    #[test]
    fn each_class_is_conserved_and_the_sediment_ends_at_phi0_h0_over_theta_cp() {
        let m = Model {
            law: Law::Solver(crate::scene::Hindrance::BarneaMizrahi),
            ..model(0.0)
        };
        let comps = two_classes();
        let (h0, cp) = (0.3, 0.6);
        let k = Kynch::new(&m, &comps, h0, cp).unwrap();
        for l in k.sediment_layers() {
            assert_relative_eq!(l.phi.iter().sum::<f64>(), cp, max_relative = 1e-12);
        }
        assert_relative_eq!(k.sediment_height(2.0 * k.end_time()), 0.04 * h0 / cp);
        // Exact integral over the column at several times: the profile is
        // constant between the sediment layers, the sediment top and the fronts.
        for frac in [0.0, 0.2, 0.5, 0.9, 1.5] {
            let t = frac * k.end_time();
            let zs = k.sediment_height(t);
            let mut cuts: Vec<f64> = vec![0.0, zs, h0];
            cuts.extend(k.sediment_layers().iter().map(|l| l.z_top.min(zs)));
            cuts.extend(k.interfaces().iter().map(|i| (h0 - i.speed * t).max(zs)));
            cuts.sort_by(f64::total_cmp);
            let mids: Vec<f64> = cuts.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
            let p = k.profile_at(t, &mids);
            for (j, c) in comps.iter().enumerate() {
                let mass: f64 = cuts
                    .windows(2)
                    .zip(&p[j])
                    .map(|(w, p)| (w[1] - w[0]) * p)
                    .sum();
                assert_relative_eq!(mass, c.phi0 * h0, max_relative = 1e-12);
            }
        }
    }

    #[test]
    fn zones_from_the_top_are_clear_small_only_mixture_sediment() {
        let m = model(4.65);
        let k = Kynch::new(&m, &two_classes(), 0.3, 0.6).unwrap();
        let t = 0.2 * k.end_time();
        let z_up = 0.3 - k.interfaces()[0].speed * t;
        let z_low = 0.3 - k.interfaces()[1].speed * t;
        let zs = k.sediment_height(t);
        let heights = [0.299, 0.5 * (z_up + z_low), 0.5 * (z_low + zs), 0.5 * zs];
        let p = k.profile_at(t, &heights);
        assert_eq!((p[0][0], p[1][0]), (0.0, 0.0));
        assert!(p[0][1] > 0.03 && p[1][1] == 0.0);
        assert_eq!((p[0][2], p[1][2]), (0.03, 0.01));
        assert_relative_eq!(p[0][3] + p[1][3], 0.6, max_relative = 1e-12);
    }

    #[test]
    fn a_buoyant_class_is_refused() {
        let mut c = two_classes();
        c[0].class.density = 900.0;
        assert!(matches!(
            Kynch::new(&model(4.65), &c, 0.3, 0.6),
            Err(KynchError::NotSettling { class: 0, .. })
        ));
    }

    #[test]
    fn bottom_shock_is_admissible_for_the_davis_concentration() {
        // Module doc: the flux φ w(φ) lies above the chord from (φ0, f0) to (θcp, 0).
        let m = model(4.65);
        let c = [two_classes()[1].class];
        let (phi0, cp) = (0.04, 0.6);
        let f = |p: f64| p * m.settling_velocities(&c, &[p])[0];
        let f0 = f(phi0);
        for i in 1..100 {
            let p = phi0 + (cp - phi0) * i as f64 / 100.0;
            assert!(f(p) > f0 * (cp - p) / (cp - phi0));
        }
    }

    #[test]
    fn discretize_keeps_the_volume_mean_of_d_squared() {
        let dist = SizeDistribution::Uniform {
            min: 125e-6,
            max: 150e-6,
            basis: Basis::Number,
        };
        // Volume-weighted mean of d² for a number-uniform size: ∫d⁵/∫d³.
        let (a, b) = (125e-6f64, 150e-6f64);
        let exact = (b.powi(6) - a.powi(6)) / 6.0 / ((b.powi(4) - a.powi(4)) / 4.0);
        for k in [1, 3, 16] {
            let c = discretize(&dist, 2440.0, 0.03, 0, k);
            assert_eq!(c.len(), k);
            assert_relative_eq!(c.iter().map(|c| c.phi0).sum::<f64>(), 0.03);
            let mean: f64 = c.iter().map(|c| c.class.diameter.powi(2)).sum::<f64>() / k as f64;
            assert_relative_eq!(mean, exact, max_relative = 1e-5);
            assert!(c
                .windows(2)
                .all(|w| w[0].class.diameter < w[1].class.diameter));
        }
    }
}
