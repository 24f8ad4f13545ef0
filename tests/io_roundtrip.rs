//! Writes sample output folders and reads them back.

mod common;
mod io_sample;
use common::file_names;

use std::fs;
use std::path::Path;
use std::sync::{Mutex, MutexGuard};

use io_sample::{write_folder, Sample, CELLS};

/// HDF5 opens files without `O_CLOEXEC`, so a child process spawned by one
/// test (the Python check) inherits another test's open HDF5 descriptor and
/// with it the HDF5 file lock, making a later `H5Fopen` of that file fail
/// with EAGAIN. The tests in this file therefore run one at a time.
fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn assert_no_leftovers(dir: &Path) {
    for n in file_names(dir) {
        assert!(
            !n.ends_with(".partial") && !n.ends_with(".tmp") && !n.starts_with('.'),
            "leftover {n}"
        );
    }
}

/// Minimal standard base64 decoder for the checks below.
fn b64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("bad base64 {c}"),
    };
    let mut out = Vec::new();
    for q in s.as_bytes().chunks(4) {
        let n = q.iter().filter(|&&c| c != b'=').count();
        let mut v = 0u32;
        for (i, &c) in q.iter().enumerate() {
            if c != b'=' {
                v |= u32::from(val(c)) << (18 - 6 * i);
            }
        }
        out.extend_from_slice(&v.to_be_bytes()[1..n]);
    }
    out
}

/// The decoded payload of the `DataArray` whose opening tag contains `key`.
fn vtu_array(xml: &str, key: &str) -> Vec<u8> {
    let start = xml.find(key).unwrap_or_else(|| panic!("no {key}"));
    let body = &xml[start..];
    let marker = "format=\"binary\">";
    let open = body.find(marker).unwrap() + marker.len();
    let close = body.find("</DataArray>").unwrap();
    let bytes = b64_decode(&body[open..close]);
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    assert_eq!(bytes.len(), 8 + n, "header byte count of {key}");
    bytes[8..].to_vec()
}

fn f64s(b: &[u8]) -> Vec<f64> {
    b.chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn i64s(b: &[u8]) -> Vec<i64> {
    b.chunks(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

#[test]
fn folder_roundtrip() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let samples = [Sample::new(0, 5), Sample::new(1, 0), Sample::new(2, 5)];
    write_folder(dir.path(), &samples).unwrap();

    let names = file_names(dir.path());
    for n in [
        "series.pvd",
        "results.h5",
        "monitors.csv",
        "summary.json",
        "grid_000000.vtu",
        "parcels_000000.vtu",
        "grid_000002.vtu",
        "parcels_000002.vtu",
    ] {
        assert!(names.iter().any(|x| x == n), "missing {n} in {names:?}");
    }
    assert_no_leftovers(dir.path());

    // series.pvd: one grid (part 0) and one parcels (part 1) entry per frame, files exist.
    let pvd = fs::read_to_string(dir.path().join("series.pvd")).unwrap();
    assert!(pvd.starts_with("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\""));
    assert!(pvd.trim_end().ends_with("</Collection>\n</VTKFile>"));
    let entries: Vec<&str> = pvd
        .lines()
        .filter(|l| l.trim_start().starts_with("<DataSet "))
        .collect();
    assert_eq!(entries.len(), 6);
    for (i, s) in samples.iter().enumerate() {
        let g = format!(
            r#"<DataSet timestep="{:?}" group="" part="0" name="grid" file="grid_{i:06}.vtu"/>"#,
            s.time
        );
        let p = format!(
            r#"<DataSet timestep="{:?}" group="" part="1" name="parcels" file="parcels_{i:06}.vtu"/>"#,
            s.time
        );
        assert_eq!(entries[2 * i].trim(), g);
        assert_eq!(entries[2 * i + 1].trim(), p);
    }

    // Grid vtu: counts, points, connectivity of the first cell, a field.
    let grid = fs::read_to_string(dir.path().join("grid_000000.vtu")).unwrap();
    let [nx, ny, nz] = CELLS;
    assert!(grid.contains(&format!(
        "NumberOfPoints=\"{}\" NumberOfCells=\"{}\"",
        (nx + 1) * (ny + 1) * (nz + 1),
        nx * ny * nz
    )));
    let pts = f64s(&vtu_array(&grid, "<Points>"));
    assert_eq!(pts.len(), 3 * (nx + 1) * (ny + 1) * (nz + 1));
    assert_eq!(&pts[..6], &[-0.05, 0.0, 0.1, 0.0, 0.0, 0.1]);
    let conn = i64s(&vtu_array(&grid, "Name=\"connectivity\""));
    assert_eq!(&conn[..8], &[0, 1, 4, 3, 12, 13, 16, 15]);
    assert_eq!(f64s(&vtu_array(&grid, "Name=\"p\"")), samples[0].p);
    assert_eq!(f64s(&vtu_array(&grid, "Name=\"u_f\"")), samples[0].u_f);
    assert!(grid.contains(r#"Name="u_f" NumberOfComponents="3" format="binary""#));
    assert!(
        grid.contains(r#"Name="p" format="binary""#),
        "scalars omit NumberOfComponents"
    );
    let types = vtu_array(&grid, "Name=\"types\"");
    assert!(types.len() == nx * ny * nz && types.iter().all(|&t| t == 12));

    // Parcels vtu.
    let parcels = fs::read_to_string(dir.path().join("parcels_000000.vtu")).unwrap();
    assert!(parcels.contains("NumberOfPoints=\"5\" NumberOfCells=\"5\""));
    assert_eq!(
        f64s(&vtu_array(&parcels, "<Points>")),
        samples[0].positions.as_flattened()
    );
    assert_eq!(
        f64s(&vtu_array(&parcels, "Name=\"velocity\"")),
        samples[0].velocity
    );
    let ids: Vec<u64> = vtu_array(&parcels, "Name=\"id\"")
        .chunks(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(ids, samples[0].id);
    assert!(parcels.contains(r#"type="UInt32" Name="species""#));
    assert_eq!(
        i64s(&vtu_array(&parcels, "Name=\"offsets\"")),
        vec![1, 2, 3, 4, 5]
    );
    let empty = fs::read_to_string(dir.path().join("parcels_000001.vtu")).unwrap();
    assert!(empty.contains("NumberOfPoints=\"0\" NumberOfCells=\"0\""));
    assert!(vtu_array(&empty, "<Points>").is_empty());

    // HDF5 read-back.
    let h5 = hdf5::File::open(dir.path().join("results.h5")).unwrap();
    let s_attr = |loc: &hdf5::Location, n: &str| {
        loc.attr(n)
            .unwrap()
            .read_scalar::<hdf5::types::VarLenUnicode>()
            .unwrap()
            .as_str()
            .to_owned()
    };
    assert_eq!(s_attr(&h5, "format"), "cpfd-results");
    assert_eq!(s_attr(&h5, "case_name"), "sample");
    assert_eq!(
        h5.attr("cells").unwrap().read_raw::<u64>().unwrap(),
        vec![2, 3, 4]
    );
    assert_eq!(
        h5.attr("origin").unwrap().read_raw::<f64>().unwrap(),
        vec![-0.05, 0.0, 0.1]
    );
    assert_eq!(
        h5.attr("spacing").unwrap().read_raw::<f64>().unwrap(),
        vec![0.05, 0.02, 0.025]
    );
    assert_eq!(
        h5.group("frames").unwrap().member_names().unwrap(),
        vec!["000000", "000001", "000002"]
    );
    for (i, s) in samples.iter().enumerate() {
        let g = h5.group(&format!("frames/{i:06}")).unwrap();
        assert_eq!(
            g.attr("time").unwrap().read_scalar::<f64>().unwrap(),
            s.time
        );
        assert_eq!(
            g.attr("step").unwrap().read_scalar::<u64>().unwrap(),
            s.step
        );
        assert_eq!(s_attr(&g, "case_name"), "sample <bed> & \"co\"");
        assert_eq!(s_attr(&g, "solver_version"), "cpfd 0.1.0-test");
        let n = s.positions.len();
        assert_eq!(
            g.attr("n_parcels").unwrap().read_scalar::<u64>().unwrap(),
            n as u64
        );
        let ds = |p: &str| g.dataset(p).unwrap();
        assert_eq!(ds("cells/p").shape(), vec![nz, ny, nx]);
        assert_eq!(ds("cells/p").read_raw::<f64>().unwrap(), s.p);
        assert_eq!(ds("cells/theta_p").read_raw::<f64>().unwrap(), s.theta_p);
        assert_eq!(ds("cells/theta_f").read_raw::<f64>().unwrap(), s.theta_f);
        assert_eq!(ds("cells/tau_p").read_raw::<f64>().unwrap(), s.tau_p);
        assert_eq!(ds("cells/u_f").shape(), vec![nz, ny, nx, 3]);
        assert_eq!(ds("cells/u_f").read_raw::<f64>().unwrap(), s.u_f);
        assert_eq!(s_attr(&ds("cells/u_f"), "unit"), "m/s");
        assert_eq!(ds("parcels/position").shape(), vec![n, 3]);
        assert_eq!(
            ds("parcels/position").read_raw::<f64>().unwrap(),
            s.positions.as_flattened()
        );
        assert_eq!(ds("parcels/velocity").shape(), vec![n, 3]);
        assert_eq!(
            ds("parcels/velocity").read_raw::<f64>().unwrap(),
            s.velocity
        );
        assert_eq!(ds("parcels/diameter").shape(), vec![n]);
        assert_eq!(
            ds("parcels/diameter").read_raw::<f64>().unwrap(),
            s.diameter
        );
        assert_eq!(ds("parcels/density").read_raw::<f64>().unwrap(), s.density);
        assert_eq!(ds("parcels/species").read_raw::<u32>().unwrap(), s.species);
        assert_eq!(
            ds("parcels/particles_per_parcel")
                .read_raw::<f64>()
                .unwrap(),
            s.particles_per_parcel
        );
        assert_eq!(ds("parcels/id").read_raw::<u64>().unwrap(), s.id);
    }

    // monitors.csv and summary.json.
    let csv = fs::read_to_string(dir.path().join("monitors.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "time [s],bed_mass [kg],p_probe [Pa]");
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[1], "0.0,12500.0,101325.0");
    let summary: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["frames"], 3);
}

#[test]
fn zero_parcels_folder() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    write_folder(dir.path(), &[Sample::new(0, 0)]).unwrap();
    assert_no_leftovers(dir.path());
    let parcels = fs::read_to_string(dir.path().join("parcels_000000.vtu")).unwrap();
    assert!(parcels.contains("NumberOfPoints=\"0\" NumberOfCells=\"0\""));
    for name in io_sample::PARCEL_FIELDS {
        assert!(parcels.contains(&format!("Name=\"{name}\"")));
    }
    let h5 = hdf5::File::open(dir.path().join("results.h5")).unwrap();
    let d = h5.dataset("frames/000000/parcels/velocity").unwrap();
    assert_eq!(d.shape(), vec![0, 3]);
    assert!(d.read_raw::<f64>().unwrap().is_empty());
    assert_eq!(
        h5.dataset("frames/000000/parcels/id").unwrap().shape(),
        vec![0]
    );
}

#[test]
fn unfinished_growing_files_stay_partial() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let s = Sample::new(0, 5);
    let mut h5 = cpfd::io::ResultsFile::create(dir.path().join("results.h5"), "x", "y").unwrap();
    h5.write_frame(&s.frame()).unwrap();
    let mut m =
        cpfd::io::MonitorCsv::create(dir.path().join("monitors.csv"), &[("a", "kg")]).unwrap();
    m.append_row(0.0, &[1.0]).unwrap();
    // Simulated interruption: dropped without finish().
    drop(h5);
    drop(m);
    assert_eq!(
        file_names(dir.path()),
        vec!["monitors.csv.partial", "results.h5.partial"]
    );
    // The partial HDF5 holds the completed frame.
    let f = hdf5::File::open(dir.path().join("results.h5.partial")).unwrap();
    assert_eq!(
        f.dataset("frames/000000/cells/p")
            .unwrap()
            .read_raw::<f64>()
            .unwrap(),
        s.p
    );
}

#[test]
fn invalid_frames_are_errors_and_write_nothing() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let s = Sample::new(0, 5);
    let mut frame = s.frame();
    frame.parcel_positions = &s.positions[..4];
    let p = dir.path().join("parcels.vtu");
    let err = cpfd::io::write_parcels_vtu(&p, &frame).unwrap_err();
    assert_eq!(err.path(), p);
    assert!(err.to_string().contains("parcels.vtu"));
    let mut h5 = cpfd::io::ResultsFile::create(dir.path().join("r.h5"), "x", "y").unwrap();
    assert!(h5.write_frame(&frame).is_err());
    // An HDF5-level failure inside a frame group removes the half-written group.
    let mut clash = s.frame();
    clash.parcel_data[1].name = "position"; // collides with parcels/position
    assert!(h5.write_frame(&clash).is_err());
    let mut slash = s.frame();
    slash.cell_data[2].name = "a/p";
    assert!(matches!(
        h5.write_frame(&slash),
        Err(cpfd::io::IoError::Invalid { .. })
    ));
    let good = s.frame();
    assert_eq!(h5.write_frame(&good).unwrap(), "000000");
    let mut other = s.frame();
    other.cells = [1, 1, 1];
    other.cell_data.clear();
    assert!(
        h5.write_frame(&other).is_err(),
        "grid change must be rejected"
    );
    h5.finish().unwrap();
    assert_eq!(file_names(dir.path()), vec!["r.h5"]);
    let f = hdf5::File::open(dir.path().join("r.h5")).unwrap();
    assert_eq!(
        f.group("frames").unwrap().member_names().unwrap(),
        vec!["000000"]
    );
}

#[test]
fn unwritable_location_is_an_error() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing");
    let s = Sample::new(0, 1);
    assert!(cpfd::io::write_grid_vtu(&missing.join("g.vtu"), &s.frame()).is_err());
    assert!(cpfd::io::ResultsFile::create(missing.join("r.h5"), "x", "y").is_err());
    assert!(cpfd::io::MonitorCsv::create(missing.join("m.csv"), &[]).is_err());
    assert!(cpfd::io::Series::create(missing.join("s.pvd")).is_err());
}

/// Runs `tests/python/check_output.py` (meshio, pyvista, h5py) on a written
/// folder. Needs the venv: `python3 -m venv .venv && .venv/bin/pip install
/// meshio pyvista h5py numpy`.
#[test]
#[ignore]
fn python_readers_accept_output() {
    let _serial = serial();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = root.join(".venv/bin/python");
    let dir = tempfile::tempdir().unwrap();
    write_folder(
        dir.path(),
        &[Sample::new(0, 5), Sample::new(1, 0), Sample::new(2, 5)],
    )
    .unwrap();
    let empty = dir.path().join("empty");
    fs::create_dir(&empty).unwrap();
    write_folder(&empty, &[Sample::new(0, 0)]).unwrap();
    for d in [dir.path(), empty.as_path()] {
        let status = std::process::Command::new(&python)
            .arg(root.join("tests/python/check_output.py"))
            .arg(d)
            .env("PYVISTA_OFF_SCREEN", "true")
            .status()
            .expect("run .venv/bin/python");
        assert!(
            status.success(),
            "check_output.py failed on {}",
            d.display()
        );
    }
}
