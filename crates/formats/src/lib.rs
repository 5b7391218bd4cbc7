//! Input parsers and image/array writers for gtubes.
//!
//! Readers turn a file into a validated [`TubeSet`] plus what the file said besides geometry
//! ([`Loaded`]): SWC neuron morphologies ([`parse_swc`]), the peer benchmarks' binary
//! `.tubes` and text `.txt` point lists ([`parse_tubes_bin`], [`parse_tubes_txt`]), and the
//! streamline formats of tractography and flow visualisation: TrackVis `.trk` ([`parse_trk`]),
//! MRtrix `.tck` ([`parse_tck`]), TRX ([`parse_trx`]) and legacy VTK polydata ([`parse_vtk`]),
//! and gtubes' own memory-mappable `.gtubes` ([`parse_native`], `docs/native-format.md`).
//! [`load`] picks one by magic bytes, then by extension (and refuses a file with no control
//! point). [`save`] writes a [`Loaded`] as `.gtubes`, SWC, VTK, `.tubes`, TrackVis `.trk`,
//! MRtrix `.tck` or TRX (by extension; [`save_warnings`] says what a format cannot keep; the
//! [`Header`] of a streamline input is kept in [`Loaded::header`] for its writer). Writers save renders: 8-bit RGB PNG ([`write_png_rgb8`]) and
//! NumPy `.npy` float arrays for depth and other AOVs ([`write_npy_f32`]).
//!
//! Volumes (NIfTI-1/2, MRtrix `.mif`/`.mih`, VTK `STRUCTURED_POINTS`) are read by
//! [`load_volume`] / [`parse_volume`] into a validated `gtubes_volume::Volume` in the same
//! RAS+ mm frame as the streamline readers ([`LoadedVolume`] adds the header facts).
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

mod bytes;
mod error;
mod header;
mod image;
mod lines;
pub mod mesh;
mod native;
mod number;
mod orient;
mod peer;
mod sniff;
mod streamed;
mod swc;
mod tck;
mod text;
mod trk;
mod trx;
mod volume;
mod vtk;
mod write;

pub use error::{ErrorKind, FormatError, Location};
pub use header::{Header, TckHeader, TrkHeader, TrxHeader};
pub use image::exr::write_exr_rgb_f32;
pub use image::npy::{read_npy_f32, write_npy_f32};
pub use image::png::write_png_rgb8;
pub use image::staged::Staged;
pub use image::ImageFormat;
pub use mesh::{load_mesh, parse_mesh, MeshData, MeshFormat};
#[doc(hidden)]
pub use native::reseal_native;
pub use native::{outline_runs, NativeIndex, NativePart, OUTLINE_SPHERES};
pub use native::{parse_native, NATIVE_MAGIC};
pub use native::{MappedAttribute, MappedColors, MappedNative};
pub use native::{NativeStream, StreamLayout, StreamPiece};
pub use peer::{parse_tubes_bin, parse_tubes_txt, TUBES_MAGIC};
pub use sniff::{load, load_any, Format};
pub use streamed::{names_a_radius, widen, AttributeSummary, PointRule, Streamed, StreamedInput};
pub use swc::parse_swc;
pub use tck::parse_tck;
pub use trk::parse_trk;
pub use trx::parse_trx;
pub use volume::{
    is_volume, is_volume_file, load_volume, parse_mif, parse_nifti, parse_volume, parse_vtk_points,
    split_volume_spec, AffineSource, LoadedVolume, VolumeFormat,
};
pub use vtk::parse_vtk;
pub use write::{save, save_warnings};

use gtubes_tubes::TubeSet;

/// A file's contents: the validated geometry and what else the file said.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The control points and their links, validated.
    pub tubes: TubeSet,
    /// The SWC type column (soma 1, axon 2, dendrite 3, apical 4, custom 5+), one per point in
    /// the order of `tubes.points()`; empty for formats without one.
    pub point_type: Vec<i32>,
    /// Problems that did not stop the load, each already prefixed with `FILE:LINE:`.
    pub warnings: Vec<String>,
    /// Index in `tubes.points()` of the first point of each line (streamline) or tree: exactly
    /// the roots (points without a predecessor), in increasing order. Per-line attributes are
    /// indexed by position in this list.
    pub lines: Vec<u32>,
    /// Extra per-point or per-line values the file carried (TrackVis scalars and properties,
    /// TRX `dpv`/`dps`, VTK `POINT_DATA`/`CELL_DATA`), in file order.
    pub attributes: Vec<Attribute>,
    /// True when the file gave no radii and every point got the reader's default: one tenth of
    /// the median step between consecutive points (1.0 when no step is longer than zero).
    /// Streamline formats set this; the caller may override the radius (`--radius R`).
    pub radius_is_default: bool,
    /// The `.trk`, `.tck` or TRX header the data came with (`None` for other formats and for
    /// data made in memory). The writers of those formats give it back, so a file converted
    /// and converted back keeps its reference volume and affine.
    pub header: Option<Header>,
}

/// Whether an [`Attribute`] has a value per point or per line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Per {
    /// One tuple per point of `Loaded::tubes`, in point order.
    Point,
    /// One tuple per line, in the order of [`Loaded::lines`].
    Line,
}

/// A named array of values attached to points or lines, converted to `f32`.
#[derive(Clone, Debug, PartialEq)]
pub struct Attribute {
    /// The name the file gave (`fa`, `colors`, `mean_curvature`, ...).
    pub name: String,
    /// What one tuple belongs to.
    pub per: Per,
    /// Values per tuple (1 for a scalar, 3 for a colour or vector), always >= 1.
    pub components: usize,
    /// `components` values per point or line, tuple after tuple: its length is `components`
    /// times the number of points or of lines.
    pub values: Vec<f32>,
}

impl Attribute {
    /// The smallest and largest finite value over all components; `None` when there is none.
    pub fn range(&self) -> Option<(f32, f32)> {
        let mut r = None;
        self.values.iter().for_each(|&v| widen(&mut r, v));
        r
    }
}

impl Loaded {
    /// The smallest and largest finite value of each attribute (over all its components), in
    /// the order of [`Loaded::attributes`]; `None` for an attribute without a finite value.
    pub fn attribute_ranges(&self) -> Vec<Option<(f32, f32)>> {
        self.attributes.iter().map(Attribute::range).collect()
    }

    /// The attribute called `name`, if the file had one.
    pub fn attribute(&self, name: &str) -> Option<&Attribute> {
        self.attributes.iter().find(|a| a.name == name)
    }

    /// Wraps a tube set made in memory (a generator, a test) as if it had been loaded.
    pub fn from_tubes(tubes: TubeSet) -> Loaded {
        Loaded::plain(tubes, Vec::new(), Vec::new())
    }

    /// A loaded tree set without attributes: `lines` is filled from the roots.
    pub(crate) fn plain(tubes: TubeSet, point_type: Vec<i32>, warnings: Vec<String>) -> Loaded {
        let lines = tubes
            .parent()
            .iter()
            .enumerate()
            .filter(|(_, &p)| p == gtubes_tubes::NO_PARENT)
            .map(|(i, _)| i as u32)
            .collect();
        Loaded {
            tubes,
            point_type,
            warnings,
            lines,
            attributes: Vec::new(),
            radius_is_default: false,
            header: None,
        }
    }
}

/// The README's examples, compiled and run as doctests so they cannot go stale.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
