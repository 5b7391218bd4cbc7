//! The scene crate's integration tests, one binary (each test binary links the crate and its
//! dependencies again: one per crate keeps the test build short).

mod brute_force;
mod occlusion;
mod surfaces;
mod transmittance;
