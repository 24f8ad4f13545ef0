//! The profile conversion: binning, the CSV, and the readers of each code's
//! output on small hand-written fixtures in the codes' own formats.

use compare::meta::ProfileSpec;
use compare::profiles::{self, Carrier, Row};
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
}

fn vf(rows: &[Row], time: f64, z: f64, species: usize) -> f64 {
    let r: Vec<&Row> = rows
        .iter()
        .filter(|r| r.time == time && (r.z - z).abs() < 1e-12 && r.species == species)
        .collect();
    assert_eq!(r.len(), 1, "one row for t={time} z={z} species={species}");
    r[0].volume_fraction
}

#[test]
fn binning_conserves_volume_and_keeps_empty_slabs() {
    let spec = ProfileSpec {
        axis: 2,
        lo: 0.0,
        hi: 1.0,
        bins: 4,
        area: 2.0,
    };
    let c = [
        Carrier {
            coord: 0.1,
            species: 0,
            volume: 0.2,
        },
        Carrier {
            coord: 0.3,
            species: 1,
            volume: 0.1,
        },
        Carrier {
            coord: 1.0,
            species: 1,
            volume: 0.05,
        }, // exactly at the top: top slab
        Carrier {
            coord: 1.5,
            species: 0,
            volume: 9.0,
        }, // outside: left out
        Carrier {
            coord: -0.1,
            species: 0,
            volume: 9.0,
        }, // outside
        Carrier {
            coord: 0.2,
            species: 5,
            volume: 9.0,
        }, // unknown species
    ];
    let rows = profiles::bin(0.5, &c, &spec, 2);
    assert_eq!(rows.len(), 8);
    // slab volume 2 × 0.25 = 0.5
    assert!(close(vf(&rows, 0.5, 0.125, 0), 0.4));
    assert!(close(vf(&rows, 0.5, 0.375, 1), 0.2));
    assert!(close(vf(&rows, 0.5, 0.875, 1), 0.1));
    assert_eq!(vf(&rows, 0.5, 0.625, 0), 0.0);
    assert!(close(profiles::solids_volume(&rows, &spec, 0.5, 0), 0.2));
    assert!(close(profiles::solids_volume(&rows, &spec, 0.5, 1), 0.15));
}

#[test]
fn csv_round_trip_and_errors() {
    let rows = vec![
        Row {
            time: 0.0,
            z: 0.0025,
            species: 0,
            volume_fraction: 0.1,
        },
        Row {
            time: 0.25,
            z: 0.0975,
            species: 1,
            volume_fraction: 1.0 / 3.0,
        },
        Row {
            time: 1e-3,
            z: 1e-4,
            species: 2,
            volume_fraction: 0.0,
        },
    ];
    let mut buf = Vec::new();
    profiles::write_csv(&rows, &mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    assert!(text.starts_with("time_s,z_m,species,volume_fraction\n"));
    assert_eq!(profiles::parse_csv(&text).unwrap(), rows);
    assert!(profiles::parse_csv("t,z\n").is_err());
    assert!(profiles::parse_csv("time_s,z_m,species,volume_fraction\n1,2,x,4\n").is_err());
    assert!(profiles::parse_csv("time_s,z_m,species,volume_fraction\n1,2,3\n").is_err());
}

#[test]
fn openfoam_time_folders_to_profiles() {
    let rows = compare::mppic::profiles(&fixture("openfoam")).unwrap();
    // Times 0 and 0.5 (0.orig and constant are not times), 2 species × 2 slabs.
    assert_eq!(rows.len(), 8);
    let v1 = std::f64::consts::PI / 6.0 * 1e-9; // d = 1 mm
    let slab = 1e-4 * 0.05;
    assert!(close(vf(&rows, 0.0, 0.025, 0), 2.0 * 10.0 * v1 / slab));
    assert!(close(vf(&rows, 0.0, 0.075, 1), 8.0 * v1 / slab));
    assert_eq!(vf(&rows, 0.0, 0.075, 0), 0.0);
    // 0.5 has no cloud folder (every parcel left): zeros.
    assert!(rows
        .iter()
        .filter(|r| r.time == 0.5)
        .all(|r| r.volume_fraction == 0.0));
}

#[test]
fn liggghts_dumps_to_profiles() {
    let dir = fixture("liggghts");
    assert_eq!(compare::liggghts::read_types(&dir).unwrap(), vec![0, 0, 1]);
    let rows = compare::liggghts::profiles(&dir).unwrap();
    assert_eq!(rows.len(), 8);
    let v = 4.0 / 3.0 * std::f64::consts::PI * 1e-12;
    let slab = 1e-6 * 0.005;
    // Step 0: one small (type 1) low, one small (type 2) and the large high.
    assert!(close(vf(&rows, 0.0, 0.0025, 0), v / slab));
    assert!(close(vf(&rows, 0.0, 0.0075, 0), v / slab));
    assert!(close(vf(&rows, 0.0, 0.0075, 1), v / slab));
    // Step 100 at dt 1 ms = 0.1 s: both small ones in the low slab.
    assert!(close(vf(&rows, 0.1, 0.0025, 0), 2.0 * v / slab));
    assert_eq!(vf(&rows, 0.1, 0.0075, 0), 0.0);
    assert!(close(vf(&rows, 0.1, 0.0075, 1), v / slab));
}

#[test]
fn dump_parse_errors_are_reported() {
    assert!(
        compare::liggghts::parse_dump("ITEM: ATOMS id type x y z\n1 1 0 0 0\n", 2, &[]).is_err()
    );
    assert!(compare::liggghts::parse_dump(
        "ITEM: TIMESTEP\n5\nITEM: ATOMS id type x y z radius\n1 1 0 0\n",
        2,
        &[]
    )
    .is_err());
    let (step, c) = compare::liggghts::parse_dump(
        "ITEM: TIMESTEP\n5\nITEM: ATOMS id type z radius\n1 2 0.5 0.1\n",
        2,
        &[],
    )
    .unwrap();
    assert_eq!(step, 5);
    assert_eq!(c[0].species, 1);
    assert_eq!(c[0].coord, 0.5);
}
