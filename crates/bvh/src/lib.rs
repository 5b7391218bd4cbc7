//! gtubes-bvh (in progress)
