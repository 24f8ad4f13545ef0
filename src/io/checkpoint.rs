//! Checkpoint files `checkpoints/checkpoint_NNNNNNNNNNNN.ckpt` (N: the step).
//!
//! Layout (all integers little-endian):
//!
//! ```text
//! magic            8 bytes  "CPFDCKPT"
//! format_version   u64      1
//! case_sha256      u64 length + ASCII  SHA-256 of the case file text (hex)
//! solver_version   u64 length + UTF-8
//! time             f64      simulated time of the state [s]
//! steps            u64      steps taken
//! payload          …        the state, as the driver wrote it (crate::state encoding)
//! payload_length   u64
//! sha256           32 bytes SHA-256 of everything before payload_length
//! end magic        8 bytes  "CPFDEND\0"
//! ```
//!
//! A checkpoint is written with [`write_atomic`] (temporary file, `fsync`,
//! rename), so one under its final name is complete; the trailer's length
//! and SHA-256 (of header and payload) detect a file damaged later. Only the newest
//! `keep` checkpoints are kept.

use std::fs::{self, File};
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::atomic::write_atomic;
use super::error::{IoError, Result};

pub const MAGIC: &[u8; 8] = b"CPFDCKPT";
pub const END_MAGIC: &[u8; 8] = b"CPFDEND\0";
pub const FORMAT_VERSION: u64 = 1;
/// Bytes after the payload: length, SHA-256, end magic.
const TRAILER: u64 = 8 + 32 + 8;

/// The folder of a run's checkpoints.
pub fn checkpoint_dir(out: &Path) -> PathBuf {
    out.join("checkpoints")
}

/// What a checkpoint file's header says (after its trailer was verified).
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointInfo {
    pub path: PathBuf,
    pub case_sha256: String,
    pub solver_version: String,
    pub time: f64,
    pub steps: u64,
    /// Size of the file [bytes].
    pub bytes: u64,
    payload_offset: u64,
    payload_len: u64,
}

/// Hashes and counts what passes through to the inner writer.
struct Hashing<'a> {
    inner: &'a mut dyn Write,
    sha: Sha256,
    len: u64,
}

impl Write for Hashing<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.sha.update(&buf[..n]);
        self.len += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

fn put_str(w: &mut dyn Write, s: &str) -> std::io::Result<()> {
    w.write_all(&(s.len() as u64).to_le_bytes())?;
    w.write_all(s.as_bytes())
}

fn file_name(steps: u64) -> String {
    format!("checkpoint_{steps:012}.ckpt")
}

/// Whether `name` is the name of a checkpoint file.
pub fn is_checkpoint_name(name: &str) -> bool {
    step_of(name).is_some()
}

/// The step number of a checkpoint file name, if it is one.
fn step_of(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("checkpoint_")?.strip_suffix(".ckpt")?;
    if digits.len() == 12 && digits.bytes().all(|b| b.is_ascii_digit()) {
        digits.parse().ok()
    } else {
        None
    }
}

/// Writes the checkpoint of step `steps` into `dir` (created if needed):
/// the header, then what `payload` writes, then the trailer; atomically.
/// Then removes all but the newest `keep` checkpoints. Returns the file.
pub fn write_checkpoint<F>(
    dir: &Path,
    case_sha256: &str,
    solver_version: &str,
    time: f64,
    steps: u64,
    keep: usize,
    payload: F,
) -> Result<PathBuf>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    fs::create_dir_all(dir).map_err(|e| IoError::io(dir, e))?;
    let path = dir.join(file_name(steps));
    write_atomic(&path, |w| {
        let mut h = Hashing {
            inner: &mut *w,
            sha: Sha256::new(),
            len: 0,
        };
        h.write_all(MAGIC)?;
        h.write_all(&FORMAT_VERSION.to_le_bytes())?;
        put_str(&mut h, case_sha256)?;
        put_str(&mut h, solver_version)?;
        h.write_all(&time.to_bits().to_le_bytes())?;
        h.write_all(&steps.to_le_bytes())?;
        let header = h.len;
        payload(&mut h)?;
        let (len, digest) = (h.len - header, h.sha.finalize());
        w.write_all(&len.to_le_bytes())?;
        w.write_all(&digest)?;
        w.write_all(END_MAGIC)
    })?;
    let all = list_checkpoints(dir)?;
    for old in all.iter().rev().skip(keep.max(1)) {
        fs::remove_file(old).map_err(|e| IoError::io(old, e))?;
    }
    Ok(path)
}

/// The checkpoint files in `dir`, oldest (lowest step) first; none if
/// `dir` does not exist.
pub fn list_checkpoints(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<(u64, PathBuf)> = super::run_dir::names(dir)?
        .into_iter()
        .filter_map(|n| step_of(&n).map(|s| (s, dir.join(n))))
        .collect();
    v.sort();
    Ok(v.into_iter().map(|(_, p)| p).collect())
}

fn get<const N: usize>(r: &mut impl Read) -> std::io::Result<[u8; N]> {
    let mut b = [0u8; N];
    r.read_exact(&mut b)?;
    Ok(b)
}

fn get_str(r: &mut impl Read, path: &Path) -> Result<String> {
    let n = u64::from_le_bytes(get(r).map_err(|e| IoError::io(path, e))?);
    if n > 4096 {
        return Err(IoError::invalid(path, "damaged checkpoint header"));
    }
    let mut b = vec![0u8; n as usize];
    r.read_exact(&mut b).map_err(|e| IoError::io(path, e))?;
    String::from_utf8(b).map_err(|_| IoError::invalid(path, "damaged checkpoint header"))
}

/// Reads the header of checkpoint `path` and verifies the whole file
/// (magic, format version, payload length and SHA-256).
pub fn read_info(path: &Path) -> Result<CheckpointInfo> {
    let io = |e| IoError::io(path, e);
    let file = File::open(path).map_err(io)?;
    let bytes = file.metadata().map_err(io)?.len();
    let mut r = BufReader::with_capacity(1 << 16, file);
    let not_ckpt = || IoError::invalid(path, "not a cpfd checkpoint (wrong magic bytes)");
    let magic: [u8; 8] = get(&mut r).map_err(|_| not_ckpt())?;
    if &magic != MAGIC {
        return Err(not_ckpt());
    }
    let version = u64::from_le_bytes(get(&mut r).map_err(io)?);
    if version != FORMAT_VERSION {
        return Err(IoError::invalid(
            path,
            format!(
                "checkpoint format version {version}; this cpfd reads version {FORMAT_VERSION}"
            ),
        ));
    }
    let case_sha256 = get_str(&mut r, path)?;
    let solver_version = get_str(&mut r, path)?;
    let time = f64::from_bits(u64::from_le_bytes(get(&mut r).map_err(io)?));
    let steps = u64::from_le_bytes(get(&mut r).map_err(io)?);
    let payload_offset = r.stream_position().map_err(io)?;
    let damaged = |what: &str| {
        IoError::invalid(
            path,
            format!(
                "damaged checkpoint ({what}); it was not written completely or was changed since"
            ),
        )
    };
    if bytes < payload_offset + TRAILER {
        return Err(damaged("too short"));
    }
    let payload_len = bytes - payload_offset - TRAILER;
    // The checksum covers the header and the payload: read them again.
    r.seek(SeekFrom::Start(0)).map_err(io)?;
    let mut sha = Sha256::new();
    let mut left = payload_offset + payload_len;
    let mut buf = vec![0u8; 1 << 16];
    while left > 0 {
        let k = left.min(buf.len() as u64) as usize;
        r.read_exact(&mut buf[..k]).map_err(io)?;
        sha.update(&buf[..k]);
        left -= k as u64;
    }
    let stored_len = u64::from_le_bytes(get(&mut r).map_err(io)?);
    let digest: [u8; 32] = get(&mut r).map_err(io)?;
    let end: [u8; 8] = get(&mut r).map_err(io)?;
    if &end != END_MAGIC || stored_len != payload_len {
        return Err(damaged("length"));
    }
    if digest[..] != sha.finalize()[..] {
        return Err(damaged("checksum"));
    }
    Ok(CheckpointInfo {
        path: path.to_path_buf(),
        case_sha256,
        solver_version,
        time,
        steps,
        bytes,
        payload_offset,
        payload_len,
    })
}

/// The newest checkpoint in `dir` that reads back intact, and the
/// problems of any newer ones that did not.
pub fn latest_checkpoint(dir: &Path) -> Result<(Option<CheckpointInfo>, Vec<IoError>)> {
    let mut bad = Vec::new();
    for p in list_checkpoints(dir)?.iter().rev() {
        match read_info(p) {
            Ok(info) => return Ok((Some(info), bad)),
            Err(e) => bad.push(e),
        }
    }
    Ok((None, bad))
}

/// A reader of the payload of a verified checkpoint.
pub fn open_payload(info: &CheckpointInfo) -> Result<impl Read> {
    let io = |e| IoError::io(&info.path, e);
    let mut f = File::open(&info.path).map_err(io)?;
    f.seek(SeekFrom::Start(info.payload_offset)).map_err(io)?;
    Ok(BufReader::with_capacity(1 << 16, f).take(info.payload_len))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, steps: u64, body: &[u8]) -> PathBuf {
        write_checkpoint(dir, "abc", "0.1.0", 0.5 * steps as f64, steps, 2, |w| {
            w.write_all(body)
        })
        .unwrap()
    }

    #[test]
    fn round_trip_keeps_the_newest_two() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("checkpoints");
        for s in [3, 10, 7] {
            write(&dir, s, format!("state {s}").as_bytes());
        }
        let names: Vec<String> = list_checkpoints(&dir)
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "checkpoint_000000000007.ckpt",
                "checkpoint_000000000010.ckpt"
            ]
        );
        let (info, bad) = latest_checkpoint(&dir).unwrap();
        let info = info.unwrap();
        assert!(bad.is_empty());
        assert_eq!((info.steps, info.time), (10, 5.0));
        assert_eq!(info.case_sha256, "abc");
        assert_eq!(info.solver_version, "0.1.0");
        let mut body = String::new();
        open_payload(&info)
            .unwrap()
            .read_to_string(&mut body)
            .unwrap();
        assert_eq!(body, "state 10");
        // Nothing but the two checkpoints is left (no temporary file).
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 2);
    }

    #[test]
    fn damaged_newest_falls_back_to_the_previous() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        write(dir, 1, b"one");
        let p = write(dir, 2, b"two");
        let mut bytes = fs::read(&p).unwrap();
        let k = bytes.len() - 50;
        bytes[k] ^= 1;
        fs::write(&p, &bytes).unwrap();
        let e = read_info(&p).unwrap_err().to_string();
        assert!(e.contains("damaged checkpoint (checksum)"), "{e}");
        // The header is covered too (here the case hash "abc" → "abb").
        let mut head = fs::read(&p).unwrap();
        head[k] ^= 1;
        head[26] ^= 1;
        fs::write(&p, &head).unwrap();
        let e = read_info(&p).unwrap_err().to_string();
        assert!(e.contains("damaged checkpoint (checksum)"), "{e}");
        let (info, bad) = latest_checkpoint(dir).unwrap();
        assert_eq!(info.unwrap().steps, 1);
        assert_eq!(bad.len(), 1);
        fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
        assert!(read_info(&p).unwrap_err().to_string().contains("damaged"));
        fs::write(&p, b"hello").unwrap();
        assert!(read_info(&p)
            .unwrap_err()
            .to_string()
            .contains("not a cpfd checkpoint"));
    }

    #[test]
    fn missing_folder_has_no_checkpoints() {
        let tmp = tempfile::tempdir().unwrap();
        assert!(list_checkpoints(&tmp.path().join("none"))
            .unwrap()
            .is_empty());
        assert!(latest_checkpoint(&tmp.path().join("none"))
            .unwrap()
            .0
            .is_none());
    }
}
