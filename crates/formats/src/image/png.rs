//! 8-bit RGB PNG output, the format every viewer opens.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::{ErrorKind, FormatError, Location};

/// Writes `rgb` (row-major from the top row, 3 bytes per pixel) as an 8-bit RGB PNG.
///
/// Fast compression: renders are written once per frame and PNG's best compression costs far
/// more time than the bytes it saves on noisy images.
pub fn write_png_rgb8(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), FormatError> {
    let name = || path.display().to_string();
    let expected = width as u64 * height as u64 * 3;
    if width == 0 || height == 0 || expected != rgb.len() as u64 {
        let kind = ErrorKind::SizeMismatch {
            expected,
            found: rgb.len() as u64,
        };
        return Err(FormatError::new(name(), Location::None, kind));
    }
    let png_err = |e: png::EncodingError| match e {
        png::EncodingError::IoError(io) => FormatError::io(path, io),
        other => FormatError::new(name(), Location::None, ErrorKind::Png(other.to_string())),
    };
    let file = File::create(path).map_err(|e| FormatError::io(path, e))?;
    let mut out = BufWriter::new(file);
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(png_err)?;
    writer.write_image_data(rgb).map_err(png_err)?;
    writer.finish().map_err(png_err)?;
    out.flush().map_err(|e| FormatError::io(path, e))
}
