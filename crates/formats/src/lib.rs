//! gtubes-formats (in progress)
