//! The output folder of a run as a whole: recognising a previous run in
//! it, clearing that run (`cpfd run --force`), and cutting an interrupted
//! run back to the checkpoint it continues from (`cpfd run --restart`).
//! Only the files a run writes are touched; anything else in the folder
//! (a copy of the case file, notes) is left alone.

use std::fs;
use std::path::Path;

use super::checkpoint::{checkpoint_dir, is_checkpoint_name};
use super::error::{IoError, Result};

/// Name of the grid file of frame `i`.
pub fn grid_file(i: usize) -> String {
    format!("grid_{i:06}.vtu")
}

/// Name of the parcels file of frame `i`.
pub fn parcels_file(i: usize) -> String {
    format!("parcels_{i:06}.vtu")
}

/// The files of a run besides its frames and checkpoints.
const RUN_FILES: &[&str] = &[
    "summary.json",
    "monitors.csv",
    "monitors.csv.partial",
    "series.pvd",
    "results.h5",
    "results.h5.partial",
];

/// The frame index of a frame file name (`grid_NNNNNN.vtu`, `parcels_NNNNNN.vtu`).
fn frame_index(name: &str) -> Option<usize> {
    let rest = name
        .strip_prefix("grid_")
        .or_else(|| name.strip_prefix("parcels_"))?;
    let digits = rest.strip_suffix(".vtu")?;
    if digits.len() >= 6 && digits.bytes().all(|b| b.is_ascii_digit()) {
        digits.parse().ok()
    } else {
        None
    }
}

fn is_run_file(name: &str) -> bool {
    RUN_FILES.contains(&name) || frame_index(name).is_some() || is_checkpoint_name(name)
}

/// A temporary file left by an interrupted atomic write of a run file
/// (`.<name>.<pid>.<n>.tmp`, see [`super::atomic`]).
fn is_run_temp(name: &str) -> bool {
    let Some(inner) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else {
        return false;
    };
    let mut parts = inner.rsplitn(3, '.');
    let (n, pid, file) = (parts.next(), parts.next(), parts.next());
    let digits =
        |s: Option<&str>| s.is_some_and(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()));
    digits(n) && digits(pid) && file.is_some_and(is_run_file)
}

/// The names of the entries of `dir` (none if it does not exist), sorted.
pub(crate) fn names(dir: &Path) -> Result<Vec<String>> {
    let rd = match fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(IoError::io(dir, e)),
    };
    let mut v = Vec::new();
    for e in rd {
        let e = e.map_err(|e| IoError::io(dir, e))?;
        if let Ok(n) = e.file_name().into_string() {
            v.push(n);
        }
    }
    v.sort();
    Ok(v)
}

fn remove(path: &Path) -> Result<()> {
    match fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(IoError::io(path, e)),
    }
}

/// A file or folder in `out` that shows a run was written there, if any:
/// its name.
pub fn previous_run(out: &Path) -> Result<Option<String>> {
    if !out.exists() {
        return Ok(None);
    }
    if !out.is_dir() {
        return Err(IoError::invalid(out, "exists and is not a folder"));
    }
    // The most telling one first: the run's own files, its checkpoints, its frames.
    if let Some(f) = RUN_FILES.iter().find(|f| out.join(f).exists()) {
        return Ok(Some(f.to_string()));
    }
    if checkpoint_dir(out).is_dir() {
        return Ok(Some("checkpoints/".into()));
    }
    Ok(names(out)?.into_iter().find(|n| is_run_file(n)))
}

/// Removes every file of a previous run from `out` (frames, series,
/// results, monitors, summary, checkpoints, leftover temporary files).
pub fn clear_previous_run(out: &Path) -> Result<()> {
    for n in names(out)? {
        if is_run_file(&n) || is_run_temp(&n) {
            remove(&out.join(n))?;
        }
    }
    let ck = checkpoint_dir(out);
    for n in names(&ck)? {
        if is_checkpoint_name(&n) || is_run_temp(&n) {
            remove(&ck.join(n))?;
        }
    }
    if ck.is_dir() && names(&ck)?.is_empty() {
        fs::remove_dir(&ck).map_err(|e| IoError::io(&ck, e))?;
    }
    Ok(())
}

/// Cuts an interrupted run in `out` back to the checkpoint it continues
/// from: removes the frames from index `frames` on, the temporary files
/// of interrupted writes and the summary of the earlier attempt (if it
/// failed). The growing files are cut back by their writers' `resume`.
pub fn cut_back_to_checkpoint(out: &Path, frames: usize) -> Result<()> {
    for n in names(out)? {
        let stale =
            frame_index(&n).is_some_and(|i| i >= frames) || is_run_temp(&n) || n == "summary.json";
        if stale {
            remove(&out.join(n))?;
        }
    }
    let ck = checkpoint_dir(out);
    for n in names(&ck)? {
        if is_run_temp(&n) {
            remove(&ck.join(n))?;
        }
    }
    Ok(())
}

/// The `status` of `out/summary.json` (`"completed"`, `"failed"`), if
/// there is a readable one.
pub fn summary_status(out: &Path) -> Option<String> {
    let text = fs::read_to_string(out.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("status")?.as_str().map(str::to_string)
}

/// Removes the checkpoints of a run that completed (they cannot be
/// continued: the run is at its end time).
pub fn remove_checkpoints(out: &Path) -> Result<()> {
    let ck = checkpoint_dir(out);
    for n in names(&ck)? {
        if is_checkpoint_name(&n) {
            remove(&ck.join(n))?;
        }
    }
    if ck.is_dir() && names(&ck)?.is_empty() {
        fs::remove_dir(&ck).map_err(|e| IoError::io(&ck, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(dir: &Path, names: &[&str]) {
        for n in names {
            fs::write(dir.join(n), b"x").unwrap();
        }
    }

    #[test]
    fn recognises_clears_and_cuts_back_only_run_files() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path();
        touch(out, &["case.toml", "notes.txt"]);
        assert_eq!(previous_run(out).unwrap(), None);
        assert_eq!(previous_run(&out.join("none")).unwrap(), None);
        touch(
            out,
            &[
                "grid_000000.vtu",
                "grid_000001.vtu",
                "parcels_000001.vtu",
                "monitors.csv.partial",
                ".parcels_000002.vtu.123.0.tmp",
                ".notes.txt.1.2.tmp",
                "summary.json",
            ],
        );
        fs::create_dir(out.join("checkpoints")).unwrap();
        touch(&out.join("checkpoints"), &["checkpoint_000000000010.ckpt"]);
        assert_eq!(previous_run(out).unwrap().as_deref(), Some("summary.json"));
        cut_back_to_checkpoint(out, 1).unwrap();
        assert_eq!(
            previous_run(out).unwrap().as_deref(),
            Some("monitors.csv.partial")
        );
        assert_eq!(
            names(out).unwrap(),
            [
                ".notes.txt.1.2.tmp",
                "case.toml",
                "checkpoints",
                "grid_000000.vtu",
                "monitors.csv.partial",
                "notes.txt"
            ]
        );
        clear_previous_run(out).unwrap();
        assert_eq!(
            names(out).unwrap(),
            [".notes.txt.1.2.tmp", "case.toml", "notes.txt"]
        );
        fs::create_dir(out.join("checkpoints")).unwrap();
        assert_eq!(previous_run(out).unwrap().as_deref(), Some("checkpoints/"));
        fs::remove_dir(out.join("checkpoints")).unwrap();
        touch(out, &["parcels_000003.vtu"]);
        assert_eq!(
            previous_run(out).unwrap().as_deref(),
            Some("parcels_000003.vtu")
        );
        fs::write(tmp.path().join("file"), b"").unwrap();
        assert!(previous_run(&tmp.path().join("file")).is_err());
    }
}
