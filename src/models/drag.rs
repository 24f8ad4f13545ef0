//! Drag per unit particle mass, method.md E8–E11, with the hindrance
//! functions compared by Snider (2007), Table 1.
//!
//! `Dp = Cd · 3 ρf |uf − up| / (8 ρp r)`, `Re = 2 ρf |uf − up| r / μf`,
//! `Cd = (24/Re)(1 + 0.15 Re^0.687) H(θ)` for `Re < 1000`, `0.44 H(θ)` above.
//! Written as `Dp = 9 μ (1 + 0.15 Re^0.687) H / (2 ρp r²)` below Re = 1000 so
//! it is finite when `uf = up`. Units: Dp in 1/s.

use crate::scene::Hindrance;

/// Reynolds number above which Cd is the constant 0.44 (Newton regime).
pub const RE_NEWTON: f64 = 1000.0;

/// Hindrance factor H(θf) multiplying the single-particle drag.
/// `theta_f` is the fluid volume fraction, clamped below at a small value so
/// that the factor stays finite in a fully packed cell.
#[inline]
pub fn hindrance(model: Hindrance, theta_f: f64) -> f64 {
    let tf = theta_f.clamp(THETA_F_MIN, 1.0);
    let tp = 1.0 - tf;
    match model {
        Hindrance::GidaspowEttehadieh => tf.powf(-2.65),
        Hindrance::RichardsonZaki => 1.0 / (tf * tf * tf * tf),
        Hindrance::BarneaMizrahi => (1.0 + tp.cbrt()) / (tf * tf) * (5.0 * tp / (3.0 * tf)).exp(),
        Hindrance::None => 1.0,
    }
}

/// Smallest fluid fraction used in closures [-]: keeps H finite when a cell
/// is over-packed (θp may slightly exceed close pack).
pub const THETA_F_MIN: f64 = 0.2;

/// Particle Reynolds number E10 for radius `r` [m] and slip speed `slip` [m/s].
#[inline]
pub fn reynolds(rho_f: f64, mu_f: f64, r: f64, slip: f64) -> f64 {
    2.0 * rho_f * slip * r / mu_f
}

/// Drag coefficient per unit particle mass Dp [1/s] (E8, E9).
#[inline]
pub fn drag_per_mass(
    model: Hindrance,
    rho_f: f64,
    mu_f: f64,
    rho_p: f64,
    r: f64,
    slip: f64,
    theta_f: f64,
) -> f64 {
    let h = hindrance(model, theta_f);
    let re = reynolds(rho_f, mu_f, r, slip);
    if re < RE_NEWTON {
        9.0 * mu_f * (1.0 + 0.15 * re.powf(0.687)) * h / (2.0 * rho_p * r * r)
    } else {
        0.44 * 3.0 * rho_f * slip * h / (8.0 * rho_p * r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dilute_limit_is_single_particle_stokes() {
        // Stokes: Dp = 18 μ / (ρp d²) = 1/τp.
        let (mu, rho_p, d) = (1e-3, 2500.0, 100e-6);
        let dp = drag_per_mass(
            Hindrance::GidaspowEttehadieh,
            1000.0,
            mu,
            rho_p,
            d / 2.0,
            0.0,
            1.0,
        );
        approx::assert_relative_eq!(dp, 18.0 * mu / (rho_p * d * d), max_relative = 1e-14);
        for m in [
            Hindrance::RichardsonZaki,
            Hindrance::BarneaMizrahi,
            Hindrance::None,
        ] {
            approx::assert_relative_eq!(hindrance(m, 1.0), 1.0, max_relative = 1e-14);
        }
    }

    #[test]
    fn hindrance_values_match_table_1() {
        let tf: f64 = 0.96;
        approx::assert_relative_eq!(hindrance(Hindrance::GidaspowEttehadieh, tf), tf.powf(-2.65));
        approx::assert_relative_eq!(hindrance(Hindrance::RichardsonZaki, tf), tf.powi(-4));
        let tp: f64 = 0.04;
        let bm = (1.0 + tp.powf(1.0 / 3.0)) / (tf * tf) * (5.0 * tp / (3.0 * tf)).exp();
        approx::assert_relative_eq!(
            hindrance(Hindrance::BarneaMizrahi, tf),
            bm,
            max_relative = 1e-12
        );
    }

    #[test]
    fn finite_at_and_beyond_close_pack() {
        for m in [
            Hindrance::GidaspowEttehadieh,
            Hindrance::RichardsonZaki,
            Hindrance::BarneaMizrahi,
        ] {
            for tf in [0.4, 0.3, 0.0, -0.1] {
                assert!(hindrance(m, tf).is_finite());
            }
        }
    }

    #[test]
    fn newton_regime_is_nearly_continuous_at_re_1000() {
        // E9 jumps from 0.4384 to 0.44 at Re = 1000 (0.4 %); check nothing worse.
        let (rho_f, mu, rho_p, r) = (1.2, 1.8e-5, 2500.0, 2e-3);
        let slip = RE_NEWTON * mu / (2.0 * rho_f * r);
        let below = drag_per_mass(
            Hindrance::None,
            rho_f,
            mu,
            rho_p,
            r,
            slip * (1.0 - 1e-9),
            1.0,
        );
        let above = drag_per_mass(
            Hindrance::None,
            rho_f,
            mu,
            rho_p,
            r,
            slip * (1.0 + 1e-9),
            1.0,
        );
        assert!(((above - below) / above).abs() < 5e-3);
    }
}
