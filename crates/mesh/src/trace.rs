//! The mesh as a [`Traceable`] scene: every renderer of `gtubes-render` (ray caster, scivis,
//! path tracer) draws it through the same tile loop, camera and shading as the tube scene, so
//! images, depth buffers and frame times of tubes and triangles compare directly (Table 3).
//!
//! Hits carry the interpolated vertex normal and colour, opacity 1 and material 0; `slot` is the
//! triangle (a flat piece, so the renderer's self-hit rule for secondary rays holds as it does
//! for the tubes' convex pieces).
//!
//! **Surfaces for transparency: every triangle crossing, in order.** The mesh is a set of
//! closed tessellated tubes and spheres with no union computed, so where those overlap (each
//! joint sphere inside its stumps, crossing tubes) a see-through mesh shows the inner walls the
//! exact tube scene never shows (the CSG exterior of `gtubes-scene`'s `surfaces.rs`). That is
//! the tessellation baseline's weakness, shown honestly rather than hidden. The crossings are
//! collected over the whole ray and sorted (no early termination; the mode is ignored).

use gtubes_math::{Aabb, Ray};
use gtubes_scene::{Hit, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};

use crate::MeshScene;

impl Traceable for MeshScene {
    fn bounds(&self) -> Aabb {
        MeshScene::bounds(self)
    }

    #[inline]
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        MeshScene::closest(self, ray, t_min, t_max)
    }

    #[inline]
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        MeshScene::occluded(self, ray, t_min, t_max)
    }

    fn has_transparency(&self) -> bool {
        false
    }

    fn material_count(&self) -> u32 {
        1
    }

    fn surfaces_supported(&self) -> bool {
        true
    }

    fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        _mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        mut visit: F,
    ) {
        let all = scratch.collected();
        self.crossings(ray, t_min, t_max, all);
        for &s in all.iter() {
            if !visit(s) {
                break;
            }
        }
    }

    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        self.crossing_record(ray, s)
    }

    fn surface_alpha(&self, _ray: &Ray, _s: SurfaceHit) -> f32 {
        1.0
    }
}
