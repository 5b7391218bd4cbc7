//! Eye-light ray casting of a mesh, pixel for pixel what `gtubes-render`'s ray caster does for
//! tubes (0.2 ambient + 0.8 |n · d|, the peers' shading; the same camera rays, the same bands of
//! 8 rows walked in 8 × 8 blocks, the same [`Frame`] of colour, depth, normal and albedo), so
//! images, depth buffers and frame times of the tube and the triangle scene compare directly.

use gtubes_math::Vec3;
use gtubes_render::{Camera, Frame};
use rayon::prelude::*;

use crate::MeshScene;

/// Side of a block of pixels, as in `gtubes-render`.
const TILE: u32 = 8;

/// Renders one frame into `frame` (resized when the camera's size differs, reused otherwise:
/// loops that time many frames should not time page faults). Returns the number of hits.
pub fn render_into(
    scene: &MeshScene,
    cam: &Camera,
    background: [f32; 3],
    frame: &mut Frame,
) -> usize {
    let (w, h) = (cam.width, cam.height);
    let n = w as usize * h as usize;
    if (frame.width, frame.height) != (w, h) || frame.depth.len() != n {
        *frame = Frame::new(w, h);
    }
    frame.samples = 1;
    let band = (w * TILE) as usize;
    let bg = Vec3::from(background);
    frame
        .rgb
        .par_chunks_mut(3 * band)
        .zip(frame.normal.par_chunks_mut(3 * band))
        .zip(frame.albedo.par_chunks_mut(3 * band))
        .zip(frame.depth.par_chunks_mut(band))
        .enumerate()
        .map(|(bi, (((rgb, nrm), alb), depth))| {
            let y0 = bi as u32 * TILE;
            let rows = (depth.len() / w as usize) as u32;
            let mut hits = 0;
            for x0 in (0..w).step_by(TILE as usize) {
                for dy in 0..rows {
                    for x in x0..(x0 + TILE).min(w) {
                        let i = (dy * w + x) as usize;
                        let ray = cam.ray(x, y0 + dy);
                        let (c, nn, al, t) = match scene.closest(&ray, 0.0, f32::INFINITY) {
                            Some(hit) => {
                                hits += 1;
                                let k = 0.2 + 0.8 * hit.normal.dot(ray.dir).abs();
                                let al = Vec3::from(hit.color);
                                (al * k, hit.normal, al, hit.t)
                            }
                            None => (bg, Vec3::ZERO, Vec3::ZERO, f32::INFINITY),
                        };
                        rgb[3 * i..3 * i + 3].copy_from_slice(&c.to_array());
                        nrm[3 * i..3 * i + 3].copy_from_slice(&nn.to_array());
                        alb[3 * i..3 * i + 3].copy_from_slice(&al.to_array());
                        depth[i] = t;
                    }
                }
            }
            hits
        })
        .sum()
}

/// Renders one frame.
pub fn render(scene: &MeshScene, cam: &Camera, background: [f32; 3]) -> Frame {
    let mut f = Frame::default();
    render_into(scene, cam, background, &mut f);
    f
}
