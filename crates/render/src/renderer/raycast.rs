//! Ray casting with an eye light: the light sits at the camera, so brightness is |n · d|.
//! Cheap, shadow-free and exactly what the peer harnesses shade with (0.2 ambient + 0.8 eye
//! light), which makes images directly comparable.

use gtubes_scene::Scene;

use super::RenderSettings;
use crate::Camera;

#[inline]
pub(super) fn shade(
    scene: &Scene,
    cam: &Camera,
    s: &RenderSettings,
    x: u32,
    y: u32,
) -> ([f32; 3], f32) {
    let ray = cam.ray(x, y);
    match scene.closest(&ray, 0.0, f32::INFINITY) {
        Some(h) => {
            let k = 0.2 + 0.8 * h.normal.dot(ray.dir).abs();
            (h.color.map(|c| c * k), h.t)
        }
        None => (s.background, f32::INFINITY),
    }
}
