//! NIfTI-1 and NIfTI-2 single-file images (`.nii`, `.nii.gz`), either byte order.
//!
//! The header (348 bytes, magic `n+1\0` at 344; or 540 bytes, magic `n+2\0\r\n\x1a\n` at 4) is
//! read field by field at the offsets of `nifti1.h` / `nifti2.h`; a `sizeof_hdr` that reads
//! 348 or 540 only byte-swapped means a big-endian file. What is taken from it:
//!
//! - `dim`: `dim[0]` axes; axes 1-3 are space, axis 4 holds the volumes (pick one, default 0).
//!   A file with a further axis longer than 1 (vectors, CIFTI matrices), a CIFTI intent
//!   (3000-3099) or another intent that is not a voxel grid (point sets, triangles, node
//!   indices, RGB vectors) is refused.
//! - `datatype`/`bitpix`: u8, i8, u16, i16, u32, i32, f32, f64, kept in that type; the two
//!   fields must agree. Complex, RGB and 64-bit integer data are refused with their name.
//! - The index → world affine, nibabel's rule: the sform (`srow_*`) if `sform_code > 0`, else
//!   the qform if `qform_code > 0`, else nibabel's fallback `diag(−dx, dy, dz)` centred on the
//!   grid. The qform follows nifti1_io's `quatern_to_mat44`: `a = √(1 − b² − c² − d²)`, except
//!   that when `1 − (b² + c² + d²) < 1e-7` it sets `a = 0` and renormalises `(b, c, d)`
//!   (`example4d.nii.gz` has 1.0e-9 there; a plain square root misplaces it by 1.4e-4 mm);
//!   `qfac = −1` when `pixdim[0] < 0` flips the third column; a voxel size ≤ 0 counts as 1.
//! - `scl_slope`/`scl_inter`: value = raw · slope + inter; slope 0 or not finite means none.
//! - `vox_offset`: where the data start (after any extensions); it must lie past the header
//!   and be a whole number.
//!
//! The `.hdr`/`.img` pair (magic `ni1`) is refused: only single files are read.

use gtubes_volume::{Affine, Volume};

use super::layout::{Grid, VoxelType};
use super::{pick, volume_error, AffineSource, LoadedVolume, Source, VolumeFormat};
use crate::bytes::{arr, Endian};
use crate::{ErrorKind, FormatError, Location};

const MAGIC2: &[u8; 8] = b"n+2\0\r\n\x1a\n";

/// True when `head` starts a NIfTI-1 or NIfTI-2 header (either byte order).
pub(crate) fn is_nifti(head: &[u8]) -> bool {
    header_kind(head).is_some()
}

/// The version and byte order `sizeof_hdr` announces.
fn header_kind(head: &[u8]) -> Option<(u8, Endian)> {
    if head.len() < 4 {
        return None;
    }
    let a: [u8; 4] = arr(head, 0);
    for e in [Endian::Little, Endian::Big] {
        match e.i32(a) {
            348 => return Some((1, e)),
            540 => return Some((2, e)),
            _ => {}
        }
    }
    None
}

/// Parses a NIfTI-1/2 file held in memory, plain or gzip-compressed; `index` picks a volume
/// of a 4-D file. `name` is used only in errors and warnings.
pub fn parse_nifti(
    name: &str,
    bytes: &[u8],
    index: Option<usize>,
) -> Result<LoadedVolume, FormatError> {
    let mut src = Source::new(name, bytes);
    read(&mut src, index)
}

/// The header fields the reader uses, widened to one type for both versions.
struct Header {
    version: u8,
    dim: [i64; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f64; 8],
    vox_offset: f64,
    slope: f64,
    inter: f64,
    qform_code: i32,
    sform_code: i32,
    quatern: [f64; 3],
    qoffset: [f64; 3],
    srow: [[f64; 4]; 3],
    intent_code: i32,
    intent_name: String,
    descrip: String,
    /// Spatial units (`xyzt_units & 7`): 1 metre, 2 mm, 3 micron, 0 unknown.
    space_units: u8,
}

impl Header {
    fn parse(b: &[u8], version: u8, e: Endian) -> Header {
        let i16_ = |at: usize| e.i16(arr(b, at));
        let i32_ = |at: usize| e.i32(arr(b, at));
        let i64_ = |at: usize| e.u64(arr(b, at)) as i64;
        let f32_ = |at: usize| e.f32(arr(b, at)) as f64;
        let f64_ = |at: usize| f64::from_bits(e.u64(arr(b, at)));
        let text = |from: usize, to: usize| {
            let s = &b[from..to];
            let end = s.iter().position(|&c| c == 0).unwrap_or(s.len());
            String::from_utf8_lossy(&s[..end]).trim().to_string()
        };
        if version == 1 {
            Header {
                version,
                dim: std::array::from_fn(|i| i16_(40 + 2 * i) as i64),
                datatype: i16_(70),
                bitpix: i16_(72),
                pixdim: std::array::from_fn(|i| f32_(76 + 4 * i)),
                vox_offset: f32_(108),
                slope: f32_(112),
                inter: f32_(116),
                qform_code: i16_(252) as i32,
                sform_code: i16_(254) as i32,
                quatern: [f32_(256), f32_(260), f32_(264)],
                qoffset: [f32_(268), f32_(272), f32_(276)],
                srow: std::array::from_fn(|r| std::array::from_fn(|c| f32_(280 + 16 * r + 4 * c))),
                intent_code: i16_(68) as i32,
                intent_name: text(328, 344),
                descrip: text(148, 228),
                space_units: b[123] & 7,
            }
        } else {
            Header {
                version,
                dim: std::array::from_fn(|i| i64_(16 + 8 * i)),
                datatype: i16_(12),
                bitpix: i16_(14),
                pixdim: std::array::from_fn(|i| f64_(104 + 8 * i)),
                vox_offset: i64_(168) as f64,
                slope: f64_(176),
                inter: f64_(184),
                qform_code: i32_(344),
                sform_code: i32_(348),
                quatern: [f64_(352), f64_(360), f64_(368)],
                qoffset: [f64_(376), f64_(384), f64_(392)],
                srow: std::array::from_fn(|r| std::array::from_fn(|c| f64_(400 + 32 * r + 8 * c))),
                intent_code: i32_(504),
                intent_name: text(508, 524),
                descrip: text(240, 320),
                space_units: (i32_(500) & 7) as u8,
            }
        }
    }
}

/// The datatype code's type and name, or the name of a type the reader refuses.
fn voxel_type(code: i16) -> Result<(VoxelType, &'static str, i16), &'static str> {
    Ok(match code {
        2 => (VoxelType::U8, "uint8", 8),
        4 => (VoxelType::I16, "int16", 16),
        8 => (VoxelType::I32, "int32", 32),
        16 => (VoxelType::F32, "float32", 32),
        64 => (VoxelType::F64, "float64", 64),
        256 => (VoxelType::I8, "int8", 8),
        512 => (VoxelType::U16, "uint16", 16),
        768 => (VoxelType::U32, "uint32", 32),
        1 => return Err("binary (1 bit)"),
        32 => return Err("complex64"),
        128 => return Err("RGB24"),
        1024 => return Err("int64"),
        1280 => return Err("uint64"),
        1536 => return Err("float128"),
        1792 => return Err("complex128"),
        2048 => return Err("complex256"),
        2304 => return Err("RGBA32"),
        _ => return Err("unknown"),
    })
}

/// Intent codes whose data are not a scalar voxel grid.
fn non_spatial_intent(code: i32) -> Option<&'static str> {
    match code {
        1008 => Some("a point set (NIFTI_INTENT_POINTSET)"),
        1009 => Some("a triangle list (NIFTI_INTENT_TRIANGLE)"),
        2002 => Some("node indices (NIFTI_INTENT_NODE_INDEX)"),
        2003 | 2004 => Some("RGB(A) vectors (NIFTI_INTENT_RGB_VECTOR)"),
        3000..=3099 => Some("a CIFTI-2 file (intent 3000-3099: a matrix over brain models)"),
        _ => None,
    }
}

pub(crate) fn read(
    src: &mut Source<'_>,
    index: Option<usize>,
) -> Result<LoadedVolume, FormatError> {
    let name = src.name();
    let at = |o: u64| Location::Offset(o);
    let err = |o: u64, msg: String| FormatError::new(name, at(o), ErrorKind::BadHeader(msg));
    let head = src.ensure(540)?;
    let Some((version, endian)) = header_kind(head) else {
        return Err(FormatError::new(
            name,
            at(0),
            ErrorKind::BadMagic {
                format: "NIfTI (sizeof_hdr 348 or 540)",
            },
        ));
    };
    let hsize: u64 = if version == 1 { 348 } else { 540 };
    let head = src.require(hsize, "the NIfTI header")?;
    let magic_ok = if version == 1 {
        match &head[344..348] {
            b"n+1\0" => true,
            b"ni1\0" => {
                return Err(err(
                    344,
                    "a NIfTI-1 .hdr/.img pair (magic `ni1`): only single-file .nii images are \
                     read; convert it (e.g. `fslchfiletype NIFTI`)"
                        .into(),
                ))
            }
            _ => false,
        }
    } else {
        &head[4..12] == MAGIC2
    };
    if !magic_ok {
        return Err(FormatError::new(
            name,
            at(if version == 1 { 344 } else { 4 }),
            ErrorKind::BadMagic {
                format: if version == 1 {
                    "NIfTI-1 (magic `n+1`)"
                } else {
                    "NIfTI-2 (magic `n+2\\0\\r\\n\\x1a\\n`)"
                },
            },
        ));
    }
    let h = Header::parse(head, version, endian);
    let dim_at = if version == 1 { 40 } else { 16 };
    let mut warnings = Vec::new();

    // Axes.
    let rank = h.dim[0];
    if !(1..=7).contains(&rank) {
        return Err(err(
            dim_at,
            format!("dim[0] = {rank}: the number of axes must be 1 to 7"),
        ));
    }
    let rank = rank as usize;
    let d = |i: usize| if i <= rank { h.dim[i] } else { 1 };
    for i in 1..=rank {
        if h.dim[i] < 1 {
            return Err(err(
                dim_at,
                format!(
                    "dim[{i}] = {}: every axis needs at least one voxel",
                    h.dim[i]
                ),
            ));
        }
    }
    if let Some(what) = non_spatial_intent(h.intent_code) {
        let ia = if version == 1 { 68 } else { 504 };
        return Err(FormatError::new(
            name,
            at(ia),
            ErrorKind::NotSpatial(format!(
                "intent code {}: {what}, not a voxel grid; gtubes reads 3-D and 4-D scalar volumes",
                h.intent_code
            )),
        ));
    }
    if let Some(i) = (5..=7).find(|&i| d(i) > 1) {
        return Err(FormatError::new(
            name,
            at(dim_at),
            ErrorKind::NotSpatial(format!(
                "dim = {:?}: axis {i} has {} entries (vectors, tensors or a CIFTI matrix), not a \
                 3-D or 4-D scalar volume",
                &h.dim[..=rank],
                d(i)
            )),
        ));
    }
    let mut dims = [0u32; 3];
    for (a, x) in dims.iter_mut().enumerate() {
        *x = u32::try_from(d(a + 1)).map_err(|_| {
            let msg = format!(
                "dim[{}] = {} is more voxels than gtubes addresses",
                a + 1,
                d(a + 1)
            );
            FormatError::new(name, at(dim_at), ErrorKind::TooLarge(msg))
        })?;
    }
    let count = usize::try_from(d(4)).map_err(|_| err(dim_at, format!("dim[4] = {}", d(4))))?;
    let index = pick(name, index, count)?;

    // Type.
    let dt_at = if version == 1 { 70 } else { 12 };
    let (ty, tname, bits) = voxel_type(h.datatype).map_err(|what| {
        FormatError::new(
            name,
            at(dt_at),
            ErrorKind::BadHeader(format!(
                "datatype {} ({what}) is not read: gtubes keeps u8, i8, u16, i16, u32, i32, f32 \
                 and f64 scalars",
                h.datatype
            )),
        )
    })?;
    if h.bitpix != bits {
        return Err(err(
            dt_at + 2,
            format!(
                "bitpix {} does not match datatype {} ({tname}, {bits} bits)",
                h.bitpix, h.datatype
            ),
        ));
    }

    // Data position and size, checked before anything is read or allocated.
    let vo_at = if version == 1 { 108 } else { 168 };
    let vo = h.vox_offset;
    if !(vo.is_finite() && vo >= 0.0 && vo.fract() == 0.0 && vo < 2f64.powi(62)) {
        return Err(err(vo_at, format!("vox_offset {vo} is not a byte offset")));
    }
    let vo = vo as u64;
    if vo < hsize {
        return Err(err(
            vo_at,
            format!("vox_offset {vo} lies inside the {hsize}-byte header"),
        ));
    }
    let too_large = || {
        let msg = format!(
            "dims {:?} x {count} volumes of {} bytes overflow a byte count",
            dims,
            ty.size()
        );
        FormatError::new(name, at(dim_at), ErrorKind::TooLarge(msg))
    };
    let vol_bytes = dims
        .iter()
        .try_fold(ty.size() as u64, |acc, &n| acc.checked_mul(n as u64))
        .ok_or_else(too_large)?;
    let base = (index as u64)
        .checked_mul(vol_bytes)
        .and_then(|o| o.checked_add(vo))
        .ok_or_else(too_large)?;
    let end = base.checked_add(vol_bytes).ok_or_else(too_large)?;
    // A plain file must hold every volume it claims; a gzip stream is inflated only up to the
    // one asked for.
    let all_end = (count as u64)
        .checked_mul(vol_bytes)
        .and_then(|b| b.checked_add(vo))
        .ok_or_else(too_large)?;
    if usize::try_from(end).is_err() || gtubes_volume::Volume::voxel_count(dims).is_none() {
        return Err(too_large());
    }
    let gzip = src.is_gzip();
    let need = if gzip { end } else { all_end };
    let bytes = src.require(need, "the voxel data")?;
    let grid = Grid::canonical(dims, ty, endian, base);
    let voxels = grid.read(bytes);

    // Affine.
    let (affine, affine_source) = affine(&h, dims, &mut warnings, name);
    let (slope, inter) = if h.slope.is_finite() && h.slope != 0.0 {
        let inter = if h.inter.is_finite() { h.inter } else { 0.0 };
        (h.slope, inter)
    } else {
        (1.0, 0.0)
    };
    let volume =
        Volume::new(dims, voxels, affine, slope, inter).map_err(|e| volume_error(name, e))?;
    let endian_name = match endian {
        Endian::Little => "little-endian",
        Endian::Big => "big-endian",
    };
    let stored_type = if ty.size() == 1 {
        tname.to_string()
    } else {
        format!("{tname} {endian_name}")
    };
    let description = if !h.intent_name.is_empty() {
        h.intent_name.clone()
    } else {
        h.descrip.clone()
    };
    Ok(LoadedVolume {
        volume,
        format: if h.version == 1 {
            VolumeFormat::Nifti1
        } else {
            VolumeFormat::Nifti2
        },
        gzip,
        count,
        index,
        stored_type,
        affine_source,
        description,
        warnings,
    })
}

/// The index → RAS+ mm affine by nibabel's rule (module docs).
fn affine(
    h: &Header,
    dims: [u32; 3],
    warnings: &mut Vec<String>,
    name: &str,
) -> (Affine, AffineSource) {
    match h.space_units {
        1 | 3 => {
            warnings.push(format!(
            "{name}: xyzt_units says the axes are in {}; the affine is used as millimetres, as \
             nibabel and the tractography readers use it",
            if h.space_units == 1 { "metres" } else { "microns" }
        ))
        }
        _ => {}
    }
    if h.sform_code > 0 {
        if Affine(h.srow).inverse().is_some() {
            return (Affine(h.srow), AffineSource::Sform);
        }
        warnings.push(format!(
            "{name}: sform_code {} but the sform {:?} is singular or not finite; using the {}",
            h.sform_code,
            h.srow,
            if h.qform_code > 0 {
                "qform"
            } else {
                "voxel sizes"
            }
        ));
    }
    let zoom = |i: usize| {
        let z = h.pixdim[i];
        if z.is_finite() && z > 0.0 {
            z
        } else {
            1.0
        }
    };
    if h.qform_code > 0 {
        return (
            qform(
                h.quatern,
                h.qoffset,
                [zoom(1), zoom(2), zoom(3)],
                h.pixdim[0],
            ),
            AffineSource::Qform,
        );
    }
    if (1..=3).any(|i| zoom(i) != h.pixdim[i]) {
        warnings.push(format!(
            "{name}: no sform or qform, and pixdim {:?} has a voxel size that is not positive; \
             1 mm is used for it",
            &h.pixdim[1..4]
        ));
    }
    let z = [-zoom(1), zoom(2), zoom(3)];
    let mut m = [[0.0; 4]; 3];
    for a in 0..3 {
        m[a][a] = z[a];
        m[a][3] = -(dims[a] as f64 - 1.0) / 2.0 * z[a];
    }
    (Affine(m), AffineSource::Pixdim)
}

/// nifti1_io's `quatern_to_mat44`, in f64.
pub(crate) fn qform(bcd: [f64; 3], offset: [f64; 3], zoom: [f64; 3], qfac: f64) -> Affine {
    let [mut b, mut c, mut d] = bcd;
    let s = b * b + c * c + d * d;
    let mut a = 1.0 - s;
    if a < 1e-7 {
        let n = 1.0 / s.sqrt();
        b *= n;
        c *= n;
        d *= n;
        a = 0.0;
    } else {
        a = a.sqrt();
    }
    let zs = if qfac < 0.0 { -zoom[2] } else { zoom[2] };
    let r = [
        [
            a * a + b * b - c * c - d * d,
            2.0 * (b * c - a * d),
            2.0 * (b * d + a * c),
        ],
        [
            2.0 * (b * c + a * d),
            a * a + c * c - b * b - d * d,
            2.0 * (c * d - a * b),
        ],
        [
            2.0 * (b * d - a * c),
            2.0 * (c * d + a * b),
            a * a + d * d - c * c - b * b,
        ],
    ];
    let z = [zoom[0], zoom[1], zs];
    let mut m = [[0.0; 4]; 3];
    for row in 0..3 {
        for col in 0..3 {
            m[row][col] = r[row][col] * z[col];
        }
        m[row][3] = offset[row];
    }
    Affine(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minimal NIfTI-1 file: header fields set by `f`, then `data` at `vox_offset` 352.
    pub(crate) fn nifti1(
        e: Endian,
        dims: [i16; 8],
        datatype: i16,
        bitpix: i16,
        data: &[u8],
    ) -> Vec<u8> {
        let mut b = vec![0u8; 352];
        let put16 = |b: &mut Vec<u8>, at: usize, v: i16| {
            let x = match e {
                Endian::Little => v.to_le_bytes(),
                Endian::Big => v.to_be_bytes(),
            };
            b[at..at + 2].copy_from_slice(&x);
        };
        let put32 = |b: &mut Vec<u8>, at: usize, v: u32| {
            let x = match e {
                Endian::Little => v.to_le_bytes(),
                Endian::Big => v.to_be_bytes(),
            };
            b[at..at + 4].copy_from_slice(&x);
        };
        put32(&mut b, 0, 348);
        for (i, &d) in dims.iter().enumerate() {
            put16(&mut b, 40 + 2 * i, d);
        }
        put16(&mut b, 70, datatype);
        put16(&mut b, 72, bitpix);
        for i in 0..4 {
            put32(&mut b, 76 + 4 * i, 1f32.to_bits());
        }
        put32(&mut b, 108, 352f32.to_bits());
        b[344..348].copy_from_slice(b"n+1\0");
        b.extend_from_slice(data);
        b
    }

    #[test]
    fn both_byte_orders_and_the_pixdim_fallback() {
        for e in [Endian::Little, Endian::Big] {
            let vals: [i16; 6] = [-3, 7, 300, -32768, 32767, 0];
            let data: Vec<u8> = vals
                .iter()
                .flat_map(|v| match e {
                    Endian::Little => v.to_le_bytes(),
                    Endian::Big => v.to_be_bytes(),
                })
                .collect();
            let f = nifti1(e, [3, 3, 2, 1, 1, 1, 1, 1], 4, 16, &data);
            let l = parse_nifti("t.nii", &f, None).unwrap();
            assert_eq!(l.volume.dims(), [3, 2, 1]);
            assert_eq!(l.volume.value(2, 0, 0), 300.0);
            assert_eq!(l.volume.value(0, 1, 0), -32768.0);
            assert_eq!(l.affine_source, AffineSource::Pixdim);
            // nibabel: diag(-1, 1, 1), centred: x = -(i - 1), y = j - 0.5.
            let w = l.volume.to_world().apply([0.0, 0.0, 0.0]);
            assert_eq!(w, [1.0, -0.5, 0.0]);
        }
    }

    #[test]
    fn a_singular_sform_falls_back_to_the_qform_with_a_warning() {
        let mut f = nifti1(Endian::Little, [3, 2, 2, 2, 1, 1, 1, 1], 2, 8, &[1; 8]);
        f[254..256].copy_from_slice(&1i16.to_le_bytes()); // sform_code 1, srow all zero
        f[252..254].copy_from_slice(&1i16.to_le_bytes()); // qform_code 1, identity quaternion
        f[123] = 3; // microns
        let l = parse_nifti("s.nii", &f, None).unwrap();
        assert_eq!(l.affine_source, AffineSource::Qform);
        assert_eq!(l.volume.to_world().apply([1.0, 1.0, 1.0]), [1.0, 1.0, 1.0]);
        assert_eq!(l.warnings.len(), 2, "{:?}", l.warnings);
        assert!(l.warnings[0].contains("microns") && l.warnings[1].contains("singular"));
    }

    #[test]
    fn quaternion_edge_case_renormalises() {
        // b² + c² + d² = 1 - 1e-9: a = 0, (b, c, d) renormalised: a rotation by π.
        let s = (1.0f64 - 1e-9).sqrt();
        let m = qform([0.0, 0.0, s], [0.0; 3], [2.0, 2.0, 2.2], -1.0);
        // Rotation by π about z: diag(-1, -1, 1), times zooms, qfac flips z.
        let want = [[-2.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, -2.2]];
        for (got, want) in m.0.iter().zip(want) {
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-12, "{:?}", m.0);
            }
        }
    }

    #[test]
    fn hostile_headers_are_named_errors() {
        let e = |f: &[u8]| parse_nifti("h.nii", f, None).unwrap_err().to_string();
        let ok = nifti1(Endian::Little, [3, 2, 2, 2, 1, 1, 1, 1], 2, 8, &[1; 8]);
        // bitpix mismatch
        let mut f = ok.clone();
        f[72] = 16;
        assert!(
            e(&f).contains("bitpix 16 does not match datatype 2"),
            "{}",
            e(&f)
        );
        assert!(e(&f).starts_with("h.nii: byte 72:"));
        // vox_offset past the end
        let mut f = ok.clone();
        f[108..112].copy_from_slice(&1e6f32.to_le_bytes());
        assert!(e(&f).contains("truncated"), "{}", e(&f));
        // vox_offset inside the header
        let mut f = ok.clone();
        f[108..112].copy_from_slice(&100f32.to_le_bytes());
        assert!(e(&f).contains("inside the 348-byte header"), "{}", e(&f));
        // dims whose product overflows
        let f = nifti1(
            Endian::Little,
            [4, 32767, 32767, 32767, 32767, 1, 1, 1],
            64,
            64,
            &[],
        );
        assert!(
            e(&f).contains("overflow") || e(&f).contains("truncated"),
            "{}",
            e(&f)
        );
        // negative dim
        let f = nifti1(Endian::Little, [3, 2, -2, 2, 1, 1, 1, 1], 2, 8, &[0; 8]);
        assert!(e(&f).contains("dim[2] = -2"), "{}", e(&f));
        // a fifth axis
        let f = nifti1(Endian::Little, [5, 2, 2, 2, 1, 3, 1, 1], 2, 8, &[0; 24]);
        assert!(
            e(&f).contains("not a 3-D or 4-D scalar volume"),
            "{}",
            e(&f)
        );
        // complex data
        let f = nifti1(Endian::Little, [3, 1, 1, 1, 1, 1, 1, 1], 32, 64, &[0; 8]);
        assert!(e(&f).contains("complex64"), "{}", e(&f));
        // truncated header
        assert!(e(&ok[..200]).contains("truncated"), "{}", e(&ok[..200]));
        // out-of-range volume
        let x = parse_nifti("h.nii", &ok, Some(1)).unwrap_err().to_string();
        assert!(x.contains("volume 1") && x.contains("1 volume"), "{x}");
    }
}
