//! gtubes-geom (in progress)
