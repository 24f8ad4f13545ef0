//! Atomic file replacement: an interrupted run never leaves a half-written
//! file under a final name.
//!
//! [`write_atomic`] writes the whole content to a fresh temporary file
//! `.<name>.<pid>.<n>.tmp` in the *same directory* as the target (so the
//! rename cannot cross file systems), flushes and `fsync`s it, renames it over
//! the final name (atomic on POSIX) and `fsync`s the directory so the rename
//! itself is durable. On any error the temporary file is removed and the
//! previous content of the final name, if any, is left untouched.
//!
//! Files that grow during a run (HDF5 results, monitor CSV) are instead kept
//! under `<name>.partial` ([`partial_path`]) and moved to the final name by
//! [`publish_partial`] when the run finishes.

use std::ffi::OsString;
use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::error::{IoError, Result};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `path` atomically: `write` receives a buffered writer to a
/// temporary file in the same directory; when it returns `Ok` the temporary
/// file is flushed, `fsync`ed and renamed to `path`.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let tmp = temp_path(path)?;
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| IoError::io(&tmp, e))?;
    let result = (|| -> std::io::Result<()> {
        let mut w = BufWriter::with_capacity(1 << 16, file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(IoError::io(path, e));
    }
    if let Err(e) = fs::rename(&tmp, path) {
        let _ = fs::remove_file(&tmp);
        return Err(IoError::io(path, e));
    }
    sync_parent_dir(path)
}

/// `<path>.partial`: where a file that grows during the run lives until
/// [`publish_partial`] moves it to `path`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut s: OsString = path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

/// `fsync`s `partial` and renames it to `path`, then `fsync`s the directory.
pub fn publish_partial(partial: &Path, path: &Path) -> Result<()> {
    File::open(partial)
        .and_then(|f| f.sync_all())
        .map_err(|e| IoError::io(partial, e))?;
    fs::rename(partial, path).map_err(|e| IoError::io(path, e))?;
    sync_parent_dir(path)
}

fn temp_path(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| IoError::invalid(path, "not a file path"))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp_name = OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.{n}.tmp", std::process::id()));
    Ok(path.with_file_name(tmp_name))
}

/// Makes a completed rename durable. Directories cannot be opened for
/// syncing on every platform; there the step is skipped.
fn sync_parent_dir(path: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        File::open(dir)
            .and_then(|d| d.sync_all())
            .map_err(|e| IoError::io(dir, e))?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, |w| w.write_all(b"one")).unwrap();
        write_atomic(&p, |w| w.write_all(b"two")).unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert_eq!(names(dir.path()), vec!["a.txt"]);
    }

    #[test]
    fn failed_write_keeps_old_content_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, |w| w.write_all(b"old")).unwrap();
        let err = write_atomic(&p, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("interrupted"))
        })
        .unwrap_err();
        assert_eq!(err.path(), p);
        assert_eq!(fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), vec!["a.txt"]);
    }

    #[test]
    fn missing_directory_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("no/such/dir/a.txt");
        assert!(write_atomic(&p, |w| w.write_all(b"x")).is_err());
    }

    #[test]
    fn partial_is_published() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.csv");
        let part = partial_path(&p);
        assert!(part.to_string_lossy().ends_with("m.csv.partial"));
        fs::write(&part, b"x").unwrap();
        publish_partial(&part, &p).unwrap();
        assert_eq!(names(dir.path()), vec!["m.csv"]);
    }
}
