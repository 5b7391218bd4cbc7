//! Shared math for gtubes: one `Vec3`, one `Ray`, one `Aabb` and the robust quadratic
//! used by every intersector. No other gtubes crate is a dependency, so every crate can use it.
#![deny(missing_docs)]

mod aabb;
mod quadratic;
mod ray;
mod sphere;
pub mod srgb;
mod store;

pub use aabb::Aabb;
pub use glam::Vec3;
pub use quadratic::solve_quadratic;
pub use ray::Ray;
pub use sphere::Sphere;
pub use store::{crc32, Plain, Store};

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
