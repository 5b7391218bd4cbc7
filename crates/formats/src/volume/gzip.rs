//! The bytes of a volume file, gunzipped on demand and only as far as a reader asks.
//!
//! A reader first asks for its header (`ensure(540)`), learns from it how many bytes the data
//! need, and asks for exactly that many. For a plain file `ensure` is a slice. For a gzip file
//! it decompresses into a buffer until that length or the end of the stream, so a 4-D file's
//! later volumes are never inflated when volume 0 is wanted.
//!
//! Bombs: deflate expands at most 1032:1 (a 258-byte match per 2-bit code), so a stream of `c`
//! compressed bytes can hold at most `1032·c` (+ a small margin). A request beyond that cannot
//! be met by any valid file and is refused before a byte is allocated; below it the buffer
//! grows only as real data arrive. The gzip ISIZE trailer is not trusted (it is mod 2³²).

use std::io::Read;

use flate2::bufread::MultiGzDecoder;

use crate::{ErrorKind, FormatError, Location};

/// Deflate's largest expansion ratio.
const MAX_RATIO: u64 = 1032;

pub(crate) struct Source<'a> {
    name: &'a str,
    raw: &'a [u8],
    gz: Option<Gz<'a>>,
}

struct Gz<'a> {
    dec: MultiGzDecoder<&'a [u8]>,
    out: Vec<u8>,
    done: bool,
}

impl<'a> Source<'a> {
    pub(crate) fn new(name: &'a str, raw: &'a [u8]) -> Source<'a> {
        let gz = raw.starts_with(&[0x1f, 0x8b]).then(|| Gz {
            dec: MultiGzDecoder::new(raw),
            out: Vec::new(),
            done: false,
        });
        Source { name, raw, gz }
    }

    pub(crate) fn name(&self) -> &'a str {
        self.name
    }

    pub(crate) fn is_gzip(&self) -> bool {
        self.gz.is_some()
    }

    /// The most bytes a valid stream of this many compressed bytes can inflate to.
    fn limit(&self) -> u64 {
        (self.raw.len() as u64)
            .saturating_mul(MAX_RATIO)
            .saturating_add(1 << 16)
    }

    /// The first `n` bytes of the (decompressed) file, or all of them when it is shorter (a
    /// gzip stream is never inflated past what deflate can expand its bytes to).
    pub(crate) fn ensure(&mut self, n: u64) -> Result<&[u8], FormatError> {
        let limit = self.limit();
        let Some(gz) = self.gz.as_mut() else {
            let end = n.min(self.raw.len() as u64) as usize;
            return Ok(&self.raw[..end]);
        };
        let n = n.min(limit);
        let mut chunk = [0u8; 1 << 16];
        while !gz.done && (gz.out.len() as u64) < n {
            let want = ((n - gz.out.len() as u64) as usize).min(chunk.len());
            match gz.dec.read(&mut chunk[..want]) {
                Ok(0) => gz.done = true,
                Ok(k) => gz.out.extend_from_slice(&chunk[..k]),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    let at = (self.raw.len() - gz.dec.get_ref().len()) as u64;
                    let msg = format!(
                        "the gzip stream is damaged or cut short after {} decompressed bytes: {e}",
                        gz.out.len()
                    );
                    return Err(FormatError::new(
                        self.name,
                        Location::Offset(at),
                        ErrorKind::Decompress(msg),
                    ));
                }
            }
        }
        let end = n.min(gz.out.len() as u64) as usize;
        Ok(&gz.out[..end])
    }

    /// The first `n` bytes, or a truncation error naming what the header promised. A gzip
    /// stream too short to inflate to `n` bytes is refused before anything is decompressed.
    pub(crate) fn require(&mut self, n: u64, what: &str) -> Result<&[u8], FormatError> {
        let gzip = self.is_gzip();
        let name = self.name;
        if gzip && n > self.limit() {
            let msg = format!(
                "{what} need {n} decompressed bytes, more than a {}-byte gzip stream can hold \
                 (at most {}): a damaged header or a gzip bomb",
                self.raw.len(),
                self.limit()
            );
            return Err(FormatError::new(
                name,
                Location::None,
                ErrorKind::TooLarge(msg),
            ));
        }
        let b = self.ensure(n)?;
        if (b.len() as u64) < n {
            let found = b.len() as u64;
            let kind = if gzip {
                ErrorKind::Decompress(format!(
                    "the gzip stream ends after {found} decompressed bytes; {what} need {n}"
                ))
            } else {
                ErrorKind::Truncated { expected: n, found }
            };
            return Err(FormatError::new(name, Location::Offset(found), kind));
        }
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn gz(data: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(data).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn decompresses_only_what_is_asked() {
        let data: Vec<u8> = (0..200_000u32).map(|i| (i * 7 % 251) as u8).collect();
        let z = gz(&data);
        let mut s = Source::new("a.gz", &z);
        assert!(s.is_gzip());
        assert_eq!(s.ensure(10).unwrap(), &data[..10]);
        assert_eq!(s.gz.as_ref().unwrap().out.len(), 10);
        assert_eq!(s.ensure(150_000).unwrap(), &data[..150_000]);
        assert_eq!(s.ensure(10_000_000).unwrap().len(), data.len());
        let e = s.require(200_001, "data").unwrap_err().to_string();
        assert!(
            e.contains("ends after 200000 decompressed bytes; data need 200001"),
            "{e}"
        );
    }

    #[test]
    fn truncated_streams_and_bombs_are_errors() {
        let data: Vec<u8> = (0..100_000u32).map(|i| (i * 13 % 241) as u8).collect();
        let z = gz(&data);
        let cut = &z[..z.len() / 2];
        let mut s = Source::new("cut.gz", cut);
        let e = s.ensure(100_000).unwrap_err();
        assert!(matches!(e.kind, ErrorKind::Decompress(_)), "{e}");
        assert!(e.to_string().starts_with("cut.gz: byte "), "{e}");
        // A tiny stream asked for a gigabyte: refused before allocating.
        let small = gz(&[0u8; 100]);
        let mut s = Source::new("bomb.gz", &small);
        let e = s.require(1 << 30, "the voxels").unwrap_err();
        assert!(matches!(e.kind, ErrorKind::TooLarge(_)), "{e}");
        assert!(s.gz.as_ref().unwrap().out.capacity() < 1 << 20);
        // Plain bytes are sliced.
        let mut p = Source::new("p", b"abc");
        assert_eq!(p.ensure(2).unwrap(), b"ab");
        assert_eq!(p.ensure(9).unwrap(), b"abc");
    }
}
