//! The monitor time series `monitors.csv`.
//!
//! Plain CSV (RFC 4180, `\n` line ends): a header row
//! `time [s],<name> [<unit>],…` followed by one row per sample, the first
//! column the simulation time in seconds; numbers are written in Rust's
//! shortest round-trip form (`NaN`, `inf` for non-finite values). Names
//! containing `,`, `"` or line breaks are quoted.
//!
//! Atomicity: rows are appended during the run, so the file is written as
//! `monitors.csv.partial`; the header and each row are written with a single
//! `write` and flushed to the OS right away (readable while the run goes on,
//! not `fsync`ed per row). [`MonitorCsv::finish`] `fsync`s it and renames it
//! to `monitors.csv`, so the final name only ever holds a complete file; an
//! interrupted run leaves only the `.partial`.

use std::fmt::Write as _;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use super::atomic::{partial_path, publish_partial};
use super::error::{IoError, Result};

/// An open monitor file (under its `.partial` name until [`finish`](Self::finish)).
pub struct MonitorCsv {
    file: File,
    partial: PathBuf,
    path: PathBuf,
    n_columns: usize,
    line: String,
    /// Bytes written so far (header included).
    bytes: u64,
}

impl MonitorCsv {
    /// Creates `<path>.partial` (truncating any leftover) and writes the
    /// header `time [s],name [unit],…` for the given `(name, unit)` columns.
    pub fn create(path: impl Into<PathBuf>, columns: &[(&str, &str)]) -> Result<Self> {
        let path = path.into();
        let partial = partial_path(&path);
        let file = File::create(&partial).map_err(|e| IoError::io(&partial, e))?;
        let mut m = MonitorCsv {
            file,
            partial,
            path,
            n_columns: columns.len(),
            line: header(columns),
            bytes: 0,
        };
        m.write_line()?;
        Ok(m)
    }

    /// Reopens the file of an interrupted run to continue it: `<path>.partial`
    /// (or `<path>` if the run had already published it, which is then moved
    /// back to `.partial`), whose header must be the one of `columns`, cut
    /// back to its first `len` bytes (what had been written when the state
    /// the run continues from was saved).
    pub fn resume(path: impl Into<PathBuf>, columns: &[(&str, &str)], len: u64) -> Result<Self> {
        let path = path.into();
        let partial = partial_path(&path);
        if !partial.exists() && path.exists() {
            std::fs::rename(&path, &partial).map_err(|e| IoError::io(&partial, e))?;
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&partial)
            .map_err(|e| IoError::io(&partial, e))?;
        let head = header(columns);
        let mut found = vec![0u8; head.len()];
        let size = file.metadata().map_err(|e| IoError::io(&partial, e))?.len();
        if file.read_exact(&mut found).is_err() || found != head.as_bytes() {
            return Err(IoError::invalid(
                &partial,
                "the header does not match the case's monitors",
            ));
        }
        if size < len || len < head.len() as u64 {
            return Err(IoError::invalid(
                &partial,
                format!("{size} bytes, but {len} had been written at the checkpoint"),
            ));
        }
        file.set_len(len)
            .and_then(|_| file.seek(SeekFrom::End(0)).map(|_| ()))
            .map_err(|e| IoError::io(&partial, e))?;
        Ok(MonitorCsv {
            file,
            partial,
            path,
            n_columns: columns.len(),
            line: String::new(),
            bytes: len,
        })
    }

    /// Bytes written so far, header included.
    pub fn len(&self) -> u64 {
        self.bytes
    }

    /// Whether nothing (not even the header) has been written.
    pub fn is_empty(&self) -> bool {
        self.bytes == 0
    }

    /// `fsync`s what was written so far.
    pub fn sync(&self) -> Result<()> {
        self.file
            .sync_data()
            .map_err(|e| IoError::io(&self.partial, e))
    }

    /// The final path (`monitors.csv`).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one row: `time` then one value per column.
    pub fn append_row(&mut self, time: f64, values: &[f64]) -> Result<()> {
        if values.len() != self.n_columns {
            return Err(IoError::invalid(
                &self.partial,
                format!(
                    "row has {} values, header has {} columns",
                    values.len(),
                    self.n_columns
                ),
            ));
        }
        self.line.clear();
        for (i, v) in std::iter::once(&time).chain(values).enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            // Writing to a String cannot fail.
            let _ = write!(self.line, "{v:?}");
        }
        self.line.push('\n');
        self.write_line()
    }

    fn write_line(&mut self) -> Result<()> {
        self.file
            .write_all(self.line.as_bytes())
            .and_then(|_| self.file.flush())
            .map_err(|e| IoError::io(&self.partial, e))?;
        self.bytes += self.line.len() as u64;
        Ok(())
    }

    /// `fsync`s the file and renames it to its final name.
    pub fn finish(self) -> Result<()> {
        let MonitorCsv {
            file,
            partial,
            path,
            ..
        } = self;
        file.sync_all().map_err(|e| IoError::io(&partial, e))?;
        drop(file);
        publish_partial(&partial, &path)
    }
}

/// The header line `time [s],name [unit],…\n`.
fn header(columns: &[(&str, &str)]) -> String {
    let mut line = String::from("time [s]");
    for (name, unit) in columns {
        line.push(',');
        push_csv_field(&mut line, &format!("{name} [{unit}]"));
    }
    line.push('\n');
    line
}

fn push_csv_field(out: &mut String, s: &str) {
    if s.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&s.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_rows_and_rename() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("monitors.csv");
        let mut m = MonitorCsv::create(&p, &[("bed mass", "kg"), ("p,probe", "Pa")]).unwrap();
        m.append_row(0.0, &[1.5, 101325.0]).unwrap();
        m.append_row(1e-3, &[1.25, f64::NAN]).unwrap();
        assert!(m.append_row(2e-3, &[1.0]).is_err());
        // Readable while running, under the partial name only.
        assert!(!p.exists());
        let part = std::fs::read_to_string(dir.path().join("monitors.csv.partial")).unwrap();
        assert_eq!(part.lines().count(), 3);
        m.finish().unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(
            text,
            "time [s],bed mass [kg],\"p,probe [Pa]\"\n0.0,1.5,101325.0\n0.001,1.25,NaN\n"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn resume_cuts_back_to_the_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("monitors.csv");
        let cols = [("m", "kg")];
        let mut m = MonitorCsv::create(&p, &cols).unwrap();
        m.append_row(0.0, &[1.0]).unwrap();
        let len = m.len();
        m.append_row(1.0, &[2.0]).unwrap();
        drop(m);
        let mut m = MonitorCsv::resume(&p, &cols, len).unwrap();
        m.append_row(1.5, &[3.0]).unwrap();
        m.finish().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "time [s],m [kg]\n0.0,1.0\n1.5,3.0\n"
        );
        // From the published file too; a different header or a shorter file is refused.
        let m = MonitorCsv::resume(&p, &cols, len).unwrap();
        assert_eq!(m.len(), len);
        drop(m);
        let e = MonitorCsv::resume(&p, &[("n", "kg")], len).err().unwrap();
        assert!(e.to_string().contains("header does not match"), "{e}");
        let e = MonitorCsv::resume(&p, &cols, 1000).err().unwrap();
        assert!(e.to_string().contains("had been written"), "{e}");
    }
}
