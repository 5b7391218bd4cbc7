//! Writing `.gtubes` piece by piece ([`NativeStream`]): for data too large to hold (a
//! billion-link assembly). The counts are given up front, so the layout (every array's offset)
//! is fixed before the first byte; each [`NativeStream::push`] appends the next points to
//! every array at its own cursor with positional writes, each array's CRC-32 runs along, and
//! [`NativeStream::finish`] writes the header and TOC (with the CRCs) last, syncs, and renames
//! the temporary file over the target. Dropped unfinished (an error, a panic), it removes the
//! temporary file: the target is never half-written. The file is byte for byte what
//! [`crate::save`] writes for the same data.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use gtubes_math::Sphere;

use super::index::{Covered, IndexBuilder, INDEX};
use super::write::{put32, put64};
use super::{
    align_up, ent, hdr, Dtype, COLORS, ENTRY_LEN, HEADER_LEN, LINES, MAJOR, MINOR, MINOR_INDEXED,
    NAME_LEN, NATIVE_MAGIC, PARENT, POINT_ATTR, POINT_TYPE, SPHERES,
};
use crate::{ErrorKind, FormatError, Location};

/// What a streamed `.gtubes` holds: its counts and which optional arrays.
#[derive(Clone, Debug, Default)]
pub struct StreamLayout {
    /// Points in all.
    pub points: u64,
    /// Lines (roots) in all.
    pub lines: u64,
    /// A `colors` array (f32 × 3 per point).
    pub colors: bool,
    /// A `point_type` array (i32 per point).
    pub point_type: bool,
    /// Scalar per-point attributes (one f32 per point each), by name, in the order
    /// `crate::save` writes them (the order of `Loaded::attributes`).
    pub point_attributes: Vec<String>,
}

struct Array {
    name: String,
    /// What the array holds: `Some(i)` the `i`-th point attribute, else by its name.
    attribute: Option<usize>,
    dtype: Dtype,
    components: u32,
    count: u64,
    per_line: bool,
    offset: u64,
    at: u64,
    crc: crc32fast::Hasher,
}

impl Array {
    fn len(&self) -> u64 {
        self.count * self.components as u64 * self.dtype.size()
    }
}

/// A `.gtubes` being written in pieces (module docs).
pub struct NativeStream {
    path: PathBuf,
    tmp: PathBuf,
    /// The file has no name (Unix: [`NativeStream::create_unnamed`]); `finish` keeps it open.
    unnamed: bool,
    file: File,
    arrays: Vec<Array>,
    layout: StreamLayout,
    buf: Vec<u8>,
    done: bool,
    /// The brick index being made (none for small files), and the points whose predecessor
    /// comes in a later piece (their links' boxes wait for [`NativeStream::finish`]).
    index: Option<IndexBuilder>,
    pending: Vec<(u64, u32)>,
    /// Points pushed so far.
    pushed: u64,
}

/// The points of one [`NativeStream::push`]: the next points of the file, predecessors and
/// roots as indices into the whole file.
#[derive(Clone, Copy, Debug)]
pub struct StreamPiece<'a> {
    /// Spheres.
    pub spheres: &'a [Sphere],
    /// Predecessor of each point (file-wide index) or `u32::MAX`.
    pub parent: &'a [u32],
    /// One colour per point when the layout has colours, else empty.
    pub colors: &'a [[f32; 3]],
    /// One SWC type per point when the layout has types, else empty.
    pub point_type: &'a [i32],
    /// The file-wide indices of the roots among these points, in order.
    pub roots: &'a [u32],
    /// One slice per [`StreamLayout::point_attributes`], one value per point each.
    pub attributes: &'a [&'a [f32]],
}

impl NativeStream {
    /// Starts a file that nothing names (a temporary file in `path`'s directory, its name
    /// removed as soon as it is open, on Unix), for a caller that maps it once written
    /// ([`NativeStream::finish_file`]): however the process ends, no file is left behind.
    /// Elsewhere it is [`NativeStream::create`] of `path`. Errors name `path`.
    pub fn create_unnamed(path: &Path, layout: StreamLayout) -> Result<NativeStream, FormatError> {
        let mut s = NativeStream::create(path, layout)?;
        #[cfg(unix)]
        if std::fs::remove_file(&s.tmp).is_ok() {
            s.unnamed = true;
        }
        Ok(s)
    }

    /// Starts `path` (written as a temporary file beside it until [`NativeStream::finish`]).
    pub fn create(path: &Path, layout: StreamLayout) -> Result<NativeStream, FormatError> {
        let (p, l) = (layout.points, layout.lines);
        let mut arrays = vec![
            (SPHERES, Dtype::F32, 4, p, false),
            (PARENT, Dtype::U32, 1, p, false),
            (LINES, Dtype::U32, 1, l, true),
        ];
        if layout.point_type {
            arrays.push((POINT_TYPE, Dtype::I32, 1, p, false));
        }
        if layout.colors {
            arrays.push((COLORS, Dtype::F32, 3, p, false));
        }
        type Planned = (String, Option<usize>, Dtype, u32, u64, bool);
        let mut arrays: Vec<Planned> = arrays
            .into_iter()
            .map(|(n, d, c, k, l)| (n.to_string(), None, d, c, k, l))
            .collect();
        for (i, a) in layout.point_attributes.iter().enumerate() {
            let name = format!("{POINT_ATTR}{a}");
            if name.len() > NAME_LEN || a.is_empty() {
                return Err(FormatError::new(
                    path.display().to_string(),
                    Location::None,
                    ErrorKind::CannotWrite(format!(
                        "attribute name `{a}`: empty or longer than {} bytes",
                        NAME_LEN - POINT_ATTR.len()
                    )),
                ));
            }
            arrays.push((name, Some(i), Dtype::F32, 1, p, false));
        }
        // The brick index covers every per-point array, attributes included, and comes last.
        let covered: Vec<Covered> = arrays
            .iter()
            .enumerate()
            .filter(|a| !a.1 .5)
            .map(|(k, a)| Covered {
                toc: k as u32,
                bytes_per_point: a.3 as u64 * a.2.size(),
            })
            .collect();
        let index = IndexBuilder::new(p, covered);
        if index.is_some() {
            arrays.push((INDEX.to_string(), None, Dtype::U8, 1, p, false));
        }
        let mut at = align_up(HEADER_LEN as u64 + (arrays.len() * ENTRY_LEN) as u64);
        let arrays = arrays
            .into_iter()
            .map(|(name, attribute, dtype, components, count, per_line)| {
                let a = Array {
                    name,
                    attribute,
                    dtype,
                    components,
                    count,
                    per_line,
                    offset: at,
                    at,
                    crc: crc32fast::Hasher::new(),
                };
                at = align_up(at + a.len());
                a
            })
            .collect();
        let tmp = crate::write::temp_path(path);
        // Read as well: the index reads back spheres of earlier pieces.
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .map_err(|e| FormatError::io(path, e))?;
        Ok(NativeStream {
            path: path.to_path_buf(),
            tmp,
            unnamed: false,
            file,
            arrays,
            layout,
            buf: Vec::new(),
            done: false,
            index,
            pending: Vec::new(),
            pushed: 0,
        })
    }

    fn fail(&self, msg: String) -> FormatError {
        FormatError::new(
            self.path.display().to_string(),
            Location::None,
            ErrorKind::CannotWrite(msg),
        )
    }

    /// Appends the next points (see [`StreamPiece`]); fails when they pass the layout's counts.
    pub fn push(&mut self, piece: &StreamPiece<'_>) -> Result<(), FormatError> {
        let m = piece.spheres.len();
        let want = |len: usize, on: bool| len == if on { m } else { 0 };
        if piece.parent.len() != m
            || !want(piece.colors.len(), self.layout.colors)
            || !want(piece.point_type.len(), self.layout.point_type)
            || piece.attributes.len() != self.layout.point_attributes.len()
            || piece.attributes.iter().any(|a| a.len() != m)
        {
            return Err(self.fail(format!(
                "a piece of {m} points with {} predecessors, {} colours, {} types, attributes \
                 of {:?} values",
                piece.parent.len(),
                piece.colors.len(),
                piece.point_type.len(),
                piece.attributes.iter().map(|a| a.len()).collect::<Vec<_>>()
            )));
        }
        if self.pushed + m as u64 > self.layout.points {
            let n = self.layout.points;
            return Err(self.fail(format!("more points than the {n} announced")));
        }
        // The chunk boxes: a predecessor in this piece or an earlier one (read back from the
        // file), or a later one (the link waits for `finish`).
        if let Some(mut ix) = self.index.take() {
            let (first, spheres_at) = (self.pushed, self.arrays[0].offset);
            let mut pending = std::mem::take(&mut self.pending);
            let mut failed = None;
            ix.points(first, piece.spheres, piece.parent, |i, p| {
                let p = p as u64;
                if p >= first && p < first + m as u64 {
                    Some(piece.spheres[(p - first) as usize])
                } else if p < first {
                    match read_sphere(&self.file, spheres_at, p) {
                        Ok(s) => Some(s),
                        Err(e) => {
                            failed = Some(e);
                            None
                        }
                    }
                } else {
                    pending.push((i, p as u32));
                    None
                }
            });
            self.index = Some(ix);
            self.pending = pending;
            if let Some(e) = failed {
                return Err(FormatError::io(&self.path, e));
            }
        }
        self.pushed += m as u64;
        for k in 0..self.arrays.len() {
            if self.arrays[k].name == INDEX {
                continue;
            }
            let mut buf = std::mem::take(&mut self.buf);
            buf.clear();
            let (name, attribute) = (self.arrays[k].name.as_str(), self.arrays[k].attribute);
            let words = |b: &mut Vec<u8>, vs: &[f32]| {
                for v in vs {
                    b.extend_from_slice(&v.to_le_bytes());
                }
            };
            match name {
                _ if attribute.is_some() => {
                    words(&mut buf, piece.attributes[attribute.expect("checked")]);
                }
                SPHERES => {
                    for s in piece.spheres {
                        words(&mut buf, &[s.center.x, s.center.y, s.center.z, s.radius]);
                    }
                }
                PARENT => piece
                    .parent
                    .iter()
                    .for_each(|v| buf.extend_from_slice(&v.to_le_bytes())),
                LINES => piece
                    .roots
                    .iter()
                    .for_each(|v| buf.extend_from_slice(&v.to_le_bytes())),
                POINT_TYPE => piece
                    .point_type
                    .iter()
                    .for_each(|v| buf.extend_from_slice(&v.to_le_bytes())),
                _ => piece.colors.iter().for_each(|c| words(&mut buf, c)),
            }
            let a = &self.arrays[k];
            if a.at + buf.len() as u64 > a.offset + a.len() {
                let what = if a.per_line { "lines" } else { "points" };
                let n = a.count;
                self.buf = buf;
                return Err(self.fail(format!("more {what} than the {n} announced")));
            }
            let r = self.file.write_all_at(&buf, a.at);
            if let Err(e) = r {
                self.buf = buf;
                return Err(FormatError::io(&self.path, e));
            }
            if let Some(ix) = &mut self.index {
                if !self.arrays[k].per_line {
                    let c = self.arrays[..k].iter().filter(|a| !a.per_line).count();
                    ix.bytes(c, &buf);
                }
            }
            let a = &mut self.arrays[k];
            a.crc.update(&buf);
            a.at += buf.len() as u64;
            self.buf = buf;
        }
        Ok(())
    }

    /// Writes the header and TOC, syncs and renames the file over the target; fails (and
    /// removes the temporary file) when fewer points or lines came than announced.
    pub fn finish(self) -> Result<(), FormatError> {
        self.finish_file().map(|_| ())
    }

    /// [`NativeStream::finish`], returning the file, open; a file without a name
    /// ([`NativeStream::create_unnamed`]) keeps none and is not synced (it goes with the
    /// process).
    pub fn finish_file(mut self) -> Result<File, FormatError> {
        if let Some(a) = self
            .arrays
            .iter()
            .find(|a| a.name != INDEX && a.at != a.offset + a.len())
        {
            let (what, per) = if a.per_line {
                ("lines", a.components as u64 * 4)
            } else {
                ("points", a.components as u64 * a.dtype.size())
            };
            return Err(self.fail(format!(
                "{} {what} written of the {} announced",
                (a.at - a.offset) / per,
                a.count
            )));
        }
        if let Some(mut ix) = self.index.take() {
            let spheres_at = self.arrays[0].offset;
            for &(i, p) in &std::mem::take(&mut self.pending) {
                let r = read_sphere(&self.file, spheres_at, i)
                    .and_then(|s| Ok((s, read_sphere(&self.file, spheres_at, p as u64)?)));
                let (s, q) = r.map_err(|e| FormatError::io(&self.path, e))?;
                ix.link(i, s, Some(q));
            }
            let bytes = ix.finish(self.layout.points);
            let a = self.arrays.last_mut().expect("the index is the last array");
            a.crc.update(&bytes);
            a.at = a.offset + bytes.len() as u64;
            let at = a.offset;
            self.file
                .write_all_at(&bytes, at)
                .map_err(|e| FormatError::io(&self.path, e))?;
        }
        let minor = if self.arrays.iter().any(|a| a.name == INDEX) {
            MINOR_INDEXED
        } else {
            MINOR
        };
        let mut toc = vec![0u8; self.arrays.len() * ENTRY_LEN];
        for (a, e) in self.arrays.iter().zip(toc.chunks_exact_mut(ENTRY_LEN)) {
            e[..a.name.len()].copy_from_slice(a.name.as_bytes());
            e[ent::DTYPE..ent::DTYPE + 4].copy_from_slice(&a.dtype.code());
            put32(e, ent::COMPONENTS, a.components);
            put64(e, ent::COUNT, a.count);
            put64(e, ent::OFFSET, a.offset);
            put64(e, ent::BYTE_LENGTH, a.len());
            put32(e, ent::PER, u32::from(a.per_line));
            put32(e, ent::CRC, a.crc.clone().finalize());
        }
        let file_size = self.arrays.last().map_or(0, |a| a.offset + a.len());
        let mut header = [0u8; HEADER_LEN];
        header[..8].copy_from_slice(NATIVE_MAGIC);
        header[hdr::MAJOR..hdr::MAJOR + 2].copy_from_slice(&MAJOR.to_le_bytes());
        header[hdr::MINOR..hdr::MINOR + 2].copy_from_slice(&minor.to_le_bytes());
        put64(&mut header, hdr::FILE_SIZE, file_size);
        put64(&mut header, hdr::POINTS, self.layout.points);
        put64(&mut header, hdr::LINES, self.layout.lines);
        put64(&mut header, hdr::TOC_OFFSET, HEADER_LEN as u64);
        put32(&mut header, hdr::TOC_COUNT, self.arrays.len() as u32);
        put32(&mut header, hdr::TOC_ENTRY_SIZE, ENTRY_LEN as u32);
        let mut h = crc32fast::Hasher::new();
        h.update(&header[..hdr::CRC]);
        h.update(&toc);
        put32(&mut header, hdr::CRC, h.finalize());
        let io = |s: &Self, e| FormatError::io(&s.path, e);
        self.file
            .write_all_at(&header, 0)
            .map_err(|e| io(&self, e))?;
        self.file
            .write_all_at(&toc, HEADER_LEN as u64)
            .map_err(|e| io(&self, e))?;
        // Zero padding between arrays is the file's holes; the length covers the last array.
        self.file.set_len(file_size).map_err(|e| io(&self, e))?;
        if !self.unnamed {
            self.file.sync_all().map_err(|e| io(&self, e))?;
            std::fs::rename(&self.tmp, &self.path).map_err(|e| io(&self, e))?;
        }
        self.done = true;
        self.file.try_clone().map_err(|e| io(&self, e))
    }
}

/// Sphere `p` of the spheres array at byte `at`, read back from the file being written.
fn read_sphere(file: &File, at: u64, p: u64) -> std::io::Result<Sphere> {
    let mut b = [0u8; 16];
    file.read_exact_at(&mut b, at + 16 * p)?;
    let f = |k: usize| f32::from_le_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
    Ok(Sphere::new(gtubes_math::Vec3::new(f(0), f(4), f(8)), f(12)))
}

impl Drop for NativeStream {
    fn drop(&mut self) {
        if !self.done && !self.unnamed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Loaded;

    /// A set (with a point attribute) streamed in uneven pieces is the file `save` writes, byte for byte; too few or too
    /// many points give errors naming the file and leave nothing behind.
    #[test]
    fn streamed_file_is_the_saved_file() {
        let d = std::env::temp_dir().join(format!("gtubes-stream-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let set = gtubes_gen_free_set();
        let n = set.points().len();
        let types: Vec<i32> = (0..n as i32).map(|i| i % 5).collect();
        let w: Vec<f32> = (0..n).map(|i| i as f32 * 0.25).collect();
        let loaded = Loaded {
            point_type: types.clone(),
            attributes: vec![crate::Attribute {
                name: "w".into(),
                per: crate::Per::Point,
                components: 1,
                values: w.clone(),
            }],
            ..Loaded::from_tubes(set.clone())
        };
        let a = d.join("a.gtubes");
        crate::save(&a, &loaded).unwrap();
        let roots: Vec<u32> = (0..n as u32)
            .filter(|&i| set.parent()[i as usize] == u32::MAX)
            .collect();
        let layout = StreamLayout {
            points: n as u64,
            lines: roots.len() as u64,
            colors: true,
            point_type: true,
            point_attributes: vec!["w".into()],
        };
        let b = d.join("b.gtubes");
        let mut s = NativeStream::create(&b, layout.clone()).unwrap();
        let mut at = 0;
        for len in [1, 7, 100, n] {
            let end = (at + len).min(n);
            let r: Vec<u32> = roots
                .iter()
                .copied()
                .filter(|&i| (at as u32..end as u32).contains(&i))
                .collect();
            s.push(&StreamPiece {
                spheres: &set.points()[at..end],
                parent: &set.parent()[at..end],
                colors: &set.colors()[at..end],
                point_type: &types[at..end],
                roots: &r,
                attributes: &[&w[at..end]],
            })
            .unwrap();
            at = end;
        }
        s.finish().unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        // Too few points: refused at finish, nothing left.
        let c = d.join("c.gtubes");
        let mut s = NativeStream::create(&c, layout.clone()).unwrap();
        s.push(&StreamPiece {
            spheres: &set.points()[..3],
            parent: &set.parent()[..3],
            colors: &set.colors()[..3],
            point_type: &types[..3],
            roots: &roots[..1],
            attributes: &[&w[..3]],
        })
        .unwrap();
        let e = s.finish().unwrap_err().to_string();
        assert!(
            e.contains("c.gtubes") && e.contains("3 points written of the"),
            "{e}"
        );
        // Too many: refused at the push.
        let mut s = NativeStream::create(
            &c,
            StreamLayout {
                points: 2,
                ..layout.clone()
            },
        )
        .unwrap();
        let e = s
            .push(&StreamPiece {
                spheres: &set.points()[..3],
                parent: &set.parent()[..3],
                colors: &set.colors()[..3],
                point_type: &types[..3],
                roots: &roots[..1],
                attributes: &[&w[..3]],
            })
            .unwrap_err()
            .to_string();
        assert!(e.contains("more points than the 2 announced"), "{e}");
        drop(s);
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// With thousands of points the file has a brick index (format 1.1), made along the
    /// pieces (predecessors in earlier pieces read back from the file, one in a later piece
    /// waiting for `finish`): still byte for byte the file `save` writes.
    #[test]
    fn streamed_indexed_file_is_the_saved_file() {
        let d = std::env::temp_dir().join(format!("gtubes-stream-ix-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        let n = 5000usize;
        let pts: Vec<Sphere> = (0..n)
            .map(|i| {
                let t = i as f32 * 0.01;
                Sphere::new(gtubes_math::Vec3::new(t.cos() * 5.0, t, t.sin()), 0.1)
            })
            .collect();
        // Lines of 500; point 1000 (a piece's first) hangs from point 999's line start, and
        // point 1200 from point 4100 (a later piece).
        let mut parents: Vec<i64> = (0..n as i64)
            .map(|i| if i % 500 == 0 { -1 } else { i - 1 })
            .collect();
        parents[1000] = 0;
        parents[1201] = 4100;
        parents[1200] = -1;
        let set = gtubes_tubes::TubeSet::new(pts, &parents).unwrap();
        let a = d.join("a.gtubes");
        crate::save(&a, &Loaded::from_tubes(set.clone())).unwrap();
        let roots: Vec<u32> = (0..n as u32)
            .filter(|&i| set.parent()[i as usize] == u32::MAX)
            .collect();
        let layout = StreamLayout {
            points: n as u64,
            lines: roots.len() as u64,
            colors: false,
            point_type: false,
            point_attributes: Vec::new(),
        };
        let b = d.join("b.gtubes");
        let mut s = NativeStream::create(&b, layout).unwrap();
        for (lo, hi) in [(0, 1000), (1000, 1300), (1300, n)] {
            let r: Vec<u32> = roots
                .iter()
                .copied()
                .filter(|&i| (lo as u32..hi as u32).contains(&i))
                .collect();
            s.push(&StreamPiece {
                spheres: &set.points()[lo..hi],
                parent: &set.parent()[lo..hi],
                colors: &[],
                point_type: &[],
                roots: &r,
                attributes: &[],
            })
            .unwrap();
        }
        s.finish().unwrap();
        let (x, y) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert_eq!(u16::from_le_bytes([x[10], x[11]]), MINOR_INDEXED);
        assert!(x == y, "the streamed file differs from the saved one");
        let _ = std::fs::remove_dir_all(&d);
    }

    /// A few branching lines with colours (the formats crate has no generator dependency).
    fn gtubes_gen_free_set() -> gtubes_tubes::TubeSet {
        let pts: Vec<Sphere> = (0..300)
            .map(|i| {
                let t = i as f32 * 0.1;
                Sphere::new(
                    gtubes_math::Vec3::new(t.cos() * 5.0, t, t.sin()),
                    0.2 + (i % 3) as f32 * 0.05,
                )
            })
            .collect();
        let parents: Vec<i64> = (0..300)
            .map(|i| if i % 50 == 0 { -1 } else { i - 1 })
            .collect();
        let colors = (0..300)
            .map(|i| [(i % 7) as f32 / 7.0, 0.5, 0.25])
            .collect();
        gtubes_tubes::TubeSet::new(pts, &parents)
            .unwrap()
            .with_colors(colors)
            .unwrap()
    }
}
