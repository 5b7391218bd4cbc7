//! Reading a part of a `.gtubes` file through its brick index (format 1.1, [`super::index`]):
//! a data-parallel rank maps the file, checks the header, the TOC and the index table (its own
//! CRC), picks the chunks whose box its brick needs, and reads and CRC-checks only those
//! chunks of `spheres`, `parent` and `colors` (plus, for a kept link whose predecessor lies in
//! a chunk it did not pick, that chunk: at most one more chunk per foreign chunk). It never
//! touches the rest of the file.
//!
//! What a part checks, and why it is enough for a rank: every chunk it reads has the CRC-32 of
//! its bytes in the (checked) index, so damage in what it reads is caught; the values it reads
//! are finite with radii `>= 0`, every predecessor it reads is in `0..N`, and every link it
//! reads lies inside its chunk's box (so a damaged box cannot silently drop a link from the
//! chunks a brick picks: it is refused). A rank's scene needs, per kept link, the two spheres
//! (and colours) of its endpoints and nothing else, so the part is a valid tube set of its own
//! (kept points, then their predecessors from other chunks as roots), whose cycles are checked
//! when it is built. What a part cannot check is the whole file's: a cycle among points it
//! does not read, the line count against the roots, the `lines` array and the arrays it does
//! not use (`point_type`, attributes, whose chunk CRCs it does not read). None of those changes
//! a pixel of its brick; a whole reader (`gtubes info`, `load`) checks them all.

use std::path::Path;

use gtubes_math::{Aabb, Sphere, Vec3};
use gtubes_tubes::NO_PARENT;

use super::index::{
    outline_runs, Shape, FIXED, INDEX, INDEX_MAGIC, MIN_CHUNK, STAT_CENTROID, STAT_OUTLINE,
};
use super::read::{layout, Entry, Layout};
use super::Dtype;
use crate::error::tube_point;
use crate::{ErrorKind, FormatError, Location, Per};

/// Bytes per page, for counting what a part touched.
const PAGE: u64 = 4096;

/// A `.gtubes` file with a brick index, mapped, its header, TOC and index table checked.
pub struct NativeIndex {
    name: String,
    map: memmap2::Mmap,
    layout: Layout,
    shape: Shape,
    /// Per chunk: its box, and the chunk CRCs of `spheres`, `parent`, `colors` (0 if none).
    boxes: Vec<Aabb>,
    crcs: Vec<[u32; 3]>,
    centroid: Option<[f64; 3]>,
    outline: Vec<(Vec3, Vec3)>,
    /// The byte ranges of the file the open read (header, TOC, index table).
    opened: Vec<(u64, u64)>,
    /// Set once [`NativeIndex::outline_spheres`] has read the spheres whole.
    spheres_read: std::sync::atomic::AtomicBool,
}

/// What [`NativeIndex::part`] read: a tube set of its own, the kept points first (ascending
/// in the file), then the predecessors of kept links that were not kept (as roots).
pub struct NativePart {
    /// Spheres of the local points.
    pub spheres: Vec<Sphere>,
    /// Local predecessors (`NO_PARENT` for roots and for the appended predecessors).
    pub parent: Vec<u32>,
    /// Linear colours of the local points (empty when the file has none).
    pub colors: Vec<[f32; 3]>,
    /// The first `kept` local points are the kept links (primitives).
    pub kept: usize,
    /// The file's index of each local point.
    pub global: Vec<u32>,
    /// The chunks the brick picked.
    pub chunks: usize,
    /// The other chunks read for the predecessors of kept links.
    pub foreign_chunks: usize,
    /// Bytes of the file's pages read (4 KiB pages), the open's included.
    pub touched_bytes: u64,
}

fn u32_at(b: &[u8], at: u64) -> u32 {
    let a = at as usize;
    u32::from_le_bytes([b[a], b[a + 1], b[a + 2], b[a + 3]])
}
fn u64_at(b: &[u8], at: u64) -> u64 {
    let a = at as usize;
    let mut x = [0u8; 8];
    x.copy_from_slice(&b[a..a + 8]);
    u64::from_le_bytes(x)
}
fn f32_at(b: &[u8], at: u64) -> f32 {
    f32::from_bits(u32_at(b, at))
}

/// `bytes` as `&[T]` (plain `f32`/`u32`/`u8` fields) by `mapped.rs`'s cast; the arrays' offsets
/// and lengths were checked in `open`, so a misaligned or partial slice is a bug.
fn cast<T>(bytes: &[u8]) -> &[T] {
    super::mapped::cast(bytes).expect("an aligned whole array")
}

impl NativeIndex {
    /// Maps `path` and checks its header, TOC and brick index. `Ok(None)` when it is not a
    /// `.gtubes` file (by its magic), has no index (1.0 files, small files, other writers'),
    /// cannot be mapped, or the CPU is big-endian: the caller then reads the file whole.
    /// A damaged header, TOC or index is an error naming the file and the byte offset.
    pub fn open(path: &Path) -> Result<Option<NativeIndex>, FormatError> {
        let Some((name, map)) = super::mapped::map_native(path)? else {
            return Ok(None);
        };
        let layout = layout(&name, &map)?;
        let Some(ix) = layout.index else {
            return Ok(None);
        };
        let e = &layout.entries[ix];
        let toc_end = {
            let at = u64_at(&map, super::hdr::TOC_OFFSET as u64);
            let count = u32_at(&map, super::hdr::TOC_COUNT as u64) as u64;
            let size = u32_at(&map, super::hdr::TOC_ENTRY_SIZE as u64) as u64;
            at + count * size
        };
        let (at, n) = (e.offset, e.len);
        let bad = |field: u64, msg: String| {
            FormatError::new(
                &name,
                Location::Offset(at + field),
                ErrorKind::BadHeader(format!("array `{INDEX}`: {msg}")),
            )
        };
        let b = &map[at as usize..(at + n) as usize];
        if n < FIXED + 4 || &b[..8] != INDEX_MAGIC {
            return Err(bad(0, "not a brick index (bad magic or too short)".into()));
        }
        if u32_at(b, 8) != 1 {
            return Err(bad(
                8,
                format!("index version {}; this reader reads 1", u32_at(b, 8)),
            ));
        }
        let k = u32_at(b, 12) as u64;
        if !k.is_power_of_two() || k < MIN_CHUNK {
            return Err(bad(
                12,
                format!("chunk size {k} is not a power of two of at least 256"),
            ));
        }
        let chunks = u64_at(b, 16);
        if chunks != n.div_ceil(k) {
            let msg = format!(
                "{chunks} chunks, but {n} points in chunks of {k} make {}",
                n.div_ceil(k)
            );
            return Err(bad(16, msg));
        }
        let per_point: Vec<usize> = (0..layout.entries.len())
            .filter(|&j| j != ix && layout.entries[j].per == Per::Point)
            .collect();
        let covered = u32_at(b, 24) as u64;
        if covered != per_point.len() as u64 {
            let msg = format!(
                "it covers {covered} arrays, but the file has {} per-point arrays besides it",
                per_point.len()
            );
            return Err(bad(24, msg));
        }
        let stats = u32_at(b, 28);
        let (runs, run) = (u32_at(b, 32) as u64, u32_at(b, 36) as u64);
        let want = if stats & STAT_OUTLINE != 0 {
            outline_runs(n)
        } else {
            (0, 0)
        };
        if (run, runs) != want {
            let msg = format!("outline of {runs} runs of {run} points; expected {want:?}");
            return Err(bad(32, msg));
        }
        let shape = Shape {
            k,
            chunks,
            covered,
            run,
            runs,
        };
        let t = shape.crc_at();
        if t + 4 > n {
            let msg = format!("a table of {} bytes does not fit the array's {n}", t + 4);
            return Err(bad(16, msg));
        }
        let (stored, computed) = (u32_at(b, t), crc32fast::hash(&b[..t as usize]));
        if stored != computed {
            let kind = ErrorKind::Checksum {
                what: format!("the table of array `{INDEX}` (bytes {at}..{})", at + t),
                stored,
                computed,
            };
            return Err(FormatError::new(&name, Location::Offset(at + t), kind));
        }
        // The covered arrays: every per-point array but the index, in TOC order.
        let positions: Vec<usize> = (0..covered)
            .map(|j| u32_at(b, FIXED + 4 * j) as usize)
            .collect();
        if positions != per_point {
            let msg = format!(
                "it covers the arrays at TOC positions {positions:?}, not the per-point arrays \
                 {per_point:?}"
            );
            return Err(bad(FIXED, msg));
        }
        let slot = |toc: Option<usize>| toc.and_then(|t| positions.iter().position(|&p| p == t));
        let used = [
            slot(Some(layout.spheres)),
            slot(Some(layout.parent)),
            slot(layout.colors),
        ];
        let mut boxes = Vec::with_capacity(chunks as usize);
        let mut crcs = Vec::with_capacity(chunks as usize);
        for c in 0..chunks {
            let r = shape.records_at() + c * shape.record_len();
            let v: Vec<f32> = (0..6).map(|j| f32_at(b, r + 4 * j)).collect();
            let bx = Aabb::new(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
            if v.iter().any(|x| x.is_nan()) || !bx.min.cmple(bx.max).all() {
                return Err(bad(r, format!("chunk {c} has no box ({v:?})")));
            }
            boxes.push(bx);
            crcs.push(used.map(|u| u.map_or(0, |u| u32_at(b, r + 24 + 4 * u as u64))));
        }
        let centroid = (stats & STAT_CENTROID != 0)
            .then(|| [0, 1, 2].map(|j| f64::from_bits(u64_at(b, 40 + 8 * j))));
        let outline = (0..runs)
            .map(|r| {
                let o = shape.outline_at() + 24 * r;
                let v = |j: u64| f32_at(b, o + 4 * j);
                (Vec3::new(v(0), v(1), v(2)), Vec3::new(v(3), v(4), v(5)))
            })
            .collect();
        let opened = vec![(0, toc_end), (at, t + 4)];
        Ok(Some(NativeIndex {
            name,
            map,
            layout,
            shape,
            boxes,
            crcs,
            centroid,
            outline,
            opened,
            spheres_read: std::sync::atomic::AtomicBool::new(false),
        }))
    }

    /// The file's name, as errors give it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Points (primitives) in the file.
    pub fn points(&self) -> usize {
        self.layout.entries[self.layout.spheres].len as usize / 16
    }

    /// Lines (roots), as the header gives them.
    pub fn lines(&self) -> usize {
        self.layout.lines as usize
    }

    /// The file's size in bytes.
    pub fn file_bytes(&self) -> u64 {
        self.map.len() as u64
    }

    /// Points per chunk.
    pub fn chunk_size(&self) -> usize {
        self.shape.k as usize
    }

    /// Each chunk's box and number of points, in file order.
    pub fn chunks(&self) -> impl Iterator<Item = (Aabb, u64)> + '_ {
        let (n, k) = (self.points() as u64, self.shape.k);
        self.boxes
            .iter()
            .enumerate()
            .map(move |(c, b)| (*b, k.min(n - c as u64 * k)))
    }

    /// The box of every link: the union of the chunk boxes (for this crate's writer exactly
    /// the union of the links' boxes, as the whole set's bounds are).
    pub fn bounds(&self) -> Aabb {
        self.boxes.iter().fold(Aabb::EMPTY, |a, b| a.union(b))
    }

    /// The mean of the points' centres, as stored beside the index.
    pub fn centroid(&self) -> Option<[f64; 3]> {
        self.centroid
    }

    /// The boxes of the camera's outline runs (empty: not stored, the outline is the spheres).
    pub fn outline_boxes(&self) -> &[(Vec3, Vec3)] {
        &self.outline
    }

    /// The spheres, read whole (their array CRC and values checked), when the index stores
    /// no outline runs: a file of at most [`super::OUTLINE_SPHERES`] points, whose camera
    /// outline is its spheres (at most 1 MiB), or one of up to ~200k points whose runs did
    /// not fit the index (a few MB). `Ok(None)` when the runs are stored
    /// ([`NativeIndex::outline_boxes`]).
    pub fn outline_spheres(&self) -> Result<Option<&[Sphere]>, FormatError> {
        if !self.outline.is_empty() {
            return Ok(None);
        }
        let e = self.entry(self.layout.spheres);
        let bytes = super::read::checked(&self.name, &self.map, e)?;
        let s = cast::<Sphere>(bytes);
        gtubes_tubes::check_spheres(s, 0).map_err(|e| {
            let loc = tube_point(&e).map_or(Location::None, Location::Point);
            FormatError::new(&self.name, loc, ErrorKind::Tube(e))
        })?;
        self.spheres_read
            .store(true, std::sync::atomic::Ordering::Relaxed);
        Ok(Some(s))
    }

    /// Per-point attribute names with their components (for the request's radius rule).
    pub fn point_attributes(&self) -> Vec<(&str, usize)> {
        self.layout
            .attributes()
            .filter(|a| a.2 == Per::Point)
            .map(|(e, name, _)| (name, e.components as usize))
            .collect()
    }

    /// True when the file has per-point colours.
    pub fn has_colors(&self) -> bool {
        self.layout.colors.is_some()
    }

    /// The loader's warnings (arrays this reader does not know).
    pub fn warnings(&self) -> &[String] {
        &self.layout.warnings
    }

    /// As [`crate::Loaded::radius_is_default`].
    pub fn radius_is_default(&self) -> bool {
        self.layout.flags & super::FLAG_RADIUS_IS_DEFAULT != 0
    }

    fn entry(&self, k: usize) -> &Entry {
        &self.layout.entries[k]
    }

    /// Bytes `first..end` of points of chunk `c` in array `e`, their chunk CRC checked.
    fn chunk_bytes(&self, e: &Entry, c: usize, stored: u32) -> Result<&[u8], FormatError> {
        let per = e.components * e.dtype.size();
        let k = self.shape.k;
        let n = self.points() as u64;
        let (first, end) = (c as u64 * k, (c as u64 * k + k).min(n));
        let (a, b) = (e.offset + first * per, e.offset + end * per);
        let bytes = &self.map[a as usize..b as usize];
        let computed = crc32fast::hash(bytes);
        if computed != stored {
            let kind = ErrorKind::Checksum {
                what: format!(
                    "array `{}`, chunk {c} of the brick index (points {first}..{end}, bytes \
                     {a}..{b})",
                    e.name
                ),
                stored,
                computed,
            };
            return Err(FormatError::new(&self.name, Location::Offset(a), kind));
        }
        Ok(bytes)
    }

    /// Reads chunk `c` of the arrays a part uses, checked (CRCs, values); marks its pages.
    fn read_chunk(&self, c: usize, pages: &mut Pages) -> Result<(), FormatError> {
        let l = &self.layout;
        let k = self.shape.k as usize;
        let n = self.points();
        let tube_err = |e| {
            let loc = tube_point(&e).map_or(Location::None, Location::Point);
            FormatError::new(&self.name, loc, ErrorKind::Tube(e))
        };
        let first = c * k;
        let s = self.chunk_bytes(self.entry(l.spheres), c, self.crcs[c][0])?;
        pages.touch(
            self.entry(l.spheres).offset + (first * 16) as u64,
            s.len() as u64,
        );
        gtubes_tubes::check_spheres(cast::<Sphere>(s), first).map_err(tube_err)?;
        let p = self.chunk_bytes(self.entry(l.parent), c, self.crcs[c][1])?;
        pages.touch(
            self.entry(l.parent).offset + (first * 4) as u64,
            p.len() as u64,
        );
        gtubes_tubes::check_predecessors(cast::<u32>(p), first, n).map_err(tube_err)?;
        if let Some(ck) = l.colors {
            let e = self.entry(ck);
            let bytes = self.chunk_bytes(e, c, self.crcs[c][2])?;
            let per = e.components * e.dtype.size();
            pages.touch(e.offset + first as u64 * per, bytes.len() as u64);
            if e.dtype == Dtype::F32 {
                let cs = cast::<[f32; 3]>(bytes);
                if let Some(i) = cs.iter().position(|c| c.iter().any(|v| !v.is_finite())) {
                    return Err(tube_err(gtubes_tubes::TubeError::NonFinite {
                        point: first + i,
                        what: "colour",
                    }));
                }
            }
        }
        Ok(())
    }

    /// Colour `i` in linear RGB, as the loader converts it.
    fn color(&self, i: usize) -> [f32; 3] {
        let e = self.entry(self.layout.colors.expect("colours"));
        let bytes = &self.map[e.offset as usize..(e.offset + e.len) as usize];
        if e.dtype == Dtype::U8 {
            let c = cast::<[u8; 4]>(bytes)[i];
            let f = |v: u8| v as f32 / 255.0;
            [f(c[0]), f(c[1]), f(c[2])]
        } else {
            cast::<[f32; 3]>(bytes)[i]
        }
    }

    /// Reads the part of the file a brick needs: the chunks whose box passes `chunk` (which
    /// must pass every box holding a link that passes `link`), of which the links whose box
    /// (`gtubes_geom::link_bounds`) passes `link` are kept, with the spheres of their
    /// predecessors. Errors name the file, the array and the byte offset (a chunk's CRC, a
    /// value, a link outside its chunk's box: a damaged index).
    pub fn part(
        &self,
        chunk: impl Fn(&Aabb) -> bool,
        link: impl Fn(&Aabb) -> bool,
    ) -> Result<NativePart, FormatError> {
        let l = &self.layout;
        let k = self.shape.k as usize;
        let n = self.points();
        let spheres: &[Sphere] = cast(
            &self.map[{
                let e = self.entry(l.spheres);
                e.offset as usize..(e.offset + e.len) as usize
            }],
        );
        let parent: &[u32] = cast(
            &self.map[{
                let e = self.entry(l.parent);
                e.offset as usize..(e.offset + e.len) as usize
            }],
        );
        let mut pages = Pages::new(self.map.len() as u64);
        for &(a, len) in &self.opened {
            pages.touch(a, len);
        }
        if self.spheres_read.load(std::sync::atomic::Ordering::Relaxed) {
            let e = self.entry(l.spheres);
            pages.touch(e.offset, e.len);
        }
        let picked: Vec<usize> = (0..self.boxes.len())
            .filter(|&c| chunk(&self.boxes[c]))
            .collect();
        // 0: not read, 1: picked, 2: read for predecessors.
        let mut state = vec![0u8; self.boxes.len()];
        for &c in &picked {
            self.read_chunk(c, &mut pages)?;
            state[c] = 1;
        }
        let mut foreign = 0;
        let mut kept = Vec::new();
        for &c in &picked {
            for i in c * k..((c + 1) * k).min(n) {
                let p = parent[i];
                let pred = if p == NO_PARENT {
                    None
                } else {
                    let pc = p as usize / k;
                    if state[pc] == 0 {
                        self.read_chunk(pc, &mut pages)?;
                        state[pc] = 2;
                        foreign += 1;
                    }
                    Some(spheres[p as usize])
                };
                let b = gtubes_geom::link_bounds(spheres[i], pred);
                if !self.boxes[c].contains(&b) {
                    let r = self.shape.records_at() + c as u64 * self.shape.record_len();
                    let msg = format!(
                        "array `{INDEX}`: damaged brick index: the box of chunk {c} does not \
                         hold the link of point {i}"
                    );
                    let at = self.entry(l.index.expect("indexed")).offset + r;
                    return Err(FormatError::new(
                        &self.name,
                        Location::Offset(at),
                        ErrorKind::BadHeader(msg),
                    ));
                }
                if link(&b) {
                    kept.push(i as u32);
                }
            }
        }
        let mut preds: Vec<u32> = kept
            .iter()
            .map(|&i| parent[i as usize])
            .filter(|&p| p != NO_PARENT && kept.binary_search(&p).is_err())
            .collect();
        preds.sort_unstable();
        preds.dedup();
        let local = |p: u32| -> u32 {
            if p == NO_PARENT {
                return NO_PARENT;
            }
            match kept.binary_search(&p) {
                Ok(j) => j as u32,
                Err(_) => (kept.len() + preds.binary_search(&p).expect("collected")) as u32,
            }
        };
        let mut global = kept.clone();
        global.extend_from_slice(&preds);
        let out_spheres = global.iter().map(|&g| spheres[g as usize]).collect();
        let mut out_parent: Vec<u32> = kept.iter().map(|&i| local(parent[i as usize])).collect();
        out_parent.resize(global.len(), NO_PARENT);
        let colors = if l.colors.is_some() {
            global.iter().map(|&g| self.color(g as usize)).collect()
        } else {
            Vec::new()
        };
        // The part is copied: drop the file's pages from this process (the page cache keeps
        // them), so the scene build that follows does not hold them too.
        #[cfg(unix)]
        {
            // SAFETY: a read-only shared map of a file: MADV_DONTNEED drops its page table
            // entries and a later access reads the same bytes again; nothing written is lost.
            let _ = unsafe {
                self.map.unchecked_advise_range(
                    memmap2::UncheckedAdvice::DontNeed,
                    0,
                    self.map.len(),
                )
            };
        }
        Ok(NativePart {
            spheres: out_spheres,
            parent: out_parent,
            colors,
            kept: kept.len(),
            global,
            chunks: picked.len(),
            foreign_chunks: foreign,
            touched_bytes: pages.bytes(),
        })
    }
}

/// The pages of the file a part read.
struct Pages {
    bits: Vec<u64>,
    file: u64,
}

impl Pages {
    fn new(file: u64) -> Pages {
        Pages {
            bits: vec![0; file.div_ceil(PAGE).div_ceil(64) as usize],
            file,
        }
    }

    fn touch(&mut self, at: u64, len: u64) {
        if len == 0 {
            return;
        }
        for p in at / PAGE..=(at + len - 1).min(self.file.saturating_sub(1)) / PAGE {
            self.bits[(p / 64) as usize] |= 1 << (p % 64);
        }
    }

    fn bytes(&self) -> u64 {
        let pages: u64 = self.bits.iter().map(|w| w.count_ones() as u64).sum();
        (pages * PAGE).min(self.file)
    }
}
