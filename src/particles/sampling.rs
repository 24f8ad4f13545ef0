//! Drawing particle diameters from a size distribution and placing parcels
//! in fill regions.
//!
//! Every distribution is turned into a tabulated cumulative distribution of
//! diameter in the basis the parcels need: parcels that carry equal solids
//! volume draw diameters by volume, parcels that carry an equal number of
//! particles draw by number. Converting between the two weights the density
//! by d³ (or d⁻³).

use crate::scene::{Basis, SizeDistribution};

/// Points of the tabulated cumulative distribution.
const TABLE_POINTS: usize = 4097;

/// A diameter sampler: inverse-CDF lookup in a table.
#[derive(Debug, Clone)]
pub struct DiameterSampler {
    /// Diameters at which the cdf is tabulated (increasing) [m].
    d: Vec<f64>,
    /// Cumulative fraction at `d`, from 0 to 1.
    cdf: Vec<f64>,
}

fn std_normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp()
}

impl DiameterSampler {
    /// Builds the sampler for `dist` in the basis `want`.
    pub fn new(dist: &SizeDistribution, want: Basis) -> Self {
        let (lo, hi, basis, pdf): (f64, f64, Basis, Box<dyn Fn(f64) -> f64>) = match dist {
            SizeDistribution::Fixed { diameter } => {
                return DiameterSampler {
                    d: vec![*diameter, *diameter],
                    cdf: vec![0.0, 1.0],
                };
            }
            SizeDistribution::Uniform { min, max, basis } => {
                (*min, *max, *basis, Box::new(|_| 1.0))
            }
            SizeDistribution::Normal {
                mean,
                std_dev,
                min,
                max,
                basis,
            } => {
                let (m, s) = (*mean, *std_dev);
                (
                    *min,
                    *max,
                    *basis,
                    Box::new(move |d| std_normal_pdf((d - m) / s)),
                )
            }
            SizeDistribution::LogNormal {
                median,
                geometric_std,
                min,
                max,
                basis,
            } => {
                let (m, s) = (median.ln(), geometric_std.ln());
                (
                    *min,
                    *max,
                    *basis,
                    Box::new(move |d: f64| std_normal_pdf((d.ln() - m) / s) / d),
                )
            }
            SizeDistribution::Sieve { points, basis } => {
                let pts = points.clone();
                let lo = pts[0].0;
                let hi = pts[pts.len() - 1].0;
                // Piecewise-constant density between sieve points.
                let pdf = move |d: f64| {
                    for w in pts.windows(2) {
                        if d >= w[0].0 && d <= w[1].0 {
                            return (w[1].1 - w[0].1) / (w[1].0 - w[0].0);
                        }
                    }
                    0.0
                };
                (lo, hi, *basis, Box::new(pdf))
            }
        };
        let n = TABLE_POINTS;
        let mut d = Vec::with_capacity(n);
        let mut cdf = Vec::with_capacity(n);
        let step = (hi - lo) / (n - 1) as f64;
        let weight = |x: f64| -> f64 {
            let f = pdf(x);
            match (basis, want) {
                (Basis::Number, Basis::Volume) => f * x * x * x,
                (Basis::Volume, Basis::Number) => f / (x * x * x),
                _ => f,
            }
        };
        let mut acc = 0.0;
        d.push(lo);
        cdf.push(0.0);
        for i in 1..n {
            let a = lo + (i - 1) as f64 * step;
            let b = lo + i as f64 * step;
            // Midpoint rule per interval (exact for the piecewise-constant sieve).
            acc += weight(0.5 * (a + b)) * step;
            d.push(b);
            cdf.push(acc);
        }
        for c in cdf.iter_mut() {
            *c /= acc;
        }
        DiameterSampler { d, cdf }
    }

    /// Diameter at cumulative fraction `u` in [0, 1).
    pub fn sample(&self, u: f64) -> f64 {
        let i = self
            .cdf
            .partition_point(|&c| c <= u)
            .clamp(1, self.cdf.len() - 1);
        let (c0, c1) = (self.cdf[i - 1], self.cdf[i]);
        let t = if c1 > c0 { (u - c0) / (c1 - c0) } else { 0.5 };
        self.d[i - 1] + t * (self.d[i] - self.d[i - 1])
    }

    /// Mean of d^k under the sampler's distribution (for diagnostics).
    pub fn moment(&self, k: i32) -> f64 {
        let mut m = 0.0;
        for i in 1..self.d.len() {
            let dm = 0.5 * (self.d[i] + self.d[i - 1]);
            m += dm.powi(k) * (self.cdf[i] - self.cdf[i - 1]);
        }
        if self.d.len() == 2 && self.d[0] == self.d[1] {
            return self.d[0].powi(k);
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_number_sampler_is_uniform() {
        let s = DiameterSampler::new(
            &SizeDistribution::Uniform {
                min: 1.0,
                max: 2.0,
                basis: Basis::Number,
            },
            Basis::Number,
        );
        approx::assert_relative_eq!(s.sample(0.25), 1.25, max_relative = 1e-9);
        approx::assert_relative_eq!(s.moment(1), 1.5, max_relative = 1e-9);
    }

    #[test]
    fn volume_basis_weights_by_d_cubed() {
        // Uniform by number on [1,2]: volume-weighted mean = ∫d⁴/∫d³ = (31/5)/(15/4).
        let s = DiameterSampler::new(
            &SizeDistribution::Uniform {
                min: 1.0,
                max: 2.0,
                basis: Basis::Number,
            },
            Basis::Volume,
        );
        approx::assert_relative_eq!(
            s.moment(1),
            (31.0 / 5.0) / (15.0 / 4.0),
            max_relative = 1e-6
        );
    }

    #[test]
    fn sieve_reproduces_its_table() {
        let pts = vec![(0.2e-3, 0.0), (0.3e-3, 0.4), (0.6e-3, 1.0)];
        let s = DiameterSampler::new(
            &SizeDistribution::Sieve {
                points: pts,
                basis: Basis::Volume,
            },
            Basis::Volume,
        );
        approx::assert_relative_eq!(s.sample(0.4), 0.3e-3, max_relative = 1e-6);
        approx::assert_relative_eq!(s.sample(0.7), 0.45e-3, max_relative = 1e-6);
    }

    #[test]
    fn lognormal_median() {
        let s = DiameterSampler::new(
            &SizeDistribution::LogNormal {
                median: 1e-4,
                geometric_std: 1.5,
                min: 1e-5,
                max: 1e-3,
                basis: Basis::Number,
            },
            Basis::Number,
        );
        approx::assert_relative_eq!(s.sample(0.5), 1e-4, max_relative = 1e-3);
    }
}
