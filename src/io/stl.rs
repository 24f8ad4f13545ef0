//! STL files of triangle meshes: the walls exported for other codes
//! (LIGGGHTS `fix mesh/surface`, OpenFOAM snappyHexMesh), written atomically.
//!
//! * Binary ([`StlFormat::Binary`]): 80-byte header starting `cpfd ` (never
//!   `solid`, which confuses some readers), little-endian `u32` triangle
//!   count, then per triangle the unit normal and three corners as `f32` and
//!   a zero `u16`. Corners shared in the mesh are written from the same
//!   `f64`, so they stay bit-identical in `f32`: a closed mesh stays closed.
//! * ASCII ([`StlFormat::Ascii`]): `solid <name> … endsolid <name>`,
//!   coordinates in shortest round-trip decimal (exact `f64`). Several named
//!   solids may share one file ([`write_stl_solids`]); snappyHexMesh reads
//!   each as a region.
//!
//! Corners are in the mesh's order (counter-clockwise seen from outside), the
//! normal is computed from them. Coordinates are in metres.

use std::io::Write;
use std::path::Path;

use super::atomic::write_atomic;
use super::error::{IoError, Result};
use crate::scene::TriMesh;

/// Binary or ASCII STL.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StlFormat {
    Binary,
    Ascii,
}

fn check(path: &Path, mesh: &TriMesh) -> Result<()> {
    let n = mesh.vertices.len();
    if let Some(t) = mesh
        .triangles
        .iter()
        .position(|t| t.iter().any(|&i| i as usize >= n))
    {
        return Err(IoError::invalid(
            path,
            format!("triangle {t} refers to a vertex beyond the {n} vertices"),
        ));
    }
    if mesh.vertices.iter().flatten().any(|c| !c.is_finite()) {
        return Err(IoError::invalid(path, "non-finite vertex coordinate"));
    }
    if mesh.triangles.len() > u32::MAX as usize {
        return Err(IoError::invalid(
            path,
            "more triangles than binary STL can hold",
        ));
    }
    Ok(())
}

fn normal(c: &[[f64; 3]; 3]) -> [f64; 3] {
    let u = [c[1][0] - c[0][0], c[1][1] - c[0][1], c[1][2] - c[0][2]];
    let v = [c[2][0] - c[0][0], c[2][1] - c[0][1], c[2][2] - c[0][2]];
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if l > 0.0 {
        n.map(|x| x / l)
    } else {
        [0.0; 3]
    }
}

/// A solid name usable on an ASCII `solid` line: no whitespace.
fn clean(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if c.is_whitespace() { '_' } else { c })
        .collect();
    if s.is_empty() {
        "cpfd".into()
    } else {
        s
    }
}

fn ascii_solid(w: &mut dyn Write, name: &str, mesh: &TriMesh) -> std::io::Result<()> {
    let name = clean(name);
    writeln!(w, "solid {name}")?;
    for t in 0..mesh.triangles.len() {
        let c = mesh.corners(t);
        let n = normal(&c);
        writeln!(w, "  facet normal {:e} {:e} {:e}", n[0], n[1], n[2])?;
        writeln!(w, "    outer loop")?;
        for p in c {
            writeln!(w, "      vertex {:e} {:e} {:e}", p[0], p[1], p[2])?;
        }
        writeln!(w, "    endloop")?;
        writeln!(w, "  endfacet")?;
    }
    writeln!(w, "endsolid {name}")
}

/// Writes `mesh` as one STL solid called `name`, atomically.
pub fn write_stl(path: &Path, mesh: &TriMesh, name: &str, format: StlFormat) -> Result<()> {
    check(path, mesh)?;
    write_atomic(path, |w| match format {
        StlFormat::Ascii => ascii_solid(w, name, mesh),
        StlFormat::Binary => {
            let mut header = format!("cpfd {}", clean(name)).into_bytes();
            header.resize(80, b' ');
            w.write_all(&header[..80])?;
            w.write_all(&(mesh.triangles.len() as u32).to_le_bytes())?;
            let mut rec = [0u8; 50];
            for t in 0..mesh.triangles.len() {
                let c = mesh.corners(t);
                let n = normal(&c);
                let vals = [n, c[0], c[1], c[2]];
                for (k, x) in vals.iter().flatten().enumerate() {
                    rec[4 * k..4 * k + 4].copy_from_slice(&(*x as f32).to_le_bytes());
                }
                w.write_all(&rec)?;
            }
            Ok(())
        }
    })
}

/// Writes several named solids into one ASCII STL file, atomically.
pub fn write_stl_solids(path: &Path, solids: &[(&str, &TriMesh)]) -> Result<()> {
    for (_, m) in solids {
        check(path, m)?;
    }
    write_atomic(path, |w| {
        for (name, m) in solids {
            ascii_solid(w, name, m)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mesh::{close_check_and_orient, parse_stl, weld};

    fn tetra() -> TriMesh {
        TriMesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [0.1, 0.0, 0.0],
                [0.0, 0.1, 0.0],
                [0.0, 0.0, 0.1],
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn both_formats_read_back_closed_and_identical() {
        let dir = tempfile::tempdir().unwrap();
        for (f, name) in [(StlFormat::Binary, "t.stl"), (StlFormat::Ascii, "a.stl")] {
            let p = dir.path().join(name);
            write_stl(&p, &tetra(), "tet walls", f).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            if f == StlFormat::Binary {
                assert_eq!(bytes.len(), 84 + 4 * 50);
                assert!(bytes.starts_with(b"cpfd tet_walls"));
            } else {
                assert!(bytes.starts_with(b"solid tet_walls\n"));
            }
            let mut m = weld(&parse_stl(&bytes).unwrap());
            assert_eq!(m.vertices.len(), 4);
            let vol = close_check_and_orient(&mut m).unwrap();
            approx::assert_relative_eq!(vol, 1e-3 / 6.0, max_relative = 1e-6);
            if f == StlFormat::Ascii {
                let t = tetra();
                for k in 0..4 {
                    assert_eq!(m.corners(k), t.corners(k), "ASCII keeps f64 exactly");
                }
            }
        }
    }

    #[test]
    fn several_solids_in_one_ascii_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("walls.stl");
        let t = tetra();
        write_stl_solids(&p, &[("hopper", &t), ("gate", &t)]).unwrap();
        let s = std::fs::read_to_string(&p).unwrap();
        assert!(s.contains("solid hopper\n") && s.contains("endsolid gate\n"));
        assert_eq!(parse_stl(s.as_bytes()).unwrap().len(), 8);
    }

    #[test]
    fn bad_meshes_are_refused_without_writing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.stl");
        let mut m = tetra();
        m.triangles.push([0, 1, 9]);
        assert!(write_stl(&p, &m, "x", StlFormat::Binary).is_err());
        assert!(!p.exists());
    }
}
