//! Input parsers and image/array writers for gtubes.
//!
//! Readers turn a file into a validated [`TubeSet`] plus what the file said besides geometry
//! ([`Loaded`]): SWC neuron morphologies ([`parse_swc`]) and the peer benchmarks' binary
//! `.tubes` and text `.txt` point lists ([`parse_tubes_bin`], [`parse_tubes_txt`]); [`load`] picks
//! one by extension and magic. Writers save renders: 8-bit RGB PNG ([`write_png_rgb8`]) and
//! NumPy `.npy` float arrays for depth and other AOVs ([`write_npy_f32`]).
//!
//! Every parser takes `&[u8]`, so tests and fuzzers need no files. Every failure is a
//! [`FormatError`] naming the file and the line, byte or point; parsers never panic on input.
//! Oddities that do not stop a load (a parent id that no sample has) come back as warnings,
//! so no data is dropped silently.
//!
//! ```
//! let swc = b"# id type x y z r parent\n1 1 0 0 0 1 -1\n2 3 0 5 0 0.5 1\n3 3 0 9 0 0.25 7\n";
//! let loaded = gtubes_formats::parse_swc("cell.swc", swc).unwrap();
//! let stats = loaded.tubes.stats();
//! assert_eq!((stats.points, stats.links, stats.roots), (3, 1, 2));
//! assert_eq!(loaded.point_type, [1, 3, 3]);
//! assert_eq!(
//!     loaded.warnings,
//!     ["cell.swc:4: parent 7 of sample 3 does not exist; the sample starts a new tree"]
//! );
//!
//! let err = gtubes_formats::parse_swc("bad.swc", b"1 1 0 0 zero 1 -1\n").unwrap_err();
//! assert_eq!(err.to_string(), "bad.swc:1: column 5 (z): expected a number, found `zero`");
//! ```
#![deny(missing_docs)]

mod error;
mod image;
mod number;
mod peer;
mod sniff;
mod swc;
mod text;

pub use error::{ErrorKind, FormatError, Location};
pub use image::npy::{read_npy_f32, write_npy_f32};
pub use image::png::write_png_rgb8;
pub use peer::{parse_tubes_bin, parse_tubes_txt, TUBES_MAGIC};
pub use sniff::{load, Format};
pub use swc::parse_swc;

use gtubes_tubes::TubeSet;

/// A file's contents: the validated geometry and what else the file said.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The control points and their links, validated.
    pub tubes: TubeSet,
    /// The SWC type column (soma 1, axon 2, dendrite 3, apical 4, custom 5+), one per point in
    /// the order of `tubes.points`; empty for formats without one.
    pub point_type: Vec<i32>,
    /// Problems that did not stop the load, each already prefixed with `FILE:LINE:`.
    pub warnings: Vec<String>,
}

/// The README's examples, compiled and run as doctests so they cannot go stale.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
