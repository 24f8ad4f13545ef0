//! Moving parcels through the domain without ever ending inside a wall.
//!
//! [`Geometry::move_parcel`] takes three paths, cheapest first:
//!
//! 1. **No solid present**: the domain faces are planes; bounces are solved
//!    exactly.
//! 2. **Far from the solids**: if the path length |v| Δt is below the cell's
//!    [`Geometry::wall_clearance`] (a lower bound of the distance from any
//!    point of the cell to any solid), no point of the path can reach a
//!    solid — bounces off domain faces only shorten the path — so the solids
//!    are skipped. (Not when the path wraps through a periodic face: the
//!    bound says nothing about the other side.)
//! 3. **Near the solids**: the path is *sphere traced*: from a point at
//!    conservative distance d the next `max(d, δ)` of the path is sampled
//!    (δ = [`MIN_STEP_FRACTION`](super::MIN_STEP_FRACTION) × the smallest cell
//!    spacing). Every sample is checked: a sample inside a solid means the path
//!    entered it, and bisection between the last open sample and it finds the
//!    entry point to within the contact skin; a sample within the skin whose
//!    distance is falling is a contact if the surface normal faces the motion.
//!    Contacts reflect the velocity (normal restitution `en`, tangential
//!    retention `et`). A *seam* — where two shapes carved out of a solid
//!    abut, the distance touches 0 with open space on both sides — is not a
//!    contact: the test probes for solid just behind the surface. Steps of d
//!    can never cross a surface (d is a lower
//!    bound); steps of δ > d can only cross solids thinner than δ along the
//!    path.
//!
//! **Guarantee.** The parcel ends every move at a sampled point whose
//! distance is > 0 (or where it started), so it never ends inside a solid,
//! at any Δt and speed. The price of the caps below (bounces per move,
//! samples per segment) is that a parcel in a pathological corner may stop
//! short of its full step; it never passes through a wall.

// Per-axis loops read best indexed; `!(x > 0.0)` is meant: NaN must take
// the safe branch.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use super::sdf::{dot, norm};
use super::Geometry;
use crate::scene::Vec3;

/// What happened to a parcel at the walls during one move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallOutcome {
    Inside,
    /// Left through an open boundary.
    Exited,
}

/// Most bounces (solid contacts, face hits, periodic wraps) per move.
const MAX_EVENTS: usize = 16;
/// Most distance samples along one straight segment.
const MAX_SAMPLES: usize = 100_000;
/// |v·n| / |v| below which a parcel in the skin is sliding, not approaching.
const GRAZING: f64 = 1e-9;
/// How many contact skins behind a surface point the seam test probes for
/// solid (solids thinner than this along a path are stepped over).
const PROBE_SKINS: f64 = 4.0;

#[inline]
fn along(x: Vec3, v: Vec3, t: f64) -> Vec3 {
    [x[0] + v[0] * t, x[1] + v[1] * t, x[2] + v[2] * t]
}

/// Result of tracing one straight segment.
enum March {
    /// The whole segment is open; its end point was sampled open, at distance `d_end`.
    Clear { d_end: f64 },
    /// Contact at time `t` (an open point at distance `d`) with outward
    /// normal `n`; `entered` when the path was found to enter the solid just
    /// after.
    Contact {
        t: f64,
        d: f64,
        n: Vec3,
        entered: bool,
    },
    /// Too many samples: stop at the open time `t`.
    Stalled { t: f64 },
}

impl Geometry {
    /// Moves a parcel from `x` by `v Δt`, reflecting it off the domain walls
    /// and the solids with normal restitution `en` and tangential retention
    /// `et` (both in [0, 1]); see the module documentation for the method and
    /// the guarantee that the result never lies inside a solid.
    pub fn move_parcel(
        &self,
        x: &mut Vec3,
        v: &mut Vec3,
        dt: f64,
        en: f64,
        et: f64,
    ) -> WallOutcome {
        if !self.any_present() {
            return self.move_faces_only(x, v, dt, en, et);
        }
        let speed = norm(*v);
        let reach = speed * dt;
        if reach < self.wall_clearance[self.cell_of(*x)] && !self.wraps(*x, *v, dt) {
            return self.move_faces_only(x, v, dt, en, et);
        }
        self.move_traced(x, v, dt, en, et)
    }

    /// Whether the straight path crosses a periodic face (bounces on other
    /// axes only shrink the components along periodic ones).
    fn wraps(&self, x: Vec3, v: Vec3, dt: f64) -> bool {
        (0..3).any(|a| {
            self.periodic[a] && {
                let e = x[a] + v[a] * dt;
                !(e >= self.lo[a] && e < self.hi[a])
            }
        })
    }

    /// Faces of the domain only (no solid can be reached).
    fn move_faces_only(
        &self,
        x: &mut Vec3,
        v: &mut Vec3,
        dt: f64,
        en: f64,
        et: f64,
    ) -> WallOutcome {
        let mut remaining = dt;
        for _ in 0..MAX_EVENTS {
            if !(remaining > 0.0) {
                break;
            }
            let (t_hit, hit) = self.first_face(x, v, remaining, false);
            *x = along(*x, *v, t_hit);
            remaining -= t_hit;
            match hit {
                None => break,
                Some((a, side)) => {
                    if !self.parcel_wall[a][side] {
                        return WallOutcome::Exited;
                    }
                    x[a] = if side == 1 { self.hi[a] } else { self.lo[a] };
                    self.bounce_face(v, a, en, et);
                }
            }
        }
        for a in 0..3 {
            if self.periodic[a] {
                let len = self.hi[a] - self.lo[a];
                let w = self.lo[a] + (x[a] - self.lo[a]).rem_euclid(len);
                x[a] = if w >= self.lo[a] && w < self.hi[a] {
                    w
                } else {
                    self.lo[a]
                };
            } else {
                x[a] = x[a].clamp(self.lo[a], self.hi[a]);
            }
        }
        WallOutcome::Inside
    }

    /// Earliest crossing of a domain face plane within `t_max`: its time and
    /// (axis, side). Periodic planes count only when `with_periodic`.
    fn first_face(
        &self,
        x: &Vec3,
        v: &Vec3,
        t_max: f64,
        with_periodic: bool,
    ) -> (f64, Option<(usize, usize)>) {
        let mut t_hit = t_max;
        let mut hit = None;
        for a in 0..3 {
            if (self.periodic[a] && !with_periodic) || v[a] == 0.0 {
                continue;
            }
            let (side, plane) = if v[a] > 0.0 {
                (1, self.hi[a])
            } else {
                (0, self.lo[a])
            };
            let t = ((plane - x[a]) / v[a]).max(0.0);
            if t < t_hit {
                t_hit = t;
                hit = Some((a, side));
            }
        }
        (t_hit, hit)
    }

    fn bounce_face(&self, v: &mut Vec3, a: usize, en: f64, et: f64) {
        v[a] *= -en;
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        v[b] *= et;
        v[c] *= et;
    }

    /// The full tracing path (3. in the module documentation).
    pub(super) fn move_traced(
        &self,
        x: &mut Vec3,
        v: &mut Vec3,
        dt: f64,
        en: f64,
        et: f64,
    ) -> WallOutcome {
        // The distance at the current position, and its normal when known
        // (after a contact), carried from event to event.
        let mut d_x = self.solid_distance(*x);
        if d_x <= 0.0 {
            if !self.rescue(x, v) {
                // Started inside and could not be pushed out: stay put.
                return WallOutcome::Inside;
            }
            d_x = self.solid_distance(*x);
        }
        let mut n_x: Option<Vec3> = None;
        let mut remaining = dt;
        for _ in 0..MAX_EVENTS {
            if !(remaining > 0.0) {
                break;
            }
            let speed = norm(*v);
            if !(speed > 0.0) {
                break;
            }
            let (t_face, face) = self.first_face(x, v, remaining, true);
            match self.march(*x, *v, speed, t_face, d_x, n_x) {
                March::Clear { d_end } => {
                    *x = along(*x, *v, t_face);
                    d_x = d_end;
                    n_x = None;
                    remaining -= t_face;
                    let Some((a, side)) = face else { break };
                    if self.periodic[a] {
                        let mut w = *x;
                        w[a] = if side == 1 { self.lo[a] } else { self.hi[a] };
                        let dw = self.solid_distance(w);
                        if dw > 0.0 {
                            *x = w;
                            d_x = dw;
                        } else {
                            // The other side is solid (a solid that is not
                            // periodic): bounce as off a wall.
                            self.bounce_face(v, a, en, et);
                        }
                        continue;
                    }
                    if !self.parcel_wall[a][side] {
                        return WallOutcome::Exited;
                    }
                    let mut w = *x;
                    w[a] = if side == 1 { self.hi[a] } else { self.lo[a] };
                    if w != *x {
                        let dw = self.solid_distance(w);
                        if dw > 0.0 {
                            *x = w;
                            d_x = dw;
                        }
                    }
                    self.bounce_face(v, a, en, et);
                }
                March::Contact { t, d, n, entered } => {
                    *x = along(*x, *v, t);
                    d_x = d;
                    n_x = Some(n);
                    remaining -= t;
                    let vn = dot(*v, n);
                    if vn < 0.0 {
                        for a in 0..3 {
                            let vna = vn * n[a];
                            v[a] = et * (v[a] - vna) - en * vna;
                        }
                    } else if entered {
                        // The normal disagrees with the path (a corner):
                        // go back the way it came, which is open.
                        *v = [-en * v[0], -en * v[1], -en * v[2]];
                    }
                }
                March::Stalled { t } => {
                    *x = along(*x, *v, t);
                    break;
                }
            }
        }
        // Periodic wrap and round-off clamp, unless that would land in a solid.
        let mut w = *x;
        for a in 0..3 {
            if self.periodic[a] {
                let len = self.hi[a] - self.lo[a];
                let r = self.lo[a] + (w[a] - self.lo[a]).rem_euclid(len);
                w[a] = if r >= self.lo[a] && r < self.hi[a] {
                    r
                } else {
                    self.lo[a]
                };
            } else {
                w[a] = w[a].clamp(self.lo[a], self.hi[a]);
            }
        }
        if w != *x && self.solid_distance(w) > 0.0 {
            *x = w;
        }
        WallOutcome::Inside
    }

    /// Pushes a parcel that starts inside a solid out along the normal and
    /// removes its inward velocity. Returns whether it is now open.
    fn rescue(&self, x: &mut Vec3, v: &mut Vec3) -> bool {
        for _ in 0..8 {
            let d = self.solid_distance(*x);
            if d > 0.0 {
                return true;
            }
            let n = self.solid_normal(*x);
            let s = -d + self.skin;
            for a in 0..3 {
                x[a] += n[a] * s;
            }
            let vn = dot(*v, n);
            if vn < 0.0 {
                for a in 0..3 {
                    v[a] -= vn * n[a];
                }
            }
        }
        self.solid_distance(*x) > 0.0
    }

    /// Outward unit normal at `p` where the distance `d` is known: forward
    /// differences over the skin (3 evaluations).
    fn normal_at(&self, p: Vec3, d: f64) -> Vec3 {
        let h = self.skin;
        let mut n = [0.0; 3];
        for a in 0..3 {
            let mut q = p;
            q[a] += h;
            n[a] = self.solid_distance(q) - d;
        }
        let l = norm(n);
        if l > 0.0 && l.is_finite() {
            [n[0] / l, n[1] / l, n[2] / l]
        } else {
            self.solid_normal(p)
        }
    }

    /// Whether the point `p`, at distance `d` within the skin, lies on a
    /// seam rather than on a wall. Where two shapes carved out of a solid
    /// abut (a cylinder standing on a cone), the union's conservative
    /// distance falls to 0 on their common face although the space on both
    /// sides is open. A real wall has solid just behind the surface:
    /// `PROBE_SKINS` skins against the normal the distance is negative. A
    /// wrongly skipped wall is still caught: the path then enters the solid
    /// and that entry is a contact.
    fn is_seam(&self, p: Vec3, d: f64, n: Vec3) -> bool {
        let s = PROBE_SKINS * self.skin + d;
        self.solid_distance([p[0] - s * n[0], p[1] - s * n[1], p[2] - s * n[2]]) > 0.0
    }

    /// Traces the segment `x + v t`, `t ∈ [0, t_end]`, from the open point
    /// `x` whose distance `d_x` (and normal `n_x`, if known) are given.
    fn march(
        &self,
        x: Vec3,
        v: Vec3,
        speed: f64,
        t_end: f64,
        d_x: f64,
        n_x: Option<Vec3>,
    ) -> March {
        let mut t = 0.0;
        let mut t_open = 0.0;
        let mut d_open = d_x;
        let mut d_prev = f64::INFINITY;
        for sample in 0..MAX_SAMPLES {
            let p = along(x, v, t);
            let d = if sample == 0 {
                d_x
            } else {
                self.solid_distance(p)
            };
            if d <= 0.0 {
                // A seam: the path touches d = 0 and is open again just
                // beyond (see `is_seam`). Step over it; a move never ends on
                // the seam itself.
                let beyond = t + PROBE_SKINS * self.skin / speed;
                let d_beyond = self.solid_distance(along(x, v, beyond));
                if d > -self.skin && d_beyond > 0.0 {
                    if t >= t_end {
                        let (tc, _) = self.bisect(x, v, speed, (t_open, d_open), t);
                        return March::Stalled { t: tc };
                    }
                    t_open = beyond;
                    d_open = d_beyond;
                    d_prev = f64::INFINITY;
                    t = (beyond + self.min_step / speed).min(t_end);
                    continue;
                }
                let (tc, dc) = self.bisect(x, v, speed, (t_open, d_open), t);
                let n = self.normal_at(along(x, v, tc), dc);
                return March::Contact {
                    t: tc,
                    d: dc,
                    n,
                    entered: true,
                };
            }
            t_open = t;
            d_open = d;
            if d <= self.skin && d < d_prev {
                let n = match (sample, n_x) {
                    (0, Some(n)) => n,
                    _ => self.normal_at(p, d),
                };
                if dot(v, n) < -GRAZING * speed && !self.is_seam(p, d, n) {
                    return March::Contact {
                        t,
                        d,
                        n,
                        entered: false,
                    };
                }
            }
            if t >= t_end {
                return March::Clear { d_end: d };
            }
            d_prev = d;
            t = (t + d.max(self.min_step) / speed).min(t_end);
        }
        March::Stalled { t: t_open }
    }

    /// Last open time of the bracket [open, closed] narrowed to the skin,
    /// with its distance.
    fn bisect(
        &self,
        x: Vec3,
        v: Vec3,
        speed: f64,
        open: (f64, f64),
        mut closed: f64,
    ) -> (f64, f64) {
        let (mut open, mut d_open) = open;
        for _ in 0..200 {
            if (closed - open) * speed <= 0.5 * self.skin {
                break;
            }
            let m = 0.5 * (open + closed);
            if !(m > open && m < closed) {
                break;
            }
            let d = self.solid_distance(along(x, v, m));
            if d > 0.0 {
                open = m;
                d_open = d;
            } else {
                closed = m;
            }
        }
        (open, d_open)
    }
}
