//! Sample data shared by the integration tests and `examples/write_sample.rs`.
#![allow(dead_code)]

use std::path::Path;

use cpfd::io::{
    write_grid_vtu, write_parcels_vtu, write_summary, Field, FieldData, Frame, MonitorCsv,
    ResultsFile, Series,
};

pub const CELLS: [usize; 3] = [2, 3, 4];
pub const GRID_FIELDS: [&str; 5] = ["theta_p", "theta_f", "p", "u_f", "tau_p"];
pub const PARCEL_FIELDS: [&str; 6] = [
    "velocity",
    "diameter",
    "density",
    "species",
    "particles_per_parcel",
    "id",
];

/// Owned data of one sample frame.
pub struct Sample {
    pub time: f64,
    pub step: u64,
    pub theta_p: Vec<f64>,
    pub theta_f: Vec<f64>,
    pub p: Vec<f64>,
    pub u_f: Vec<f64>,
    pub tau_p: Vec<f64>,
    pub positions: Vec<[f64; 3]>,
    pub velocity: Vec<f64>,
    pub diameter: Vec<f64>,
    pub density: Vec<f64>,
    pub species: Vec<u32>,
    pub particles_per_parcel: Vec<f64>,
    pub id: Vec<u64>,
}

impl Sample {
    /// A frame with `n_parcels` parcels whose values depend on `step`.
    pub fn new(step: u64, n_parcels: usize) -> Self {
        let nc = CELLS.iter().product::<usize>();
        let s = step as f64;
        let theta_p: Vec<f64> = (0..nc).map(|c| 0.01 * c as f64 + 0.001 * s).collect();
        Sample {
            time: 0.125 * s,
            step,
            theta_f: theta_p.iter().map(|t| 1.0 - t).collect(),
            theta_p,
            p: (0..nc).map(|c| 101325.0 + 10.0 * c as f64 - s).collect(),
            u_f: (0..3 * nc).map(|i| 0.1 * i as f64 - 1.0 + s).collect(),
            tau_p: (0..nc).map(|c| (c as f64).powi(2) * 1e-3).collect(),
            positions: (0..n_parcels)
                .map(|i| {
                    [
                        0.01 + 0.02 * i as f64,
                        0.015 * (i % 3) as f64 + 0.001,
                        0.03 + 0.001 * s,
                    ]
                })
                .collect(),
            velocity: (0..3 * n_parcels).map(|i| -0.5 + 0.25 * i as f64).collect(),
            diameter: (0..n_parcels).map(|i| 1e-4 * (1.0 + i as f64)).collect(),
            density: vec![2500.0; n_parcels],
            species: (0..n_parcels).map(|i| (i % 2) as u32).collect(),
            particles_per_parcel: (0..n_parcels).map(|i| 1e3 + i as f64).collect(),
            id: (0..n_parcels as u64)
                .map(|i| 1_000_000_000_000 + i)
                .collect(),
        }
    }

    pub fn frame(&self) -> Frame<'_> {
        let f = |name, unit, components, data| Field {
            name,
            unit,
            components,
            data,
        };
        Frame {
            time: self.time,
            step: self.step,
            case_name: "sample <bed> & \"co\"",
            solver_version: "cpfd 0.1.0-test",
            origin: [-0.05, 0.0, 0.1],
            spacing: [0.05, 0.02, 0.025],
            cells: CELLS,
            cell_data: vec![
                f("theta_p", "1", 1, FieldData::F64(&self.theta_p)),
                f("theta_f", "1", 1, FieldData::F64(&self.theta_f)),
                f("p", "Pa", 1, FieldData::F64(&self.p)),
                f("u_f", "m/s", 3, FieldData::F64(&self.u_f)),
                f("tau_p", "Pa", 1, FieldData::F64(&self.tau_p)),
            ],
            parcel_positions: &self.positions,
            parcel_data: vec![
                f("velocity", "m/s", 3, FieldData::F64(&self.velocity)),
                f("diameter", "m", 1, FieldData::F64(&self.diameter)),
                f("density", "kg/m^3", 1, FieldData::F64(&self.density)),
                f("species", "1", 1, FieldData::U32(&self.species)),
                f(
                    "particles_per_parcel",
                    "1",
                    1,
                    FieldData::F64(&self.particles_per_parcel),
                ),
                f("id", "1", 1, FieldData::U64(&self.id)),
            ],
        }
    }
}

/// Writes a complete output folder the way a run would: one frame per
/// sample (vtu pair + pvd entry + HDF5 group), monitors, summary.
pub fn write_folder(dir: &Path, samples: &[Sample]) -> cpfd::io::Result<()> {
    let mut series = Series::create(dir.join("series.pvd"))?;
    let mut h5 = ResultsFile::create(dir.join("results.h5"), "sample", "cpfd 0.1.0-test")?;
    let mut mon = MonitorCsv::create(
        dir.join("monitors.csv"),
        &[("bed_mass", "kg"), ("p_probe", "Pa")],
    )?;
    for (i, s) in samples.iter().enumerate() {
        let frame = s.frame();
        let grid = format!("grid_{i:06}.vtu");
        let parcels = format!("parcels_{i:06}.vtu");
        write_grid_vtu(&dir.join(&grid), &frame)?;
        write_parcels_vtu(&dir.join(&parcels), &frame)?;
        series.add_frame(frame.time, &grid, &parcels)?;
        h5.write_frame(&frame)?;
        mon.append_row(
            frame.time,
            &[s.density.iter().fold(0.0, |a, d| a + d), s.p[0]],
        )?;
    }
    h5.finish()?;
    mon.finish()?;
    write_summary(
        &dir.join("summary.json"),
        &serde_json::json!({ "case": "sample", "frames": samples.len(),
                             "case_sha256": cpfd::io::sha256_hex(b"sample case") }),
    )
}
