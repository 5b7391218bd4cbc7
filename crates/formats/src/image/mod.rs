//! Writers for rendered images and per-pixel arrays, the choice of image format by extension,
//! and [`staged::Staged`], which checks every output before a render and publishes them all or
//! none.

pub mod exr;
pub mod npy;
pub mod png;
pub mod staged;

use std::path::Path;

use crate::{ErrorKind, FormatError, Location};

/// The format of a rendered image, picked from the output's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// 8-bit sRGB PNG, after exposure and tone mapping.
    Png,
    /// OpenEXR, 32-bit float linear RGB (no tone mapping).
    Exr,
    /// NumPy `.npy`, linear float32 of shape (H, W, 3) (no tone mapping).
    Npy,
}

impl ImageFormat {
    /// The format of `path` by its extension (any case): `.png`, `.exr` or `.npy`; anything
    /// else is [`ErrorKind::UnknownImageFormat`], whose message lists the choices.
    pub fn of(path: &Path) -> Result<ImageFormat, FormatError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        match ext.as_str() {
            "png" => Ok(ImageFormat::Png),
            "exr" => Ok(ImageFormat::Exr),
            "npy" => Ok(ImageFormat::Npy),
            _ => Err(FormatError::new(
                path.display().to_string(),
                Location::None,
                ErrorKind::UnknownImageFormat { extension: ext },
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_by_extension_any_case() {
        assert_eq!(
            ImageFormat::of(Path::new("a/b.PNG")).unwrap(),
            ImageFormat::Png
        );
        assert_eq!(
            ImageFormat::of(Path::new("b.exr")).unwrap(),
            ImageFormat::Exr
        );
        assert_eq!(
            ImageFormat::of(Path::new("b.npy")).unwrap(),
            ImageFormat::Npy
        );
        for bad in ["b.jpg", "b", "b.png.tmp"] {
            let e = ImageFormat::of(Path::new(bad)).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!("{bad}: cannot write image format")),
                "{e}"
            );
            assert!(
                e.contains(".png") && e.contains(".exr") && e.contains(".npy"),
                "{e}"
            );
            assert!(e.contains("--depth") && e.contains("--hdr"), "{e}");
        }
    }
}
