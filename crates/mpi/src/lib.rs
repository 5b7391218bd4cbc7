//! gtubes over MPI, for clusters (`mpirun -n P gtubes render ...`, Slurm's `srun`).
//!
//! * [`Cluster`]: MPI owned by one communication thread. With Open MPI a communicator is a
//!   pointer that Rust may not share across threads (rsmpi's handles are `!Send`), and MPI
//!   collectives may not run concurrently on one communicator anyway, so every call of the
//!   render threads goes to that thread over a channel and waits for its answer (the design of
//!   OSPRay's messaging layer).
//! * Image-parallel ([`render_image`]): every rank holds the whole scene and renders the bands
//!   of [`TILE`](gtubes_render::renderer::TILE) rows with `band % P == rank` (static round
//!   robin); rank 0 gathers them. Every pixel depends on its position, sample index and seed
//!   only, so the image is the single-process image bit for bit, any renderer, transparency
//!   included.
//! * Data-parallel ([`Bricks`], [`Clipped`], [`render_data`]): the links are split into P
//!   convex, disjoint boxes by k-d splits balanced by link count; a rank keeps the links whose
//!   box meets its brick (ghost copies across faces) and sees only the part of each ray inside
//!   its brick: the nearest hit there (opaque), or the union's exterior surfaces with `t` in
//!   the brick's interval `[t0, t1)` (transparent; the faces are no surfaces). Each rank
//!   renders on a black background; its covered pixels are fragments (premultiplied colour,
//!   alpha, depth of the first surface, normal, albedo) that are blended "over" in depth order,
//!   which is the bricks' order along the ray, then over the background once. Opaque ray
//!   casting is exact (bit for bit); transparent ray casting agrees within `T_MIN` of white
//!   per channel (module `fragments`: each rank stops at its own transmittance floor, the
//!   blend at the pixel's). The fragments are composited by direct send ([`Compositing`]:
//!   each rank sends each band of pixels' fragments to the band's owner, which blends them
//!   and sends the finished pixels to rank 0) or by a gather at rank 0. Opaque scivis is exact
//!   too: a rank's ghosts also hold every link its shadow and AO rays can meet
//!   ([`secondary_reach`], [`Bricks::ghosts_reaching`]) and those rays trace them unclipped
//!   ([`Clipped::with_unclipped_secondary_rays`]). Transparent scivis agrees within the
//!   transparent bound: the ghosts hold every link a shadow or AO ray's transmittance needs
//!   (the union's surfaces along it come from the links that meet it), and each transparent
//!   surface draws its samples from a generator seeded by the pixel sample and its distance
//!   along the ray, the same on every rank. Refused ([`data_mode_support`]): the path
//!   tracer, several samples per pixel. From a tube set, every
//!   rank holds the whole set and builds its brick from it ([`Bricks::split`]); from a
//!   `.gtscene`, a rank reads only its part of the file ([`Bricks::split_weighted`] over the
//!   top of the file's BVH, then [`Keep`] as the walk's tests for
//!   `gtubes_scene::SceneFile::part`), so its memory falls as 1/P plus the ghosts.
//!
//! Without the feature `mpi` the crate holds the partition and the compositing alone (no MPI
//! library needed, so the default build tests them); the feature adds the [`Cluster`] and the
//! collective renders.
//!
//! This crate neither prints nor parses flags: the command line (`gtubes`, feature `mpi`)
//! does that.
#![deny(missing_docs)]

mod bands;
mod bricks;
mod clipped;
#[cfg(feature = "mpi")]
mod cluster;
mod error;
mod fragments;
mod reach;

#[cfg(feature = "mpi")]
pub use bands::render_image;
pub use bands::{owns_band, pack_bands, unpack_bands};
pub use bricks::{link_box, Bricks, Keep};
pub use clipped::Clipped;
#[cfg(feature = "mpi")]
pub use cluster::{Cluster, Failure};
pub use error::MpiError;
#[cfg(feature = "mpi")]
pub use fragments::render_data;
pub use fragments::{
    blend_fragments, clear_frame, data_mode_support, pack_fragments, pixel_owner, place_fragments,
    set_is_transparent, Compositing, FRAGMENT_BYTES,
};
pub use reach::{secondary_reach, Reach};

/// What one distributed frame cost this rank.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Seconds of this rank's own rendering.
    pub render_s: f64,
    /// Seconds of compositing: the gather to rank 0 (waiting for the slowest rank included)
    /// and, at rank 0, putting the pieces into the image.
    pub composite_s: f64,
    /// Bytes this rank sent (its bands or fragments; rank 0 sends none).
    pub bytes_sent: u64,
}

/// The second half of a distributed frame, shared by both modes: gathers every rank's packed
/// piece (`mine`; empty on rank 0) at rank 0, which puts pieces 1.. into its own frame in
/// `buffers` with `merge(frame, rank, bytes)`, and counts the time since `t_render` (the
/// rank's own render) and `t_composite` (this gather) into the [`FrameStats`]. `Some(frame)`
/// on rank 0, `None` elsewhere. Collective.
#[cfg(feature = "mpi")]
fn gather_frame<'b>(
    cluster: &Cluster,
    buffers: &'b mut gtubes_render::Buffers,
    mine: Vec<u8>,
    render_s: f64,
    t_composite: std::time::Instant,
    mut merge: impl FnMut(&mut gtubes_render::Frame, usize, &[u8]) -> Result<(), MpiError>,
) -> Result<(Option<&'b gtubes_render::Frame>, FrameStats), MpiError> {
    let bytes_sent = mine.len() as u64;
    let frame = match cluster.gather(mine)? {
        Some(pieces) => {
            let frame = buffers.frame_mut();
            for (r, bytes) in pieces.iter().enumerate().skip(1) {
                merge(frame, r, bytes)?;
            }
            Some(&*frame)
        }
        None => None,
    };
    let stats = FrameStats {
        render_s,
        composite_s: t_composite.elapsed().as_secs_f64(),
        bytes_sent,
    };
    Ok((frame, stats))
}
