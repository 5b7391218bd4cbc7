//! The variants as [`Traceable`] scenes, so every renderer of `gtubes-render` (ray caster,
//! scivis, path tracer) times them through the shipped tile loop, monomorphised per variant
//! ([`crate::VariantScene::render_into`]). Timing every variant, the shipped scene included,
//! through that one loop keeps the comparison about the primitive layouts and kernels.
//!
//! The variants are opaque measurement layouts: one colour (the peers' eye-light colour, the
//! shipped scene's default), opacity 1, material 0. Occlusion is a closest-hit query that
//! stops at nothing (they have no any-hit kernel; shadow-ray timings of the variants measure
//! that). They do not compute the union's exterior surfaces, so
//! [`Traceable::surfaces_supported`] is false and `RenderSettings::check` refuses transparent
//! rendering of them with an error instead of drawing a wrong image.

use gtubes_math::{Aabb, Ray};
use gtubes_scene::{Hit, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};

use crate::{CombinedOnTheFly, CombinedPrecomputed, Separate, TraceHit, Tracer};

/// The shipped scene's default colour (`gtubes-scene` `SceneOptions`), what the variants'
/// frames were always shaded with.
pub const COLOR: [f32; 3] = [0.9, 0.8, 0.6];

/// The shading record of a variant's hit.
#[inline(always)]
fn record(ray: &Ray, h: TraceHit) -> Hit {
    Hit {
        t: h.t,
        position: ray.at(h.t),
        normal: h.normal,
        color: COLOR,
        slot: h.slot,
        u: 0.0,
        surface: h.surface,
        alpha: 1.0,
        material: 0,
    }
}

macro_rules! traceable {
    ($(impl$(<$g:ident: $b:path>)? for $t:ty;)*) => {$(
        impl$(<$g: $b>)? Traceable for $t {
            fn bounds(&self) -> Aabb {
                Tracer::bounds(self)
            }

            #[inline]
            fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
                Tracer::closest(self, ray, t_min, t_max).map(|h| record(ray, h))
            }

            #[inline]
            fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
                Tracer::closest(self, ray, t_min, t_max).is_some()
            }

            fn has_transparency(&self) -> bool {
                false
            }

            fn material_count(&self) -> u32 {
                1
            }

            fn surfaces_supported(&self) -> bool {
                false
            }

            /// Unsupported (module docs): visits nothing.
            fn surfaces<F: FnMut(SurfaceHit) -> bool>(
                &self,
                _ray: &Ray,
                _t_min: f32,
                _t_max: f32,
                _mode: SurfaceMode,
                _scratch: &mut SurfaceScratch,
                _visit: F,
            ) {
            }

            /// Never called ([`Traceable::surfaces`] reports nothing): a record facing the
            /// ray at the surface's distance.
            fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
                Hit {
                    t: s.t,
                    position: ray.at(s.t),
                    normal: -ray.dir,
                    color: COLOR,
                    slot: s.slot,
                    u: 0.0,
                    surface: s.surface,
                    alpha: 1.0,
                    material: 0,
                }
            }
        }
    )*};
}

traceable! {
    impl for CombinedOnTheFly;
    impl for CombinedPrecomputed;
    impl<S: crate::separate::Stump> for Separate<S>;
}
