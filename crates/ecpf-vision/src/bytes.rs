//! The little-endian byte layout of ecpf's binary files (exemplar sets, shapeme indices):
//! a writer, a bounds-checked reader and the FNV-1a checksum they end with.

use crate::error::{Result, VisionError};

/// 64-bit FNV-1a of `bytes`: the checksum ecpf's binary files end with, and the digest that
/// ties a cache file to the set it was made from.
///
/// ```
/// assert_eq!(ecpf_vision::fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
/// assert_ne!(ecpf_vision::fnv1a64(b"a"), ecpf_vision::fnv1a64(b"b"));
/// ```
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Checks that `bytes` start with `magic`: otherwise a [`VisionError::InvalidParameter`]
/// naming the file `what` and saying what was `expected`.
pub(crate) fn check_magic(
    bytes: &[u8],
    magic: &[u8; 8],
    what: &'static str,
    expected: &'static str,
) -> Result<()> {
    if bytes.len() < magic.len() || &bytes[..magic.len()] != magic {
        return Err(VisionError::InvalidParameter {
            name: what,
            value: "its first bytes".to_string(),
            expected,
        });
    }
    Ok(())
}

/// Appends little-endian values.
#[derive(Default)]
pub(crate) struct Writer {
    pub(crate) buf: Vec<u8>,
}

impl Writer {
    pub(crate) fn bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.bytes(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }
    /// Appends the FNV-1a checksum of everything written so far and returns the bytes.
    pub(crate) fn finish(mut self) -> Vec<u8> {
        let checksum = fnv1a64(&self.buf);
        self.u64(checksum);
        self.buf
    }
}

/// Reads little-endian values; running out of bytes is a [`VisionError::Corrupt`] error of
/// the file named `what`, at the offset reached.
pub(crate) struct Reader<'a> {
    pub(crate) what: &'static str,
    pub(crate) bytes: &'a [u8],
    pub(crate) pos: usize,
}

impl<'a> Reader<'a> {
    /// The body of `bytes` (everything before the trailing checksum) once the checksum is
    /// checked, read from `start`.
    pub(crate) fn checked(what: &'static str, bytes: &'a [u8], start: usize) -> Result<Self> {
        let corrupt = |offset: usize, expected: &'static str| VisionError::Corrupt {
            what,
            offset,
            expected,
        };
        let Some(body_end) = bytes.len().checked_sub(8).filter(|&e| e >= start) else {
            return Err(corrupt(bytes.len(), "a complete header and checksum"));
        };
        let mut stored = [0u8; 8];
        stored.copy_from_slice(&bytes[body_end..]);
        if fnv1a64(&bytes[..body_end]) != u64::from_le_bytes(stored) {
            return Err(corrupt(
                body_end,
                "a matching checksum (the file is corrupted)",
            ));
        }
        Ok(Self {
            what,
            bytes: &bytes[..body_end],
            pos: start,
        })
    }

    /// A [`VisionError::Corrupt`] error at the current offset.
    pub(crate) fn corrupt(&self, expected: &'static str) -> VisionError {
        VisionError::Corrupt {
            what: self.what,
            offset: self.pos,
            expected,
        }
    }

    pub(crate) fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.pos)
    }

    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if n > self.remaining() {
            return Err(self.corrupt("more bytes (the file is truncated)"));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    pub(crate) fn u8(&mut self) -> Result<u8> {
        Ok(self.array::<1>()?[0])
    }
    pub(crate) fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    pub(crate) fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    pub(crate) fn f32(&mut self) -> Result<f32> {
        Ok(f32::from_le_bytes(self.array()?))
    }
    pub(crate) fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    /// `count` finite `f32` values (`count` already checked against the bytes that remain).
    pub(crate) fn finite_f32s(&mut self, count: usize, expected: &'static str) -> Result<Vec<f32>> {
        let raw = self.take(count.saturating_mul(4))?;
        let values: Vec<f32> = raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if values.iter().any(|v| !v.is_finite()) {
            return Err(self.corrupt(expected));
        }
        Ok(values)
    }
}
