//! gtubes-render (in progress)
