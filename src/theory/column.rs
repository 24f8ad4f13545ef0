//! Numerical Kynch solution: the kinematic (continuum) settling equations
//! for N classes solved by finite volumes, for the cases where the
//! piecewise-constant construction of [`super::kynch`] does not exist (many
//! sub-classes of a continuous size distribution, see there).
//!
//! ```text
//! ∂φj/∂t − ∂(φj wj(φ1…φN))/∂z = 0,     wj from super::mlb (positive down)
//! ```
//!
//! on `0 ≤ z ≤ h0`, initially uniform, closed at the top (clear liquid
//! forms there) and at the bottom. The flux through a face is upwind, taken
//! from the cell above: every class settles and, in a dilute suspension, every
//! characteristic speed is positive, so this is the Godunov flux. The rigid
//! sediment of the Kynch construction (packing `θcp`, at rest) is a capacity
//! limit: processed from the bottom up, the flux into a cell is scaled down
//! (all classes alike) so that the cell does not exceed `θcp`; a full cell on
//! a full cell therefore passes nothing. First order in space and time:
//! fronts are smeared over a few cells, growing like √t for spreading fronts,
//! but the half-plateau position and the speeds are unbiased at first order;
//! converge in the number of cells (tests do).

use super::kynch::{sum_species, Component};
use super::mlb::{Class, Model};

/// The column state.
#[derive(Debug, Clone)]
pub struct Column {
    model: Model,
    components: Vec<Component>,
    classes: Vec<Class>,
    height: f64,
    theta_cp: f64,
    cells: usize,
    /// Volume fractions, cell-major: `phi[cell * n + class]`; cell 0 at the bottom.
    phi: Vec<f64>,
    time: f64,
    /// Largest stable time step [s] (`cfl · Δz / max Stokes velocity`).
    dt_max: f64,
    // Work arrays of one step.
    flux_out: Vec<f64>,
    face: Vec<f64>,
}

/// CFL number of the explicit upwind update, on the largest Stokes velocity
/// (an upper bound of every class velocity; below 1 keeps φ ≥ 0).
pub const COLUMN_CFL: f64 = 0.8;

impl Column {
    /// Column of `cells` cells over `0 ≤ z ≤ height` [m], filled uniformly
    /// with `components`, sediment packing `theta_cp`. Panics on a class not
    /// denser than the liquid (it would not settle) or on empty input.
    pub fn new(
        model: &Model,
        components: &[Component],
        height: f64,
        theta_cp: f64,
        cells: usize,
    ) -> Self {
        assert!(!components.is_empty() && cells > 0 && height > 0.0);
        assert!(
            components
                .iter()
                .all(|c| c.class.density > model.liquid_density),
            "every class must be denser than the liquid"
        );
        let n = components.len();
        let classes: Vec<Class> = components.iter().map(|c| c.class).collect();
        let w_max = classes
            .iter()
            .map(|c| model.stokes_velocity(c))
            .fold(0.0, f64::max);
        let phi0: Vec<f64> = components.iter().map(|c| c.phi0).collect();
        Column {
            model: *model,
            components: components.to_vec(),
            classes,
            height,
            theta_cp,
            cells,
            phi: phi0.repeat(cells),
            time: 0.0,
            dt_max: COLUMN_CFL * height / cells as f64 / w_max,
            flux_out: vec![0.0; cells * n],
            face: vec![0.0; (cells + 1) * n],
        }
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    /// Volume fraction of class `class` in cell `cell` (0 at the bottom).
    pub fn phi(&self, cell: usize, class: usize) -> f64 {
        self.phi[cell * self.components.len() + class]
    }

    /// Advances to time `t` [s] (no-op if already there).
    pub fn advance_to(&mut self, t: f64) {
        while self.time < t {
            let dt = self.dt_max.min(t - self.time);
            self.step(dt);
            self.time = if t - self.time <= dt {
                t
            } else {
                self.time + dt
            };
        }
    }

    fn step(&mut self, dt: f64) {
        let n = self.components.len();
        let m = self.cells;
        let dz = self.height / m as f64;
        // Downward flux each cell would pass on: φj wj of its own state.
        for i in 0..m {
            let (phi, out) = (
                &self.phi[i * n..(i + 1) * n],
                &mut self.flux_out[i * n..(i + 1) * n],
            );
            self.model.settling_velocities_into(&self.classes, phi, out);
            for (f, p) in out.iter_mut().zip(phi) {
                *f = (*f * p).max(0.0);
            }
        }
        // Faces: face[i] is the bottom of cell i; closed bottom and top.
        self.face.iter_mut().for_each(|f| *f = 0.0);
        for i in 0..m - 1 {
            // Face between cell i and cell i + 1, flux from cell i + 1.
            let total_in: f64 = self.flux_out[(i + 1) * n..(i + 2) * n].iter().sum();
            let phi_i: f64 = self.phi[i * n..(i + 1) * n].iter().sum();
            let out_i: f64 = self.face[i * n..(i + 1) * n].iter().sum();
            let room = ((self.theta_cp - phi_i) * dz / dt + out_i).max(0.0);
            let scale = if total_in > room {
                room / total_in
            } else {
                1.0
            };
            for j in 0..n {
                self.face[(i + 1) * n + j] = scale * self.flux_out[(i + 1) * n + j];
            }
        }
        for i in 0..m {
            for j in 0..n {
                self.phi[i * n + j] +=
                    dt / dz * (self.face[(i + 1) * n + j] - self.face[i * n + j]);
            }
        }
    }

    /// Volume fraction of each component at `heights` [m] (linear between
    /// cell centres, constant beyond the end centres; zero above the column and
    /// below its floor): `result[component][height]`.
    pub fn profile(&self, heights: &[f64]) -> Vec<Vec<f64>> {
        let n = self.components.len();
        let dz = self.height / self.cells as f64;
        let mut out = vec![vec![0.0; heights.len()]; n];
        for (iz, &z) in heights.iter().enumerate() {
            // Above the column (the liquid over the initial suspension) and
            // below its floor there are no particles.
            if z > self.height || z < 0.0 {
                continue;
            }
            let x = (z / dz - 0.5).clamp(0.0, (self.cells - 1) as f64);
            let i = (x.floor() as usize).min(self.cells.saturating_sub(2));
            let t = if self.cells > 1 { x - i as f64 } else { 0.0 };
            let i1 = (i + 1).min(self.cells - 1);
            for (j, o) in out.iter_mut().enumerate() {
                o[iz] = (1.0 - t) * self.phi(i, j) + t * self.phi(i1, j);
            }
        }
        out
    }

    /// Summed volume fraction of the components of `species` (all if `None`).
    pub fn species_profile(&self, heights: &[f64], species: Option<usize>) -> Vec<f64> {
        sum_species(&self.components, &self.profile(heights), species)
    }

    /// Total solids volume per unit area of each component [m] (conserved).
    pub fn inventory(&self) -> Vec<f64> {
        let n = self.components.len();
        let dz = self.height / self.cells as f64;
        (0..n)
            .map(|j| (0..self.cells).map(|i| self.phi(i, j)).sum::<f64>() * dz)
            .collect()
    }
}
