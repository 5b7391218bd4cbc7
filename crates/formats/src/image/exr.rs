//! OpenEXR output of linear HDR renders (scene-referred radiance, no tone mapping), the format
//! compositors, denoisers and image viewers (tev, Blender, Nuke, OpenImageIO) read. Written with
//! the pure-Rust `exr` crate: one scan-line RGB layer of 32-bit floats, channels `R`, `G`, `B`.

use std::path::Path;

use crate::{ErrorKind, FormatError, Location};

/// Writes `rgb` (row-major from the top row, 3 linear floats per pixel) as a 32-bit float
/// RGB OpenEXR file.
pub fn write_exr_rgb_f32(
    path: &Path,
    width: u32,
    height: u32,
    rgb: &[f32],
) -> Result<(), FormatError> {
    let name = || path.display().to_string();
    let expected = width as u64 * height as u64 * 3;
    if width == 0 || height == 0 || expected != rgb.len() as u64 {
        let kind = ErrorKind::SizeMismatch {
            expected,
            found: rgb.len() as u64,
        };
        return Err(FormatError::new(name(), Location::None, kind));
    }
    let w = width as usize;
    exr::prelude::write_rgb_file(path, w, height as usize, |x, y| {
        let o = 3 * (y * w + x);
        (rgb[o], rgb[o + 1], rgb[o + 2])
    })
    .map_err(|e| match e {
        exr::error::Error::Io(io) => FormatError::io(path, io),
        other => FormatError::new(
            name(),
            Location::None,
            ErrorKind::CannotWrite(format!("OpenEXR: {other}")),
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_the_exr_reader() {
        let dir = std::env::temp_dir().join(format!("gtubes-exr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.exr");
        let (w, h) = (5u32, 3u32);
        let rgb: Vec<f32> = (0..w * h * 3).map(|i| i as f32 * 0.37 + 1e-3).collect();
        write_exr_rgb_f32(&path, w, h, &rgb).unwrap();
        let img = exr::prelude::read_first_rgba_layer_from_file(
            &path,
            |res, _| vec![[0f32; 3]; res.width() * res.height()],
            move |px: &mut Vec<[f32; 3]>, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * w as usize + pos.x()] = [r, g, b];
            },
        )
        .unwrap();
        let back: Vec<f32> = img.layer_data.channel_data.pixels.concat();
        assert_eq!(back, rgb, "32-bit float channels are exact");
        assert!(write_exr_rgb_f32(&path, w, h, &rgb[3..]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
