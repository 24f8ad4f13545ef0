//! Interface detection in a vertical volume-fraction profile, and the fit of
//! an interface's fall speed. One rule for the solver's monitors, for the
//! Kynch theory ([`super::kynch::Kynch::profile_at`]) and for other codes'
//! outputs, so that all three are measured the same way.
//!
//! Input is a profile `φ(z)` at sample heights `z` increasing from bottom to
//! top, as the `VolumeFractionLine` monitor writes it ([`line_heights`] gives
//! its heights).
//!
//! # Rule
//!
//! * **Front of a species** ([`detect_front`]): the height where `φ` falls
//!   through half of the plateau concentration below it, scanning from the top
//!   down. The crossing is the first sample, from the top, that is at or above
//!   the level *and* is followed downward by `persist − 1` more samples at or
//!   above it (so a single noisy sample — a stray parcel in clear liquid —
//!   does not trip it); the height is interpolated linearly between that
//!   sample and the one above it, which is below the level by construction.
//!   Samples that run out at the bottom are accepted if all remaining ones
//!   are above the level.
//! * **Plateau** ([`Plateau`]): either given (the species' initial
//!   concentration, known to every user of the rule), or refined: a first
//!   detection at half of a reference, then the median of the samples in a
//!   band `[z* − gap − width, z* − gap]` below it, then the detection again at
//!   half of that median. The median ignores single noisy samples; the gap
//!   keeps the band out of the smeared front.
//! * **Upper interface** (clear liquid / small only): the front of the small
//!   species. **Lower interface** (small only / mixture): the front of the
//!   large species, whose plateau is the initial concentration (the mixture
//!   zone keeps the initial composition). Once a front has reached the
//!   sediment, the same rule finds the sediment top instead; the fit window
//!   must end before that.
//! * **Sediment top** ([`sediment_top`]): the first persistent crossing from
//!   the top of the *total* φ through `(φsuspension + φsediment)/2`, with
//!   `φsediment` the packing of the sediment (θcp, or the median of the
//!   bottom samples) and `φsuspension` the total concentration above it.
//! * **Speed** ([`fit_speed`]): least-squares line through the detected
//!   heights over a window of time where the interface is straight
//!   ([`Window`]); the recommended window is from 10 % to 70 % of the drop
//!   from the initial height to where the front ends (the sediment it meets),
//!   which leaves out the start (fronts still forming from sharp) and the
//!   end (front merging with the rising sediment).

/// Heights of the `points` samples of a `VolumeFractionLine` from `z_start`
/// to `z_end` (equally spaced, both ends included; one point: the midpoint),
/// as the solver's monitor places them.
pub fn line_heights(z_start: f64, z_end: f64, points: usize) -> Vec<f64> {
    (0..points)
        .map(|i| {
            let t = if points > 1 {
                i as f64 / (points - 1) as f64
            } else {
                0.5
            };
            z_start + t * (z_end - z_start)
        })
        .collect()
}

/// Median of `values` (mean of the two middle ones for an even count);
/// `None` when empty. NaN values are ignored.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// A crossing found by [`crossing_from_top`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Interpolated height of the crossing [m].
    pub height: f64,
    /// Index of the highest sample of the persistent run at or above the level.
    pub index: usize,
}

/// First persistent crossing of `level`, scanning `phi` from the top
/// (last sample) down; see the module doc for the rule. `persist` ≥ 1 is the
/// number of consecutive samples that must be at or above the level. Returns
/// the top height if the top sample already starts such a run, and `None` if
/// no run exists (the species is below the level everywhere).
///
/// Panics if `z` and `phi` differ in length.
pub fn crossing_from_top(z: &[f64], phi: &[f64], level: f64, persist: usize) -> Option<Crossing> {
    assert_eq!(z.len(), phi.len(), "heights and values differ in length");
    let persist = persist.max(1);
    let n = phi.len();
    for i in (0..n).rev() {
        if phi[i] < level {
            continue;
        }
        let lowest = i.saturating_sub(persist - 1);
        if (lowest..=i).all(|j| phi[j] >= level) {
            let height = if i + 1 < n {
                // phi[i + 1] < level: otherwise i + 1 would have been found first.
                let (a, b) = (phi[i], phi[i + 1]);
                let t = if a > b { (a - level) / (a - b) } else { 0.0 };
                z[i] + t * (z[i + 1] - z[i])
            } else {
                z[i]
            };
            return Some(Crossing { height, index: i });
        }
    }
    None
}

/// How the plateau concentration under a front is found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plateau {
    /// This concentration (e.g. the species' initial volume fraction).
    Given(f64),
    /// Detect at half of `reference`, take the median of the samples in
    /// `[z* − gap − width, z* − gap]` [m] below that front `z*`, detect again
    /// at half of the median (if the band holds no sample, `reference` stays).
    MedianBelow {
        reference: f64,
        gap: f64,
        width: f64,
    },
}

/// The front detection rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rule {
    pub plateau: Plateau,
    /// Consecutive samples at or above the level needed for a crossing (≥ 1;
    /// 3 ignores isolated noisy samples).
    pub persist: usize,
}

impl Rule {
    /// Half of the given plateau `phi0`, persistence 3.
    pub fn given(phi0: f64) -> Self {
        Rule {
            plateau: Plateau::Given(phi0),
            persist: 3,
        }
    }
}

/// A detected front.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Front {
    /// Height of the front [m].
    pub height: f64,
    /// Plateau concentration used [-].
    pub plateau: f64,
}

/// Front of a species: where `phi` falls through half of its plateau,
/// scanning from the top (module doc).
pub fn detect_front(z: &[f64], phi: &[f64], rule: &Rule) -> Option<Front> {
    match rule.plateau {
        Plateau::Given(p) => crossing_from_top(z, phi, 0.5 * p, rule.persist).map(|c| Front {
            height: c.height,
            plateau: p,
        }),
        Plateau::MedianBelow {
            reference,
            gap,
            width,
        } => {
            let first = crossing_from_top(z, phi, 0.5 * reference, rule.persist)?;
            let (lo, hi) = (first.height - gap - width, first.height - gap);
            let band: Vec<f64> = z
                .iter()
                .zip(phi)
                .filter(|(z, _)| **z >= lo && **z <= hi)
                .map(|(_, p)| *p)
                .collect();
            let plateau = median(&band).unwrap_or(reference);
            crossing_from_top(z, phi, 0.5 * plateau, rule.persist).map(|c| Front {
                height: c.height,
                plateau,
            })
        }
    }
}

/// Front of a species at each of `times`: `profile(t)` returns its φ at the
/// heights `z` at time `t` (times increasing, so a time-marching source can
/// advance in the closure). Returns the times where a front was found and
/// its heights, ready for [`fit_speed`].
pub fn track_front(
    times: &[f64],
    z: &[f64],
    mut profile: impl FnMut(f64) -> Vec<f64>,
    rule: &Rule,
) -> (Vec<f64>, Vec<f64>) {
    let mut found = (
        Vec::with_capacity(times.len()),
        Vec::with_capacity(times.len()),
    );
    for &t in times {
        if let Some(f) = detect_front(z, &profile(t), rule) {
            found.0.push(t);
            found.1.push(f.height);
        }
    }
    found
}

/// Sediment top: first persistent crossing from the top of the total solids
/// fraction `phi_total` through `(suspension + sediment) / 2` (module doc).
pub fn sediment_top(
    z: &[f64],
    phi_total: &[f64],
    suspension: f64,
    sediment: f64,
    persist: usize,
) -> Option<f64> {
    crossing_from_top(z, phi_total, 0.5 * (suspension + sediment), persist).map(|c| c.height)
}

/// Rules for the three interfaces of a bidisperse suspension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BidisperseRule {
    /// Front of the small species (upper interface).
    pub small: Rule,
    /// Front of the large species (lower interface).
    pub large: Rule,
    /// Total concentration of the suspension above the sediment [-].
    pub suspension: f64,
    /// Concentration of the sediment [-] (θcp or measured).
    pub sediment: f64,
    /// Persistence of the sediment-top crossing.
    pub sediment_persist: usize,
}

/// The interfaces found in one bidisperse profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interfaces {
    /// Clear liquid / small only.
    pub upper: Option<Front>,
    /// Small only / mixture.
    pub lower: Option<Front>,
    /// Top of the sediment [m].
    pub sediment_top: Option<f64>,
}

/// Upper, lower interface and sediment top of a bidisperse profile.
pub fn bidisperse_interfaces(
    z: &[f64],
    phi_small: &[f64],
    phi_large: &[f64],
    rule: &BidisperseRule,
) -> Interfaces {
    assert_eq!(phi_small.len(), phi_large.len());
    let total: Vec<f64> = phi_small
        .iter()
        .zip(phi_large)
        .map(|(a, b)| a + b)
        .collect();
    Interfaces {
        upper: detect_front(z, phi_small, &rule.small),
        lower: detect_front(z, phi_large, &rule.large),
        sediment_top: sediment_top(
            z,
            &total,
            rule.suspension,
            rule.sediment,
            rule.sediment_persist,
        ),
    }
}

/// Least-squares line `y = slope x + intercept`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    pub slope: f64,
    pub intercept: f64,
    /// Coefficient of determination (1 when `y` is constant and fitted exactly).
    pub r2: f64,
    pub points: usize,
}

/// Least-squares line through `(x, y)`; `None` with fewer than 2 points or
/// no spread in `x`.
pub fn fit_line(x: &[f64], y: &[f64]) -> Option<LineFit> {
    assert_eq!(x.len(), y.len());
    let n = x.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ss_res = (syy - slope * sxy).max(0.0);
    let r2 = if syy > 0.0 { 1.0 - ss_res / syy } else { 1.0 };
    Some(LineFit {
        slope,
        intercept,
        r2,
        points: n,
    })
}

/// Which samples of an interface history enter the speed fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// Every sample.
    All,
    /// Samples with `start ≤ t ≤ end` [s].
    Time { start: f64, end: f64 },
    /// Samples whose drop below the first height `h(t0)` lies between
    /// `from` and `to` (fractions, e.g. 0.1 and 0.7) of the total drop
    /// `h(t0) − bottom`; `bottom` [m] is where the front ends (the sediment
    /// it meets). For a straight front these are the same fractions of the
    /// time it takes to get there.
    Drop { from: f64, to: f64, bottom: f64 },
}

/// Fall speed of an interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedFit {
    /// Fall speed, positive downward [m/s].
    pub speed: f64,
    /// Height of the fitted line at t = 0 [m].
    pub height_at_zero: f64,
    pub r2: f64,
    /// Samples in the window.
    pub points: usize,
    /// First and last time in the window [s].
    pub start: f64,
    pub end: f64,
}

/// Fits a line to `heights(times)` over `window` (pass only the samples
/// where the interface was detected). `None` with fewer than 2 samples in the
/// window.
pub fn fit_speed(times: &[f64], heights: &[f64], window: Window) -> Option<SpeedFit> {
    assert_eq!(
        times.len(),
        heights.len(),
        "times and heights differ in length"
    );
    let first = *heights.first()?;
    let keep = |t: f64, h: f64| match window {
        Window::All => true,
        Window::Time { start, end } => t >= start && t <= end,
        Window::Drop { from, to, bottom } => {
            let total = first - bottom;
            let drop = first - h;
            drop >= from * total && drop <= to * total
        }
    };
    let (t, h): (Vec<f64>, Vec<f64>) = times
        .iter()
        .zip(heights)
        .filter(|(t, h)| keep(**t, **h))
        .map(|(t, h)| (*t, *h))
        .unzip();
    let fit = fit_line(&t, &h)?;
    Some(SpeedFit {
        speed: -fit.slope,
        height_at_zero: fit.intercept,
        r2: fit.r2,
        points: fit.points,
        start: t[0],
        end: t[t.len() - 1],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// tanh front of half-width `w` at `z0` on plateau `p`, plus uniform noise of
    /// amplitude `noise · p` from a fixed seed.
    fn tanh_profile(z: &[f64], z0: f64, w: f64, p: f64, noise: f64, seed: u64) -> Vec<f64> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        z.iter()
            .map(|z| {
                let clean = 0.5 * p * (1.0 - ((z - z0) / w).tanh());
                (clean + noise * p * rng.gen_range(-1.0..1.0)).max(0.0)
            })
            .collect()
    }

    #[test]
    fn line_heights_match_the_monitor_spacing() {
        assert_eq!(line_heights(0.0, 1.0, 5), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        assert_eq!(line_heights(0.0, 1.0, 1), vec![0.5]);
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn clean_tanh_front_is_found_to_interpolation_accuracy() {
        let z = line_heights(0.0, 0.3, 121); // 2.5 mm spacing
        let dz = z[1] - z[0];
        for z0 in [0.05, 0.1234, 0.2] {
            let phi = tanh_profile(&z, z0, 0.01, 0.03, 0.0, 0);
            let f = detect_front(&z, &phi, &Rule::given(0.03)).unwrap();
            assert!((f.height - z0).abs() < 0.1 * dz, "{} vs {z0}", f.height);
        }
    }

    #[test]
    fn noisy_front_is_found_within_a_sample_spacing() {
        let z = line_heights(0.0, 0.3, 121);
        let dz = z[1] - z[0];
        let rule = Rule {
            plateau: Plateau::MedianBelow {
                reference: 0.03,
                gap: 0.03,
                width: 0.05,
            },
            persist: 3,
        };
        for seed in 0..20 {
            let z0 = 0.1 + 0.005 * seed as f64;
            // Noise ±15 % of the plateau, front half-width 2 spacings.
            let mut phi = tanh_profile(&z, z0, 2.0 * dz, 0.031, 0.15, seed);
            // A stray sample far up in the clear liquid, above half the plateau.
            phi[115] = 0.03;
            let f = detect_front(&z, &phi, &rule).unwrap();
            assert!(
                (f.height - z0).abs() < dz,
                "seed {seed}: {} vs {z0}",
                f.height
            );
            assert!((f.plateau - 0.031).abs() < 0.003);
        }
    }

    #[test]
    fn a_single_noisy_sample_trips_persist_1_but_not_persist_3() {
        let z = line_heights(0.0, 1.0, 11);
        let mut phi = vec![0.01; 11];
        for p in phi.iter_mut().skip(5) {
            *p = 0.0;
        }
        phi[8] = 0.02;
        let one = crossing_from_top(&z, &phi, 0.005, 1).unwrap();
        let three = crossing_from_top(&z, &phi, 0.005, 3).unwrap();
        assert!(one.height > 0.8);
        assert!((three.height - 0.45).abs() < 1e-12);
        assert_eq!(crossing_from_top(&z, &[0.0; 11], 0.005, 3), None);
    }

    #[test]
    fn sediment_top_on_a_packed_bed() {
        let z = line_heights(0.0, 0.3, 301);
        let phi: Vec<f64> = z
            .iter()
            .map(|z| if *z < 0.0423 { 0.6 } else { 0.04 })
            .collect();
        let top = sediment_top(&z, &phi, 0.04, 0.6, 3).unwrap();
        assert!((top - 0.0423).abs() < 1e-3);
    }

    #[test]
    fn fit_recovers_a_known_speed() {
        // Front falling at 0.2 mm/s from 0.3 m, detected with noise ±0.5 mm.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let times: Vec<f64> = (0..=100).map(|i| 10.0 * i as f64).collect();
        let heights: Vec<f64> = times
            .iter()
            .map(|t| 0.3 - 2e-4 * t + 5e-4 * rng.gen_range(-1.0..1.0))
            .collect();
        let fit = fit_speed(
            &times,
            &heights,
            Window::Drop {
                from: 0.1,
                to: 0.7,
                bottom: 0.1,
            },
        )
        .unwrap();
        assert!((fit.speed - 2e-4).abs() < 2e-6, "{}", fit.speed);
        assert!(fit.r2 > 0.99);
        // Drop 10–70 % of 0.2 m: t from 100 s to 700 s.
        assert!(fit.start >= 90.0 && fit.end <= 710.0);
        let exact: Vec<f64> = times.iter().map(|t| 0.3 - 2e-4 * t).collect();
        let all = fit_speed(
            &times,
            &exact,
            Window::Time {
                start: 0.0,
                end: 500.0,
            },
        )
        .unwrap();
        approx::assert_relative_eq!(all.speed, 2e-4, max_relative = 1e-10);
        approx::assert_relative_eq!(all.r2, 1.0, max_relative = 1e-12);
        assert_eq!(all.points, 51);
        assert_eq!(fit_speed(&[1.0], &[1.0], Window::All), None);
    }
}
