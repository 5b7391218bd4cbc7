//! The compact layout's `.gtscene` (version [`COMPACT_VERSION`]): the quantized nodes, the point
//! blocks and offsets, the attributes, the wide spheres and the predecessor stream (last: the
//! bucketed build knows their lengths only at its end), memory-mapped back with
//! no parse and no build (docs/scene-format.md has the layout).
//!
//! The header and section table are those of the `f32` file (`crate::file`: magic, version,
//! lengths, CRC-32s, 64-byte aligned sections) with the snap's figures added to the fixed
//! header and the compact sections in the table. [`CompactScene::open`] checks, beside what
//! the `f32` reader checks of the header and table, everything a query indexes with: the
//! tree's structure ([`qnode::validate_tree`]: children in range and after their parent,
//! reached once, the depth within the traversal stack, leaves inside the slots) and the points'
//! ([`PointStore::from_parts`]: one block per 32 slots, wide blocks and predecessor entries
//! in range, every predecessor a slot or a root), so a file that passes cannot make a query
//! read out of bounds or loop. Not read on open: the node planes, the offsets, the wide
//! spheres and the attributes (`verify_scene_file` checks every section's CRC).

use std::path::Path;
use std::sync::Arc;

use gtubes_math::{Aabb, Plain, Sphere, Store, Vec3};
use rayon::prelude::*;

use super::points::{Block, PointStore};
use super::qnode::{self, QNode};
use super::traverse::MAX_DEPTH;
use super::{CompactScene, SnapReport};
use crate::file::{
    align_up, bytes_of, check_prelude, err, get_f32, get_u32, get_u64, map_file, put_f32, put_u32,
    put_u64, read_section, write_file, SceneExtras, SceneFileError, Section, COMPACT_VERSION,
    ENTRY, SCENE_MAGIC, T_BLOCK, T_Q16, T_QNODE, T_RGBA8, T_SPHERE, T_U16, T_U8,
};

/// Bytes of the fixed header: the `f32` file's 112 and the snap (step, ulp, largest move).
const FIXED: usize = 128;

/// The sections, in file order: (kind, name, element type).
pub(crate) const SECTIONS: [(u32, &str, u32); 10] = [
    (10, "quantized nodes", T_QNODE),
    (11, "point blocks", T_BLOCK),
    (12, "point offsets", T_Q16),
    (3, "colours", T_RGBA8),
    (4, "opacities", T_U16),
    (5, "material ids", T_U16),
    (13, "wide spheres", T_SPHERE),
    (16, "predecessors", T_U8),
    (8, "metadata", T_U8),
    (9, "outline", T_SPHERE),
];
pub(crate) const NODES: usize = 0;
pub(crate) const BLOCKS: usize = 1;
pub(crate) const OFFSETS: usize = 2;
pub(crate) const COLORS: usize = 3;
pub(crate) const ALPHA: usize = 4;
pub(crate) const MATERIAL: usize = 5;
pub(crate) const WIDE: usize = 6;
pub(crate) const PREDECESSORS: usize = 7;
pub(crate) const META: usize = 8;
pub(crate) const OUTLINE: usize = 9;

/// Bytes of the header: fixed part, section table, CRC.
pub(crate) fn header_len() -> usize {
    FIXED + ENTRY * SECTIONS.len() + 4
}

/// The scalars of the fixed header.
pub(crate) struct Header {
    pub(crate) file_len: u64,
    pub(crate) points: u64,
    pub(crate) links: u64,
    pub(crate) uniform_material: u16,
    pub(crate) material_count: u32,
    pub(crate) bounds: Aabb,
    pub(crate) default_color: [f32; 3],
    pub(crate) snap: SnapReport,
}

/// The header bytes (fixed part, `sections` in [`SECTIONS`] order, CRC-32 of both).
pub(crate) fn encode_header(f: &Header, sections: &[Section]) -> Vec<u8> {
    debug_assert_eq!(sections.len(), SECTIONS.len());
    let b = f.bounds;
    let mut h = Vec::with_capacity(header_len());
    h.extend_from_slice(SCENE_MAGIC);
    put_u32(&mut h, COMPACT_VERSION);
    put_u32(&mut h, header_len() as u32);
    put_u32(&mut h, SECTIONS.len() as u32);
    put_u32(&mut h, 0);
    put_u64(&mut h, f.file_len);
    put_u64(&mut h, f.points);
    put_u64(&mut h, f.links);
    put_u64(&mut h, 0);
    put_u32(&mut h, 8);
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
    put_f32(&mut h, f.snap.step);
    put_f32(&mut h, f.snap.ulp);
    put_f32(&mut h, f.snap.max_displacement);
    put_u32(&mut h, 0);
    debug_assert_eq!(h.len(), FIXED);
    crate::file::finish_header(h, sections)
}

/// The sections at their offsets for data of these lengths and counts, in [`SECTIONS`] order,
/// the first after the header; returns them and the file length.
pub(crate) fn lay_out(sizes: &[(usize, usize); SECTIONS.len()]) -> (Vec<Section>, usize) {
    let mut offset = align_up(header_len());
    let mut out = Vec::with_capacity(SECTIONS.len());
    for (&(kind, _, elem), &(len, count)) in SECTIONS.iter().zip(sizes) {
        out.push(Section {
            kind,
            elem,
            offset: offset as u64,
            length: len as u64,
            count: count as u64,
            crc: 0,
        });
        offset = align_up(offset + len);
    }
    let end = out
        .last()
        .map_or(offset, |s| (s.offset + s.length) as usize);
    (out, end)
}

/// The parsed, checked header and table.
pub(crate) struct Table {
    pub(crate) sections: Vec<Section>,
    pub(crate) header: Header,
}

pub(crate) fn read_table(path: &Path, b: &[u8]) -> Result<Table, SceneFileError> {
    let hl = header_len();
    check_prelude(path, b, COMPACT_VERSION, hl, SECTIONS.len())?;
    let points = get_u64(b, 32);
    let links = get_u64(b, 40);
    let width = get_u32(b, 56);
    let uniform_material = get_u32(b, 60);
    let material_count = get_u32(b, 64);
    let f = |i: usize| get_f32(b, 72 + 4 * i);
    let bounds = Aabb::new(Vec3::new(f(0), f(1), f(2)), Vec3::new(f(3), f(4), f(5)));
    let default_color = [f(6), f(7), f(8)];
    let snap = SnapReport {
        step: get_f32(b, 112),
        ulp: get_f32(b, 116),
        max_displacement: get_f32(b, 120),
    };
    let bad = |m: String| Err(err(path, m));
    if width != 8 || uniform_material > u32::from(u16::MAX) || points >= u64::from(u32::MAX) {
        return bad(format!(
            "inconsistent header: {points} points, width {width}, material {uniform_material}"
        ));
    }
    let mut sections = Vec::with_capacity(SECTIONS.len());
    for (i, &(kind, name, elem)) in SECTIONS.iter().enumerate() {
        let s = read_section(path, b, (i, FIXED + ENTRY * i, hl), (kind, name, &[elem]))?;
        let count_ok = match i {
            OFFSETS => s.count == points,
            COLORS | ALPHA | MATERIAL => s.count == 0 || s.count == points,
            NODES => (s.count == 0) == (points == 0),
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
        header: Header {
            file_len: b.len() as u64,
            points,
            links,
            uniform_material: uniform_material as u16,
            material_count,
            bounds,
            default_color,
            snap,
        },
    })
}

impl CompactScene {
    /// Writes the scene and `extras` to `path` as a compact `.gtscene` (version
    /// [`COMPACT_VERSION`]): to a temporary file beside it, renamed over `path` once complete.
    pub fn save(&self, path: &Path, extras: &SceneExtras) -> Result<(), SceneFileError> {
        #[cfg(target_endian = "big")]
        return Err(err(
            path,
            "writing .gtscene files needs a little-endian CPU",
        ));
        let [blocks, offsets, wide, preds] = self.points.parts();
        let data: [(&[u8], usize); SECTIONS.len()] = [
            (self.nodes.as_bytes(), self.nodes.len()),
            blocks,
            offsets,
            (self.colors.as_bytes(), self.colors.len()),
            (self.alpha.as_bytes(), self.alpha.len()),
            (self.material.as_bytes(), self.material.len()),
            wide,
            preds,
            (&extras.meta, extras.meta.len()),
            (bytes_of(&extras.outline), extras.outline.len()),
        ];
        let sizes = data.map(|(b, c)| (b.len(), c));
        let (mut sections, file_len) = lay_out(&sizes);
        let crcs: Vec<u32> = data.par_iter().map(|d| gtubes_math::crc32(d.0)).collect();
        for (s, c) in sections.iter_mut().zip(crcs) {
            s.crc = c;
        }
        let h = encode_header(
            &Header {
                file_len: file_len as u64,
                points: self.points.len() as u64,
                links: self.links as u64,
                uniform_material: self.uniform_material,
                material_count: self.material_count,
                bounds: self.bounds,
                default_color: self.default_color,
                snap: self.snap,
            },
            &sections,
        );
        let bytes: Vec<&[u8]> = data.iter().map(|d| d.0).collect();
        write_file(path, &h, &sections, &bytes)
    }

    /// Memory-maps a compact `.gtscene` ([`CompactScene::save`], or the bucketed compact
    /// build): no parse, no build; the checks of the module docs run, the data pages are read
    /// as rays need them. Returns the scene and the extras saved with it.
    pub fn open(path: &Path) -> Result<(CompactScene, SceneExtras), SceneFileError> {
        let map = map_file(path)?;
        let owner: Arc<dyn Send + Sync> = map.clone();
        let bytes: &[u8] = &map;
        let t = read_table(path, bytes)?;
        fn store<T: Plain>(
            path: &Path,
            owner: &Arc<dyn Send + Sync>,
            bytes: &[u8],
            s: &Section,
            name: &str,
        ) -> Result<Store<T>, SceneFileError> {
            // SAFETY: the bytes lie in the read-only mapping `owner` keeps alive; gtubes never
            // rewrites a file in place (`save` renames a new file over it).
            unsafe { Store::view(owner.clone(), s.bytes(bytes), s.count as usize) }
                .map_err(|e| err(path, format!("{name} section: {e}")))
        }
        let sec = |i: usize| (&t.sections[i], SECTIONS[i].1);
        macro_rules! get {
            ($i:expr) => {{
                let (s, name) = sec($i);
                store(path, &owner, bytes, s, name)?
            }};
        }
        let nodes: Store<QNode> = get!(NODES);
        let blocks: Store<Block> = get!(BLOCKS);
        let q: Store<[u16; 4]> = get!(OFFSETS);
        let wide: Store<Sphere> = get!(WIDE);
        let preds: Store<u8> = get!(PREDECESSORS);
        let colors: Store<[u8; 4]> = get!(COLORS);
        let alpha: Store<u16> = get!(ALPHA);
        let material: Store<u16> = get!(MATERIAL);
        let outline: Store<Sphere> = get!(OUTLINE);
        let h = t.header;
        let corrupt = |m: String| err(path, format!("{m}: the file is corrupt"));
        let points =
            PointStore::from_parts(h.snap.step, blocks, q, wide, preds).map_err(corrupt)?;
        let links = points.counts().links();
        if links as u64 != h.links {
            return Err(corrupt(format!(
                "the header records {} links, the predecessor codes give {links}",
                h.links
            )));
        }
        qnode::validate_tree(&nodes, points.len(), MAX_DEPTH)
            .map_err(|m| corrupt(format!("quantized nodes: {m}")))?;
        let extras = SceneExtras {
            meta: t.sections[META].bytes(bytes).to_vec(),
            outline: outline.to_vec(),
        };
        let scene = CompactScene {
            nodes,
            points,
            colors,
            alpha,
            material,
            uniform_material: h.uniform_material,
            material_count: h.material_count,
            links,
            default_color: h.default_color,
            bounds: h.bounds,
            snap: h.snap,
            avx2: qnode::has_avx2(),
        };
        Ok((scene, extras))
    }

    /// True when the arrays are mapped from a file ([`CompactScene::open`]).
    pub fn is_mapped(&self) -> bool {
        self.nodes.is_shared()
    }
}

/// The CRC-32 check of every section of a compact file ([`crate::verify_scene_file`]): the
/// name and byte range of the first that fails.
pub(crate) fn verify(path: &Path) -> Result<(), SceneFileError> {
    let map = map_file(path)?;
    let t = read_table(path, &map)?;
    let bad = t
        .sections
        .par_iter()
        .enumerate()
        .filter(|(_, s)| gtubes_math::crc32(s.bytes(&map)) != s.crc)
        .map(|(i, _)| i)
        .min();
    if let Some(i) = bad {
        let s = &t.sections[i];
        return Err(err(
            path,
            format!(
                "{} section (bytes {}..{}): checksum mismatch, the data is corrupt",
                SECTIONS[i].1,
                s.offset,
                s.offset + s.length
            ),
        ));
    }
    drop(map);
    CompactScene::open(path).map(|_| ())
}
