//! Binary encoding of run state, for checkpoints: the core types write and
//! read their state through [`StateWriter`] / [`StateReader`] on any
//! `Write` / `Read`. This module never opens a file; the checkpoint file
//! (header, checksum, atomic write) is [`crate::io::checkpoint`]'s.
//!
//! Encoding: little-endian `u64` / `f64` (bit patterns, so NaN, −0 and
//! infinities survive), `bool` as one byte, arrays as a `u64` length then
//! the elements, and 8-byte section tags so that a reader that got out of
//! step stops with a message naming the section instead of reading garbage.

use crate::scene::Vec3;
use std::io::{Read, Write};

/// Why a state could not be read back.
#[derive(Debug)]
pub enum StateError {
    Io(std::io::Error),
    /// The data does not fit the simulation it is read into (another case,
    /// another grid, a damaged file).
    Mismatch(String),
}

impl std::fmt::Display for StateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StateError::Io(e) => write!(f, "{e}"),
            StateError::Mismatch(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for StateError {}

impl From<std::io::Error> for StateError {
    fn from(e: std::io::Error) -> Self {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            StateError::Mismatch("the state ends early (truncated)".into())
        } else {
            StateError::Io(e)
        }
    }
}

pub type StateResult<T> = Result<T, StateError>;

/// Writes state values in the encoding of this module.
pub struct StateWriter<'a> {
    w: &'a mut dyn Write,
    buf: Vec<u8>,
}

/// Elements per buffered chunk of an array write.
const CHUNK: usize = 8192;

impl<'a> StateWriter<'a> {
    pub fn new(w: &'a mut dyn Write) -> Self {
        StateWriter {
            w,
            buf: Vec::with_capacity(8 * CHUNK),
        }
    }

    /// A section tag (up to 8 ASCII bytes, zero-padded).
    pub fn tag(&mut self, tag: &str) -> std::io::Result<()> {
        self.w.write_all(&tag_bytes(tag))
    }

    pub fn u64(&mut self, v: u64) -> std::io::Result<()> {
        self.w.write_all(&v.to_le_bytes())
    }

    pub fn usize(&mut self, v: usize) -> std::io::Result<()> {
        self.u64(v as u64)
    }

    pub fn f64(&mut self, v: f64) -> std::io::Result<()> {
        self.w.write_all(&v.to_bits().to_le_bytes())
    }

    pub fn bool(&mut self, v: bool) -> std::io::Result<()> {
        self.w.write_all(&[u8::from(v)])
    }

    pub fn opt_f64(&mut self, v: Option<f64>) -> std::io::Result<()> {
        self.bool(v.is_some())?;
        self.f64(v.unwrap_or(0.0))
    }

    pub fn str(&mut self, s: &str) -> std::io::Result<()> {
        self.usize(s.len())?;
        self.w.write_all(s.as_bytes())
    }

    fn array<T: Copy>(
        &mut self,
        v: &[T],
        width: usize,
        enc: impl Fn(T, &mut Vec<u8>),
    ) -> std::io::Result<()> {
        self.usize(v.len())?;
        for chunk in v.chunks(CHUNK) {
            self.buf.clear();
            self.buf.reserve(width * chunk.len());
            for &x in chunk {
                enc(x, &mut self.buf);
            }
            self.w.write_all(&self.buf)?;
        }
        Ok(())
    }

    pub fn f64s(&mut self, v: &[f64]) -> std::io::Result<()> {
        self.array(v, 8, |x, b| b.extend_from_slice(&x.to_bits().to_le_bytes()))
    }

    pub fn vec3s(&mut self, v: &[Vec3]) -> std::io::Result<()> {
        self.array(v, 24, |x, b| {
            for c in x {
                b.extend_from_slice(&c.to_bits().to_le_bytes());
            }
        })
    }

    pub fn u32s(&mut self, v: &[u32]) -> std::io::Result<()> {
        self.array(v, 4, |x, b| b.extend_from_slice(&x.to_le_bytes()))
    }

    pub fn u64s(&mut self, v: &[u64]) -> std::io::Result<()> {
        self.array(v, 8, |x, b| b.extend_from_slice(&x.to_le_bytes()))
    }

    pub fn bools(&mut self, v: &[bool]) -> std::io::Result<()> {
        self.array(v, 1, |x, b| b.push(u8::from(x)))
    }

    /// One `f64` array per axis.
    pub fn f64s3(&mut self, v: &[Vec<f64>; 3]) -> std::io::Result<()> {
        v.iter().try_for_each(|a| self.f64s(a))
    }
}

fn tag_bytes(tag: &str) -> [u8; 8] {
    let mut t = [0u8; 8];
    for (d, s) in t.iter_mut().zip(tag.bytes()) {
        *d = s;
    }
    t
}

/// Reads what a [`StateWriter`] wrote, checking lengths against the
/// simulation the state is read into.
pub struct StateReader<'a> {
    r: &'a mut dyn Read,
    buf: Vec<u8>,
}

impl<'a> StateReader<'a> {
    pub fn new(r: &'a mut dyn Read) -> Self {
        StateReader { r, buf: Vec::new() }
    }

    fn bytes<const N: usize>(&mut self) -> StateResult<[u8; N]> {
        let mut b = [0u8; N];
        self.r.read_exact(&mut b)?;
        Ok(b)
    }

    /// Expects the section tag `tag`.
    pub fn tag(&mut self, tag: &str) -> StateResult<()> {
        let found: [u8; 8] = self.bytes()?;
        if found != tag_bytes(tag) {
            return Err(StateError::Mismatch(format!(
                "expected section `{tag}`, found {:?}",
                String::from_utf8_lossy(&found).trim_end_matches('\0')
            )));
        }
        Ok(())
    }

    pub fn u64(&mut self) -> StateResult<u64> {
        Ok(u64::from_le_bytes(self.bytes()?))
    }

    pub fn usize(&mut self) -> StateResult<usize> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| StateError::Mismatch(format!("count {v} too large")))
    }

    pub fn f64(&mut self) -> StateResult<f64> {
        Ok(f64::from_bits(u64::from_le_bytes(self.bytes()?)))
    }

    pub fn bool(&mut self) -> StateResult<bool> {
        match self.bytes::<1>()?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(StateError::Mismatch(format!("invalid boolean byte {b}"))),
        }
    }

    pub fn opt_f64(&mut self) -> StateResult<Option<f64>> {
        let some = self.bool()?;
        let v = self.f64()?;
        Ok(some.then_some(v))
    }

    pub fn str(&mut self) -> StateResult<String> {
        let n = self.usize()?;
        if n > 1 << 20 {
            return Err(StateError::Mismatch(format!("string of {n} bytes")));
        }
        let mut b = vec![0u8; n];
        self.r.read_exact(&mut b)?;
        String::from_utf8(b).map_err(|_| StateError::Mismatch("string is not UTF-8".into()))
    }

    /// Reads an array of `width`-byte elements into `out` (replacing its
    /// content). `expect`: the length it must have, named `what` in the error.
    fn array<T>(
        &mut self,
        out: &mut Vec<T>,
        expect: Option<usize>,
        what: &str,
        width: usize,
        dec: impl Fn(&[u8]) -> T,
    ) -> StateResult<()> {
        let n = self.usize()?;
        if let Some(e) = expect {
            if n != e {
                return Err(StateError::Mismatch(format!(
                    "{what}: {n} values stored, the simulation has {e}"
                )));
            }
        }
        out.clear();
        out.reserve(n.min(1 << 24));
        let mut left = n;
        while left > 0 {
            let k = left.min(CHUNK);
            self.buf.resize(k * width, 0);
            self.r.read_exact(&mut self.buf)?;
            out.extend(self.buf.chunks_exact(width).map(&dec));
            left -= k;
        }
        Ok(())
    }

    pub fn f64s(
        &mut self,
        out: &mut Vec<f64>,
        expect: Option<usize>,
        what: &str,
    ) -> StateResult<()> {
        self.array(out, expect, what, 8, le_f64)
    }

    /// Reads an `f64` array into a vector of the right length already.
    pub fn f64s_same(&mut self, out: &mut Vec<f64>, what: &str) -> StateResult<()> {
        let n = out.len();
        self.f64s(out, Some(n), what)
    }

    pub fn f64s3_same(&mut self, out: &mut [Vec<f64>; 3], what: &str) -> StateResult<()> {
        for (a, v) in out.iter_mut().enumerate() {
            self.f64s_same(v, &format!("{what}[{a}]"))?;
        }
        Ok(())
    }

    pub fn vec3s(
        &mut self,
        out: &mut Vec<Vec3>,
        expect: Option<usize>,
        what: &str,
    ) -> StateResult<()> {
        self.array(out, expect, what, 24, |b| {
            [le_f64(&b[0..8]), le_f64(&b[8..16]), le_f64(&b[16..24])]
        })
    }

    pub fn u32s(
        &mut self,
        out: &mut Vec<u32>,
        expect: Option<usize>,
        what: &str,
    ) -> StateResult<()> {
        self.array(out, expect, what, 4, |b| {
            u32::from_le_bytes(b.try_into().expect("4 bytes"))
        })
    }

    pub fn u64s(
        &mut self,
        out: &mut Vec<u64>,
        expect: Option<usize>,
        what: &str,
    ) -> StateResult<()> {
        self.array(out, expect, what, 8, |b| {
            u64::from_le_bytes(b.try_into().expect("8 bytes"))
        })
    }

    pub fn bools(
        &mut self,
        out: &mut Vec<bool>,
        expect: Option<usize>,
        what: &str,
    ) -> StateResult<()> {
        self.array(out, expect, what, 1, |b| b[0] != 0)
    }
}

fn le_f64(b: &[u8]) -> f64 {
    f64::from_bits(u64::from_le_bytes(b.try_into().expect("8 bytes")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_bit_for_bit() {
        let mut buf = Vec::new();
        let big: Vec<f64> = (0..20_000).map(|i| (i as f64).sin() / 3.0).collect();
        {
            let mut w = StateWriter::new(&mut buf);
            w.tag("HEAD").unwrap();
            w.u64(u64::MAX).unwrap();
            w.f64(-0.0).unwrap();
            w.f64(f64::NAN).unwrap();
            w.opt_f64(None).unwrap();
            w.opt_f64(Some(2.5)).unwrap();
            w.str("héllo").unwrap();
            w.f64s(&big).unwrap();
            w.vec3s(&[[1.0, f64::INFINITY, -3.0]]).unwrap();
            w.u32s(&[7, u32::MAX]).unwrap();
            w.bools(&[true, false]).unwrap();
        }
        let mut r: &[u8] = &buf;
        let mut rd = StateReader::new(&mut r);
        rd.tag("HEAD").unwrap();
        assert_eq!(rd.u64().unwrap(), u64::MAX);
        assert_eq!(rd.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert!(rd.f64().unwrap().is_nan());
        assert_eq!(rd.opt_f64().unwrap(), None);
        assert_eq!(rd.opt_f64().unwrap(), Some(2.5));
        assert_eq!(rd.str().unwrap(), "héllo");
        let mut v = Vec::new();
        rd.f64s(&mut v, Some(big.len()), "big").unwrap();
        assert_eq!(v, big);
        let mut p = Vec::new();
        rd.vec3s(&mut p, None, "p").unwrap();
        assert_eq!(p[0][1], f64::INFINITY);
        let mut u = Vec::new();
        rd.u32s(&mut u, None, "u").unwrap();
        assert_eq!(u, [7, u32::MAX]);
        let mut b = Vec::new();
        rd.bools(&mut b, Some(2), "b").unwrap();
        assert_eq!(b, [true, false]);
        assert!(r.is_empty());
    }

    #[test]
    fn wrong_tag_length_and_truncation_are_mismatches() {
        let mut buf = Vec::new();
        {
            let mut w = StateWriter::new(&mut buf);
            w.tag("FLUID").unwrap();
            w.f64s(&[1.0, 2.0, 3.0]).unwrap();
        }
        let mut r: &[u8] = &buf;
        let e = StateReader::new(&mut r).tag("PARCELS").unwrap_err();
        assert!(
            e.to_string()
                .contains("expected section `PARCELS`, found \"FLUID\""),
            "{e}"
        );
        let mut r: &[u8] = &buf[8..];
        let e = StateReader::new(&mut r)
            .f64s(&mut Vec::new(), Some(4), "pressure")
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("pressure: 3 values stored, the simulation has 4"),
            "{e}"
        );
        let mut r: &[u8] = &buf[8..30];
        let e = StateReader::new(&mut r)
            .f64s(&mut Vec::new(), None, "p")
            .unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
    }
}
