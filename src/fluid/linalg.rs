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
        .with_min_len(MIN_LEN)
        .zip(x.par_iter())
        .for_each(|(yi, xi)| *yi += alpha * xi);
}

/// Shortest piece an element-wise parallel loop is split into: below it the
/// hand-off to another thread costs more than the work (a settling column
/// of 40 cells ran its CG slower on two threads than on one).
pub const MIN_LEN: usize = 1024;

/// Work vectors of [`pcg`].
#[derive(Debug, Default, Clone)]
pub struct PcgWork {
    r: Vec<f64>,
    z: Vec<f64>,
    s: Vec<f64>,
    q: Vec<f64>,
    pub red: Reducer,
}

impl PcgWork {
    pub fn new(n: usize) -> Self {
        PcgWork {
            r: vec![0.0; n],
            z: vec![0.0; n],
            s: vec![0.0; n],
            q: vec![0.0; n],
            red: Reducer::default(),
        }
    }
}

/// How a [`pcg`] solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PcgOutcome {
    pub iterations: usize,
    /// ‖r‖ / ‖b‖ at the end (0 when b = 0).
    pub residual: f64,
    /// ‖b‖: zero or non-finite stops the solve before the first iteration.
    pub bnorm: f64,
    pub converged: bool,
    /// sᵀA s ≤ 0: the operator is not positive definite on the search
    /// direction (or the residual is at round-off); `residual` says how far it got.
    pub breakdown: bool,
}

/// Preconditioned conjugate gradients, the one solver of the pressure
/// correction (multigrid-preconditioned) and of the implicit particle
/// stress (Jacobi): solves A x = b
/// from x = 0, `apply(s, q)` writing q = A s and `precond(r, z)` z = M⁻¹ r,
/// until ‖r‖/‖b‖ ≤ `tol` or `max_iter` iterations. The reductions are
/// [`Reducer`]'s, so the iterates are the same bits for any thread count.
pub fn pcg<A, P>(
    mut apply: A,
    mut precond: P,
    b: &[f64],
    x: &mut [f64],
    w: &mut PcgWork,
    tol: f64,
    max_iter: usize,
) -> PcgOutcome
where
    A: FnMut(&[f64], &mut [f64]),
    P: FnMut(&[f64], &mut [f64]),
{
    x.par_iter_mut()
        .with_min_len(MIN_LEN)
        .for_each(|v| *v = 0.0);
    let bnorm = w.red.dot(b, b).sqrt();
    let mut out = PcgOutcome {
        iterations: 0,
        residual: 0.0,
        bnorm,
        converged: bnorm == 0.0,
        breakdown: false,
    };
    if bnorm == 0.0 || !bnorm.is_finite() {
        return out;
    }
    out.residual = 1.0;
    let PcgWork { r, z, s, q, red } = w;
    r.copy_from_slice(b);
    precond(r, z);
    s.copy_from_slice(z);
    let mut rz = red.dot(r, z);
    for it in 1..=max_iter {
        apply(s, q);
        let sq = red.dot(s, q);
        out.iterations = it;
        if sq <= 0.0 {
            out.residual = red.dot(r, r).sqrt() / bnorm;
            out.breakdown = true;
            return out;
        }
        let alpha = rz / sq;
        axpy(alpha, s, x);
        axpy(-alpha, q, r);
        out.residual = red.dot(r, r).sqrt() / bnorm;
        if out.residual <= tol {
            out.converged = true;
            return out;
        }
        if it == max_iter {
            return out;
        }
        precond(r, z);
        let rz_new = red.dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        s.par_iter_mut()
            .with_min_len(MIN_LEN)
            .zip(z.par_iter())
            .for_each(|(s, z)| *s = z + beta * *s);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1-D Laplacian plus a diagonal: CG reaches the exact solution.
    #[test]
    fn pcg_solves_a_diagonally_shifted_laplacian() {
        let n = 50;
        let apply = |x: &[f64], y: &mut [f64]| {
            for i in 0..n {
                let l = if i > 0 { x[i - 1] } else { 0.0 };
                let r = if i + 1 < n { x[i + 1] } else { 0.0 };
                y[i] = 3.0 * x[i] - l - r;
            }
        };
        let want: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin()).collect();
        let mut b = vec![0.0; n];
        apply(&want, &mut b);
        let mut x = vec![1.0; n];
        let mut w = PcgWork::new(n);
        let out = pcg(
            apply,
            |r: &[f64], z: &mut [f64]| z.iter_mut().zip(r).for_each(|(z, r)| *z = r / 3.0),
            &b,
            &mut x,
            &mut w,
            1e-12,
            200,
        );
        assert!(out.converged && !out.breakdown, "{out:?}");
        for (a, e) in x.iter().zip(&want) {
            assert!((a - e).abs() < 1e-10, "{a} vs {e}");
        }
        // b = 0: nothing to do, x = 0.
        let out = pcg(
            apply,
            |_: &[f64], _: &mut [f64]| {},
            &vec![0.0; n],
            &mut x,
            &mut w,
            1e-12,
            5,
        );
        assert_eq!(out.iterations, 0);
        assert!(out.converged && x.iter().all(|v| *v == 0.0));
    }
}
