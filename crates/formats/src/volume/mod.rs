//! Volume readers: NIfTI-1/2 (`.nii`, `.nii.gz`), MRtrix `.mif`/`.mih` (and `.mif.gz`), and
//! legacy VTK `STRUCTURED_POINTS`, each into a validated [`Volume`] in RAS+ mm (the frame of
//! the tractography readers, so a tractogram and its image line up).
//!
//! [`load_volume`] reads a path (sniffing the format by its first bytes, gzip first),
//! [`parse_volume`] parses bytes held in memory (tests and fuzzers). A 4-D file holds several
//! volumes along its fourth axis (DWI directions, time); `index` picks one (default 0), and
//! [`split_volume_spec`] splits the CLI's `FILE[:index]`.
//!
//! Memory is bounded by the file: every size a header claims is checked, with overflow-checked
//! arithmetic, against the bytes present before anything is allocated for it. A gzip stream is
//! decompressed only as far as the selected volume needs, and never further than deflate's
//! largest expansion of the compressed bytes allows (a "bomb" whose header claims more is
//! refused before any allocation).

mod gzip;
mod layout;
mod mif;
mod nifti;
mod vtk_points;

use std::path::Path;

use gtubes_volume::Volume;

use crate::{ErrorKind, FormatError, Location};

pub(crate) use gzip::Source;
pub use mif::parse_mif;
pub use nifti::parse_nifti;
pub use vtk_points::parse_vtk_points;

/// The volume formats [`load_volume`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum VolumeFormat {
    /// NIfTI-1 (348-byte header, `n+1`).
    Nifti1,
    /// NIfTI-2 (540-byte header, `n+2`).
    Nifti2,
    /// MRtrix image (`.mif`, or `.mih` with a separate data file).
    Mif,
    /// Legacy VTK `DATASET STRUCTURED_POINTS`.
    VtkStructuredPoints,
}

impl VolumeFormat {
    /// The name `gtubes info` prints.
    pub fn name(self) -> &'static str {
        match self {
            VolumeFormat::Nifti1 => "NIfTI-1",
            VolumeFormat::Nifti2 => "NIfTI-2",
            VolumeFormat::Mif => "MRtrix image",
            VolumeFormat::VtkStructuredPoints => "VTK STRUCTURED_POINTS",
        }
    }
}

/// Where a volume's index → world affine came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum AffineSource {
    /// NIfTI `srow_*` (sform_code > 0).
    Sform,
    /// NIfTI quaternion (qform_code > 0, sform_code 0).
    Qform,
    /// NIfTI with both codes 0: nibabel's fallback, `diag(−dx, dy, dz)` centred on the grid.
    Pixdim,
    /// MRtrix `transform` · diag(`vox`).
    Transform,
    /// VTK `ORIGIN` + `SPACING` (axis-aligned, no flip).
    OriginSpacing,
}

impl AffineSource {
    /// The name `gtubes info` prints.
    pub fn name(self) -> &'static str {
        match self {
            AffineSource::Sform => "sform",
            AffineSource::Qform => "qform",
            AffineSource::Pixdim => "pixdim (no sform or qform)",
            AffineSource::Transform => "transform",
            AffineSource::OriginSpacing => "origin + spacing",
        }
    }
}

/// A volume file's contents: the validated volume and the header facts `gtubes info` shows.
#[derive(Clone, Debug)]
pub struct LoadedVolume {
    /// The selected 3-D volume, in RAS+ mm.
    pub volume: Volume,
    /// The file's format.
    pub format: VolumeFormat,
    /// True when the file was gzip-compressed.
    pub gzip: bool,
    /// Volumes along the fourth axis (1 for a 3-D file).
    pub count: usize,
    /// The volume loaded (`0..count`).
    pub index: usize,
    /// The stored type as the file named it, with its byte order where it has one
    /// (`int16 big-endian`, `Float32LE`, `unsigned_char`).
    pub stored_type: String,
    /// Where the affine came from.
    pub affine_source: AffineSource,
    /// A name the file gave its data (VTK `SCALARS` name, NIfTI `intent_name` or `descrip`),
    /// empty when none.
    pub description: String,
    /// Oddities that did not stop the load, each prefixed with the file name.
    pub warnings: Vec<String>,
}

/// Reads a volume file, picking the reader by its first bytes (after gunzipping): NIfTI-1/2 by
/// `sizeof_hdr` and magic, `mrtrix image`, `# vtk`; a `.mih` header's separate data file is
/// read from beside it. `index` picks a volume of a 4-D file (`None`: the first).
pub fn load_volume(path: &Path, index: Option<usize>) -> Result<LoadedVolume, FormatError> {
    let name = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|e| FormatError::io(path, e))?;
    if !meta.is_file() {
        return Err(FormatError::new(name, Location::None, ErrorKind::NotAFile));
    }
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, e))?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let open = |file: &str, need: u64| -> Result<Vec<u8>, FormatError> {
        let p = dir.join(file);
        let shown = p.display().to_string();
        let meta = std::fs::metadata(&p).map_err(|e| FormatError::io(&p, e))?;
        if meta.len() < need {
            let kind = ErrorKind::Truncated {
                expected: need,
                found: meta.len(),
            };
            return Err(FormatError::new(shown, Location::None, kind));
        }
        std::fs::read(&p).map_err(|e| FormatError::io(&p, e))
    };
    parse_with(&name, &bytes, index, &open)
}

/// Parses a volume file held in memory (any format [`load_volume`] reads). A `.mih` header,
/// whose data lie in another file, is refused: use [`load_volume`] for those.
pub fn parse_volume(
    name: &str,
    bytes: &[u8],
    index: Option<usize>,
) -> Result<LoadedVolume, FormatError> {
    let open = |file: &str, _need: u64| -> Result<Vec<u8>, FormatError> {
        let msg = format!(
            "the data are in a separate file `{file}`, which a parse from memory cannot open"
        );
        Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::BadHeader(msg),
        ))
    };
    parse_with(name, bytes, index, &open)
}

/// Opens a data file named by a header (`.mih`): the name as written, and the bytes the
/// header needs from it (checked against its length before it is read).
pub(crate) type OpenData<'a> = dyn Fn(&str, u64) -> Result<Vec<u8>, FormatError> + 'a;

fn parse_with(
    name: &str,
    bytes: &[u8],
    index: Option<usize>,
    open: &OpenData<'_>,
) -> Result<LoadedVolume, FormatError> {
    let mut src = Source::new(name, bytes);
    let gzip = src.is_gzip();
    let head = src.ensure(540)?;
    if nifti::is_nifti(head) {
        return nifti::read(&mut src, index);
    }
    if head.starts_with(b"mrtrix image") {
        return mif::read(&mut src, index, open);
    }
    if head.len() >= 5 && head[..5].eq_ignore_ascii_case(b"# vtk") {
        if gzip {
            let msg = "a gzip-compressed VTK file: decompress it first".to_string();
            return Err(FormatError::new(
                name,
                Location::None,
                ErrorKind::BadHeader(msg),
            ));
        }
        return vtk_points::parse_vtk_points(name, bytes, index);
    }
    let what = if gzip {
        "a gzip stream that holds no NIfTI-1/2 or MRtrix image"
    } else {
        "not a NIfTI-1/2, MRtrix .mif/.mih or VTK STRUCTURED_POINTS volume"
    };
    Err(FormatError::new(
        name,
        Location::Offset(0),
        ErrorKind::BadMagic { format: what },
    ))
}

/// Whether a file's first bytes (up to 64 KiB is plenty) are those of a volume this module
/// reads: a NIfTI-1/2 header, `mrtrix image`, or a legacy VTK file whose `DATASET` is
/// `STRUCTURED_POINTS`; gzip streams are looked into.
pub fn is_volume(head: &[u8]) -> bool {
    let mut src = Source::new("", head);
    let gzip = src.is_gzip();
    let Ok(h) = src.ensure(540) else {
        return false;
    };
    if nifti::is_nifti(h) || h.starts_with(b"mrtrix image") {
        return true;
    }
    if gzip || !(h.len() >= 5 && h[..5].eq_ignore_ascii_case(b"# vtk")) {
        return false;
    }
    head.split(|&b| b == b'\n').take(8).any(|l| {
        let mut w = l
            .split(|c| c.is_ascii_whitespace())
            .filter(|w| !w.is_empty());
        w.next().is_some_and(|k| k.eq_ignore_ascii_case(b"DATASET"))
            && w.next()
                .is_some_and(|k| k.eq_ignore_ascii_case(b"STRUCTURED_POINTS"))
    })
}

/// [`is_volume`] on the first 64 KiB of the file at `path` (false when it cannot be read).
pub fn is_volume_file(path: &Path) -> bool {
    use std::io::Read;
    let Ok(f) = std::fs::File::open(path) else {
        return false;
    };
    let mut head = Vec::new();
    if f.take(1 << 16).read_to_end(&mut head).is_err() {
        return false;
    }
    is_volume(&head)
}

/// Splits the CLI's `FILE[:index]`: a trailing `:N` (decimal digits only) is a volume index.
/// `a.nii.gz:3` → (`a.nii.gz`, Some(3)); `a.nii.gz` → (`a.nii.gz`, None). A path that itself
/// ends in `:digits` is given as `path:digits:0`.
pub fn split_volume_spec(spec: &str) -> (&str, Option<usize>) {
    if let Some((file, tail)) = spec.rsplit_once(':') {
        if !file.is_empty() && !tail.is_empty() && tail.bytes().all(|b| b.is_ascii_digit()) {
            if let Ok(i) = tail.parse::<usize>() {
                return (file, Some(i));
            }
        }
    }
    (spec, None)
}

/// The selected volume of `count`, or the error that `index` is out of range.
pub(crate) fn pick(name: &str, index: Option<usize>, count: usize) -> Result<usize, FormatError> {
    let i = index.unwrap_or(0);
    if i >= count {
        return Err(FormatError::new(
            name,
            Location::None,
            ErrorKind::VolumeIndex { index: i, count },
        ));
    }
    Ok(i)
}

/// Wraps [`Volume::new`]'s refusal as a format error of `name`.
pub(crate) fn volume_error(name: &str, e: gtubes_volume::VolumeError) -> FormatError {
    FormatError::new(name, Location::None, ErrorKind::BadHeader(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_split_at_a_trailing_index() {
        assert_eq!(split_volume_spec("a.nii.gz:3"), ("a.nii.gz", Some(3)));
        assert_eq!(split_volume_spec("a.nii.gz"), ("a.nii.gz", None));
        assert_eq!(split_volume_spec("dir:x/a.mif"), ("dir:x/a.mif", None));
        assert_eq!(split_volume_spec("a:12:0"), ("a:12", Some(0)));
        assert_eq!(split_volume_spec(":3"), (":3", None));
        assert_eq!(split_volume_spec("a.nii:"), ("a.nii:", None));
    }

    #[test]
    fn unknown_bytes_are_refused() {
        let e = parse_volume("x.bin", b"hello world", None).unwrap_err();
        assert!(e.to_string().starts_with("x.bin: byte 0: bad magic"), "{e}");
        let e = parse_volume("x.bin", b"", None).unwrap_err();
        assert!(e.to_string().contains("not a NIfTI"), "{e}");
    }
}
