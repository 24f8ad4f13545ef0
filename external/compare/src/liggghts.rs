//! Export of a settling scene to a LIGGGHTS 3.8 DEM run, and reading its
//! dumps back.
//!
//! DEM resolves every real particle, so nothing here is a parcel: each fill
//! becomes real particles with diameters drawn *by number* from the
//! species' distribution, placed by random sequential insertion (no overlap).
//! A lab vessel holds far too many particles for DEM, so the run simulates a
//! thinner column: the full height, the cross-section reduced to a periodic
//! slab that holds about `Options::target_particles` particles (the fills'
//! transverse extents mapped affinely into the slab). When the whole
//! cross-section is small enough, the case's own side boundaries are kept.
//!
//! There is no fluid: the liquid acts on each particle as an external force
//! of a fluid at rest. Buoyancy is a reduced gravity per species,
//! `g (1 − ρf/ρp)` (`fix gravity` per species group). Drag is linear,
//! `−γ v` (`fix viscous` with a per-type scale), with γ of each size class
//! chosen so that the class's terminal velocity is the Schiller–Naumann one:
//! `γ = 3πμd (1 + 0.15 Re_t^0.687)` at its terminal Re_t = ρf v_t d / μ (for
//! Re_t ≪ 1 this is Stokes' 3πμd). Each species with a size range is split
//! into `Options::size_classes` types by diameter, γ taken at the class
//! centre. (An atom-style variable with the exact nonlinear drag works too,
//! but costs 90 % of the run time in LIGGGHTS 3.8's variable evaluation.)
//! This leaves out hindered settling (no θf^−2.65, no back-flow of displaced
//! liquid): that difference is part of the comparison.

use crate::error::{write_file, Error, Result};
use crate::foam::num;
use crate::meta::{ExportMeta, ProfileSpec};
use crate::profiles::{self, Carrier, Row};
use crate::scene_util::{self, AXES};
use cpfd::particles::sampling::DiameterSampler;
use cpfd::scene::{Basis, Boundary, Scene};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::fmt::Write as _;
use std::path::Path;

const CODE: &str = "liggghts";

/// Contact material. The defaults are soda-lime glass beads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus used in the run [Pa] (softened, see `youngs_real`).
    pub youngs: f64,
    /// Young's modulus of the real material [Pa], for the record.
    pub youngs_real: f64,
    pub poisson: f64,
    pub restitution: f64,
    pub friction: f64,
}

impl Default for Material {
    /// Soda-lime glass: E ≈ 63 GPa, ν ≈ 0.23 (handbook values); glass-bead
    /// collisions e = 0.97, μ = 0.092 (Foerster, Louge, Chang & Allia 1994,
    /// Phys. Fluids 6, 1108, measured on glass spheres). E is softened to
    /// 5 MPa for the run so that the time step (a fraction of the Rayleigh
    /// time, ∝ E^−1/2) is affordable; the stresses in a settling column are
    /// a few Pa, so the overlaps stay below 1e-3 d.
    fn default() -> Self {
        Material {
            youngs: 5e6,
            youngs_real: 63e9,
            poisson: 0.23,
            restitution: 0.97,
            friction: 0.092,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    /// About how many particles the slab should hold.
    pub target_particles: usize,
    pub material: Material,
    /// Time step as a fraction of the smallest particle's Rayleigh time.
    pub rayleigh_fraction: f64,
    /// Types (drag classes) a species with a size range is split into.
    pub size_classes: usize,
    /// Overrides.
    pub dt: Option<f64>,
    pub end: Option<f64>,
    pub write_interval: Option<f64>,
    pub case_file: String,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            target_particles: 3000,
            material: Material::default(),
            rayleigh_fraction: 0.2,
            size_classes: 12,
            dt: None,
            end: None,
            write_interval: None,
            case_file: String::new(),
        }
    }
}

/// One DEM particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub diameter: f64,
    pub species: usize,
    /// LIGGGHTS atom type (1-based): a species' size class.
    pub atom_type: usize,
}

/// One LIGGGHTS atom type: a size class of a species.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtomType {
    pub species: usize,
    /// Diameter range of the class [m] and the diameter γ is taken at.
    pub d_lo: f64,
    pub d_hi: f64,
    pub d_mid: f64,
    /// Terminal velocity (Schiller–Naumann) [m/s] and linear drag coefficient [kg/s].
    pub v_terminal: f64,
    pub gamma: f64,
}

/// Terminal velocity [m/s] of a sphere in a liquid at rest with the
/// Schiller–Naumann drag 3πμd (1 + 0.15 Re^0.687) v.
pub fn terminal_velocity(d: f64, rho_p: f64, rho_f: f64, mu: f64, g: f64) -> f64 {
    let w = (rho_p - rho_f) * g * std::f64::consts::PI / 6.0 * d.powi(3);
    let stokes = 3.0 * std::f64::consts::PI * mu * d;
    let mut v = w / stokes;
    for _ in 0..200 {
        let re = rho_f * v.abs() * d / mu;
        v = w / (stokes * (1.0 + 0.15 * re.powf(0.687)));
    }
    v
}

/// The atom types: `classes` diameter classes per species with a size range
/// (one for a fixed size), in species order.
pub fn atom_types(scene: &Scene, classes: usize) -> Vec<AtomType> {
    let g = {
        let v = scene.gravity;
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    };
    let mut out = Vec::new();
    for (si, sp) in scene.species.iter().enumerate() {
        let smp = DiameterSampler::new(&sp.size, Basis::Number);
        let (lo, hi) = (smp.sample(0.0), smp.sample(1.0));
        let k = if hi > lo { classes.max(1) } else { 1 };
        for c in 0..k {
            let d_lo = lo + (hi - lo) * c as f64 / k as f64;
            let d_hi = lo + (hi - lo) * (c + 1) as f64 / k as f64;
            let d_mid = 0.5 * (d_lo + d_hi);
            let (v, gamma) = match &scene.fluid {
                Some(f) => {
                    let v = terminal_velocity(d_mid, sp.density, f.density, f.viscosity, g);
                    let w =
                        (sp.density - f.density) * g * std::f64::consts::PI / 6.0 * d_mid.powi(3);
                    let gamma = if v != 0.0 {
                        w / v
                    } else {
                        3.0 * std::f64::consts::PI * f.viscosity * d_mid
                    };
                    (v, gamma)
                }
                None => (f64::INFINITY, 0.0),
            };
            out.push(AtomType {
                species: si,
                d_lo,
                d_hi,
                d_mid,
                v_terminal: v,
                gamma,
            });
        }
    }
    out
}

/// The type (1-based) of a particle of species `sp` and diameter `d`.
fn type_of(types: &[AtomType], sp: usize, d: f64) -> usize {
    let mut last = 0;
    for (i, t) in types.iter().enumerate() {
        if t.species == sp {
            last = i;
            if d < t.d_hi {
                return i + 1;
            }
        }
    }
    last + 1
}

/// Rayleigh time of a sphere [s]: π r √(ρ/G) / (0.1631 ν + 0.8766).
pub fn rayleigh_time(diameter: f64, density: f64, youngs: f64, poisson: f64) -> f64 {
    let g = youngs / (2.0 * (1.0 + poisson));
    std::f64::consts::PI * 0.5 * diameter * (density / g).sqrt() / (0.1631 * poisson + 0.8766)
}

/// The simulated box: the scene's domain with the transverse extents
/// scaled by `w` (≤ 1) from the origin.
#[derive(Debug, Clone, Copy)]
struct Slab {
    lo: [f64; 3],
    hi: [f64; 3],
    periodic: [bool; 3],
    /// Transverse scale factor.
    w: f64,
}

fn mean_particle_volume(s: &DiameterSampler) -> f64 {
    std::f64::consts::PI / 6.0 * s.moment(3)
}

/// Random sequential insertion of the fills' particles into the slab.
fn place(scene: &Scene, slab: &Slab, gaxis: usize, types: &[AtomType]) -> Result<Vec<Particle>> {
    let mut rng = Pcg64::seed_from_u64(scene.seed.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0xDE11);
    let samplers: Vec<DiameterSampler> = scene
        .species
        .iter()
        .map(|s| DiameterSampler::new(&s.size, Basis::Number))
        .collect();
    let dmax = samplers
        .iter()
        .map(|s| s.sample(1.0))
        .fold(0.0f64, f64::max);
    // Draw all diameters first, then insert the largest first (denser packs).
    let mut todo: Vec<(usize, usize, f64)> = Vec::new(); // (fill, species, d)
    let mut boxes = Vec::new();
    for (fi, f) in scene.fills.iter().enumerate() {
        let (rmin, rmax) = f.region.bounds();
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for a in 0..3 {
            let (o, s) = (scene.grid.origin[a], if a == gaxis { 1.0 } else { slab.w });
            lo[a] = (o + (rmin[a] - o) * s).max(slab.lo[a]);
            hi[a] = (o + (rmax[a] - o) * s).min(slab.hi[a]);
        }
        if (0..3).any(|a| hi[a] <= lo[a]) {
            boxes.push((lo, hi));
            continue;
        }
        let vol: f64 = (0..3).map(|a| hi[a] - lo[a]).product();
        let n =
            (f.volume_fraction * vol / mean_particle_volume(&samplers[f.species])).round() as usize;
        for _ in 0..n {
            todo.push((fi, f.species, samplers[f.species].sample(rng.gen::<f64>())));
        }
        boxes.push((lo, hi));
    }
    todo.sort_by(|a, b| b.2.total_cmp(&a.2));
    // Hash grid of cell size dmax.
    let size = [0, 1, 2].map(|a| slab.hi[a] - slab.lo[a]);
    let nc = [0, 1, 2].map(|a| ((size[a] / dmax).floor() as usize).max(1));
    let cell_of = |x: [f64; 3]| -> [usize; 3] {
        [0, 1, 2].map(|a| (((x[a] - slab.lo[a]) / size[a] * nc[a] as f64) as usize).min(nc[a] - 1))
    };
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nc[0] * nc[1] * nc[2]];
    let mut out: Vec<Particle> = Vec::with_capacity(todo.len());
    for (fi, sp, d) in todo {
        let (blo, bhi) = boxes[fi];
        let r = 0.5 * d;
        let mut placed = false;
        'tries: for _ in 0..2000 {
            let mut x = [0.0; 3];
            for a in 0..3 {
                // Keep a radius off walls; periodic sides need no margin.
                let m = |side: usize| {
                    let at_wall = if side == 0 {
                        blo[a] <= slab.lo[a]
                    } else {
                        bhi[a] >= slab.hi[a]
                    };
                    if !slab.periodic[a] && at_wall {
                        r * 1.001
                    } else {
                        0.0
                    }
                };
                let (l, h) = (blo[a] + m(0), bhi[a] - m(1));
                if h <= l {
                    break 'tries;
                }
                x[a] = l + rng.gen::<f64>() * (h - l);
            }
            let c = cell_of(x);
            for dz in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dx in -1i64..=1 {
                        let mut n = [0usize; 3];
                        let mut skip = false;
                        for (a, dd) in [dx, dy, dz].into_iter().enumerate() {
                            let v = c[a] as i64 + dd;
                            if v < 0 || v >= nc[a] as i64 {
                                if slab.periodic[a] {
                                    n[a] = v.rem_euclid(nc[a] as i64) as usize;
                                } else {
                                    skip = true;
                                }
                            } else {
                                n[a] = v as usize;
                            }
                        }
                        if skip {
                            continue;
                        }
                        for &q in &grid[n[0] + nc[0] * (n[1] + nc[1] * n[2])] {
                            let p = &out[q];
                            let mut d2 = 0.0;
                            for a in 0..3 {
                                let mut dxa = x[a] - p.pos[a];
                                if slab.periodic[a] {
                                    dxa -= size[a] * (dxa / size[a]).round();
                                }
                                d2 += dxa * dxa;
                            }
                            let rr = r + 0.5 * p.diameter;
                            if d2 < rr * rr {
                                continue 'tries;
                            }
                        }
                    }
                }
            }
            let cc = cell_of(x);
            grid[cc[0] + nc[0] * (cc[1] + nc[1] * cc[2])].push(out.len());
            out.push(Particle {
                pos: x,
                vel: scene.fills[fi].velocity,
                diameter: d,
                species: sp,
                atom_type: type_of(types, sp, d),
            });
            placed = true;
            break;
        }
        if !placed {
            return Err(Error::Unsupported {
                code: CODE,
                what: format!(
                    "fill {fi} is too dense for random insertion (placed {} particles); \
                     dense fills need a pour-and-settle start",
                    out.len()
                ),
            });
        }
    }
    Ok(out)
}

/// Writes the LIGGGHTS input (`in.liggghts`, `particles.data`) into `out`.
pub fn export(scene: &Scene, out: &Path, opt: &Options) -> Result<ExportMeta> {
    scene_util::check_supported(scene, CODE)?;
    let (gaxis, _) = scene_util::gravity_axis(scene, CODE)?;
    let g = &scene.grid;
    // Real particles the full domain would hold.
    let mut n_full = 0.0;
    for f in &scene.fills {
        let s = DiameterSampler::new(&scene.species[f.species].size, Basis::Number);
        let (lo, hi) = f.region.bounds();
        let vol: f64 = (0..3)
            .map(|a| (hi[a].min(g.origin[a] + g.size[a]) - lo[a].max(g.origin[a])).max(0.0))
            .product();
        n_full += f.volume_fraction * vol / mean_particle_volume(&s);
    }
    let dmax = scene
        .species
        .iter()
        .map(|s| DiameterSampler::new(&s.size, Basis::Number).sample(1.0))
        .fold(0.0f64, f64::max);
    let trans: Vec<usize> = (0..3).filter(|&a| a != gaxis).collect();
    let mut w = (opt.target_particles as f64 / n_full).sqrt().min(1.0);
    // At least 5 of the largest particles across the slab.
    for &a in &trans {
        w = w.max((5.0 * dmax / g.size[a]).min(1.0));
    }
    let full = w >= 1.0;
    let mut slab = Slab {
        lo: g.origin,
        hi: [0, 1, 2].map(|a| g.origin[a] + g.size[a]),
        periodic: [0, 1, 2].map(|a| matches!(scene.boundaries[a][0], Boundary::Periodic)),
        w: if full { 1.0 } else { w },
    };
    if !full {
        for &a in &trans {
            slab.hi[a] = g.origin[a] + g.size[a] * w;
            slab.periodic[a] = true;
        }
    }
    let types = atom_types(scene, opt.size_classes);
    let particles = place(scene, &slab, gaxis, &types)?;
    let np = particles.len();

    // Time step.
    let m = &opt.material;
    let mut dt_ray = f64::INFINITY;
    let mut tau_min = f64::INFINITY;
    for s in &scene.species {
        let dmin = DiameterSampler::new(&s.size, Basis::Number).sample(0.0);
        dt_ray = dt_ray.min(rayleigh_time(dmin, s.density, m.youngs, m.poisson));
        if let Some(f) = &scene.fluid {
            tau_min = tau_min.min(s.density * dmin * dmin / (18.0 * f.viscosity));
        }
    }
    let dt_max = opt
        .dt
        .unwrap_or((opt.rayleigh_fraction * dt_ray).min(0.2 * tau_min));
    let end = opt.end.unwrap_or(scene.time.end);
    let write_interval = scene_util::write_interval(scene, end, opt.write_interval);
    // Δt ≤ dt_max dividing the write interval, so that dumps fall on the
    // output times and the last one on the end time.
    let every = ((write_interval / dt_max) * (1.0 - 1e-12)).ceil().max(1.0) as u64;
    let dt = write_interval / every as f64;
    let steps = (end / dt).round() as u64;

    let area: f64 = trans.iter().map(|&a| slab.hi[a] - slab.lo[a]).product();
    let mut notes = vec![
        format!(
            "DEM of real particles (no coarse-graining of size): {np} particles in a {} box of {} × {} m cross-section \
             and the full {} m height{}",
            if full { "full-domain" } else { "periodic slab" },
            num(slab.hi[trans[0]] - slab.lo[trans[0]]),
            num(slab.hi[trans[1]] - slab.lo[trans[1]]),
            num(g.size[gaxis]),
            if full {
                String::new()
            } else {
                format!(
                    " (the case's cross-section scaled by {:.4} per side, side walls replaced by periodic boundaries; \
                     the full vessel would hold {:.3e} particles)",
                    w, n_full
                )
            }
        ),
        format!(
            "fluid at rest as external forces: buoyancy as reduced gravity g(1 − ρf/ρp) per species; linear drag −γv with γ \
             per size class ({} types) matching the Schiller–Naumann terminal velocity, γ = 3πμd(1 + 0.15 Re_t^0.687); \
             this leaves out hindered settling (no θf^-2.65) and the back-flow of displaced liquid",
            types.len()
        ),
        format!(
            "Hertz–Mindlin contacts (hertz, tangential history): E {} Pa (glass {} Pa, softened for the time step), \
             ν {}, e {}, μ {} (glass beads, Foerster et al. 1994); dry restitution, no lubrication",
            num(m.youngs), num(m.youngs_real), num(m.poisson), num(m.restitution), num(m.friction)
        ),
        format!(
            "time step {} s = {:.3} of the smallest particle's Rayleigh time {} s (and ≤ 0.2 of its Stokes response time {} s)",
            num(dt),
            dt / dt_ray,
            num(dt_ray),
            num(tau_min)
        ),
    ];
    if scene.fluid.is_none() {
        notes[1] = "no fluid in the case: no drag, no buoyancy".into();
    }

    write_file(
        &out.join("particles.data"),
        &data_file(scene, &slab, &particles, types.len()),
    )?;
    write_file(
        &out.join("in.liggghts"),
        &input_script(scene, &slab, &types, dt, steps, every, m, &notes),
    )?;
    let mut tt = String::from("type,species,d_lo_m,d_hi_m,d_mid_m,v_terminal_m_s,gamma_kg_s\n");
    for (i, t) in types.iter().enumerate() {
        let _ = writeln!(
            tt,
            "{},{},{},{},{},{},{}",
            i + 1,
            t.species,
            t.d_lo,
            t.d_hi,
            t.d_mid,
            t.v_terminal,
            t.gamma
        );
    }
    write_file(&out.join("types.csv"), &tt)?;
    std::fs::create_dir_all(out.join("dump")).map_err(|e| Error::io(out.join("dump"), e))?;
    let meta = ExportMeta {
        code: CODE.into(),
        case_name: scene.name.clone(),
        case_file: opt.case_file.clone(),
        species: scene.species.iter().map(|s| s.name.clone()).collect(),
        cells: 0,
        parcels: np,
        real_particles: np as f64,
        dt,
        steps,
        end_time: end,
        write_interval: every as f64 * dt,
        profile: ProfileSpec {
            axis: gaxis,
            lo: g.origin[gaxis],
            hi: g.origin[gaxis] + g.size[gaxis],
            bins: g.cells[gaxis],
            area,
        },
        notes,
    };
    meta.write(out)?;
    Ok(meta)
}

fn data_file(scene: &Scene, slab: &Slab, p: &[Particle], ntypes: usize) -> String {
    let mut s = format!(
        "LIGGGHTS data file written by cpfd-compare (case {})\n\n{} atoms\n{} atom types\n\n",
        scene.name,
        p.len(),
        ntypes
    );
    for a in 0..3 {
        let _ = writeln!(
            s,
            "{} {} {}lo {}hi",
            num(slab.lo[a]),
            num(slab.hi[a]),
            AXES[a],
            AXES[a]
        );
    }
    s.push_str("\nAtoms\n\n");
    for (i, q) in p.iter().enumerate() {
        let _ = writeln!(
            s,
            "{} {} {} {} {} {} {}",
            i + 1,
            q.atom_type,
            num(q.diameter),
            num(scene.species[q.species].density),
            num(q.pos[0]),
            num(q.pos[1]),
            num(q.pos[2])
        );
    }
    if p.iter().any(|q| q.vel != [0.0; 3]) {
        s.push_str("\nVelocities\n\n");
        for (i, q) in p.iter().enumerate() {
            let _ = writeln!(
                s,
                "{} {} {} {} 0 0 0",
                i + 1,
                num(q.vel[0]),
                num(q.vel[1]),
                num(q.vel[2])
            );
        }
    }
    s
}

#[allow(clippy::too_many_arguments)]
fn input_script(
    scene: &Scene,
    slab: &Slab,
    types: &[AtomType],
    dt: f64,
    steps: u64,
    every: u64,
    m: &Material,
    notes: &[String],
) -> String {
    let nt = types.len();
    let mut s = format!(
        "# LIGGGHTS 3.8 input written by cpfd-compare from case `{}`; edit the case, not this.\n#\n",
        scene.name
    );
    for n in notes {
        let _ = writeln!(s, "# * {n}");
    }
    let bc: Vec<&str> = (0..3)
        .map(|a| if slab.periodic[a] { "p" } else { "f" })
        .collect();
    let dmax = scene
        .species
        .iter()
        .map(|sp| DiameterSampler::new(&sp.size, Basis::Number).sample(1.0))
        .fold(0.0f64, f64::max);
    let _ = write!(
        s,
        "\natom_style      granular\natom_modify     map array\nboundary        {} {} {}\nnewton          off\n\
         communicate     single vel yes\nunits           si\n\nread_data       particles.data\n\n\
         neighbor        {} bin\nneigh_modify    delay 0\n\n",
        bc[0], bc[1], bc[2],
        num(0.5 * dmax)
    );
    if m.youngs < 5e6 {
        // LIGGGHTS refuses E < 5 MPa in SI units unless told.
        s.push_str("soft_particles  yes\n");
    }
    let per_type = |v: f64| vec![num(v); nt].join(" ");
    let per_pair = |v: f64| vec![num(v); nt * nt].join(" ");
    let _ = write!(
        s,
        "fix             m1 all property/global youngsModulus peratomtype {}\n\
         fix             m2 all property/global poissonsRatio peratomtype {}\n\
         fix             m3 all property/global coefficientRestitution peratomtypepair {nt} {}\n\
         fix             m4 all property/global coefficientFriction peratomtypepair {nt} {}\n\n\
         pair_style      gran model hertz tangential history\npair_coeff      * *\n\ntimestep        {}\n\n",
        per_type(m.youngs),
        per_type(m.poisson),
        per_pair(m.restitution),
        per_pair(m.friction),
        num(dt)
    );
    for a in 0..3 {
        if slab.periodic[a] {
            continue;
        }
        for (side, x) in [(0, slab.lo[a]), (1, slab.hi[a])] {
            let _ = writeln!(
                s,
                "fix             wall_{}{} all wall/gran model hertz tangential history primitive type 1 {}plane {}",
                AXES[a],
                if side == 0 { "lo" } else { "hi" },
                AXES[a],
                num(x)
            );
        }
    }
    let gv = scene.gravity;
    let gmag = (gv[0] * gv[0] + gv[1] * gv[1] + gv[2] * gv[2]).sqrt();
    let dir = format!(
        "{} {} {}",
        num(gv[0] / gmag),
        num(gv[1] / gmag),
        num(gv[2] / gmag)
    );
    s.push('\n');
    for (si, sp) in scene.species.iter().enumerate() {
        let list: Vec<String> = (0..nt)
            .filter(|&i| types[i].species == si)
            .map(|i| (i + 1).to_string())
            .collect();
        let _ = writeln!(s, "group           sp{si} type {}", list.join(" "));
        let (g_red, what) = match &scene.fluid {
            Some(f) => (
                gmag * (1.0 - f.density / sp.density),
                format!("g (1 - {}/{})", num(f.density), num(sp.density)),
            ),
            None => (gmag, "g".to_string()),
        };
        let _ = writeln!(
            s,
            "# species {si} `{}`: buoyancy as reduced gravity {what}\nfix             grav{si} sp{si} gravity {} vector {dir}",
            sp.name,
            num(g_red)
        );
    }
    if let Some(f) = &scene.fluid {
        let g0 = types[0].gamma;
        let _ = write!(
            s,
            "\n# The liquid at rest (ρf {} kg/m³, μ {} Pa s): linear drag F = -γ v per type,\n\
             # γ = 3πμd(1 + 0.15 Re_t^0.687) at the class's terminal velocity (types.csv).\n\
             fix             liquid all viscous {}",
            num(f.density),
            num(f.viscosity),
            num(g0)
        );
        for (i, t) in types.iter().enumerate() {
            let _ = write!(s, " scale {} {}", i + 1, num(t.gamma / g0));
        }
        s.push('\n');
    }
    let _ = write!(
        s,
        "\nfix             integr all nve/sphere\n\n\
         compute         ke all ke\nthermo_style    custom step atoms c_ke\nthermo          {}\n\
         thermo_modify   lost ignore norm no\n\n\
         dump            dmp all custom {every} dump/particles.*.dump id type x y z vx vy vz radius\n\n\
         run             {steps}\n",
        (steps / 20).max(1)
    );
    s
}

/// Parses one LIGGGHTS/LAMMPS `dump custom` file: the timestep and the
/// particles as carriers along `axis`; `species_of[type − 1]` is the species
/// of an atom type (types not listed count as species type − 1).
pub fn parse_dump(
    text: &str,
    axis: usize,
    species_of: &[usize],
) -> std::result::Result<(u64, Vec<Carrier>), String> {
    let mut lines = text.lines();
    let mut step = None;
    let mut out = Vec::new();
    while let Some(l) = lines.next() {
        let l = l.trim();
        if l.starts_with("ITEM: TIMESTEP") {
            step = Some(
                lines
                    .next()
                    .ok_or("no timestep value")?
                    .trim()
                    .parse::<u64>()
                    .map_err(|e| format!("bad timestep: {e}"))?,
            );
        } else if let Some(cols) = l.strip_prefix("ITEM: ATOMS") {
            let cols: Vec<&str> = cols.split_whitespace().collect();
            let col = |n: &str| {
                cols.iter()
                    .position(|c| *c == n)
                    .ok_or_else(|| format!("dump has no `{n}` column"))
            };
            let ix = col(["x", "y", "z"][axis])?;
            let it = col("type")?;
            let ir = col("radius")?;
            for row in lines.by_ref() {
                let f: Vec<&str> = row.split_whitespace().collect();
                if f.is_empty() {
                    continue;
                }
                if f.len() < cols.len() {
                    return Err(format!("short atom row `{row}`"));
                }
                let p = |i: usize| {
                    f[i].parse::<f64>()
                        .map_err(|_| format!("bad number `{}`", f[i]))
                };
                let r = p(ir)?;
                let ty = (p(it)? as usize).saturating_sub(1);
                out.push(Carrier {
                    coord: p(ix)?,
                    species: species_of.get(ty).copied().unwrap_or(ty),
                    volume: 4.0 / 3.0 * std::f64::consts::PI * r * r * r,
                });
            }
        }
    }
    Ok((step.ok_or("no ITEM: TIMESTEP")?, out))
}

/// Profiles of every dump of an exported and run LIGGGHTS folder.
pub fn profiles(dir: &Path) -> Result<Vec<Row>> {
    let meta = ExportMeta::read(dir)?;
    let dump = dir.join("dump");
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(&dump)
        .map_err(|e| Error::io(&dump, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "dump"))
        .collect();
    files.sort();
    let species_of = read_types(dir)?;
    let mut frames = Vec::new();
    for f in files {
        let text = crate::error::read_file(&f)?;
        let (step, c) =
            parse_dump(&text, meta.profile.axis, &species_of).map_err(|m| Error::parse(&f, m))?;
        frames.push((step, c));
    }
    frames.sort_by_key(|f| f.0);
    let mut rows = Vec::new();
    for (step, c) in frames {
        rows.extend(profiles::bin(
            step as f64 * meta.dt,
            &c,
            &meta.profile,
            meta.species.len(),
        ));
    }
    Ok(rows)
}

/// The species of each atom type, from `types.csv` of an exported folder.
pub fn read_types(dir: &Path) -> Result<Vec<usize>> {
    let path = dir.join("types.csv");
    let text = crate::error::read_file(&path)?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let sp = line
            .split(',')
            .nth(1)
            .and_then(|f| f.trim().parse::<usize>().ok())
            .ok_or_else(|| Error::parse(&path, format!("line {}: no species column", i + 1)))?;
        out.push(sp);
    }
    Ok(out)
}
