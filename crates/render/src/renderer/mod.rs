//! Renderers and the tile loop they share.
//!
//! The frame is cut into bands of [`TILE`] rows (contiguous memory, so rayon hands each worker
//! disjoint slices with no locking) and each band is walked in TILE × TILE blocks so that
//! neighbouring rays, which visit the same BVH nodes, run back to back. Every pixel depends only
//! on its own ray, so the image is bit-identical for any thread count.

mod raycast;

use gtubes_scene::Scene;
use rayon::prelude::*;

use crate::{Camera, Frame};

/// Side of a square block of pixels traced together.
pub const TILE: u32 = 8;

/// Which renderer to run. An enum, not a trait object: it is matched once per frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RendererKind {
    /// Primary rays with eye-light shading.
    #[default]
    Raycast,
}

/// Settings shared by the renderers.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// Which renderer.
    pub renderer: RendererKind,
    /// Background colour (linear RGB).
    pub background: [f32; 3],
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            renderer: RendererKind::Raycast,
            background: [0.0, 0.0, 0.0],
        }
    }
}

/// Renders one frame on the current rayon pool.
pub fn render(scene: &Scene, cam: &Camera, settings: &RenderSettings) -> Frame {
    match settings.renderer {
        RendererKind::Raycast => tile_loop(cam, |x, y| raycast::shade(scene, cam, settings, x, y)),
    }
}

/// Runs `pixel(x, y) -> (rgb, depth)` over the frame in parallel bands of blocks.
fn tile_loop<F>(cam: &Camera, pixel: F) -> Frame
where
    F: Fn(u32, u32) -> ([f32; 3], f32) + Sync,
{
    let (w, h) = (cam.width, cam.height);
    let mut frame = Frame::new(w, h);
    let band = (w * TILE) as usize;
    frame
        .rgb
        .par_chunks_mut(3 * band)
        .zip(frame.depth.par_chunks_mut(band))
        .enumerate()
        .for_each(|(bi, (rgb, depth))| {
            let y0 = bi as u32 * TILE;
            let rows = (depth.len() / w as usize) as u32;
            for x0 in (0..w).step_by(TILE as usize) {
                for dy in 0..rows {
                    for x in x0..(x0 + TILE).min(w) {
                        let (c, d) = pixel(x, y0 + dy);
                        let o = (dy * w + x) as usize;
                        rgb[3 * o..3 * o + 3].copy_from_slice(&c);
                        depth[o] = d;
                    }
                }
            }
        });
    frame
}
