//! Library errors as Python exceptions: bad input is a `ValueError` carrying the library's
//! whole message chain (it names the point, the file and line or byte offset, or the option);
//! a file that cannot be opened is an `OSError`.

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::PyErr;

/// The message of `e` and of every source below it, joined by `: `.
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        let m = s.to_string();
        if !msg.contains(&m) {
            msg.push_str(": ");
            msg.push_str(&m);
        }
        src = s.source();
    }
    msg
}

/// A request error (loading, styling, the camera, the settings).
pub fn request(e: gtubes_request::RequestError) -> PyErr {
    if let gtubes_request::RequestError::Format(f) = &e {
        if matches!(f.kind, gtubes_formats::ErrorKind::Io(_)) {
            return PyOSError::new_err(chain(&e));
        }
    }
    PyValueError::new_err(chain(&e))
}

/// A tube set that failed validation (the message names the point).
pub fn tubes(e: gtubes_tubes::TubeError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `ValueError` with `msg`.
pub fn value(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}
