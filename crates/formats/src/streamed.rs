//! Inputs converted to `.gtubes` without being loaded ([`StreamedInput`]), for builds of
//! inputs too large to hold: a peer `.tubes` point list, an MRtrix `.tck`, a TrackVis `.trk`, a
//! TRX tractogram or a legacy VTK polydata file is mapped and read in passes, a piece at a
//! time, and written with [`NativeStream`]. The pages of the input are dropped from the process as each piece is
//! consumed, so the memory is a few pieces whatever the input's size.
//!
//! The arrays written are those [`crate::load`] gives, then changed by the constant rules of a
//! [`PointRule`] as `--radius`, `--color` and `--radius-scale` change a loaded file, bit for
//! bit; the errors and warnings are the loader's, naming the input and the same place in it.
//! A `.trk`'s scalars and properties, a TRX's `dpv`/`dps` arrays and a VTK file's point and
//! cell arrays are not written (a scene holds the geometry); they are described, with their
//! ranges, as `info` describes them. A `.trk` scalar, a TRX `dpv` array or a VTK point array
//! named like a radius gives the radii as the request's style takes it (a TRX's kept in
//! memory, 4 B per vertex, as its member is read for its range). A TRX's positions are read
//! through their zip entry (stored or deflated) a piece at a time, its offsets whole (8 B per
//! streamline).
//!
//! The passes:
//! - `.tubes`: (1) the spheres are checked, (2) the predecessors are checked and the roots
//!   counted, (3) the points are written. A cycle among predecessors that follow their points
//!   is found when the written file is mapped and checked ([`MappedNative::open`]).
//! - `.vtk`: (0) opening it reads every section as the loader does, checking each array and
//!   keeping only where it lies and the lines' offsets (8 B per line, `vtk::VtkData`); then the
//!   connectivity is checked (1 bit per point for the points it uses), the arrays' tuple
//!   counts and ranges taken, and the passes below follow, reading the points (and a radius
//!   array) in place. Where the connectivity is not `0, 1, ..., n-1` (no real file seen so
//!   far) the points are gathered in memory first: 12 B per point, 16 with a radius array.
//! - `.tck`, `.trk`, `.trx`, `.vtk`: (1) the points and streamlines are counted, the records and the data's
//!   end checked and the attributes' ranges taken, (2) the steps of the default radius's
//!   sample are measured (only when the rule sets no radius: the sample's stride depends on
//!   the point count), (3) the points are written.

use std::fs::File;
use std::path::Path;

use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::NO_PARENT;

use crate::bytes::Endian;
use crate::error::tube_point;
use crate::lines::keep_rows;
use crate::lines::{median_radius, sample_stride};
use crate::native::mapped::release_pages;
use crate::peer::txt_points;
use crate::peer::{tubes_count, tubes_record, tubes_records, TUBES_RECORD};
use crate::swc::{self, IdIndex, Sample};
use crate::tck::{TckData, Triple};
use crate::text::lone_cr;
use crate::trk::{Columns, TrkData, TrkWalked, HEADER as TRK_HEADER};
use crate::trx::{read_member, read_member_in, trx_zip, TrxData};
use crate::vtk::VtkData;
use crate::{
    ErrorKind, Format, FormatError, Header, Location, MappedNative, NativeStream, Per,
    StreamLayout, StreamPiece,
};

/// Points per piece written (and, for `.tubes`, read): a piece's arrays take about 8 MB.
const PIECE: usize = 1 << 18;

/// The constant style rules a conversion applies to every point, as the request's style
/// applies them to a loaded file: the radius, then the colour, then the radius scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointRule {
    /// Every radius (`--radius R`); `None` keeps the file's (or the reader's default).
    pub radius: Option<f32>,
    /// Every radius times this after the rest (`--radius-scale`; 1 leaves them).
    pub radius_scale: f32,
    /// One colour for every point (`--color`), written as the file's colours.
    pub color: Option<[f32; 3]>,
}

impl Default for PointRule {
    fn default() -> PointRule {
        PointRule {
            radius: None,
            radius_scale: 1.0,
            color: None,
        }
    }
}

/// Whether an attribute of `components` values called `name` is one the request's style
/// takes as the radii of a file without (`style::radius_attribute`): one value, named like a
/// radius (`radius`, `TubeRadius`, ...).
pub fn names_a_radius(name: &str, components: usize) -> bool {
    components == 1 && name.to_ascii_lowercase().contains("radius")
}

/// Widens the range `r` (smallest, largest) to hold `v` when it is finite: the one rule of
/// every attribute range ([`crate::Attribute::range`], the conversions' summaries, `info` of a
/// mapped file), so that they agree.
pub fn widen(r: &mut Option<(f32, f32)>, v: f32) {
    if v.is_finite() {
        *r = Some(r.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))));
    }
}

impl PointRule {
    #[inline]
    fn apply(&self, s: &mut Sphere) {
        if let Some(r) = self.radius {
            s.radius = r;
        }
        if self.radius_scale != 1.0 {
            s.radius *= self.radius_scale;
        }
    }
}

/// What a conversion found besides the arrays it wrote.
#[derive(Clone, Debug)]
pub struct Streamed {
    /// Points written.
    pub points: usize,
    /// Lines (roots) written.
    pub lines: usize,
    /// The loader's warnings about the input, each prefixed with its name.
    pub warnings: Vec<String>,
    /// The `.tck` header, as [`crate::Loaded::header`] holds it.
    pub header: Option<Header>,
    /// The reader's default radius (before the rule's scale), when the input had no radii
    /// and the rule set none ([`crate::Loaded::radius_is_default`]).
    pub default_radius: Option<f32>,
    /// The per-point scalar taken as the radii, as `style::radius_attribute` takes it (a
    /// `.trk` scalar named like a radius, when the rule sets none).
    pub radius_from: Option<String>,
    /// The attributes the input carries (not written: a scene holds the geometry), as
    /// [`crate::Loaded::attributes`] lists them, each with its range.
    pub attributes: Vec<AttributeSummary>,
    /// The SWC types written and how many points have each, by type.
    pub types: Vec<(i32, usize)>,
}

/// An attribute of a converted input: its name, what it belongs to, its values per tuple,
/// and the smallest and largest finite value ([`crate::Attribute::range`]).
#[derive(Clone, Debug, PartialEq)]
pub struct AttributeSummary {
    /// As [`crate::Attribute::name`].
    pub name: String,
    /// As [`crate::Attribute::per`].
    pub per: Per,
    /// As [`crate::Attribute::components`].
    pub components: usize,
    /// As [`crate::Attribute::range`].
    pub range: Option<(f32, f32)>,
}

enum Kind {
    Tubes {
        points: usize,
        warnings: Vec<String>,
    },
    Tck,
    Trk,
    Trx,
    Vtk(VtkData),
    /// SWC samples (`swc`) or a peer `.txt` point list: text, a point per line.
    Text {
        swc: bool,
    },
}

/// An input that is converted rather than loaded (module docs), mapped, its header read.
pub struct StreamedInput {
    name: String,
    map: memmap2::Mmap,
    kind: Kind,
    points_at_most: usize,
}

impl StreamedInput {
    /// Maps `path` and reads its header when it is a `.tubes`, `.tck`, `.trk`, TRX or legacy VTK
    /// file (by magic, then by extension, as [`crate::load`] picks; a VTK file's sections are
    /// all read and checked here); `Ok(None)` for other formats, on a big-endian
    /// CPU, or when the file cannot be mapped (the caller then loads it). A damaged header is
    /// the loader's error.
    pub fn open(path: &Path) -> Result<Option<StreamedInput>, FormatError> {
        let name = path.display().to_string();
        let meta = std::fs::metadata(path).map_err(|e| FormatError::io(path, e))?;
        if !meta.is_file() || cfg!(target_endian = "big") || meta.len() == 0 {
            return Ok(None);
        }
        let file = std::fs::File::open(path).map_err(|e| FormatError::io(path, e))?;
        // SAFETY: read-only; another process truncating or rewriting the file while it is
        // mapped is the hazard `load` accepts for `.gtubes` (native/map.rs).
        let Ok(map) = (unsafe { memmap2::MmapOptions::new().map(&file) }) else {
            return Ok(None);
        };
        let (kind, points_at_most) =
            match Format::from_magic(&map).or_else(|| Format::from_path(path)) {
                Some(Format::TubesBin) => {
                    let (points, warnings) = tubes_count(&name, &map)?;
                    (Kind::Tubes { points, warnings }, points)
                }
                Some(Format::Tck) => {
                    let t = TckData::read(&name, &map)?;
                    (Kind::Tck, (map.len() - t.offset) / t.triple())
                }
                Some(Format::Trk) => {
                    let t = TrkData::read(&name, &map)?;
                    (Kind::Trk, (map.len() - TRK_HEADER) / t.per_point())
                }
                Some(Format::Trx) => {
                    let (t, _) = TrxData::open(&name, &map)?;
                    (Kind::Trx, t.nv)
                }
                Some(f @ (Format::Swc | Format::TubesTxt)) => {
                    lone_cr(&name, &map)?;
                    // At most one point per line; the pages dropped as they are counted.
                    let mut lines = 1;
                    for (k, c) in map.chunks(1 << 20).enumerate() {
                        lines += memchr::memchr_iter(b'\n', c).count();
                        release_pages(&map, k << 20, (k << 20) + c.len());
                    }
                    let swc = f == Format::Swc;
                    (Kind::Text { swc }, lines)
                }
                Some(Format::Vtk) => {
                    let v = VtkData::read(&name, &map, &|a, b| release_pages(&map, a, b))?;
                    let n = v.points_out();
                    (Kind::Vtk(v), n)
                }
                _ => return Ok(None),
            };
        #[cfg(unix)]
        let _ = map.advise(memmap2::Advice::Sequential);
        Ok(Some(StreamedInput {
            name,
            map,
            kind,
            points_at_most,
        }))
    }

    /// The input's name, as errors give it.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// At most how many points the input holds, from its header and size, before any pass.
    pub fn points_at_most(&self) -> usize {
        self.points_at_most
    }

    /// The input's size in bytes.
    pub fn file_bytes(&self) -> u64 {
        self.map.len() as u64
    }

    /// Writes the input as a `.gtubes` file (with `rule` applied), maps it and checks it;
    /// `progress(done, total)` hears of the bytes read over all passes. On Unix the file has
    /// no name (a temporary file in `out`'s directory, removed as soon as it is open,
    /// `NativeStream::create_unnamed`), so nothing is left behind however the process ends;
    /// elsewhere it is `out`, not left behind on error. Errors about it name `out`.
    pub fn convert(
        &self,
        out: &Path,
        rule: &PointRule,
        progress: &dyn Fn(u64, u64),
    ) -> Result<(Streamed, MappedNative), FormatError> {
        let streamed = match &self.kind {
            Kind::Tubes { points, warnings } => {
                self.convert_tubes(out, *points, warnings.clone(), rule, progress)?
            }
            Kind::Tck | Kind::Trk | Kind::Trx | Kind::Vtk(_) => {
                self.convert_lines(out, rule, progress)?
            }
            Kind::Text { swc } => self.convert_text(out, *swc, rule, progress)?,
        };
        let out_name = out.display().to_string();
        let (streamed, file) = streamed;
        let mapped = MappedNative::open_file(file, out).map_err(|mut e| {
            let _ = std::fs::remove_file(out);
            if e.path == out_name {
                e.path = self.name.clone();
                // A cycle, found in the written file: a text format names the sample's line.
                if let (Kind::Text { swc }, Location::Point(i)) = (&self.kind, e.location) {
                    e.location = Location::Line(self.line_of_sample(*swc, i));
                }
            }
            e
        })?;
        let mapped = mapped.ok_or_else(|| {
            let _ = std::fs::remove_file(out);
            let msg = "the converted file cannot be mapped".to_string();
            FormatError::new(&out_name, Location::None, ErrorKind::CannotWrite(msg))
        })?;
        Ok((streamed, mapped))
    }

    fn tube_err(&self, e: gtubes_tubes::TubeError) -> FormatError {
        let loc = tube_point(&e).map_or(Location::None, Location::Point);
        FormatError::new(&self.name, loc, ErrorKind::Tube(e))
    }

    fn zip_err(&self, e: zip::result::ZipError) -> FormatError {
        FormatError::new(
            &self.name,
            Location::None,
            ErrorKind::Archive(e.to_string()),
        )
    }

    /// The first pass over a TRX, in the loader's order: the positions read in pieces and
    /// checked (the first vertex that is not finite), the offsets (and `starts`, the first
    /// vertex of each streamline with points), then the attributes' ranges. `done` hears of the
    /// compressed bytes of the positions consumed, as file offsets within `span`.
    fn count_trx(
        &self,
        t: &mut TrxData,
        starts: &mut Vec<u32>,
        span: (usize, usize),
        radius: &mut Option<(Columns, Vec<f32>)>,
        done: &mut dyn FnMut(usize),
    ) -> Result<(Option<usize>, Vec<AttributeSummary>), FormatError> {
        let name = &self.name;
        let mut zip = trx_zip(name, &self.map)?;
        let (mut bad, mut i) = (None, 0usize);
        let mut xyz = Vec::new();
        let mut read = 0usize;
        let size = t.positions_bytes().unwrap_or(0).max(1) as usize;
        let pt = t.pt;
        read_member_in(
            &mut zip,
            t.pi,
            Some(t.positions_bytes()),
            name,
            PIECE * 3 * pt.size(),
            &mut |b, _| {
                xyz.clear();
                pt.extend_f32(Endian::Little, b, &mut xyz);
                for p in xyz.chunks_exact(3) {
                    if bad.is_none() && !p.iter().all(|v| v.is_finite()) {
                        bad = Some(i);
                    }
                    i += 1;
                }
                read += b.len();
                done(span.0 + (read as u128 * span.1 as u128 / size as u128) as usize);
                Ok(())
            },
        )?;
        let offsets = t.offsets(&mut zip, name)?;
        let kept = t.kept(&offsets, name, starts)?;
        drop(offsets);
        let mut out = Vec::new();
        for a in t.attributes(name) {
            let mut range: Option<(f32, f32)> = None;
            let mut take = |vs: &[f32]| vs.iter().for_each(|&v| widen(&mut range, v));
            let row = a.components * a.dtype.size();
            let mut vals = Vec::new();
            // The first per-vertex array named like a radius gives the radii
            // (`style::radius_attribute`): its values are kept, 4 B per vertex.
            let keep =
                a.per == Per::Point && radius.is_none() && names_a_radius(&a.name, a.components);
            let mut radii = Vec::new();
            if a.per == Per::Point {
                read_member_in(
                    &mut zip,
                    a.member,
                    Some(a.bytes()),
                    name,
                    PIECE * row,
                    &mut |b, _| {
                        vals.clear();
                        a.dtype.extend_f32(Endian::Little, b, &mut vals);
                        take(&vals);
                        if keep {
                            radii.extend_from_slice(&vals);
                        }
                        Ok(())
                    },
                )?;
                if keep {
                    let c = Columns {
                        name: a.name.clone(),
                        start: 0,
                        len: 1,
                    };
                    *radius = Some((c, radii));
                }
            } else {
                let raw = read_member(&mut zip, a.member, Some(a.bytes()), name)?;
                a.dtype.extend_f32(Endian::Little, &raw, &mut vals);
                take(&keep_rows(&vals, a.components, &kept));
            }
            out.push(AttributeSummary {
                name: a.name,
                per: a.per,
                components: a.components,
                range,
            });
        }
        Ok((bad, out))
    }

    /// [`crate::load`]'s error for a valid file without points.
    fn empty(&self, msg: &str) -> FormatError {
        FormatError::new(&self.name, Location::None, ErrorKind::Empty(msg.into()))
    }

    fn release(&self, start: usize, end: usize) {
        release_pages(&self.map, start, end);
    }

    fn convert_tubes(
        &self,
        out: &Path,
        n: usize,
        warnings: Vec<String>,
        rule: &PointRule,
        progress: &dyn Fn(u64, u64),
    ) -> Result<(Streamed, File), FormatError> {
        gtubes_tubes::check_point_count(n as u64).map_err(|e| self.tube_err(e))?;
        if n == 0 {
            let msg = "no control points: the file holds no sample, so there is nothing to draw";
            return Err(self.empty(msg));
        }
        let records = tubes_records(&self.map, n);
        let base = records.as_ptr() as usize - self.map.as_ptr() as usize;
        let total = 3 * records.len() as u64;
        let piece_bytes = PIECE * TUBES_RECORD;
        let mut spheres = Vec::with_capacity(PIECE.min(n));
        let mut parent = Vec::with_capacity(PIECE.min(n));
        // Runs `f` over the records a piece at a time (its first point, its spheres and
        // predecessors), then drops the piece's pages.
        let pieces = |pass: u64,
                      spheres: &mut Vec<Sphere>,
                      parent: &mut Vec<u32>,
                      f: &mut PieceFn<'_>|
         -> Result<(), FormatError> {
            for (k, piece) in records.chunks(piece_bytes).enumerate() {
                spheres.clear();
                parent.clear();
                for rec in piece.chunks_exact(TUBES_RECORD) {
                    let (s, p) = tubes_record(rec);
                    spheres.push(s);
                    parent.push(if p < 0 { NO_PARENT } else { p as u32 });
                }
                let start = base + k * piece_bytes;
                self.release(start, start + piece.len());
                f(k * PIECE, spheres, parent)?;
                progress(
                    pass * records.len() as u64 + (k * piece_bytes + piece.len()) as u64,
                    total,
                );
            }
            Ok(())
        };
        // The loader's order: every sphere, then every predecessor.
        pieces(0, &mut spheres, &mut parent, &mut |first, s, _| {
            gtubes_tubes::check_spheres(s, first).map_err(|e| self.tube_err(e))
        })?;
        let mut lines = 0usize;
        pieces(1, &mut spheres, &mut parent, &mut |first, _, p| {
            gtubes_tubes::check_predecessors(p, first, n).map_err(|e| self.tube_err(e))?;
            lines += p.iter().filter(|&&q| q == NO_PARENT).count();
            Ok(())
        })?;
        let mut w = Writer::create(out, n, lines, rule, false)?;
        let mut roots = Vec::new();
        pieces(2, &mut spheres, &mut parent, &mut |first, s, p| {
            let mut s = s.to_vec();
            s.iter_mut().for_each(|s| rule.apply(s));
            roots.clear();
            roots.extend(
                (0..p.len())
                    .filter(|&i| p[i] == NO_PARENT)
                    .map(|i| (first + i) as u32),
            );
            w.push(self, first, &s, p, &roots)
        })?;
        let file = w.w.finish_file()?;
        let streamed = Streamed {
            points: n,
            lines,
            warnings,
            header: None,
            default_radius: None,
            radius_from: None,
            attributes: Vec::new(),
            types: Vec::new(),
        };
        Ok((streamed, file))
    }

    /// Reads the samples of an SWC (`swc`) or peer `.txt` file in order, as their loaders
    /// do, handing each to `f`; `pass` places the pass in the progress of `passes`; the pages
    /// read are dropped as it goes.
    fn text_pass(
        &self,
        swc: bool,
        (pass, passes): (u64, u64),
        progress: &dyn Fn(u64, u64),
        f: &mut dyn FnMut(Sample),
    ) -> Result<(), FormatError> {
        let (name, bytes) = (&self.name, &self.map[..]);
        let len = bytes.len() as u64;
        let mut from = 0usize;
        let mut at = |pos: usize| {
            self.release(from, pos);
            from = pos;
            progress(pass * len + pos as u64, passes * len);
        };
        if swc {
            swc::samples_at(name, bytes, f, &mut at)?;
        } else {
            let mut g = |sphere, parent, line| {
                f(Sample {
                    id: 0,
                    ty: 0,
                    sphere,
                    parent,
                    line,
                })
            };
            txt_points(name, bytes, &mut g, &mut at)?;
        }
        at(bytes.len());
        Ok(())
    }

    /// The line of sample `i` of a text file (for an error found after the passes).
    fn line_of_sample(&self, swc: bool, i: usize) -> usize {
        let (mut k, mut line) = (0usize, 0usize);
        let _ = self.text_pass(swc, (0, 1), &|_, _| {}, &mut |s| {
            if k == i {
                line = s.line;
            }
            k += 1;
        });
        line
    }

    /// An SWC or peer `.txt` file (module docs).
    fn convert_text(
        &self,
        out: &Path,
        swc: bool,
        rule: &PointRule,
        progress: &dyn Fn(u64, u64),
    ) -> Result<(Streamed, File), FormatError> {
        let name = &self.name;
        let passes = if swc { 4 } else { 3 };
        let tube_err = |e: gtubes_tubes::TubeError, line: Option<usize>| {
            let loc = line.map_or(Location::None, Location::Line);
            FormatError::new(name, loc, ErrorKind::Tube(e))
        };

        // 1: count, the ids' range, the first bad sphere (reported after the loader's earlier
        // errors).
        let (mut n, mut ids) = (0usize, (i64::MAX, i64::MIN));
        let mut piece: Vec<Sphere> = Vec::with_capacity(PIECE);
        let mut lines: Vec<usize> = Vec::with_capacity(PIECE);
        let mut bad: Option<FormatError> = None;
        let mut check = |piece: &mut Vec<Sphere>, lines: &mut Vec<usize>, first: usize| {
            if bad.is_none() {
                if let Err(e) = gtubes_tubes::check_spheres(piece, first) {
                    let line = tube_point(&e).map(|i| lines[i - first]);
                    bad = Some(tube_err(e, line));
                }
            }
            piece.clear();
            lines.clear();
        };
        self.text_pass(swc, (0, passes), progress, &mut |s| {
            ids = (ids.0.min(s.id), ids.1.max(s.id));
            piece.push(s.sphere);
            lines.push(s.line);
            n += 1;
            if piece.len() == PIECE {
                check(&mut piece, &mut lines, n - PIECE);
            }
        })?;
        let left = piece.len();
        check(&mut piece, &mut lines, n - left);
        drop((piece, lines));
        if let Err(e) = gtubes_tubes::check_point_count(n as u64) {
            return Err(if swc {
                let kind = ErrorKind::TooLarge(e.to_string());
                FormatError::new(name, Location::None, kind)
            } else {
                tube_err(e, None)
            });
        }
        if n == 0 {
            return Err(self.empty(
                "no control points: the file holds no sample, so there is nothing to draw",
            ));
        }

        // 2 (SWC): the ids' index, from the file read again.
        let index = if swc {
            let mut each = |f: &mut dyn FnMut(usize, i64)| {
                let mut i = 0usize;
                let _ = self.text_pass(true, (1, passes), progress, &mut |s| {
                    f(i, s.id);
                    i += 1;
                });
            };
            match IdIndex::collect(n, ids, &mut each) {
                Ok(index) => Some(index),
                Err((first, second)) => {
                    let (mut i, mut at) = (0usize, [(0usize, 0i64); 2]);
                    let _ = self.text_pass(true, (0, 1), &|_, _| {}, &mut |s| {
                        if i == first {
                            at[0] = (s.line, s.id);
                        }
                        if i == second {
                            at[1] = (s.line, s.id);
                        }
                        i += 1;
                    });
                    let kind = ErrorKind::DuplicateId {
                        id: at[1].1,
                        first_line: at[0].0,
                    };
                    return Err(FormatError::new(name, Location::Line(at[1].0), kind));
                }
            }
        } else {
            None
        };
        if let Some(e) = bad {
            return Err(e);
        }

        // The predecessor of sample `i`: its parent id resolved (a missing one a root), or
        // the `.txt` index checked.
        let parent_of = |i: usize, s: &Sample, missing: &mut Option<&mut usize>| {
            if s.parent < 0 {
                return Ok(NO_PARENT);
            }
            match &index {
                Some(index) => Ok(index.get(s.parent).unwrap_or_else(|| {
                    if let Some(m) = missing {
                        **m += 1;
                    }
                    NO_PARENT
                })),
                None if (s.parent as u64) < n as u64 => Ok(s.parent as u32),
                None => {
                    let e = gtubes_tubes::TubeError::ParentOutOfRange {
                        point: i,
                        parent: s.parent,
                        points: n,
                    };
                    Err(tube_err(e, Some(s.line)))
                }
            }
        };

        // 3: predecessors and roots; the missing parents' warnings.
        let mut warnings = Vec::new();
        let (mut roots, mut missing, mut i) = (0usize, 0usize, 0usize);
        let mut failed = None;
        let pass = if swc { 2 } else { 1 };
        self.text_pass(swc, (pass, passes), progress, &mut |s| {
            if failed.is_some() {
                return;
            }
            let before = missing;
            match parent_of(i, &s, &mut Some(&mut missing)) {
                Ok(p) => {
                    roots += usize::from(p == NO_PARENT);
                    if missing > before && missing <= swc::MAX_WARNINGS {
                        warnings.push(swc::missing_parent(name, s.line, s.parent, s.id));
                    }
                }
                Err(e) => failed = Some(e),
            }
            i += 1;
        })?;
        if let Some(e) = failed {
            return Err(e);
        }
        if swc {
            swc::finish_warnings(name, missing, false, &mut warnings);
        }

        // 4: write.
        let mut w = Writer::create(out, n, roots, rule, swc)?;
        let mut spheres = Vec::with_capacity(PIECE);
        let mut parent = Vec::with_capacity(PIECE);
        let mut types = Vec::with_capacity(if swc { PIECE } else { 0 });
        let mut root_ids = Vec::new();
        let mut counts = std::collections::BTreeMap::new();
        let (mut first, mut i) = (0usize, 0usize);
        let mut failed = None;
        self.text_pass(swc, (passes - 1, passes), progress, &mut |s| {
            if failed.is_some() {
                return;
            }
            let p = parent_of(i, &s, &mut None).unwrap_or(NO_PARENT);
            let mut sphere = s.sphere;
            rule.apply(&mut sphere);
            spheres.push(sphere);
            parent.push(p);
            if p == NO_PARENT {
                root_ids.push(i as u32);
            }
            if swc {
                types.push(s.ty);
                *counts.entry(s.ty).or_insert(0usize) += 1;
            }
            i += 1;
            if spheres.len() == PIECE || i == n {
                let r = w.push_typed(self, first, &spheres, &parent, &types, &root_ids);
                failed = r.err();
                first += spheres.len();
                spheres.clear();
                parent.clear();
                types.clear();
                root_ids.clear();
            }
        })?;
        if let Some(e) = failed {
            return Err(e);
        }
        let file = w.w.finish_file()?;
        let streamed = Streamed {
            points: n,
            lines: roots,
            warnings,
            header: None,
            default_radius: None,
            radius_from: None,
            attributes: Vec::new(),
            types: counts.into_iter().collect(),
        };
        Ok((streamed, file))
    }

    /// A `.tck`, `.trk`, TRX or VTK file: streamlines, points without radii (module docs).
    fn convert_lines(
        &self,
        out: &Path,
        rule: &PointRule,
        progress: &dyn Fn(u64, u64),
    ) -> Result<(Streamed, File), FormatError> {
        let bytes: &[u8] = &self.map;
        let mut src = match &self.kind {
            Kind::Tck => Lines::Tck(TckData::read(&self.name, bytes)?),
            Kind::Trk => Lines::Trk(TrkData::read(&self.name, bytes)?),
            Kind::Trx => {
                let (t, mut zip) = TrxData::open(&self.name, bytes)?;
                let raw = zip.by_index_raw(t.pi).map_err(|e| self.zip_err(e))?;
                let start = raw.data_start().unwrap_or(raw.header_start()) as usize;
                let span = (start, raw.compressed_size() as usize);
                drop(raw);
                Lines::Trx {
                    t,
                    span,
                    starts: Vec::new(),
                    radius: None,
                }
            }
            Kind::Vtk(v) => {
                let radius = v.radius.map(|k| Columns {
                    name: v.arrays[k].name.clone(),
                    start: 0,
                    len: 1,
                });
                Lines::Vtk {
                    v: v.clone(),
                    radius,
                }
            }
            Kind::Tubes { .. } | Kind::Text { .. } => unreachable!("points, not lines"),
        };
        let offset = src.offset();
        let data_len = (bytes.len() - offset) as u64;
        let sample = rule.radius.is_none();
        let passes = if sample { 3 } else { 2 };
        let total = passes * data_len;
        // Drops the pages read so far in a pass and reports them.
        let done = |pass: u64, from: &mut usize, at: usize| {
            self.release(*from, at);
            *from = at;
            progress(pass * data_len + (at - offset) as u64, total);
        };

        let release = |a: usize, b: usize| self.release(a, b);
        // A VTK file: the loader's checks of its lines and arrays, and the arrays' ranges.
        let vtk_ranges = match &mut src {
            Lines::Vtk { v, .. } => Some(v.check(&self.name, bytes, &release)?),
            _ => None,
        };

        // 1: count, as `lines::Lines` counts (a line with no point is no line), and describe
        // the attributes (a property's range over the lines with points, as the loader keeps).
        let mut from = offset;
        let (points, lines, bad, attributes, warnings, header) = if let Lines::Trx {
            t,
            starts,
            span,
            radius,
        } = &mut src
        {
            let (bad, attributes) =
                self.count_trx(t, starts, *span, radius, &mut |at| done(0, &mut from, at))?;
            let h = Some(Header::Trx(t.header.clone()));
            (t.nv, starts.len(), bad, attributes, t.warnings.clone(), h)
        } else {
            let (mut points, mut lines, mut in_line) = (0usize, 0usize, 0usize);
            let mut bad: Option<usize> = None;
            let attrs = src.attributes();
            let mut ranges: Vec<Option<(f32, f32)>> = vec![None; attrs.len()];
            let n_point_attrs = src.point_columns().len();
            let end = src.walk(
                &self.name,
                bytes,
                &mut |ev| match ev {
                    Event::Point(c, rec) => {
                        if bad.is_none() && !c.is_finite() {
                            bad = Some(points);
                        }
                        for (k, col) in src.point_columns().iter().enumerate() {
                            for j in 0..col.len {
                                widen(&mut ranges[k], src.value(rec, 3 + col.start + j));
                            }
                        }
                        points += 1;
                        in_line += 1;
                    }
                    Event::End(rec) => {
                        if in_line > 0 {
                            lines += 1;
                            for (k, col) in src.line_columns().iter().enumerate() {
                                for j in 0..col.len {
                                    let v = src.value(rec, col.start + j);
                                    widen(&mut ranges[n_point_attrs + k], v);
                                }
                            }
                        }
                        in_line = 0;
                    }
                },
                &mut |at| done(0, &mut from, at),
                &release,
            )?;
            let open = in_line > 0;
            lines += usize::from(open);
            let (warnings, header) = src.finish(&self.name, bytes, end, open, lines)?;
            let (attrs, ranges) = match (&src, vtk_ranges) {
                (Lines::Vtk { v, .. }, Some(r)) => {
                    let a = v.arrays.iter();
                    (
                        a.map(|a| (a.name.clone(), a.per, a.components)).collect(),
                        r,
                    )
                }
                _ => (attrs, ranges),
            };
            let attributes = attrs
                .into_iter()
                .zip(ranges)
                .map(|((name, per, components), range)| AttributeSummary {
                    name,
                    per,
                    components,
                    range,
                })
                .collect();
            (points, lines, bad, attributes, warnings, header)
        };
        gtubes_tubes::check_point_count(points as u64).map_err(|e| {
            FormatError::new(
                &self.name,
                Location::None,
                ErrorKind::TooLarge(e.to_string()),
            )
        })?;
        if points == 0 {
            let msg =
                "0 streamlines: the file holds no line with a point, so there is nothing to draw";
            return Err(self.empty(msg));
        }
        if let Some(point) = bad {
            let what = "position";
            return Err(self.tube_err(gtubes_tubes::TubeError::NonFinite { point, what }));
        }

        // The column of the radii, when the file has one (a TRX's is known after pass 1).
        let radius_col = src.radius_column().map(|c| c.start);

        // 2: the default radius's sample of steps (`lines::default_radius`).
        let radius = if sample {
            let stride = sample_stride(points);
            let (mut i, mut start, mut prev) = (0usize, true, Vec3::ZERO);
            let mut steps = Vec::new();
            let mut from = offset;
            src.walk(
                &self.name,
                bytes,
                &mut |ev| match ev {
                    Event::Point(c, _) => {
                        if i >= 1 && (i - 1).is_multiple_of(stride) && !start {
                            let d = c.distance(prev);
                            if d.is_finite() && d > 0.0 {
                                steps.push(d);
                            }
                        }
                        (i, start, prev) = (i + 1, false, c);
                    }
                    Event::End(_) => start = true,
                },
                &mut |at| done(1, &mut from, at),
                &release,
            )?;
            median_radius(steps)
        } else {
            0.0
        };
        // The radius of a point: the rule's, else a radius column's value where it is one,
        // else the default; then the rule's scale.
        let radius_of = |rec: &[u8]| -> f32 {
            let r = match (rule.radius, radius_col) {
                (Some(r), _) => r,
                (None, Some(k)) => {
                    let v = src.value(rec, 3 + k);
                    if v.is_finite() && v >= 0.0 {
                        v
                    } else {
                        radius
                    }
                }
                (None, None) => radius,
            };
            if rule.radius_scale != 1.0 {
                r * rule.radius_scale
            } else {
                r
            }
        };

        // 3: write.
        let mut w = Writer::create(out, points, lines, rule, false)?;
        let mut spheres = Vec::with_capacity(PIECE.min(points));
        let mut parent = Vec::with_capacity(PIECE.min(points));
        let mut roots = Vec::new();
        let (mut first, mut start) = (0usize, true);
        let mut failed: Option<FormatError> = None;
        let mut flush = |spheres: &mut Vec<Sphere>,
                         parent: &mut Vec<u32>,
                         roots: &mut Vec<u32>,
                         first: &mut usize|
         -> Result<(), FormatError> {
            w.push(self, *first, spheres, parent, roots)?;
            *first += spheres.len();
            spheres.clear();
            parent.clear();
            roots.clear();
            Ok(())
        };
        let mut from = offset;
        src.walk(
            &self.name,
            bytes,
            &mut |ev| match ev {
                _ if failed.is_some() => {}
                Event::Point(c, rec) => {
                    let i = first + spheres.len();
                    spheres.push(Sphere::new(c, radius_of(rec)));
                    if start {
                        parent.push(NO_PARENT);
                        roots.push(i as u32);
                    } else {
                        parent.push(i as u32 - 1);
                    }
                    start = false;
                    if spheres.len() == PIECE {
                        let r = flush(&mut spheres, &mut parent, &mut roots, &mut first);
                        failed = r.err();
                    }
                }
                Event::End(_) => start = true,
            },
            &mut |at| done(passes - 1, &mut from, at),
            &release,
        )?;
        if let Some(e) = failed {
            return Err(e);
        }
        if !spheres.is_empty() {
            flush(&mut spheres, &mut parent, &mut roots, &mut first)?;
        }
        let file = w.w.finish_file()?;
        let radius_from = match (rule.radius, radius_col) {
            (None, Some(_)) => src.radius_column().map(|c| c.name.clone()),
            _ => None,
        };
        let streamed = Streamed {
            points,
            lines,
            warnings,
            header,
            default_radius: (sample && radius_from.is_none()).then_some(radius),
            radius_from,
            attributes,
            types: Vec::new(),
        };
        Ok((streamed, file))
    }
}

/// One step of a streamline walk: a point (its position in RAS+ mm and its record, whose
/// values after the position are its scalars) or the end of a line (its property record;
/// a `.tck`'s NaN triple, which may end a line of no point).
enum Event<'r> {
    Point(Vec3, &'r [u8]),
    End(&'r [u8]),
}

/// A streamline file's header, read.
enum Lines {
    Tck(TckData),
    Trk(TrkData),
    /// The positions member's compressed bytes in the file (start, length), and the first
    /// vertex of each streamline with points (filled by the first pass).
    Trx {
        t: TrxData,
        span: (usize, usize),
        starts: Vec<u32>,
        /// The per-vertex array taken as the radii and its values (filled by the first pass).
        radius: Option<(Columns, Vec<f32>)>,
    },
    /// A legacy VTK file, and its radius array as a column of the walk's records.
    Vtk {
        v: VtkData,
        radius: Option<Columns>,
    },
}

/// What a walk ended with: a `.tck`'s end-of-file marker, or what a `.trk` walk read.
enum Ended {
    Tck(Option<usize>),
    Trk(TrkWalked),
    Trx,
    Vtk,
}

impl Lines {
    fn offset(&self) -> usize {
        match self {
            Lines::Tck(t) => t.offset,
            Lines::Trk(_) => TRK_HEADER,
            Lines::Trx { span, .. } => span.0,
            Lines::Vtk { v, .. } => v.start,
        }
    }

    fn point_columns(&self) -> &[Columns] {
        match self {
            Lines::Trk(t) => &t.scalars,
            _ => &[],
        }
    }

    fn line_columns(&self) -> &[Columns] {
        match self {
            Lines::Trk(t) => &t.props,
            _ => &[],
        }
    }

    /// The attributes as the loader names them (scalars, then properties).
    fn attributes(&self) -> Vec<(String, Per, usize)> {
        let p = self.point_columns().iter().map(|c| (c, Per::Point));
        let l = self.line_columns().iter().map(|c| (c, Per::Line));
        p.chain(l)
            .map(|(c, per)| (c.name.clone(), per, c.len))
            .collect()
    }

    /// The first scalar column `style::radius_attribute` takes as the radius.
    fn radius_column(&self) -> Option<&Columns> {
        match self {
            Lines::Vtk { radius, .. } => return radius.as_ref(),
            Lines::Trx { radius, .. } => return radius.as_ref().map(|r| &r.0),
            _ => {}
        }
        self.point_columns()
            .iter()
            .find(|c| names_a_radius(&c.name, c.len))
    }

    #[inline]
    fn value(&self, rec: &[u8], k: usize) -> f32 {
        match self {
            Lines::Trk(t) => t.value(rec, k),
            Lines::Vtk { .. } | Lines::Trx { .. } => {
                f32::from_le_bytes([rec[0], rec[1], rec[2], rec[3]])
            }
            _ => 0.0,
        }
    }

    fn walk(
        &self,
        name: &str,
        bytes: &[u8],
        on: &mut dyn FnMut(Event),
        done: &mut dyn FnMut(usize),
        release: &dyn Fn(usize, usize),
    ) -> Result<Ended, FormatError> {
        match self {
            Lines::Vtk { v, .. } => {
                v.walk(
                    name,
                    bytes,
                    |p| match p {
                        Some(p) => {
                            let c = Vec3::new(p.at[0], p.at[1], p.at[2]);
                            on(Event::Point(c, &p.radius.to_le_bytes()))
                        }
                        None => on(Event::End(&[])),
                    },
                    done,
                    release,
                );
                Ok(Ended::Vtk)
            }
            Lines::Tck(t) => Ok(Ended::Tck(t.walk(
                bytes,
                |tr| match tr {
                    Triple::Point(x, y, z) => on(Event::Point(Vec3::new(x, y, z), &[])),
                    Triple::Break => on(Event::End(&[])),
                },
                done,
            ))),
            Lines::Trk(t) => {
                let per = t.per_point();
                t.walk(
                    name,
                    bytes,
                    |pts, prop| {
                        for p in pts.chunks_exact(per) {
                            on(Event::Point(t.point(p).center, p));
                        }
                        on(Event::End(prop));
                    },
                    done,
                )
                .map(Ended::Trk)
            }
            Lines::Trx {
                t,
                span,
                starts,
                radius,
            } => {
                let radii = radius.as_ref().map(|r| &r.1[..]);
                let mut zip = trx_zip(name, bytes)?;
                let (mut i, mut next) = (0usize, 0usize);
                let mut xyz = Vec::new();
                let mut read = 0usize;
                let size = t.positions_bytes().unwrap_or(0).max(1) as usize;
                read_member_in(
                    &mut zip,
                    t.pi,
                    Some(t.positions_bytes()),
                    name,
                    PIECE * 3 * t.pt.size(),
                    &mut |b, _| {
                        xyz.clear();
                        t.pt.extend_f32(Endian::Little, b, &mut xyz);
                        for p in xyz.chunks_exact(3) {
                            if starts.get(next) == Some(&(i as u32)) {
                                on(Event::End(&[]));
                                next += 1;
                            }
                            let r = radii.and_then(|r| r.get(i)).map(|r| r.to_le_bytes());
                            on(Event::Point(
                                Vec3::new(p[0], p[1], p[2]),
                                r.as_ref().map_or(&[], |r| &r[..]),
                            ));
                            i += 1;
                        }
                        read += b.len();
                        done(span.0 + (read as u128 * span.1 as u128 / size as u128) as usize);
                        Ok(())
                    },
                )?;
                Ok(Ended::Trx)
            }
        }
    }

    /// The loader's warnings about the data's end and the header, after the first walk
    /// (`open`: a last line without its end; `lines`: lines with points).
    fn finish(
        &mut self,
        name: &str,
        bytes: &[u8],
        end: Ended,
        open: bool,
        lines: usize,
    ) -> Result<(Vec<String>, Option<Header>), FormatError> {
        match (self, end) {
            (Lines::Tck(t), Ended::Tck(end)) => {
                t.finish(name, bytes, end, open, lines)?;
                Ok((t.warnings.clone(), Some(Header::Tck(t.header.clone()))))
            }
            (Lines::Trk(t), Ended::Trk(w)) => {
                t.finish(name, bytes, w);
                Ok((t.warnings.clone(), Some(Header::Trk(t.header.clone()))))
            }
            (Lines::Vtk { v, .. }, Ended::Vtk) => Ok((v.warnings.clone(), None)),
            _ => unreachable!("a walk ends as its file; a TRX is counted by `count_trx`"),
        }
    }
}

/// What a pass over a `.tubes` does with each piece: its first point, spheres, predecessors.
type PieceFn<'a> = dyn FnMut(usize, &[Sphere], &[u32]) -> Result<(), FormatError> + 'a;

/// The `.gtubes` a conversion writes: points without types or attributes, with the rule's
/// colour when it sets one.
struct Writer {
    w: NativeStream,
    color: Option<[f32; 3]>,
    colors: Vec<[f32; 3]>,
}

impl Writer {
    fn create(
        out: &Path,
        points: usize,
        lines: usize,
        rule: &PointRule,
        point_type: bool,
    ) -> Result<Writer, FormatError> {
        let layout = StreamLayout {
            points: points as u64,
            lines: lines as u64,
            colors: rule.color.is_some(),
            point_type,
            ..StreamLayout::default()
        };
        Ok(Writer {
            w: NativeStream::create_unnamed(out, layout)?,
            color: rule.color,
            colors: Vec::new(),
        })
    }

    /// Checks the next points (the first is point `first`; the rule applied), as the loader
    /// checks them, and writes them.
    fn push(
        &mut self,
        input: &StreamedInput,
        first: usize,
        spheres: &[Sphere],
        parent: &[u32],
        roots: &[u32],
    ) -> Result<(), FormatError> {
        self.push_typed(input, first, spheres, parent, &[], roots)
    }

    /// [`Writer::push`] with the points' types (SWC), when the file has them.
    fn push_typed(
        &mut self,
        input: &StreamedInput,
        first: usize,
        spheres: &[Sphere],
        parent: &[u32],
        point_type: &[i32],
        roots: &[u32],
    ) -> Result<(), FormatError> {
        gtubes_tubes::check_spheres(spheres, first).map_err(|e| input.tube_err(e))?;
        if let Some(c) = self.color {
            self.colors.clear();
            self.colors.resize(spheres.len(), c);
        }
        self.w.push(&StreamPiece {
            spheres,
            parent,
            colors: &self.colors,
            point_type,
            roots,
            attributes: &[],
        })
    }
}
