//! Synthetic tube scenes: one source for the CLI's built-in demo, the tests and the benchmarks.
//!
//! Everything here is deterministic for a given seed (a small PCG generator of our own, so the
//! scenes never change under a dependency upgrade and reference images stay valid).
//!
//! ```
//! let set = gtubes_gen::demo_neuron(7);
//! let s = set.stats();
//! assert!(s.bifurcations > 10 && s.cones > s.cylinders);
//! ```
#![deny(missing_docs)]

mod neuron;
mod rng;
mod shapes;

pub use neuron::{demo_neuron, demo_neuron_typed, neuron, NeuronParams, NEURITE_TYPES};
pub use rng::Pcg32;
pub use shapes::{branching_polyline, y_branch};

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
