//! The `.gtscene` file: a built [`Scene`] on disk, memory-mapped back with no parse and no
//! BVH build (docs/scene-format.md has the layout).
//!
//! Little-endian; a fixed header with the scene's scalars, a section table (kind, element
//! type and size, offset, length, count, CRC-32 of the bytes) and a CRC-32 of the header;
//! every section starts on a 64-byte boundary, so the mapped arrays are aligned for their
//! types (the map itself is page-aligned) and are used in place through `gtubes_math::Store` views.
//!
//! What is checked when:
//! - [`Scene::open`]: the magic, the version, the header's CRC, the file length the header
//!   records, every section inside the file, aligned and of the length its count needs,
//!   the counts consistent with each other, every predecessor index in range (and the links
//!   counted again), and the BVH's structure (child indices in range, a tree, depth within the
//!   traversal stack's bound, leaves inside the slots). Those are what traversal and shading
//!   index with, so a file that passes cannot make a query read out of bounds or loop. The
//!   predecessor pass reads that array (4 B per point) and the structure pass reads the child
//!   codes of the nodes; the spheres, colours and node boxes are not read (pages come in as
//!   rays touch them).
//! - [`verify`]: all of that plus the CRC-32 of every section (reads the whole file).
//! - [`SceneFile::part`] (`part.rs`): the checks of the header, then those of [`Scene::open`]
//!   for the nodes, leaves and predecessors a part reads, and no pass over the rest.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use gtubes_bvh::{Node4, Node8};
use gtubes_math::{Aabb, Plain, Sphere, Vec3};
use rayon::prelude::*;

use crate::part::SceneFile;
use crate::Scene;

/// The first 8 bytes of a `.gtscene` file.
pub const SCENE_MAGIC: &[u8; 8] = b"GTSCENE\0";

/// The layout version of scenes in the `f32` layout ([`Scene::save`]).
pub const SCENE_VERSION: u32 = 1;

/// The layout version of scenes in the compact layout (`CompactScene::save`): the same
/// header, section table and checks, other sections (docs/scene-format.md). A reader of
/// version 1 only refuses these files by their version.
pub const COMPACT_VERSION: u32 = 4;

/// Section starts are multiples of this.
pub(crate) const ALIGN: usize = 64;
/// Bytes of the fixed header before the section table.
const FIXED: usize = 112;
/// Bytes of one section-table entry.
pub(crate) const ENTRY: usize = 48;

/// A `.gtscene` that cannot be read or written: the file and the problem.
#[derive(Debug, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct SceneFileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong (with the byte offset where there is one).
    pub problem: String,
}

pub(crate) fn err(path: &Path, problem: impl Into<String>) -> SceneFileError {
    SceneFileError {
        path: path.to_path_buf(),
        problem: problem.into(),
    }
}

/// What a caller stores beside the scene: its own metadata (opaque bytes; the request layer
/// writes JSON for `gtubes info`) and the spheres a camera fit uses (in input order, which the
/// scene's BVH order has lost).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneExtras {
    /// Opaque bytes, returned as written.
    pub meta: Vec<u8>,
    /// Spheres returned as written.
    pub outline: Vec<Sphere>,
}

/// The sections, in file order. Every file has all of them (empty ones with count 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    Spheres = 1,
    Parent = 2,
    Colors = 3,
    Alpha = 4,
    Material = 5,
    InputIndex = 6,
    Nodes = 7,
    Meta = 8,
    Outline = 9,
}

pub(crate) const KINDS: [Kind; 9] = [
    Kind::Spheres,
    Kind::Parent,
    Kind::Colors,
    Kind::Alpha,
    Kind::Material,
    Kind::InputIndex,
    Kind::Nodes,
    Kind::Meta,
    Kind::Outline,
];

impl Kind {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Kind::Spheres => "spheres",
            Kind::Parent => "predecessors",
            Kind::Colors => "colours",
            Kind::Alpha => "opacities",
            Kind::Material => "material ids",
            Kind::InputIndex => "input indices",
            Kind::Nodes => "BVH nodes",
            Kind::Meta => "metadata",
            Kind::Outline => "outline",
        }
    }
}

/// Element type codes of the section table.
pub(crate) const T_U8: u32 = 1;
pub(crate) const T_U16: u32 = 2;
pub(crate) const T_U32: u32 = 3;
pub(crate) const T_RGBA8: u32 = 4;
pub(crate) const T_SPHERE: u32 = 5;
pub(crate) const T_NODE4: u32 = 6;
pub(crate) const T_NODE8: u32 = 7;
pub(crate) const T_QNODE: u32 = 12;
pub(crate) const T_BLOCK: u32 = 11;
pub(crate) const T_Q16: u32 = 10;

pub(crate) fn elem_size(t: u32) -> usize {
    match t {
        T_U8 => 1,
        T_U16 => 2,
        T_U32 => 4,
        T_RGBA8 => 4,
        T_SPHERE => 16,
        T_NODE4 => std::mem::size_of::<Node4>(),
        T_NODE8 => std::mem::size_of::<Node8>(),
        T_QNODE => 76,
        T_BLOCK => 24,
        T_Q16 => 8,
        _ => 0,
    }
}

/// One entry of the section table.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Section {
    pub(crate) kind: u32,
    pub(crate) elem: u32,
    pub(crate) offset: u64,
    pub(crate) length: u64,
    pub(crate) count: u64,
    pub(crate) crc: u32,
}

pub(crate) fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}
pub(crate) fn put_u64(b: &mut Vec<u8>, v: u64) {
    b.extend_from_slice(&v.to_le_bytes());
}
pub(crate) fn put_f32(b: &mut Vec<u8>, v: f32) {
    b.extend_from_slice(&v.to_le_bytes());
}
pub(crate) fn get_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}
pub(crate) fn get_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}
pub(crate) fn get_f32(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

pub(crate) fn header_len() -> usize {
    FIXED + ENTRY * KINDS.len() + 4
}

pub(crate) fn align_up(v: usize) -> usize {
    v.div_ceil(ALIGN) * ALIGN
}

/// The view of a slice of plain values as bytes.
pub(crate) fn bytes_of<T: Plain>(v: &[T]) -> &[u8] {
    // SAFETY: `T: Plain` has no padding, so every byte is initialised.
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

/// The scalars of the fixed header.
pub(crate) struct HeaderFields {
    pub(crate) file_len: u64,
    pub(crate) points: u64,
    pub(crate) links: u64,
    pub(crate) slots: u64,
    pub(crate) width: u32,
    pub(crate) uniform_material: u16,
    pub(crate) material_count: u32,
    pub(crate) bounds: Aabb,
    pub(crate) default_color: [f32; 3],
}

/// The header bytes (fixed part, section table in [`KINDS`] order, CRC-32 of both).
pub(crate) fn encode_header(f: &HeaderFields, sections: &[Section]) -> Vec<u8> {
    debug_assert_eq!(sections.len(), KINDS.len());
    let b = f.bounds;
    let mut h = Vec::with_capacity(header_len());
    h.extend_from_slice(SCENE_MAGIC);
    put_u32(&mut h, SCENE_VERSION);
    put_u32(&mut h, header_len() as u32);
    put_u32(&mut h, KINDS.len() as u32);
    put_u32(&mut h, 0);
    put_u64(&mut h, f.file_len);
    put_u64(&mut h, f.points);
    put_u64(&mut h, f.links);
    put_u64(&mut h, f.slots);
    put_u32(&mut h, f.width);
    put_u32(&mut h, u32::from(f.uniform_material));
    put_u32(&mut h, f.material_count);
    put_u32(&mut h, 0);
    for v in [b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z] {
        put_f32(&mut h, v);
    }
    for v in f.default_color {
        put_f32(&mut h, v);
    }
    put_u32(&mut h, 0);
    debug_assert_eq!(h.len(), FIXED);
    finish_header(h, sections)
}

/// Appends the section table (an [`ENTRY`]-byte entry per section) and the CRC-32 of all
/// header bytes to the fixed part `h`: the end of every layout's header.
pub(crate) fn finish_header(mut h: Vec<u8>, sections: &[Section]) -> Vec<u8> {
    for s in sections {
        put_u32(&mut h, s.kind);
        put_u32(&mut h, s.elem);
        put_u32(&mut h, elem_size(s.elem) as u32);
        put_u32(&mut h, 0);
        put_u64(&mut h, s.offset);
        put_u64(&mut h, s.length);
        put_u64(&mut h, s.count);
        put_u32(&mut h, s.crc);
        put_u32(&mut h, 0);
    }
    let hc = gtubes_math::crc32(&h);
    put_u32(&mut h, hc);
    h
}

impl Scene {
    /// Writes the scene and `extras` to `path` as a `.gtscene`: to a temporary file beside
    /// it, renamed over `path` once complete, so a failure never leaves a half-written file.
    pub fn save(&self, path: &Path, extras: &SceneExtras) -> Result<(), SceneFileError> {
        #[cfg(target_endian = "big")]
        return Err(err(
            path,
            "writing .gtscene files needs a little-endian CPU",
        ));
        let (node_elem, nodes) = match self.bvh.width() {
            8 => (T_NODE8, self.bvh.node_count()),
            _ => (T_NODE4, self.bvh.node_count()),
        };
        let data: [(Kind, u32, u64, &[u8]); 9] = [
            (
                Kind::Spheres,
                T_SPHERE,
                self.spheres.len() as u64,
                self.spheres.as_bytes(),
            ),
            (
                Kind::Parent,
                T_U32,
                self.parent.len() as u64,
                self.parent.as_bytes(),
            ),
            (
                Kind::Colors,
                T_RGBA8,
                self.colors.len() as u64,
                self.colors.as_bytes(),
            ),
            (
                Kind::Alpha,
                T_U16,
                self.alpha.len() as u64,
                self.alpha.as_bytes(),
            ),
            (
                Kind::Material,
                T_U16,
                self.material.len() as u64,
                self.material.as_bytes(),
            ),
            (
                Kind::InputIndex,
                T_U32,
                self.input_index.len() as u64,
                self.input_index.as_bytes(),
            ),
            (Kind::Nodes, node_elem, nodes as u64, self.bvh.node_bytes()),
            (Kind::Meta, T_U8, extras.meta.len() as u64, &extras.meta),
            (
                Kind::Outline,
                T_SPHERE,
                extras.outline.len() as u64,
                bytes_of(&extras.outline),
            ),
        ];
        let crcs: Vec<u32> = data.par_iter().map(|d| gtubes_math::crc32(d.3)).collect();
        let mut offset = align_up(header_len());
        let mut sections = Vec::new();
        for (d, &c) in data.iter().zip(&crcs) {
            sections.push(Section {
                kind: d.0 as u32,
                elem: d.1,
                offset: offset as u64,
                length: d.3.len() as u64,
                count: d.2,
                crc: c,
            });
            offset = align_up(offset + d.3.len());
        }
        let file_len = sections
            .last()
            .map_or(offset, |s| (s.offset + s.length) as usize);
        let h = encode_header(
            &HeaderFields {
                file_len: file_len as u64,
                points: self.spheres.len() as u64,
                links: self.links as u64,
                slots: self.bvh.len() as u64,
                width: self.bvh.width() as u32,
                uniform_material: self.uniform_material,
                material_count: self.material_count,
                bounds: self.bounds(),
                default_color: self.default_color,
            },
            &sections,
        );
        let bytes: Vec<&[u8]> = data.iter().map(|d| d.3).collect();
        write_file(path, &h, &sections, &bytes)
    }

    /// Memory-maps a `.gtscene` written by [`Scene::save`]: no parse, no BVH build; the
    /// checks of the module docs run, the data pages are read as rays need them. Returns the
    /// scene and the extras saved with it. ([`SceneFile`] reads a part of the file only.)
    pub fn open(path: &Path) -> Result<(Scene, SceneExtras), SceneFileError> {
        SceneFile::open(path)?.into_scene()
    }
}

/// True when `path` starts with [`SCENE_MAGIC`] (false when it cannot be read).
pub fn is_scene_file(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head == SCENE_MAGIC
}

/// The checks of [`Scene::open`] (or `CompactScene::open` for a compact file) plus the CRC-32
/// of every section: reads the whole file.
pub fn verify_scene_file(path: &Path) -> Result<(), SceneFileError> {
    if scene_file_version(path)? == COMPACT_VERSION {
        return crate::compact::verify(path);
    }
    let map = map(path)?;
    let t = Table::read(path, &map)?;
    let bad: Vec<&Section> = t
        .sections
        .par_iter()
        .filter(|s| gtubes_math::crc32(&map[s.range()]) != s.crc)
        .collect();
    if let Some(s) = bad.first() {
        return Err(err(
            path,
            format!(
                "{} section (bytes {}..{}): checksum mismatch, the data is corrupt",
                KINDS[s.kind as usize - 1].name(),
                s.offset,
                s.offset + s.length
            ),
        ));
    }
    drop(map);
    Scene::open(path).map(|_| ())
}

pub(crate) fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp{}", std::process::id()));
    path.with_file_name(name)
}

pub(crate) fn map(path: &Path) -> Result<Arc<memmap2::Mmap>, SceneFileError> {
    #[cfg(target_endian = "big")]
    return Err(err(
        path,
        "reading .gtscene files needs a little-endian CPU",
    ));
    let file = std::fs::File::open(path).map_err(|e| err(path, format!("cannot open: {e}")))?;
    // SAFETY: read-only; the hazard of a map (another process truncating or rewriting the
    // file while it is mapped: SIGBUS or torn values) is the one the `.gtubes` reader
    // accepts (gtubes-formats `native/map.rs`): gtubes never writes a file in place.
    let map =
        unsafe { memmap2::Mmap::map(&file) }.map_err(|e| err(path, format!("cannot map: {e}")))?;
    Ok(Arc::new(map))
}

/// The parsed, checked header.
pub(crate) struct Table {
    pub(crate) sections: Vec<Section>,
    pub(crate) points: usize,
    pub(crate) links: usize,
    pub(crate) width: u32,
    pub(crate) uniform_material: u16,
    pub(crate) material_count: u32,
    pub(crate) bounds: Aabb,
    pub(crate) default_color: [f32; 3],
}

impl Section {
    pub(crate) fn range(&self) -> std::ops::Range<usize> {
        self.offset as usize..(self.offset + self.length) as usize
    }
}

/// The version of the `.gtscene` in `b` (its magic checked): [`SCENE_VERSION`] for the
/// `f32` layout, [`COMPACT_VERSION`] for the compact one.
pub(crate) fn version_of(path: &Path, b: &[u8]) -> Result<u32, SceneFileError> {
    if b.len() < 8 || &b[..8] != SCENE_MAGIC {
        return Err(err(path, "not a .gtscene file (wrong magic at byte 0)"));
    }
    if b.len() < 16 {
        return Err(err(
            path,
            format!("truncated: {} bytes, shorter than the header", b.len()),
        ));
    }
    let version = get_u32(b, 8);
    if version != SCENE_VERSION && version != COMPACT_VERSION {
        return Err(err(
            path,
            format!(
                ".gtscene version {version}; this gtubes reads versions {SCENE_VERSION} (f32 \
                 layout) and {COMPACT_VERSION} (compact layout) (build the scene again with \
                 `gtubes build`)"
            ),
        ));
    }
    Ok(version)
}

/// The version of the `.gtscene` at `path` (reads its first 16 bytes).
pub fn scene_file_version(path: &Path) -> Result<u32, SceneFileError> {
    use std::io::Read;
    let mut head = Vec::with_capacity(16);
    std::fs::File::open(path)
        .and_then(|f| f.take(16).read_to_end(&mut head))
        .map_err(|e| err(path, format!("cannot open: {e}")))?;
    version_of(path, &head)
}

/// The checks every layout's header shares: magic, `version`, the header length `hl` and the
/// section count `kinds`, the header CRC, the recorded file length.
pub(crate) fn check_prelude(
    path: &Path,
    b: &[u8],
    version: u32,
    hl: usize,
    kinds: usize,
) -> Result<(), SceneFileError> {
    let len = b.len();
    let v = version_of(path, b)?;
    if v != version {
        let layout = |v: u32| if v == SCENE_VERSION { "f32" } else { "compact" };
        return Err(err(
            path,
            format!(
                "a scene in the {} layout (version {v}), read as one in the {} layout \
                 (version {version})",
                layout(v),
                layout(version)
            ),
        ));
    }
    if get_u32(b, 12) as usize != hl || get_u32(b, 16) as usize != kinds {
        return Err(err(
            path,
            format!(
                "header length {} or section count {} wrong at byte 12 (expected {hl} and \
                 {kinds})",
                get_u32(b, 12),
                get_u32(b, 16),
            ),
        ));
    }
    if len < hl {
        return Err(err(
            path,
            format!("truncated: {len} bytes, shorter than the {hl}-byte header"),
        ));
    }
    let stored = get_u32(b, hl - 4);
    if gtubes_math::crc32(&b[..hl - 4]) != stored {
        return Err(err(path, "header checksum mismatch: the header is corrupt"));
    }
    let file_len = get_u64(b, 24);
    if file_len != len as u64 {
        return Err(err(
            path,
            format!("truncated or extended: {len} bytes, the header records {file_len}"),
        ));
    }
    Ok(())
}

/// Reads and checks the section table entry `i` at byte `at` of a `len`-byte file with an
/// `hl`-byte header: its kind, an element type of `want`, inside the file, aligned, its length
/// that of its count.
pub(crate) fn read_section(
    path: &Path,
    b: &[u8],
    (i, at, hl): (usize, usize, usize),
    (kind, name, want): (u32, &str, &[u32]),
) -> Result<Section, SceneFileError> {
    let len = b.len();
    let s = Section {
        kind: get_u32(b, at),
        elem: get_u32(b, at + 4),
        offset: get_u64(b, at + 16),
        length: get_u64(b, at + 24),
        count: get_u64(b, at + 32),
        crc: get_u32(b, at + 40),
    };
    let bad = |m: String| Err(err(path, m));
    if s.kind != kind || !want.contains(&s.elem) {
        return bad(format!(
            "section table entry {i} (byte {at}): kind {} element {}, expected the {name} \
             section",
            s.kind, s.elem
        ));
    }
    let end = s.offset.checked_add(s.length);
    if end.is_none_or(|e| e > len as u64) || (s.offset as usize) < hl {
        return bad(format!(
            "truncated: the {name} section at bytes {}..{} lies past the end of the file \
             ({len} bytes)",
            s.offset,
            s.offset.saturating_add(s.length)
        ));
    }
    if !(s.offset as usize).is_multiple_of(ALIGN) {
        return bad(format!(
            "the {name} section at byte {} is not {ALIGN}-byte aligned",
            s.offset
        ));
    }
    if s.count.checked_mul(elem_size(s.elem) as u64) != Some(s.length) {
        return bad(format!(
            "the {name} section holds {} bytes for {} elements of {} bytes",
            s.length,
            s.count,
            elem_size(s.elem)
        ));
    }
    Ok(s)
}

/// Writes `header` and the sections' `data` at their offsets to a temporary file beside
/// `path`, synced and renamed over it; on failure the temporary file is removed.
pub(crate) fn write_file(
    path: &Path,
    header: &[u8],
    sections: &[Section],
    data: &[&[u8]],
) -> Result<(), SceneFileError> {
    let tmp = temp_path(path);
    let write = || -> std::io::Result<()> {
        let mut f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(&tmp)?);
        f.write_all(header)?;
        let mut at = header.len();
        for (s, d) in sections.iter().zip(data) {
            f.write_all(&[0u8; ALIGN][..s.offset as usize - at])?;
            f.write_all(d)?;
            at = (s.offset + s.length) as usize;
        }
        f.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(path, format!("cannot write: {e}"))
    })
}

/// Memory-maps `path` read-only (the hazard is the one documented at [`map`]).
pub(crate) fn map_file(path: &Path) -> Result<Arc<memmap2::Mmap>, SceneFileError> {
    map(path)
}

impl Section {
    /// The section's bytes in `b`.
    pub(crate) fn bytes<'b>(&self, b: &'b [u8]) -> &'b [u8] {
        &b[self.range()]
    }
}

impl Table {
    pub(crate) fn read(path: &Path, b: &[u8]) -> Result<Table, SceneFileError> {
        check_prelude(path, b, SCENE_VERSION, header_len(), KINDS.len())?;
        let hl = header_len();
        let points = get_u64(b, 32);
        let links = get_u64(b, 40);
        let slots = get_u64(b, 48);
        let width = get_u32(b, 56);
        let uniform_material = get_u32(b, 60);
        let material_count = get_u32(b, 64);
        let f = |i: usize| get_f32(b, 72 + 4 * i);
        let bounds = Aabb::new(Vec3::new(f(0), f(1), f(2)), Vec3::new(f(3), f(4), f(5)));
        let default_color = [f(6), f(7), f(8)];
        let bad = |m: String| Err(err(path, m));
        if slots != points || !(width == 4 || width == 8) || uniform_material > u16::MAX as u32 {
            return bad(format!(
                "inconsistent header: {points} points, {slots} slots, width {width}, \
                 material {uniform_material}"
            ));
        }
        let mut sections = Vec::new();
        for (i, &k) in KINDS.iter().enumerate() {
            let at = FIXED + ENTRY * i;
            let name = k.name();
            let want: &[u32] = match k {
                Kind::Spheres | Kind::Outline => &[T_SPHERE],
                Kind::Parent | Kind::InputIndex => &[T_U32],
                Kind::Colors => &[T_RGBA8],
                Kind::Alpha | Kind::Material => &[T_U16],
                Kind::Nodes if width == 8 => &[T_NODE8],
                Kind::Nodes => &[T_NODE4],
                Kind::Meta => &[T_U8],
            };
            let s = read_section(path, b, (i, at, hl), (k as u32, name, want))?;
            let per_point = matches!(
                k,
                Kind::Colors | Kind::Alpha | Kind::Material | Kind::InputIndex
            );
            let count_ok = match k {
                Kind::Spheres | Kind::Parent => s.count == points,
                _ if per_point => s.count == 0 || s.count == points,
                Kind::Nodes => s.count >= 1,
                _ => true,
            };
            if !count_ok {
                return bad(format!(
                    "the {name} section holds {} elements for {points} points",
                    s.count
                ));
            }
            sections.push(s);
        }
        Ok(Table {
            sections,
            points: points as usize,
            links: links as usize,
            width,
            uniform_material: uniform_material as u16,
            material_count,
            bounds,
            default_color,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::Ray;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("gtscene-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A scene with colours, opacities and several materials, so every section has data.
    fn scene() -> (Scene, SceneExtras) {
        scene_wide(true)
    }

    fn scene_wide(wide8: bool) -> (Scene, SceneExtras) {
        let set = gtubes_gen::demo_neuron(3);
        let n = set.len();
        let set = set
            .with_colors((0..n).map(|i| [(i % 7) as f32 / 7.0, 0.5, 0.2]).collect())
            .unwrap()
            .with_opacity((0..n).map(|i| 0.5 + (i % 3) as f32 / 6.0).collect())
            .unwrap()
            .with_materials((0..n).map(|i| (i % 3) as u16).collect())
            .unwrap();
        let mut opts = crate::SceneOptions {
            keep_input_index: true,
            ..crate::SceneOptions::default()
        };
        opts.bvh.wide8 = wide8;
        let extras = SceneExtras {
            meta: b"{\"a\": 1}".to_vec(),
            outline: set.points()[..5].to_vec(),
        };
        (Scene::build_with(&set, &opts), extras)
    }

    /// Rays through the scene's box from every side, as (hit or not, bits of every field).
    fn trace(s: &Scene) -> Vec<Option<[u32; 12]>> {
        let b = s.bounds();
        let (c, e) = ((b.min + b.max) * 0.5, (b.max - b.min).length());
        let mut out = Vec::new();
        for i in 0..400 {
            let a = i as f32 * 0.61;
            let dir = Vec3::new(a.cos(), (i as f32 * 0.37).sin(), a.sin()).normalize();
            let o = c - dir * e + Vec3::new(0.0, (i % 20) as f32 - 10.0, 0.0) * (e * 0.01);
            let h = s.closest(&Ray::new(o, dir), 0.0, f32::INFINITY);
            out.push(h.map(|h| {
                [
                    h.t.to_bits(),
                    h.normal.x.to_bits(),
                    h.normal.y.to_bits(),
                    h.normal.z.to_bits(),
                    h.color[0].to_bits(),
                    h.color[1].to_bits(),
                    h.color[2].to_bits(),
                    h.slot,
                    h.u.to_bits(),
                    h.alpha.to_bits(),
                    u32::from(h.material),
                    s.point_of(h.slot).unwrap_or(u32::MAX),
                ]
            }));
            assert_eq!(
                s.occluded(&Ray::new(o, dir), 0.0, f32::INFINITY),
                out.last().unwrap().is_some()
            );
        }
        assert!(
            out.iter().filter(|h| h.is_some()).count() > 50,
            "the rays miss"
        );
        out
    }

    #[test]
    fn saved_scene_opens_mapped_and_traces_bit_for_bit() {
        let d = dir("round");
        // 8-wide nodes (where the CPU has AVX2) and 4-wide ones.
        for wide8 in [true, false] {
            let (s, extras) = scene_wide(wide8);
            let p = d.join(format!("s{wide8}.gtscene"));
            s.save(&p, &extras).unwrap();
            assert!(is_scene_file(&p));
            let (m, back) = Scene::open(&p).unwrap();
            assert!(m.is_mapped() && !s.is_mapped());
            assert_eq!(m.bvh_width(), s.bvh_width());
            assert_eq!(back, extras);
            assert_eq!(m.memory(), s.memory());
            assert_eq!((m.points(), m.links()), (s.points(), s.links()));
            assert_eq!(
                (m.bounds().min, m.bounds().max),
                (s.bounds().min, s.bounds().max)
            );
            assert_eq!((m.material_count(), m.has_transparency()), (3, true));
            assert_eq!(trace(&m), trace(&s));
            verify_scene_file(&p).unwrap();
        }
        assert!(!is_scene_file(&d));
        // An empty scene too.
        let empty = Scene::build(&gtubes_tubes::TubeSet::default());
        let q = d.join("empty.gtscene");
        empty.save(&q, &SceneExtras::default()).unwrap();
        let (e, _) = Scene::open(&q).unwrap();
        assert_eq!((e.points(), e.bounds().is_empty()), (0, true));
        let ray = Ray::new(Vec3::ZERO, Vec3::X);
        assert!(e.closest(&ray, 0.0, f32::INFINITY).is_none());
        let _ = std::fs::remove_dir_all(&d);
    }

    /// Each way a file can be damaged gives its own error naming the file, never a crash.
    #[test]
    fn damaged_files_are_refused_with_the_problem_named() {
        let d = dir("bad");
        let (s, extras) = scene();
        let good = d.join("good.gtscene");
        s.save(&good, &extras).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let t = Table::read(&good, &bytes).unwrap();
        let sec = |k: Kind| t.sections[k as usize - 1];
        let expect = |name: &str, b: &[u8], want: &str| {
            let p = d.join(name);
            std::fs::write(&p, b).unwrap();
            let e = Scene::open(&p)
                .err()
                .unwrap_or_else(|| panic!("{name} opened"))
                .to_string();
            assert!(e.starts_with(&p.display().to_string()), "{e}");
            assert!(e.contains(want), "{name}: {e}");
        };
        // Truncated: inside the magic, inside the header, inside and at the end of sections.
        let nodes = sec(Kind::Nodes);
        for (cut, want) in [
            (4, "wrong magic"),
            (14, "truncated"),
            (100, "truncated"),
            (header_len() + 10, "truncated"),
            (nodes.offset as usize + 100, "truncated"),
            (bytes.len() - 1, "truncated"),
        ] {
            expect(&format!("cut{cut}"), &bytes[..cut], want);
        }
        let mut longer = bytes.clone();
        longer.extend_from_slice(&[0; 64]);
        expect("longer", &longer, "extended");
        let mut b = bytes.clone();
        b[0] = b'X';
        expect("magic", &b, "wrong magic");
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&5u32.to_le_bytes());
        expect("version", &b, "version 5; this gtubes reads versions 1");
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&COMPACT_VERSION.to_le_bytes());
        expect(
            "layout",
            &b,
            "compact layout (version 4), read as one in the f32 layout",
        );
        // A flipped bit anywhere in the header, the section table included.
        for at in [
            20,
            40,
            60,
            80,
            FIXED + 3,
            FIXED + ENTRY * 6 + 20,
            header_len() - 5,
        ] {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            expect(&format!("flip{at}"), &b, "header checksum mismatch");
        }
        // The header rewritten consistently (its checksum recomputed) around bad values.
        let rewrite = |name: &str, at: usize, v: &[u8], want: &str| {
            let mut b = bytes.clone();
            b[at..at + v.len()].copy_from_slice(v);
            let hl = header_len();
            let c = gtubes_math::crc32(&b[..hl - 4]);
            b[hl - 4..hl].copy_from_slice(&c.to_le_bytes());
            expect(name, &b, want);
        };
        let entry = |k: Kind| FIXED + ENTRY * (k as usize - 1);
        rewrite(
            "count",
            entry(Kind::Spheres) + 32,
            &(s.points() as u64 + 1).to_le_bytes(),
            "bytes for",
        );
        rewrite(
            "offset",
            entry(Kind::Parent) + 16,
            &(bytes.len() as u64 + 64).to_le_bytes(),
            "past the end of the file",
        );
        rewrite(
            "misaligned",
            entry(Kind::Parent) + 16,
            &(sec(Kind::Parent).offset + 4).to_le_bytes(),
            "not 64-byte aligned",
        );
        rewrite("width", 56, &5u32.to_le_bytes(), "inconsistent header");
        rewrite("links", 40, &7u64.to_le_bytes(), "records 7 links");
        // Section data: a predecessor, a BVH child index and a leaf out of range; a child
        // pointing back at the root (a cycle). The header is intact, so only the load's
        // structural checks can catch them.
        let put = |name: &str, at: usize, v: u32, want: &str| {
            let mut b = bytes.clone();
            b[at..at + 4].copy_from_slice(&v.to_le_bytes());
            expect(name, &b, want);
        };
        let parent = sec(Kind::Parent).offset as usize;
        put(
            "parent",
            parent + 8,
            s.points() as u32 + 5,
            "predecessor index",
        );
        let node_size = elem_size(nodes.elem);
        let w = s.bvh_width();
        let child0 = nodes.offset as usize + 24 * w; // the root's child codes
        let codes: Vec<u32> = (0..w).map(|i| get_u32(&bytes, child0 + 4 * i)).collect();
        let inner = codes
            .iter()
            .position(|&c| c & (1 << 31) == 0)
            .expect("an inner child");
        put("child", child0 + 4 * inner, 1 << 30, "out of range");
        put("cycle", child0 + 4 * inner, 0, "reached twice");
        // A leaf past the slots: somewhere in the tree a leaf code, rewritten to start at the end.
        let leaf_at = (0..s.bvh_nodes() * w)
            .map(|k| nodes.offset as usize + (k / w) * node_size + 24 * w + 4 * (k % w))
            .find(|&at| {
                let c = get_u32(&bytes, at);
                c != u32::MAX && c & (1 << 31) != 0
            })
            .expect("a leaf");
        let far = (1u32 << 31) | ((s.points() as u32) & ((1 << 28) - 1));
        put("leaf", leaf_at, far, "out of range");
        // A flipped byte in the spheres is not checked at load (no pass over the data)...
        let mut b = bytes.clone();
        b[sec(Kind::Spheres).offset as usize + 33] ^= 0x40;
        let p = d.join("sphere.gtscene");
        std::fs::write(&p, &b).unwrap();
        assert!(Scene::open(&p).is_ok());
        // ... but the full check finds it.
        let e = verify_scene_file(&p).unwrap_err().to_string();
        assert!(
            e.contains("spheres section") && e.contains("checksum mismatch"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}
