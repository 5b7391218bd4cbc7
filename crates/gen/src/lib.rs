//! gtubes-gen (in progress)
