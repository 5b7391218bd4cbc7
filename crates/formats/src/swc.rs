//! SWC neuron morphologies, as real files have them.
//!
//! Each sample line is `id type x y z radius parent`. What real files do, and what this parser
//! does about it (every case is in `tests/data/swc/` or a unit test below):
//!
//! - `#` comment lines, inline `#` comments after the columns, blank lines, CRLF, trailing
//!   blanks, extra columns: ignored. A header line before the first sample that starts with a
//!   letter (`id,type,x,...` or `PointNo Label X ...` without a `#`) is a comment too.
//! - ids in any order, 0- or 1-based, with gaps; parents listed after their children: ids are
//!   mapped to 0-based point indices in file order, so nothing depends on the order of lines.
//! - several roots (parent `-1`, or any negative parent): each starts a tree.
//! - a parent id that no sample has: a warning, and the sample starts a new tree. Dropping it,
//!   as some readers do, would hide data; failing would refuse files that NeuroM ships.
//! - a duplicate id: an error naming both lines, since either choice of sample would be a guess.
//! - a cycle, NaN/inf, a negative radius: the [`TubeSet`] validation's error, mapped back to the
//!   line of the offending sample. A field that is not a number: an error naming line and column.
//!
//! Speed: one pass over the bytes with no per-line allocation (see `text.rs`, `number.rs`),
//! then an id-to-index table that is a flat array when ids are dense (the usual case) and a
//! sorted list otherwise, so the whole parse is O(n) or O(n log n), never quadratic.

use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::TubeSet;

use crate::error::{show_token, tube_point};
use crate::number::{parse_f32, parse_i64};
use crate::text::{lone_cr, Cursor};
use crate::{ErrorKind, FormatError, Loaded, Location};

/// Column names, for error messages.
const COLUMNS: [&str; 7] = ["id", "type", "x", "y", "z", "radius", "parent"];

/// Warnings kept per file. A damaged file can have a missing parent on every line; a million
/// identical warnings help nobody, so the rest are counted in one final line.
pub(crate) const MAX_WARNINGS: usize = 100;

/// Sample columns in file order, before ids are resolved.
#[derive(Default)]
struct Samples {
    points: Vec<Sphere>,
    ids: Vec<i64>,
    parents: Vec<i64>,
    types: Vec<i32>,
    /// 1-based line of each sample, for errors and warnings found after the scan.
    lines: Vec<u32>,
}

/// Parses an SWC file held in memory. `name` is used only in errors and warnings.
///
/// The returned [`Loaded::point_type`] holds the type column, one entry per point.
pub fn parse_swc(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    lone_cr(name, bytes)?;
    let s = scan(name, bytes)?;
    resolve(name, s)
}

/// Reads every sample line into columns; checks syntax only.
fn scan(name: &str, bytes: &[u8]) -> Result<Samples, FormatError> {
    let mut s = Samples::default();
    // A typical sample line is 30-60 bytes; reserving avoids most regrowth on big files.
    let guess = bytes.len() / 48;
    s.points.reserve(guess);
    s.ids.reserve(guess);
    s.parents.reserve(guess);
    s.types.reserve(guess);
    s.lines.reserve(guess);
    samples(name, bytes, |x| {
        s.points.push(x.sphere);
        s.ids.push(x.id);
        s.types.push(x.ty);
        s.parents.push(x.parent);
        s.lines.push(x.line as u32);
    })?;
    Ok(s)
}

/// One sample line, parsed.
pub(crate) struct Sample {
    pub(crate) id: i64,
    pub(crate) ty: i32,
    pub(crate) sphere: Sphere,
    pub(crate) parent: i64,
    /// Its 1-based line (below 2^32).
    pub(crate) line: usize,
}

/// Parses the sample lines in order, handing each to `f`; checks syntax only. `at(done)`
/// hears of the bytes read so far, every few thousand lines.
pub(crate) fn samples(name: &str, bytes: &[u8], f: impl FnMut(Sample)) -> Result<(), FormatError> {
    samples_at(name, bytes, f, &mut |_| {})
}

/// [`samples`] with progress.
pub(crate) fn samples_at(
    name: &str,
    bytes: &[u8],
    mut f: impl FnMut(Sample),
    at: &mut dyn FnMut(usize),
) -> Result<(), FormatError> {
    let mut c = Cursor::new(bytes);
    let mut any = false;
    let mut k = 0u32;
    while !c.at_end() {
        let Some(first) = c.field() else {
            c.next_line();
            continue;
        };
        let line = c.line();
        if !any && first[0].is_ascii_alphabetic() {
            c.next_line(); // a header without '#'
            continue;
        }
        let mut tok = [first; 7];
        for (k, t) in tok.iter_mut().enumerate().skip(1) {
            *t = c.field().ok_or_else(|| {
                FormatError::syntax(
                    name,
                    line,
                    format!("expected 7 columns (id type x y z radius parent), found {k}"),
                )
            })?;
        }
        let bad = |k: usize, what: &str| {
            FormatError::syntax(
                name,
                line,
                format!(
                    "column {} ({}): expected {what}, found `{}`",
                    k + 1,
                    COLUMNS[k],
                    show_token(tok[k])
                ),
            )
        };
        let int = |k: usize| parse_i64(tok[k]).ok_or_else(|| bad(k, "an integer"));
        let float = |k: usize| parse_f32(tok[k]).ok_or_else(|| bad(k, "a number"));
        let id = int(0)?;
        let ty = i32::try_from(int(1)?).map_err(|_| bad(1, "a 32-bit integer"))?;
        let center = Vec3::new(float(2)?, float(3)?, float(4)?);
        let radius = float(5)?;
        let parent = int(6)?;
        u32::try_from(line).map_err(|_| {
            FormatError::new(
                name,
                Location::Line(line),
                ErrorKind::TooLarge("more than 2^32 lines".into()),
            )
        })?;
        any = true;
        f(Sample {
            id,
            ty,
            sphere: Sphere::new(center, radius),
            parent,
            line,
        });
        c.next_line();
        k = k.wrapping_add(1);
        if k.is_multiple_of(4096) {
            at(c.pos());
        }
    }
    Ok(())
}

/// Maps ids to indices, turns missing parents into roots with a warning, and validates.
fn resolve(name: &str, s: Samples) -> Result<Loaded, FormatError> {
    let Samples {
        points,
        ids,
        parents,
        types,
        lines,
    } = s;
    let line_of = |i: usize| lines[i] as usize;
    // The one limit of gtubes-tubes, checked before anything is built from the points.
    gtubes_tubes::check_point_count(points.len() as u64)
        .map_err(|e| FormatError::new(name, Location::None, ErrorKind::TooLarge(e.to_string())))?;
    let index = IdIndex::build(&ids).map_err(|(first, second)| {
        FormatError::new(
            name,
            Location::Line(line_of(second)),
            ErrorKind::DuplicateId {
                id: ids[second],
                first_line: line_of(first),
            },
        )
    })?;
    let mut warnings = Vec::new();
    let mut missing = 0usize;
    let mut parent = Vec::with_capacity(parents.len());
    for (i, &p) in parents.iter().enumerate() {
        if p < 0 {
            parent.push(-1);
            continue;
        }
        match index.get(p) {
            Some(j) => parent.push(j as i64),
            None => {
                missing += 1;
                if missing <= MAX_WARNINGS {
                    warnings.push(missing_parent(name, line_of(i), p, ids[i]));
                }
                parent.push(-1);
            }
        }
    }
    finish_warnings(name, missing, points.is_empty(), &mut warnings);
    let tubes = TubeSet::new(points, &parent).map_err(|e| {
        let loc = tube_point(&e).map_or(Location::None, |i| Location::Line(line_of(i)));
        FormatError::new(name, loc, ErrorKind::Tube(e))
    })?;
    Ok(Loaded::plain(tubes, types, warnings))
}

/// The warning about sample `id` on `line`, whose parent `p` no sample has.
pub(crate) fn missing_parent(name: &str, line: usize, p: i64, id: i64) -> String {
    format!("{name}:{line}: parent {p} of sample {id} does not exist; the sample starts a new tree")
}

/// The warnings after the samples: how many more missing parents than were listed, and a file
/// without samples.
pub(crate) fn finish_warnings(name: &str, missing: usize, empty: bool, w: &mut Vec<String>) {
    if missing > MAX_WARNINGS {
        w.push(format!(
            "{name}: {} more samples with a missing parent also start new trees",
            missing - MAX_WARNINGS
        ));
    }
    if empty {
        w.push(format!("{name}: no samples"));
    }
}

/// Id-to-index map without hashing. SWC ids are nearly always a dense range (`1..=n`, `0..n`,
/// or with a few gaps), so a flat array offset by the smallest id answers in one load; sparse
/// ids fall back to a sorted list and binary search. Both are built in one pass (plus a sort).
pub(crate) enum IdIndex {
    Dense { min: i64, slot: Vec<u32> },
    Sorted(Vec<(i64, u32)>),
}

const EMPTY: u32 = u32::MAX;

impl IdIndex {
    /// Builds the map, or returns the sample indices `(first, second)` of a duplicate id: the
    /// earliest sample whose id was already used, and that earlier use.
    pub(crate) fn build(ids: &[i64]) -> Result<IdIndex, (usize, usize)> {
        let (min, max) = ids
            .iter()
            .fold((i64::MAX, i64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        IdIndex::collect(ids.len(), (min, max), &mut |f| {
            ids.iter().enumerate().for_each(|(i, &id)| f(i, id))
        })
    }

    /// [`IdIndex::build`] from `n` ids in `range` (smallest, largest) that `each` hands out,
    /// as (sample, id), in sample order: a streamed file read again instead of its ids held.
    #[allow(clippy::type_complexity)]
    pub(crate) fn collect(
        n: usize,
        (min, max): (i64, i64),
        each: &mut dyn FnMut(&mut dyn FnMut(usize, i64)),
    ) -> Result<IdIndex, (usize, usize)> {
        let span = (max as i128 - min as i128 + 1).max(0) as u128;
        if n > 0 && span <= 2 * n as u128 + 64 {
            let mut slot = vec![EMPTY; span as usize];
            let mut dup = None;
            each(&mut |i, id| {
                // Every id lies in the range (a file read again could differ: never index out
                // of the table).
                let at = usize::try_from(id.wrapping_sub(min)).ok();
                if let (None, Some(s)) = (dup, at.and_then(|k| slot.get_mut(k))) {
                    if *s != EMPTY {
                        dup = Some((*s as usize, i));
                    }
                    *s = i as u32;
                }
            });
            return match dup {
                Some(d) => Err(d),
                None => Ok(IdIndex::Dense { min, slot }),
            };
        }
        let mut v: Vec<(i64, u32)> = Vec::with_capacity(n);
        each(&mut |i, id| v.push((id, i as u32)));
        v.sort_unstable();
        let dup = v
            .windows(2)
            .filter(|w| w[0].0 == w[1].0)
            .min_by_key(|w| w[1].1);
        if let Some(w) = dup {
            return Err((w[0].1 as usize, w[1].1 as usize));
        }
        Ok(IdIndex::Sorted(v))
    }

    #[inline]
    pub(crate) fn get(&self, id: i64) -> Option<u32> {
        match self {
            IdIndex::Dense { min, slot } => {
                let k = id.checked_sub(*min)?;
                let s = *slot.get(usize::try_from(k).ok()?)?;
                (s != EMPTY).then_some(s)
            }
            IdIndex::Sorted(v) => v
                .binary_search_by_key(&id, |&(k, _)| k)
                .ok()
                .map(|k| v[k].1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Loaded {
        parse_swc("t.swc", text.as_bytes()).unwrap_or_else(|e| panic!("{e}"))
    }

    fn parents(l: &Loaded) -> Vec<i64> {
        l.tubes
            .parent()
            .iter()
            .map(|&p| if p == u32::MAX { -1 } else { p as i64 })
            .collect()
    }

    #[test]
    fn quirks_of_real_files() {
        let l = parse(concat!(
            "id,type,x,y,z,radius,parent\n", // comma-separated header without '#'
            "  # indented comment\n",
            "\n",
            "0 1 0 0 0 1. -1 # inline comment\r\n", // 0-based ids, CRLF, radius "1."
            "2 3 2 0 0 .5 1   \r\n", // parent listed after its child, trailing blanks
            "1 3 1 0 0 0.5 0 extra columns 9 9\n",
            "7 2 5 5 5 2e-1 -2\n", // another root, any negative parent
            "8.0 2 6 5 5 0.1 7.0", // integral float ids, no final newline
        ));
        assert_eq!(parents(&l), [-1, 2, 0, -1, 3]);
        assert_eq!(l.point_type, [1, 3, 3, 2, 2]);
        assert_eq!(l.tubes.points()[1].center, Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(l.tubes.points()[3].radius, 0.2);
        assert!(l.warnings.is_empty());
        let s = l.tubes.stats();
        assert_eq!((s.points, s.links, s.roots), (5, 3, 2));
    }

    #[test]
    fn sparse_ids_use_the_sorted_index() {
        let l = parse("1000000000 1 0 0 0 1 -1\n5 3 1 0 0 1 1000000000\n77 3 2 0 0 1 5\n");
        assert_eq!(parents(&l), [-1, 0, 1]);
    }

    #[test]
    fn missing_parents_warn_and_are_capped() {
        let l = parse("1 1 0 0 0 1 -1\n2 3 0 1 0 1 9\n");
        assert_eq!(
            l.warnings,
            ["t.swc:2: parent 9 of sample 2 does not exist; the sample starts a new tree"]
        );
        assert_eq!(parents(&l), [-1, -1]);
        let text: String = (0..250)
            .map(|i| format!("{} 3 {i} 0 0 1 {}\n", i + 1, i + 100_000))
            .collect();
        let l = parse(&text);
        assert_eq!(l.warnings.len(), MAX_WARNINGS + 1);
        assert_eq!(
            l.warnings[MAX_WARNINGS],
            "t.swc: 150 more samples with a missing parent also start new trees"
        );
        assert_eq!(l.tubes.stats().roots, 250);
    }

    #[test]
    fn empty_files_load_with_a_warning() {
        for text in ["", "# nothing\n", "\n\n  \r\n"] {
            let l = parse(text);
            assert!(l.tubes.is_empty());
            assert_eq!(l.warnings, ["t.swc: no samples"]);
        }
    }

    #[test]
    fn a_header_after_samples_is_an_error() {
        let e = parse_swc("t.swc", b"1 1 0 0 0 1 -1\nid type x y z r parent\n").unwrap_err();
        assert_eq!(e.location, Location::Line(2));
    }

    #[test]
    fn never_panics_on_garbage() {
        // A fixed-seed sweep of random byte strings built from SWC-ish pieces.
        let pieces: [&[u8]; 14] = [
            b"1",
            b"-1",
            b" ",
            b"\n",
            b"\r\n",
            b"#",
            b"0.5",
            b"nan",
            b"e",
            b".",
            b"-",
            b"\t",
            b"\xff",
            b"99999999999999999999",
        ];
        let mut rng = gtubes_testkit::Rng::new(12111);
        for _ in 0..5000 {
            let mut buf = Vec::new();
            for _ in 0..rng.below(60) {
                buf.extend_from_slice(pieces[rng.below(pieces.len())]);
            }
            let _ = parse_swc("fuzz.swc", &buf);
        }
    }
}
