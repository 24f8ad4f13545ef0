//! Deterministic parallel reductions and vector kernels: sums are formed
//! over fixed-size blocks and the block sums added in order, so the result
//! is the same bits for any number of threads. The block sums go into a
//! reusable buffer, so no reduction allocates once warmed up.

use rayon::prelude::*;

/// Block length of the deterministic reductions.
const BLOCK: usize = 4096;

/// Reusable scratch for deterministic reductions.
#[derive(Debug, Default, Clone)]
pub struct Reducer {
    parts: Vec<f64>,
}

impl Reducer {
    /// Σ a·b, independent of the thread count.
    pub fn dot(&mut self, a: &[f64], b: &[f64]) -> f64 {
        a.par_chunks(BLOCK)
            .zip(b.par_chunks(BLOCK))
            .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>())
            .collect_into_vec(&mut self.parts);
        self.parts.iter().sum()
    }

    /// Σ a, independent of the thread count.
    pub fn sum(&mut self, a: &[f64]) -> f64 {
        a.par_chunks(BLOCK)
            .map(|x| x.iter().sum::<f64>())
            .collect_into_vec(&mut self.parts);
        self.parts.iter().sum()
    }
}

/// y ← y + α x
pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    y.par_iter_mut()
        .zip(x.par_iter())
        .for_each(|(yi, xi)| *yi += alpha * xi);
}
