//! `gtubes._gtubes`: the extension module of the `gtubes` Python package.
//!
//! numpy arrays become a validated [`TubeSet`](gtubes_tubes::TubeSet) (one copy, no Python
//! loop: [`tubes`]); keyword arguments become the same typed request the command line builds
//! ([`options`] → `gtubes_request::{StyleOverrides, Overrides}`); a scene is loaded, styled and
//! merged by `gtubes_request::Request::load_given` and rendered by the same renderers as the
//! CLI, with the GIL released and Ctrl+C checked while it runs ([`run`]). The pure-Python
//! package around it (`python/gtubes/`) adds the converters and the notebook display.
//!
//! Errors: bad input raises `ValueError` with the library's message (which names the point,
//! the file and line, or the option); a panic in Rust is caught by PyO3 at the boundary (or
//! joined from the render thread) and raised, never a crash.

mod camera;
mod error;
mod image;
mod options;
mod run;
mod scene;
mod tubes;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _gtubes(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<tubes::Tubes>()?;
    m.add_class::<camera::Camera>()?;
    m.add_class::<scene::Scene>()?;
    m.add_function(wrap_pyfunction!(tubes::load, m)?)?;
    m.add_function(wrap_pyfunction!(image::to_srgb8, m)?)?;
    m.add_function(wrap_pyfunction!(image::encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(options::option_names, m)?)?;
    Ok(())
}
