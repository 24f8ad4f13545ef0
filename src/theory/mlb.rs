//! Polydisperse hindered settling: Masliyah (1979) and Lockett & Bassoon
//! (1979), "MLB", and its exact relation to the solver's own drag closures.
//!
//! Sign convention: every velocity here is **positive downward** (a settling
//! velocity), gravity `g` is the magnitude [m/s²]. Volume fractions are
//! `φi` per class, `φ = Σ φi` the total solids fraction, `1 − φ = θf`.
//!
//! # MLB
//!
//! Slip of class `i` relative to the fluid, and its lab-frame velocity in a
//! closed vessel (zero net volume flux `Σ φj wj + (1 − φ) wf = 0`):
//!
//! ```text
//! ui = g di² (ρi − ρmix) (1 − φ)^(n−2) / (18 μ),   ρmix = ρf (1 − φ) + Σ ρj φj
//! wi = ui − Σj φj uj          (fluid: wf = −Σj φj uj, i.e. it rises)
//! ```
//!
//! One class: `ρp − ρmix = (ρp − ρf)(1 − φ)`, so `w = vStokes (1 − φ)^n`
//! (Richardson–Zaki form).
//!
//! # The solver's continuum limit (the map hindrance H → MLB)
//!
//! The solver's parcel acceleration (method.md E3) at `Re → 0` is
//! `Dp (uf − up) − ∇p/ρp + g` with `Dp = 18 μ H(θf) / (ρp d²)`. In a steady,
//! uniform suspension the fluid momentum (E2, drag reaction `−F`) plus all
//! particle momenta sum to `0 = −∇p + ρmix g`: the pressure gradient is the
//! *mixture* hydrostatic one, `−∂p/∂z = ρmix g`. A particle's balance then reads
//! `0 = Dp (uf − up) − (ρi − ρmix) g / ρi` (z down), so its slip is
//!
//! ```text
//! ui = (ρi − ρmix) g / (ρi Dp,i) = g di² (ρi − ρmix) / (18 μ H(1 − φ))
//! ```
//!
//! which is MLB with `(1 − φ)^(n−2)` replaced by `1 / H(1 − φ)`. The slip is
//! relative to the fluid in both, so no further conversion enters; the lab
//! frame follows from zero volume flux as above. Hence
//!
//! | `scene::Hindrance` | H(θf) | MLB exponent n |
//! |---|---|---|
//! | `GidaspowEttehadieh` | θf^−2.65 | 4.65 |
//! | `RichardsonZaki` | θf^−4 | 6 |
//! | `None` | 1 | 2 |
//! | `BarneaMizrahi` | (1 + θp^(1/3)) / θf² · exp(5θp/(3θf)) | none: `1/H` is not a power of θf; [`Law::effective_exponent`] gives `n(φ) = 2 + ln(1/H)/ln(1 − φ)` (≈ 12.9 at φ = 0.04) |
//!
//! [`Law::Solver`] evaluates `H` with [`crate::models::drag::hindrance`], so
//! the theory uses the very function the solver does (including its floor
//! `θf ≥ THETA_F_MIN`, irrelevant for dilute suspensions).
//!
//! With [`Drag::SchillerNaumann`] the slip also carries the solver's finite-Re
//! factor `1 + 0.15 Re^0.687`, `Re = ρf |ui| di / μ` (method.md E9, E10). For
//! the Davis case (Re ≈ 1e−3) it slows the classes by 0.1–0.2 %.
//!
//! Sources: J. H. Masliyah, Chem. Eng. Sci. 34 (1979) 1166–1168; M. J. Lockett
//! & K. S. Bassoon, Powder Technol. 24 (1979) 1–7; reference/targets.md.

use crate::models::drag::hindrance;
use crate::scene::Hindrance;

/// Hindered-settling law: how the slip depends on the total solids fraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// MLB with exponent `n`: `1/H = (1 − φ)^(n − 2)`.
    Exponent(f64),
    /// The solver's hindrance function: `1/H = 1 / hindrance(model, 1 − φ)`.
    Solver(Hindrance),
}

impl Law {
    /// `1 / H(1 − φ)`: the factor multiplying the Stokes slip of a particle
    /// relative to the fluid, buoyancy against the mixture taken apart.
    pub fn inverse_hindrance(self, phi: f64) -> f64 {
        match self {
            Law::Exponent(n) => (1.0 - phi).powf(n - 2.0),
            Law::Solver(model) => 1.0 / hindrance(model, 1.0 - phi),
        }
    }

    /// The MLB exponent that reproduces this law exactly, if there is one
    /// (`None` for Barnea–Mizrahi).
    pub fn exponent(self) -> Option<f64> {
        match self {
            Law::Exponent(n) => Some(n),
            Law::Solver(Hindrance::GidaspowEttehadieh) => Some(4.65),
            Law::Solver(Hindrance::RichardsonZaki) => Some(6.0),
            Law::Solver(Hindrance::None) => Some(2.0),
            Law::Solver(Hindrance::BarneaMizrahi) => None,
        }
    }

    /// Effective MLB exponent at total solids fraction `phi` (0 < φ < 1):
    /// `n(φ) = 2 + ln(1/H) / ln(1 − φ)`. Equal to [`Law::exponent`] for the
    /// power laws; for Barnea–Mizrahi it grows without bound as φ → 0 (its
    /// `θp^(1/3)` term is not analytic there).
    pub fn effective_exponent(self, phi: f64) -> f64 {
        2.0 + self.inverse_hindrance(phi).ln() / (1.0 - phi).ln()
    }
}

/// Single-particle drag law behind the slip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drag {
    /// Stokes drag (MLB proper).
    Stokes,
    /// Stokes × (1 + 0.15 Re^0.687), as the solver below Re = 1000 (E9).
    SchillerNaumann,
}

/// A size/density class of particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Class {
    /// Diameter [m].
    pub diameter: f64,
    /// Material density [kg/m³].
    pub density: f64,
}

/// Liquid, gravity and closures of a settling suspension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    /// Liquid density ρf [kg/m³].
    pub liquid_density: f64,
    /// Liquid dynamic viscosity μ [Pa s].
    pub viscosity: f64,
    /// Magnitude of gravity g [m/s²].
    pub gravity: f64,
    pub law: Law,
    pub drag: Drag,
}

impl Model {
    /// MLB with exponent `n` and Stokes drag.
    pub fn mlb(liquid_density: f64, viscosity: f64, gravity: f64, n: f64) -> Self {
        Model {
            liquid_density,
            viscosity,
            gravity,
            law: Law::Exponent(n),
            drag: Drag::Stokes,
        }
    }

    /// Single-particle Stokes settling velocity `g d² (ρp − ρf) / (18 μ)` [m/s].
    pub fn stokes_velocity(&self, c: &Class) -> f64 {
        self.gravity * c.diameter * c.diameter * (c.density - self.liquid_density)
            / (18.0 * self.viscosity)
    }

    /// Mixture density `ρf (1 − φ) + Σ ρj φj` [kg/m³].
    pub fn mixture_density(&self, classes: &[Class], phi: &[f64]) -> f64 {
        assert_eq!(classes.len(), phi.len());
        let total: f64 = phi.iter().sum();
        self.liquid_density * (1.0 - total)
            + classes
                .iter()
                .zip(phi)
                .map(|(c, p)| c.density * p)
                .sum::<f64>()
    }

    /// Slip of each class relative to the fluid, `ui` [m/s, down], at the
    /// volume fractions `phi` (one per class).
    pub fn slip_velocities(&self, classes: &[Class], phi: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; classes.len()];
        self.slip_velocities_into(classes, phi, &mut u);
        u
    }

    /// [`Model::slip_velocities`] into `out`, without allocating.
    pub fn slip_velocities_into(&self, classes: &[Class], phi: &[f64], out: &mut [f64]) {
        assert_eq!(classes.len(), out.len());
        let total: f64 = phi.iter().sum();
        let rho_mix = self.mixture_density(classes, phi);
        let f = self.law.inverse_hindrance(total);
        for (o, c) in out.iter_mut().zip(classes) {
            *o = self.slip_with(c, rho_mix, f);
        }
    }

    /// Slip of one class relative to the fluid [m/s, down] in a suspension of
    /// total solids fraction `phi_total` and mixture density `rho_mix`.
    pub fn slip(&self, c: &Class, phi_total: f64, rho_mix: f64) -> f64 {
        self.slip_with(c, rho_mix, self.law.inverse_hindrance(phi_total))
    }

    /// Slip for a given `1/H` factor.
    fn slip_with(&self, c: &Class, rho_mix: f64, inverse_hindrance: f64) -> f64 {
        let u = self.gravity * c.diameter * c.diameter * (c.density - rho_mix) * inverse_hindrance
            / (18.0 * self.viscosity);
        match self.drag {
            Drag::Stokes => u,
            Drag::SchillerNaumann => self.schiller_naumann_slip(u, c.diameter),
        }
    }

    /// Solves `u (1 + 0.15 Re(u)^0.687) = u_stokes`, `Re = ρf |u| d / μ`, by
    /// Newton from `u_stokes` (monotone: the left side is convex in |u|).
    fn schiller_naumann_slip(&self, u_stokes: f64, d: f64) -> f64 {
        let a = self.liquid_density * d / self.viscosity;
        let target = u_stokes.abs();
        let mut u = target;
        for _ in 0..50 {
            let re = a * u;
            let g = u * (1.0 + 0.15 * re.powf(0.687)) - target;
            let dg = 1.0 + 0.15 * 1.687 * re.powf(0.687);
            let next = u - g / dg;
            if (next - u).abs() <= 1e-15 * target {
                u = next;
                break;
            }
            u = next;
        }
        u.copysign(u_stokes)
    }

    /// Lab-frame velocity of each class in a closed vessel, `wi = ui − Σ φj uj`
    /// [m/s, down].
    pub fn settling_velocities(&self, classes: &[Class], phi: &[f64]) -> Vec<f64> {
        let mut w = vec![0.0; classes.len()];
        self.settling_velocities_into(classes, phi, &mut w);
        w
    }

    /// [`Model::settling_velocities`] into `out`, without allocating.
    pub fn settling_velocities_into(&self, classes: &[Class], phi: &[f64], out: &mut [f64]) {
        self.slip_velocities_into(classes, phi, out);
        let back: f64 = out.iter().zip(phi).map(|(u, p)| u * p).sum();
        for w in out.iter_mut() {
            *w -= back;
        }
    }

    /// Lab-frame fluid velocity `wf = −Σ φj uj` [m/s, down; negative: it rises].
    pub fn fluid_velocity(&self, classes: &[Class], phi: &[f64]) -> f64 {
        let u = self.slip_velocities(classes, phi);
        -u.iter().zip(phi).map(|(u, p)| u * p).sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Liquid of Davis, Herbolzheimer & Acrivos (1982), reference/targets.md.
    fn davis(law: Law) -> Model {
        Model {
            liquid_density: 992.0,
            viscosity: 0.0667,
            gravity: 9.81,
            law,
            drag: Drag::Stokes,
        }
    }

    const SMALL: Class = Class {
        diameter: 137.5e-6,
        density: 2440.0,
    };
    const LARGE: Class = Class {
        diameter: 198e-6,
        density: 2990.0,
    };

    #[test]
    fn stokes_velocities_of_the_davis_mid_sieve_sizes() {
        // targets.md: 0.2237 / 0.6400 mm/s (computed, mid sizes 137.5 / 198 µm).
        let m = davis(Law::Exponent(4.65));
        assert!((m.stokes_velocity(&SMALL) * 1e3 - 0.2237).abs() < 0.5e-4);
        assert!((m.stokes_velocity(&LARGE) * 1e3 - 0.6400).abs() < 0.5e-4);
    }

    #[test]
    fn one_class_is_richardson_zaki_with_exponent_n() {
        for n in [2.0, 4.65, 6.0] {
            let m = davis(Law::Exponent(n));
            for phi in [0.0, 0.01, 0.1, 0.3] {
                let w = m.settling_velocities(&[LARGE], &[phi])[0];
                let expected = m.stokes_velocity(&LARGE) * (1.0 - phi).powf(n);
                assert_relative_eq!(w, expected, max_relative = 1e-13);
            }
        }
    }

    #[test]
    fn dilute_limit_is_stokes() {
        for law in [
            Law::Exponent(4.65),
            Law::Solver(Hindrance::GidaspowEttehadieh),
            Law::Solver(Hindrance::RichardsonZaki),
            Law::Solver(Hindrance::BarneaMizrahi),
        ] {
            let m = davis(law);
            let w = m.settling_velocities(&[SMALL, LARGE], &[0.0, 0.0]);
            assert_relative_eq!(w[0], m.stokes_velocity(&SMALL), max_relative = 1e-14);
            assert_relative_eq!(w[1], m.stokes_velocity(&LARGE), max_relative = 1e-14);
        }
    }

    #[test]
    fn zero_net_volume_flux() {
        // Σ φi wi + (1 − φ) wf = 0 in a closed vessel.
        for law in [Law::Exponent(4.65), Law::Solver(Hindrance::BarneaMizrahi)] {
            let m = davis(law);
            let phi = [0.03, 0.01];
            let w = m.settling_velocities(&[SMALL, LARGE], &phi);
            let wf = m.fluid_velocity(&[SMALL, LARGE], &phi);
            let flux = phi[0] * w[0] + phi[1] * w[1] + (1.0 - 0.04) * wf;
            assert!(flux.abs() < 1e-16, "net volume flux {flux}");
        }
    }

    #[test]
    fn solver_hindrances_are_mlb_with_their_exponents() {
        // H = θf^−2.65 ⇒ n = 4.65; H = θf^−4 ⇒ n = 6 (module doc: the map).
        let classes = [SMALL, LARGE];
        let phi = [0.03, 0.01];
        for (h, n) in [
            (Hindrance::GidaspowEttehadieh, 4.65),
            (Hindrance::RichardsonZaki, 6.0),
            (Hindrance::None, 2.0),
        ] {
            assert_eq!(Law::Solver(h).exponent(), Some(n));
            let a = davis(Law::Solver(h)).settling_velocities(&classes, &phi);
            let b = davis(Law::Exponent(n)).settling_velocities(&classes, &phi);
            assert_relative_eq!(a[0], b[0], max_relative = 1e-12);
            assert_relative_eq!(a[1], b[1], max_relative = 1e-12);
            assert_relative_eq!(
                Law::Solver(h).effective_exponent(0.04),
                n,
                max_relative = 1e-12
            );
        }
        assert_eq!(Law::Solver(Hindrance::BarneaMizrahi).exponent(), None);
    }

    #[test]
    fn slip_balances_the_solver_particle_momentum_equation() {
        // 0 = Dp (uf − up) − ∇p/ρp + g with −∂p/∂z = ρmix g (z down: ∇p/ρp = −ρmix g/ρp).
        let classes = [SMALL, LARGE];
        let phi = [0.03, 0.01];
        for h in [
            Hindrance::GidaspowEttehadieh,
            Hindrance::RichardsonZaki,
            Hindrance::BarneaMizrahi,
        ] {
            let m = davis(Law::Solver(h));
            let u = m.slip_velocities(&classes, &phi);
            let rho_mix = m.mixture_density(&classes, &phi);
            for (c, u) in classes.iter().zip(&u) {
                let dp = crate::models::drag::drag_per_mass(
                    h,
                    m.liquid_density,
                    m.viscosity,
                    c.density,
                    c.diameter / 2.0,
                    0.0,
                    1.0 - 0.04,
                );
                // Down positive: drag −Dp u, pressure −ρmix g/ρp, gravity +g.
                let residual = -dp * u - rho_mix * m.gravity / c.density + m.gravity;
                assert!(residual.abs() < 1e-12 * m.gravity, "{h:?}: {residual}");
            }
        }
    }

    #[test]
    fn schiller_naumann_slip_solves_the_finite_re_balance() {
        let mut m = davis(Law::Exponent(4.65));
        let stokes = m.slip_velocities(&[LARGE], &[0.0])[0];
        m.drag = Drag::SchillerNaumann;
        let u = m.slip_velocities(&[LARGE], &[0.0])[0];
        let re = m.liquid_density * u * LARGE.diameter / m.viscosity;
        assert_relative_eq!(
            u * (1.0 + 0.15 * re.powf(0.687)),
            stokes,
            max_relative = 1e-13
        );
        // Re ≈ 2e−3 here: the correction is 0.1–0.3 %.
        assert!(u < stokes && u > 0.997 * stokes);
    }
}
