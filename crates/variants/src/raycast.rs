//! The ray caster the variants are timed with: one primary ray per pixel, depth and the eye
//! light of `gtubes-render`'s `raycast.rs` (0.2 ambient + 0.8 |n·d|, one colour), walked in the
//! same bands of 8 rows and 8×8 blocks as `gtubes-render`'s tile loop, into reused buffers.
//!
//! It exists because `gtubes-render` takes the shipped `Scene` by type: the variants cannot go
//! through it without a trait in the hot path of the shipped renderer. Timing every variant,
//! the shipped scene included, through this one loop keeps the comparison about the primitive
//! layouts and kernels, not about the frame loop.

use gtubes_math::Vec3;
use gtubes_render::Camera;
use rayon::prelude::*;

use crate::Tracer;

/// The peers' eye-light colour (`gtubes-scene`'s default colour).
const COLOR: Vec3 = Vec3::new(0.9, 0.8, 0.6);
/// Rows per band and side of a block, as in `gtubes-render`.
const TILE: usize = 8;

/// Depth (`inf` on a miss) and shaded colour per pixel, row-major from the top row.
#[derive(Default)]
pub struct RaycastFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Distance along the unit ray to the first hit.
    pub depth: Vec<f32>,
    /// Linear RGB.
    pub rgb: Vec<Vec3>,
}

impl RaycastFrame {
    /// Pixels whose ray hit something.
    pub fn hits(&self) -> usize {
        self.depth.iter().filter(|d| d.is_finite()).count()
    }
}

/// Renders one frame into `frame`, reusing its buffers when the size is unchanged.
pub fn raycast<T: Tracer>(tracer: &T, cam: &Camera, frame: &mut RaycastFrame) {
    let (w, h) = (cam.width as usize, cam.height as usize);
    if frame.depth.len() != w * h {
        frame.depth = vec![f32::INFINITY; w * h];
        frame.rgb = vec![Vec3::ZERO; w * h];
    }
    (frame.width, frame.height) = (cam.width, cam.height);
    let band = w * TILE;
    frame
        .depth
        .par_chunks_mut(band)
        .zip(frame.rgb.par_chunks_mut(band))
        .enumerate()
        .for_each(|(bi, (depth, rgb))| {
            let y0 = bi * TILE;
            let rows = depth.len() / w;
            for x0 in (0..w).step_by(TILE) {
                for dy in 0..rows {
                    for x in x0..(x0 + TILE).min(w) {
                        let ray = cam.ray(x as u32, (y0 + dy) as u32);
                        let i = dy * w + x;
                        match tracer.closest(&ray, 0.0, f32::INFINITY) {
                            Some(hit) => {
                                depth[i] = hit.t;
                                rgb[i] = COLOR * (0.2 + 0.8 * hit.normal.dot(ray.dir).abs());
                            }
                            None => {
                                depth[i] = f32::INFINITY;
                                rgb[i] = Vec3::ZERO;
                            }
                        }
                    }
                }
            }
        });
}
