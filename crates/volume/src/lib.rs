//! gtubes-volume: a validated scalar volume beside the tubes.
//!
//! A [`Volume`] is one 3-D grid of scalars, kept in the type the file stored (an 8-bit T1 stays
//! one byte per voxel), with the affine that maps a voxel index to world coordinates. The world
//! frame is the one the tractography readers use: RAS+ millimetres (nibabel's convention), so a
//! tractogram and its image line up with no user work. Voxel centres sit at integer indices:
//! voxel `(i, j, k)` covers `[i − ½, i + ½] × …` in index space.
//!
//! Storage is canonical whatever the file's layout: x fastest, then y, then z, all strides
//! positive (`index = i + nx·(j + ny·k)`). Readers that meet flipped or permuted axes (MRtrix
//! `layout`, NIfTI is always canonical) reorder the voxels once at load.
//!
//! Values are `raw · slope + inter` ([`Volume::value`]); the readers turn "no scaling" (NIfTI
//! `scl_slope` 0, MRtrix without `scaling`) into slope 1, inter 0.
//!
//! # Rendering
//!
//! A [`Medium`] is a volume made ready to render: a [`TransferFunction`] (colour map and
//! piecewise-linear opacity over a value window, opacity as an extinction per world unit,
//! `tf.rs`), the min/max grid for empty-space skipping ([`Macrocells`], `cells.rs`) and the
//! emission–absorption march over a ray segment (`march.rs`). [`Slice`]s are planes through
//! the volume coloured by it (`slice.rs`). The scene crate composes both with any scene.
#![deny(missing_docs)]

#[macro_use]
mod grid;
mod cells;
#[cfg(target_arch = "x86_64")]
mod lanes;
mod march;
mod medium;
mod sample;
mod slice;
mod tf;

pub use cells::{Macrocells, CELL};
pub use grid::{Affine, Volume, VolumeError, Voxels};
pub use march::{MarchQuery, Span};
pub use medium::{Interp, Medium, MediumOptions};
pub use slice::{Slice, SliceColor, SliceError, SliceOpacity, SlicePlane};
pub use tf::{percentile_window, TfError, TransferFunction, TABLE};
