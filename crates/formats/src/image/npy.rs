//! NumPy `.npy` arrays of `f32`, for depth buffers and other per-pixel outputs that must stay
//! exact (a PNG would quantise them). Python users read them with `numpy.load(path)`.
//!
//! Format version 1.0 (numpy's `lib/format.py` documents it): the 6 magic bytes `\x93NUMPY`,
//! version bytes `1 0`, a `u16` little-endian header length, then an ASCII Python dict literal
//! `{'descr': '<f4', 'fortran_order': False, 'shape': (H, W), }` padded with spaces and ended by
//! `\n` so that the data starts at a multiple of 64 bytes (numpy aligns for memory mapping),
//! then the values in C order, little-endian. Checked by hand with numpy 2.4: `numpy.load` reads
//! these files (float32, right shape and values), and [`read_npy_f32`] reads `numpy.save`'s.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::{ErrorKind, FormatError, Location};

const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// The header bytes (magic to the final `\n`) for an `f32` array of `shape`.
fn header(shape: &[usize]) -> Vec<u8> {
    let dims = match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {dims}, }}");
    // magic 6 + version 2 + length 2 + dict + padding + '\n' = multiple of 64
    let unpadded = 10 + dict.len() + 1;
    let pad = unpadded.next_multiple_of(64) - unpadded;
    let len = dict.len() + pad + 1;
    let mut h = Vec::with_capacity(10 + len);
    h.extend_from_slice(MAGIC);
    h.extend_from_slice(&[1, 0]);
    h.extend_from_slice(&(len as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h.resize(h.len() + pad, b' ');
    h.push(b'\n');
    h
}

/// Writes `data` (C order, `shape.iter().product()` values) as a NumPy `.npy` v1.0 `<f4` array.
pub fn write_npy_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<(), FormatError> {
    let err = |kind| FormatError::new(path.display().to_string(), Location::None, kind);
    let count = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    if count != Some(data.len()) {
        let expected = count.map_or(u64::MAX, |c| c as u64);
        return Err(err(ErrorKind::SizeMismatch {
            expected,
            found: data.len() as u64,
        }));
    }
    let h = header(shape);
    if h.len() - 10 > u16::MAX as usize {
        return Err(err(ErrorKind::BadHeader(format!(
            "{} dimensions do not fit a v1.0 header",
            shape.len()
        ))));
    }
    let io = |e| FormatError::io(path, e);
    let mut out = BufWriter::new(File::create(path).map_err(io)?);
    out.write_all(&h).map_err(io)?;
    // Convert in chunks: no full-size byte copy of a large depth buffer.
    let mut buf = Vec::with_capacity(4 * 8192);
    for chunk in data.chunks(8192) {
        buf.clear();
        buf.extend(chunk.iter().flat_map(|v| v.to_le_bytes()));
        out.write_all(&buf).map_err(io)?;
    }
    out.flush().map_err(io)
}

/// Reads a `.npy` file holding a C-order little-endian `f32` array (versions 1.0 to 3.0), as
/// written by [`write_npy_f32`] or by `numpy.save` of a `float32` array. Returns shape and data.
pub fn read_npy_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>), FormatError> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    parse_npy_f32(&path.display().to_string(), &bytes)
}

/// [`read_npy_f32`] on bytes in memory.
pub(crate) fn parse_npy_f32(name: &str, b: &[u8]) -> Result<(Vec<usize>, Vec<f32>), FormatError> {
    let err = |off: u64, kind| FormatError::new(name, Location::Offset(off), kind);
    let bad = |off: u64, msg: String| err(off, ErrorKind::BadHeader(msg));
    if b.len() < 10 || &b[..6] != MAGIC {
        return Err(err(0, ErrorKind::BadMagic { format: ".npy" }));
    }
    let (len, start) = match b[6] {
        1 => (u16::from_le_bytes([b[8], b[9]]) as usize, 10usize),
        2 | 3 if b.len() >= 12 => (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12),
        v => return Err(bad(6, format!("unsupported .npy version {v}.{}", b[7]))),
    };
    let end = start.saturating_add(len);
    let Some(dict) = b.get(start..end) else {
        let kind = ErrorKind::Truncated {
            expected: end as u64,
            found: b.len() as u64,
        };
        return Err(err(8, kind));
    };
    let dict =
        std::str::from_utf8(dict).map_err(|_| bad(start as u64, "header is not text".into()))?;
    let value = |key: &str| {
        let k = dict.find(&format!("'{key}'"))?;
        let rest = dict[k + key.len() + 2..].trim_start();
        Some(rest.strip_prefix(':')?.trim_start())
    };
    let descr = value("descr").and_then(|v| v.strip_prefix('\'')?.split('\'').next());
    if descr != Some("<f4") {
        return Err(bad(
            start as u64,
            format!("dtype {descr:?} is not '<f4' (little-endian float32)"),
        ));
    }
    if !value("fortran_order").is_some_and(|v| v.starts_with("False")) {
        return Err(bad(
            start as u64,
            "only C-order arrays are supported".into(),
        ));
    }
    let shape = value("shape")
        .and_then(|v| v.strip_prefix('(')?.split(')').next())
        .and_then(|dims| {
            dims.split(',')
                .map(str::trim)
                .filter(|d| !d.is_empty())
                .map(|d| d.parse::<usize>().ok())
                .collect::<Option<Vec<usize>>>()
        })
        .ok_or_else(|| bad(start as u64, "cannot read the shape".into()))?;
    let count = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    let data = &b[end..];
    let need = count.and_then(|c| c.checked_mul(4));
    if need != Some(data.len()) {
        let kind = ErrorKind::Truncated {
            expected: need.map_or(u64::MAX, |n| (end + n) as u64),
            found: b.len() as u64,
        };
        return Err(err(end as u64, kind));
    }
    let values = data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((shape, values))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_numpy_shaped() {
        for shape in [&[][..], &[5], &[480, 640], &[2, 3, 4, 5]] {
            let h = header(shape);
            assert_eq!(h.len() % 64, 0, "{shape:?}");
            assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
            assert_eq!(u16::from_le_bytes([h[8], h[9]]) as usize, h.len() - 10);
            assert_eq!(*h.last().unwrap(), b'\n');
        }
        let h = header(&[480, 640]);
        let dict = std::str::from_utf8(&h[10..]).unwrap().trim_end();
        assert_eq!(
            dict,
            "{'descr': '<f4', 'fortran_order': False, 'shape': (480, 640), }"
        );
        assert!(std::str::from_utf8(&header(&[5])[10..])
            .unwrap()
            .contains("'shape': (5,)"));
    }

    #[test]
    fn parse_rejects_bad_input() {
        assert!(matches!(
            parse_npy_f32("a", b"nope").unwrap_err().kind,
            ErrorKind::BadMagic { .. }
        ));
        let mut h = header(&[2, 2]);
        h.extend_from_slice(&[0; 12]); // 3 of the 4 values
        assert!(matches!(
            parse_npy_f32("a", &h).unwrap_err().kind,
            ErrorKind::Truncated { .. }
        ));
        let mut h = header(&[1]);
        let at = h.windows(3).position(|w| w == b"<f4").unwrap();
        h[at] = b'>';
        h.extend_from_slice(&[0; 4]);
        assert!(matches!(
            parse_npy_f32("a", &h).unwrap_err().kind,
            ErrorKind::BadHeader(_)
        ));
        let mut h = header(&[]);
        h.extend_from_slice(&1.5f32.to_le_bytes());
        assert_eq!(parse_npy_f32("a", &h).unwrap(), (vec![], vec![1.5]));
    }
}
