//! The render crate's integration tests, one binary (each test binary links the crate and its
//! dependencies again: one per crate keeps the test build short).

mod antialias;
mod materials;
mod shading;
mod transparency;
mod volume;
