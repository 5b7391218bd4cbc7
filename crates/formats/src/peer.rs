//! The peer benchmarks' point lists (`shared/peers/tubes_io.py`), so gtubes and Embree can render
//! the very same file.
//!
//! - `.tubes`, binary little-endian: magic `TUBEPTS1`, `u64` point count, then per point
//!   `f32 x, y, z, radius` and `i32 parent` (20 bytes, no padding).
//! - `.txt`: one point per line, `x y z radius parent`; `#` starts a comment.
//!
//! `parent` is a 0-based point index; a negative value starts a line. The peer writer only
//! emits parents before children, but nothing here needs that order; [`TubeSet::new`] checks the
//! range and for cycles.
//!
//! The binary count comes from an untrusted header, so it is checked against the file length
//! before anything is allocated: a header promising 10^12 points is a `Truncated` error, not an
//! out-of-memory abort.

use gtubes_math::{Sphere, Vec3};
use gtubes_tubes::TubeSet;

use crate::error::{show_token, tube_point};
use crate::number::{parse_f32, parse_i64};
use crate::text::{lone_cr, Cursor};
use crate::{ErrorKind, FormatError, Loaded, Location};

/// The first 8 bytes of a `.tubes` file.
pub const TUBES_MAGIC: &[u8; 8] = b"TUBEPTS1";

const HEADER: u64 = 16;
const RECORD: u64 = 20;

/// Parses a peer `.tubes` binary file held in memory. `name` is used only in errors.
pub fn parse_tubes_bin(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    let (n, warnings) = tubes_count(name, bytes)?;
    let mut points = Vec::with_capacity(n);
    let mut parent = Vec::with_capacity(n);
    for rec in tubes_records(bytes, n).chunks_exact(RECORD as usize) {
        let (s, p) = tubes_record(rec);
        points.push(s);
        parent.push(p as i64);
    }
    let tubes = TubeSet::new(points, &parent).map_err(|e| {
        let loc = tube_point(&e).map_or(Location::None, Location::Point);
        FormatError::new(name, loc, ErrorKind::Tube(e))
    })?;
    Ok(Loaded::plain(tubes, Vec::new(), warnings))
}

/// Bytes per point of a `.tubes` file.
pub(crate) const TUBES_RECORD: usize = RECORD as usize;

/// The point count of the `.tubes` file `bytes`, checked against its length (at most as many
/// points as the bytes hold), and the warning about bytes after them.
pub(crate) fn tubes_count(name: &str, bytes: &[u8]) -> Result<(usize, Vec<String>), FormatError> {
    let err = |loc, kind| FormatError::new(name, loc, kind);
    if bytes.len() < 8 || &bytes[..8] != TUBES_MAGIC {
        return Err(err(
            Location::Offset(0),
            ErrorKind::BadMagic { format: ".tubes" },
        ));
    }
    let found = bytes.len() as u64;
    let Some(count) = bytes.get(8..16) else {
        let kind = ErrorKind::Truncated {
            expected: HEADER,
            found,
        };
        return Err(err(Location::Offset(8), kind));
    };
    let mut c = [0u8; 8];
    c.copy_from_slice(count);
    let n = u64::from_le_bytes(c);
    let expected = n.checked_mul(RECORD).and_then(|b| b.checked_add(HEADER));
    let mut warnings = Vec::new();
    match expected {
        Some(e) if e <= found => {
            if e < found {
                warnings.push(format!(
                    "{name}: byte {e}: {} bytes after the {n} points are ignored",
                    found - e
                ));
            }
        }
        _ => {
            // Saturate rather than overflow when reporting an absurd count.
            let kind = ErrorKind::Truncated {
                expected: expected.unwrap_or(u64::MAX),
                found,
            };
            return Err(err(Location::Offset(8), kind));
        }
    }
    // n * 20 <= file length, so n fits in usize and the allocation is bounded by the input.
    Ok((n as usize, warnings))
}

/// The `n` records of a `.tubes` file whose count [`tubes_count`] checked.
pub(crate) fn tubes_records(bytes: &[u8], n: usize) -> &[u8] {
    &bytes[HEADER as usize..HEADER as usize + n * RECORD as usize]
}

/// One 20-byte record: the sphere and the predecessor as stored (negative: a root).
#[inline]
pub(crate) fn tubes_record(rec: &[u8]) -> (Sphere, i32) {
    let word = |k: usize| [rec[4 * k], rec[4 * k + 1], rec[4 * k + 2], rec[4 * k + 3]];
    let f = |k: usize| f32::from_le_bytes(word(k));
    (
        Sphere::new(Vec3::new(f(0), f(1), f(2)), f(3)),
        i32::from_le_bytes(word(4)),
    )
}

/// Parses a peer `.txt` point list held in memory. `name` is used only in errors.
///
/// Unlike SWC, extra columns are an error: the format has exactly five, so a sixth means the
/// file is something else (an SWC with a `.txt` name, say) and guessing would misplace points.
pub fn parse_tubes_txt(name: &str, bytes: &[u8]) -> Result<Loaded, FormatError> {
    lone_cr(name, bytes)?;
    let mut points = Vec::with_capacity(bytes.len() / 40);
    let mut parent = Vec::with_capacity(bytes.len() / 40);
    let mut lines: Vec<usize> = Vec::with_capacity(bytes.len() / 40);
    txt_points(
        name,
        bytes,
        |s, p, line| {
            points.push(s);
            parent.push(p);
            lines.push(line);
        },
        &mut |_| {},
    )?;
    let tubes = TubeSet::new(points, &parent).map_err(|e| {
        let loc = tube_point(&e).map_or(Location::None, |i| Location::Line(lines[i]));
        FormatError::new(name, loc, ErrorKind::Tube(e))
    })?;
    Ok(Loaded::plain(tubes, Vec::new(), Vec::new()))
}

/// Parses the points of a peer `.txt` file in order, handing each (sphere, predecessor as
/// written, 1-based line) to `f`; checks syntax only. `at(done)` hears of the bytes read so
/// far, every few thousand lines.
pub(crate) fn txt_points(
    name: &str,
    bytes: &[u8],
    mut f: impl FnMut(Sphere, i64, usize),
    at: &mut dyn FnMut(usize),
) -> Result<(), FormatError> {
    const COLUMNS: [&str; 5] = ["x", "y", "z", "radius", "parent"];
    let mut c = Cursor::new(bytes);
    let mut k = 0u32;
    while !c.at_end() {
        let Some(first) = c.field() else {
            c.next_line();
            continue;
        };
        let line = c.line();
        let mut tok = [first; 5];
        for (k, t) in tok.iter_mut().enumerate().skip(1) {
            *t = c.field().ok_or_else(|| {
                let msg = format!("expected 5 columns (x y z radius parent), found {k}");
                FormatError::syntax(name, line, msg)
            })?;
        }
        if c.field().is_some() {
            let msg = "expected 5 columns (x y z radius parent), found more".to_string();
            return Err(FormatError::syntax(name, line, msg));
        }
        let bad = |k: usize, what: &str| {
            let t = show_token(tok[k]);
            let msg = format!(
                "column {} ({}): expected {what}, found `{t}`",
                k + 1,
                COLUMNS[k]
            );
            FormatError::syntax(name, line, msg)
        };
        let float = |k: usize| parse_f32(tok[k]).ok_or_else(|| bad(k, "a number"));
        let center = Vec3::new(float(0)?, float(1)?, float(2)?);
        let radius = float(3)?;
        let p = parse_i64(tok[4]).ok_or_else(|| bad(4, "an integer"))?;
        f(Sphere::new(center, radius), p, line);
        c.next_line();
        k = k.wrapping_add(1);
        if k.is_multiple_of(4096) {
            at(c.pos());
        }
    }
    Ok(())
}
