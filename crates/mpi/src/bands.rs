//! Image-parallel rendering: static round robin of the renderer's bands of
//! [`TILE`](gtubes_render::renderer::TILE) rows over the ranks, gathered at rank 0.

use gtubes_render::renderer::TILE;
use gtubes_render::Frame;
#[cfg(feature = "mpi")]
use gtubes_render::{Buffers, Camera, RenderSettings, Traceable};
#[cfg(feature = "mpi")]
use std::time::Instant;

use crate::MpiError;
#[cfg(feature = "mpi")]
use crate::{Cluster, FrameStats};

/// Floats per pixel on the wire: rgb, depth, normal, albedo.
const FLOATS: usize = 10;

/// True when band `band` (rows `TILE * band ..`) is rendered by `rank` of `size`.
pub fn owns_band(band: u32, rank: usize, size: usize) -> bool {
    band as usize % size == rank
}

/// The pixel range of band `band` of a `w` × `h` frame.
fn band_pixels(band: u32, w: u32, h: u32) -> std::ops::Range<usize> {
    let y0 = (band * TILE).min(h) as usize;
    let y1 = ((band + 1) * TILE).min(h) as usize;
    y0 * w as usize..y1 * w as usize
}

fn bands(h: u32) -> u32 {
    h.div_ceil(TILE)
}

/// `rank`'s bands of `frame`, pixel by pixel, as little-endian f32.
pub fn pack_bands(frame: &Frame, rank: usize, size: usize) -> Vec<u8> {
    let mut out = Vec::new();
    for b in (0..bands(frame.height)).filter(|&b| owns_band(b, rank, size)) {
        for p in band_pixels(b, frame.width, frame.height) {
            let px = [
                &frame.rgb[3 * p..3 * p + 3],
                std::slice::from_ref(&frame.depth[p]),
                &frame.normal[3 * p..3 * p + 3],
                &frame.albedo[3 * p..3 * p + 3],
            ];
            for v in px.into_iter().flatten() {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    out
}

/// Puts `rank`'s packed bands into `frame`.
pub fn unpack_bands(
    frame: &mut Frame,
    rank: usize,
    size: usize,
    bytes: &[u8],
) -> Result<(), MpiError> {
    let (w, h) = (frame.width, frame.height);
    let pixels: usize = (0..bands(h))
        .filter(|&b| owns_band(b, rank, size))
        .map(|b| band_pixels(b, w, h).len())
        .sum();
    if bytes.len() != pixels * FLOATS * 4 {
        return Err(MpiError::Garbled {
            rank,
            bytes: bytes.len(),
        });
    }
    let mut floats = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")));
    let mut next = || floats.next().expect("counted above");
    for b in (0..bands(h)).filter(|&b| owns_band(b, rank, size)) {
        for p in band_pixels(b, w, h) {
            for k in 0..3 {
                frame.rgb[3 * p + k] = next();
            }
            frame.depth[p] = next();
            for k in 0..3 {
                frame.normal[3 * p + k] = next();
            }
            for k in 0..3 {
                frame.albedo[3 * p + k] = next();
            }
        }
    }
    Ok(())
}

#[cfg(feature = "mpi")]
/// Renders this rank's bands of `scene` (the whole scene, on every rank) and gathers the frame
/// at rank 0: `Some(frame)` there, equal bit for bit to `gtubes_render::render_into` in one
/// process (a `time_limit` would break that: each rank would stop on its own clock, so the
/// caller must refuse it), `None` elsewhere. Collective.
pub fn render_image<'b, S: Traceable>(
    cluster: &Cluster,
    scene: &S,
    cam: &Camera,
    settings: &RenderSettings,
    buffers: &'b mut Buffers,
) -> Result<(Option<&'b Frame>, FrameStats), MpiError> {
    let (rank, size) = (cluster.rank(), cluster.size());
    let t0 = Instant::now();
    let keep = move |band: u32| owns_band(band, rank, size);
    let frame = gtubes_render::render_bands(scene, cam, settings, buffers, &keep);
    let render_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let mine = if rank == 0 {
        Vec::new()
    } else {
        pack_bands(frame, rank, size)
    };
    crate::gather_frame(cluster, buffers, mine, render_s, t1, |frame, r, bytes| {
        unpack_bands(frame, r, size, bytes)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Packing every rank's bands of a frame and unpacking them into a blank one restores it,
    /// for sizes that are and are not multiples of the band height.
    #[test]
    fn bands_round_trip() {
        for (w, h, size) in [(5, 17, 3), (8, 8, 2), (3, 1, 4), (7, 24, 1)] {
            let mut f = Frame::new(w, h);
            let n = (w * h) as usize;
            for i in 0..n {
                f.depth[i] = i as f32;
                for k in 0..3 {
                    f.rgb[3 * i + k] = (i * 3 + k) as f32 * 0.5;
                    f.normal[3 * i + k] = -(i as f32) - k as f32;
                    f.albedo[3 * i + k] = 1000.0 + i as f32 + k as f32;
                }
            }
            let mut g = Frame::new(w, h);
            for r in 0..size {
                unpack_bands(&mut g, r, size, &pack_bands(&f, r, size)).unwrap();
            }
            assert_eq!(f, g, "{w}x{h}, {size} ranks");
            // Every band has exactly one owner.
            for b in 0..bands(h) {
                assert_eq!((0..size).filter(|&r| owns_band(b, r, size)).count(), 1);
            }
        }
        let f = Frame::new(4, 9);
        assert!(matches!(
            unpack_bands(&mut f.clone(), 1, 2, &[0; 12]),
            Err(MpiError::Garbled { rank: 1, bytes: 12 })
        ));
    }
}
