//! Picking a parser for a path: by magic bytes first, then by extension.
//!
//! Magic: `\x89GTUBES\n` (.gtubes, memory-mapped), `TUBEPTS1` (.tubes), `TRACK` (.trk), `mrtrix tracks` (.tck), `PK` (a zip: TRX),
//! `# vtk` (legacy VTK). Text formats without magic (SWC, peer .txt) go by extension.

use std::path::Path;

use crate::peer::TUBES_MAGIC;
use crate::{
    parse_native, parse_swc, parse_tck, parse_trk, parse_trx, parse_tubes_bin, parse_tubes_txt,
    parse_vtk, ErrorKind, FormatError, Loaded, Location,
};

/// The input formats [`load`] knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Format {
    /// gtubes' native binary format (`.gtubes`).
    Native,
    /// SWC morphology (`.swc`).
    Swc,
    /// Peer binary point list (`.tubes`).
    TubesBin,
    /// Peer text point list (`.txt`).
    TubesTxt,
    /// TrackVis streamlines (`.trk`).
    Trk,
    /// MRtrix streamlines (`.tck`).
    Tck,
    /// TRX streamlines (`.trx`, a zip archive).
    Trx,
    /// Legacy VTK polydata (`.vtk`).
    Vtk,
}

impl Format {
    /// The format a file name's extension names (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "gtubes" => Some(Format::Native),
            "swc" => Some(Format::Swc),
            "tubes" => Some(Format::TubesBin),
            "txt" => Some(Format::TubesTxt),
            "trk" => Some(Format::Trk),
            "tck" => Some(Format::Tck),
            "trx" => Some(Format::Trx),
            "vtk" => Some(Format::Vtk),
            _ => None,
        }
    }

    /// The format a file's first bytes announce, if they announce one.
    pub fn from_magic(bytes: &[u8]) -> Option<Format> {
        let head = &bytes[..bytes.len().min(64)];
        if head.starts_with(crate::NATIVE_MAGIC) {
            Some(Format::Native)
        } else if head.starts_with(TUBES_MAGIC) {
            Some(Format::TubesBin)
        } else if head.starts_with(b"TRACK") {
            Some(Format::Trk)
        } else if head.starts_with(b"mrtrix tracks") {
            Some(Format::Tck)
        } else if head.starts_with(b"PK\x03\x04") || head.starts_with(b"PK\x05\x06") {
            Some(Format::Trx)
        } else if head.len() >= 5 && head[..5].eq_ignore_ascii_case(b"# vtk") {
            Some(Format::Vtk)
        } else {
            None
        }
    }
}

/// Reads and parses a file, choosing the parser by its magic bytes ([`Format::from_magic`]),
/// then by extension (`.gtubes`, `.swc`, `.trk`, `.tck`, `.trx`, `.vtk`, `.tubes`, `.txt`).
///
/// A `.gtubes` file is memory-mapped rather than read, so its arrays are copied once, from the
/// page cache straight into the [`TubeSet`](gtubes_tubes::TubeSet).
///
/// Magic wins over the name, since a file that starts with one format's magic can never be
/// valid input of another. Directories, missing files and unknown formats are errors naming
/// the path, and so is a file without a single control point ([`ErrorKind::Empty`]: "0
/// streamlines" for the streamline formats, "no control points" for the others), which every
/// command would otherwise draw as an empty image.
pub fn load(path: &Path) -> Result<Loaded, FormatError> {
    let loaded = load_any(path)?;
    if loaded.tubes.points().is_empty() {
        let streamlines = loaded.radius_is_default
            || matches!(
                Format::from_path(path),
                Some(Format::Trk | Format::Tck | Format::Trx | Format::Vtk)
            );
        let msg = if streamlines {
            "0 streamlines: the file holds no line with a point, so there is nothing to draw"
        } else {
            "no control points: the file holds no sample, so there is nothing to draw"
        };
        let name = path.display().to_string();
        return Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::Empty(msg.into()),
        ));
    }
    Ok(loaded)
}

/// [`load`], except that a valid file without points loads (as empty data) instead of
/// failing.
pub fn load_any(path: &Path) -> Result<Loaded, FormatError> {
    let name = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|e| FormatError::io(path, e))?;
    if !meta.is_file() {
        return Err(FormatError::new(name, Location::None, ErrorKind::NotAFile));
    }
    if let Some(loaded) = crate::native::map::load_if_native(path, &name)? {
        return Ok(loaded);
    }
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    match Format::from_magic(&bytes).or_else(|| Format::from_path(path)) {
        Some(Format::Native) => parse_native(&name, &bytes),
        Some(Format::Swc) => parse_swc(&name, &bytes),
        Some(Format::TubesBin) => parse_tubes_bin(&name, &bytes),
        Some(Format::TubesTxt) => parse_tubes_txt(&name, &bytes),
        Some(Format::Trk) => parse_trk(&name, &bytes),
        Some(Format::Tck) => parse_tck(&name, &bytes),
        Some(Format::Trx) => parse_trx(&name, &bytes),
        Some(Format::Vtk) => parse_vtk(&name, &bytes),
        None => {
            let extension = path.extension().map(|e| e.to_string_lossy().into_owned());
            let kind = ErrorKind::UnknownFormat {
                extension: extension.unwrap_or_default(),
            };
            Err(FormatError::new(name, Location::None, kind))
        }
    }
}
