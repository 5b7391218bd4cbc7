//! Picking a parser for a path: by extension, with the `.tubes` magic as a cross-check.

use std::path::Path;

use crate::peer::TUBES_MAGIC;
use crate::{
    parse_swc, parse_tubes_bin, parse_tubes_txt, ErrorKind, FormatError, Loaded, Location,
};

/// The input formats [`load`] knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Format {
    /// SWC morphology (`.swc`).
    Swc,
    /// Peer binary point list (`.tubes`).
    TubesBin,
    /// Peer text point list (`.txt`).
    TubesTxt,
}

impl Format {
    /// The format a file name's extension names (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "swc" => Some(Format::Swc),
            "tubes" => Some(Format::TubesBin),
            "txt" => Some(Format::TubesTxt),
            _ => None,
        }
    }
}

/// Reads and parses a file, choosing the parser by extension (`.swc`, `.tubes`, `.txt`).
///
/// A file that starts with the `.tubes` magic is read as `.tubes` whatever its name, since a
/// binary file can never be valid text input. Directories, missing files and unknown
/// extensions are errors naming the path.
pub fn load(path: &Path) -> Result<Loaded, FormatError> {
    let name = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|e| FormatError::io(path, e))?;
    if !meta.is_file() {
        return Err(FormatError::new(name, Location::None, ErrorKind::NotAFile));
    }
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    if bytes.starts_with(TUBES_MAGIC) {
        return parse_tubes_bin(&name, &bytes);
    }
    match Format::from_path(path) {
        Some(Format::Swc) => parse_swc(&name, &bytes),
        Some(Format::TubesBin) => parse_tubes_bin(&name, &bytes),
        Some(Format::TubesTxt) => parse_tubes_txt(&name, &bytes),
        None => {
            let extension = path.extension().map(|e| e.to_string_lossy().into_owned());
            let kind = ErrorKind::UnknownFormat {
                extension: extension.unwrap_or_default(),
            };
            Err(FormatError::new(name, Location::None, kind))
        }
    }
}
