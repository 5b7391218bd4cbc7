//! A `.gtubes` file used in place: memory-mapped, checked as [`crate::parse_native`] checks it,
//! and its arrays borrowed from the map with no copy (`gtubes build` of a billion links reads
//! its input this way: the loaded arrays would be 20 B per point of memory).
//!
//! The checks and their order are the loader's (`read.rs`), with the same errors and byte
//! offsets: the structure, the header's CRC, each used array's CRC, the tube set's rules
//! (finite values, radius >= 0, predecessors in range, no cycle), the colours finite, the line
//! count and the `lines` array against the roots. They run as streaming passes over pieces of
//! [`PIECE`] bytes, each piece's pages dropped from the process once read
//! ([`MappedNative::release`]): the page cache keeps them, so the resident set of the process
//! stays one piece plus the working memory, which is none but one byte per point when the
//! predecessors do not all precede their points (the cycle walk).
//!
//! The arrays are little-endian and 64-byte aligned in the file and the map is page-aligned,
//! so on a little-endian CPU `spheres` is a `&[Sphere]` (`f32` x 4, `repr(C)`) and `parent` a
//! `&[u32]` as they lie. A big-endian CPU gets `None` from [`MappedNative::open`] (the caller
//! loads the file, which converts).

use std::fs::File;
use std::io::Read;
use std::path::Path;

use gtubes_math::Sphere;
use gtubes_tubes::NO_PARENT;

use super::read::{crc_error, layout, line_array_error, lines_error, Entry, Layout};
use super::{Dtype, FLAG_RADIUS_IS_DEFAULT, NATIVE_MAGIC};
use crate::error::tube_point;
use crate::{ErrorKind, FormatError, Location, Per};

/// Bytes per piece of the checking passes; also what a caller's pass should read between two
/// [`MappedNative::release`] calls to keep the resident set small.
pub const PIECE: usize = 64 << 20;

/// The per-point colours of a mapped file, as stored.
#[derive(Clone, Copy, Debug)]
pub enum MappedColors<'a> {
    /// No colours.
    None,
    /// Linear RGB, `f32` x 3.
    Linear(&'a [[f32; 3]]),
    /// `u8` RGBA: each channel divided by 255 (alpha ignored), as the loader converts them.
    Bytes(&'a [[u8; 4]]),
}

impl MappedColors<'_> {
    /// Colours given: 0 or one per point.
    pub fn len(&self) -> usize {
        match self {
            MappedColors::None => 0,
            MappedColors::Linear(c) => c.len(),
            MappedColors::Bytes(c) => c.len(),
        }
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Colour `i` in linear RGB, exactly as [`crate::load`] gives it.
    pub fn get(&self, i: usize) -> [f32; 3] {
        match self {
            MappedColors::None => [0.0; 3],
            MappedColors::Linear(c) => c[i],
            MappedColors::Bytes(c) => {
                let f = |v: u8| v as f32 / 255.0;
                [f(c[i][0]), f(c[i][1]), f(c[i][2])]
            }
        }
    }
}

/// An attribute array of a mapped file.
#[derive(Clone, Copy, Debug)]
pub struct MappedAttribute<'a> {
    /// Its name without the `point/` or `line/` prefix.
    pub name: &'a str,
    /// What one tuple belongs to.
    pub per: Per,
    /// Values per tuple.
    pub components: usize,
    /// The values, tuples one after another.
    pub values: &'a [f32],
}

/// A `.gtubes` file mapped and checked: the arrays of the [`crate::Loaded`] that
/// [`crate::load`] would give, borrowed from the map.
pub struct MappedNative {
    name: String,
    map: memmap2::Mmap,
    layout: Layout,
}

/// `bytes` as a slice of `T`, which must be a type of plain `f32`/`u32`/`u8` fields (every bit
/// pattern a value) with no padding; `None` when misaligned or not a whole number of `T`.
pub(super) fn cast<T>(bytes: &[u8]) -> Option<&[T]> {
    let size = std::mem::size_of::<T>();
    if !bytes.len().is_multiple_of(size)
        || !(bytes.as_ptr() as usize).is_multiple_of(std::mem::align_of::<T>())
    {
        return None;
    }
    // SAFETY: aligned, in bounds, and every bit pattern of the bytes is a valid `T` (only
    // `Sphere`, `[f32; 3]`, `[u8; 4]`, `u32`, `i32` and `f32` are cast here); the slice borrows
    // `bytes`, so it cannot outlive the map.
    Some(unsafe { std::slice::from_raw_parts(bytes.as_ptr() as *const T, bytes.len() / size) })
}

/// `path`'s name and its map when it is a `.gtubes` file (by its magic) on a little-endian CPU
/// and the file system can map it; `Ok(None)` otherwise (the caller then reads it as a file).
pub(super) fn map_native(path: &Path) -> Result<Option<(String, memmap2::Mmap)>, FormatError> {
    if cfg!(target_endian = "big") {
        return Ok(None);
    }
    let file = File::open(path).map_err(|e| FormatError::io(path, e))?;
    map_native_file(file, path)
}

/// [`map_native`] of a file already open (named `path` in errors).
fn map_native_file(
    mut file: File,
    path: &Path,
) -> Result<Option<(String, memmap2::Mmap)>, FormatError> {
    use std::io::Seek;
    file.rewind().map_err(|e| FormatError::io(path, e))?;
    let mut head = [0u8; 8];
    if file.read_exact(&mut head).is_err() || &head != NATIVE_MAGIC {
        return Ok(None);
    }
    // SAFETY: read-only; the hazard of another process truncating or rewriting the file while
    // it is mapped (a SIGBUS or torn values) is the one `load` accepts (`map.rs`): gtubes never
    // writes a file in place.
    let Ok(map) = (unsafe { memmap2::MmapOptions::new().map(&file) }) else {
        return Ok(None);
    };
    Ok(Some((path.display().to_string(), map)))
}

/// Bytes before `start` that [`release_pages`] drops as well. A page fault maps the pages
/// around the faulting one that the page cache holds (Linux's fault-around, 64 KB by
/// default), so a sequential reader that releases what it read in small steps has the last
/// pages before each step mapped again by its next fault, and never releases them: reading a
/// 3.3 GB SWC file in steps of 250 KB left 0.53 GB resident this way.
const FAULT_AROUND_SLACK: usize = 1 << 20;

/// Drops the pages of bytes `start..end` of `map`, a read-only map of a file, from this
/// process's resident set (they stay in the page cache, and a later read maps them again),
/// and those of the [`FAULT_AROUND_SLACK`] bytes before `start`, which a reader releasing
/// what lies behind it in steps is done with too (releasing them early costs at most a fault).
pub(crate) fn release_pages(map: &memmap2::Mmap, start: usize, end: usize) {
    let start = start.saturating_sub(FAULT_AROUND_SLACK);
    #[cfg(unix)]
    if end > start {
        // SAFETY: the map is a read-only shared map of a file: MADV_DONTNEED drops its page
        // table entries and a later access reads the file's pages again, with the same
        // bytes; nothing written can be lost.
        let _ = unsafe {
            map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, start, end - start)
        };
    }
    #[cfg(not(unix))]
    let _ = (map, start, end);
}

impl MappedNative {
    /// Maps `path` and checks it as [`crate::load`] would (the module docs say how), with the
    /// same errors; `Ok(None)` when it is not a `.gtubes` file (by its magic), when the CPU is
    /// big-endian or the file system cannot map it: the caller then loads it.
    pub fn open(path: &Path) -> Result<Option<MappedNative>, FormatError> {
        let Some((name, map)) = map_native(path)? else {
            return Ok(None);
        };
        MappedNative::checked(name, map)
    }

    /// [`MappedNative::open`] of a file already open, named `path` in errors (one that
    /// [`crate::NativeStream::finish_file`] wrote, perhaps without a name).
    pub fn open_file(file: File, path: &Path) -> Result<Option<MappedNative>, FormatError> {
        if cfg!(target_endian = "big") {
            return Ok(None);
        }
        let Some((name, map)) = map_native_file(file, path)? else {
            return Ok(None);
        };
        MappedNative::checked(name, map)
    }

    fn checked(name: String, map: memmap2::Mmap) -> Result<Option<MappedNative>, FormatError> {
        let layout = layout(&name, &map)?;
        let m = MappedNative { name, map, layout };
        for k in [
            Some(m.layout.spheres),
            Some(m.layout.parent),
            m.layout.colors,
        ]
        .into_iter()
        .chain([m.layout.point_type])
        .flatten()
        {
            let e = &m.layout.entries[k];
            // Cannot fail: offsets are multiples of 64 in a page-aligned map.
            if !(m.bytes(e).as_ptr() as usize).is_multiple_of(16) {
                let msg = format!("array `{}` is not aligned in the map", e.name);
                let kind = ErrorKind::BadHeader(msg);
                return Err(FormatError::new(&m.name, Location::Offset(e.offset), kind));
            }
        }
        #[cfg(unix)]
        let _ = m.map.advise(memmap2::Advice::Sequential);
        m.check()?;
        #[cfg(unix)]
        let _ = m.map.advise(memmap2::Advice::Normal);
        Ok(Some(m))
    }

    fn bytes(&self, e: &Entry) -> &[u8] {
        &self.map[e.offset as usize..(e.offset + e.len) as usize]
    }

    /// Drops the pages of bytes `start..end` of the file from this process's resident set.
    fn release_range(&self, start: usize, end: usize) {
        release_pages(&self.map, start, end);
    }

    /// Drops every page of the file from this process's resident set: a pass over the arrays
    /// calls it after each piece it has consumed, so the process holds only what it reads now.
    pub fn release(&self) {
        self.release_range(0, self.map.len());
    }

    /// Runs `f` over array `e` as slices of `T` of about [`PIECE`] bytes, with the index of
    /// each piece's first element, releasing each piece once `f` is done with it; stops at
    /// the first error.
    fn pieces<T, E>(
        &self,
        e: &Entry,
        mut f: impl FnMut(usize, &[T]) -> Result<(), E>,
    ) -> Result<(), E> {
        let size = std::mem::size_of::<T>();
        let per = (PIECE / size).max(1);
        let all: &[T] = cast(self.bytes(e)).expect("checked in open");
        for (k, piece) in all.chunks(per).enumerate() {
            let r = f(k * per, piece);
            let start = e.offset as usize + k * per * size;
            self.release_range(start, start + std::mem::size_of_val(piece));
            r?;
        }
        Ok(())
    }

    /// The CRC-32 of array `e`, checked in pieces.
    fn crc(&self, e: &Entry) -> Result<(), FormatError> {
        let mut h = crc32fast::Hasher::new();
        self.pieces::<u8, FormatError>(e, |_, p| {
            h.update(p);
            Ok(())
        })?;
        let computed = h.finalize();
        if computed != e.crc {
            return Err(crc_error(&self.name, e, computed));
        }
        Ok(())
    }

    /// Steps 4 and 5 of `read.rs` on the map, in the loader's order.
    fn check(&self) -> Result<(), FormatError> {
        let l = &self.layout;
        let e = &l.entries;
        let name = &self.name;
        let tube_err = |e| {
            let loc = tube_point(&e).map_or(Location::None, Location::Point);
            FormatError::new(name, loc, ErrorKind::Tube(e))
        };
        let (spheres, parent) = (&e[l.spheres], &e[l.parent]);
        self.crc(spheres)?;
        self.crc(parent)?;
        let n = self.points();
        gtubes_tubes::check_point_count(n as u64).map_err(tube_err)?;
        self.pieces(spheres, |first, p: &[Sphere]| {
            gtubes_tubes::check_spheres(p, first).map_err(tube_err)
        })?;
        self.pieces(parent, |first, p: &[u32]| {
            gtubes_tubes::check_predecessors(p, first, n).map_err(tube_err)
        })?;
        let mut precede = true;
        self.pieces::<u32, FormatError>(parent, |first, p| {
            precede = precede && gtubes_tubes::predecessors_precede(p, first);
            Ok(())
        })?;
        if !precede {
            gtubes_tubes::check_acyclic(self.parent()).map_err(tube_err)?;
            self.release();
        }
        if let Some(k) = l.colors {
            self.crc(&e[k])?;
            if e[k].dtype == Dtype::F32 {
                self.pieces(&e[k], |first, c: &[[f32; 3]]| {
                    match c.iter().position(|c| c.iter().any(|v| !v.is_finite())) {
                        Some(i) => Err(tube_err(gtubes_tubes::TubeError::NonFinite {
                            point: first + i,
                            what: "colour",
                        })),
                        None => Ok(()),
                    }
                })?;
            }
        }
        if let Some(k) = l.point_type {
            self.crc(&e[k])?;
        }
        let mut roots = 0usize;
        self.pieces::<u32, FormatError>(parent, |_, p| {
            roots += p.iter().filter(|&&p| p == NO_PARENT).count();
            Ok(())
        })?;
        if roots as u64 != l.lines {
            return Err(lines_error(name, l.lines, roots));
        }
        if let Some(k) = l.line_array {
            self.crc(&e[k])?;
            let stored: &[u32] = cast(self.bytes(&e[k])).expect("u32 array");
            let mut at = 0usize;
            let mut same = true;
            self.pieces::<u32, FormatError>(parent, |first, p| {
                for (j, &q) in p.iter().enumerate() {
                    if q == NO_PARENT {
                        same &= stored.get(at) == Some(&((first + j) as u32));
                        at += 1;
                    }
                }
                Ok(())
            })?;
            self.release();
            if !same {
                return Err(line_array_error(name, &e[k]));
            }
        }
        for (e, _, _) in l.attributes() {
            self.crc(e)?;
        }
        Ok(())
    }

    /// The file's name, as errors give it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of points.
    pub fn points(&self) -> usize {
        self.spheres().len()
    }

    /// The sphere of each point (finite, radius >= 0).
    pub fn spheres(&self) -> &[Sphere] {
        cast(self.bytes(&self.layout.entries[self.layout.spheres])).expect("checked in open")
    }

    /// The predecessor of each point or `NO_PARENT` (in range, no cycle).
    pub fn parent(&self) -> &[u32] {
        cast(self.bytes(&self.layout.entries[self.layout.parent])).expect("checked in open")
    }

    /// The colours, as stored.
    pub fn colors(&self) -> MappedColors<'_> {
        match self.layout.colors.map(|k| &self.layout.entries[k]) {
            None => MappedColors::None,
            Some(e) if e.dtype == Dtype::U8 => {
                MappedColors::Bytes(cast(self.bytes(e)).expect("checked in open"))
            }
            Some(e) => MappedColors::Linear(cast(self.bytes(e)).expect("checked in open")),
        }
    }

    /// The SWC type of each point, or empty.
    pub fn point_type(&self) -> &[i32] {
        match self.layout.point_type {
            Some(k) => cast(self.bytes(&self.layout.entries[k])).expect("checked in open"),
            None => &[],
        }
    }

    /// Number of lines (= roots).
    pub fn lines(&self) -> usize {
        self.layout.lines as usize
    }

    /// The attributes, in file order.
    pub fn attributes(&self) -> Vec<MappedAttribute<'_>> {
        self.layout
            .attributes()
            .map(|(e, name, per)| MappedAttribute {
                name,
                per,
                components: e.components as usize,
                values: cast(self.bytes(e)).unwrap_or(&[]),
            })
            .collect()
    }

    /// As [`crate::Loaded::radius_is_default`].
    pub fn radius_is_default(&self) -> bool {
        self.layout.flags & FLAG_RADIUS_IS_DEFAULT != 0
    }

    /// The loader's warnings (arrays this reader does not know).
    pub fn warnings(&self) -> &[String] {
        &self.layout.warnings
    }
}
