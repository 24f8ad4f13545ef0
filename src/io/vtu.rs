//! VTK XML UnstructuredGrid (`.vtu`) writers for the grid and the parcels.
//!
//! Both files are written directly as XML (no VTK library), atomically:
//! `<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian"
//! header_type="UInt64">`, one `<Piece>`, every `DataArray` with
//! `format="binary"`: the little-endian raw bytes, preceded by a UInt64
//! byte count, base64-encoded inline as one stream (no compression). This is
//! read by VTK/ParaView, pyvista and meshio.
//!
//! * [`write_grid_vtu`]: the `(nx+1)(ny+1)(nz+1)` grid nodes as `Points`
//!   (Float64), one `VTK_HEXAHEDRON` (12) per cell in the flat order
//!   `i + nx * (j + ny * k)`, every `Frame::cell_data` field as a `CellData`
//!   array.
//! * [`write_parcels_vtu`]: one point per parcel (`Points`, Float64), one
//!   `VTK_VERTEX` (1) cell per parcel, every `Frame::parcel_data` field as a
//!   `PointData` array. Zero parcels give a valid file with no points.
//!
//! Array types: `FieldData::F64` → Float64, `U32` → UInt32, `U64` → UInt64;
//! connectivity and offsets Int64, cell types UInt8. Array names are the
//! field names; units are not stored in the `.vtu` (see the HDF5 file).
//! The simulation time is in `series.pvd`, not in the `.vtu` files.

use std::io::{self, Write};
use std::path::Path;

use super::atomic::write_atomic;
use super::error::{IoError, Result};
use super::frame::{Field, FieldData, Frame};

/// VTK cell type of a linear hexahedron.
pub const VTK_HEXAHEDRON: u8 = 12;
/// VTK cell type of a single vertex.
pub const VTK_VERTEX: u8 = 1;

/// Writes the grid of `frame` with its cell fields to `path` (atomically).
pub fn write_grid_vtu(path: &Path, frame: &Frame<'_>) -> Result<()> {
    frame.validate().map_err(|m| IoError::invalid(path, m))?;
    let [nx, ny, nz] = frame.cells;
    let n_points = (nx + 1) * (ny + 1) * (nz + 1);
    let n_cells = frame.n_cells();
    write_atomic(path, |w| {
        header(w, n_points, n_cells)?;
        w.write_all(b"      <CellData>\n")?;
        for f in &frame.cell_data {
            field_array(w, f)?;
        }
        w.write_all(b"      </CellData>\n      <Points>\n")?;
        data_array(w, "Float64", None, 3, n_points * 3 * 8, |e| {
            for k in 0..=nz {
                for j in 0..=ny {
                    for i in 0..=nx {
                        for (a, idx) in [i, j, k].into_iter().enumerate() {
                            let x = frame.origin[a] + idx as f64 * frame.spacing[a];
                            e.write_all(&x.to_le_bytes())?;
                        }
                    }
                }
            }
            Ok(())
        })?;
        w.write_all(b"      </Points>\n      <Cells>\n")?;
        let px = nx + 1;
        let pxy = (nx + 1) * (ny + 1);
        data_array(w, "Int64", Some("connectivity"), 1, n_cells * 8 * 8, |e| {
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        let p0 = i + px * j + pxy * k;
                        // VTK hexahedron order: bottom face counter-clockwise, then top.
                        let nodes = [
                            p0,
                            p0 + 1,
                            p0 + 1 + px,
                            p0 + px,
                            p0 + pxy,
                            p0 + 1 + pxy,
                            p0 + 1 + px + pxy,
                            p0 + px + pxy,
                        ];
                        for n in nodes {
                            e.write_all(&(n as i64).to_le_bytes())?;
                        }
                    }
                }
            }
            Ok(())
        })?;
        cell_offsets_and_types(w, n_cells, 8, VTK_HEXAHEDRON)?;
        footer(w)
    })
}

/// Writes the parcels of `frame` with their fields to `path` (atomically).
pub fn write_parcels_vtu(path: &Path, frame: &Frame<'_>) -> Result<()> {
    frame.validate().map_err(|m| IoError::invalid(path, m))?;
    let n = frame.n_parcels();
    write_atomic(path, |w| {
        header(w, n, n)?;
        w.write_all(b"      <PointData>\n")?;
        for f in &frame.parcel_data {
            field_array(w, f)?;
        }
        w.write_all(b"      </PointData>\n      <Points>\n")?;
        data_array(w, "Float64", None, 3, n * 3 * 8, |e| {
            for p in frame.parcel_positions {
                for x in p {
                    e.write_all(&x.to_le_bytes())?;
                }
            }
            Ok(())
        })?;
        w.write_all(b"      </Points>\n      <Cells>\n")?;
        data_array(w, "Int64", Some("connectivity"), 1, n * 8, |e| {
            (0..n as i64).try_for_each(|i| e.write_all(&i.to_le_bytes()))
        })?;
        cell_offsets_and_types(w, n, 1, VTK_VERTEX)?;
        footer(w)
    })
}

fn header(w: &mut dyn Write, n_points: usize, n_cells: usize) -> io::Result<()> {
    write!(
        w,
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  \
         <UnstructuredGrid>\n    \
         <Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{n_cells}\">\n"
    )
}

fn footer(w: &mut dyn Write) -> io::Result<()> {
    w.write_all(b"      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n")
}

fn cell_offsets_and_types(
    w: &mut dyn Write,
    n_cells: usize,
    nodes: usize,
    kind: u8,
) -> io::Result<()> {
    data_array(w, "Int64", Some("offsets"), 1, n_cells * 8, |e| {
        (1..=n_cells).try_for_each(|c| e.write_all(&((c * nodes) as i64).to_le_bytes()))
    })?;
    data_array(w, "UInt8", Some("types"), 1, n_cells, |e| {
        (0..n_cells).try_for_each(|_| e.write_all(&[kind]))
    })
}

fn field_array(w: &mut dyn Write, f: &Field<'_>) -> io::Result<()> {
    match f.data {
        FieldData::F64(d) => {
            data_array(w, "Float64", Some(f.name), f.components, d.len() * 8, |e| {
                d.iter().try_for_each(|x| e.write_all(&x.to_le_bytes()))
            })
        }
        FieldData::U32(d) => {
            data_array(w, "UInt32", Some(f.name), f.components, d.len() * 4, |e| {
                d.iter().try_for_each(|x| e.write_all(&x.to_le_bytes()))
            })
        }
        FieldData::U64(d) => {
            data_array(w, "UInt64", Some(f.name), f.components, d.len() * 8, |e| {
                d.iter().try_for_each(|x| e.write_all(&x.to_le_bytes()))
            })
        }
    }
}

/// One inline binary `DataArray`: `body` must write exactly `n_bytes` bytes.
fn data_array(
    w: &mut dyn Write,
    vtk_type: &str,
    name: Option<&str>,
    components: usize,
    n_bytes: usize,
    body: impl FnOnce(&mut Base64<'_>) -> io::Result<()>,
) -> io::Result<()> {
    write!(w, "        <DataArray type=\"{vtk_type}\"")?;
    if let Some(name) = name {
        w.write_all(b" Name=\"")?;
        write_xml_escaped(w, name)?;
        w.write_all(b"\"")?;
    }
    // Scalars omit NumberOfComponents (VTK's default of 1), so meshio
    // returns them as 1-D arrays like VTK does.
    if components != 1 {
        write!(w, " NumberOfComponents=\"{components}\"")?;
    }
    w.write_all(b" format=\"binary\">")?;
    let mut enc = Base64::new(w);
    enc.write_all(&(n_bytes as u64).to_le_bytes())?;
    body(&mut enc)?;
    let written = enc.finish()?;
    if written != 8 + n_bytes as u64 {
        return Err(io::Error::other(format!(
            "internal error: DataArray wrote {} bytes, announced {n_bytes}",
            written - 8
        )));
    }
    w.write_all(b"</DataArray>\n")
}

/// Escapes `&`, `<`, `>`, `"` and `'` for use in an XML attribute value.
pub(crate) fn write_xml_escaped(w: &mut dyn Write, s: &str) -> io::Result<()> {
    let mut last = 0;
    for (i, c) in s.char_indices() {
        let rep: &[u8] = match c {
            '&' => b"&amp;",
            '<' => b"&lt;",
            '>' => b"&gt;",
            '"' => b"&quot;",
            '\'' => b"&apos;",
            _ => continue,
        };
        w.write_all(&s.as_bytes()[last..i])?;
        w.write_all(rep)?;
        last = i + 1;
    }
    w.write_all(&s.as_bytes()[last..])
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Streaming standard base64 encoder (with `=` padding) over a writer, with
/// a small fixed output buffer.
pub(crate) struct Base64<'w> {
    out: &'w mut dyn Write,
    pending: [u8; 3],
    n_pending: usize,
    buf: [u8; 1024],
    n_buf: usize,
    total: u64,
}

impl<'w> Base64<'w> {
    pub(crate) fn new(out: &'w mut dyn Write) -> Self {
        Base64 {
            out,
            pending: [0; 3],
            n_pending: 0,
            buf: [0; 1024],
            n_buf: 0,
            total: 0,
        }
    }

    fn emit(&mut self, b: [u8; 3], n: usize) -> io::Result<()> {
        if self.n_buf + 4 > self.buf.len() {
            self.out.write_all(&self.buf[..self.n_buf])?;
            self.n_buf = 0;
        }
        let v = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        let q = &mut self.buf[self.n_buf..self.n_buf + 4];
        q[0] = B64[(v >> 18) as usize & 63];
        q[1] = B64[(v >> 12) as usize & 63];
        q[2] = if n > 1 {
            B64[(v >> 6) as usize & 63]
        } else {
            b'='
        };
        q[3] = if n > 2 { B64[v as usize & 63] } else { b'=' };
        self.n_buf += 4;
        Ok(())
    }

    /// Pads, flushes the buffer to the underlying writer and returns the
    /// number of input bytes encoded.
    pub(crate) fn finish(mut self) -> io::Result<u64> {
        if self.n_pending > 0 {
            let mut b = [0u8; 3];
            b[..self.n_pending].copy_from_slice(&self.pending[..self.n_pending]);
            self.emit(b, self.n_pending)?;
        }
        self.out.write_all(&self.buf[..self.n_buf])?;
        Ok(self.total)
    }
}

impl Write for Base64<'_> {
    fn write(&mut self, mut data: &[u8]) -> io::Result<usize> {
        let len = data.len();
        self.total += len as u64;
        while !data.is_empty() {
            if self.n_pending == 0 && data.len() >= 3 {
                self.emit([data[0], data[1], data[2]], 3)?;
                data = &data[3..];
            } else {
                self.pending[self.n_pending] = data[0];
                self.n_pending += 1;
                data = &data[1..];
                if self.n_pending == 3 {
                    self.emit(self.pending, 3)?;
                    self.n_pending = 0;
                }
            }
        }
        Ok(len)
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b64(chunks: &[&[u8]]) -> String {
        let mut out = Vec::new();
        let mut e = Base64::new(&mut out);
        for c in chunks {
            e.write_all(c).unwrap();
        }
        e.finish().unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn base64_matches_rfc4648_vectors_in_any_chunking() {
        assert_eq!(b64(&[b""]), "");
        assert_eq!(b64(&[b"f"]), "Zg==");
        assert_eq!(b64(&[b"fo"]), "Zm8=");
        assert_eq!(b64(&[b"foo"]), "Zm9v");
        assert_eq!(b64(&[b"foobar"]), "Zm9vYmFy");
        assert_eq!(b64(&[b"f", b"oob", b"a", b"r"]), "Zm9vYmFy");
        let long: Vec<u8> = (0..5000u32).map(|i| (i * 7) as u8).collect();
        let whole = b64(&[&long]);
        let pieces: Vec<&[u8]> = long.chunks(5).collect();
        assert_eq!(b64(&pieces), whole);
        assert_eq!(whole.len(), 5000usize.div_ceil(3) * 4);
    }

    #[test]
    fn xml_escape() {
        let mut out = Vec::new();
        write_xml_escaped(&mut out, "a<b>&\"c'é").unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "a&lt;b&gt;&amp;&quot;c&apos;é"
        );
    }
}
