//! Property tests of gtubes-geom against independent references: the hull-distance oracle
//! (`distance.rs`), an f64 analytic cylinder, and translated copies of the same scene.
//! Fixed seeds throughout, so a failure reproduces exactly.

mod bounds;
mod brute_force;
mod common;
mod cylinder;
mod far;
mod intervals;
mod normals;
mod tangency;
mod wide;
