//! Interparticle normal stress, Harris & Crighton form (method.md E12):
//! `τp = Ps θp^β / max(θcp − θp, ε (1 − θp))` [Pa].

use crate::scene::StressSpec;

/// `tp^β`: repeated multiplication when β is a small whole number (every
/// case here has β = 3), the libm power otherwise. The products differ from
/// `powf` by at most a couple of ulps; the power was a fifth of the CI
/// hopper's run time (the packing solve evaluates τ a few times per cell and
/// Newton iteration, in [`inverse`] most of all).
#[inline(always)]
fn power(tp: f64, beta: f64) -> f64 {
    if beta == 3.0 {
        tp * tp * tp
    } else if beta == beta.trunc() && beta.abs() <= 16.0 {
        tp.powi(beta as i32)
    } else {
        tp.powf(beta)
    }
}

/// Particle normal stress τp [Pa] at solids fraction `theta_p`.
#[inline]
pub fn stress(s: &StressSpec, theta_p: f64) -> f64 {
    let tp = theta_p.clamp(0.0, 1.0 - 1e-12);
    s.ps * power(tp, s.beta) / (s.theta_cp - tp).max(s.epsilon * (1.0 - tp))
}

/// dτp/dθp [Pa] (analytic, on the branch below close pack; on the floor
/// branch the derivative of the floored expression).
#[inline]
pub fn stress_derivative(s: &StressSpec, theta_p: f64) -> f64 {
    let tp = theta_p.clamp(1e-12, 1.0 - 1e-12);
    derivative_from(s, tp, s.ps * power(tp, s.beta))
}

/// dτp/dθp at a clamped `tp` from its numerator `num` = Ps tp^β.
#[inline]
fn derivative_from(s: &StressSpec, tp: f64, num: f64) -> f64 {
    let dnum = s.beta * num / tp;
    let a = s.theta_cp - tp;
    let b = s.epsilon * (1.0 - tp);
    if a >= b {
        dnum / a + num / (a * a)
    } else {
        dnum / b + num * s.epsilon / (b * b)
    }
}

/// The solids fraction at which the stress is `tau` [Pa] (the inverse of
/// [`stress`], which is continuous and strictly increasing on [0, 1)).
///
/// On each branch of the denominator `den(θ) = a0 − a1 θ` (`θcp − θ`, or
/// the floor `ε (1 − θ)` from `θs = (θcp − ε)/(1 − ε)` up) the root is that
/// of `g(θ) = Ps θ^β − τ den(θ)`, increasing and convex for β ≥ 1 and free of
/// the pole: Newton's method on it from `guess`, safeguarded by bisection
/// within the branch's bracket, converges in a few steps with one division
/// each. (Before 2026-12-20 Newton ran on `τ(θ) − τ` itself, with several
/// divisions a step, and its convergence test came after the bracket's, so
/// that a zero step at the root fell back to bisection: 40–50 iterations a
/// call where 3–6 do.)
pub fn inverse(s: &StressSpec, tau: f64, guess: f64) -> f64 {
    inverse_counted(s, tau, guess).0
}

/// [`inverse`] and the number of Newton/bisection steps it took.
fn inverse_counted(s: &StressSpec, tau: f64, guess: f64) -> (f64, usize) {
    if tau <= 0.0 {
        return (0.0, 0);
    }
    let top = 1.0 - 1e-12;
    let ts = ((s.theta_cp - s.epsilon) / (1.0 - s.epsilon)).clamp(0.0, top);
    let (mut lo, mut hi, a0, a1) = if tau <= stress(s, ts) {
        (0.0f64, ts, s.theta_cp, 1.0)
    } else {
        if tau >= stress(s, top) {
            return (top, 0);
        }
        (ts, top, s.epsilon, s.epsilon)
    };
    let mut x = guess.clamp(lo, hi);
    for it in 1..=100 {
        let p = s.ps * power(x, s.beta);
        let f = p - tau * (a0 - a1 * x);
        if f == 0.0 {
            return (x, it);
        }
        if f > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        // g' = β Ps θ^(β−1) + τ a1 (β Ps θ^β / θ; at θ = 0 the τ term alone).
        let d = if x > 0.0 { s.beta * p / x } else { 0.0 } + tau * a1;
        let mut xn = x - f / d;
        // Converged: the step is at round-off. Tested before the bracket,
        // since at the root f is round-off of either sign and the last
        // bracket end may be x itself (a step of zero then fell back to
        // bisection, tens of halvings down to 1e-15).
        if (xn - x).abs() <= 1e-15 * x.max(1e-3) {
            return (xn.clamp(lo, hi), it);
        }
        if !(xn > lo && xn < hi) {
            xn = 0.5 * (lo + hi);
        }
        if hi - lo <= 1e-15 {
            return (xn, it);
        }
        x = xn;
    }
    (x, 100)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The stress constants of the unit tests (Ps 10 Pa, β 3, θcp 0.6, ε 1e-7).
    pub(crate) fn spec() -> StressSpec {
        StressSpec {
            ps: 10.0,
            beta: 3.0,
            theta_cp: 0.6,
            epsilon: 1e-7,
            one_sided: false,
            realised_operator: false,
        }
    }

    #[test]
    fn finite_at_and_above_close_pack() {
        let s = spec();
        for tp in [0.0, 0.3, 0.599, 0.6, 0.62, 0.7, 0.99, 1.0] {
            let t = stress(&s, tp);
            assert!(t.is_finite() && t >= 0.0, "{tp} -> {t}");
            assert!(stress_derivative(&s, tp).is_finite());
        }
        // At close pack the floor gives Ps θ^β / (ε (1 − θ)).
        approx::assert_relative_eq!(
            stress(&s, 0.6),
            10.0 * 0.216 / (1e-7 * 0.4),
            max_relative = 1e-12
        );
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let s = spec();
        for tp in [0.05, 0.3, 0.55, 0.59] {
            let h = 1e-7;
            let fd = (stress(&s, tp + h) - stress(&s, tp - h)) / (2.0 * h);
            approx::assert_relative_eq!(stress_derivative(&s, tp), fd, max_relative = 1e-5);
        }
    }

    #[test]
    fn inverse_recovers_the_fraction_on_both_branches() {
        for beta in [3.0, 2.0, 2.5] {
            let s = StressSpec { beta, ..spec() };
            for tp in [1e-4, 0.05, 0.3, 0.55, 0.599, 0.59999, 0.6, 0.65, 0.9] {
                let tau = stress(&s, tp);
                for guess in [0.0, 0.3, tp, 0.62, 0.99] {
                    let back = inverse(&s, tau, guess);
                    approx::assert_relative_eq!(stress(&s, back), tau, max_relative = 1e-9);
                    approx::assert_relative_eq!(back, tp, max_relative = 1e-9);
                }
            }
        }
        assert_eq!(inverse(&spec(), 0.0, 0.4), 0.0);
    }

    #[test]
    fn whole_powers_match_the_libm_power() {
        for beta in [1.0, 2.0, 3.0, 4.0, 7.0, 2.5, 3.3] {
            for tp in [1e-6, 0.01, 0.3, 0.59, 0.6, 0.9, 1.0] {
                approx::assert_relative_eq!(power(tp, beta), tp.powf(beta), max_relative = 1e-15);
            }
        }
    }

    /// Newton converges in a handful of steps from a guess near the root
    /// (the previous step's θ, as the packing solve gives it), on both
    /// branches: at most 8 steps, where the earlier version took 40–50.
    #[test]
    fn inverse_takes_a_few_steps_from_a_near_guess() {
        let s = spec();
        for tp in [0.05, 0.3, 0.5, 0.58, 0.595, 0.599, 0.5999, 0.6, 0.61, 0.9] {
            for change in [1e-6, 1e-3, 0.1] {
                let tau = stress(&s, tp) * (1.0 + change);
                for dg in [0.0, 1e-6, -1e-6, 1e-3, -1e-3] {
                    let (back, its) = inverse_counted(&s, tau, tp + dg);
                    assert!(
                        its <= 8,
                        "θ {tp}, τ × (1 + {change}), guess +{dg}: {its} steps"
                    );
                    approx::assert_relative_eq!(stress(&s, back), tau, max_relative = 1e-9);
                }
            }
        }
    }

    #[test]
    fn monotone_increasing() {
        let s = spec();
        let mut last = -1.0;
        for i in 0..1000 {
            let t = stress(&s, i as f64 * 0.001);
            assert!(t >= last);
            last = t;
        }
    }
}
