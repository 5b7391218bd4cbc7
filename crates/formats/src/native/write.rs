//! Writing `.gtubes`: plan the layout (TOC, then each array at the next multiple of 64), hash
//! each array, then stream header, TOC and arrays in 64 KiB chunks, so memory use does not
//! grow with the file.

use std::io::{self, Write};

use gtubes_math::Sphere;
use gtubes_tubes::NO_PARENT;

use super::index::{Covered, IndexBuilder, INDEX};
use super::{
    align_up, ent, hdr, Dtype, COLORS, ENTRY_LEN, FLAG_RADIUS_IS_DEFAULT, HEADER_LEN, LINES,
    LINE_ATTR, MAJOR, MINOR, MINOR_INDEXED, NAME_LEN, NATIVE_MAGIC, PARENT, POINT_ATTR, POINT_TYPE,
    SPHERES,
};
use crate::{Loaded, Per};

/// Where an array's values come from; each is encoded little-endian in chunks.
enum Source<'a> {
    Spheres(&'a [Sphere]),
    U32(&'a [u32]),
    I32(&'a [i32]),
    F32(&'a [f32]),
    Rgb(&'a [[f32; 3]]),
    Bytes(Vec<u8>),
}

/// Elements encoded per chunk (at most 16 bytes each: 64 KiB buffers).
const CHUNK: usize = 4096;

impl Source<'_> {
    /// Calls `f` with the array's little-endian bytes, a chunk at a time.
    fn emit(&self, f: &mut dyn FnMut(&[u8]) -> io::Result<()>) -> io::Result<()> {
        fn each<T>(
            s: &[T],
            f: &mut dyn FnMut(&[u8]) -> io::Result<()>,
            enc: impl Fn(&T, &mut Vec<u8>),
        ) -> io::Result<()> {
            let mut buf = Vec::with_capacity(16 * CHUNK);
            for c in s.chunks(CHUNK) {
                buf.clear();
                for v in c {
                    enc(v, &mut buf);
                }
                f(&buf)?;
            }
            Ok(())
        }
        let words = |b: &mut Vec<u8>, vs: &[f32]| {
            for v in vs {
                b.extend_from_slice(&v.to_le_bytes());
            }
        };
        match self {
            Source::Spheres(s) => each(s, f, |p, b| {
                words(b, &[p.center.x, p.center.y, p.center.z, p.radius])
            }),
            Source::U32(s) => each(s, f, |v, b| b.extend_from_slice(&v.to_le_bytes())),
            Source::I32(s) => each(s, f, |v, b| b.extend_from_slice(&v.to_le_bytes())),
            Source::F32(s) => each(s, f, |v, b| b.extend_from_slice(&v.to_le_bytes())),
            Source::Rgb(s) => each(s, f, |c, b| words(b, c)),
            Source::Bytes(s) => s.chunks(16 * CHUNK).try_for_each(f),
        }
    }
}

struct Array<'a> {
    name: String,
    dtype: Dtype,
    components: u32,
    count: u64,
    per: Per,
    src: Source<'a>,
}

/// The longest attribute name that fits a TOC entry after its `point/` or `line/` prefix.
pub(crate) fn max_attribute_name(per: Per) -> usize {
    NAME_LEN
        - match per {
            Per::Point => POINT_ATTR.len(),
            Per::Line => LINE_ATTR.len(),
        }
}

/// Writes `data` as `.gtubes`. The caller has checked that `data` is consistent
/// (`save::check`): attribute lengths, names that fit, `lines` equal to the roots.
pub(crate) fn write_native(w: &mut dyn Write, data: &Loaded) -> io::Result<()> {
    let t = &data.tubes;
    let (points, lines) = (t.points().len() as u64, data.lines.len() as u64);
    let mut arrays = vec![
        Array {
            name: SPHERES.into(),
            dtype: Dtype::F32,
            components: 4,
            count: points,
            per: Per::Point,
            src: Source::Spheres(t.points()),
        },
        Array {
            name: PARENT.into(),
            dtype: Dtype::U32,
            components: 1,
            count: points,
            per: Per::Point,
            src: Source::U32(t.parent()),
        },
        Array {
            name: LINES.into(),
            dtype: Dtype::U32,
            components: 1,
            count: lines,
            per: Per::Line,
            src: Source::U32(&data.lines),
        },
    ];
    debug_assert!(t
        .parent()
        .iter()
        .all(|&p| p == NO_PARENT || (p as u64) < points));
    if !data.point_type.is_empty() {
        arrays.push(Array {
            name: POINT_TYPE.into(),
            dtype: Dtype::I32,
            components: 1,
            count: points,
            per: Per::Point,
            src: Source::I32(&data.point_type),
        });
    }
    if !t.colors().is_empty() {
        arrays.push(Array {
            name: COLORS.into(),
            dtype: Dtype::F32,
            components: 3,
            count: points,
            per: Per::Point,
            src: Source::Rgb(t.colors()),
        });
    }
    for a in &data.attributes {
        let (prefix, count) = match a.per {
            Per::Point => (POINT_ATTR, points),
            Per::Line => (LINE_ATTR, lines),
        };
        arrays.push(Array {
            name: format!("{prefix}{}", a.name),
            dtype: Dtype::F32,
            components: a.components as u32,
            count,
            per: a.per,
            src: Source::F32(&a.values),
        });
    }

    // The brick index (1.1): chunk boxes from the spheres, chunk CRCs from each per-point
    // array's bytes in the checksum pass below; last in the TOC and the file.
    let covered: Vec<Covered> = arrays
        .iter()
        .enumerate()
        .filter(|(_, a)| a.per == Per::Point)
        .map(|(k, a)| Covered {
            toc: k as u32,
            bytes_per_point: a.components as u64 * a.dtype.size(),
        })
        .collect();
    let mut index = IndexBuilder::new(points, covered);
    if let Some(ix) = &mut index {
        let s = t.points();
        ix.points(0, s, t.parent(), |_, p| Some(s[p as usize]));
    }
    let covering: Vec<Option<usize>> = {
        let mut k = 0;
        arrays
            .iter()
            .map(|a| {
                (a.per == Per::Point).then(|| {
                    k += 1;
                    k - 1
                })
            })
            .collect()
    };

    // Layout and checksums.
    let toc_offset = HEADER_LEN as u64;
    let count = arrays.len() + usize::from(index.is_some());
    let mut at = align_up(toc_offset + (count * ENTRY_LEN) as u64);
    let mut toc = vec![0u8; count * ENTRY_LEN];
    let mut offsets = Vec::with_capacity(count);
    let mut file_size = at;
    let mut crcs = Vec::with_capacity(count);
    for (k, a) in arrays.iter().enumerate() {
        let mut h = crc32fast::Hasher::new();
        a.src.emit(&mut |b| {
            h.update(b);
            if let (Some(ix), Some(c)) = (&mut index, covering[k]) {
                ix.bytes(c, b);
            }
            Ok(())
        })?;
        crcs.push(h.finalize());
    }
    if let Some(ix) = index {
        let bytes = ix.finish(points);
        crcs.push(crc32fast::hash(&bytes));
        arrays.push(Array {
            name: INDEX.into(),
            dtype: Dtype::U8,
            components: 1,
            count: points,
            per: Per::Point,
            src: Source::Bytes(bytes),
        });
    }
    let minor = if arrays.iter().any(|a| a.name == INDEX) {
        MINOR_INDEXED
    } else {
        MINOR
    };
    for ((a, e), crc) in arrays.iter().zip(toc.chunks_exact_mut(ENTRY_LEN)).zip(crcs) {
        let len = a.count * a.components as u64 * a.dtype.size();
        e[..a.name.len()].copy_from_slice(a.name.as_bytes());
        e[ent::DTYPE..ent::DTYPE + 4].copy_from_slice(&a.dtype.code());
        put32(e, ent::COMPONENTS, a.components);
        put64(e, ent::COUNT, a.count);
        put64(e, ent::OFFSET, at);
        put64(e, ent::BYTE_LENGTH, len);
        put32(e, ent::PER, if a.per == Per::Point { 0 } else { 1 });
        put32(e, ent::CRC, crc);
        offsets.push(at);
        file_size = at + len;
        at = align_up(file_size);
    }
    let mut header = [0u8; HEADER_LEN];
    header[..8].copy_from_slice(NATIVE_MAGIC);
    header[hdr::MAJOR..hdr::MAJOR + 2].copy_from_slice(&MAJOR.to_le_bytes());
    header[hdr::MINOR..hdr::MINOR + 2].copy_from_slice(&minor.to_le_bytes());
    let flags = if data.radius_is_default {
        FLAG_RADIUS_IS_DEFAULT
    } else {
        0
    };
    put32(&mut header, hdr::FLAGS, flags);
    put64(&mut header, hdr::FILE_SIZE, file_size);
    put64(&mut header, hdr::POINTS, points);
    put64(&mut header, hdr::LINES, lines);
    put64(&mut header, hdr::TOC_OFFSET, toc_offset);
    put32(&mut header, hdr::TOC_COUNT, arrays.len() as u32);
    put32(&mut header, hdr::TOC_ENTRY_SIZE, ENTRY_LEN as u32);
    let mut h = crc32fast::Hasher::new();
    h.update(&header[..hdr::CRC]);
    h.update(&toc);
    put32(&mut header, hdr::CRC, h.finalize());

    // Stream it out.
    w.write_all(&header)?;
    w.write_all(&toc)?;
    let mut pos = toc_offset + toc.len() as u64;
    let zeros = [0u8; 64];
    for (a, &off) in arrays.iter().zip(&offsets) {
        w.write_all(&zeros[..(off - pos) as usize])?;
        a.src.emit(&mut |b| w.write_all(b))?;
        pos = off + a.count * a.components as u64 * a.dtype.size();
    }
    debug_assert_eq!(pos, file_size);
    Ok(())
}

pub(crate) fn put32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

pub(crate) fn put64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}
