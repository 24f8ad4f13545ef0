//! Export of a hopper scene (internal solids, a gate) to a LIGGGHTS 3.8 DEM
//! run.
//!
//! * **Walls.** cpfd's own triangulation of each solid (`cpfd export-stl
//!   --split`), one ASCII STL per solid, read by `fix mesh/surface`. LIGGGHTS
//!   allows only one mesh-type granular wall fix, so the gate is opened by
//!   deleting that fix at the gate time and re-creating it with the
//!   permanent meshes only.
//! * **Particles.** The case's density and size distribution, every
//!   diameter scaled by the coarse-graining factor `Options::coarse_grain`
//!   (a DEM of the real grains of the CI hopper would need ≈ 10⁶ particles),
//!   so there are `coarse_grain³` times fewer particles. The particles carry
//!   the mass of cpfd's initial parcels (optionally only those below
//!   `Options::fill_top`). They are placed by random sequential insertion
//!   (no overlap, a radius clear of every wall by the case's own distance
//!   function) into the open part of the fill's footprint, loosely (the
//!   column is taller than the fill), and settle under gravity behind the
//!   closed gate until the gate time.
//! * **Air.** Ignored (no drag, no buoyancy): Beverloo's law is for a
//!   granular flow without interstitial-gas effects, and the terminal
//!   velocity of the sand (≈ 2.5 m/s) is far above the orifice velocity
//!   scale √(g D0) ≈ 0.3 m/s. cpfd's run has the air; that is part of the
//!   comparison.
//! * **Output.** `discharge.txt`: time, particle mass and count above the
//!   discharge plane, every `Options::sample_interval`; particles that fall
//!   out of the box through the open tube are deleted by LIGGGHTS (lost
//!   atoms ignored). `dump/` has positions at the case's output interval.

use crate::error::{write_file, Error, Result};
use crate::foam::num;
use crate::hopper::{self, HopperMeta};
use crate::liggghts::rayleigh_time;
use crate::meta::{ExportMeta, ProfileSpec};
use crate::scene_util;
use cpfd::geometry::Geometry;
use cpfd::particles::sampling::DiameterSampler;
use cpfd::scene::{Basis, Scene};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::fmt::Write as _;
use std::path::Path;

const CODE: &str = "liggghts";

/// Contact properties of sand grains (quartz) against each other and
/// against the hopper walls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SandMaterial {
    /// Young's modulus used in the run [Pa] (reduced; see `youngs_real`).
    pub youngs: f64,
    /// Young's modulus of quartz [Pa], for the record.
    pub youngs_real: f64,
    pub poisson: f64,
    /// Particle–particle restitution and sliding friction.
    pub restitution_pp: f64,
    pub friction_pp: f64,
    /// Particle–particle rolling friction (LIGGGHTS `cdt` model), a stand-in
    /// for the grains' non-spherical shape.
    pub rolling_pp: f64,
    /// Particle–wall restitution and friction (from the case's `[walls]`
    /// normal restitution and `[friction]` wall coefficient when given).
    pub restitution_pw: f64,
    pub friction_pw: f64,
    pub rolling_pw: f64,
}

impl Default for SandMaterial {
    /// Quartz: E ≈ 70 GPa, ν 0.25 (handbook values). Grain contacts:
    /// e 0.6, μ 0.5, rolling μr 0.1 — project choices inside the ranges that
    /// DEM calibrations of dry sand report (Coetzee 2017, "Calibration of the
    /// discrete element method", Powder Technol. 310, 104–142). Walls: e 0.3,
    /// μ 0.4 (the case's values; sand on steel 0.3–0.5, targets.md). E is
    /// reduced to 5 MPa by default for an affordable time step: the
    /// pressure in a 3–5 cm bin is ≲ 1 kPa, so the Hertz overlaps stay
    /// below 1 % of a diameter (at 1 MPa about 2 %).
    fn default() -> Self {
        SandMaterial {
            youngs: 5e6,
            youngs_real: 70e9,
            poisson: 0.25,
            restitution_pp: 0.6,
            friction_pp: 0.5,
            rolling_pp: 0.1,
            restitution_pw: 0.3,
            friction_pw: 0.4,
            rolling_pw: 0.1,
        }
    }
}

#[derive(Debug, Clone)]
pub struct Options {
    /// Diameter scale of the DEM particles against the case's (≥ 1).
    pub coarse_grain: f64,
    /// Only cpfd's fill below this height [m] is simulated (`None`: all).
    pub fill_top: Option<f64>,
    pub material: SandMaterial,
    /// Time step as a fraction of the smallest particle's Rayleigh time.
    pub rayleigh_fraction: f64,
    /// Interval of the discharge samples [s].
    pub sample_interval: f64,
    /// Spacing of the STL triangulation [m] (`None`: [`STL_SPACING_CELLS`] of a cell).
    pub stl_spacing: Option<f64>,
    pub dt: Option<f64>,
    pub end: Option<f64>,
    pub write_interval: Option<f64>,
    pub case_file: String,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            coarse_grain: 3.0,
            fill_top: None,
            material: SandMaterial::default(),
            rayleigh_fraction: 0.2,
            sample_interval: 5e-3,
            stl_spacing: None,
            dt: None,
            end: None,
            write_interval: None,
            case_file: String::new(),
        }
    }
}

/// Largest loose insertion fraction random sequential insertion is asked
/// for (its jamming limit for spheres is ≈ 0.38).
const MAX_INSERT_FRACTION: f64 = 0.34;

/// Default STL spacing in cells: 0.8 cell (2 mm for the 2.5 mm hopper
/// grid, 16 facets around the 1 cm orifice). Finer meshes cost LIGGGHTS
/// more wall-neighbour work than the facets change the flow.
const STL_SPACING_CELLS: f64 = 0.8;

/// One DEM particle: position and diameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grain {
    pub pos: [f64; 3],
    pub diameter: f64,
}

/// The open area [m²] of the horizontal slice at height z within the
/// footprint box `lo`–`hi` (a 60 × 60 point count; above the domain top
/// the top slice's).
fn open_area(geo: &Geometry, lo: [f64; 3], hi: [f64; 3], z: f64) -> f64 {
    let n = 60;
    let mut open = 0;
    for i in 0..n {
        for j in 0..n {
            let x = lo[0] + (hi[0] - lo[0]) * (i as f64 + 0.5) / n as f64;
            let y = lo[1] + (hi[1] - lo[1]) * (j as f64 + 0.5) / n as f64;
            if geo.solid_distance([x, y, z]) > 0.0 {
                open += 1;
            }
        }
    }
    (hi[0] - lo[0]) * (hi[1] - lo[1]) * open as f64 / (n * n) as f64
}

/// Random sequential insertion of `diameters` (largest first) into the open
/// part of the box `lo`–`hi`, each a radius (plus `clear`) away from every
/// wall by the case's conservative distance function.
fn insert(
    geo: &Geometry,
    lo: [f64; 3],
    hi: [f64; 3],
    mut diameters: Vec<f64>,
    clear: f64,
    seed: u64,
) -> Result<Vec<Grain>> {
    let mut rng = Pcg64::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x0040_77E5);
    diameters.sort_by(|a, b| b.total_cmp(a));
    let dmax = diameters.first().copied().unwrap_or(0.0);
    let size = [0, 1, 2].map(|a| hi[a] - lo[a]);
    let nc = [0, 1, 2].map(|a| ((size[a] / dmax).floor() as usize).max(1));
    let cell_of = |x: [f64; 3]| -> [usize; 3] {
        [0, 1, 2].map(|a| (((x[a] - lo[a]) / size[a] * nc[a] as f64) as usize).min(nc[a] - 1))
    };
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nc[0] * nc[1] * nc[2]];
    let mut out: Vec<Grain> = Vec::with_capacity(diameters.len());
    for d in diameters {
        let r = 0.5 * d;
        let mut placed = false;
        'tries: for _ in 0..20000 {
            let x = [0, 1, 2].map(|a| lo[a] + r + rng.gen::<f64>() * (size[a] - 2.0 * r));
            if geo.solid_distance(x) < r + clear {
                continue;
            }
            let c = cell_of(x);
            for k in c[2].saturating_sub(1)..(c[2] + 2).min(nc[2]) {
                for j in c[1].saturating_sub(1)..(c[1] + 2).min(nc[1]) {
                    for i in c[0].saturating_sub(1)..(c[0] + 2).min(nc[0]) {
                        for &q in &grid[i + nc[0] * (j + nc[1] * k)] {
                            let p = &out[q];
                            let d2: f64 = (0..3).map(|a| (x[a] - p.pos[a]).powi(2)).sum();
                            let rr = r + 0.5 * p.diameter;
                            if d2 < rr * rr {
                                continue 'tries;
                            }
                        }
                    }
                }
            }
            grid[c[0] + nc[0] * (c[1] + nc[1] * c[2])].push(out.len());
            out.push(Grain {
                pos: x,
                diameter: d,
            });
            placed = true;
            break;
        }
        if !placed {
            return Err(Error::Unsupported {
                code: CODE,
                what: format!(
                    "random insertion stalled after {} particles (the loose fill is too dense); \
                     use a larger --coarse-grain or a lower --fill-top",
                    out.len()
                ),
            });
        }
    }
    Ok(out)
}

/// Writes the LIGGGHTS hopper input (`in.liggghts`, `particles.data`, one
/// STL per solid under `meshes/`, `hopper.json`, `export.json`) into `out`.
pub fn export(scene: &Scene, out: &Path, opt: &Options) -> Result<ExportMeta> {
    let mut hm: HopperMeta = hopper::hopper_meta(scene, CODE)?;
    if !(opt.coarse_grain >= 1.0 && opt.coarse_grain.is_finite()) {
        return Err(Error::Other(format!(
            "--coarse-grain must be ≥ 1, not {}",
            opt.coarse_grain
        )));
    }
    let g = &scene.grid;
    let top = g.origin[2] + g.size[2];
    let sp = &scene.species[0];
    let cg = opt.coarse_grain;
    hm.coarse_grain = cg;
    let smp = DiameterSampler::new(&sp.size, Basis::Number);
    let (dmin, dmax) = (cg * smp.sample(0.0), cg * smp.sample(1.0));

    // The mass to simulate: cpfd's initial parcels (below fill_top).
    let parcels = scene_util::initial_parcels(scene);
    let mut mass = 0.0;
    let mut zmax_fill = f64::NEG_INFINITY;
    for p in 0..parcels.len() {
        let z = parcels.pos[p][2];
        if opt.fill_top.is_some_and(|t| z > t) {
            continue;
        }
        mass +=
            parcels.np[p] * sp.density * std::f64::consts::PI / 6.0 * parcels.diameter[p].powi(3);
        zmax_fill = zmax_fill.max(z);
    }
    if mass <= 0.0 {
        return Err(Error::Other(format!(
            "no fill below --fill-top {:?} m",
            opt.fill_top
        )));
    }
    let mean_vol = std::f64::consts::PI / 6.0 * cg.powi(3) * smp.moment(3);
    let n = (mass / (sp.density * mean_vol)).round() as usize;
    let mut rng = Pcg64::seed_from_u64(scene.seed ^ 0x00C0_A75E);
    let diameters: Vec<f64> = (0..n).map(|_| cg * smp.sample(rng.gen::<f64>())).collect();
    let v_solid: f64 = diameters
        .iter()
        .map(|d| std::f64::consts::PI / 6.0 * d.powi(3))
        .sum();

    // The footprint: the fills' boxes in x, y; from the lowest fill up to
    // the height whose open volume takes the solids at MAX_INSERT_FRACTION.
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for f in &scene.fills {
        let (a, b) = f.region.bounds();
        for k in 0..3 {
            lo[k] = lo[k].min(a[k]).max(g.origin[k]);
            hi[k] = hi[k].max(b[k]).min(g.origin[k] + g.size[k]);
        }
    }
    let (_, geo) = Geometry::for_scene(scene);
    let dz = 0.25e-3;
    let mut z = lo[2];
    let mut open = 0.0;
    let z_cap = top - dmax;
    while z < z_cap && open * MAX_INSERT_FRACTION < v_solid {
        open += open_area(&geo, lo, hi, z + 0.5 * dz) * dz;
        z += dz;
    }
    let insert_fraction = v_solid / open;
    if insert_fraction > MAX_INSERT_FRACTION * 1.06 {
        return Err(Error::Unsupported {
            code: CODE,
            what: format!(
                "{n} particles of {:.3e} m³ need a loose fraction {insert_fraction:.3} in the open bin below \
                 z = {} m (at most {MAX_INSERT_FRACTION}); use a larger --coarse-grain or a lower --fill-top",
                v_solid,
                num(z_cap)
            ),
        });
    }
    hi[2] = z;
    let spacing = opt.stl_spacing.unwrap_or(
        STL_SPACING_CELLS
            * (0..3)
                .map(|a| g.size[a] / g.cells[a] as f64)
                .fold(f64::INFINITY, f64::min),
    );
    // The STL facets cut up to about a tenth of a spacing into the open
    // region; keep that much more clearance.
    let grains = insert(&geo, lo, hi, diameters, 0.1 * spacing, scene.seed)?;
    let m_dem: f64 = grains
        .iter()
        .map(|q| sp.density * std::f64::consts::PI / 6.0 * q.diameter.powi(3))
        .sum();

    // Walls.
    let margin = 2.0 * spacing;
    let stls = hopper::write_stls(scene, &out.join("meshes"), spacing, margin)?;
    for gname in &hm.gates {
        if !stls.iter().any(|s| &s.name == gname) {
            return Err(Error::Other(format!(
                "the gate `{gname}` has no surface inside the domain"
            )));
        }
    }

    // Time step: a fraction of the Rayleigh time of the smallest particle.
    let m = opt.material;
    let dt_ray = rayleigh_time(dmin, sp.density, m.youngs, m.poisson);
    let dt_max = opt.dt.unwrap_or(opt.rayleigh_fraction * dt_ray);
    let end = opt.end.unwrap_or(scene.time.end);
    if hm.gate_time >= end {
        return Err(Error::Other(format!(
            "the end time {end} s is not after the gate time {} s",
            hm.gate_time
        )));
    }
    // Δt dividing the sample interval; the samples, the dumps and the gate
    // time fall on steps.
    let sample_every = ((opt.sample_interval / dt_max) * (1.0 - 1e-12))
        .ceil()
        .max(1.0) as u64;
    let dt = opt.sample_interval / sample_every as f64;
    let write_interval = scene_util::write_interval(scene, end, opt.write_interval);
    let dump_every = ((write_interval / dt).round() as u64).max(1);
    let gate_step = (hm.gate_time / dt).round() as u64;
    let steps = (end / dt).round() as u64;

    // The box: the domain and the mesh margin; open below the tube so that
    // the discharged particles leave and are deleted.
    let box_lo = [
        g.origin[0] - margin,
        g.origin[1] - margin,
        g.origin[2] - 2.0 * dmax,
    ];
    let box_hi = [
        g.origin[0] + g.size[0] + margin,
        g.origin[1] + g.size[1] + margin,
        top + margin,
    ];

    let wall_pw = scene.walls.normal_restitution;
    let mut m = m;
    m.restitution_pw = wall_pw;
    if let Some(fr) = &scene.friction {
        m.friction_pw = fr.wall_coefficient;
    }
    let notes = vec![
        format!(
            "{}: the case's sand ({} kg/m³, its size distribution by number) with every diameter × {cg} ({} – {} m), \
             {} particles carrying the fill mass {:.5} kg (cpfd's initial parcels{}); {}",
            if cg == 1.0 {
                "DEM of the case's own grains (no coarse-graining)"
            } else {
                "DEM with coarse-grained particles"
            },
            num(sp.density),
            num(dmin),
            num(dmax),
            grains.len(),
            m_dem,
            match opt.fill_top {
                Some(t) => format!(" below z = {} m; the case's whole fill is {:.5} kg", num(t), hm.fill_mass),
                None => String::new(),
            },
            if cg == 1.0 {
                "the same grains as cpfd's parcels stand for".to_string()
            } else {
                format!("the real grains would number {:.3e}", grains.len() as f64 * cg.powi(3))
            }
        ),
        format!(
            "fill: random sequential insertion at a loose fraction {insert_fraction:.3} into the open bin from z = {} to {} m \
             (cpfd's fill reaches z = {} m at θ 0.6); it settles under gravity behind the closed gate",
            num(lo[2]),
            num(hi[2]),
            num(zmax_fill)
        ),
        "air ignored: no drag, no buoyancy, no interstitial pressure (cpfd's run has the air)".into(),
        format!(
            "Hertz–Mindlin (hertz, tangential history, rolling friction cdt): E {} Pa (quartz {} Pa, reduced), ν {}; \
             particle–particle e {}, μ {}, μr {}; particle–wall e {}, μ {}, μr {}",
            num(m.youngs),
            num(m.youngs_real),
            num(m.poisson),
            num(m.restitution_pp),
            num(m.friction_pp),
            num(m.rolling_pp),
            num(m.restitution_pw),
            num(m.friction_pw),
            num(m.rolling_pw)
        ),
        format!(
            "time step {} s = {:.3} of the Rayleigh time {} s of the smallest particle ({} m)",
            num(dt),
            dt / dt_ray,
            num(dt_ray),
            num(dmin)
        ),
        format!(
            "walls: cpfd's triangulation of each solid at spacing {} m (meshes/*.stl: {}); the gate mesh leaves the \
             wall fix at t = {} s (step {gate_step})",
            num(spacing),
            stls.iter()
                .map(|s| format!("{} {} triangles", s.name, s.triangles))
                .collect::<Vec<_>>()
                .join(", "),
            num(gate_step as f64 * dt)
        ),
    ];

    write_file(
        &out.join("particles.data"),
        &data_file(scene, box_lo, box_hi, &grains),
    )?;
    write_file(
        &out.join("in.liggghts"),
        &input_script(
            scene,
            &hm,
            &stls,
            &m,
            &Steps {
                dt,
                gate: gate_step,
                end: steps,
                sample: sample_every,
                dump: dump_every,
            },
            dmax,
            box_hi[2],
            &notes,
        ),
    )?;
    std::fs::create_dir_all(out.join("dump")).map_err(|e| Error::io(out.join("dump"), e))?;
    hm.fill_mass = m_dem;
    hm.write(out)?;
    let meta = ExportMeta {
        code: CODE.into(),
        case_name: scene.name.clone(),
        case_file: opt.case_file.clone(),
        species: vec![sp.name.clone()],
        cells: 0,
        parcels: grains.len(),
        real_particles: grains.len() as f64 * cg.powi(3),
        dt,
        steps,
        end_time: steps as f64 * dt,
        write_interval: dump_every as f64 * dt,
        profile: ProfileSpec {
            axis: 2,
            lo: g.origin[2],
            hi: top,
            bins: g.cells[2],
            area: g.size[0] * g.size[1],
        },
        notes,
    };
    meta.write(out)?;
    Ok(meta)
}

struct Steps {
    dt: f64,
    gate: u64,
    end: u64,
    sample: u64,
    dump: u64,
}

fn data_file(scene: &Scene, lo: [f64; 3], hi: [f64; 3], p: &[Grain]) -> String {
    let rho = scene.species[0].density;
    let mut s = format!(
        "LIGGGHTS data file written by cpfd-compare (hopper case {})\n\n{} atoms\n2 atom types\n\n",
        scene.name,
        p.len()
    );
    for a in 0..3 {
        let ax = ['x', 'y', 'z'][a];
        let _ = writeln!(s, "{} {} {ax}lo {ax}hi", num(lo[a]), num(hi[a]));
    }
    s.push_str("\nAtoms\n\n");
    for (i, q) in p.iter().enumerate() {
        let _ = writeln!(
            s,
            "{} 1 {} {} {} {} {}",
            i + 1,
            num(q.diameter),
            num(rho),
            num(q.pos[0]),
            num(q.pos[1]),
            num(q.pos[2])
        );
    }
    s
}

#[allow(clippy::too_many_arguments)]
fn input_script(
    scene: &Scene,
    hm: &HopperMeta,
    stls: &[hopper::WallStl],
    m: &SandMaterial,
    st: &Steps,
    dmax: f64,
    box_top: f64,
    notes: &[String],
) -> String {
    let mut s = format!(
        "# LIGGGHTS 3.8 hopper input written by cpfd-compare from case `{}`; edit the case, not this.\n\
         # Type 1: the sand; type 2: the walls.\n#\n",
        scene.name
    );
    for n in notes {
        let _ = writeln!(s, "# * {n}");
    }
    let _ = write!(
        s,
        "\natom_style      granular\natom_modify     map array\nboundary        f f f\nnewton          off\n\
         communicate     single vel yes\nunits           si\n\nread_data       particles.data\n\n\
         neighbor        {} bin\nneigh_modify    delay 0\n\n",
        num(0.5 * dmax)
    );
    if m.youngs < 5e6 {
        s.push_str("soft_particles  yes\n");
    }
    let pair = |pp: f64, pw: f64| format!("{} {} {} {}", num(pp), num(pw), num(pw), num(pw));
    let _ = write!(
        s,
        "fix             m1 all property/global youngsModulus peratomtype {e} {e}\n\
         fix             m2 all property/global poissonsRatio peratomtype {nu} {nu}\n\
         fix             m3 all property/global coefficientRestitution peratomtypepair 2 {}\n\
         fix             m4 all property/global coefficientFriction peratomtypepair 2 {}\n\
         fix             m5 all property/global coefficientRollingFriction peratomtypepair 2 {}\n\n\
         pair_style      gran model hertz tangential history rolling_friction cdt\npair_coeff      * *\n\n\
         timestep        {}\n\n",
        pair(m.restitution_pp, m.restitution_pw),
        pair(m.friction_pp, m.friction_pw),
        pair(m.rolling_pp, m.rolling_pw),
        num(st.dt),
        e = num(m.youngs),
        nu = num(m.poisson),
    );
    let mut perm = Vec::new();
    let mut all = Vec::new();
    for w in stls {
        let id = format!("mesh_{}", w.name);
        let _ = writeln!(
            s,
            "fix             {id} all mesh/surface file meshes/{} type 2 curvature_tolerant yes",
            w.file
        );
        if !w.gate {
            perm.push(id.clone());
        }
        all.push(id);
    }
    let wall = |ids: &[String]| {
        format!(
            "fix             walls all wall/gran model hertz tangential history rolling_friction cdt mesh n_meshes {} meshes {}\n",
            ids.len(),
            ids.join(" ")
        )
    };
    s.push_str(&wall(&all));
    let _ = write!(
        s,
        "\nfix             grav all gravity {} vector 0 0 -1\nfix             integr all nve/sphere\n\n\
         # The discharge: particle mass and count above the plane z = {} m (cpfd's `{}` monitor).\n\
         region          above block INF INF INF INF {} {} units box\n\
         variable        t equal step*{}\nvariable        mabove equal mass(all,above)\n\
         variable        nabove equal count(all,above)\n\
         fix             dis all print {} \"${{t}} ${{mabove}} ${{nabove}}\" file discharge.txt screen no title \"t_s mass_above_kg count_above\"\n\n\
         compute         ke all ke\nthermo_style    custom step atoms c_ke v_mabove\nthermo          {}\n\
         thermo_modify   lost ignore norm no\n\n\
         dump            dmp all custom {} dump/particles.*.dump id type x y z vx vy vz radius\n\n\
         # Settling behind the closed gate.\nrun             {}\n\n\
         # The gate opens: the one mesh wall fix is re-created without the gate's mesh.\n\
         unfix           walls\n{}",
        num(-scene.gravity[2]),
        num(hm.plane),
        hm.plane_monitor,
        num(hm.plane),
        num(box_top + 1.0),
        num(st.dt),
        st.sample,
        (st.end / 20).max(1),
        st.dump,
        st.gate,
        wall(&perm)
    );
    for w in stls.iter().filter(|w| w.gate) {
        let _ = writeln!(s, "unfix           mesh_{}", w.name);
    }
    let _ = writeln!(s, "run             {}", st.end - st.gate);
    s
}
