//! MRtrix images: `.mif` (header and data in one file, also gzip-compressed as `.mif.gz`) and
//! `.mih` (header only, the data in the file its `file:` line names).
//!
//! The header is text: the line `mrtrix image`, then `key: value` lines up to `END` (keys may
//! repeat: `transform` three times, `dw_scheme` once per volume). What is read:
//!
//! - `dim`: the size of each axis, comma-separated; axes 1-3 are space, axis 4 the volumes,
//!   further axes must have size 1.
//! - `vox`: the voxel size of each axis (mm; the fourth is usually `nan`).
//! - `layout`: per axis, its stride rank (0 = fastest in memory) and direction (`-` = stored
//!   reversed): `-0,-1,+2,+3` stores voxel (i, j, k, v) at element
//!   `(d0−1−i) + (d1−1−j)·d0 + k·d0·d1 + v·d0·d1·d2`. The voxels are reordered once to
//!   canonical x-fastest storage; the transform still applies to the image axes, so world
//!   positions do not change (the flips are in the storage, not the geometry).
//! - `datatype`: `Int8`, `UInt8`, `Int16`, `UInt16`, `Int32`, `UInt32`, `Float32`, `Float64`,
//!   each with `LE`/`BE` (none: little-endian); `Bit`, complex and 64-bit integer data are
//!   refused.
//! - `transform`: three rows of four; world (RAS+ mm, MRtrix's scanner space) =
//!   `transform · (vox ⊙ index)` (MRtrix keeps the voxel size out of the transform).
//! - `scaling: offset,scale`: value = offset + scale · raw.
//! - `file: . OFFSET` (data in this file at byte OFFSET) or `file: NAME [OFFSET]` (`.mih`).

use gtubes_volume::{Affine, Volume};

use super::layout::{Grid, VoxelType};
use super::{pick, volume_error, AffineSource, LoadedVolume, OpenData, Source, VolumeFormat};
use crate::bytes::Endian;
use crate::{ErrorKind, FormatError, Location};

/// Largest header read while looking for `END`.
const MAX_HEADER: u64 = 1 << 24;

/// Parses a `.mif` (or `.mif.gz`) held in memory; `index` picks a volume of a 4-D image. A
/// `.mih` header whose data are in another file is refused (use
/// [`load_volume`](crate::load_volume)).
pub fn parse_mif(
    name: &str,
    bytes: &[u8],
    index: Option<usize>,
) -> Result<LoadedVolume, FormatError> {
    let mut src = Source::new(name, bytes);
    let open = |file: &str, _need: u64| -> Result<Vec<u8>, FormatError> {
        let msg = format!("the data are in a separate file `{file}`; load the header from disk");
        Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::BadHeader(msg),
        ))
    };
    read(&mut src, index, &open)
}

struct Fields {
    dim: Option<(usize, Vec<u64>)>,
    vox: Option<(usize, Vec<f64>)>,
    layout: Option<(usize, Vec<(bool, usize)>)>,
    datatype: Option<(usize, String)>,
    transform: Vec<(usize, [f64; 4])>,
    scaling: Option<(usize, [f64; 2])>,
    file: Vec<(usize, String, u64)>,
}

pub(crate) fn read(
    src: &mut Source<'_>,
    index: Option<usize>,
    open: &OpenData<'_>,
) -> Result<LoadedVolume, FormatError> {
    let name = src.name();
    let syntax = |line: usize, msg: String| FormatError::syntax(name, line, msg);
    let head = src.ensure(MAX_HEADER)?;
    // The header's lines, up to END.
    let mut f = Fields {
        dim: None,
        vox: None,
        layout: None,
        datatype: None,
        transform: Vec::new(),
        scaling: None,
        file: Vec::new(),
    };
    let mut pos = 0usize;
    let mut line = 0usize;
    let mut ended = false;
    while pos < head.len() {
        line += 1;
        let rest = &head[pos..];
        let end = memchr::memchr(b'\n', rest).unwrap_or(rest.len());
        let raw = &rest[..end];
        pos += (end + 1).min(rest.len());
        let text = std::str::from_utf8(raw)
            .map_err(|_| syntax(line, "the header line is not text".into()))?
            .trim();
        if line == 1 {
            if text != "mrtrix image" {
                return Err(FormatError::new(
                    name,
                    Location::Line(1),
                    ErrorKind::BadMagic {
                        format: "MRtrix image (first line `mrtrix image`)",
                    },
                ));
            }
            continue;
        }
        if text == "END" {
            ended = true;
            break;
        }
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let Some((key, value)) = text.split_once(':') else {
            return Err(syntax(
                line,
                format!(
                    "expected `key: value`, found `{}`",
                    crate::error::show_token(raw)
                ),
            ));
        };
        let (key, value) = (key.trim(), value.trim());
        let list = |what: &str| -> Vec<&str> {
            let _ = what;
            value.split(',').map(str::trim).collect()
        };
        match key {
            "dim" => {
                let v = list("dim")
                    .iter()
                    .map(|t| t.parse::<u64>().ok().filter(|&d| d > 0))
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| {
                        syntax(line, format!("dim: expected sizes >= 1, found `{value}`"))
                    })?;
                f.dim = Some((line, v));
            }
            "vox" => {
                let v = list("vox")
                    .iter()
                    .map(|t| t.parse::<f64>().ok())
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| {
                        syntax(line, format!("vox: expected numbers, found `{value}`"))
                    })?;
                f.vox = Some((line, v));
            }
            "layout" => {
                let v = list("layout")
                    .iter()
                    .map(|t| {
                        let (neg, digits) = match t.as_bytes().first() {
                            Some(b'-') => (true, &t[1..]),
                            Some(b'+') => (false, &t[1..]),
                            _ => (false, *t),
                        };
                        digits.parse::<usize>().ok().map(|r| (neg, r))
                    })
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| {
                        syntax(
                            line,
                            format!("layout: expected entries like `+0` or `-2`, found `{value}`"),
                        )
                    })?;
                f.layout = Some((line, v));
            }
            "datatype" => f.datatype = Some((line, value.to_string())),
            "transform" => {
                let v = list("transform")
                    .iter()
                    .map(|t| t.parse::<f64>().ok())
                    .collect::<Option<Vec<_>>>()
                    .filter(|v| v.len() == 4)
                    .ok_or_else(|| {
                        syntax(
                            line,
                            format!("transform: expected a row of 4 numbers, found `{value}`"),
                        )
                    })?;
                f.transform.push((line, [v[0], v[1], v[2], v[3]]));
            }
            "scaling" => {
                let v = list("scaling")
                    .iter()
                    .map(|t| t.parse::<f64>().ok())
                    .collect::<Option<Vec<_>>>()
                    .filter(|v| v.len() == 2)
                    .ok_or_else(|| {
                        syntax(
                            line,
                            format!("scaling: expected `offset,scale`, found `{value}`"),
                        )
                    })?;
                f.scaling = Some((line, [v[0], v[1]]));
            }
            "file" => {
                let mut it = value.split_whitespace();
                let file = it.next().unwrap_or("").to_string();
                let off = match it.next() {
                    None => 0,
                    Some(t) => t.parse::<u64>().map_err(|_| {
                        syntax(line, format!("file: expected a byte offset, found `{t}`"))
                    })?,
                };
                if file.is_empty() {
                    return Err(syntax(line, "file: the data file is missing".into()));
                }
                f.file.push((line, file, off));
            }
            _ => {}
        }
    }
    if !ended {
        let msg = if head.len() as u64 >= MAX_HEADER {
            format!("no END line in the first {MAX_HEADER} bytes")
        } else {
            "the header has no END line".to_string()
        };
        return Err(syntax(line.max(1), msg));
    }
    let mut warnings = Vec::new();

    // Axes.
    let (dline, dimv) = f
        .dim
        .ok_or_else(|| syntax(line, "the header has no `dim` line".into()))?;
    let n = dimv.len();
    if n < 1 {
        return Err(syntax(dline, "dim: no axes".into()));
    }
    if let Some(a) = (4..n).find(|&a| dimv[a] > 1) {
        return Err(FormatError::new(
            name,
            Location::Line(dline),
            ErrorKind::NotSpatial(format!(
                "dim: axis {a} has {} entries: gtubes reads 3-D and 4-D scalar images",
                dimv[a]
            )),
        ));
    }
    let d = |a: usize| dimv.get(a).copied().unwrap_or(1);
    let mut dims = [0u32; 3];
    for (a, x) in dims.iter_mut().enumerate() {
        *x = u32::try_from(d(a)).map_err(|_| {
            let msg = format!(
                "dim: axis {a} has {} voxels, more than gtubes addresses",
                d(a)
            );
            FormatError::new(name, Location::Line(dline), ErrorKind::TooLarge(msg))
        })?;
    }
    let count = usize::try_from(d(3)).map_err(|_| syntax(dline, "dim: too many volumes".into()))?;
    let index = pick(name, index, count)?;

    // Layout: a stride per axis (elements), from the ranks.
    let axes = n.max(4);
    let layout: Vec<(bool, usize)> = match &f.layout {
        Some((lline, l)) => {
            if l.len() != n {
                return Err(syntax(
                    *lline,
                    format!("layout has {} entries for {n} axes", l.len()),
                ));
            }
            let mut seen = vec![false; n];
            for &(_, r) in l {
                if r >= n || seen[r] {
                    return Err(syntax(
                        *lline,
                        format!("layout: the ranks must be 0 to {} each once", n - 1),
                    ));
                }
                seen[r] = true;
            }
            l.clone()
        }
        None => (0..n).map(|r| (false, r)).collect(),
    };
    let too_large = || {
        let msg = format!("dim {dimv:?} overflows a byte count");
        FormatError::new(name, Location::Line(dline), ErrorKind::TooLarge(msg))
    };
    let mut stride = vec![0u64; axes];
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&a| layout[a].1);
    let mut acc = 1u64;
    for &a in &order {
        stride[a] = acc;
        acc = acc.checked_mul(dimv[a]).ok_or_else(too_large)?;
    }
    let total = acc;

    // Type.
    let (tline, tname) = f
        .datatype
        .clone()
        .ok_or_else(|| syntax(line, "the header has no `datatype` line".into()))?;
    let (ty, endian) = datatype(&tname).map_err(|msg| syntax(tline, msg))?;
    let size = ty.size() as u64;
    let total_bytes = total.checked_mul(size).ok_or_else(too_large)?;

    // The selected volume's place: reversed axes start at their far end.
    let mut base: i128 = 0;
    let mut strides = [0i64; 3];
    for a in 0..axes.min(n) {
        let (neg, _) = layout[a];
        let s = stride[a] as i128;
        let x = if a == 3 { index as i128 } else { 0 };
        if neg {
            base += (dimv[a] as i128 - 1 - x) * s;
        } else {
            base += x * s;
        }
        if a < 3 {
            strides[a] = i64::try_from(if neg { -s } else { s }).map_err(|_| too_large())?;
        }
    }
    // Axes the header does not list have one voxel: their stride is never used.
    strides.iter_mut().skip(n).for_each(|s| *s = total as i64);

    // Data.
    if f.file.len() != 1 {
        let l = f.file.get(1).map_or(line, |x| x.0);
        let msg = if f.file.is_empty() {
            "the header has no `file:` line".to_string()
        } else {
            "the data are split across several files, which gtubes does not read".to_string()
        };
        return Err(syntax(l, msg));
    }
    let (fline, file, offset) = f.file[0].clone();
    let base_bytes = u64::try_from(base)
        .ok()
        .and_then(|b| b.checked_mul(size))
        .and_then(|b| b.checked_add(offset))
        .ok_or_else(too_large)?;
    let grid = Grid {
        dims,
        ty,
        endian,
        base: base_bytes,
        strides,
    };
    let (_, hi) = grid.span(name)?;
    if Volume::voxel_count(dims).is_none() {
        return Err(too_large());
    }
    let all_end = offset.checked_add(total_bytes).ok_or_else(too_large)?;
    let gzip = src.is_gzip();
    let voxels = if file == "." {
        if offset < pos as u64 {
            return Err(syntax(
                fline,
                format!("file: the data offset {offset} lies inside the header"),
            ));
        }
        let need = if gzip { hi } else { all_end };
        let bytes = src.require(need, "the voxel data")?;
        grid.read(bytes)
    } else {
        let data = open(&file, all_end)?;
        if (data.len() as u64) < all_end {
            let kind = ErrorKind::Truncated {
                expected: all_end,
                found: data.len() as u64,
            };
            return Err(FormatError::new(file, Location::None, kind));
        }
        grid.read(&data)
    };

    // Geometry.
    let vox: Vec<f64> = match &f.vox {
        Some((vline, v)) => {
            if v.len() < 3.min(n) {
                return Err(syntax(
                    *vline,
                    format!("vox has {} entries for {n} axes", v.len()),
                ));
            }
            let v: Vec<f64> = (0..3).map(|a| v.get(a).copied().unwrap_or(1.0)).collect();
            if v.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                return Err(syntax(
                    *vline,
                    format!("vox: the voxel sizes {v:?} must be positive"),
                ));
            }
            v
        }
        None => {
            warnings.push(format!("{name}: no `vox` line; 1 mm voxels assumed"));
            vec![1.0; 3]
        }
    };
    let t: [[f64; 4]; 3] = match f.transform.len() {
        3 => [f.transform[0].1, f.transform[1].1, f.transform[2].1],
        0 => {
            warnings.push(format!(
                "{name}: no `transform`; the image is placed axis-aligned, centred on the origin"
            ));
            std::array::from_fn(|r| {
                let mut row = [0.0; 4];
                row[r] = 1.0;
                row[3] = -(d(r) as f64 - 1.0) / 2.0 * vox[r];
                row
            })
        }
        k => {
            return Err(syntax(
                f.transform[0].0,
                format!("{k} `transform` rows, expected 3"),
            ));
        }
    };
    let mut m = [[0.0; 4]; 3];
    for r in 0..3 {
        for c in 0..3 {
            m[r][c] = t[r][c] * vox[c];
        }
        m[r][3] = t[r][3];
    }
    let (slope, inter) = match f.scaling {
        Some((_, [off, scale])) => (scale, off),
        None => (1.0, 0.0),
    };
    let volume =
        Volume::new(dims, voxels, Affine(m), slope, inter).map_err(|e| volume_error(name, e))?;
    Ok(LoadedVolume {
        volume,
        format: VolumeFormat::Mif,
        gzip,
        count,
        index,
        stored_type: tname,
        affine_source: AffineSource::Transform,
        description: String::new(),
        warnings,
    })
}

/// The type and byte order a `datatype` value names.
fn datatype(s: &str) -> Result<(VoxelType, Endian), String> {
    let (base, endian) = if let Some(b) = s.strip_suffix("LE") {
        (b, Endian::Little)
    } else if let Some(b) = s.strip_suffix("BE") {
        (b, Endian::Big)
    } else {
        (s, Endian::Little)
    };
    let ty =
        match base {
            "Int8" => VoxelType::I8,
            "UInt8" => VoxelType::U8,
            "Int16" => VoxelType::I16,
            "UInt16" => VoxelType::U16,
            "Int32" => VoxelType::I32,
            "UInt32" => VoxelType::U32,
            "Float32" => VoxelType::F32,
            "Float64" => VoxelType::F64,
            "Bit" => return Err(
                "datatype Bit (1-bit masks) is not read: convert with `mrconvert -datatype uint8`"
                    .into(),
            ),
            _ => {
                return Err(format!(
            "datatype `{s}` is not read: gtubes keeps (U)Int8/16/32, Float32 and Float64 scalars"
        ))
            }
        };
    Ok((ty, endian))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mif(header: &str, data: &[u8]) -> Vec<u8> {
        let mut h = format!("mrtrix image\n{header}");
        let probe = h.len() + "file: . 0000\nEND\n".len();
        let off = probe.div_ceil(16) * 16;
        h.push_str(&format!("file: . {off:04}\nEND\n"));
        let mut b = h.into_bytes();
        b.resize(off, 0);
        b.extend_from_slice(data);
        b
    }

    #[test]
    fn layouts_with_flips_and_permutations_land_on_the_same_voxels() {
        // A 3x2x2 image, value = 100i + 10j + k, stored in three layouts.
        let val = |i: usize, j: usize, k: usize| (100 * i + 10 * j + k) as u16;
        let (d0, d1, d2) = (3usize, 2usize, 2usize);
        let store = |off: &dyn Fn(usize, usize, usize) -> usize| {
            let mut raw = vec![0u16; d0 * d1 * d2];
            for k in 0..d2 {
                for j in 0..d1 {
                    for i in 0..d0 {
                        raw[off(i, j, k)] = val(i, j, k);
                    }
                }
            }
            raw.iter()
                .flat_map(|v| v.to_be_bytes())
                .collect::<Vec<u8>>()
        };
        type Offset<'a> = Box<dyn Fn(usize, usize, usize) -> usize + 'a>;
        let cases: [(&str, Offset<'_>); 3] = [
            ("+0,+1,+2", Box::new(|i, j, k| i + d0 * (j + d1 * k))),
            (
                "-0,-1,+2",
                Box::new(|i, j, k| (d0 - 1 - i) + d0 * ((d1 - 1 - j) + d1 * k)),
            ),
            (
                "+2,-0,+1",
                Box::new(|i, j, k| (d1 - 1 - j) + d1 * (k + d2 * i)),
            ),
        ];
        for (layout, off) in cases {
            let h = format!(
                "dim: 3,2,2\nvox: 2,3,4\nlayout: {layout}\ndatatype: UInt16BE\ntransform: 1,0,0,5\ntransform: 0,1,0,6\ntransform: 0,0,1,7\nscaling: 1,0.5\n"
            );
            let l = parse_mif("t.mif", &mif(&h, &store(&*off)), None).unwrap();
            let v = &l.volume;
            for (i, j, k) in [(0, 0, 0), (2, 1, 0), (1, 0, 1), (2, 1, 1)] {
                let want = 1.0 + 0.5 * val(i, j, k) as f64;
                assert_eq!(
                    v.value(i as u32, j as u32, k as u32),
                    want,
                    "{layout} {i}{j}{k}"
                );
            }
            assert_eq!(v.to_world().apply([1.0, 1.0, 1.0]), [7.0, 9.0, 11.0]);
        }
    }

    #[test]
    fn four_d_picks_a_volume_and_bad_headers_fail() {
        let data: Vec<u8> = (0..16u8).collect();
        let h = "dim: 2,2,1,4\nvox: 1,1,1,nan\nlayout: +1,+2,+3,+0\ndatatype: UInt8\n";
        // Volume axis fastest: voxel (i, j, 0, v) at v + 4·(i + 2j).
        let l = parse_mif("v.mif", &mif(h, &data), Some(2)).unwrap();
        assert_eq!((l.count, l.index), (4, 2));
        assert_eq!(l.volume.value(1, 1, 0), (2 + 4 * 3) as f64);
        let e = |h: &str| {
            parse_mif("b.mif", &mif(h, &data), None)
                .unwrap_err()
                .to_string()
        };
        assert!(e("dim: 2,2,1,4\nlayout: +0,+0,+1,+2\ndatatype: UInt8\n").contains("ranks must be"));
        assert!(
            e("dim: 2,2,1,4\nlayout: +0,+1\ndatatype: UInt8\n").contains("layout has 2 entries")
        );
        assert!(e("dim: 2,2,1,4\ndatatype: Bit\n").contains("Bit"));
        assert!(e("dim: 2,2,1,4\ndatatype: CFloat32LE\n").contains("CFloat32LE"));
        assert!(e("dim: 4000,4000,4000\ndatatype: Float64LE\n").contains("truncated"));
        assert!(e("dim: 2,2,x\ndatatype: UInt8\n").starts_with("b.mif:2: dim"));
        let no_end = b"mrtrix image\ndim: 2,2\n";
        assert!(parse_mif("n.mif", no_end, None)
            .unwrap_err()
            .to_string()
            .contains("no END"));
    }
}
