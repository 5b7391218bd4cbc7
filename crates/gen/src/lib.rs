//! Synthetic tube scenes: one source for the CLI's built-in demo, `gtubes generate`,
//! `gtubes assemble`, the tests and the benchmarks.
//!
//! - [`demo_neuron`], [`y_branch`], [`branching_polyline`]: small fixed scenes.
//! - [`flow_lines`]: RK4 streamlines and pathlines through Crawfis's tornado, the ABC flow and
//!   the double gyre, radius by speed ([`flow`], formulas in [`field`]).
//! - [`dti_bundle`]: a dense fanning fibre bundle with an `fa` attribute (transparency scenes).
//! - [`flow_lines_stream`], [`dti_bundle_stream`]: the same lines piece by piece, for output
//!   too large to hold (`gtubes generate -o X.gtubes`).
//! - [`assemble`]: randomly placed and rotated copies of base neurons (the evaluation's
//!   neuron-assembly tool), with [`density_box`] to keep density constant as the count grows.
//!
//! Everything is deterministic for a given seed (a small PCG generator of our own, so the
//! scenes never change under a dependency upgrade and reference images stay valid), and the
//! large generators give identical output for any number of rayon threads.
//!
//! ```
//! let set = gtubes_gen::demo_neuron(7);
//! let s = set.stats();
//! assert!(s.bifurcations > 10 && s.cones > s.cylinders);
//! ```
#![deny(missing_docs)]

mod assemble;
mod bundle;
mod error;
pub mod field;
pub mod flow;
mod lines;
mod neuron;
mod rng;
mod shapes;
mod stream;

pub use assemble::{
    assemble, assemble_stream, assemble_typed, density_box, Assembly, AssemblyPiece, Base,
    Placement, StreamPlan,
};
pub use bundle::{dti_bundle, BundleParams};
pub use error::GenError;
pub use flow::{flow_lines, flow_lines_in, Field, FlowParams, RadiusRule};
pub use lines::Generated;
pub use neuron::{demo_neuron, demo_neuron_typed, neuron, NeuronParams, NEURITE_TYPES};
pub use rng::Pcg32;
pub use shapes::{branching_polyline, y_branch};
pub use stream::{dti_bundle_stream, flow_lines_stream, GenPiece, GenPlan};

/// Runs the README's usage example as a doctest, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
