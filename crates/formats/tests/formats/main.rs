//! The formats crate's integration tests, one binary (each test binary links the crate and its
//! dependencies again: one per crate keeps the test build short). `mutations.rs` stays a binary
//! of its own: its counting allocator must see one parse at a time.

mod convert;
mod errors;
mod images;
mod index;
mod meshes;
mod real_files;
mod streamed;
mod streamline_write;
mod streamlines;
mod volumes;
