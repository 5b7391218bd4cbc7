//! The one error type of the crate: which file, where in it, and what went wrong.
//!
//! Modelled on ripgrep's `ignore::Error::{WithPath, WithLineNumber}` and pbrt's `FileLoc`: the
//! location is data, not text, so the CLI (or a test) can match on it, and [`Display`] renders
//! the conventional `FILE:LINE: problem` that editors and terminals turn into links.
//!
//! [`Display`]: std::fmt::Display

use std::fmt;

use gtubes_tubes::TubeError;

/// Where in a file a problem is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Location {
    /// The whole file (I/O errors, unknown formats).
    None,
    /// A 1-based line of a text file.
    Line(usize),
    /// A byte offset into a binary file.
    Offset(u64),
    /// A 0-based point index, for binary formats where the point is easier to find than the byte.
    Point(usize),
}

/// What went wrong. Matched by the CLI to pick exit codes and hints, so variants carry data
/// rather than pre-formatted text where that data is useful.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The file could not be read or written.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The path exists but is a directory or another non-file.
    #[error("not a regular file")]
    NotAFile,
    /// The extension names no format this crate reads.
    #[error(
        "unknown file format {extension:?}: expected .gtubes, .swc, .trk, .tck, .trx, .vtk, .tubes or .txt"
    )]
    UnknownFormat {
        /// The extension as found (empty when the name has none).
        extension: String,
    },
    /// The extension names no format [`save`](crate::save) writes.
    #[error(
        "cannot write file format {extension:?}: expected .gtubes, .swc, .vtk, .tubes, .trk, .tck or .trx"
    )]
    UnknownOutputFormat {
        /// The extension as found (empty when the name has none).
        extension: String,
    },
    /// The data cannot be written in the chosen format (index limits, inconsistent fields).
    #[error("cannot write this data: {0}")]
    CannotWrite(String),
    /// A stored checksum does not match the bytes it covers (a damaged `.gtubes` file).
    #[error("checksum mismatch in the {what}: stored {stored:#010x}, computed {computed:#010x}; the file is damaged")]
    Checksum {
        /// What the checksum covers.
        what: String,
        /// The CRC-32 the file stores.
        stored: u32,
        /// The CRC-32 of the bytes as read.
        computed: u32,
    },
    /// A malformed text field or line; the message names the column.
    #[error("{0}")]
    Syntax(String),
    /// The same sample id on two lines (the error's location is the second).
    #[error("sample id {id} is used twice: first on line {first_line}, again on this line")]
    DuplicateId {
        /// The repeated id.
        id: i64,
        /// 1-based line of its first use.
        first_line: usize,
    },
    /// The points do not form a valid tube set (NaN, negative radius, cycle, ...). The error's
    /// location points at the offending sample; the message repeats [`TubeError`] without its
    /// 0-based index, which would only confuse next to a line number.
    #[error("{}", tube_message(.0))]
    Tube(TubeError),
    /// A binary file ends before the data its header promises.
    #[error("file is truncated: it needs {expected} bytes but has {found}")]
    Truncated {
        /// Bytes the header implies.
        expected: u64,
        /// Bytes present.
        found: u64,
    },
    /// A binary file does not start with the expected magic bytes.
    #[error("bad magic bytes: this is not a {format} file")]
    BadMagic {
        /// The format that was expected.
        format: &'static str,
    },
    /// A header field the reader cannot use (npy dtype, shape, version, ...).
    #[error("{0}")]
    BadHeader(String),
    /// Pixel or array data whose length does not match the given dimensions.
    #[error("{found} values given for dimensions that need {expected}")]
    SizeMismatch {
        /// Values the dimensions need.
        expected: u64,
        /// Values given.
        found: u64,
    },
    /// The file is larger than the reader's indices can address.
    #[error("{0}")]
    TooLarge(String),
    /// A zip container (TRX) that cannot be read: bad structure, unsupported compression,
    /// or member sizes that cannot be true.
    #[error("{0}")]
    Archive(String),
    /// An output's directory does not exist (or is not a directory).
    #[error("cannot write here: directory {dir:?} does not exist")]
    NoDirectory {
        /// The directory as named (`.` for a bare file name).
        dir: String,
    },
    /// The extension names no image format [`ImageFormat::of`](crate::ImageFormat::of) knows.
    #[error(
        "cannot write image format {extension:?}: expected .png (sRGB, tone mapped), .exr \
         (linear HDR, 32-bit float RGB) or .npy (linear float32, (H, W, 3)); depth goes to \
         --depth FILE.npy, and --hdr FILE.exr|FILE.npy adds linear radiance beside a PNG"
    )]
    UnknownImageFormat {
        /// The extension as found (empty when the name has none).
        extension: String,
    },
    /// Two outputs of one run name the same file.
    #[error("named twice as an output")]
    DuplicateOutput,
    /// The file is valid but holds nothing to draw: no control points, or 0 streamlines with a
    /// point. [`load`](crate::load) refuses it so a command fails instead of drawing a black
    /// image; the `parse_*` functions return the empty data.
    #[error("{0}")]
    Empty(String),
    /// A NIfTI file whose data are not a 3-D or 4-D voxel grid (CIFTI, vectors, point sets).
    #[error("{0}")]
    NotSpatial(String),
    /// A gzip stream that is damaged or ends early.
    #[error("{0}")]
    Decompress(String),
    /// A 4-D file asked for a volume it does not have.
    #[error("volume {index} was asked for, but the file holds {count} volume(s) (0 to {})", .count.saturating_sub(1))]
    VolumeIndex {
        /// The index asked for.
        index: usize,
        /// Volumes in the file.
        count: usize,
    },
    /// The PNG encoder failed.
    #[error("PNG encoding failed: {0}")]
    Png(String),
}

fn tube_message(e: &TubeError) -> String {
    match e {
        TubeError::NonFinite { what, .. } => format!("{what} is NaN or infinite"),
        TubeError::NegativeRadius { radius, .. } => format!("negative radius {radius}"),
        TubeError::Cycle { .. } => "the parent chain of this point forms a cycle".to_string(),
        TubeError::ParentOutOfRange { parent, points, .. } => {
            format!("parent {parent} is out of range (there are {points} points)")
        }
        other => other.to_string(),
    }
}

/// An input or output failure: the file, the place in it, and the problem.
///
/// Displays as `FILE:LINE: problem`, `FILE: byte OFFSET: problem`, `FILE: point N: problem` or
/// `FILE: problem`.
#[derive(Debug)]
pub struct FormatError {
    /// The file as the caller named it (or the name given to a `parse_*` function).
    pub path: String,
    /// Where in the file.
    pub location: Location,
    /// What went wrong.
    pub kind: ErrorKind,
}

impl FormatError {
    /// Builds an error; `path` is anything displayable as a file name.
    pub fn new(path: impl Into<String>, location: Location, kind: ErrorKind) -> FormatError {
        FormatError {
            path: path.into(),
            location,
            kind,
        }
    }

    /// A syntax error on a 1-based line.
    pub(crate) fn syntax(path: &str, line: usize, msg: String) -> FormatError {
        FormatError::new(path, Location::Line(line), ErrorKind::Syntax(msg))
    }

    /// An I/O error on a whole file.
    pub(crate) fn io(path: &std::path::Path, e: std::io::Error) -> FormatError {
        FormatError::new(path.display().to_string(), Location::None, ErrorKind::Io(e))
    }
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.location {
            Location::None => write!(f, "{}: {}", self.path, self.kind),
            Location::Line(l) => write!(f, "{}:{}: {}", self.path, l, self.kind),
            Location::Offset(o) => write!(f, "{}: byte {}: {}", self.path, o, self.kind),
            Location::Point(p) => write!(f, "{}: point {}: {}", self.path, p, self.kind),
        }
    }
}

/// No `source()`: the message already ends with the cause's text, and error reporters that walk
/// the chain (anyhow's `{:#}`) would print it twice. The cause stays reachable through `kind`.
impl std::error::Error for FormatError {}

/// The 0-based point a [`TubeError`] names, if it names one; parsers map it back to a line.
pub(crate) fn tube_point(e: &TubeError) -> Option<usize> {
    match *e {
        TubeError::NonFinite { point, .. }
        | TubeError::NegativeRadius { point, .. }
        | TubeError::ParentOutOfRange { point, .. }
        | TubeError::Cycle { point } => Some(point),
        _ => None,
    }
}

/// Renders a field from the input for an error message: lossy UTF-8, escaped, at most 40 chars,
/// so a binary file fed to a text parser gives a readable one-line error.
pub(crate) fn show_token(tok: &[u8]) -> String {
    let s = String::from_utf8_lossy(tok);
    let mut out: String = s.chars().take(40).flat_map(char::escape_debug).collect();
    if s.chars().count() > 40 {
        out.push_str("...");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_forms() {
        let e = |loc| FormatError::new("a.swc", loc, ErrorKind::Syntax("bad".into())).to_string();
        assert_eq!(e(Location::None), "a.swc: bad");
        assert_eq!(e(Location::Line(3)), "a.swc:3: bad");
        assert_eq!(e(Location::Offset(16)), "a.swc: byte 16: bad");
        assert_eq!(e(Location::Point(2)), "a.swc: point 2: bad");
    }

    #[test]
    fn tokens_are_escaped_and_cut() {
        assert_eq!(show_token(b"a\tb"), "a\\tb");
        assert_eq!(show_token(&[b'x'; 50]), format!("{}...", "x".repeat(40)));
        assert_eq!(show_token(&[0xff]), "\u{fffd}");
    }
}
