//! GIfTI surfaces (`.gii`): the XML `DataArray`s with intent `NIFTI_INTENT_POINTSET` (vertices,
//! `Dim0 × 3`, float32 or float64) and `NIFTI_INTENT_TRIANGLE` (faces, `Dim0 × 3`, int32,
//! uint32 or uint8), in the encodings `ASCII`, `Base64Binary` and `GZipBase64Binary` (zlib
//! streams, as nibabel and the GIfTI library write them), also under their old names
//! `GIFTI_ENCODING_B64BIN` and `GIFTI_ENCODING_B64GZ`; either byte order; row- or column-major.
//! `ExternalFileBinary` is refused. Other arrays (shape, label, time series) are ignored with a
//! warning. The `CoordinateSystemTransformMatrix` is not applied: the coordinates are used as
//! stored, as nibabel's `agg_data` gives them.
//!
//! The XML is scanned, not fully parsed: a `DataArray`'s attributes and the text of its `Data`
//! element are all that is needed. Sizes: an array's `Dim0 × Dim1` values are checked against
//! the length of its text (a number takes at least 2 characters, 4 base64 characters hold 3
//! bytes, and zlib expands at most 1032-fold) before anything is allocated.

use std::io::Read;

use gtubes_math::Vec3;

use crate::bytes::Endian;
use crate::mesh::{line_of, Builder, MeshData};
use crate::number::{parse_f32, parse_i64};
use crate::{ErrorKind, FormatError, Location};

/// Parses a GIfTI surface held in memory.
pub fn parse_gifti(name: &str, bytes: &[u8]) -> Result<MeshData, FormatError> {
    let err = |at: usize, msg: String| {
        FormatError::new(
            name,
            Location::Line(line_of(bytes, at)),
            ErrorKind::Syntax(msg),
        )
    };
    if memchr::memmem::find(bytes, b"<GIFTI").is_none() {
        return Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::BadMagic {
                format: "GIfTI (a <GIFTI> XML element)",
            },
        ));
    }
    let mut b = Builder::default();
    let mut have_points = false;
    let mut have_faces = false;
    let mut pos = 0;
    while let Some(off) = memchr::memmem::find(&bytes[pos..], b"<DataArray") {
        let at = pos + off;
        let tag_end = memchr::memchr(b'>', &bytes[at..])
            .map(|e| at + e)
            .ok_or_else(|| err(at, "the DataArray tag is not closed".into()))?;
        let attrs = &bytes[at + b"<DataArray".len()..tag_end];
        let get = |k: &str| attribute(attrs, k);
        let close = memchr::memmem::find(&bytes[tag_end..], b"</DataArray>")
            .map(|e| tag_end + e)
            .ok_or_else(|| err(at, "this DataArray has no </DataArray>".into()))?;
        pos = close;
        let inner = &bytes[tag_end + 1..close];
        let intent = get("Intent").unwrap_or_default();
        let is_points = intent == "NIFTI_INTENT_POINTSET";
        let is_faces = intent == "NIFTI_INTENT_TRIANGLE";
        if !is_points && !is_faces {
            b.mesh.warnings.push(format!(
                "{name}:{}: a DataArray of intent {intent:?} is ignored",
                line_of(bytes, at)
            ));
            continue;
        }
        if (is_points && have_points) || (is_faces && have_faces) {
            return Err(err(at, format!("a second DataArray of intent {intent}")));
        }
        let dim = |k: &str| -> Result<usize, FormatError> {
            let v = get(k).ok_or_else(|| err(at, format!("{intent}: attribute {k} is missing")))?;
            v.trim()
                .parse::<usize>()
                .map_err(|_| err(at, format!("{intent}: {k}=\"{v}\" is not a count")))
        };
        let rows = dim("Dim0")?;
        let cols = dim("Dim1")?;
        if cols != 3 {
            return Err(err(at, format!("{intent}: Dim1 is {cols}, expected 3")));
        }
        let dtype = get("DataType").unwrap_or_default();
        let size = match (is_points, dtype.as_str()) {
            (true, "NIFTI_TYPE_FLOAT32") => 4,
            (true, "NIFTI_TYPE_FLOAT64") => 8,
            (false, "NIFTI_TYPE_INT32" | "NIFTI_TYPE_UINT32") => 4,
            (false, "NIFTI_TYPE_UINT8") => 1,
            _ => return Err(err(at, format!("{intent}: unsupported DataType {dtype:?}"))),
        };
        let count = rows
            .checked_mul(3)
            .ok_or_else(|| err(at, format!("{intent}: Dim0 {rows} is too large")))?;
        let column_major = match get("ArrayIndexingOrder").as_deref() {
            None | Some("RowMajorOrder") => false,
            Some("ColumnMajorOrder") => true,
            Some(o) => {
                return Err(err(
                    at,
                    format!("{intent}: unknown ArrayIndexingOrder {o:?}"),
                ))
            }
        };
        let endian = match get("Endian").as_deref() {
            None | Some("LittleEndian" | "GIFTI_ENDIAN_LITTLE") => Endian::Little,
            Some("BigEndian" | "GIFTI_ENDIAN_BIG") => Endian::Big,
            Some(e) => return Err(err(at, format!("{intent}: unknown Endian {e:?}"))),
        };
        let (data_at, text) = data_text(inner)
            .map(|(o, t)| (tag_end + 1 + o, t))
            .ok_or_else(|| err(at, format!("{intent}: the DataArray has no <Data> element")))?;
        let encoding = get("Encoding").unwrap_or_default();
        let values: Vec<f64> = match encoding.as_str() {
            "ASCII" => {
                if (count as u64).saturating_mul(2) > text.len() as u64 + 1 {
                    return Err(err(
                        data_at,
                        format!(
                            "{intent}: {count} values cannot fit in {} characters of data",
                            text.len()
                        ),
                    ));
                }
                let mut out = Vec::with_capacity(count);
                for tok in text
                    .split(|c| c.is_ascii_whitespace())
                    .filter(|t| !t.is_empty())
                {
                    let v = if is_points {
                        parse_f32(tok).map(f64::from)
                    } else {
                        parse_i64(tok).map(|v| v as f64)
                    };
                    let v = v.ok_or_else(|| {
                        let s = crate::error::show_token(tok);
                        err(data_at, format!("{intent}: expected a number, found `{s}`"))
                    })?;
                    out.push(v);
                }
                out
            }
            "Base64Binary"
            | "GIFTI_ENCODING_B64BIN"
            | "GZipBase64Binary"
            | "GIFTI_ENCODING_B64GZ" => {
                let gz = encoding.contains("GZ");
                let need = (count as u64).saturating_mul(size as u64);
                let room = text.len() as u64 / 4 * 3 + 3;
                let limit = if gz { room.saturating_mul(1032) } else { room };
                if need > limit {
                    return Err(err(data_at, format!("{intent}: {need} bytes of data cannot come from {} characters of base64", text.len())));
                }
                let raw = base64(text).map_err(|k| {
                    err(
                        data_at,
                        format!("{intent}: invalid base64 at character {k}"),
                    )
                })?;
                let raw = if gz {
                    let mut out = Vec::new();
                    flate2::read::ZlibDecoder::new(raw.as_slice())
                        .take(need + 1)
                        .read_to_end(&mut out)
                        .map_err(|e| {
                            err(
                                data_at,
                                format!("{intent}: the zlib stream is damaged: {e}"),
                            )
                        })?;
                    out
                } else {
                    raw
                };
                if raw.len() as u64 != need {
                    return Err(err(
                        data_at,
                        format!(
                            "{intent}: the data hold {} bytes, Dim0 × Dim1 needs {need}",
                            raw.len()
                        ),
                    ));
                }
                raw.chunks_exact(size)
                    .map(|c| match (is_points, size) {
                        (true, 4) => f64::from(endian.f32(c.try_into().unwrap())),
                        (true, _) => f64::from_bits(endian.u64(c.try_into().unwrap())),
                        (false, 4) if dtype == "NIFTI_TYPE_INT32" => {
                            f64::from(endian.i32(c.try_into().unwrap()))
                        }
                        (false, 4) => f64::from(endian.u32(c.try_into().unwrap())),
                        _ => f64::from(c[0]),
                    })
                    .collect()
            }
            "ExternalFileBinary" => {
                return Err(err(
                    at,
                    format!("{intent}: external data files are not read"),
                ))
            }
            e => return Err(err(at, format!("{intent}: unknown Encoding {e:?}"))),
        };
        if values.len() != count {
            return Err(err(
                data_at,
                format!(
                    "{intent}: {} values for Dim0 × Dim1 = {count}",
                    values.len()
                ),
            ));
        }
        let at3 = |r: usize, c: usize| {
            if column_major {
                values[c * rows + r]
            } else {
                values[3 * r + c]
            }
        };
        if is_points {
            have_points = true;
            b.mesh.positions = (0..rows)
                .map(|r| Vec3::new(at3(r, 0) as f32, at3(r, 1) as f32, at3(r, 2) as f32))
                .collect();
        } else {
            have_faces = true;
            for r in 0..rows {
                let t = [0, 1, 2].map(|c| at3(r, c));
                if t.iter().any(|&i| i < 0.0 || i > u32::MAX as f64) {
                    return Err(err(
                        data_at,
                        format!("{intent}: triangle {r} has a negative index"),
                    ));
                }
                b.polygon(&t.map(|i| i as u32));
            }
        }
    }
    if !have_points || !have_faces {
        return Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::BadHeader(
                "a surface needs a NIFTI_INTENT_POINTSET and a NIFTI_INTENT_TRIANGLE DataArray"
                    .into(),
            ),
        ));
    }
    b.finish(name)
}

/// The value of attribute `key` in a tag's attribute text.
fn attribute(attrs: &[u8], key: &str) -> Option<String> {
    let mut i = 0;
    while let Some(off) = memchr::memmem::find(&attrs[i..], key.as_bytes()) {
        let s = i + off;
        let before_ok = s == 0 || attrs[s - 1].is_ascii_whitespace();
        let mut j = s + key.len();
        while j < attrs.len() && attrs[j].is_ascii_whitespace() {
            j += 1;
        }
        if before_ok && j < attrs.len() && attrs[j] == b'=' {
            j += 1;
            while j < attrs.len() && attrs[j].is_ascii_whitespace() {
                j += 1;
            }
            let q = *attrs.get(j)?;
            if q != b'"' && q != b'\'' {
                return None;
            }
            let end = memchr::memchr(q, &attrs[j + 1..])? + j + 1;
            return Some(String::from_utf8_lossy(&attrs[j + 1..end]).into_owned());
        }
        i = s + key.len();
    }
    None
}

/// The text of the `<Data>` element (CDATA markers removed) and its offset in `inner`.
fn data_text(inner: &[u8]) -> Option<(usize, &[u8])> {
    let mut from = 0;
    let s = loop {
        let s = memchr::memmem::find(&inner[from..], b"<Data")? + from;
        match inner.get(s + 5) {
            Some(b'>' | b'/') => break s,
            Some(c) if c.is_ascii_whitespace() => break s,
            _ => from = s + 5,
        }
    };
    let open_end = memchr::memchr(b'>', &inner[s..])? + s;
    if inner[open_end - 1] == b'/' {
        return Some((open_end, &[]));
    }
    let e = memchr::memmem::find(&inner[open_end..], b"</Data>")? + open_end;
    let mut t = inner[open_end + 1..e].trim_ascii();
    if let Some(r) = t.strip_prefix(b"<![CDATA[") {
        t = r.strip_suffix(b"]]>").unwrap_or(r).trim_ascii();
    }
    Some((open_end + 1, t))
}

/// Standard base64 (RFC 4648 §4), whitespace ignored, padding optional. On a bad character,
/// its index.
fn base64(text: &[u8]) -> Result<Vec<u8>, usize> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 3);
    let mut acc = 0u32;
    let mut bits = 0;
    let mut pad = false;
    for (k, &c) in text.iter().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            b'=' => {
                pad = true;
                continue;
            }
            c if c.is_ascii_whitespace() => continue,
            _ => return Err(k),
        };
        if pad {
            return Err(k);
        }
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_decodes_rfc4648_vectors() {
        for (e, d) in [
            ("", ""),
            ("Zg==", "f"),
            ("Zm8=", "fo"),
            ("Zm9v", "foo"),
            ("Zm9vYg==", "foob"),
            ("Zm9vYmE=", "fooba"),
            ("Zm9v\nYmFy", "foobar"),
        ] {
            assert_eq!(base64(e.as_bytes()).unwrap(), d.as_bytes(), "{e}");
        }
        assert_eq!(base64(b"Zm9v!"), Err(4));
    }
}
