//! Ray casting with an eye light: the light sits at the camera, so brightness is |n · d|.
//! Cheap, shadow-free and exactly what the peer harnesses shade with (0.2 ambient + 0.8 eye
//! light), which makes images directly comparable.

use gtubes_math::Vec3;
use gtubes_scene::Traceable;

use super::transparency::composite;
use super::{PixelSample, Setup};
use crate::Camera;
use gtubes_scene::SurfaceMode;

#[inline]
pub(super) fn sample<S: Traceable>(
    scene: &S,
    cam: &Camera,
    s: &Setup,
    x: u32,
    y: u32,
) -> PixelSample {
    let ray = cam.ray(x, y);
    match scene.closest(&ray, 0.0, f32::INFINITY) {
        Some(h) => {
            let k = 0.2 + 0.8 * h.normal.dot(ray.dir).abs();
            PixelSample {
                rgb: Vec3::from(h.color.map(|c| c * k)),
                depth: h.t,
                normal: h.normal,
                albedo: Vec3::from(h.color),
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
    mode: SurfaceMode,
) -> PixelSample {
    let ray = cam.ray(x, y);
    composite(scene, &ray, mode, s, |h| {
        Vec3::from(h.color) * (0.2 + 0.8 * h.normal.dot(ray.dir).abs())
    })
}
