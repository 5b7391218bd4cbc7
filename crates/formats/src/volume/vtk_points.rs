//! Legacy VTK `DATASET STRUCTURED_POINTS` volumes (ASCII, or BINARY big-endian), read with
//! the polydata reader's line and token reader (`vtk.rs`).
//!
//! `DIMENSIONS nx ny nz`, `ORIGIN x y z`, `SPACING sx sy sz` (`ASPECT_RATIO` in version 1.0
//! files), then `POINT_DATA n` and `SCALARS name type [ncomp]` with an optional
//! `LOOKUP_TABLE` line, then `n·ncomp` values, x fastest. The point (i, j, k) lies at
//! `origin + spacing ⊙ (i, j, k)`: VTK has no orientation, so the coordinates are taken to be
//! RAS+ mm as they stand. With several components, `index` picks one (as a 4-D file's volume).
//! The first `SCALARS` array of the `POINT_DATA` is read; later arrays are ignored (a warning).

use gtubes_volume::{Affine, Volume, Voxels};

use super::layout::{Grid, VoxelType};
use super::{pick, volume_error, AffineSource, LoadedVolume, VolumeFormat};
use crate::bytes::Endian;
use crate::number::parse_i64;
use crate::vtk::{kw, unescape, Reader};
use crate::FormatError;

/// Parses a legacy VTK `STRUCTURED_POINTS` file held in memory; `index` picks a component of
/// a multi-component `SCALARS` array.
pub fn parse_vtk_points(
    name: &str,
    bytes: &[u8],
    index: Option<usize>,
) -> Result<LoadedVolume, FormatError> {
    let (mut r, mut warnings, dat, d) = Reader::open(name, bytes)?;
    if !(kw(&d, 0, b"DATASET") && kw(&d, 1, b"STRUCTURED_POINTS")) {
        let shown = d
            .iter()
            .map(|t| String::from_utf8_lossy(t))
            .collect::<Vec<_>>()
            .join(" ");
        let msg = format!(
            "expected `DATASET STRUCTURED_POINTS`, found `{shown}`: only structured points are \
             read as volumes"
        );
        return Err(r.syntax(dat, msg));
    }
    let mut dims: Option<[u32; 3]> = None;
    let mut origin = [0.0f64; 3];
    let mut spacing = [1.0f64; 3];
    let mut points: Option<(usize, usize)> = None;
    let scalars = loop {
        let Some((at, t)) = r.keyword_line() else {
            return Err(r.syntax(bytes.len(), "no POINT_DATA SCALARS array".into()));
        };
        let key = t[0].to_ascii_uppercase();
        match key.as_slice() {
            b"DIMENSIONS" => {
                let mut v = [0u32; 3];
                for (a, x) in v.iter_mut().enumerate() {
                    let n = r.count(&t, a + 1, at)?;
                    *x = u32::try_from(n).ok().filter(|&n| n > 0).ok_or_else(|| {
                        r.syntax(at, format!("DIMENSIONS: {n} is not a usable size"))
                    })?;
                }
                dims = Some(v);
            }
            b"ORIGIN" => origin = three(&r, &t, at)?,
            b"SPACING" | b"ASPECT_RATIO" => spacing = three(&r, &t, at)?,
            b"POINT_DATA" => points = Some((r.count(&t, 1, at)?, at)),
            b"CELL_DATA" => {
                return Err(r.syntax(
                    at,
                    "CELL_DATA before the POINT_DATA scalars: gtubes reads point scalars".into(),
                ))
            }
            b"SCALARS" => {
                if points.is_none() {
                    return Err(r.syntax(at, "SCALARS before POINT_DATA".into()));
                }
                break (at, t);
            }
            b"FIELD"
            | b"VECTORS"
            | b"NORMALS"
            | b"TENSORS"
            | b"COLOR_SCALARS"
            | b"TEXTURE_COORDINATES" => {
                let k = String::from_utf8_lossy(&key).into_owned();
                return Err(r.syntax(at, format!("{k} before the SCALARS array: gtubes reads the first SCALARS of POINT_DATA")));
            }
            _ => {
                let k = crate::error::show_token(t[0]);
                return Err(r.syntax(at, format!("unknown keyword `{k}`")));
            }
        }
    };
    let (sat, st) = scalars;
    let dims = dims.ok_or_else(|| r.syntax(sat, "SCALARS before DIMENSIONS".into()))?;
    let (n, pat) = points.expect("checked above");
    let voxels = Volume::voxel_count(dims);
    if voxels != Some(n) {
        let msg = format!("POINT_DATA {n} does not match DIMENSIONS {dims:?}");
        return Err(r.syntax(pat, msg));
    }
    let sname = st.get(1).map(|s| unescape(s)).unwrap_or_default();
    let tok = st.get(2).copied().unwrap_or(b"");
    let (ty, tname) = scalar_type(tok).ok_or_else(|| {
        let s = crate::error::show_token(tok);
        r.syntax(sat, format!("SCALARS: data type `{s}` is not read (gtubes keeps 8-, 16- and 32-bit integers, float and double)"))
    })?;
    let ncomp = if st.len() > 3 {
        r.count(&st, 3, sat)?
    } else {
        1
    };
    if !(1..=4).contains(&ncomp) {
        return Err(r.syntax(
            sat,
            format!("SCALARS: {ncomp} components (VTK allows 1 to 4)"),
        ));
    }
    let comp = pick(name, index, ncomp)?;
    let save = r.pos;
    match r.keyword_line() {
        Some((_, l)) if kw(&l, 0, b"LOOKUP_TABLE") => {}
        _ => r.pos = save,
    }
    let values = n
        .checked_mul(ncomp)
        .ok_or_else(|| r.syntax(sat, "SCALARS: too many values".into()))?;
    r.room(values, ty.size())?;
    let voxels = if r.binary {
        let nc = ncomp as i64;
        let grid = Grid {
            dims,
            ty,
            endian: Endian::Big,
            base: (r.pos + comp * ty.size()) as u64,
            strides: [
                nc,
                nc * dims[0] as i64,
                nc * dims[0] as i64 * dims[1] as i64,
            ],
        };
        let v = grid.read(r.b);
        r.pos += values * ty.size();
        v
    } else {
        ascii(&mut r, ty, values, ncomp, comp)?
    };
    if r.keyword_line().is_some_and(|(_, t)| kw(&t, 0, b"SCALARS")) {
        warnings.push(format!(
            "{name}: only the first SCALARS array (`{sname}`) is read"
        ));
    }
    let m = [
        [spacing[0], 0.0, 0.0, origin[0]],
        [0.0, spacing[1], 0.0, origin[1]],
        [0.0, 0.0, spacing[2], origin[2]],
    ];
    let volume =
        Volume::new(dims, voxels, Affine(m), 1.0, 0.0).map_err(|e| volume_error(name, e))?;
    Ok(LoadedVolume {
        volume,
        format: VolumeFormat::VtkStructuredPoints,
        gzip: false,
        count: ncomp,
        index: comp,
        stored_type: tname.to_string(),
        affine_source: AffineSource::OriginSpacing,
        description: sname,
        warnings,
    })
}

/// Three numbers after a keyword.
fn three(r: &Reader<'_>, t: &[&[u8]], at: usize) -> Result<[f64; 3], FormatError> {
    let what = String::from_utf8_lossy(t[0]).into_owned();
    let mut v = [0.0; 3];
    for (a, x) in v.iter_mut().enumerate() {
        let tok = t.get(a + 1).copied().unwrap_or(b"");
        *x = std::str::from_utf8(tok)
            .ok()
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                let s = crate::error::show_token(tok);
                r.syntax(at, format!("{what}: expected three numbers, found `{s}`"))
            })?;
    }
    Ok(v)
}

/// The voxel type a VTK type name stands for.
fn scalar_type(t: &[u8]) -> Option<(VoxelType, &'static str)> {
    let t = t.to_ascii_lowercase();
    Some(match t.as_slice() {
        b"char" | b"signed_char" | b"vtktypeint8" => (VoxelType::I8, "char"),
        b"unsigned_char" | b"vtktypeuint8" => (VoxelType::U8, "unsigned_char"),
        b"short" | b"vtktypeint16" => (VoxelType::I16, "short"),
        b"unsigned_short" | b"vtktypeuint16" => (VoxelType::U16, "unsigned_short"),
        b"int" | b"vtktypeint32" => (VoxelType::I32, "int"),
        b"unsigned_int" | b"vtktypeuint32" => (VoxelType::U32, "unsigned_int"),
        b"float" | b"vtktypefloat32" => (VoxelType::F32, "float"),
        b"double" | b"vtktypefloat64" => (VoxelType::F64, "double"),
        _ => return None,
    })
}

/// Reads `values` ASCII numbers and keeps component `comp` of every `ncomp`, in type `ty`.
fn ascii(
    r: &mut Reader<'_>,
    ty: VoxelType,
    values: usize,
    ncomp: usize,
    comp: usize,
) -> Result<Voxels, FormatError> {
    let n = values / ncomp;
    let mut ints: Vec<i64> = Vec::new();
    let mut floats: Vec<f64> = Vec::new();
    let is_float = matches!(ty, VoxelType::F32 | VoxelType::F64);
    if is_float {
        floats.reserve(n);
    } else {
        ints.reserve(n);
    }
    let (lo, hi): (i64, i64) = match ty {
        VoxelType::U8 => (0, u8::MAX as i64),
        VoxelType::I8 => (i8::MIN as i64, i8::MAX as i64),
        VoxelType::U16 => (0, u16::MAX as i64),
        VoxelType::I16 => (i16::MIN as i64, i16::MAX as i64),
        VoxelType::U32 => (0, u32::MAX as i64),
        VoxelType::I32 => (i32::MIN as i64, i32::MAX as i64),
        _ => (0, 0),
    };
    for v in 0..values {
        let Some((at, tok)) = r.token() else {
            return Err(r.syntax(
                r.b.len(),
                format!("the file ends after {v} of {values} values"),
            ));
        };
        let keep = v % ncomp == comp;
        if is_float {
            let x = std::str::from_utf8(tok)
                .ok()
                .and_then(|s| s.parse::<f64>().ok());
            let x = x.ok_or_else(|| {
                let s = crate::error::show_token(tok);
                r.syntax(at, format!("expected a number, found `{s}`"))
            })?;
            if keep {
                floats.push(x);
            }
        } else {
            let x = parse_i64(tok)
                .filter(|x| (lo..=hi).contains(x))
                .ok_or_else(|| {
                    let s = crate::error::show_token(tok);
                    r.syntax(
                        at,
                        format!("expected an integer from {lo} to {hi}, found `{s}`"),
                    )
                })?;
            if keep {
                ints.push(x);
            }
        }
    }
    Ok(match ty {
        VoxelType::U8 => Voxels::U8(ints.iter().map(|&x| x as u8).collect()),
        VoxelType::I8 => Voxels::I8(ints.iter().map(|&x| x as i8).collect()),
        VoxelType::U16 => Voxels::U16(ints.iter().map(|&x| x as u16).collect()),
        VoxelType::I16 => Voxels::I16(ints.iter().map(|&x| x as i16).collect()),
        VoxelType::U32 => Voxels::U32(ints.iter().map(|&x| x as u32).collect()),
        VoxelType::I32 => Voxels::I32(ints.iter().map(|&x| x as i32).collect()),
        VoxelType::F32 => Voxels::F32(floats.iter().map(|&x| x as f32).collect()),
        VoxelType::F64 => Voxels::F64(floats),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Written here (no STRUCTURED_POINTS file is among the real data): a 3x2x2 grid.
    const ASCII: &str = "# vtk DataFile Version 3.0\nramp\nASCII\nDATASET STRUCTURED_POINTS\n\
DIMENSIONS 3 2 2\nORIGIN -1 2 0.5\nSPACING 0.5 2 3\nPOINT_DATA 12\nSCALARS ramp%20v short 1\n\
LOOKUP_TABLE default\n0 1 2 10 11 12\n100 101 102 110 111 112\n";

    #[test]
    fn ascii_and_binary_agree() {
        let a = parse_vtk_points("a.vtk", ASCII.as_bytes(), None).unwrap();
        assert_eq!(a.description, "ramp v");
        assert_eq!(a.volume.value(2, 1, 1), 112.0);
        assert_eq!(a.volume.value(1, 0, 1), 101.0);
        assert_eq!(a.volume.to_world().apply([2.0, 1.0, 1.0]), [0.0, 4.0, 3.5]);
        assert!(matches!(a.volume.voxels(), Voxels::I16(_)));
        let mut b = b"# vtk DataFile Version 3.0\nramp\nBINARY\nDATASET STRUCTURED_POINTS\n\
DIMENSIONS 3 2 2\nORIGIN -1 2 0.5\nSPACING 0.5 2 3\nPOINT_DATA 12\nSCALARS ramp short\n\
LOOKUP_TABLE default\n"
            .to_vec();
        for v in [0i16, 1, 2, 10, 11, 12, 100, 101, 102, 110, 111, 112] {
            b.extend_from_slice(&v.to_be_bytes());
        }
        let l = parse_vtk_points("b.vtk", &b, None).unwrap();
        assert_eq!(l.volume.voxels(), a.volume.voxels());
        assert_eq!(l.volume.to_world(), a.volume.to_world());
    }

    #[test]
    fn components_are_picked_and_errors_named() {
        let f =
            "# vtk DataFile Version 2.0\nt\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 1 1\n\
ASPECT_RATIO 1 1 1\nPOINT_DATA 2\nSCALARS c float 2\n1.5 -1 2.5 -2\n";
        let l = parse_vtk_points("c.vtk", f.as_bytes(), Some(1)).unwrap();
        assert_eq!((l.count, l.index), (2, 1));
        assert_eq!(l.volume.value(1, 0, 0), -2.0);
        let e = |s: &str| {
            parse_vtk_points("e.vtk", s.as_bytes(), None)
                .unwrap_err()
                .to_string()
        };
        let h = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_POINTS\n";
        assert!(e(&format!(
            "{h}DIMENSIONS 2 2 2\nPOINT_DATA 7\nSCALARS s float\n"
        ))
        .contains("does not match"));
        assert_eq!(
            e(&format!(
                "{h}DIMENSIONS 2 1 1\nPOINT_DATA 2\nSCALARS s unsigned_char\n1 300\n"
            )),
            "e.vtk:8: expected an integer from 0 to 255, found `300`"
        );
        assert!(e(&format!(
            "{h}DIMENSIONS 9999 9999 9999\nPOINT_DATA 999700029999\nSCALARS s float\n1\n"
        ))
        .contains("truncated"));
        assert!(
            e("# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\n")
                .contains("only structured points")
        );
        assert!(e(&format!(
            "{h}DIMENSIONS 2 1 1\nPOINT_DATA 2\nSCALARS s bit\n1 0\n"
        ))
        .contains("`bit` is not read"));
    }
}
