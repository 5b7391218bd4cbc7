//! Legacy VTK polydata (`# vtk DataFile Version x.y`, the "simple legacy format" of the VTK
//! file-format document), as VTK's `vtkPolyDataReader` reads it, for streamline files.
//!
//! Layout: a version line, a title line, `ASCII` or `BINARY`, `DATASET POLYDATA`, then
//! sections, each a keyword line followed by its data: whitespace-separated numbers (ASCII) or
//! raw big-endian values starting right after the keyword line's newline (BINARY).
//!
//! - `POINTS n type`: `n` xyz triples (any numeric type; stored as `f32`).
//! - `LINES` in both layouts: legacy `LINES n size` with `size` integers, each cell a count
//!   then that many point indices; and 5.x `LINES n+1 m` followed by `OFFSETS type` (n+1
//!   values) and `CONNECTIVITY type` (m values), as VTK >= 9 and ParaView >= 5.9 write. The
//!   layout is told by whether an `OFFSETS` line follows.
//! - `VERTICES`, `POLYGONS`, `TRIANGLE_STRIPS`: read (to stay in step) and skipped with a
//!   warning; their cells still count for `CELL_DATA`, which lists vertices, lines, polygons,
//!   strips in that order.
//! - `POINT_DATA n` / `CELL_DATA n` with `SCALARS name type [k]` (+ optional `LOOKUP_TABLE`),
//!   `COLOR_SCALARS`, `VECTORS`, `NORMALS`, `TENSORS`, `TEXTURE_COORDINATES`, `GLOBAL_IDS`,
//!   `PEDIGREE_IDS` and `FIELD name n` arrays (`name k tuples type`): attributes (per point,
//!   or per line for `CELL_DATA`). `LOOKUP_TABLE` tables and `METADATA` blocks are skipped.
//!   Names have VTK's `%XX` escapes decoded.
//!
//! Quirks of real files: the title line may be missing (MRtrix writes `empty.vtk` without
//! one; VTK's own reader refuses it, this one does not); keyword lines have any spacing
//! (`POINTS 3408       float`); the data need not end with a newline.
//!
//! Each line becomes a chain of points in its connectivity order. When the connectivity is
//! `0, 1, ..., n-1` (every file seen so far) the points are used as they are; otherwise they
//! are gathered, and points that no line uses are dropped with a warning.
//!
//! Memory: before any array is allocated its count is checked against the bytes left (one byte
//! and a separator per ASCII number, the value size per binary one), so `POINTS 10000000000`
//! in a small file is an error, not an allocation. [`VtkData`] reads a file for a conversion in
//! pieces (`streamed.rs`): the same walk over the sections checks every array without keeping
//! it, then the lines are walked with the points read in place.
//!
//! Speed: ASCII numbers go through the SWC parser's byte-level number parser (`number.rs`);
//! binary arrays are converted in bulk (`bytes.rs`).

use crate::bytes::{Endian, Scalar};
use crate::lines::{keep_rows, point, Lines};
use crate::number::{parse_f32, parse_i64};
use crate::{Attribute, ErrorKind, FormatError, Loaded, Location, Per};

/// Cell arrays as offsets into a connectivity list: cell `k` is `conn[off[k]..off[k + 1]]`.
/// A skimming reader ([`VtkData`]) keeps `off` but not `conn`, whose data begin at `conn_at`:
/// `size` values of `conn_ty` (5.x), or the legacy layout's interleaved counts and indices.
#[derive(Clone)]
pub(crate) struct Cells {
    pub(crate) off: Vec<i64>,
    pub(crate) conn: Vec<i64>,
    pub(crate) conn_at: usize,
    pub(crate) conn_ty: Scalar,
    pub(crate) interleaved: bool,
}

impl Cells {
    pub(crate) fn count(&self) -> usize {
        self.off.len().saturating_sub(1)
    }

    /// No cells (a file without `LINES`).
    fn none() -> Cells {
        Cells {
            off: vec![0],
            conn: Vec::new(),
            conn_at: 0,
            conn_ty: Scalar::I64,
            interleaved: false,
        }
    }

    /// The connectivity's entries.
    fn size(&self) -> usize {
        self.off.last().map_or(0, |&l| l as usize)
    }
}

#[derive(Clone, Copy)]
pub(crate) struct Reader<'a> {
    pub(crate) b: &'a [u8],
    pub(crate) pos: usize,
    pub(crate) name: &'a str,
    pub(crate) binary: bool,
    /// Checks data arrays without keeping them ([`VtkData`]; cell offsets are kept), and
    /// hands the ranges of bytes it is done with to this, to drop their pages.
    skim: Option<&'a dyn Fn(usize, usize)>,
}

/// Where an array's data begin, how many values it has and of what type; each value is
/// divided by `div` (255 for binary `COLOR_SCALARS`, as the loader scales them).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Span {
    pub(crate) at: usize,
    pub(crate) count: usize,
    pub(crate) ty: Scalar,
    pub(crate) div: f32,
}

/// Which data section attribute keywords belong to.
#[derive(Clone, Copy, PartialEq)]
enum Section {
    None,
    Point(usize),
    Cell(usize),
}

/// What the header and section walk of a polydata file found, before lines become tubes
/// ([`parse_vtk`]) or polygons become triangles (`mesh::vtk`).
pub(crate) struct PolyData<'a> {
    r: Reader<'a>,
    pub(crate) xyz: Vec<f32>,
    /// The `POINTS` array's data (`3 n` values).
    points: Option<Span>,
    have_points: bool,
    lines: Option<Cells>,
    /// The `POLYGONS` cells (the mesh reader's triangles, fanned).
    pub(crate) polygons: Option<Cells>,
    cells_before_lines: usize,
    other_cells: usize,
    /// Cell sections read and not used as lines: (keyword, cell count).
    pub(crate) skipped: Vec<(String, usize)>,
    /// Each with the line of its keyword and its data.
    attributes: Vec<(Attribute, usize, Span)>,
    pub(crate) warnings: Vec<String>,
}

/// Parses a legacy VTK polydata file held in memory. `name` is used only in errors and
/// warnings.
pub fn parse_vtk(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    let PolyData {
        r,
        xyz,
        have_points,
        lines,
        cells_before_lines,
        other_cells,
        skipped,
        attributes,
        mut warnings,
        ..
    } = polydata(name, bytes)?;
    for (kind, n) in skipped {
        warnings.push(format!(
            "{name}: {n} {kind} cells are not lines and are skipped"
        ));
    }
    lines_to_tubes(
        name,
        bytes,
        r,
        xyz,
        have_points,
        lines,
        cells_before_lines,
        other_cells,
        attributes,
        warnings,
    )
}

/// The header and the sections of a polydata file (the one tokenizer of both readers).
pub(crate) fn polydata<'a>(name: &'a str, bytes: &'a [u8]) -> Result<PolyData<'a>, FormatError> {
    polydata_in(name, bytes, None)
}

/// [`polydata`], keeping the arrays, or with `skim` checking them as it would read them and
/// keeping only where they lie (and the cell offsets), handing what it read to `skim`.
fn polydata_in<'a>(
    name: &'a str,
    bytes: &'a [u8],
    skim: Option<&'a dyn Fn(usize, usize)>,
) -> Result<PolyData<'a>, FormatError> {
    let (mut r, warnings, dat, d) = Reader::open(name, bytes)?;
    r.skim = skim;
    if !(kw(&d, 0, b"DATASET") && kw(&d, 1, b"POLYDATA")) {
        let shown = d
            .iter()
            .map(|t| String::from_utf8_lossy(t))
            .collect::<Vec<_>>()
            .join(" ");
        let hint = if kw(&d, 1, b"STRUCTURED_POINTS") {
            " (this is a volume: give it as --volume or --sample)"
        } else {
            ""
        };
        let msg = format!(
            "expected `DATASET POLYDATA`, found `{shown}`: only polydata is read as lines{hint}"
        );
        return Err(r.syntax(dat, msg));
    }

    let mut xyz: Vec<f32> = Vec::new();
    let mut points = None;
    let mut have_points = false;
    let mut lines: Option<Cells> = None;
    let mut cells_before_lines = 0usize; // vertex cells, which CELL_DATA lists first
    let mut other_cells = 0usize;
    let mut section = Section::None;
    let mut attributes: Vec<(Attribute, usize, Span)> = Vec::new();
    let mut polygons: Option<Cells> = None;
    let mut skipped: Vec<(String, usize)> = Vec::new();
    while let Some((at, t)) = r.keyword_line() {
        let key = t[0].to_ascii_uppercase();
        match key.as_slice() {
            b"POINTS" => {
                let n = r.count(&t, 1, at)?;
                let ty = r.scalar(&t, 2, at)?;
                let cnt = n
                    .checked_mul(3)
                    .ok_or_else(|| r.syntax(at, "too many points".into()))?;
                points = Some(r.span(cnt, ty));
                xyz = r.values(cnt, ty)?;
                have_points = true;
            }
            b"VERTICES" | b"LINES" | b"POLYGONS" | b"TRIANGLE_STRIPS" => {
                let cells = r.cells(&t, at)?;
                let kind = String::from_utf8_lossy(&key).into_owned();
                if key.as_slice() == b"LINES" {
                    if lines.is_some() {
                        return Err(r.syntax(at, "a second LINES section".into()));
                    }
                    lines = Some(cells);
                } else {
                    if cells.count() > 0 {
                        skipped.push((kind, cells.count()));
                    }
                    if key.as_slice() == b"VERTICES" {
                        cells_before_lines += cells.count();
                    } else {
                        other_cells += cells.count();
                    }
                    if key.as_slice() == b"POLYGONS" {
                        if polygons.is_some() {
                            return Err(r.syntax(at, "a second POLYGONS section".into()));
                        }
                        polygons = Some(cells);
                    }
                }
            }
            b"POINT_DATA" => section = Section::Point(r.count(&t, 1, at)?),
            b"CELL_DATA" => section = Section::Cell(r.count(&t, 1, at)?),
            b"FIELD" => {
                let n = r.count(&t, 2, at)?;
                for _ in 0..n {
                    let Some((aat, a)) = r.keyword_line() else {
                        return Err(r.syntax(r.b.len(), "the FIELD ends early".into()));
                    };
                    if kw(&a, 0, b"METADATA") {
                        r.skip_metadata();
                        continue;
                    }
                    let k = r.count(&a, 1, aat)?;
                    let tuples = r.count(&a, 2, aat)?;
                    let ty = r.scalar(&a, 3, aat)?;
                    let cnt = k
                        .checked_mul(tuples)
                        .ok_or_else(|| r.syntax(aat, "array too large".into()))?;
                    let span = r.span(cnt, ty);
                    let values = r.values(cnt, ty)?;
                    if section != Section::None && k > 0 {
                        let per = if matches!(section, Section::Point(_)) {
                            Per::Point
                        } else {
                            Per::Line
                        };
                        attributes.push((
                            Attribute {
                                name: unescape(a[0]),
                                per,
                                components: k,
                                values,
                            },
                            aat,
                            span,
                        ));
                    }
                }
            }
            b"SCALARS"
            | b"VECTORS"
            | b"NORMALS"
            | b"TENSORS"
            | b"TENSORS6"
            | b"TEXTURE_COORDINATES"
            | b"GLOBAL_IDS"
            | b"PEDIGREE_IDS"
            | b"COLOR_SCALARS" => {
                let (rows, per) = match section {
                    Section::Point(n) => (n, Per::Point),
                    Section::Cell(n) => (n, Per::Line),
                    Section::None => {
                        return Err(
                            r.syntax(at, "attribute data before POINT_DATA or CELL_DATA".into())
                        )
                    }
                };
                let aname = t.get(1).map(|n| unescape(n)).unwrap_or_default();
                let (k, ty) = match key.as_slice() {
                    b"SCALARS" => {
                        let ty = r.scalar(&t, 2, at)?;
                        let k = if t.len() > 3 { r.count(&t, 3, at)? } else { 1 };
                        let save = r.pos;
                        match r.keyword_line() {
                            Some((_, l)) if kw(&l, 0, b"LOOKUP_TABLE") => {}
                            _ => r.pos = save,
                        }
                        (k, ty)
                    }
                    b"VECTORS" | b"NORMALS" => (3, r.scalar(&t, 2, at)?),
                    b"TENSORS" => (9, r.scalar(&t, 2, at)?),
                    b"TENSORS6" => (6, r.scalar(&t, 2, at)?),
                    b"TEXTURE_COORDINATES" => (r.count(&t, 2, at)?, r.scalar(&t, 3, at)?),
                    b"COLOR_SCALARS" => (
                        r.count(&t, 2, at)?,
                        if r.binary { Scalar::U8 } else { Scalar::F32 },
                    ),
                    _ => (1, r.scalar(&t, 2, at)?),
                };
                let cnt = rows
                    .checked_mul(k)
                    .ok_or_else(|| r.syntax(at, "array too large".into()))?;
                let mut span = r.span(cnt, ty);
                let mut values = r.values(cnt, ty)?;
                if key.as_slice() == b"COLOR_SCALARS" && r.binary {
                    values.iter_mut().for_each(|v| *v /= 255.0);
                    span.div = 255.0;
                }
                if k > 0 {
                    attributes.push((
                        Attribute {
                            name: aname,
                            per,
                            components: k,
                            values,
                        },
                        at,
                        span,
                    ));
                }
            }
            b"LOOKUP_TABLE" => {
                let n = r.count(&t, 2, at)?;
                let cnt = n
                    .checked_mul(4)
                    .ok_or_else(|| r.syntax(at, "table too large".into()))?;
                let ty = if r.binary { Scalar::U8 } else { Scalar::F32 };
                r.values(cnt, ty)?;
            }
            b"METADATA" => r.skip_metadata(),
            _ => {
                let k = crate::error::show_token(t[0]);
                return Err(r.syntax(at, format!("unknown keyword `{k}`")));
            }
        }
    }
    Ok(PolyData {
        r,
        xyz,
        points,
        have_points,
        lines,
        polygons,
        cells_before_lines,
        other_cells,
        skipped,
        attributes,
        warnings,
    })
}

/// Lines to chains of tube points, their attributes gathered alongside.
#[allow(clippy::too_many_arguments)]
fn lines_to_tubes(
    name: &str,
    bytes: &[u8],
    r: Reader<'_>,
    xyz: Vec<f32>,
    have_points: bool,
    lines: Option<Cells>,
    cells_before_lines: usize,
    other_cells: usize,
    attributes: Vec<(Attribute, usize, Span)>,
    mut warnings: Vec<String>,
) -> Result<Loaded, FormatError> {
    if !have_points && lines.as_ref().is_some_and(|c| !c.conn.is_empty()) {
        return Err(r.syntax(bytes.len(), "LINES without POINTS".into()));
    }
    let npoints = xyz.len() / 3;
    let cells = lines.unwrap_or_else(Cells::none);
    let n_cells = cells_before_lines + cells.count() + other_cells;

    // Lines to chains.
    let m = cells.conn.len();
    if let Some((k, &i)) = cells
        .conn
        .iter()
        .enumerate()
        .find(|(_, &i)| i < 0 || i as u64 >= npoints as u64)
    {
        return Err(bad_entry(name, k, i, npoints));
    }
    let identity = m == npoints && cells.conn.iter().enumerate().all(|(k, &i)| i == k as i64);
    let mut out = Lines::default();
    let mut kept = Vec::with_capacity(cells.count());
    let index: Vec<usize>;
    let mut unused = 0;
    if identity {
        out.points = xyz
            .chunks_exact(3)
            .map(|p| point(p[0], p[1], p[2]))
            .collect();
        for w in cells.off.windows(2) {
            if w[1] > w[0] {
                out.starts.push(w[0] as u32);
            }
            kept.push(w[1] > w[0]);
        }
        index = Vec::new();
    } else {
        out.points.reserve(m);
        for w in cells.off.windows(2) {
            let first = out.points.len();
            for &i in &cells.conn[w[0] as usize..w[1] as usize] {
                let i = i as usize;
                out.points
                    .push(point(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]));
            }
            kept.push(out.close_line(first));
        }
        let mut used = vec![false; npoints];
        cells.conn.iter().for_each(|&i| used[i as usize] = true);
        unused = used.iter().filter(|u| !**u).count();
        index = cells.conn.iter().map(|&i| i as usize).collect();
    }
    line_warnings(name, unused, &kept, &mut warnings);
    for (mut a, at, _) in attributes {
        let rows = a.values.len() / a.components;
        check_rows(&r, at, &a.name, a.per, rows, npoints, n_cells)?;
        match a.per {
            Per::Point => {
                if !identity {
                    let k = a.components;
                    a.values = index
                        .iter()
                        .flat_map(|&i| a.values[k * i..k * (i + 1)].iter().copied())
                        .collect();
                }
            }
            Per::Line => {
                let k = a.components;
                let mine =
                    &a.values[k * cells_before_lines..k * (cells_before_lines + cells.count())];
                a.values = keep_rows(mine, k, &kept);
            }
        }
        out.attributes.push(a);
    }
    out.warnings = warnings;
    out.finish(name)
}

impl<'a> Reader<'a> {
    /// Reads the version, title and format lines and the `DATASET` line, which it returns
    /// split into tokens with its start, beside the warnings so far; the position is after it.
    #[allow(clippy::type_complexity)]
    pub(crate) fn open(
        name: &'a str,
        bytes: &'a [u8],
    ) -> Result<(Reader<'a>, Vec<String>, usize, Vec<&'a [u8]>), FormatError> {
        let mut r = Reader {
            b: bytes,
            pos: 0,
            name,
            binary: false,
            skim: None,
        };
        let mut warnings = Vec::new();
        // Header: version line, title (optional), format.
        let (at, version) = r.raw_line();
        let v = version.trim_ascii();
        let words: Vec<&[u8]> = v
            .split(|c| c.is_ascii_whitespace())
            .filter(|w| !w.is_empty())
            .collect();
        let is_vtk = words.len() >= 4
            && (words[0] == b"#" && words[1].eq_ignore_ascii_case(b"vtk"))
            && words[2].eq_ignore_ascii_case(b"DataFile")
            && words[3].eq_ignore_ascii_case(b"Version");
        if !is_vtk {
            return Err(r.err_at(
                at,
                ErrorKind::BadMagic {
                    format: "legacy VTK (first line `# vtk DataFile Version x.y`)",
                },
            ));
        }
        let ver = words
            .get(4)
            .and_then(|w| std::str::from_utf8(w).ok())
            .unwrap_or("");
        let major: u32 = ver
            .split('.')
            .next()
            .and_then(|m| m.parse().ok())
            .unwrap_or(0);
        if !(1..=5).contains(&major) {
            warnings.push(format!(
                "{name}:1: version `{ver}` is not one of 1.0 to 5.1; reading on"
            ));
        }
        let (_, title) = r.raw_line();
        let is_format = |l: &[u8]| {
            let t = l.trim_ascii();
            t.eq_ignore_ascii_case(b"ASCII") || t.eq_ignore_ascii_case(b"BINARY")
        };
        let (fat, format) = if is_format(title) {
            warnings.push(format!("{name}:2: the title line is missing"));
            (at, title)
        } else {
            r.raw_line()
        };
        let format = format.trim_ascii();
        if format.eq_ignore_ascii_case(b"BINARY") {
            r.binary = true;
        } else if !format.eq_ignore_ascii_case(b"ASCII") {
            let f = crate::error::show_token(format);
            return Err(r.syntax(fat, format!("expected ASCII or BINARY, found `{f}`")));
        }
        let Some((dat, d)) = r.keyword_line() else {
            return Err(r.syntax(bytes.len(), "no DATASET line".into()));
        };
        Ok((r, warnings, dat, d))
    }
}

/// The error of connectivity entry `k`, point `i`, outside `0..npoints` (both readers).
fn bad_entry(name: &str, k: usize, i: i64, npoints: usize) -> FormatError {
    let msg = format!("LINES: connectivity entry {k} is point {i}, but there are {npoints} points");
    FormatError::new(name, Location::None, ErrorKind::BadHeader(msg))
}

/// The warnings about `unused` points and the lines without points (`kept[k]` false), in the
/// loader's order (both readers).
fn line_warnings(name: &str, unused: usize, kept: &[bool], warnings: &mut Vec<String>) {
    if unused > 0 {
        warnings.push(format!(
            "{name}: {unused} points belong to no line and are dropped"
        ));
    }
    let empty = kept.iter().filter(|k| !**k).count();
    if empty > 0 {
        warnings.push(format!("{name}: {empty} lines without points are skipped"));
    }
}

/// The check of array `attr`'s tuple count, `rows`, against the `npoints` points or `n_cells`
/// cells it belongs to; its keyword line starts at `at` (both readers).
fn check_rows(
    r: &Reader<'_>,
    at: usize,
    attr: &str,
    per: Per,
    rows: usize,
    npoints: usize,
    n_cells: usize,
) -> Result<(), FormatError> {
    let (want, what) = match per {
        Per::Point => (
            npoints,
            format!("POINT_DATA has {rows} tuples for {npoints} points"),
        ),
        Per::Line => (
            n_cells,
            format!("CELL_DATA has {rows} tuples for {n_cells} cells"),
        ),
    };
    if rows != want {
        return Err(r.syntax(at, format!("{attr}: {what}")));
    }
    Ok(())
}

/// True when token `i` is keyword `k` (case-insensitive, as VTK compares keywords).
pub(crate) fn kw(t: &[&[u8]], i: usize, k: &[u8]) -> bool {
    t.get(i).is_some_and(|w| w.eq_ignore_ascii_case(k))
}

/// Decodes VTK's `%XX` escapes in array names (`mean%20fa` is `mean fa`).
pub(crate) fn unescape(n: &[u8]) -> String {
    let mut out = Vec::with_capacity(n.len());
    let mut i = 0;
    while i < n.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if n[i] == b'%' && i + 2 < n.len() {
            if let (Some(h), Some(l)) = (hex(n[i + 1]), hex(n[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(n[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The element type a VTK type name stands for.
fn scalar_type(t: &[u8]) -> Option<Scalar> {
    let t = t.to_ascii_lowercase();
    Some(match t.as_slice() {
        b"char" | b"signed_char" | b"vtktypeint8" => Scalar::I8,
        b"unsigned_char" | b"vtktypeuint8" => Scalar::U8,
        b"short" | b"vtktypeint16" => Scalar::I16,
        b"unsigned_short" | b"vtktypeuint16" => Scalar::U16,
        b"int" | b"vtkidtype" | b"vtktypeint32" => Scalar::I32,
        b"unsigned_int" | b"vtktypeuint32" => Scalar::U32,
        b"long" | b"vtktypeint64" => Scalar::I64,
        b"unsigned_long" | b"vtktypeuint64" => Scalar::U64,
        b"float" | b"vtktypefloat32" => Scalar::F32,
        b"double" | b"vtktypefloat64" => Scalar::F64,
        _ => return None,
    })
}

impl<'a> Reader<'a> {
    pub(crate) fn line_of(&self, at: usize) -> usize {
        1 + memchr::memchr_iter(b'\n', &self.b[..at.min(self.b.len())]).count()
    }

    /// An error at byte `at`: its line in an ASCII file, its offset in a binary one (where
    /// raw data can hold newline bytes, so line numbers would mislead).
    pub(crate) fn err_at(&self, at: usize, kind: ErrorKind) -> FormatError {
        let loc = if self.binary {
            Location::Offset(at as u64)
        } else {
            Location::Line(self.line_of(at))
        };
        FormatError::new(self.name, loc, kind)
    }

    pub(crate) fn syntax(&self, at: usize, msg: String) -> FormatError {
        self.err_at(at, ErrorKind::Syntax(msg))
    }

    /// The next line as it is (without `\n`), and its start.
    fn raw_line(&mut self) -> (usize, &'a [u8]) {
        let start = self.pos.min(self.b.len());
        let rest = &self.b[start..];
        let end = memchr::memchr(b'\n', rest).unwrap_or(rest.len());
        self.pos = start + (end + 1).min(rest.len());
        (start, &rest[..end])
    }

    /// The next non-blank line split into tokens, and its start; the position moves past its
    /// newline, where binary data begin.
    pub(crate) fn keyword_line(&mut self) -> Option<(usize, Vec<&'a [u8]>)> {
        while self.pos < self.b.len() && self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if self.pos >= self.b.len() {
            return None;
        }
        let (at, line) = self.raw_line();
        let toks = line
            .split(|c| c.is_ascii_whitespace())
            .filter(|w| !w.is_empty())
            .collect();
        Some((at, toks))
    }

    /// Skips a `METADATA` block: lines up to a blank line.
    fn skip_metadata(&mut self) {
        loop {
            let (_, l) = self.raw_line();
            if l.trim_ascii().is_empty() || self.pos >= self.b.len() {
                break;
            }
        }
    }

    pub(crate) fn count(&self, t: &[&[u8]], i: usize, at: usize) -> Result<usize, FormatError> {
        let what = String::from_utf8_lossy(t[0]);
        let tok = t
            .get(i)
            .ok_or_else(|| self.syntax(at, format!("{what}: a count is missing")))?;
        parse_i64(tok)
            .and_then(|v| usize::try_from(v).ok())
            .ok_or_else(|| {
                let s = crate::error::show_token(tok);
                self.syntax(at, format!("{what}: expected a count, found `{s}`"))
            })
    }

    fn scalar(&self, t: &[&[u8]], i: usize, at: usize) -> Result<Scalar, FormatError> {
        let what = String::from_utf8_lossy(t[0]);
        let tok = t
            .get(i)
            .ok_or_else(|| self.syntax(at, format!("{what}: the data type is missing")))?;
        scalar_type(tok).ok_or_else(|| {
            let s = crate::error::show_token(tok);
            self.syntax(at, format!("{what}: unsupported data type `{s}`"))
        })
    }

    /// Checks that `count` values of `size` bytes (binary) or at least 2 bytes (ASCII) fit in
    /// what is left of the file, before anything is allocated for them.
    pub(crate) fn room(&self, count: usize, size: usize) -> Result<(), FormatError> {
        let left = (self.b.len() - self.pos.min(self.b.len())) as u64;
        let need = if self.binary {
            (count as u64).saturating_mul(size as u64)
        } else {
            (count as u64).saturating_mul(2).saturating_sub(1)
        };
        if need > left {
            let kind = ErrorKind::Truncated {
                expected: (self.pos as u64).saturating_add(need),
                found: self.b.len() as u64,
            };
            return Err(self.err_at(self.pos, kind));
        }
        Ok(())
    }

    #[inline]
    pub(crate) fn token(&mut self) -> Option<(usize, &'a [u8])> {
        let b = self.b;
        let mut i = self.pos;
        while i < b.len() && b[i] <= b' ' {
            i += 1;
        }
        let s = i;
        while i < b.len() && b[i] > b' ' {
            i += 1;
        }
        self.pos = i;
        (i > s).then(|| (s, &b[s..i]))
    }

    /// The span of `count` values of type `ty` starting here.
    fn span(&self, count: usize, ty: Scalar) -> Span {
        Span {
            at: self.pos,
            count,
            ty,
            div: 1.0,
        }
    }

    /// Parses `count` ASCII tokens with `parse`, handing each to `take`; `what` names them in
    /// the errors ("values", "integers").
    fn ascii<T>(
        &mut self,
        count: usize,
        what: &str,
        parse: impl Fn(&[u8]) -> Option<T>,
        mut take: impl FnMut(T),
    ) -> Result<(), FormatError> {
        let mut from = self.pos;
        for k in 0..count {
            if let Some(release) = self.skim {
                if self.pos - from > 1 << 20 {
                    release(from, self.pos);
                    from = self.pos;
                }
            }
            let Some((at, tok)) = self.token() else {
                return Err(self.syntax(
                    self.b.len(),
                    format!("the file ends after {k} of {count} {what}"),
                ));
            };
            let v = parse(tok).ok_or_else(|| {
                let s = crate::error::show_token(tok);
                let a = if what == "values" {
                    "a number"
                } else {
                    "an integer"
                };
                self.syntax(at, format!("expected {a}, found `{s}`"))
            })?;
            take(v);
        }
        if let Some(release) = self.skim {
            release(from, self.pos);
        }
        Ok(())
    }

    /// Reads `count` values of type `ty` as `f32` (none kept when skimming).
    fn values(&mut self, count: usize, ty: Scalar) -> Result<Vec<f32>, FormatError> {
        self.room(count, ty.size())?;
        let keep = self.skim.is_none();
        let mut out = Vec::with_capacity(if keep { count } else { 0 });
        if self.binary {
            let end = self.pos + count * ty.size();
            if keep {
                ty.extend_f32(Endian::Big, &self.b[self.pos..end], &mut out);
            }
            self.pos = end;
            return Ok(out);
        }
        self.ascii(count, "values", parse_f32, |v| {
            if keep {
                out.push(v)
            }
        })?;
        Ok(out)
    }

    /// Reads `count` integers of type `ty` (checked and not kept unless `keep`).
    fn ints(&mut self, count: usize, ty: Scalar, keep: bool) -> Result<Vec<i64>, FormatError> {
        if !ty.is_int() {
            return Err(self.syntax(self.pos, "cell arrays must have an integer type".into()));
        }
        self.room(count, ty.size())?;
        let mut out = Vec::with_capacity(if keep { count } else { 0 });
        if self.binary {
            let end = self.pos + count * ty.size();
            let at = self.pos;
            let beyond = || self.syntax(at, "an index is beyond 2^63".into());
            if keep {
                ty.extend_i64(Endian::Big, &self.b[at..end], &mut out)
                    .ok_or_else(beyond)?;
            } else if ty == Scalar::U64 {
                // The one type whose values can fail: the top bit of each big-endian value.
                if self.b[at..end].chunks_exact(8).any(|v| v[0] >= 0x80) {
                    return Err(beyond());
                }
                if let Some(release) = self.skim {
                    release(at, end);
                }
            }
            self.pos = end;
            return Ok(out);
        }
        self.ascii(count, "integers", parse_i64, |v| {
            if keep {
                out.push(v)
            }
        })?;
        Ok(out)
    }

    /// Reads a cell array in either layout; `t` is its keyword line. Skimming, the
    /// connectivity is checked and not kept.
    fn cells(&mut self, t: &[&[u8]], at: usize) -> Result<Cells, FormatError> {
        let what = String::from_utf8_lossy(t[0]).into_owned();
        let n = self.count(t, 1, at)?;
        let size = self.count(t, 2, at)?;
        let save = self.pos;
        match self.keyword_line() {
            Some((oat, o)) if kw(&o, 0, b"OFFSETS") => {
                let oty = self.scalar(&o, 1, oat)?;
                let off = self.ints(n, oty, true)?;
                let Some((cat, c)) = self
                    .keyword_line()
                    .filter(|(_, c)| kw(c, 0, b"CONNECTIVITY"))
                else {
                    return Err(
                        self.syntax(self.pos, format!("{what}: OFFSETS without CONNECTIVITY"))
                    );
                };
                let cty = self.scalar(&c, 1, cat)?;
                let conn_at = self.pos;
                let conn = self.ints(size, cty, self.skim.is_none())?;
                let ok = off.first().is_none_or(|&f| f == 0)
                    && off.windows(2).all(|w| w[0] <= w[1])
                    && off.last().is_none_or(|&l| l == size as i64);
                if !ok {
                    let msg = format!("{what}: OFFSETS must rise from 0 to {size}");
                    return Err(self.syntax(oat, msg));
                }
                let off = if off.is_empty() { vec![0] } else { off };
                Ok(Cells {
                    off,
                    conn,
                    conn_at,
                    conn_ty: cty,
                    interleaved: false,
                })
            }
            _ => {
                self.pos = save;
                let data_at = self.pos;
                let skim = self.skim.is_some();
                // Skimming, the data are checked first, as reading them whole would, then
                // walked for the cells' counts.
                let raw = self.ints(size, Scalar::I32, !skim)?;
                let mut walk = skim.then(|| {
                    let mut r = *self;
                    r.pos = data_at;
                    Numbers::new(r, data_at, size, Scalar::I32)
                });
                let mut off = Vec::with_capacity(n.min(size) + 1);
                let mut conn = Vec::with_capacity(if skim { 0 } else { size.saturating_sub(n) });
                off.push(0);
                let (mut i, mut entries, mut from) = (0usize, 0i64, data_at);
                while i < size {
                    let c = match &mut walk {
                        Some(w) => w.next_i64(),
                        None => raw[i],
                    };
                    if c < 0 || (c as u64) > (size - i - 1) as u64 {
                        let msg = format!(
                            "{what}: cell {} has {c} points, more than the data hold",
                            off.len() - 1
                        );
                        return Err(self.syntax(data_at, msg));
                    }
                    match &mut walk {
                        Some(w) => {
                            w.skip(c as usize);
                            if let Some(release) = self.skim {
                                if w.pos() - from > 1 << 20 {
                                    release(from, w.pos());
                                    from = w.pos();
                                }
                            }
                        }
                        None => conn.extend_from_slice(&raw[i + 1..i + 1 + c as usize]),
                    }
                    entries += c;
                    off.push(entries);
                    i += 1 + c as usize;
                }
                if let (Some(release), Some(w)) = (self.skim, &walk) {
                    release(from, w.pos());
                }
                if off.len() - 1 != n {
                    let msg = format!(
                        "{what}: the header says {n} cells, the data hold {}",
                        off.len() - 1
                    );
                    return Err(self.syntax(at, msg));
                }
                Ok(Cells {
                    off,
                    conn,
                    conn_at: data_at,
                    conn_ty: Scalar::I32,
                    interleaved: true,
                })
            }
        }
    }
}

/// Values decoded per run of a binary [`Numbers`] cursor.
const RUN: usize = 4096;

/// A cursor over an array the skim checked: ASCII tokens parsed one at a time, or big-endian
/// binary values decoded a run at a time. The values were checked, so a read cannot fail
/// (past the end it gives NaN or 0).
pub(crate) struct Numbers<'a> {
    r: Reader<'a>,
    ty: Scalar,
    /// Values not yet decoded (binary).
    left: usize,
    f: Vec<f32>,
    i: Vec<i64>,
    k: usize,
}

impl<'a> Numbers<'a> {
    pub(crate) fn new(mut r: Reader<'a>, at: usize, count: usize, ty: Scalar) -> Numbers<'a> {
        r.pos = at;
        Numbers {
            r,
            ty,
            left: count,
            f: Vec::new(),
            i: Vec::new(),
            k: 0,
        }
    }

    fn of(r: Reader<'a>, s: Span) -> Numbers<'a> {
        Numbers::new(r, s.at, s.count, s.ty)
    }

    /// The bytes read so far end here.
    pub(crate) fn pos(&self) -> usize {
        self.r.pos
    }

    /// Decodes the next run of binary values, as integers or as `f32`; returns false at the
    /// end.
    fn refill(&mut self, int: bool) -> bool {
        let n = self.left.min(RUN);
        let (at, end) = (self.r.pos, self.r.pos + n * self.ty.size());
        let Some(b) = self.r.b.get(at..end) else {
            return false;
        };
        self.f.clear();
        self.i.clear();
        if int {
            let _ = self.ty.extend_i64(Endian::Big, b, &mut self.i);
        } else {
            self.ty.extend_f32(Endian::Big, b, &mut self.f);
        }
        self.k = 0;
        self.left -= n;
        self.r.pos = end;
        n > 0
    }

    #[inline]
    pub(crate) fn next_f32(&mut self) -> f32 {
        if !self.r.binary {
            return self
                .r
                .token()
                .and_then(|(_, t)| parse_f32(t))
                .unwrap_or(f32::NAN);
        }
        if self.k == self.f.len() && !self.refill(false) {
            return f32::NAN;
        }
        self.k += 1;
        self.f.get(self.k - 1).copied().unwrap_or(f32::NAN)
    }

    #[inline]
    pub(crate) fn next_i64(&mut self) -> i64 {
        if !self.r.binary {
            return self.r.token().and_then(|(_, t)| parse_i64(t)).unwrap_or(0);
        }
        if self.k == self.i.len() && !self.refill(true) {
            return 0;
        }
        self.k += 1;
        self.i.get(self.k - 1).copied().unwrap_or(0)
    }

    /// Skips `n` values.
    pub(crate) fn skip(&mut self, mut n: usize) {
        if !self.r.binary {
            (0..n).for_each(|_| {
                self.r.token();
            });
            return;
        }
        let buffered = self.f.len().max(self.i.len()) - self.k;
        let k = buffered.min(n);
        self.k += k;
        n -= k;
        let n = n.min(self.left);
        self.r.pos += n * self.ty.size();
        self.left -= n;
    }
}

/// A point or cell array of a skimmed file: what the loader calls its attribute, where its
/// keyword line starts and where its data lie.
#[derive(Clone, Debug)]
pub(crate) struct VtkArray {
    pub(crate) name: String,
    pub(crate) per: Per,
    pub(crate) components: usize,
    at: usize,
    span: Span,
}

/// A legacy VTK polydata file read for walks ([`crate::streamed`]): [`polydata`] checked every
/// section as it reads them and kept only where the arrays lie and the lines' offsets (8 B
/// per line); [`VtkData::check`] then makes the loader's checks of the lines and arrays.
/// When the connectivity is the identity (every file seen so far) a walk reads the points
/// and radii in place; otherwise `check` gathers the points (12 B each) and radii (4 B).
#[derive(Clone)]
pub(crate) struct VtkData {
    /// Where the first array's data begin.
    pub(crate) start: usize,
    binary: bool,
    points: Option<Span>,
    have_points: bool,
    cells: Cells,
    cells_before_lines: usize,
    other_cells: usize,
    pub(crate) arrays: Vec<VtkArray>,
    pub(crate) warnings: Vec<String>,
    /// The first per-point array named like a radius (`style::radius_attribute`).
    pub(crate) radius: Option<usize>,
    identity: bool,
    xyz: Vec<f32>,
    radii: Vec<f32>,
}

/// A walk's view of a point: its position and, when the file has a radius array, its value.
pub(crate) struct VtkPoint {
    pub(crate) at: [f32; 3],
    pub(crate) radius: f32,
}

impl VtkData {
    /// Reads and checks the file's sections (a whole pass over it), keeping where they lie.
    pub(crate) fn read(
        name: &str,
        bytes: &[u8],
        release: &dyn Fn(usize, usize),
    ) -> Result<VtkData, FormatError> {
        let p = polydata_in(name, bytes, Some(release))?;
        let mut warnings = p.warnings;
        for (kind, n) in p.skipped {
            warnings.push(format!(
                "{name}: {n} {kind} cells are not lines and are skipped"
            ));
        }
        let arrays: Vec<VtkArray> = p
            .attributes
            .into_iter()
            .map(|(a, at, span)| VtkArray {
                name: a.name,
                per: a.per,
                components: a.components,
                at,
                span,
            })
            .collect();
        let radius = arrays
            .iter()
            .position(|a| a.per == Per::Point && crate::names_a_radius(&a.name, a.components));
        let mut v = VtkData {
            start: 0,
            binary: p.r.binary,
            points: p.points,
            have_points: p.have_points,
            cells: p.lines.unwrap_or_else(Cells::none),
            cells_before_lines: p.cells_before_lines,
            other_cells: p.other_cells,
            arrays,
            warnings,
            radius,
            identity: true,
            xyz: Vec::new(),
            radii: Vec::new(),
        };
        v.start = v.data_start(bytes);
        Ok(v)
    }

    fn reader<'a>(&self, name: &'a str, bytes: &'a [u8]) -> Reader<'a> {
        Reader {
            b: bytes,
            pos: 0,
            name,
            binary: self.binary,
            skim: None,
        }
    }

    fn npoints(&self) -> usize {
        self.points.map_or(0, |s| s.count / 3)
    }

    /// The points the lines give (entries of the connectivity).
    pub(crate) fn points_out(&self) -> usize {
        self.cells.size()
    }

    /// Where the data begin: the first array's start.
    fn data_start(&self, bytes: &[u8]) -> usize {
        let spans = self
            .points
            .iter()
            .chain(self.arrays.iter().map(|a| &a.span));
        spans
            .map(|s| s.at)
            .chain([self.cells.conn_at])
            .filter(|&a| a > 0)
            .min()
            .unwrap_or(bytes.len())
            .min(bytes.len())
    }

    /// The connectivity in order: `g(k, i)` hears that entry `k` is point `i`.
    fn connectivity(
        &self,
        r: Reader<'_>,
        release: &dyn Fn(usize, usize),
        mut g: impl FnMut(usize, i64),
    ) {
        let c = &self.cells;
        let values = c.size() + if c.interleaved { c.count() } else { 0 };
        let mut n = Numbers::new(r, c.conn_at, values, c.conn_ty);
        let mut from = c.conn_at;
        let mut k = 0usize;
        for w in c.off.windows(2) {
            if c.interleaved {
                n.next_i64();
            }
            for _ in w[0]..w[1] {
                g(k, n.next_i64());
                k += 1;
            }
            if n.pos() - from > 1 << 20 {
                release(from, n.pos());
                from = n.pos();
            }
        }
        release(from, n.pos());
    }

    /// The loader's checks of the lines and arrays, in its order (`lines_to_tubes`); gathers
    /// the points and radii when the connectivity is not the identity. Returns each
    /// attribute's range over what the loader keeps of it.
    pub(crate) fn check(
        &mut self,
        name: &str,
        bytes: &[u8],
        release: &dyn Fn(usize, usize),
    ) -> Result<Vec<Option<(f32, f32)>>, FormatError> {
        let r = self.reader(name, bytes);
        if !self.have_points && self.cells.size() > 0 {
            return Err(r.syntax(bytes.len(), "LINES without POINTS".into()));
        }
        let npoints = self.npoints();
        let cells = &self.cells;
        let n_cells = self.cells_before_lines + cells.count() + self.other_cells;
        let m = cells.size();

        // The connectivity: its range, whether it is the identity, which points it uses.
        let mut used = vec![0u64; npoints.div_ceil(64)];
        let mut bad: Option<(usize, i64)> = None;
        let mut identity = m == npoints;
        self.connectivity(r, release, |k, i| {
            if bad.is_none() && (i < 0 || i as u64 >= npoints as u64) {
                bad = Some((k, i));
            }
            if bad.is_none() {
                identity &= i == k as i64;
                used[i as usize / 64] |= 1 << (i % 64);
            }
        });
        if let Some((k, i)) = bad {
            return Err(bad_entry(name, k, i, npoints));
        }
        self.identity = identity;
        let unused = if identity {
            0
        } else {
            npoints - used.iter().map(|w| w.count_ones() as usize).sum::<usize>()
        };
        let kept: Vec<bool> = cells.off.windows(2).map(|w| w[1] > w[0]).collect();
        line_warnings(name, unused, &kept, &mut self.warnings);
        for a in &self.arrays {
            let rows = a.span.count / a.components;
            check_rows(&r, a.at, &a.name, a.per, rows, npoints, n_cells)?;
        }

        // The ranges, over the rows the loader keeps: the used points, the lines with points.
        let mut ranges = Vec::with_capacity(self.arrays.len());
        for a in &self.arrays {
            let mut n = Numbers::of(r, a.span);
            let k = a.components;
            let mut range: Option<(f32, f32)> = None;
            let mut from = a.span.at;
            let (rows, first) = match a.per {
                Per::Point => (npoints, 0),
                Per::Line => (cells.count(), self.cells_before_lines),
            };
            n.skip(first * k);
            for row in 0..rows {
                let keep = match a.per {
                    Per::Point => identity || used[row / 64] >> (row % 64) & 1 == 1,
                    Per::Line => kept[row],
                };
                for _ in 0..k {
                    let v = n.next_f32() / a.span.div;
                    if keep {
                        crate::streamed::widen(&mut range, v);
                    }
                }
                if n.pos() - from > 1 << 20 {
                    release(from, n.pos());
                    from = n.pos();
                }
            }
            release(from, n.pos());
            ranges.push(range);
        }
        drop(used);

        if !identity {
            if let Some(p) = self.points {
                let mut n = Numbers::of(r, p);
                self.xyz = (0..p.count).map(|_| n.next_f32()).collect();
                release(p.at, n.pos());
            }
            if let Some(k) = self.radius {
                let s = self.arrays[k].span;
                let mut n = Numbers::of(r, s);
                self.radii = (0..s.count).map(|_| n.next_f32() / s.div).collect();
                release(s.at, n.pos());
            }
        }
        Ok(ranges)
    }

    /// Walks the lines after [`VtkData::check`]: `on` hears of each point of a line, and
    /// `None` at the end of each line (also of a line without points); `done` of the position
    /// in the points' data as it goes.
    pub(crate) fn walk(
        &self,
        name: &str,
        bytes: &[u8],
        mut on: impl FnMut(Option<VtkPoint>),
        done: &mut dyn FnMut(usize),
        release: &dyn Fn(usize, usize),
    ) {
        let r = self.reader(name, bytes);
        let c = &self.cells;
        if self.identity {
            let Some(p) = self.points else {
                c.off.windows(2).for_each(|_| on(None));
                return;
            };
            let mut pts = Numbers::of(r, p);
            let rad = self.radius.map(|k| self.arrays[k].span);
            let mut radii = rad.map(|s| Numbers::of(r, s));
            let mut rfrom = rad.map_or(0, |s| s.at);
            for w in c.off.windows(2) {
                for _ in w[0]..w[1] {
                    let at = [pts.next_f32(), pts.next_f32(), pts.next_f32()];
                    let radius = match (&mut radii, rad) {
                        (Some(n), Some(s)) => n.next_f32() / s.div,
                        _ => f32::NAN,
                    };
                    on(Some(VtkPoint { at, radius }));
                }
                on(None);
                done(pts.pos());
                if let Some(n) = &radii {
                    if n.pos() - rfrom > 1 << 20 {
                        release(rfrom, n.pos());
                        rfrom = n.pos();
                    }
                }
            }
            if let Some(n) = &radii {
                release(rfrom, n.pos());
            }
            return;
        }
        // Cells in order, each ended after its last entry (a cell without entries where its
        // offset is reached).
        let mut boundary = c.off.iter().skip(1).map(|&o| o as usize).peekable();
        // Lines without points before the first entry.
        while boundary.peek() == Some(&0) {
            on(None);
            boundary.next();
        }
        self.connectivity(r, release, |k, i| {
            let i = i as usize;
            // Checked in `check`; a file changed since reads NaN, which the writer refuses.
            let xyz = |k: usize| self.xyz.get(3 * i + k).copied().unwrap_or(f32::NAN);
            let at = [xyz(0), xyz(1), xyz(2)];
            let radius = self.radii.get(i).copied().unwrap_or(f32::NAN);
            on(Some(VtkPoint { at, radius }));
            while boundary.peek() == Some(&(k + 1)) {
                on(None);
                boundary.next();
            }
        });
        done(bytes.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legacy_and_offsets_layouts_agree() {
        let legacy = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n0 0 0 1 0 0 2 0 0 3 0 0\nLINES 2 6\n2 0 1\n2 2 3\n";
        let new = "# vtk DataFile Version 5.1\nt\nASCII\nDATASET POLYDATA\nPOINTS 4 double\n0 0 0 1 0 0 2 0 0 3 0 0\nLINES 3 4\nOFFSETS vtktypeint64\n0 2 4\nCONNECTIVITY vtktypeint64\n0 1 2 3\n";
        for f in [legacy, new] {
            let l = parse_vtk("a.vtk", f.as_bytes()).unwrap();
            assert_eq!(l.lines, [0, 2]);
            assert_eq!(l.tubes.points()[3].center.x, 3.0);
        }
    }

    #[test]
    fn gathers_out_of_order_points_and_their_data() {
        let f = "# vtk DataFile Version 4.2\nt\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n0 0 0 1 0 0 2 0 0\nLINES 1 3\n2 2 0\nPOINT_DATA 3\nSCALARS s%20x float\nLOOKUP_TABLE default\n10 11 12\n";
        let l = parse_vtk("a.vtk", f.as_bytes()).unwrap();
        assert_eq!(l.tubes.points()[0].center.x, 2.0);
        let a = l.attribute("s x").unwrap();
        assert_eq!(a.values, [12.0, 10.0]);
        assert!(l
            .warnings
            .iter()
            .any(|w| w.contains("1 points belong to no line")));
    }

    #[test]
    fn errors() {
        let e = |s: &str| parse_vtk("b.vtk", s.as_bytes()).unwrap_err().to_string();
        assert!(e("hello\n").contains("not a legacy VTK"));
        let h = "# vtk DataFile Version 3.0\nt\nASCII\n";
        assert!(e(&format!("{h}DATASET UNSTRUCTURED_GRID\n")).contains("only polydata"));
        let big = e(&format!(
            "{h}DATASET POLYDATA\nPOINTS 1000000000000 float\n0 0 0\n"
        ));
        assert!(big.starts_with("b.vtk:6: file is truncated"), "{big}");
        let bad = e(&format!("{h}DATASET POLYDATA\nPOINTS 1 float\n0 x 0\n"));
        assert_eq!(bad, "b.vtk:6: expected a number, found `x`");
        let idx = e(&format!(
            "{h}DATASET POLYDATA\nPOINTS 1 float\n0 0 0\nLINES 1 3\n2 0 5\n"
        ));
        assert!(idx.contains("point 5, but there are 1 points"), "{idx}");
    }
}
