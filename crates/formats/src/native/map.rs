//! Opening a `.gtubes` file by memory-mapping it: the arrays go from the page cache straight
//! into the [`Loaded`], with no intermediate `Vec<u8>` (one copy of the data instead of two).

use std::fs::File;
use std::io::Read;
use std::path::Path;

use super::{parse_native, NATIVE_MAGIC};
use crate::{FormatError, Loaded};

/// Loads `path` if it starts with [`NATIVE_MAGIC`]; `Ok(None)` for any other file (the caller
/// then reads it the usual way). Falls back to reading the file when it cannot be mapped (a
/// file system without `mmap`).
pub(crate) fn load_if_native(path: &Path, name: &str) -> Result<Option<Loaded>, FormatError> {
    let mut file = File::open(path).map_err(|e| FormatError::io(path, e))?;
    let mut head = [0u8; 8];
    if file.read_exact(&mut head).is_err() || &head != NATIVE_MAGIC {
        return Ok(None);
    }
    // SAFETY: the map is read-only and lives only for this parse. Another process truncating
    // or rewriting the file during the parse is the one hazard of reading by `mmap` (a SIGBUS
    // or torn values), accepted here as ripgrep accepts it: gtubes never writes a file in
    // place (`save` renames a complete temporary file over the target), so its own
    // conversions cannot cause it.
    let map = unsafe { memmap2::MmapOptions::new().populate().map(&file) };
    match map {
        Ok(map) => {
            #[cfg(unix)]
            let _ = map.advise(memmap2::Advice::Sequential);
            parse_native(name, &map).map(Some)
        }
        Err(_) => {
            let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
            parse_native(name, &bytes).map(Some)
        }
    }
}
