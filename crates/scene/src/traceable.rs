//! [`Traceable`]: what a renderer asks of a scene, and nothing more.
//!
//! The renderers of `gtubes-render` (ray caster, scivis, path tracer, transparency compositing)
//! are generic over this trait and monomorphised for each scene type, so the hot loop has no
//! `dyn` and the tube scene compiles to the same code as when the renderers took [`Scene`] by
//! type. Three kinds of scene implement it today: the tube [`Scene`] (exact union of spheres and
//! tangent stumps), the triangle mesh of `gtubes-mesh` (the tessellation baseline) and the
//! Table 1 variants of `gtubes-variants` (opaque measurement layouts).
//!
//! # The queries
//!
//! * [`Traceable::closest`]: the nearest hit with `t_min < t < t_max`, as a full shading record
//!   ([`Hit`]: position, outward normal, colour, opacity, material id, and the `slot` /
//!   `surface` pair that names the convex piece hit, which secondary rays use to recognise self
//!   hits).
//! * [`Traceable::occluded`]: any hit on the segment.
//! * [`Traceable::occluded_leaving`]: any hit on the segment but on the piece the ray leaves
//!   (opaque shadow and AO rays): the answer of [`occluded_leaving_by_closest`], the
//!   any-hit probe followed by closest hits that skip the piece, with no closest-hit
//!   bookkeeping where a scene overrides it.
//! * [`Traceable::surfaces`]: the surfaces along a ray in depth order, handed to a visitor that
//!   returns `false` to stop (no allocation, early termination). For the tube scene these are the
//!   exterior surfaces of the union (the paper's §4.3 CSG semantics, `surfaces.rs`); a scene
//!   states in its docs what its surfaces are, and one that has none to give says so with
//!   [`Traceable::surfaces_supported`] so the renderer refuses at setup instead of drawing a
//!   wrong image.
//! * [`Traceable::bounds`], and the two facts renderers resolve once per frame:
//!   [`Traceable::has_transparency`] and [`Traceable::material_count`].
//!
//! # Composing scenes
//!
//! A composite scene (tubes plus a mesh, a volume or slice planes, as the volumes issue plans)
//! answers `closest` and `occluded` from its members directly (the nearer closest hit; any
//! member's occlusion). Its `surfaces` merges the members' visitor streams by `t`: buffer the
//! surfaces of all members but one into [`SurfaceScratch::collected`] (they are few before the
//! transmittance saturates) and interleave them with the last member's stream as it is visited.
//! `SurfaceHit::slot` then needs the member in its high bits, which `surface_record` decodes.
//!
//! # A medium between the surfaces
//!
//! A scene may hold a participating medium (a volume: [`crate::WithVolume`]). It says so with
//! [`Traceable::has_medium`], and the renderers then always take the surface sweep and ask
//! [`Traceable::march`] for the emission and transmittance of each piece of the ray between
//! consecutive surfaces (camera → first surface, between transparent surfaces, after the last),
//! each cut exactly at the surface. Both have defaults meaning "no medium", so a scene without
//! one compiles to the same code as before (the check is a constant `false`).

use gtubes_geom::Surface;
use gtubes_math::{Aabb, Ray};

use crate::{Hit, MarchQuery, Scene, Span, SurfaceHit, SurfaceMode, SurfaceScratch, PACKET};

/// A scene the renderers can trace (module docs). `Sync`: pixels are traced on rayon's pool.
pub trait Traceable: Sync {
    /// Box of everything (the fitted camera and the default AO distance use it).
    fn bounds(&self) -> Aabb;

    /// Nearest hit with `t_min < t < t_max`; `ray.dir` unit length.
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit>;

    /// [`Traceable::closest`] of the rays `lanes` of `rays` (bit `i` for `rays[i]`), into
    /// `out[i]`; the other entries become `None`. The tube scene traces them as one packet
    /// (coherent primary rays share their node visits); the default asks one ray at a time.
    #[inline]
    fn closest_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_min: f32,
        t_max: f32,
        out: &mut [Option<Hit>; PACKET],
    ) {
        for (i, (o, ray)) in out.iter_mut().zip(rays).enumerate() {
            *o = if lanes >> i & 1 == 1 {
                self.closest(ray, t_min, t_max)
            } else {
                None
            };
        }
    }

    /// [`Traceable::closest_packet`] of `K` packets (bit `8 r + l` of `lanes` for `rays[r][l]`,
    /// into `out[r][l]`), for `K` of 1 to 8. The tube scene traces them as one packet (a
    /// block's sub-pixel samples share their node visits); the default asks packet by packet.
    #[inline]
    fn closest_packets<const K: usize>(
        &self,
        rays: &[[Ray; PACKET]; K],
        lanes: u64,
        t_min: f32,
        t_max: f32,
        out: &mut [[Option<Hit>; PACKET]; K],
    ) where
        Self: Sized,
    {
        for ((o, r), k) in out.iter_mut().zip(rays).zip(0..) {
            let m = (lanes >> (PACKET * k)) as u32 & 0xff;
            self.closest_packet(r, m, t_min, t_max, o);
        }
    }

    /// True when anything lies on the ray with `t_min < t < t_max`.
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool;

    /// True when something other than the convex piece `(slot, surface)` (a [`Hit`]'s pair)
    /// lies on the ray with `0 < t < t_max`, for a ray that leaves that piece outward (so it
    /// meets the piece again only by rounding: such hits are not occluders). The shadow and AO
    /// query of opaque scenes. The default is [`occluded_leaving_by_closest`]; a scene that
    /// overrides it stops at the first other piece found in leaf order and must give the same
    /// answer, except where a hit on another piece lies at exactly the `t` of a hit on the
    /// piece left (the closest-hit walk may step over it).
    #[inline]
    fn occluded_leaving(&self, ray: &Ray, t_max: f32, slot: u32, surface: Surface) -> bool {
        occluded_leaving_by_closest(self, ray, t_max, slot, surface)
    }

    /// [`Traceable::occluded_leaving`] of the rays `lanes` of `rays` (bit `i` for `rays[i]`,
    /// with `t_max[i]` and the piece `from[i]` it leaves); returns the occluded lanes. The tube
    /// scene traces them as one packet; the default asks one ray at a time.
    #[inline]
    fn occluded_leaving_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_max: &[f32; PACKET],
        from: &[(u32, Surface); PACKET],
    ) -> u32 {
        let mut hit = 0;
        for (i, ray) in rays.iter().enumerate() {
            if lanes >> i & 1 == 1 && self.occluded_leaving(ray, t_max[i], from[i].0, from[i].1) {
                hit |= 1 << i;
            }
        }
        hit
    }

    /// True when some surface has an opacity below 1 of its own (then
    /// `Transparency::Auto` composites through surfaces).
    fn has_transparency(&self) -> bool;

    /// One more than the largest material id any hit reports.
    fn material_count(&self) -> u32;

    /// Whether [`Traceable::surfaces`] answers. A scene that returns `false` is opaque only:
    /// `RenderSettings::check` refuses transparent rendering of it.
    fn surfaces_supported(&self) -> bool;

    /// Calls `visit` with each surface on the ray with `t_min < t < t_max`, nearest first, until
    /// it returns `false`. What counts as a surface is the scene's to document (the tube scene:
    /// the union's exterior surfaces, never an interior one). `mode` picks the method where a
    /// scene has two (the tube scene's sweep and the paper's CSG reference); scenes with one
    /// ignore it.
    fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        visit: F,
    );

    /// The shading record of a surface from [`Traceable::surfaces`], as a closest hit there
    /// would give it (the normal points out of the solid, so along the ray at an exit).
    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit;

    /// Number of surfaces on the ray with `t_min < t < t_max` (the `--surface-count` AOV).
    fn surface_count(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
    ) -> u32 {
        let mut n = 0;
        self.surfaces(ray, t_min, t_max, mode, scratch, |_| {
            n += 1;
            true
        });
        n
    }

    /// The scene secondary rays (shadow, AO, path-tracer bounces: every ray the renderers
    /// spawn from a hit) trace. `self` unless a scene lets them see another view of itself:
    /// the clipped world of `gtubes-world` can hand them its unclipped twin.
    #[inline]
    fn for_secondary_rays(&self) -> &Self
    where
        Self: Sized,
    {
        self
    }

    /// The opacity at a surface from [`Traceable::surfaces`]: the part of
    /// [`Traceable::surface_record`] a shadow ray needs. Always in `[0, 1]` (so is
    /// [`Hit::alpha`]): the renderers multiply it by the validated render-wide opacity and clamp
    /// nothing.
    #[inline]
    fn surface_alpha(&self, ray: &Ray, s: SurfaceHit) -> f32 {
        self.surface_record(ray, s).alpha
    }

    /// The transmittance of the segment `t_min < t < t_max` through the surfaces of
    /// [`Traceable::surfaces`] in [`SurfaceMode::Sweep`]: the product of
    /// `1 − surface_alpha · opacity` over them, or 0 once that is below `floor` (what a shadow or
    /// AO ray through transparent tubes needs; `floor` 0 gives the whole product). The default
    /// walks the surfaces front to back after an any-hit probe; a scene may answer in any order
    /// as long as the product is the same (the tube scene and the compact layout collect their
    /// pieces without an ordered traversal: `surfaces.rs`).
    #[inline]
    fn transmittance(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        opacity: f32,
        floor: f32,
        scratch: &mut SurfaceScratch,
    ) -> f32 {
        if !self.occluded(ray, t_min, t_max) {
            return 1.0;
        }
        let mut tr = 1.0f32;
        self.surfaces(ray, t_min, t_max, SurfaceMode::Sweep, scratch, |s| {
            tr *= 1.0 - self.surface_alpha(ray, s) * opacity;
            if tr < floor {
                tr = 0.0;
                return false;
            }
            true
        });
        tr
    }

    /// Calls `visit(a, b)` for each piece of `(t0, t1)` that a medium or slice placed in this
    /// scene keeps, nearest first, until it returns `false`: the clips of `gtubes-world` that
    /// cut the volume leave a few pieces. [`crate::WithVolume`] marches only those and draws a
    /// slice crossing only inside them. The default keeps the whole interval.
    #[inline]
    fn medium_intervals<F: FnMut(f32, f32) -> bool>(
        &self,
        _ray: &Ray,
        t0: f32,
        t1: f32,
        mut visit: F,
    ) {
        visit(t0, t1);
    }

    /// True when the scene holds a medium that [`Traceable::march`] integrates (module docs).
    #[inline]
    fn has_medium(&self) -> bool {
        false
    }

    /// Emission and transmittance of the medium over `t0 < t < t1` of `ray` (`ray.dir` unit;
    /// `t1` may be infinite): see `gtubes_volume::Medium::march`. The default is no medium.
    #[inline]
    fn march(&self, _ray: &Ray, _t0: f32, _t1: f32, _q: &MarchQuery) -> Span {
        Span::EMPTY
    }
}

/// [`Traceable::occluded_leaving`] from [`Traceable::occluded`] and [`Traceable::closest`]:
/// the any-hit probe, then, when it reports something, closest hits with the piece
/// `(slot, surface)` skipped (a convex piece meets a line at most twice, so four steps are
/// plenty). The reference the overrides are tested against.
pub fn occluded_leaving_by_closest<S: Traceable + ?Sized>(
    scene: &S,
    ray: &Ray,
    t_max: f32,
    slot: u32,
    surface: Surface,
) -> bool {
    if !scene.occluded(ray, 0.0, t_max) {
        return false;
    }
    let mut t_min = 0.0;
    for _ in 0..4 {
        match scene.closest(ray, t_min, t_max) {
            None => return false,
            Some(h) if h.slot == slot && h.surface == surface => t_min = h.t,
            Some(_) => return true,
        }
    }
    false
}

impl Traceable for Scene {
    #[inline]
    fn bounds(&self) -> Aabb {
        Scene::bounds(self)
    }

    #[inline]
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        Scene::closest(self, ray, t_min, t_max)
    }

    #[inline]
    fn closest_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_min: f32,
        t_max: f32,
        out: &mut [Option<Hit>; PACKET],
    ) {
        Scene::closest_packet(self, rays, lanes, t_min, t_max, out)
    }

    #[inline]
    fn closest_packets<const K: usize>(
        &self,
        rays: &[[Ray; PACKET]; K],
        lanes: u64,
        t_min: f32,
        t_max: f32,
        out: &mut [[Option<Hit>; PACKET]; K],
    ) {
        Scene::closest_packets(self, rays, lanes, t_min, t_max, out)
    }

    #[inline]
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        Scene::occluded(self, ray, t_min, t_max)
    }

    #[inline]
    fn occluded_leaving(&self, ray: &Ray, t_max: f32, slot: u32, surface: Surface) -> bool {
        Scene::occluded_leaving(self, ray, t_max, slot, surface)
    }

    #[inline]
    fn occluded_leaving_packet(
        &self,
        rays: &[Ray; PACKET],
        lanes: u32,
        t_max: &[f32; PACKET],
        from: &[(u32, Surface); PACKET],
    ) -> u32 {
        Scene::occluded_leaving_packet(self, rays, lanes, t_max, from)
    }

    fn has_transparency(&self) -> bool {
        Scene::has_transparency(self)
    }

    fn material_count(&self) -> u32 {
        Scene::material_count(self)
    }

    fn surfaces_supported(&self) -> bool {
        true
    }

    #[inline]
    fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        visit: F,
    ) {
        Scene::surfaces(self, ray, t_min, t_max, mode, scratch, visit)
    }

    #[inline]
    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        Scene::surface_record(self, ray, s)
    }

    #[inline]
    fn surface_alpha(&self, ray: &Ray, s: SurfaceHit) -> f32 {
        Scene::surface_alpha(self, ray, s)
    }

    #[inline]
    fn transmittance(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        opacity: f32,
        floor: f32,
        scratch: &mut SurfaceScratch,
    ) -> f32 {
        Scene::transmittance(self, ray, t_min, t_max, opacity, floor, scratch)
    }
}
