//! Raw (as written) → validated [`Scene`] in SI units. All numbers reaching
//! the comparisons below have been checked finite.

#![allow(clippy::needless_range_loop)] // per-axis loops read best indexed

use std::collections::HashMap;

use super::error::{CaseError, CaseErrorKind, Seg, Source};
use super::raw::*;
use super::units::{parse_quantity, Dimension};
use crate::geometry::mesh;
use crate::scene::*;

/// Largest total number of grid cells accepted.
pub const MAX_CELLS: u64 = 1_000_000_000;

/// A key path under construction.
#[derive(Debug, Clone, Default)]
pub struct P(pub Vec<Seg>);

impl P {
    pub fn k(&self, key: &str) -> P {
        let mut v = self.0.clone();
        v.push(Seg::Key(key.to_string()));
        P(v)
    }
    pub fn i(&self, index: usize) -> P {
        let mut v = self.0.clone();
        v.push(Seg::Index(index));
        P(v)
    }
}

fn root(key: &str) -> P {
    P::default().k(key)
}

type R<T> = Result<T, CaseError>;

pub struct Ctx<'s, 'a> {
    pub src: &'s Source<'a>,
}

impl<'s, 'a> Ctx<'s, 'a> {
    fn err(&self, p: &P, msg: impl Into<String>) -> CaseError {
        self.src.at_path(CaseErrorKind::Invalid, &p.0, msg.into())
    }

    fn q(&self, p: &P, q: &Quantity, d: Dimension) -> R<f64> {
        match q {
            Quantity::Number(v) if v.is_finite() => Ok(*v),
            Quantity::Number(_) => Err(self.err(p, format!("must be a finite number ({d})"))),
            Quantity::Text(t) => parse_quantity(t, d).map_err(|e| self.err(p, e.message(d))),
        }
    }

    fn qvec(&self, p: &P, v: &QVec, d: Dimension) -> R<Vec3> {
        Ok([
            self.q(&p.i(0), &v[0], d)?,
            self.q(&p.i(1), &v[1], d)?,
            self.q(&p.i(2), &v[2], d)?,
        ])
    }

    fn positive(&self, p: &P, q: &Quantity, d: Dimension) -> R<f64> {
        let v = self.q(p, q, d)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(p, format!("must be > 0 ({d})")))
        }
    }

    fn finite(&self, p: &P, v: f64) -> R<f64> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(p, "must be a finite number"))
        }
    }

    fn in_closed(&self, p: &P, v: f64, lo: f64, hi: f64) -> R<f64> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(self.err(p, format!("must be in [{lo}, {hi}]")))
        }
    }

    fn in_open(&self, p: &P, v: f64, lo: f64, hi: f64, what: &str) -> R<f64> {
        if v.is_finite() && v > lo && v < hi {
            Ok(v)
        } else {
            Err(self.err(p, format!("must be in ({lo}, {hi}) exclusive{what}")))
        }
    }

    fn pos_f(&self, p: &P, v: f64) -> R<f64> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(p, "must be a finite number > 0"))
        }
    }
}

fn safe_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
}

const SAFE: &str = "must be non-empty and use only ASCII letters, digits, `_`, `-` and `.`";

struct Domain {
    lo: Vec3,
    hi: Vec3,
}

impl Domain {
    fn tol(&self, a: usize) -> f64 {
        1e-9 * (self.hi[a] - self.lo[a])
    }
    fn inside(&self, x: Vec3) -> bool {
        (0..3).all(|a| x[a] >= self.lo[a] - self.tol(a) && x[a] <= self.hi[a] + self.tol(a))
    }
    /// Whether the box overlaps the domain with positive volume.
    fn overlaps(&self, min: Vec3, max: Vec3) -> bool {
        (0..3).all(|a| min[a].max(self.lo[a]) < max[a].min(self.hi[a]))
    }
    fn describe(&self) -> String {
        format!("the domain [{:?} .. {:?}] m", self.lo, self.hi)
    }
}

pub fn build_scene(src: &Source, raw: RawCase) -> R<Scene> {
    let c = Ctx { src };

    // --- name, seed
    let name = match &raw.name {
        Some(n) => {
            if !safe_name(n) {
                return Err(c.err(&root("name"), SAFE));
            }
            n.clone()
        }
        None => {
            let stem = std::path::Path::new(src.file)
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("case");
            let cleaned: String = stem
                .chars()
                .map(|ch| {
                    if ch.is_ascii_alphanumeric() || "_-.".contains(ch) {
                        ch
                    } else {
                        '_'
                    }
                })
                .collect();
            if cleaned.is_empty() {
                "case".to_string()
            } else {
                cleaned
            }
        }
    };
    let seed = raw.seed.unwrap_or(1);
    let gravity = c.qvec(&root("gravity"), &raw.gravity, Dimension::Acceleration)?;

    // --- domain
    let dp = root("domain");
    let origin = match &raw.domain.origin {
        Some(o) => c.qvec(&dp.k("origin"), o, Dimension::Length)?,
        None => [0.0; 3],
    };
    let mut size = [0.0; 3];
    for a in 0..3 {
        size[a] = c.positive(&dp.k("size").i(a), &raw.domain.size[a], Dimension::Length)?;
    }
    let mut cells = [0usize; 3];
    let mut total: u64 = 1;
    for a in 0..3 {
        let n = raw.domain.cells[a];
        if n < 1 {
            return Err(c.err(&dp.k("cells").i(a), "must be an integer ≥ 1"));
        }
        total = total.saturating_mul(n as u64);
        if total > MAX_CELLS {
            return Err(c.err(
                &dp.k("cells"),
                format!("too many cells: at most {MAX_CELLS} in total"),
            ));
        }
        cells[a] = n as usize;
    }
    let domain = Domain {
        lo: origin,
        hi: [
            origin[0] + size[0],
            origin[1] + size[1],
            origin[2] + size[2],
        ],
    };
    let grid = GridSpec {
        origin,
        size,
        cells,
    };

    // --- fluid (needed before boundaries: inlets need a fluid)
    let fluid = match &raw.fluid {
        None => None,
        Some(f) => {
            let fp = root("fluid");
            Some(FluidSpec {
                density: c.positive(&fp.k("density"), &f.density, Dimension::Density)?,
                viscosity: c.positive(&fp.k("viscosity"), &f.viscosity, Dimension::Viscosity)?,
                initial_velocity: match &f.initial_velocity {
                    Some(v) => c.qvec(&fp.k("initial_velocity"), v, Dimension::Velocity)?,
                    None => [0.0; 3],
                },
                wall_slip: match f.wall_slip.unwrap_or(RawWallSlip::NoSlip) {
                    RawWallSlip::NoSlip => WallSlip::NoSlip,
                    RawWallSlip::FreeSlip => WallSlip::FreeSlip,
                },
            })
        }
    };

    // --- boundaries
    let bp = root("boundaries");
    let b = &raw.boundaries;
    let faces = [
        [(&b.x_low, "x_low"), (&b.x_high, "x_high")],
        [(&b.y_low, "y_low"), (&b.y_high, "y_high")],
        [(&b.z_low, "z_low"), (&b.z_high, "z_high")],
    ];
    let mut boundaries = [[Boundary::Wall; 2]; 3];
    for a in 0..3 {
        for s in 0..2 {
            let (rb, key) = faces[a][s];
            let p = bp.k(key);
            boundaries[a][s] = match rb {
                None | Some(RawBoundary::Wall {}) => Boundary::Wall,
                Some(RawBoundary::Periodic {}) => Boundary::Periodic,
                Some(RawBoundary::PressureOutlet { pressure }) => Boundary::PressureOutlet {
                    pressure: c.q(&p.k("pressure"), pressure, Dimension::Pressure)?,
                },
                Some(RawBoundary::VelocityInlet { velocity }) => {
                    if fluid.is_none() {
                        return Err(c.err(&p, "a velocity_inlet needs a [fluid] section"));
                    }
                    Boundary::VelocityInlet {
                        velocity: c.q(&p.k("velocity"), velocity, Dimension::Velocity)?,
                    }
                }
            };
        }
        let per = [
            boundaries[a][0] == Boundary::Periodic,
            boundaries[a][1] == Boundary::Periodic,
        ];
        if per[0] != per[1] {
            let (set, unset) = if per[0] {
                (faces[a][0].1, faces[a][1].1)
            } else {
                (faces[a][1].1, faces[a][0].1)
            };
            return Err(c.err(
                &bp.k(set),
                format!("periodic must be set on both sides of an axis: `{set}` is periodic but `{unset}` is not"),
            ));
        }
    }

    // --- species
    let mut species = Vec::new();
    let mut species_index: HashMap<String, usize> = HashMap::new();
    for (i, s) in raw.species.iter().enumerate() {
        let sp = root("species").i(i);
        if !safe_name(&s.name) {
            return Err(c.err(&sp.k("name"), SAFE));
        }
        if species_index.insert(s.name.clone(), i).is_some() {
            return Err(c.err(
                &sp.k("name"),
                format!(
                    "species name `{}` is used twice; names must be unique",
                    s.name
                ),
            ));
        }
        let density = c.positive(&sp.k("density"), &s.density, Dimension::Density)?;
        let size = size_distribution(&c, &sp.k("size"), &s.size)?;
        species.push(Species {
            name: s.name.clone(),
            density,
            size,
        });
    }
    let lookup_species = |p: &P, name: &str| -> R<usize> {
        species_index.get(name).copied().ok_or_else(|| {
            let mut known: Vec<&str> = raw.species.iter().map(|s| s.name.as_str()).collect();
            known.sort();
            c.err(
                p,
                format!(
                    "unknown species `{name}`; defined species: {}",
                    if known.is_empty() {
                        "(none)".to_string()
                    } else {
                        known.join(", ")
                    }
                ),
            )
        })
    };

    // --- fills
    let mut fills = Vec::new();
    for (i, f) in raw.fill.iter().enumerate() {
        let fp = root("fill").i(i);
        let sidx = lookup_species(&fp.k("species"), &f.species)?;
        let region = region(&c, &fp.k("region"), &f.region)?;
        let (min, max) = region.bounds();
        if !domain.overlaps(min, max) {
            return Err(c.err(
                &fp.k("region"),
                format!("fill region does not intersect {}", domain.describe()),
            ));
        }
        let volume_fraction = c.in_open(
            &fp.k("volume_fraction"),
            f.volume_fraction,
            0.0,
            1.0,
            " (above the close-pack fraction is allowed: the solver relaxes it)",
        )?;
        let velocity = match &f.velocity {
            Some(v) => c.qvec(&fp.k("velocity"), v, Dimension::Velocity)?,
            None => [0.0; 3],
        };
        let parcels =
            match (f.parcels_per_cell, f.particles_per_parcel) {
                (Some(n), None) => ParcelCount::PerCell(c.pos_f(&fp.k("parcels_per_cell"), n)?),
                (None, Some(n)) => {
                    ParcelCount::ParticlesPerParcel(c.pos_f(&fp.k("particles_per_parcel"), n)?)
                }
                (Some(_), Some(_)) => return Err(c.err(
                    &fp.k("particles_per_parcel"),
                    "give exactly one of `parcels_per_cell` and `particles_per_parcel`, not both",
                )),
                (None, None) => {
                    return Err(c.err(
                        &fp,
                        "give exactly one of `parcels_per_cell` and `particles_per_parcel`",
                    ))
                }
            };
        fills.push(Fill {
            species: sidx,
            region,
            volume_fraction,
            velocity,
            parcels,
            placement: match f.placement {
                None | Some(super::raw::RawPlacement::Random) => Placement::Random,
                Some(super::raw::RawPlacement::Lattice) => Placement::Lattice,
            },
            tag: f.tag.unwrap_or(0),
        });
    }

    // --- drag
    let hindrance = match raw.drag.as_ref().and_then(|d| d.hindrance) {
        None | Some(RawHindrance::GidaspowEttehadieh) => Hindrance::GidaspowEttehadieh,
        Some(RawHindrance::RichardsonZaki) => Hindrance::RichardsonZaki,
        Some(RawHindrance::BarneaMizrahi) => Hindrance::BarneaMizrahi,
        Some(RawHindrance::None) => Hindrance::None,
    };
    let drag = DragSpec { hindrance };

    // --- stress
    let stress = match &raw.stress {
        None => None,
        Some(s) => {
            let sp = root("stress");
            Some(StressSpec {
                ps: c.positive(&sp.k("ps"), &s.ps, Dimension::Pressure)?,
                beta: c.pos_f(&sp.k("beta"), s.beta)?,
                theta_cp: c.in_open(&sp.k("theta_cp"), s.theta_cp, 0.0, 1.0, "")?,
                epsilon: c.in_open(&sp.k("epsilon"), s.epsilon, 0.0, 1.0, "")?,
                one_sided: s.one_sided,
                realised_operator: s.realised_operator,
            })
        }
    };

    // --- friction
    let friction = match &raw.friction {
        None => None,
        Some(f) => {
            let fp = root("friction");
            if stress.is_none() {
                return Err(c.err(
                    &fp,
                    "friction needs a [stress] section: its normal force is the particle-stress force",
                ));
            }
            let dynamic_coefficient =
                c.pos_f(&fp.k("dynamic_coefficient"), f.dynamic_coefficient)?;
            let static_coefficient = c.pos_f(&fp.k("static_coefficient"), f.static_coefficient)?;
            if static_coefficient < dynamic_coefficient {
                return Err(c.err(
                    &fp.k("static_coefficient"),
                    format!(
                        "must be ≥ dynamic_coefficient ({dynamic_coefficient}): friction falls from static to dynamic"
                    ),
                ));
            }
            Some(FrictionSpec {
                static_coefficient,
                dynamic_coefficient,
                slip_velocity: c.positive(
                    &fp.k("slip_velocity"),
                    &f.slip_velocity,
                    Dimension::Velocity,
                )?,
                packing_width: c.in_open(&fp.k("packing_width"), f.packing_width, 0.0, 1.0, "")?,
                wall_coefficient: c.in_closed(
                    &fp.k("wall_coefficient"),
                    f.wall_coefficient,
                    0.0,
                    10.0,
                )?,
                janssen_k: c.in_closed(&fp.k("janssen_k"), f.janssen_k, 0.0, 1.0)?,
                frictional_shear: f.frictional_shear,
            })
        }
    };

    // --- collision damping
    let damping = match &raw.collision_damping {
        None => None,
        Some(d) => {
            let dp = root("collision_damping");
            if stress.is_none() {
                return Err(c.err(
                    &dp,
                    "collision damping needs a [stress] section: its damping time grows toward the stress's close pack theta_cp",
                ));
            }
            let e = d.restitution;
            let key = dp.k("restitution");
            if !e.is_finite() || !(0.0..1.0).contains(&e) {
                return Err(c.err(
                    &key,
                    format!(
                        "must be at least 0 and below 1, got {e}: perfectly elastic grains (1) do not damp; leave out [collision_damping] instead"
                    ),
                ));
            }
            Some(DampingSpec { restitution: e })
        }
    };

    // --- walls
    let walls = match &raw.walls {
        Some(w) => {
            let wp = root("walls");
            WallSpec {
                normal_restitution: c.in_closed(
                    &wp.k("normal_restitution"),
                    w.normal_restitution,
                    0.0,
                    1.0,
                )?,
                tangential_restitution: c.in_closed(
                    &wp.k("tangential_restitution"),
                    w.tangential_restitution,
                    0.0,
                    1.0,
                )?,
            }
        }
        None if species.is_empty() => WallSpec {
            normal_restitution: 1.0,
            tangential_restitution: 1.0,
        },
        None => {
            return Err(c.err(
                &root("walls"),
                "missing [walls] section: it is required when species are defined",
            ))
        }
    };

    // --- solids
    let base_dir = std::path::Path::new(src.file)
        .parent()
        .map(|d| d.to_path_buf())
        .unwrap_or_default();
    let mut solids: Vec<SolidBody> = Vec::new();
    let mut solid_names: HashMap<String, usize> = HashMap::new();
    for (i, s) in raw.solid.iter().enumerate() {
        let p = root("solid").i(i);
        let common = s.common();
        let name = match common.name {
            Some(n) => {
                if !safe_name(n) {
                    return Err(c.err(&p.k("name"), SAFE));
                }
                n.to_string()
            }
            None => format!("solid{i}"),
        };
        if let Some(first) = solid_names.insert(name.clone(), i) {
            return Err(c.err(
                &p.k("name"),
                format!(
                    "solid name `{name}` is already used by solid[{first}]; names must be unique"
                ),
            ));
        }
        let remove_at = common
            .remove_at
            .map(|q| c.positive(&p.k("remove_at"), q, Dimension::Time))
            .transpose()?;
        let shape = shape(&c, &p, s, &base_dir, true)?;
        if let Some((min, max)) = shape.bounds() {
            if !domain.overlaps(min, max) {
                return Err(c.err(
                    &p,
                    format!("solid does not intersect {}", domain.describe()),
                ));
            }
        }
        solids.push(SolidBody {
            name,
            shape,
            remove_at,
        });
    }

    // --- time
    let tp = root("time");
    let t = &raw.time;
    let time = TimeSpec {
        end: c.positive(&tp.k("end"), &t.end, Dimension::Time)?,
        max_dt: c.positive(&tp.k("max_dt"), &t.max_dt, Dimension::Time)?,
        cfl_fluid: c.in_open(&tp.k("cfl_fluid"), t.cfl_fluid.unwrap_or(0.5), 0.0, 1.0, "")?,
        cfl_parcel: c.in_open(
            &tp.k("cfl_parcel"),
            t.cfl_parcel.unwrap_or(0.3),
            0.0,
            1.0,
            "",
        )?,
        pressure_tolerance: c.in_open(
            &tp.k("pressure_tolerance"),
            t.pressure_tolerance.unwrap_or(1e-10),
            0.0,
            1.0,
            "",
        )?,
        pressure_max_iterations: {
            let n = t.pressure_max_iterations.unwrap_or(2000);
            if n < 1 {
                return Err(c.err(&tp.k("pressure_max_iterations"), "must be an integer ≥ 1"));
            }
            n as usize
        },
    };

    // --- output
    let op = root("output");
    let output = match &raw.output {
        None => OutputSpec {
            interval: None,
            monitor_interval: None,
            checkpoint_interval: None,
            vtu: true,
            hdf5: true,
        },
        Some(o) => OutputSpec {
            interval: o
                .interval
                .as_ref()
                .map(|q| c.positive(&op.k("interval"), q, Dimension::Time))
                .transpose()?,
            monitor_interval: o
                .monitor_interval
                .as_ref()
                .map(|q| c.positive(&op.k("monitor_interval"), q, Dimension::Time))
                .transpose()?,
            checkpoint_interval: o
                .checkpoint_interval
                .as_ref()
                .map(|q| c.positive(&op.k("checkpoint_interval"), q, Dimension::Time))
                .transpose()?,
            vtu: o.vtu.unwrap_or(true),
            hdf5: o.hdf5.unwrap_or(true),
        },
    };

    // --- monitors
    let mut monitors = Vec::new();
    let mut names: HashMap<&str, usize> = HashMap::new();
    for (i, m) in raw.monitor.iter().enumerate() {
        let mp = root("monitor").i(i);
        let name = m.name();
        if !safe_name(name) {
            return Err(c.err(
                &mp.k("name"),
                format!("{SAFE} (monitor names become CSV column headers)"),
            ));
        }
        if let Some(first) = names.insert(name, i) {
            return Err(c.err(
                &mp.k("name"),
                format!("monitor name `{name}` is already used by monitor[{first}]; names must be unique"),
            ));
        }
        let point_inside = |p: &P, x: Vec3| -> R<Vec3> {
            if domain.inside(x) {
                Ok(x)
            } else {
                Err(c.err(p, format!("point {x:?} is outside {}", domain.describe())))
            }
        };
        let opt_species = |s: &Option<String>| -> R<Option<usize>> {
            s.as_ref()
                .map(|n| lookup_species(&mp.k("species"), n))
                .transpose()
        };
        let monitor_box = |min: &QVec, max: &QVec| -> R<(Vec3, Vec3)> {
            let min = point_inside(&mp.k("min"), c.qvec(&mp.k("min"), min, Dimension::Length)?)?;
            let max = point_inside(&mp.k("max"), c.qvec(&mp.k("max"), max, Dimension::Length)?)?;
            for a in 0..3 {
                if min[a] >= max[a] {
                    return Err(c.err(
                        &mp.k("max").i(a),
                        "max must be greater than min on every axis",
                    ));
                }
            }
            Ok((min, max))
        };
        let axis_index = |a: &RawAxis| match a {
            RawAxis::X => 0,
            RawAxis::Y => 1,
            RawAxis::Z => 2,
        };
        let kind = match m {
            RawMonitor::SolidsMass {
                min, max, species, ..
            } => {
                let (min, max) = monitor_box(min, max)?;
                MonitorKind::SolidsMass {
                    min,
                    max,
                    species: opt_species(species)?,
                }
            }
            RawMonitor::KineticEnergy {
                min, max, species, ..
            } => {
                let (min, max) = monitor_box(min, max)?;
                MonitorKind::KineticEnergy {
                    min,
                    max,
                    species: opt_species(species)?,
                }
            }
            RawMonitor::SolidsExtent {
                min,
                max,
                axis,
                fraction,
                species,
                ..
            } => {
                let (min, max) = monitor_box(min, max)?;
                let fraction = fraction.unwrap_or(0.01);
                if !(fraction >= 0.0 && fraction < 0.5) {
                    return Err(c.err(&mp.k("fraction"), "must be a mass fraction in [0, 0.5)"));
                }
                MonitorKind::SolidsExtent {
                    min,
                    max,
                    axis: axis_index(axis),
                    fraction,
                    species: opt_species(species)?,
                }
            }
            RawMonitor::SolidsFlux {
                axis,
                position,
                species,
                ..
            } => {
                let a = axis_index(axis);
                let pos = c.q(&mp.k("position"), position, Dimension::Length)?;
                if pos < domain.lo[a] - domain.tol(a) || pos > domain.hi[a] + domain.tol(a) {
                    return Err(c.err(
                        &mp.k("position"),
                        format!(
                            "plane position must be within the domain on that axis: [{}, {}] m",
                            domain.lo[a], domain.hi[a]
                        ),
                    ));
                }
                MonitorKind::SolidsFlux {
                    axis: a,
                    position: pos,
                    species: opt_species(species)?,
                }
            }
            RawMonitor::Pressure { point, .. } => {
                if fluid.is_none() {
                    return Err(c.err(&mp.k("type"), "a pressure monitor needs a [fluid] section"));
                }
                let x = point_inside(
                    &mp.k("point"),
                    c.qvec(&mp.k("point"), point, Dimension::Length)?,
                )?;
                MonitorKind::Pressure { point: x }
            }
            RawMonitor::VolumeFractionLine {
                start,
                end,
                points,
                species,
                ..
            } => {
                let s = point_inside(
                    &mp.k("start"),
                    c.qvec(&mp.k("start"), start, Dimension::Length)?,
                )?;
                let e = point_inside(&mp.k("end"), c.qvec(&mp.k("end"), end, Dimension::Length)?)?;
                if *points < 2 || *points > 100_000 {
                    return Err(c.err(&mp.k("points"), "must be an integer in [2, 100000]"));
                }
                MonitorKind::VolumeFractionLine {
                    start: s,
                    end: e,
                    points: *points as usize,
                    species: opt_species(species)?,
                }
            }
            RawMonitor::Interfaces {
                small,
                large,
                points,
                ..
            } => {
                let Some(st) = &stress else {
                    return Err(c.err(
                        &mp.k("type"),
                        "an interfaces monitor needs a [stress] section: the sediment is detected at θcp",
                    ));
                };
                let find = |key: &str, name: &str| lookup_species(&mp.k(key), name);
                let s_small = find("small", small)?;
                let s_large = match large {
                    Some(l) => {
                        let i = find("large", l)?;
                        if i == s_small {
                            return Err(c.err(&mp.k("large"), "must differ from `small`"));
                        }
                        Some(i)
                    }
                    None => None,
                };
                // Plateau: the largest volume fraction any fill gives the species.
                let plateau = |sp: usize, key: &str| -> Result<f64, CaseError> {
                    fills
                        .iter()
                        .filter(|f| f.species == sp)
                        .map(|f| f.volume_fraction)
                        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
                        .ok_or_else(|| c.err(&mp.k(key), "no [[fill]] places this species"))
                };
                let plateau_small = plateau(s_small, "small")?;
                let plateau_large = match s_large {
                    Some(l) => plateau(l, "large")?,
                    None => 0.0,
                };
                let nz = grid.cells[2];
                let pts = match points {
                    Some(p) if *p < 2 || *p > 100_000 => {
                        return Err(c.err(&mp.k("points"), "must be an integer in [2, 100000]"))
                    }
                    Some(p) => *p as usize,
                    None => 4 * nz + 1,
                };
                MonitorKind::Interfaces {
                    small: s_small,
                    large: s_large,
                    points: pts,
                    plateau_small,
                    plateau_large,
                    sediment: st.theta_cp,
                }
            }
        };
        monitors.push(MonitorSpec {
            name: name.to_string(),
            kind,
        });
    }

    Ok(Scene {
        name,
        grid,
        boundaries,
        gravity,
        fluid,
        species,
        fills,
        drag,
        stress,
        friction,
        damping,
        walls,
        solids,
        time,
        output,
        monitors,
        seed,
    })
}

fn region(c: &Ctx, p: &P, r: &RawRegion) -> R<Region> {
    match r {
        RawRegion::Box { min, max } => {
            let (min, max) = box_corners(c, p, min, max)?;
            Ok(Region::Box { min, max })
        }
    }
}

fn box_corners(c: &Ctx, p: &P, min: &QVec, max: &QVec) -> R<(Vec3, Vec3)> {
    let lo = c.qvec(&p.k("min"), min, Dimension::Length)?;
    let hi = c.qvec(&p.k("max"), max, Dimension::Length)?;
    for a in 0..3 {
        if lo[a] >= hi[a] {
            return Err(c.err(
                &p.k("max").i(a),
                format!(
                    "box max must be greater than min on every axis (min = {})",
                    lo[a]
                ),
            ));
        }
    }
    Ok((lo, hi))
}

/// Start and end of an axis (cylinder, frustum): distinct points.
fn axis_ends(c: &Ctx, p: &P, start: &QVec, end: &QVec) -> R<(Vec3, Vec3)> {
    let s = c.qvec(&p.k("start"), start, Dimension::Length)?;
    let e = c.qvec(&p.k("end"), end, Dimension::Length)?;
    let d = [e[0] - s[0], e[1] - s[1], e[2] - s[2]];
    let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if l <= 1e-12 * (1.0 + s.iter().chain(&e).fold(0.0f64, |m, v| m.max(v.abs()))) {
        return Err(c.err(
            &p.k("end"),
            "zero axis: `start` and `end` are the same point; the axis runs from start to end",
        ));
    }
    Ok((s, e))
}

/// A direction: finite and non-zero.
fn direction(c: &Ctx, p: &P, v: &[f64; 3]) -> R<Vec3> {
    for a in 0..3 {
        c.finite(&p.i(a), v[a])?;
    }
    if v.iter().all(|x| *x == 0.0) {
        return Err(c.err(p, "must be a non-zero vector (only its direction is used)"));
    }
    Ok(*v)
}

fn nonneg(c: &Ctx, p: &P, q: &Quantity, d: Dimension) -> R<f64> {
    let v = c.q(p, q, d)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(c.err(p, format!("must be ≥ 0 ({d})")))
    }
}

/// A shape table → [`Shape`]. `top`: the table is a `[[solid]]` itself (the
/// only place `name` and `remove_at` are allowed).
fn shape(c: &Ctx, p: &P, r: &RawShape, base_dir: &std::path::Path, top: bool) -> R<Shape> {
    let len = Dimension::Length;
    let common = r.common();
    if !top {
        for (k, set) in [
            ("name", common.name.is_some()),
            ("remove_at", common.remove_at.is_some()),
        ] {
            if set {
                return Err(c.err(
                    &p.k(k),
                    format!(
                        "`{k}` belongs to the [[solid]] table itself, not to a shape inside it"
                    ),
                ));
            }
        }
    }
    let list = |key: &str, v: &[RawShape]| -> R<Vec<Shape>> {
        if v.is_empty() {
            return Err(c.err(&p.k(key), "needs at least one shape"));
        }
        v.iter()
            .enumerate()
            .map(|(i, s)| shape(c, &p.k(key).i(i), s, base_dir, false))
            .collect()
    };
    let mut out = match r {
        RawShape::Box { min, max, .. } => {
            let (min, max) = box_corners(c, p, min, max)?;
            Shape::Box { min, max }
        }
        RawShape::Sphere { center, radius, .. } => Shape::Sphere {
            center: c.qvec(&p.k("center"), center, len)?,
            radius: c.positive(&p.k("radius"), radius, len)?,
        },
        RawShape::Cylinder {
            start, end, radius, ..
        } => {
            let radius = c.positive(&p.k("radius"), radius, len)?;
            let (start, end) = axis_ends(c, p, start, end)?;
            Shape::Cylinder { start, end, radius }
        }
        RawShape::Frustum {
            start,
            end,
            radius_start,
            radius_end,
            ..
        } => {
            let ra = nonneg(c, &p.k("radius_start"), radius_start, len)?;
            let rb = nonneg(c, &p.k("radius_end"), radius_end, len)?;
            if ra == 0.0 && rb == 0.0 {
                return Err(c.err(
                    &p.k("radius_end"),
                    "`radius_start` and `radius_end` cannot both be 0",
                ));
            }
            let (start, end) = axis_ends(c, p, start, end)?;
            Shape::Frustum {
                start,
                end,
                radius_start: ra,
                radius_end: rb,
            }
        }
        RawShape::HalfSpace { point, normal, .. } => {
            let point = c.qvec(&p.k("point"), point, len)?;
            let n = direction(c, &p.k("normal"), normal)?;
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            Shape::HalfSpace {
                point,
                normal: [n[0] / l, n[1] / l, n[2] / l],
            }
        }
        RawShape::Stl { file, unit, .. } => {
            let scale = match unit {
                None => 1.0,
                Some(u) => parse_quantity(&format!("1 {u}"), len).map_err(|e| {
                    c.err(
                        &p.k("unit"),
                        format!("the length unit of the STL coordinates: {}", e.message(len)),
                    )
                })?,
            };
            let path = base_dir.join(file);
            let fp = p.k("file");
            let bytes = std::fs::read(&path).map_err(|e| {
                c.err(
                    &fp,
                    format!(
                        "cannot read STL file `{}` (paths are relative to the case file): {e}",
                        path.display()
                    ),
                )
            })?;
            let tris = mesh::parse_stl(&bytes)
                .map_err(|e| c.err(&fp, format!("`{}`: {e}", path.display())))?;
            let mut m = mesh::weld(&tris);
            for v in &mut m.vertices {
                for x in v.iter_mut() {
                    *x *= scale;
                }
            }
            mesh::close_check_and_orient(&mut m)
                .map_err(|e| c.err(&fp, format!("`{}`: {e}", path.display())))?;
            Shape::Mesh(std::sync::Arc::new(m))
        }
        RawShape::Union { shapes, .. } => Shape::Union(list("shapes", shapes)?),
        RawShape::Intersection { shapes, .. } => Shape::Intersection(list("shapes", shapes)?),
        RawShape::Difference { base, minus, .. } => Shape::Difference {
            base: Box::new(shape(c, &p.k("base"), base, base_dir, false)?),
            minus: list("minus", minus)?,
        },
        RawShape::Complement { of, .. } => {
            Shape::Complement(Box::new(shape(c, &p.k("of"), of, base_dir, false)?))
        }
    };
    // Rotation first, then translation.
    let mut t = RigidTransform::IDENTITY;
    if let Some(rot) = common.rotate {
        let rp = p.k("rotate");
        let axis = direction(c, &rp.k("axis"), &rot.axis)?;
        let angle = c.q(&rp.k("angle"), &rot.angle, Dimension::Angle)?;
        let about = match &rot.about {
            Some(a) => c.qvec(&rp.k("about"), a, len)?,
            None => [0.0; 3],
        };
        t = RigidTransform::rotation_about(axis, angle, about);
    }
    if let Some(d) = common.translate {
        let d = c.qvec(&p.k("translate"), d, len)?;
        t = RigidTransform::translation(d).after(&t);
    }
    if t != RigidTransform::IDENTITY {
        out = Shape::Transformed {
            shape: Box::new(out),
            transform: t,
        };
    }
    Ok(out)
}

fn basis(b: Option<RawBasis>, default: Basis) -> Basis {
    match b {
        None => default,
        Some(RawBasis::Number) => Basis::Number,
        Some(RawBasis::Volume) => Basis::Volume,
    }
}

fn min_max(c: &Ctx, p: &P, min: &Quantity, max: &Quantity) -> R<(f64, f64)> {
    let lo = c.positive(&p.k("min"), min, Dimension::Length)?;
    let hi = c.positive(&p.k("max"), max, Dimension::Length)?;
    if lo >= hi {
        return Err(c.err(
            &p.k("max"),
            format!("distribution min < max is required (min = {lo} m)"),
        ));
    }
    Ok((lo, hi))
}

fn size_distribution(c: &Ctx, p: &P, s: &RawSize) -> R<SizeDistribution> {
    let len = Dimension::Length;
    Ok(match s {
        RawSize::Fixed { diameter } => SizeDistribution::Fixed {
            diameter: c.positive(&p.k("diameter"), diameter, len)?,
        },
        RawSize::Uniform { min, max, basis: b } => {
            let (min, max) = min_max(c, p, min, max)?;
            SizeDistribution::Uniform {
                min,
                max,
                basis: basis(*b, Basis::Number),
            }
        }
        RawSize::Normal {
            mean,
            std_dev,
            min,
            max,
            basis: b,
        } => {
            let mean = c.positive(&p.k("mean"), mean, len)?;
            let std_dev = c.positive(&p.k("std_dev"), std_dev, len)?;
            let (min, max) = min_max(c, p, min, max)?;
            if !(min <= mean && mean <= max) {
                return Err(c.err(
                    &p.k("mean"),
                    format!("mean must lie in [min, max] = [{min}, {max}] m"),
                ));
            }
            SizeDistribution::Normal {
                mean,
                std_dev,
                min,
                max,
                basis: basis(*b, Basis::Number),
            }
        }
        RawSize::LogNormal {
            median,
            geometric_std,
            min,
            max,
            basis: b,
        } => {
            let median = c.positive(&p.k("median"), median, len)?;
            let g = c.finite(&p.k("geometric_std"), *geometric_std)?;
            if g <= 1.0 {
                return Err(c.err(
                    &p.k("geometric_std"),
                    "must be > 1 (a ratio, dimensionless)",
                ));
            }
            let (min, max) = min_max(c, p, min, max)?;
            if !(min <= median && median <= max) {
                return Err(c.err(
                    &p.k("median"),
                    format!("median must lie in [min, max] = [{min}, {max}] m"),
                ));
            }
            SizeDistribution::LogNormal {
                median,
                geometric_std: g,
                min,
                max,
                basis: basis(*b, Basis::Number),
            }
        }
        RawSize::Sieve { points, basis: b } => {
            let pp = p.k("points");
            if points.len() < 2 {
                return Err(c.err(
                    &pp,
                    "a sieve table needs at least 2 points [diameter, fraction finer]",
                ));
            }
            let mut out = Vec::with_capacity(points.len());
            for (i, (d, f)) in points.iter().enumerate() {
                let d = c.positive(&pp.i(i).i(0), d, len)?;
                let f = c.in_closed(&pp.i(i).i(1), *f, 0.0, 1.0)?;
                if let Some(&(d0, f0)) = out.last() {
                    if d <= d0 {
                        return Err(
                            c.err(&pp.i(i).i(0), "sieve diameters must be strictly increasing")
                        );
                    }
                    if f < f0 {
                        return Err(c.err(
                            &pp.i(i).i(1),
                            "sieve fractions must be increasing (non-decreasing) from 0 to 1",
                        ));
                    }
                }
                out.push((d, f));
            }
            if out[0].1 != 0.0 {
                return Err(c.err(&pp.i(0).i(1), "the first sieve fraction must be 0"));
            }
            if out[out.len() - 1].1 != 1.0 {
                return Err(c.err(
                    &pp.i(out.len() - 1).i(1),
                    "the last sieve fraction must be 1",
                ));
            }
            SizeDistribution::Sieve {
                points: out,
                basis: basis(*b, Basis::Volume),
            }
        }
    })
}
