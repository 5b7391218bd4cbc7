//! gtubes-scene (in progress)
