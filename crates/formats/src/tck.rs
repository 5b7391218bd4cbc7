//! MRtrix `.tck` streamlines (MRtrix3 "tracks" file format), read as MRtrix and nibabel read
//! them.
//!
//! Layout: a text header, `mrtrix tracks` on the first line, then `key: value` lines up to a
//! line `END`; keys may repeat (`command_history`). `file: . OFFSET` gives the byte where the
//! data start, `datatype` their type (`Float32LE`, `Float32BE`, `Float64LE`, `Float64BE`). The
//! data are `x y z` triples in RAS+ mm; a NaN triple ends a streamline, an infinite triple ends
//! the file.
//!
//! What real files do and what this reader does:
//! - `count` can be wrong (`nibabel_matlab_nan.tck` says 615000 and holds 1 streamline), so it
//!   is never used to size anything or to stop reading: the delimiters are trusted, and a
//!   count that disagrees with them is a warning.
//! - Missing `datatype`: Float32LE, and missing `file`: data right after `END`, each with a
//!   warning (as nibabel does). A missing magic line, a missing `END`, a `file` in another
//!   file or an offset inside the header or past the end, and an unknown datatype are errors.
//! - No infinite triple at the end: the points read so far still count (a streamline not closed
//!   by NaN is kept); a partial triple at the end is a `Truncated` error at its offset.
//! - Bytes after the infinite triple are ignored, with a warning.
//!
//! Memory: points are reserved from the data length (`bytes / 12`), never from `count`.

use crate::bytes::{arr, Endian};
use crate::lines::{point, Lines};
use crate::{ErrorKind, FormatError, Header, Loaded, Location, TckHeader};

const MAGIC: &[u8] = b"mrtrix tracks";

/// Parses an MRtrix `.tck` file held in memory. `name` is used only in errors and warnings.
pub fn parse_tck(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    let mut data = TckData::read(name, bytes)?;
    let mut lines = Lines::with_capacity((bytes.len() - data.offset) / data.triple());
    let mut first = 0usize;
    let end = data.walk(
        bytes,
        |t| match t {
            Triple::Point(x, y, z) => lines.points.push(point(x, y, z)),
            Triple::Break => {
                lines.close_line(first);
                first = lines.points.len();
            }
        },
        |_| {},
    );
    let open = lines.close_line(first);
    data.finish(name, bytes, end, open, lines.starts.len())?;
    let TckData {
        header, warnings, ..
    } = data;
    lines.warnings = warnings;
    let mut loaded = lines.finish(name)?;
    loaded.header = Some(Header::Tck(header));
    Ok(loaded)
}

/// One triple of a `.tck`'s data: a point, or the NaN triple that ends a streamline.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Triple {
    Point(f32, f32, f32),
    Break,
}

/// Triples between two calls of [`TckData::walk`]'s `done`.
pub(crate) const WALK_PIECE: usize = 1 << 20;

/// A `.tck` header read: where the data start, how they are stored, and what the header said.
pub(crate) struct TckData {
    /// Byte where the triples start.
    pub(crate) offset: usize,
    endian: Endian,
    wide: bool,
    pub(crate) header: TckHeader,
    /// The header's warnings, then [`TckData::finish`]'s.
    pub(crate) warnings: Vec<String>,
}

impl TckData {
    /// Bytes per triple.
    pub(crate) fn triple(&self) -> usize {
        if self.wide {
            24
        } else {
            12
        }
    }

    /// Calls `on` for each triple of the data up to the end-of-file marker (an infinite
    /// triple), and `done(bytes)` after each [`WALK_PIECE`] triples and at the end, with the
    /// file offset reached. Returns the byte after the marker, or `None` when the data end
    /// without one.
    pub(crate) fn walk(
        &self,
        bytes: &[u8],
        mut on: impl FnMut(Triple),
        mut done: impl FnMut(usize),
    ) -> Option<usize> {
        let triple = self.triple();
        let data = &bytes[self.offset..];
        let whole = data.len() / triple * triple;
        let endian = self.endian;
        let mut at = self.offset;
        // One loop per width keeps the inner loop free of the width test.
        macro_rules! scan {
            ($read:expr) => {
                for piece in data[..whole].chunks(WALK_PIECE * triple) {
                    for (k, t) in piece.chunks_exact(triple).enumerate() {
                        #[allow(clippy::redundant_closure_call)]
                        let (x, y, z) = $read(t);
                        if x.is_nan() {
                            on(Triple::Break);
                        } else if x.is_infinite() {
                            let end = at + (k + 1) * triple;
                            done(end);
                            return Some(end);
                        } else {
                            on(Triple::Point(x, y, z));
                        }
                    }
                    at += piece.len();
                    done(at);
                }
            };
        }
        if self.wide {
            scan!(|t: &[u8]| {
                let f = |at| f64::from_bits(endian.u64(arr(t, at))) as f32;
                (f(0), f(8), f(16))
            });
        } else {
            scan!(|t: &[u8]| (
                endian.f32(arr(t, 0)),
                endian.f32(arr(t, 4)),
                endian.f32(arr(t, 8))
            ));
        }
        done(at);
        None
    }

    /// After a [`TckData::walk`] that returned `end`, with the last streamline left `open`
    /// (not closed by a NaN triple) and `lines` streamlines with points: the warnings about
    /// the end of the data and the count, or the `Truncated` error of a partial last triple.
    pub(crate) fn finish(
        &mut self,
        name: &str,
        bytes: &[u8],
        end: Option<usize>,
        open: bool,
        lines: usize,
    ) -> Result<(), FormatError> {
        let triple = self.triple();
        let tail = (bytes.len() - self.offset) % triple;
        let warnings = &mut self.warnings;
        match end {
            Some(e) if e < bytes.len() => warnings.push(format!(
                "{name}: byte {e}: {} bytes after the end-of-file marker are ignored",
                bytes.len() - e
            )),
            Some(_) => {}
            None if tail != 0 => {
                let at = bytes.len() - tail;
                let kind = ErrorKind::Truncated {
                    expected: (at + triple) as u64,
                    found: bytes.len() as u64,
                };
                return Err(FormatError::new(name, Location::Offset(at as u64), kind));
            }
            None => warnings.push(format!(
                "{name}: byte {}: the data end without the end-of-file marker (an infinite \
                 triple)",
                bytes.len()
            )),
        }
        if open {
            warnings.push(format!(
                "{name}: the last streamline is not closed by a NaN triple; it is kept"
            ));
        }
        if let Some(c) = &self.header.count {
            if c.parse::<usize>().ok() != Some(lines) {
                warnings.push(format!(
                    "{name}: the header says `count: {c}` but the file holds {lines} streamlines"
                ));
            }
        }
        Ok(())
    }

    /// Reads the header of the `.tck` file `bytes`: the magic line, the `key: value` lines up
    /// to `END`, the datatype and the data offset.
    pub(crate) fn read(name: &str, bytes: &[u8]) -> Result<TckData, FormatError> {
        let line_err = |line: usize, msg: String| {
            FormatError::new(name, Location::Line(line), ErrorKind::BadHeader(msg))
        };
        let mut warnings = Vec::new();
        let mut rest = bytes;
        let first = next_line(&mut rest).unwrap_or_default();
        if first.trim_ascii_end() != MAGIC {
            let e = ErrorKind::BadMagic {
                format: "MRtrix .tck (first line `mrtrix tracks`)",
            };
            return Err(FormatError::new(name, Location::Line(1), e));
        }
        let mut datatype: Option<String> = None;
        let mut file: Option<(usize, String)> = None;
        let mut count: Option<String> = None;
        let mut line_no = 1;
        let mut last_key: Option<String> = None;
        let mut fields: Vec<(String, String)> = Vec::new();
        let header_end = loop {
            line_no += 1;
            let Some(line) = next_line(&mut rest) else {
                return Err(line_err(line_no - 1, "the header has no `END` line".into()));
            };
            if line.trim_ascii() == b"END" {
                break bytes.len() - rest.len();
            }
            if line.trim_ascii().is_empty() {
                continue;
            }
            // As nibabel does: a line without a colon continues the previous key's value.
            let (key, value) = match memchr::memchr(b':', line) {
                Some(colon) => {
                    let key = String::from_utf8_lossy(line[..colon].trim_ascii()).into_owned();
                    (
                        key,
                        String::from_utf8_lossy(line[colon + 1..].trim_ascii()).into_owned(),
                    )
                }
                None => match &last_key {
                    Some(k) => (
                        k.clone(),
                        String::from_utf8_lossy(line.trim_ascii()).into_owned(),
                    ),
                    None => {
                        let t = crate::error::show_token(line);
                        return Err(line_err(
                            line_no,
                            format!("expected `key: value`, found `{t}`"),
                        ));
                    }
                },
            };
            let continued =
                last_key.as_deref() == Some(key.as_str()) && memchr::memchr(b':', line).is_none();
            last_key = Some(key.clone());
            let value = if continued {
                let before = match key.as_str() {
                    "datatype" => datatype.take(),
                    "file" => file.take().map(|f| f.1),
                    "count" => count.take(),
                    _ => None,
                };
                before.map_or(value.clone(), |b| format!("{b}\n{value}"))
            } else {
                value
            };
            match key.as_str() {
                "datatype" => datatype = Some(value),
                "file" => file = Some((line_no, value)),
                "count" => count = Some(value),
                _ if continued => match fields.last_mut() {
                    Some((_, v)) => {
                        v.push('\n');
                        v.push_str(&value);
                    }
                    None => fields.push((key, value)),
                },
                _ => fields.push((key, value)),
            }
        };
        let (endian, wide) = match datatype.as_deref() {
            None => {
                warnings.push(format!(
                    "{name}: the header has no `datatype`; assuming Float32LE"
                ));
                (Endian::Little, false)
            }
            Some("Float32LE") => (Endian::Little, false),
            Some("Float32BE") => (Endian::Big, false),
            Some("Float64LE") => (Endian::Little, true),
            Some("Float64BE") => (Endian::Big, true),
            Some(other) => {
                let msg = format!(
                    "datatype `{other}` is not one of Float32LE, Float32BE, Float64LE, Float64BE"
                );
                return Err(FormatError::new(
                    name,
                    Location::None,
                    ErrorKind::BadHeader(msg),
                ));
            }
        };
        let offset = match file {
            None => {
                warnings.push(format!(
                    "{name}: the header has no `file: . OFFSET`; data assumed to follow `END`"
                ));
                header_end
            }
            Some((line, value)) => {
                let mut parts = value.split_ascii_whitespace();
                let (dot, off) = (parts.next(), parts.next().map(str::parse::<u64>));
                match (dot, off) {
                    (Some("."), Some(Ok(o)))
                        if o >= header_end as u64 && o <= bytes.len() as u64 =>
                    {
                        o as usize
                    }
                    (Some("."), Some(Ok(o))) => {
                        let msg = format!(
                            "data offset {o} is outside the data (the header ends at byte \
                             {header_end}, the file at byte {})",
                            bytes.len()
                        );
                        return Err(line_err(line, msg));
                    }
                    (Some("."), _) => {
                        return Err(line_err(
                            line,
                            format!("bad data offset in `file: {value}`"),
                        ))
                    }
                    _ => {
                        let msg =
                            format!("`file: {value}`: data in another file are not supported");
                        return Err(line_err(line, msg));
                    }
                }
            }
        };
        Ok(TckData {
            offset,
            endian,
            wide,
            header: TckHeader {
                fields,
                datatype: datatype.unwrap_or_else(|| "Float32LE".into()),
                count,
            },
            warnings,
        })
    }
}

/// Splits the next line (without `\n` or `\r\n`) off the front of `rest`.
fn next_line<'a>(rest: &mut &'a [u8]) -> Option<&'a [u8]> {
    if rest.is_empty() {
        return None;
    }
    let end = memchr::memchr(b'\n', rest).unwrap_or(rest.len());
    let line = &rest[..end];
    *rest = &rest[(end + 1).min(rest.len())..];
    Some(line.strip_suffix(b"\r").unwrap_or(line))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(header: &str, data: &[[f32; 3]]) -> Vec<u8> {
        let mut f = header.as_bytes().to_vec();
        for t in data {
            for v in t {
                f.extend_from_slice(&v.to_le_bytes());
            }
        }
        f
    }

    const NAN: [f32; 3] = [f32::NAN; 3];
    const INF: [f32; 3] = [f32::INFINITY; 3];

    #[test]
    fn delimiters_not_count() {
        let h = "mrtrix tracks\ncount: 999\ndatatype: Float32LE\nfile: . 60\nEND\n";
        assert_eq!(h.len(), 60);
        let f = file(
            h,
            &[
                [1.0, 2.0, 3.0],
                [4.0, 5.0, 6.0],
                NAN,
                NAN,
                [7.0, 8.0, 9.0],
                NAN,
                INF,
            ],
        );
        let l = parse_tck("a.tck", &f).unwrap();
        assert_eq!(l.lines, [0, 2]);
        assert_eq!(l.tubes.points()[2].center.to_array(), [7.0, 8.0, 9.0]);
        assert!(
            l.warnings.iter().any(|w| w.contains("count: 999")),
            "{:?}",
            l.warnings
        );
    }

    #[test]
    fn header_errors() {
        let e = |s: &str| parse_tck("b.tck", s.as_bytes()).unwrap_err().to_string();
        assert_eq!(
            e("count: 0\n"),
            "b.tck:1: bad magic bytes: this is not a MRtrix .tck (first line `mrtrix tracks`) file"
        );
        assert!(e("mrtrix tracks\ncount: 0\n").ends_with("the header has no `END` line"));
        assert!(e("mrtrix tracks\nfile: . 999\nEND\n").contains("data offset 999 is outside"));
        assert!(e("mrtrix tracks\nfile: . 5\nEND\n").contains("data offset 5 is outside"));
        assert!(e("mrtrix tracks\nfile: x.dat 30\nEND\n").contains("another file"));
        assert!(e("mrtrix tracks\ndatatype: Int8\nfile: . 43\nEND\n").contains("`Int8`"));
        let big = "mrtrix tracks\ncount: 1000000000000\ndatatype: Float32LE\nfile: . 70\nEND\n";
        let mut f = file(big, &[[1.0, 2.0, 3.0]]);
        f.push(0);
        let err = parse_tck("c.tck", &f).unwrap_err();
        assert!(matches!(err.kind, ErrorKind::Truncated { .. }), "{err}");
    }
}
