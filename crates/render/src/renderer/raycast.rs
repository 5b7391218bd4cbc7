//! Ray casting with an eye light: the light sits at the camera, so brightness is |n · d|.
//! Cheap, shadow-free and exactly what the peer harnesses shade with (0.2 ambient + 0.8 eye
//! light), which makes images directly comparable.
//!
//! Anti-aliasing: frame `index` traces the pixel's ray through [`primary`]'s point (the centre
//! for frame 0, a seeded uniform point of the pixel after that), so `--spp N` averages N
//! box-filtered samples and `--spp 1` is the plain centre ray the peers compare against.

use gtubes_math::Vec3;
use gtubes_scene::Traceable;

use super::transparency::composite;
use super::{jittered_packet, packet_rays, primary, PixelSample, Setup};
use crate::sampling::Rng;
use crate::Camera;
use gtubes_scene::{SurfaceMode, PACKET};

/// The eye-light samples of `K` packets of pixels traced as one ([`Traceable::closest_packets`]): register
/// `r` holds the pixels `pixels[r]` (lanes: byte `r` of `lanes`) at sample `index[r]`, so a
/// block's several sub-pixel samples (or a 4 × 4 block of centre rays) share their node visits.
/// The same rays, hits and shading as one packet at a time.
#[inline]
pub(super) fn sample_packets<S: Traceable, const K: usize>(
    scene: &S,
    cam: &Camera,
    s: &Setup,
    pixels: &[[(u32, u32); PACKET]; K],
    lanes: u64,
    index: &[u32; K],
    out: &mut [[PixelSample; PACKET]; K],
) {
    // The generators only for jittered samples, made where they are drawn from.
    let rays = packet_rays(cam, pixels, lanes, index, |r, px| {
        jittered_packet(
            cam,
            px,
            &mut px.map(|(x, y)| Rng::for_pixel(x, y, index[r], s.seed)),
        )
    });
    let mut hits = [[None; PACKET]; K];
    scene.closest_packets(&rays, lanes, 0.0, f32::INFINITY, &mut hits);
    for ((o, h), r) in out
        .iter_mut()
        .flatten()
        .zip(hits.iter().flatten())
        .zip(rays.iter().flatten())
    {
        *o = shade(*h, r, s);
    }
}

#[inline]
fn shade(hit: Option<gtubes_scene::Hit>, ray: &gtubes_math::Ray, s: &Setup) -> PixelSample {
    match hit {
        Some(h) => {
            let k = 0.2 + 0.8 * h.normal.dot(ray.dir).abs();
            PixelSample {
                rgb: Vec3::from(h.color.map(|c| c * k)),
                depth: h.t,
                normal: h.normal,
                albedo: Vec3::from(h.color),
                alpha: 1.0,
            }
        }
        None => PixelSample::miss(s.background),
    }
}

/// The same shading composited front to back over every exterior surface
/// (`transparency.rs`); AOVs from the first surface that is not fully clear.
pub(super) fn sample_layered<S: Traceable>(
    scene: &S,
    cam: &Camera,
    s: &Setup,
    x: u32,
    y: u32,
    index: u32,
    mode: SurfaceMode,
) -> PixelSample {
    let ray = ray(cam, s, x, y, index);
    let jitter = || super::transparency::pixel_jitter(x, y, index, s.seed);
    composite(scene, &ray, mode, s, jitter, |h| {
        Vec3::from(h.color) * (0.2 + 0.8 * h.normal.dot(ray.dir).abs())
    })
}

/// The primary ray of frame `index`: the centre ray for frame 0 (no generator is made).
#[inline]
fn ray(cam: &Camera, s: &Setup, x: u32, y: u32, index: u32) -> gtubes_math::Ray {
    if index == 0 {
        cam.ray(x, y)
    } else {
        primary(cam, x, y, index, &mut Rng::for_pixel(x, y, index, s.seed))
    }
}
