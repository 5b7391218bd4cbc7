//! Display helpers: linear float images to sRGB bytes (the CLI's PNG transfer), and PNG
//! encoding for the notebook (`_repr_png_`).

use gtubes_math::srgb::linear_to_srgb8;
use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray3, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::error;

/// (H, W, 3|4) float linear RGB(A) → uint8 sRGB, as the CLI writes PNGs (values clamped to
/// [0, 1] first; alpha is scaled, not gamma-encoded).
#[pyfunction]
pub fn to_srgb8<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, f32>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let s = image.shape().to_vec();
    if s[2] != 3 && s[2] != 4 {
        return Err(error::value(format!(
            "image: expected shape (H, W, 3) or (H, W, 4), got {s:?}"
        )));
    }
    let v = image.as_array();
    let out = py.detach(|| {
        let mut out = Vec::with_capacity(v.len());
        for row in v.outer_iter() {
            for px in row.outer_iter() {
                for (c, x) in px.iter().enumerate() {
                    out.push(if c == 3 {
                        (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
                    } else {
                        linear_to_srgb8(*x)
                    });
                }
            }
        }
        out
    });
    let a =
        Array3::from_shape_vec((s[0], s[1], s[2]), out).map_err(|e| error::value(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// (H, W, 3|4) uint8 → PNG file bytes.
#[pyfunction]
pub fn encode_png<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
) -> PyResult<Bound<'py, PyBytes>> {
    let s = image.shape().to_vec();
    let color = match s[2] {
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        _ => {
            return Err(error::value(format!(
                "image: expected shape (H, W, 3) or (H, W, 4), got {s:?}"
            )))
        }
    };
    let (h, w) = (
        u32::try_from(s[0]).map_err(|_| error::value("image too tall"))?,
        u32::try_from(s[1]).map_err(|_| error::value("image too wide"))?,
    );
    let data: Vec<u8> = image.as_array().iter().copied().collect();
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w, h);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc
            .write_header()
            .map_err(|e| error::value(format!("PNG: {e}")))?;
        wr.write_image_data(&data)
            .map_err(|e| error::value(format!("PNG: {e}")))?;
    }
    Ok(PyBytes::new(py, &bytes))
}
