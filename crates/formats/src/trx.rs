//! TRX tractography files (tee-ar-ex TRX specification): a zip archive of raw little-endian
//! arrays plus a JSON header.
//!
//! Members read: `header.json` (`NB_VERTICES`, `NB_STREAMLINES`; `VOXEL_TO_RASMM` and
//! `DIMENSIONS` describe the reference volume and are not needed, since positions are already
//! RAS+ mm), `positions.3.<float16|float32|float64>` (`NB_VERTICES` × 3 values),
//! `offsets.<uint32|uint64>` (first vertex of each streamline: `NB_STREAMLINES` entries, or one
//! more ending in `NB_VERTICES`, as trx-python 0.6 writes), and the attribute arrays
//! `dpv/NAME[.K].<dtype>` (per vertex) and `dps/NAME[.K].<dtype>` (per streamline), `K`
//! components (1 when absent). Groups (`groups/`, `dpg/`) are skipped with a warning.
//!
//! Checks, so a hostile archive cannot make this reader allocate or loop without bound:
//! - every member's declared uncompressed size must be exactly what the header's counts
//!   imply (positions: `NB_VERTICES × 3 × size`), and at most 1032 × its compressed size (the
//!   limit of deflate), before a byte is read; reads are capped at the declared size, so a
//!   size that lies cannot inflate past it;
//! - `NB_VERTICES × 12 bytes` cannot exceed what the positions member declares, so the header
//!   alone cannot reserve memory;
//! - offsets must start at 0, never decrease and stay within `NB_VERTICES`.

use std::io::Read;

use crate::bytes::{Endian, Scalar};
use crate::lines::{keep_rows, point, Lines};
use crate::{Attribute, ErrorKind, FormatError, Header, Loaded, Location, Per, TrxHeader};

/// Deflate cannot expand by more than about 1032:1; stored members not at all.
const MAX_RATIO: u64 = 1032;

/// Parses a TRX archive held in memory. `name` is used only in errors and warnings.
pub fn parse_trx(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    let (mut t, mut zip) = TrxData::open(name, bytes)?;
    let raw = read_member(&mut zip, t.pi, Some(t.positions_bytes()), name)?;
    let mut xyz = Vec::new();
    t.pt.extend_f32(Endian::Little, &raw, &mut xyz);
    drop(raw);
    let offsets = t.offsets(&mut zip, name)?;

    // Streamlines. Offsets start at 0 and never decrease, so the streamlines tile the vertex
    // array in order: the points are the positions as they are, the roots the offsets of the
    // non-empty streamlines.
    let mut lines = Lines {
        points: xyz
            .chunks_exact(3)
            .map(|p| point(p[0], p[1], p[2]))
            .collect(),
        ..Lines::default()
    };
    drop(xyz);
    let kept = t.kept(&offsets, name, &mut lines.starts)?;

    // Attributes.
    for a in t.attributes(name) {
        let raw = read_member(&mut zip, a.member, Some(a.bytes()), name)?;
        let mut values = Vec::new();
        a.dtype.extend_f32(Endian::Little, &raw, &mut values);
        if a.per == Per::Line {
            values = keep_rows(&values, a.components, &kept);
        }
        lines.attributes.push(Attribute {
            name: a.name,
            per: a.per,
            components: a.components,
            values,
        });
    }
    lines.warnings = std::mem::take(&mut t.warnings);
    let mut loaded = lines.finish(name)?;
    loaded.header = Some(Header::Trx(t.header));
    Ok(loaded)
}

/// A TRX attribute member (`dpv/` or `dps/`) that is read.
pub(crate) struct TrxAttribute {
    /// Its index in the archive.
    pub(crate) member: usize,
    pub(crate) name: String,
    pub(crate) per: Per,
    pub(crate) components: usize,
    pub(crate) dtype: Scalar,
    /// Rows: vertices or streamlines.
    rows: u64,
}

impl TrxAttribute {
    /// The size its member must have (`None`: more than 2^64).
    pub(crate) fn bytes(&self) -> Option<u64> {
        self.rows
            .checked_mul(self.components as u64 * self.dtype.size() as u64)
    }
}

/// A TRX archive opened: its header read, its positions member found, the attribute members
/// listed (with the warnings about members that are skipped), nothing else read yet.
pub(crate) struct TrxData {
    pub(crate) nv: usize,
    ns: u64,
    /// The positions member and its type.
    pub(crate) pi: usize,
    pub(crate) pt: Scalar,
    members: Vec<(usize, String)>,
    /// The offsets member's name, once read.
    oname: String,
    /// The header as [`Loaded::header`] gives it (`arrays` filled by [`TrxData::attributes`]).
    pub(crate) header: TrxHeader,
    /// The warnings so far, then those of [`TrxData::kept`] and [`TrxData::attributes`].
    pub(crate) warnings: Vec<String>,
}

/// The zip archive of a TRX file held in memory.
pub(crate) type TrxZip<'a> = zip::ZipArchive<std::io::Cursor<&'a [u8]>>;

/// Opens `bytes` as a zip archive, as [`TrxData::open`] does.
pub(crate) fn trx_zip<'a>(name: &str, bytes: &'a [u8]) -> Result<TrxZip<'a>, FormatError> {
    zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| FormatError::new(name, Location::None, ErrorKind::Archive(e.to_string())))
}

impl TrxData {
    /// Opens the archive, reads `header.json` and checks the positions member's name.
    pub(crate) fn open<'a>(
        name: &str,
        bytes: &'a [u8],
    ) -> Result<(TrxData, TrxZip<'a>), FormatError> {
        let fail = |kind| FormatError::new(name, Location::None, kind);
        let bad = |msg: String| fail(ErrorKind::BadHeader(msg));
        let zip_err = |e: zip::result::ZipError| fail(ErrorKind::Archive(e.to_string()));
        let mut zip = trx_zip(name, bytes)?;
        let mut members = Vec::with_capacity(zip.len());
        for i in 0..zip.len() {
            let Some(n) = zip.name_for_index(i) else {
                continue;
            };
            members.push((i, n.map_err(zip_err)?.into_owned()));
        }
        let find = |pred: fn(&str) -> bool| -> Vec<(usize, String)> {
            members.iter().filter(|(_, n)| pred(n)).cloned().collect()
        };

        // Header.
        let (hi, _) = find(|n| n == "header.json")
            .into_iter()
            .next()
            .ok_or_else(|| bad("the archive has no header.json".into()))?;
        let header = read_member(&mut zip, hi, None, name)?;
        let json: serde_json::Value = serde_json::from_slice(&header)
            .map_err(|e| bad(format!("header.json is not valid JSON: {e}")))?;
        let count = |key: &str| {
            json.get(key)
                .and_then(serde_json::Value::as_u64)
                .ok_or_else(|| {
                    bad(format!(
                        "header.json: {key} is missing or not a whole number"
                    ))
                })
        };
        let nv = count("NB_VERTICES")?;
        let ns = count("NB_STREAMLINES")?;

        // Positions.
        let mut pos = find(|n| n.starts_with("positions.")).into_iter();
        let (pi, pname) = pos
            .next()
            .ok_or_else(|| bad("the archive has no positions".into()))?;
        if pos.next().is_some() {
            return Err(bad("the archive has more than one positions array".into()));
        }
        let (pk, pt) =
            parse_name(&pname["positions".len()..]).ok_or_else(|| bad(unknown(&pname)))?;
        if pk != 3 || !matches!(pt, Scalar::F16 | Scalar::F32 | Scalar::F64) {
            return Err(bad(format!(
                "{pname}: positions must be 3 float16/32/64 components"
            )));
        }
        let voxel_to_rasmm = json.get("VOXEL_TO_RASMM").and_then(|v| {
            let rows = v.as_array().filter(|r| r.len() == 4)?;
            let mut m = [[0.0f64; 4]; 4];
            for (r, row) in rows.iter().enumerate() {
                let row = row.as_array().filter(|c| c.len() == 4)?;
                for (c, x) in row.iter().enumerate() {
                    m[r][c] = x.as_f64().filter(|x| x.is_finite())?;
                }
            }
            Some(m)
        });
        let dimensions = json.get("DIMENSIONS").and_then(|v| {
            let d = v.as_array().filter(|d| d.len() == 3)?;
            Some([d[0].as_u64()?, d[1].as_u64()?, d[2].as_u64()?])
        });
        let header = TrxHeader {
            voxel_to_rasmm,
            dimensions,
            positions: dtype_name(pt).to_string(),
            offsets: String::new(),
            arrays: Vec::new(),
        };
        // `nv` vertices are at least 6 bytes each in a member whose size is checked against
        // the archive's before it is read, so `nv` fits in usize once that read succeeds.
        let t = TrxData {
            nv: nv as usize,
            ns,
            pi,
            pt,
            members,
            oname: String::new(),
            header,
            warnings: Vec::new(),
        };
        Ok((t, zip))
    }

    /// The size the positions member must have (`None`: more than 2^64).
    pub(crate) fn positions_bytes(&self) -> Option<u64> {
        (self.nv as u64).checked_mul(3 * self.pt.size() as u64)
    }

    /// Reads and checks the offsets (the first vertex of each streamline, without the sentinel).
    pub(crate) fn offsets(
        &mut self,
        zip: &mut TrxZip<'_>,
        name: &str,
    ) -> Result<Vec<i64>, FormatError> {
        let fail = |kind| FormatError::new(name, Location::None, kind);
        let bad = |msg: String| fail(ErrorKind::BadHeader(msg));
        let zip_err = |e: zip::result::ZipError| fail(ErrorKind::Archive(e.to_string()));
        let (nv, ns) = (self.nv, self.ns);
        let mut offs = self
            .members
            .iter()
            .filter(|(_, n)| n.starts_with("offsets."))
            .cloned();
        let (oi, oname) = offs
            .next()
            .ok_or_else(|| bad("the archive has no offsets".into()))?;
        let (ok_, ot) =
            parse_name(&oname["offsets".len()..]).ok_or_else(|| bad(unknown(&oname)))?;
        if ok_ != 1 || !ot.is_int() {
            return Err(bad(format!(
                "{oname}: offsets must be one integer component"
            )));
        }
        let osize = ot.size() as u64;
        let declared = zip.by_index_raw(oi).map_err(zip_err)?.size();
        let entries = if declared == ns.saturating_mul(osize) {
            ns
        } else {
            ns.saturating_add(1)
        };
        let raw = read_member(zip, oi, Some(entries.checked_mul(osize)), name)?;
        let mut offsets = Vec::new();
        ot.extend_i64(Endian::Little, &raw, &mut offsets)
            .ok_or_else(|| bad(format!("{oname}: an offset is beyond 2^63")))?;
        drop(raw);
        if entries > ns {
            if offsets.last() != Some(&(nv as i64)) {
                let last = offsets.last().copied().unwrap_or(0);
                return Err(bad(format!(
                    "{oname}: the sentinel offset is {last}, but NB_VERTICES is {nv}"
                )));
            }
            offsets.pop();
        }
        if let Some(&o) = offsets.first() {
            if o != 0 {
                return Err(bad(format!("{oname}: the first offset is {o}, not 0")));
            }
        }
        for (k, w) in offsets.windows(2).enumerate() {
            if w[1] < w[0] {
                return Err(bad(format!(
                    "{oname}: offset {} ({}) is below the one before it",
                    k + 1,
                    w[1]
                )));
            }
        }
        if let Some(&o) = offsets.last() {
            if o > nv as i64 {
                return Err(bad(format!(
                    "{oname}: offset {o} is past the {nv} vertices in the positions array"
                )));
            }
        }
        self.header.offsets = dtype_name(ot).to_string();
        self.oname = oname;
        Ok(offsets)
    }

    /// Which streamlines have points (pushing their first vertices to `starts`), with the
    /// warning about those without; an error when vertices have no offsets.
    pub(crate) fn kept(
        &mut self,
        offsets: &[i64],
        name: &str,
        starts: &mut Vec<u32>,
    ) -> Result<Vec<bool>, FormatError> {
        let nv = self.nv;
        let mut kept = Vec::with_capacity(offsets.len());
        for (k, &start) in offsets.iter().enumerate() {
            let end = offsets.get(k + 1).map_or(nv, |&e| e as usize);
            let keep = end > start as usize;
            if keep {
                starts.push(start as u32);
            }
            kept.push(keep);
        }
        let empty = kept.iter().filter(|k| !**k).count();
        if empty > 0 {
            self.warnings.push(format!(
                "{name}: {empty} streamlines without points are skipped"
            ));
        }
        if offsets.is_empty() && nv > 0 {
            let msg = format!("{}: no offsets for {nv} vertices", self.oname);
            return Err(FormatError::new(
                name,
                Location::None,
                ErrorKind::BadHeader(msg),
            ));
        }
        Ok(kept)
    }

    /// The attribute members read, in archive order (with the warnings about those skipped,
    /// and their types in the header's `arrays`).
    pub(crate) fn attributes(&mut self, name: &str) -> Vec<TrxAttribute> {
        let mut out = Vec::new();
        for (i, m) in &self.members {
            let (per, rest, rows) = if let Some(r) = m.strip_prefix("dpv/") {
                (Per::Point, r, self.nv as u64)
            } else if let Some(r) = m.strip_prefix("dps/") {
                (Per::Line, r, self.ns)
            } else {
                if m.starts_with("groups/") || m.starts_with("dpg/") {
                    self.warnings
                        .push(format!("{name}: {m}: groups are not read"));
                }
                continue;
            };
            let Some(dot) = rest.find('.') else {
                self.warnings
                    .push(format!("{name}: {m}: no data type in the name; skipped"));
                continue;
            };
            let Some((k, t)) = parse_name(&rest[dot..]) else {
                self.warnings
                    .push(format!("{name}: {m}: {}; skipped", unknown(m)));
                continue;
            };
            self.header
                .arrays
                .push((rest[..dot].to_string(), dtype_name(t).to_string()));
            out.push(TrxAttribute {
                member: *i,
                name: rest[..dot].to_string(),
                per,
                components: k,
                dtype: t,
                rows,
            });
        }
        out
    }
}

/// The TRX name of a data type (`bool` reads as `uint8`).
fn dtype_name(t: Scalar) -> &'static str {
    match t {
        Scalar::I8 => "int8",
        Scalar::U8 => "uint8",
        Scalar::I16 => "int16",
        Scalar::U16 => "uint16",
        Scalar::I32 => "int32",
        Scalar::U32 => "uint32",
        Scalar::I64 => "int64",
        Scalar::U64 => "uint64",
        Scalar::F16 => "float16",
        Scalar::F32 => "float32",
        Scalar::F64 => "float64",
    }
}

fn unknown(member: &str) -> String {
    format!("{member}: expected NAME[.COMPONENTS].TYPE with a TRX data type")
}

/// Parses `.K.dtype` or `.dtype` (the part of a member name after its base name).
fn parse_name(suffix: &str) -> Option<(usize, Scalar)> {
    let s = suffix.strip_prefix('.')?;
    let (k, t) = match s.split_once('.') {
        Some((k, t)) => (k.parse::<usize>().ok().filter(|&k| k >= 1)?, t),
        None => (1, s),
    };
    let t = match t {
        "int8" => Scalar::I8,
        "uint8" | "bool" => Scalar::U8,
        "int16" => Scalar::I16,
        "uint16" => Scalar::U16,
        "int32" => Scalar::I32,
        "uint32" => Scalar::U32,
        "int64" => Scalar::I64,
        "uint64" => Scalar::U64,
        "float16" => Scalar::F16,
        "float32" => Scalar::F32,
        "float64" => Scalar::F64,
        _ => return None,
    };
    Some((k, t))
}

/// Reads member `i` whole. `expect`: the exact size the header implies (`Some(None)` when that
/// size overflows); `None` for header.json, capped at 1 MiB.
pub(crate) fn read_member(
    zip: &mut TrxZip<'_>,
    i: usize,
    expect: Option<Option<u64>>,
    name: &str,
) -> Result<Vec<u8>, FormatError> {
    let mut out = Vec::new();
    read_member_in(zip, i, expect, name, usize::MAX, &mut |b, cap| {
        if out.capacity() == 0 {
            out.reserve(cap);
        }
        out.extend_from_slice(b);
        Ok(())
    })?;
    Ok(out)
}

/// What [`read_member_in`] does with each piece of a member (and the size to reserve).
pub(crate) type PieceFn<'a> = dyn FnMut(&[u8], usize) -> Result<(), FormatError> + 'a;

/// [`read_member`] in pieces of `piece` bytes (the last shorter): `f(bytes, reserve)` gets
/// each, `reserve` being what a reader holding the whole member may reserve up front.
pub(crate) fn read_member_in(
    zip: &mut TrxZip<'_>,
    i: usize,
    expect: Option<Option<u64>>,
    name: &str,
    piece: usize,
    f: &mut PieceFn<'_>,
) -> Result<(), FormatError> {
    let fail = |kind| FormatError::new(name, Location::None, kind);
    let mut m = zip
        .by_index(i)
        .map_err(|e| fail(ErrorKind::Archive(e.to_string())))?;
    let member = m.name().map(|n| n.into_owned()).unwrap_or_default();
    let size = m.size();
    let packed = m.compressed_size();
    match expect {
        None if size > 1 << 20 => {
            let msg = format!("{member} declares {size} bytes; a header is at most 1 MiB");
            return Err(fail(ErrorKind::TooLarge(msg)));
        }
        None => {}
        Some(want) if want != Some(size) => {
            let want = want.map_or("more than 2^64".to_string(), |w| w.to_string());
            let msg = format!("{member} holds {size} bytes, but the header's counts need {want}");
            return Err(fail(ErrorKind::BadHeader(msg)));
        }
        Some(_) => {}
    }
    if size > packed.saturating_mul(MAX_RATIO).saturating_add(1024) {
        let msg = format!("{member} declares {size} bytes from {packed} compressed: not possible");
        return Err(fail(ErrorKind::Archive(msg)));
    }
    if m.compression() == zip::CompressionMethod::Stored && size != packed {
        let msg = format!("{member} is stored uncompressed as {packed} bytes but declares {size}");
        return Err(fail(ErrorKind::Archive(msg)));
    }
    // Reserve no more than the packed bytes could give at a modest ratio; a deflated member
    // that really inflates further grows the buffer as its data arrive, so memory follows the
    // data, not the declared size.
    let reserve = size.min(packed.saturating_mul(4)) as usize;
    // Read one byte past the declared size: a member longer than declared is caught, and the
    // reader reaches its end, where the zip crate checks the CRC.
    let mut r = (&mut m).take(size + 1);
    // Whole reads grow their output as the data arrive; pieces are exactly `piece` bytes, so
    // a piece that is a whole number of values stays one, however well the member compressed.
    let mut buf = vec![
        0u8;
        if piece == usize::MAX {
            reserve + 1
        } else {
            piece.max(1)
        }
    ];
    let mut got = 0u64;
    loop {
        let mut filled = 0;
        while filled < buf.len() {
            match r.read(&mut buf[filled..]) {
                Ok(0) => break,
                Ok(k) => filled += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(fail(ErrorKind::Archive(format!("{member}: {e}")))),
            }
        }
        got += filled as u64;
        if got > size {
            break;
        }
        if filled > 0 {
            f(&buf[..filled], reserve)?;
        }
        if filled < buf.len() {
            break;
        }
    }
    if got != size {
        let msg = format!("{member} holds {got} bytes or more, its entry declares {size}");
        return Err(fail(ErrorKind::Archive(msg)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn member_names() {
        assert_eq!(parse_name(".3.float16"), Some((3, Scalar::F16)));
        assert_eq!(parse_name(".uint64"), Some((1, Scalar::U64)));
        assert_eq!(parse_name(".0.float32"), None);
        assert_eq!(parse_name(".float128"), None);
    }
}
