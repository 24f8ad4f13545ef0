//! The run summary `summary.json` and the case-file hash.
//!
//! [`write_summary`] serialises any `Serialize` value as pretty-printed JSON
//! (two-space indent, trailing newline), written atomically. Its content is
//! chosen by the caller (case name, solver version, case file SHA-256 from
//! [`sha256_hex`], timings, …).

use std::path::Path;

use serde::Serialize;
use sha2::{Digest, Sha256};

use super::atomic::write_atomic;
use super::error::Result;

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_summary<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, value)?;
        w.write_all(b"\n")
    })
}

/// Lower-case hexadecimal SHA-256 of `bytes` (64 characters).
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    let mut s = String::with_capacity(64);
    for b in digest {
        const HEX: &[u8; 16] = b"0123456789abcdef";
        s.push(HEX[(b >> 4) as usize] as char);
        s.push(HEX[(b & 15) as usize] as char);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_known_vectors() {
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn summary_is_pretty_json() {
        #[derive(Serialize)]
        struct S<'a> {
            case: &'a str,
            steps: u64,
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("summary.json");
        write_summary(
            &p,
            &S {
                case: "bed",
                steps: 3,
            },
        )
        .unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, "{\n  \"case\": \"bed\",\n  \"steps\": 3\n}\n");
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["steps"], 3);
    }
}
