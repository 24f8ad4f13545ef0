//! Initial parcels from the scene's fill regions.

use crate::geometry::Geometry;
use crate::grid::Grid;
use crate::particles::mapping::FaceValidity;
use crate::particles::sampling::DiameterSampler;
use crate::particles::Parcels;
use crate::scene::{Basis, ParcelCount, Placement, Scene};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Per-fill description of what was created (for `cpfd check` and summaries).
#[derive(Debug, Clone, PartialEq)]
pub struct FillReport {
    pub species: usize,
    pub parcels: usize,
    pub real_particles: f64,
    /// Solids volume placed [m³].
    pub solids_volume: f64,
    /// Open volume of the region [m³] (cell parts times the cells' open fractions).
    pub open_volume: f64,
    /// Parcels not placed because no open point was found in their cell's
    /// part of the region (it lies inside a solid there).
    pub skipped: usize,
}

/// A fill that places no parcel because its region lies inside the solids
/// is an error naming it (`fill[i].region`).
pub fn check_fills(reports: &[FillReport]) -> Result<(), super::SetupError> {
    for (i, r) in reports.iter().enumerate() {
        if r.parcels == 0 && (r.open_volume <= 0.0 || r.skipped > 0) {
            return Err(super::SetupError::at_key(
                &format!("fill[{i}].region"),
                "the region lies entirely inside the solids: no parcel can be placed",
            ));
        }
    }
    Ok(())
}

/// Overlap of the box [lo, hi] with cell `ijk`: (min, max, volume).
fn overlap(
    grid: &Grid,
    ijk: [usize; 3],
    lo: [f64; 3],
    hi: [f64; 3],
) -> Option<([f64; 3], [f64; 3], f64)> {
    let mut mn = [0.0; 3];
    let mut mx = [0.0; 3];
    let mut v = 1.0;
    for a in 0..3 {
        let c0 = grid.origin[a] + ijk[a] as f64 * grid.h[a];
        let c1 = c0 + grid.h[a];
        mn[a] = c0.max(lo[a]);
        mx[a] = c1.min(hi[a]);
        if mx[a] <= mn[a] {
            return None;
        }
        v *= mx[a] - mn[a];
    }
    Some((mn, mx, v))
}

/// Creates the parcels of every fill. Parcels are placed uniformly at random
/// within each cell's part of the region (stratified by cell, which keeps
/// the initial θp field smooth), never inside a solid. The real-particle
/// counts are scaled so that each fill's solids volume is exactly
/// `θp × (open volume of the region)`, the open volume of a cell part being
/// its box volume times the cell's open fraction.
pub fn fill_parcels(
    scene: &Scene,
    grid: &Grid,
    geo: &Geometry,
    parcels: &mut Parcels,
) -> Vec<FillReport> {
    let mut reports = Vec::new();
    let mut next_id = parcels.id.iter().max().map(|m| m + 1).unwrap_or(0);
    for (fi, fill) in scene.fills.iter().enumerate() {
        let mut rng = Pcg64::seed_from_u64(
            scene
                .seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(fi as u64),
        );
        let (lo, hi) = fill.region.bounds();
        let species = &scene.species[fill.species];
        let basis = match fill.parcels {
            ParcelCount::PerCell(_) => Basis::Volume,
            ParcelCount::ParticlesPerParcel(_) => Basis::Number,
        };
        let sampler = DiameterSampler::new(&species.size, basis);
        // Open volume of the region per cell.
        let mut parts = Vec::new();
        let mut v_open = 0.0;
        for c in 0..grid.ncells() {
            let ijk = grid.cell_ijk(c);
            if let Some((mn, mx, v)) = overlap(grid, ijk, lo, hi) {
                let vo = v * geo.cell_open[c];
                if vo > 0.0 {
                    parts.push((mn, mx, vo));
                    v_open += vo;
                }
            }
        }
        let v_target = fill.volume_fraction * v_open;
        let cell_vol = grid.cell_volume();
        let count_in = |vo: f64, rng: &mut Pcg64, per_volume: f64| -> usize {
            let x = per_volume * vo;
            let n = x.floor();
            (n as usize) + usize::from(rng.gen::<f64>() < x - n)
        };
        let per_volume = match fill.parcels {
            ParcelCount::PerCell(ppc) => ppc / cell_vol,
            ParcelCount::ParticlesPerParcel(npp) => {
                let mean_vp = std::f64::consts::PI / 6.0 * sampler.moment(3);
                v_target / (npp * mean_vp) / v_open
            }
        };
        let first = parcels.len();
        let mut skipped = 0;
        for (mn, mx, vo) in parts {
            let n = count_in(vo, &mut rng, per_volume);
            let m = if fill.placement == Placement::Lattice {
                (n as f64).cbrt().floor() as usize
            } else {
                0
            };
            let m = if (m + 1).pow(3) <= n { m + 1 } else { m };
            for q in 0..n {
                let mut x = [0.0; 3];
                if q < m * m * m {
                    // Centre of sub-cell q of an m × m × m lattice over the cell part.
                    let sub = [q % m, (q / m) % m, q / (m * m)];
                    for a in 0..3 {
                        x[a] = mn[a] + (sub[a] as f64 + 0.5) / m as f64 * (mx[a] - mn[a]);
                    }
                } else {
                    for a in 0..3 {
                        x[a] = mn[a] + rng.gen::<f64>() * (mx[a] - mn[a]);
                    }
                }
                for _try in 0..1000 {
                    if geo.solids.is_empty() || geo.solid_distance(x) > 0.0 {
                        break;
                    }
                    for a in 0..3 {
                        x[a] = mn[a] + rng.gen::<f64>() * (mx[a] - mn[a]);
                    }
                }
                if !geo.solids.is_empty() && geo.solid_distance(x) <= 0.0 {
                    skipped += 1;
                    continue;
                }
                let d = sampler.sample(rng.gen::<f64>());
                parcels.push(
                    x,
                    fill.velocity,
                    d,
                    1.0,
                    fill.species as u32,
                    next_id,
                    fill.tag,
                );
                next_id += 1;
            }
        }
        let created = parcels.len() - first;
        // Scale the particle counts to the exact solids volume.
        let mut real = 0.0;
        if created > 0 {
            match fill.parcels {
                ParcelCount::PerCell(_) => {
                    let v_parcel = v_target / created as f64;
                    for p in first..parcels.len() {
                        parcels.np[p] = v_parcel / parcels.particle_volume(p);
                        real += parcels.np[p];
                    }
                }
                ParcelCount::ParticlesPerParcel(_) => {
                    let sum_vp: f64 = (first..parcels.len())
                        .map(|p| parcels.particle_volume(p))
                        .sum();
                    let np = v_target / sum_vp;
                    for p in first..parcels.len() {
                        parcels.np[p] = np;
                        real += np;
                    }
                }
            }
        }
        reports.push(FillReport {
            species: fill.species,
            parcels: created,
            real_particles: real,
            solids_volume: if created > 0 { v_target } else { 0.0 },
            open_volume: v_open,
            skipped,
        });
    }
    reports
}

/// Sub-points per cell and axis of the quadrature in [`mapping_norms`].
const NORM_POINTS: usize = 4;

/// The mapping normalisers: for each cell node and each face node, the
/// volume [m³] that a solids fraction of 1 filling all open space deposits
/// there, `N = ∫_open w(x) dx` with the mapping's own weights `w`. θp at a
/// node is then the deposited solids volume over `N`, so that a uniform fill
/// maps to its own fraction next to walls too (with `N` = open volume, cut
/// cells were over-filled: the hopper's cone cells came out at θp 0.85 from a
/// 0.6 fill). Away from solids `N` is the open volume exactly (box domains:
/// every node), so only nodes near a solid are integrated, by a regular
/// `NORM_POINTS³` sub-lattice per cell that skips points inside a solid.
pub fn mapping_norms(
    grid: &Grid,
    geo: &Geometry,
    valid: FaceValidity,
) -> (Vec<f64>, [Vec<f64>; 3]) {
    let vol = grid.cell_volume();
    let mut cell = geo.cell_open.iter().map(|o| o * vol).collect::<Vec<f64>>();
    let mut face = [0, 1, 2].map(|a| {
        geo.face_open[a]
            .iter()
            .map(|o| o * vol)
            .collect::<Vec<f64>>()
    });
    if !geo.any_present() {
        return (cell, face);
    }
    let hmax = grid.h[0].max(grid.h[1]).max(grid.h[2]);
    let m = super::mapper(grid, geo, valid, &[]);
    // Nodes within two cells of a solid are integrated; their sample points
    // come from the cells within four.
    let near = |c: usize, r: f64| geo.wall_clearance[c] < r * hmax;
    let mut acc_cell = vec![0.0; grid.ncells()];
    let mut acc_face = [0, 1, 2].map(|a| vec![0.0; grid.nfaces(a)]);
    let q = NORM_POINTS;
    let dv = vol / (q * q * q) as f64;
    for c in 0..grid.ncells() {
        if !near(c, 4.0) || geo.cell_open[c] <= 0.0 {
            continue;
        }
        let ijk = grid.cell_ijk(c);
        for s in 0..q * q * q {
            let sub = [s % q, (s / q) % q, s / (q * q)];
            let x = [0, 1, 2].map(|a| {
                grid.origin[a] + (ijk[a] as f64 + (sub[a] as f64 + 0.5) / q as f64) * grid.h[a]
            });
            if !geo.is_open(x) {
                continue;
            }
            // The four lattices from one set of axis weights (the same
            // weights as one `stencil` call each).
            let sts = m.stencils(x);
            let st = &sts[3];
            for k in 0..8 {
                acc_cell[st.idx[k] as usize] += st.w[k] * dv;
            }
            for (a, acc) in acc_face.iter_mut().enumerate() {
                let st = &sts[a];
                for k in 0..8 {
                    acc[st.idx[k] as usize] += st.w[k] * dv;
                }
            }
        }
    }
    for c in 0..grid.ncells() {
        if near(c, 2.0) {
            cell[c] = cell[c].max(acc_cell[c]);
        }
    }
    for a in 0..3 {
        for f in 0..grid.nfaces(a) {
            let ijk = grid.face_ijk(a, f);
            let mut lo = ijk;
            let sides = [
                (ijk[a] > 0).then(|| {
                    lo[a] -= 1;
                    grid.cell(lo[0], lo[1], lo[2])
                }),
                (ijk[a] < grid.n[a]).then(|| grid.cell(ijk[0], ijk[1], ijk[2])),
            ];
            if sides.iter().flatten().any(|&c| near(c, 2.0)) {
                face[a][f] = face[a][f].max(acc_face[a][f]);
            }
        }
    }
    (cell, face)
}
