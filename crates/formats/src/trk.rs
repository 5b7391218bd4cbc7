//! TrackVis `.trk` streamlines (format of trackvis.org, versions 1 and 2), read as nibabel
//! reads them.
//!
//! Layout: a 1000-byte header, then per streamline an `i32` point count `n`, `n` records of
//! `3 + n_scalars` `f32` (x, y, z, then the per-point scalars) and `n_properties` `f32`.
//! Header fields used (byte offsets): `id_string` "TRACK" (0), `dim` i16×3 (6), `voxel_size`
//! f32×3 (12), `n_scalars` i16 (36), `scalar_name` 10×20 bytes (38), `n_properties` i16 (238),
//! `property_name` 10×20 (240), `vox_to_ras` f32 4×4 row-major (440), `voxel_order` 4 bytes
//! (948), `n_count` i32 (988), `version` i32 (992), `hdr_size` i32 (996).
//!
//! What real files do and what this reader does:
//! - Byte order is not flagged: `hdr_size` reads 1000 in the file's order, so try little-endian,
//!   then big-endian (`*_big_endian.trk`); neither is an error.
//! - Points are in voxmm space; they become RAS+ mm through nibabel's affine (see `orient.rs`).
//!   `vox_to_ras[3][3] == 0` means "not recorded" (always so for version 1): nibabel then uses
//!   the identity, i.e. just the voxel-size scaling and half-voxel shift, and so does this
//!   reader, with a warning. An empty `voxel_order` means LPS (TrackVis' default), as in nibabel.
//! - A name `colors\0 3` in `scalar_name`/`property_name` stands for 3 values called `colors`
//!   (nibabel's `encode_value_in_name`); values not covered by names are called `scalars` /
//!   `properties`. Scalars become per-point attributes, properties per-line ones.
//! - `n_count == 0` means unknown: read to the end of the file. Otherwise read `n_count`
//!   streamlines and warn about bytes after them; a file that ends cleanly before `n_count` is
//!   read (as nibabel does) with a warning; a record cut short is a `Truncated` error at its
//!   byte offset.
//!
//! Memory: nothing is allocated from a header number. The point buffer is reserved from the
//! file length, and each count is checked against the bytes left before it is used.

use crate::bytes::{arr, Endian};
use crate::lines::{keep_rows, point, Lines};
use crate::orient;
use crate::{Attribute, ErrorKind, FormatError, Header, Loaded, Location, Per, TrkHeader};
use gtubes_math::Sphere;

pub(crate) const HEADER: usize = 1000;

/// A named group of consecutive scalar (or property) columns.
pub(crate) struct Columns {
    pub(crate) name: String,
    pub(crate) start: usize,
    pub(crate) len: usize,
}

/// Parses a TrackVis `.trk` file held in memory. `name` is used only in errors and warnings.
pub fn parse_trk(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    let mut data = TrkData::read(name, bytes)?;
    let (n_scalars, n_props) = (data.n_scalars, data.n_props);
    let body = bytes.len() - HEADER;
    let mut lines = Lines::with_capacity(body / data.per_point());
    let mut scalar_vals: Vec<f32> = Vec::with_capacity(body / data.per_point() * n_scalars);
    let mut prop_vals: Vec<f32> = Vec::new();
    let mut kept: Vec<bool> = Vec::new();
    let walked = data.walk(
        name,
        bytes,
        |pts, prop| {
            let first = lines.points.len();
            for p in pts.chunks_exact(data.per_point()) {
                lines.points.push(data.point(p));
                for k in 0..n_scalars {
                    scalar_vals.push(data.value(p, 3 + k));
                }
            }
            kept.push(lines.close_line(first));
            for k in 0..n_props {
                prop_vals.push(data.value(prop, k));
            }
        },
        |_| {},
    )?;
    let count = walked.count;
    data.finish(name, bytes, walked);
    let points = lines.points.len();
    for c in &data.scalars {
        let mut values = Vec::with_capacity(points * c.len);
        for row in scalar_vals.chunks_exact(n_scalars) {
            values.extend_from_slice(&row[c.start..c.start + c.len]);
        }
        lines.attributes.push(Attribute {
            name: c.name.clone(),
            per: Per::Point,
            components: c.len,
            values,
        });
    }
    for c in &data.props {
        let mut values = Vec::with_capacity(count * c.len);
        for row in prop_vals.chunks_exact(n_props) {
            values.extend_from_slice(&row[c.start..c.start + c.len]);
        }
        lines.attributes.push(Attribute {
            name: c.name.clone(),
            per: Per::Line,
            components: c.len,
            values: keep_rows(&values, c.len, &kept),
        });
    }
    lines.warnings = data.warnings;
    let mut loaded = lines.finish(name)?;
    loaded.header = Some(Header::Trk(data.header));
    Ok(loaded)
}

/// A `.trk` header read: how the records are laid out and placed, and what the header said.
pub(crate) struct TrkData {
    e: Endian,
    /// voxmm -> RAS+ mm, rows of the affine in f32 (nibabel applies it in f32).
    a: [[f32; 4]; 3],
    pub(crate) n_scalars: usize,
    pub(crate) n_props: usize,
    /// The named groups of scalar (per-point) and property (per-line) columns.
    pub(crate) scalars: Vec<Columns>,
    pub(crate) props: Vec<Columns>,
    n_count: i32,
    pub(crate) header: TrkHeader,
    /// The header's warnings, then [`TrkData::finish`]'s.
    pub(crate) warnings: Vec<String>,
}

/// What a [`TrkData::walk`] read.
pub(crate) struct TrkWalked {
    /// Streamlines read.
    pub(crate) count: usize,
    /// Of them, without points.
    pub(crate) empty: usize,
    /// The byte after the last.
    at: usize,
}

impl TrkData {
    /// Bytes per point record.
    pub(crate) fn per_point(&self) -> usize {
        4 * (3 + self.n_scalars)
    }

    /// The point of record `p`, in RAS+ mm.
    #[inline]
    pub(crate) fn point(&self, p: &[u8]) -> Sphere {
        let (e, a) = (self.e, &self.a);
        let (x, y, z) = (e.f32(arr(p, 0)), e.f32(arr(p, 4)), e.f32(arr(p, 8)));
        point(
            x * a[0][0] + y * a[0][1] + z * a[0][2] + a[0][3],
            x * a[1][0] + y * a[1][1] + z * a[1][2] + a[1][3],
            x * a[2][0] + y * a[2][1] + z * a[2][2] + a[2][3],
        )
    }

    /// Value `k` of a record (a point's: 0..3 the position, then the scalars; a line's
    /// properties).
    #[inline]
    pub(crate) fn value(&self, rec: &[u8], k: usize) -> f32 {
        self.e.f32(arr(rec, 4 * k))
    }

    /// Calls `line(points, properties)` with the record bytes of each streamline, and
    /// `done(bytes)` after each with the file offset reached; stops at the first damaged
    /// record (its error).
    pub(crate) fn walk(
        &self,
        name: &str,
        bytes: &[u8],
        mut line: impl FnMut(&[u8], &[u8]),
        mut done: impl FnMut(usize),
    ) -> Result<TrkWalked, FormatError> {
        let err = |at: usize, kind| FormatError::new(name, Location::Offset(at as u64), kind);
        let n_count = self.n_count;
        let per_point = self.per_point();
        let per_line = 4 * self.n_props;
        let mut at = HEADER;
        let mut count = 0usize;
        let mut empty = 0usize;
        while n_count == 0 || count < n_count as usize {
            if at == bytes.len() {
                break;
            }
            let truncated = |need: usize| {
                let kind = ErrorKind::Truncated {
                    expected: need as u64,
                    found: bytes.len() as u64,
                };
                err(at, kind)
            };
            if bytes.len() - at < 4 {
                return Err(truncated(at + 4));
            }
            let n = self.e.i32(arr(bytes, at));
            if n < 0 {
                return Err(err(
                    at,
                    ErrorKind::BadHeader(format!("streamline {count} has {n} points")),
                ));
            }
            // n < 2^31 and per_point <= 4 * 32770, so this cannot overflow u64.
            let need = n as u64 * per_point as u64 + per_line as u64 + 4;
            if need > (bytes.len() - at) as u64 {
                return Err(truncated((at as u64).saturating_add(need) as usize));
            }
            let rec = &bytes[at + 4..at + need as usize];
            let (pts, prop) = rec.split_at(n as usize * per_point);
            empty += usize::from(n == 0);
            line(pts, prop);
            at += need as usize;
            count += 1;
            done(at);
        }
        Ok(TrkWalked { count, empty, at })
    }

    /// The warnings about the end of the data after a [`TrkData::walk`].
    pub(crate) fn finish(&mut self, name: &str, bytes: &[u8], w: TrkWalked) {
        let (n_count, at) = (self.n_count, w.at);
        if at == bytes.len() && n_count != 0 && w.count < n_count as usize {
            self.warnings.push(format!(
                "{name}: byte {at}: the header promises {n_count} streamlines, the file holds {}",
                w.count
            ));
        }
        if at < bytes.len() {
            self.warnings.push(format!(
                "{name}: byte {at}: {} bytes after the {n_count} streamlines of the header are \
                 ignored",
                bytes.len() - at
            ));
        }
        if w.empty > 0 {
            self.warnings.push(format!(
                "{name}: {} streamlines without points are skipped",
                w.empty
            ));
        }
    }

    /// Reads the header of the `.trk` file `bytes` (module docs).
    pub(crate) fn read(name: &str, bytes: &[u8]) -> Result<TrkData, FormatError> {
        let err = |at: usize, kind| FormatError::new(name, Location::Offset(at as u64), kind);
        let bad = |at: usize, msg: String| err(at, ErrorKind::BadHeader(msg));
        if !bytes.starts_with(b"TRACK") {
            return Err(err(
                0,
                ErrorKind::BadMagic {
                    format: "TrackVis .trk",
                },
            ));
        }
        if bytes.len() < HEADER {
            let kind = ErrorKind::Truncated {
                expected: HEADER as u64,
                found: bytes.len() as u64,
            };
            return Err(err(bytes.len(), kind));
        }
        let hdr_size = arr::<4>(bytes, 996);
        let e = if Endian::Little.i32(hdr_size) == 1000 {
            Endian::Little
        } else if Endian::Big.i32(hdr_size) == 1000 {
            Endian::Big
        } else {
            let v = Endian::Little.i32(hdr_size);
            return Err(bad(
                996,
                format!("hdr_size is {v} in either byte order, not 1000"),
            ));
        };
        let mut warnings = Vec::new();
        let f32_at = |at: usize| e.f32(arr(bytes, at));
        let i16_at = |at: usize| e.i16(arr(bytes, at));
        let version = e.i32(arr(bytes, 992));
        match version {
            1 | 2 => {}
            3 => warnings.push(format!("{name}: byte 992: version 3 is read as version 2")),
            v => {
                return Err(bad(
                    992,
                    format!("version {v}: only versions 1 and 2 exist"),
                ))
            }
        }
        let dims = [i16_at(6), i16_at(8), i16_at(10)].map(|d| d as f64);
        let voxel = [f32_at(12), f32_at(16), f32_at(20)];
        if voxel.iter().any(|v| !v.is_finite() || *v == 0.0) {
            return Err(bad(
                12,
                format!("voxel_size {voxel:?} must be finite and non-zero"),
            ));
        }
        let n_scalars = i16_at(36);
        let n_props = i16_at(238);
        if n_scalars < 0 || n_props < 0 {
            let msg = format!("negative n_scalars ({n_scalars}) or n_properties ({n_props})");
            return Err(bad(36, msg));
        }
        let (n_scalars, n_props) = (n_scalars as usize, n_props as usize);
        let scalars = columns(&bytes[38..238], n_scalars, "scalars").map_err(|m| bad(38, m))?;
        let props = columns(&bytes[240..440], n_props, "properties").map_err(|m| bad(240, m))?;

        // The voxmm -> RAS+ mm affine, as nibabel's get_affine_trackvis_to_rasmm builds it.
        let mut vox_to_ras = [[0.0f64; 4]; 4];
        if version != 1 {
            for (r, row) in vox_to_ras.iter_mut().enumerate() {
                for (c, v) in row.iter_mut().enumerate() {
                    *v = f32_at(440 + 16 * r + 4 * c) as f64;
                }
            }
        }
        let vox_to_ras_recorded = vox_to_ras[3][3] != 0.0;
        if !vox_to_ras_recorded {
            warnings.push(format!(
                "{name}: byte 440: vox_to_ras is not recorded; assuming the identity (as nibabel does)"
            ));
            vox_to_ras = [[0.0; 4]; 4];
            for (i, row) in vox_to_ras.iter_mut().enumerate() {
                row[i] = 1.0;
            }
        }
        let affine_ornt = orient::of_affine(&vox_to_ras).ok_or_else(|| {
            bad(
                440,
                "vox_to_ras is singular: its axis directions are unknown".into(),
            )
        })?;
        let order_raw = &bytes[948..952];
        let order = &order_raw[..order_raw.iter().position(|&b| b == 0).unwrap_or(4)];
        let header_ornt = if order.is_empty() {
            warnings.push(format!(
                "{name}: byte 948: voxel_order is empty; assuming LPS"
            ));
            orient::from_codes(b"LPS")
        } else {
            orient::from_codes(order)
        }
        .ok_or_else(|| {
            let shown = String::from_utf8_lossy(order);
            bad(
                948,
                format!("voxel_order {shown:?} is not three distinct axis codes like LPS"),
            )
        })?;
        let full = voxmm_to_rasmm(dims, voxel, &vox_to_ras, &header_ornt, &affine_ornt);
        let order_used = if order.is_empty() {
            "LPS".to_string()
        } else {
            String::from_utf8_lossy(order).to_ascii_uppercase()
        };
        let header = TrkHeader {
            dims: [i16_at(6), i16_at(8), i16_at(10)],
            voxel_size: voxel,
            voxel_order: order_used,
            vox_to_ras: vox_to_ras.map(|row| row.map(|v| v as f32)),
            vox_to_ras_recorded,
            version,
            n_count: e.i32(arr(bytes, 988)),
            big_endian: e == Endian::Big,
        };
        // nibabel casts the affine to float32 and applies it in float32.
        let a: [[f32; 4]; 3] = [0, 1, 2].map(|r| full[r].map(|v| v as f32));

        let n_count = e.i32(arr(bytes, 988));
        if n_count < 0 {
            return Err(bad(988, format!("n_count {n_count} is negative")));
        }

        let n_count = e.i32(arr(bytes, 988));
        if n_count < 0 {
            return Err(bad(988, format!("n_count {n_count} is negative")));
        }
        Ok(TrkData {
            e,
            a,
            n_scalars,
            n_props,
            scalars,
            props,
            n_count,
            header,
            warnings,
        })
    }
}

/// nibabel's `get_affine_trackvis_to_rasmm`: the affine from TrackVis voxmm to RAS+ mm, for a
/// header with `dims` voxels of `voxel` mm in the order `header_ornt` and a `vox_to_ras`
/// whose axis directions are `affine_ornt`:
/// `vox_to_ras · reorient(header → affine) · (p / voxel_size − ½)`.
pub(crate) fn voxmm_to_rasmm(
    dims: [f64; 3],
    voxel: [f32; 3],
    vox_to_ras: &[[f64; 4]; 4],
    header_ornt: &orient::Ornt,
    affine_ornt: &orient::Ornt,
) -> [[f64; 4]; 4] {
    let mut pre = [[0.0f64; 4]; 4];
    for i in 0..3 {
        pre[i][i] = 1.0 / voxel[i] as f64;
        pre[i][3] = -0.5;
    }
    pre[3][3] = 1.0;
    let m = orient::reorient(header_ornt, affine_ornt, dims);
    orient::mul(vox_to_ras, &orient::mul(&m, &pre))
}

/// Splits `total` columns into named groups from ten 20-byte name fields, as nibabel's
/// `decode_value_from_name` does: `name`, or `name\0COUNT`; an all-zero field names nothing.
fn columns(names: &[u8], total: usize, rest: &str) -> Result<Vec<Columns>, String> {
    let mut out = Vec::new();
    let mut start = 0;
    if total == 0 {
        return Ok(out);
    }
    for field in names.chunks_exact(20) {
        let end = field.iter().rposition(|&b| b != 0).map_or(0, |p| p + 1);
        if end == 0 {
            continue;
        }
        let mut parts = field[..end].split(|&b| b == 0);
        let label = String::from_utf8_lossy(parts.next().unwrap_or_default()).into_owned();
        let len = match (parts.next(), parts.next()) {
            (None, _) => 1,
            (Some(v), None) => std::str::from_utf8(v)
                .ok()
                .and_then(|s| s.trim().parse::<usize>().ok())
                .ok_or_else(|| format!("name {label:?} has a bad value count"))?,
            (Some(_), Some(_)) => {
                return Err(format!(
                    "name {label:?}: unused bytes of a name must be zero"
                ))
            }
        };
        if len == 0 {
            continue;
        }
        if start + len > total {
            return Err(format!(
                "names cover more than the {total} {rest} the header declares"
            ));
        }
        out.push(Columns {
            name: label,
            start,
            len,
        });
        start += len;
    }
    if start < total {
        out.push(Columns {
            name: rest.to_string(),
            start,
            len: total - start,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(le: bool) -> Vec<u8> {
        let mut h = vec![0u8; HEADER];
        h[..6].copy_from_slice(b"TRACK\0");
        let put_f = |h: &mut Vec<u8>, at: usize, v: f32| {
            let b = if le { v.to_le_bytes() } else { v.to_be_bytes() };
            h[at..at + 4].copy_from_slice(&b);
        };
        let put_i = |h: &mut Vec<u8>, at: usize, v: i32| {
            let b = if le { v.to_le_bytes() } else { v.to_be_bytes() };
            h[at..at + 4].copy_from_slice(&b);
        };
        for k in 0..3 {
            put_f(&mut h, 12 + 4 * k, 1.0);
            put_f(&mut h, 440 + 20 * k, 1.0);
        }
        put_f(&mut h, 440 + 60, 1.0);
        h[948..951].copy_from_slice(b"RAS");
        put_i(&mut h, 992, 2);
        put_i(&mut h, 996, 1000);
        h
    }

    #[test]
    fn reads_both_byte_orders_and_shifts_half_a_voxel() {
        for le in [true, false] {
            let mut f = header(le);
            let word = |b: [u8; 4]| if le { b } else { [b[3], b[2], b[1], b[0]] };
            f.extend_from_slice(&word(2i32.to_le_bytes()));
            for v in [0.5f32, 1.5, 2.5, 1.5, 1.5, 2.5] {
                f.extend_from_slice(&word(v.to_le_bytes()));
            }
            let l = parse_trk("t.trk", &f).unwrap();
            let c: Vec<_> = l
                .tubes
                .points()
                .iter()
                .map(|p| p.center.to_array())
                .collect();
            assert_eq!(c, [[0.0, 1.0, 2.0], [1.0, 1.0, 2.0]]);
            assert_eq!(l.lines, [0]);
        }
    }

    #[test]
    fn names_with_counts() {
        let mut names = [0u8; 200];
        names[..8].copy_from_slice(b"colors\x003");
        names[20..22].copy_from_slice(b"fa");
        let c = columns(&names, 5, "scalars").unwrap();
        let got: Vec<_> = c
            .iter()
            .map(|c| (c.name.as_str(), c.start, c.len))
            .collect();
        assert_eq!(got, [("colors", 0, 3), ("fa", 3, 1), ("scalars", 4, 1)]);
        assert!(columns(&names, 3, "scalars").is_err());
    }

    #[test]
    fn truncated_record_names_its_offset() {
        let mut f = header(true);
        f.extend_from_slice(&5i32.to_le_bytes());
        f.extend_from_slice(&[0u8; 20]);
        let e = parse_trk("t.trk", &f).unwrap_err();
        assert_eq!(e.location, Location::Offset(1000));
        assert!(
            e.to_string()
                .starts_with("t.trk: byte 1000: file is truncated"),
            "{e}"
        );
        // A count of 2^31 - 1 points is refused before anything is allocated for it.
        let mut f = header(true);
        f.extend_from_slice(&i32::MAX.to_le_bytes());
        assert!(matches!(
            parse_trk("t.trk", &f).unwrap_err().kind,
            ErrorKind::Truncated { .. }
        ));
    }
}
