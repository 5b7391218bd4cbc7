//! Reading `.gtubes`: check every header field and TOC entry against the file before any array
//! is touched, then build the [`TubeSet`] by bulk conversion (no per-point parsing).
//!
//! Order of checks, each an error naming the byte offset of the offending field:
//! 1. header: magic, major version, `file_size` equal to the real length, TOC inside the file;
//! 2. each TOC entry: name (UTF-8, NUL-padded), dtype, `count x components x size` without
//!    overflow and equal to `byte_length`, offset a multiple of 64, array inside the file after
//!    the TOC, count equal to the header's points or lines;
//! 3. arrays pairwise disjoint, names unique, the arrays this reader knows of the right shape;
//! 4. CRC-32 of header + TOC, then of each array it uses;
//! 5. the tube set itself ([`TubeSet::new`]: NaN, negative radius, parent range, cycles), and
//!    `lines` (when present) equal to the roots.
//!
//! The structural checks come before the checksums on purpose: a fuzzer or a mutation test
//! then reaches them without having to forge CRCs, and a wrong offset gets a message about the
//! offset, not a bare "checksum mismatch".
//!
//! Allocation is bounded by the file: every array this reader copies lies inside it, and the
//! outputs are at most 28 bytes per 16-byte input sphere.

use gtubes_math::Sphere;
use gtubes_tubes::TubeSet;

use super::index::INDEX;
use super::{
    align_up, ent, hdr, Dtype, ALIGN, COLORS, ENTRY_LEN, FLAG_RADIUS_IS_DEFAULT, HEADER_LEN, LINES,
    LINE_ATTR, MAJOR, NAME_LEN, NATIVE_MAGIC, PARENT, POINT_ATTR, POINT_TYPE, SPHERES,
};
use crate::bytes::{arr, copy_le};
use crate::error::tube_point;
use crate::{Attribute, ErrorKind, FormatError, Loaded, Location, Per};

/// One validated TOC entry: its array lies inside the file.
pub(crate) struct Entry {
    pub(crate) name: String,
    /// Byte offset of the entry in the file (for error locations).
    pub(crate) at: u64,
    pub(crate) dtype: Dtype,
    pub(crate) components: u64,
    pub(crate) offset: u64,
    pub(crate) len: u64,
    pub(crate) per: Per,
    pub(crate) crc: u32,
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(arr(b, at))
}
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(arr(b, at))
}
fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(arr(b, at))
}

/// The checked structure of a `.gtubes` file (steps 1 to 3 and the header's checksum): its
/// entries, which of them are the arrays this reader knows, the warnings about the others.
pub(crate) struct Layout {
    pub(crate) entries: Vec<Entry>,
    pub(crate) spheres: usize,
    pub(crate) parent: usize,
    pub(crate) point_type: Option<usize>,
    pub(crate) line_array: Option<usize>,
    pub(crate) colors: Option<usize>,
    /// The brick index `index/chunks` (format 1.1).
    pub(crate) index: Option<usize>,
    pub(crate) warnings: Vec<String>,
    /// The header's line count.
    pub(crate) lines: u64,
    pub(crate) flags: u32,
}

impl Layout {
    /// The attribute entries, in TOC order, with their names and what they are per.
    pub(crate) fn attributes(&self) -> impl Iterator<Item = (&Entry, &str, Per)> {
        self.entries
            .iter()
            .filter_map(|e| attribute_name(&e.name).map(|(a, per)| (e, a, per)))
    }
}

/// The bytes of array `e`, its CRC-32 checked.
pub(crate) fn checked<'b>(name: &str, bytes: &'b [u8], e: &Entry) -> Result<&'b [u8], FormatError> {
    let d = &bytes[e.offset as usize..(e.offset + e.len) as usize];
    let computed = gtubes_math::crc32(d);
    if computed != e.crc {
        return Err(crc_error(name, e, computed));
    }
    Ok(d)
}

/// The error of array `e` whose bytes have CRC-32 `computed`.
pub(crate) fn crc_error(name: &str, e: &Entry, computed: u32) -> FormatError {
    let kind = ErrorKind::Checksum {
        what: format!(
            "array `{}` (bytes {}..{})",
            e.name,
            e.offset,
            e.offset + e.len
        ),
        stored: e.crc,
        computed,
    };
    FormatError::new(name, Location::Offset(e.offset), kind)
}

/// The error of a header whose line count is not the number of roots.
pub(crate) fn lines_error(name: &str, lines: u64, roots: usize) -> FormatError {
    let msg = format!("the header gives {lines} lines but the points have {roots} roots");
    FormatError::new(
        name,
        Location::Offset(hdr::LINES as u64),
        ErrorKind::BadHeader(msg),
    )
}

/// The error of a `lines` array that is not the list of roots.
pub(crate) fn line_array_error(name: &str, e: &Entry) -> FormatError {
    let msg = "array `lines` is not the list of roots (points whose parent is 0xFFFFFFFF) in \
               increasing order"
        .to_string();
    FormatError::new(name, Location::Offset(e.offset), ErrorKind::BadHeader(msg))
}

/// Parses a `.gtubes` file held in memory (or memory-mapped). `name` is used only in errors.
pub fn parse_native(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    let l = layout(name, bytes)?;
    let data = |e: &Entry| checked(name, bytes, e);
    let e = &l.entries;

    // 5. Bulk conversion and validation.
    // The arrays are the values (little-endian `f32` x 4, `u32` with 0xFFFFFFFF for no
    // predecessor): copied in parallel, validated in parallel (`TubeSet::from_indices`).
    let spheres: Vec<Sphere> = copy_le(data(&e[l.spheres])?);
    let parent: Vec<u32> = copy_le(data(&e[l.parent])?);
    let tube_err = |e| {
        let loc = tube_point(&e).map_or(Location::None, Location::Point);
        FormatError::new(name, loc, ErrorKind::Tube(e))
    };
    let mut tubes = TubeSet::from_indices(spheres, parent).map_err(tube_err)?;
    if let Some(k) = l.colors {
        let (c, d) = (&e[k], data(&e[k])?);
        let c: Vec<[f32; 3]> = if c.dtype == Dtype::U8 {
            let f = |v: u8| v as f32 / 255.0;
            d.chunks_exact(4)
                .map(|c| [f(c[0]), f(c[1]), f(c[2])])
                .collect()
        } else {
            let f = |c: &[u8], k: usize| f32::from_le_bytes(arr(c, k));
            d.chunks_exact(12)
                .map(|c| [f(c, 0), f(c, 4), f(c, 8)])
                .collect()
        };
        tubes = tubes.with_colors(c).map_err(tube_err)?;
    }
    let point_type = match l.point_type {
        Some(k) => data(&e[k])?
            .chunks_exact(4)
            .map(|c| i32::from_le_bytes(arr(c, 0)))
            .collect(),
        None => Vec::new(),
    };
    let mut loaded = Loaded::plain(tubes, point_type, l.warnings.clone());
    loaded.radius_is_default = l.flags & FLAG_RADIUS_IS_DEFAULT != 0;
    if loaded.lines.len() as u64 != l.lines {
        return Err(lines_error(name, l.lines, loaded.lines.len()));
    }
    if let Some(k) = l.line_array {
        let d = data(&e[k])?;
        let same = d
            .chunks_exact(4)
            .zip(&loaded.lines)
            .all(|(c, &r)| u32::from_le_bytes(arr(c, 0)) == r);
        if !same {
            return Err(line_array_error(name, &e[k]));
        }
    }
    for (e, attr, per) in l.attributes() {
        let values = data(e)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(arr(c, 0)))
            .collect();
        loaded.attributes.push(Attribute {
            name: attr.to_string(),
            per,
            components: e.components as usize,
            values,
        });
    }
    Ok(loaded)
}

/// Steps 1 to 3 of the module docs and the header's checksum.
pub(crate) fn layout(name: &str, bytes: &[u8]) -> Result<Layout, FormatError> {
    let at = |o: usize| Location::Offset(o as u64);
    let bad = |loc: u64, msg: String| {
        FormatError::new(name, Location::Offset(loc), ErrorKind::BadHeader(msg))
    };
    let found = bytes.len() as u64;
    if bytes.len() < NATIVE_MAGIC.len() || &bytes[..NATIVE_MAGIC.len()] != NATIVE_MAGIC {
        let kind = ErrorKind::BadMagic { format: ".gtubes" };
        return Err(FormatError::new(name, at(0), kind));
    }
    if bytes.len() < HEADER_LEN {
        let kind = ErrorKind::Truncated {
            expected: HEADER_LEN as u64,
            found,
        };
        return Err(FormatError::new(name, at(8), kind));
    }

    // 1. Header.
    let (major, minor) = (u16_at(bytes, hdr::MAJOR), u16_at(bytes, hdr::MINOR));
    if major != MAJOR {
        let msg = format!("format version {major}.{minor}; this reader reads {MAJOR}.x");
        return Err(bad(hdr::MAJOR as u64, msg));
    }
    let file_size = u64_at(bytes, hdr::FILE_SIZE);
    if file_size > found {
        let kind = ErrorKind::Truncated {
            expected: file_size,
            found,
        };
        return Err(FormatError::new(name, at(hdr::FILE_SIZE), kind));
    }
    if file_size < found {
        let msg = format!(
            "the header gives a file size of {file_size} bytes but the file has {found}: \
             {} bytes too many",
            found - file_size
        );
        return Err(bad(hdr::FILE_SIZE as u64, msg));
    }
    let points = u64_at(bytes, hdr::POINTS);
    let lines = u64_at(bytes, hdr::LINES);
    let toc_offset = u64_at(bytes, hdr::TOC_OFFSET);
    let toc_count = u32_at(bytes, hdr::TOC_COUNT) as u64;
    let entry_size = u32_at(bytes, hdr::TOC_ENTRY_SIZE) as u64;
    if toc_offset < HEADER_LEN as u64 || !toc_offset.is_multiple_of(8) {
        let msg = format!("TOC offset {toc_offset} is not a multiple of 8 at or after byte 64");
        return Err(bad(hdr::TOC_OFFSET as u64, msg));
    }
    if entry_size < ENTRY_LEN as u64 || !entry_size.is_multiple_of(8) {
        let msg = format!("TOC entry size {entry_size} is not a multiple of 8 of at least 128");
        return Err(bad(hdr::TOC_ENTRY_SIZE as u64, msg));
    }
    // toc_count < 2^32 and entry_size < 2^32: the product fits in u64.
    let toc_end = toc_offset.checked_add(toc_count * entry_size);
    let toc_end = match toc_end {
        Some(e) if e <= file_size => e,
        _ => {
            let msg = format!(
                "a TOC of {toc_count} entries of {entry_size} bytes at byte {toc_offset} \
                 does not fit in the {file_size}-byte file"
            );
            return Err(bad(hdr::TOC_COUNT as u64, msg));
        }
    };

    // 2. Entries. toc_end <= file length, so all fields below are in bounds.
    let mut entries = Vec::with_capacity(toc_count as usize);
    for i in 0..toc_count {
        let e0 = (toc_offset + i * entry_size) as usize;
        entries.push(entry(name, bytes, e0, toc_end, points, lines)?);
    }

    // 3. Disjoint arrays, unique names.
    let mut spans: Vec<&Entry> = entries.iter().filter(|e| e.len > 0).collect();
    spans.sort_by_key(|e| e.offset);
    for w in spans.windows(2) {
        if w[0].offset + w[0].len > w[1].offset {
            let msg = format!(
                "array `{}` (bytes {}..{}) overlaps array `{}` (bytes {}..{})",
                w[1].name,
                w[1].offset,
                w[1].offset + w[1].len,
                w[0].name,
                w[0].offset,
                w[0].offset + w[0].len
            );
            return Err(bad(w[1].at + ent::OFFSET as u64, msg));
        }
    }
    let mut by_name: Vec<&Entry> = entries.iter().collect();
    by_name.sort_by(|a, b| a.name.cmp(&b.name).then(a.at.cmp(&b.at)));
    for w in by_name.windows(2) {
        if w[0].name == w[1].name {
            let msg = format!("array name `{}` is used twice", w[1].name);
            return Err(bad(w[1].at, msg));
        }
    }
    let find = |n: &str| entries.iter().position(|e| e.name == n);
    let shape = |e: &Entry, dtypes: &[Dtype], components: &[u64], per: Per| {
        let ok = dtypes.contains(&e.dtype) && components.contains(&e.components);
        if ok && e.per == per {
            return Ok(());
        }
        let want: Vec<String> = dtypes
            .iter()
            .zip(components)
            .map(|(d, c)| format!("{} x {c}", d.name()))
            .collect();
        let per = if per == Per::Point { "point" } else { "line" };
        let msg = format!(
            "array `{}` must be {} per {per}, found {} x {} per {}",
            e.name,
            want.join(" or "),
            e.dtype.name(),
            e.components,
            if e.per == Per::Point { "point" } else { "line" }
        );
        Err(bad(e.at + ent::DTYPE as u64, msg))
    };
    let need =
        |n: &str| find(n).ok_or_else(|| bad(hdr::TOC_COUNT as u64, format!("no `{n}` array")));
    let spheres = need(SPHERES)?;
    shape(&entries[spheres], &[Dtype::F32], &[4], Per::Point)?;
    let parent = need(PARENT)?;
    shape(&entries[parent], &[Dtype::U32], &[1], Per::Point)?;
    let point_type = find(POINT_TYPE);
    if let Some(k) = point_type {
        shape(&entries[k], &[Dtype::I32], &[1], Per::Point)?;
    }
    let line_array = find(LINES);
    if let Some(k) = line_array {
        shape(&entries[k], &[Dtype::U32], &[1], Per::Line)?;
    }
    let colors = find(COLORS);
    if let Some(k) = colors {
        shape(&entries[k], &[Dtype::F32, Dtype::U8], &[3, 4], Per::Point)?;
    }
    // The brick index (1.1): a whole reader does not use it (nor checks its CRC).
    let index = find(INDEX);
    if let Some(k) = index {
        shape(&entries[k], &[Dtype::U8], &[1], Per::Point)?;
    }
    let mut warnings = Vec::new();
    for e in &entries {
        if let Some((attr, per)) = attribute_name(&e.name) {
            if attr.is_empty() {
                return Err(bad(e.at, format!("attribute name `{}` is empty", e.name)));
            }
            shape(e, &[Dtype::F32], &[e.components], per)?;
        } else if ![SPHERES, PARENT, POINT_TYPE, LINES, COLORS, INDEX].contains(&e.name.as_str()) {
            warnings.push(format!(
                "{name}: byte {}: array `{}` is unknown to this reader (format {MAJOR}.{minor}); \
                 ignored",
                e.at, e.name
            ));
        }
    }

    // 4. Checksums: header + TOC, then each array used.
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[..hdr::CRC]);
    h.update(&bytes[toc_offset as usize..toc_end as usize]);
    let (stored, computed) = (u32_at(bytes, hdr::CRC), h.finalize());
    if stored != computed {
        let kind = ErrorKind::Checksum {
            what: "header and table of contents".into(),
            stored,
            computed,
        };
        return Err(FormatError::new(name, at(hdr::CRC), kind));
    }
    Ok(Layout {
        entries,
        spheres,
        parent,
        point_type,
        line_array,
        colors,
        index,
        warnings,
        lines,
        flags: u32_at(bytes, hdr::FLAGS),
    })
}

/// The attribute name and what it is per, for `point/NAME` and `line/NAME`.
fn attribute_name(array: &str) -> Option<(&str, Per)> {
    if let Some(a) = array.strip_prefix(POINT_ATTR) {
        Some((a, Per::Point))
    } else {
        array.strip_prefix(LINE_ATTR).map(|a| (a, Per::Line))
    }
}

/// Reads and checks TOC entry at byte `e0`; `toc_end <= bytes.len()` bounds every array.
fn entry(
    name: &str,
    bytes: &[u8],
    e0: usize,
    toc_end: u64,
    points: u64,
    lines: u64,
) -> Result<Entry, FormatError> {
    let bad = |field: usize, msg: String| {
        let loc = Location::Offset((e0 + field) as u64);
        FormatError::new(name, loc, ErrorKind::BadHeader(msg))
    };
    let raw = &bytes[e0..e0 + NAME_LEN];
    let len = raw.iter().position(|&b| b == 0).unwrap_or(NAME_LEN);
    let text = std::str::from_utf8(&raw[..len]).ok();
    let array = match text {
        Some(t) if !t.is_empty() && raw[len..].iter().all(|&b| b == 0) => t.to_string(),
        _ => {
            let shown = crate::error::show_token(&raw[..len]);
            let msg = format!("array name `{shown}` is not non-empty NUL-padded UTF-8");
            return Err(bad(0, msg));
        }
    };
    let code: [u8; 4] = arr(bytes, e0 + ent::DTYPE);
    let dtype = Dtype::from_code(code).ok_or_else(|| {
        let shown = crate::error::show_token(&code);
        let msg = format!("array `{array}`: unknown dtype `{shown}` (expected <f4, <u4, <i4, |u1)");
        bad(ent::DTYPE, msg)
    })?;
    let components = u32_at(bytes, e0 + ent::COMPONENTS) as u64;
    let count = u64_at(bytes, e0 + ent::COUNT);
    let offset = u64_at(bytes, e0 + ent::OFFSET);
    let byte_length = u64_at(bytes, e0 + ent::BYTE_LENGTH);
    let per = match u32_at(bytes, e0 + ent::PER) {
        0 => Per::Point,
        1 => Per::Line,
        p => {
            let msg = format!("array `{array}`: `per` is {p}; expected 0 (point) or 1 (line)");
            return Err(bad(ent::PER, msg));
        }
    };
    if components == 0 {
        return Err(bad(
            ent::COMPONENTS,
            format!("array `{array}` has 0 components"),
        ));
    }
    let (want, what) = match per {
        Per::Point => (points, "points"),
        Per::Line => (lines, "lines"),
    };
    if count != want {
        let msg = format!("array `{array}` has {count} tuples but the header gives {want} {what}");
        return Err(bad(ent::COUNT, msg));
    }
    let needed = count
        .checked_mul(components)
        .and_then(|v| v.checked_mul(dtype.size()));
    if needed != Some(byte_length) {
        let msg = match needed {
            Some(n) => format!(
                "array `{array}`: byte length {byte_length} but {count} x {components} x {} \
                 needs {n}",
                dtype.size()
            ),
            None => format!(
                "array `{array}`: {count} x {components} x {} bytes overflows 64 bits",
                dtype.size()
            ),
        };
        return Err(bad(ent::BYTE_LENGTH, msg));
    }
    if !offset.is_multiple_of(ALIGN) {
        let msg = format!("array `{array}`: offset {offset} is not a multiple of {ALIGN}");
        return Err(bad(ent::OFFSET, msg));
    }
    let file_size = bytes.len() as u64;
    let end = offset.checked_add(byte_length);
    if offset < align_up(toc_end) || end.is_none_or(|e| e > file_size) {
        let msg = format!(
            "array `{array}`: bytes {offset}..{} lie outside the data area (bytes {}..{file_size})",
            end.map_or("overflow".to_string(), |e| e.to_string()),
            align_up(toc_end)
        );
        return Err(bad(ent::OFFSET, msg));
    }
    Ok(Entry {
        name: array,
        at: e0 as u64,
        dtype,
        components,
        offset,
        len: byte_length,
        per,
        crc: u32_at(bytes, e0 + ent::CRC),
    })
}

/// Recomputes every checksum of a `.gtubes` file in place (each array's that lies inside the
/// file, then the header's), so a fuzzer or a mutation test that changed a field reaches the
/// checks behind the checksums. Does nothing to bytes that are not a plausible `.gtubes` file.
#[doc(hidden)]
pub fn reseal_native(bytes: &mut [u8]) {
    if bytes.len() < HEADER_LEN || &bytes[..8] != NATIVE_MAGIC {
        return;
    }
    let file = bytes.len() as u64;
    let toc_offset = u64_at(bytes, hdr::TOC_OFFSET);
    let toc_count = u32_at(bytes, hdr::TOC_COUNT) as u64;
    let entry_size = u32_at(bytes, hdr::TOC_ENTRY_SIZE) as u64;
    if entry_size < ENTRY_LEN as u64 || toc_offset < HEADER_LEN as u64 {
        return;
    }
    let toc_end = match toc_offset.checked_add(toc_count * entry_size) {
        Some(e) if e <= file => e,
        _ => return,
    };
    for i in 0..toc_count {
        let e0 = (toc_offset + i * entry_size) as usize;
        let offset = u64_at(bytes, e0 + ent::OFFSET);
        let len = u64_at(bytes, e0 + ent::BYTE_LENGTH);
        if let Some(end) = offset.checked_add(len).filter(|&e| e <= file) {
            let crc = crc32fast::hash(&bytes[offset as usize..end as usize]);
            bytes[e0 + ent::CRC..e0 + ent::CRC + 4].copy_from_slice(&crc.to_le_bytes());
        }
    }
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[..hdr::CRC]);
    h.update(&bytes[toc_offset as usize..toc_end as usize]);
    let crc = h.finalize();
    bytes[hdr::CRC..hdr::CRC + 4].copy_from_slice(&crc.to_le_bytes());
}
