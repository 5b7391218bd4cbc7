//! Robust secondary rays: leaving a surface without hitting it again and without leaking
//! through thin tubes, for tubes near the origin and 10⁵ radii away from it alike.
//!
//! # The rule
//!
//! A hit point `p = o + t d` is rounded to f32 once per coordinate, and the scene solves every
//! quadratic relative to the primitive, so its error is a few ulps of `max(‖p‖∞, t)` plus a few
//! ulps of the primitive's radius (a root `√(r² − h²)` is exact only to ulp(r)). Then:
//!
//! 1. **Leaving outward** (the new direction on the normal's side: reflection, shadow, AO):
//!    the origin moves along the normal by `ε = 2⁻¹⁹ (‖p‖∞ + t)` (≈ 16 ulps; at 10⁵ from the
//!    origin, 0.19 — a tube of radius 1 there is still 5 ε thick). Going outward can never
//!    cross the tube it leaves, so the offset cannot leak.
//! 2. **Entering** (refraction into glass): no offset at all, so a tube thinner than any ε is
//!    still crossed, never skipped.
//! 3. **Self hits are recognised, not just avoided**: the primitives are convex pieces (a sphere,
//!    or the lateral surface of a convex stump), and a ray leaving a convex piece outward never
//!    meets it again, while one entering it meets it once more, on the way out. So a hit on the
//!    piece the ray left (same slot and surface) is discarded when the ray left outward, or when
//!    it *enters* that piece; the query resumes past it. This catches what no ε can: large
//!    primitives whose radius-scaled error exceeds the position-scaled offset (a huge sphere used
//!    as a ground plane).
//!
//! Shadow and AO rays leaving outward ask one any-hit query that skips the piece they leave
//! ([`Traceable::occluded_leaving`]); those entering ask the any-hit query and, only when it
//! reports an occluder, the closest hit to rule out a self hit.

use gtubes_math::{Ray, Vec3};
use gtubes_scene::{Hit, Traceable};

/// A ray leaving the surface of `from`.
#[derive(Clone, Copy, Debug)]
pub struct Spawned {
    /// The offset ray.
    pub ray: Ray,
    from: Hit,
    outward: bool,
}

/// The offset scale ε of rule 1 for a hit.
#[inline]
pub fn epsilon(h: &Hit) -> f32 {
    (h.position.abs().max_element() + h.t) * (1.0 / 524_288.0)
}

/// A ray from hit `h` along unit `dir` (either side of the surface).
#[inline]
pub fn spawn(h: &Hit, dir: Vec3) -> Spawned {
    let outward = dir.dot(h.normal) >= 0.0;
    let origin = if outward {
        h.position + h.normal * epsilon(h)
    } else {
        h.position
    };
    Spawned {
        ray: Ray { origin, dir },
        from: *h,
        outward,
    }
}

impl Spawned {
    #[inline]
    fn is_self_hit(&self, h: &Hit) -> bool {
        h.slot == self.from.slot
            && h.surface == self.from.surface
            && (self.outward || h.normal.dot(self.ray.dir) < 0.0)
    }

    /// Closest hit before `t_max`, self hits skipped.
    #[inline]
    pub fn closest<S: Traceable>(&self, scene: &S, t_max: f32) -> Option<Hit> {
        let scene = scene.for_secondary_rays();
        let mut t_min = 0.0;
        for _ in 0..4 {
            let h = scene.closest(&self.ray, t_min, t_max)?;
            if !self.is_self_hit(&h) {
                return Some(h);
            }
            t_min = h.t;
        }
        None
    }

    /// Fraction of light that passes the segment up to `t_max` through transparent tubes
    /// (`transparency.rs`). Rays entering the tube start at the surface itself, so the piece
    /// they enter is skipped by starting the sweep at ε: it counts as already entered.
    #[inline]
    pub fn transmittance<S: Traceable>(
        &self,
        scene: &S,
        t_max: f32,
        mode: gtubes_scene::SurfaceMode,
        opacity: f32,
    ) -> f32 {
        super::transparency::transmittance(
            scene.for_secondary_rays(),
            &self.ray,
            self.sweep_t_min(),
            t_max,
            mode,
            opacity,
        )
    }

    /// Where a surface sweep along this ray starts: at the origin for a ray leaving outward
    /// (the origin is offset off the surface), at ε for one entering (its origin is the surface
    /// point itself, so the piece it enters counts as already entered).
    #[inline]
    pub fn sweep_t_min(&self) -> f32 {
        if self.outward {
            0.0
        } else {
            epsilon(&self.from)
        }
    }

    /// True when nothing but the surface left lies on the ray before `t_max`. A ray leaving
    /// outward asks [`Traceable::occluded_leaving`] (one any-hit query that skips the piece it
    /// left); one entering asks the any-hit probe and, when it reports something, the closest
    /// hits with self hits skipped.
    #[inline]
    pub fn unoccluded<S: Traceable>(&self, scene: &S, t_max: f32) -> bool {
        let sec = scene.for_secondary_rays();
        if self.outward {
            return !sec.occluded_leaving(&self.ray, t_max, self.from.slot, self.from.surface);
        }
        !sec.occluded(&self.ray, 0.0, t_max) || self.closest(scene, t_max).is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gtubes_math::Sphere;
    use gtubes_scene::Scene;

    /// Rays leaving a thin tube 10⁵ radii from the origin neither re-hit it nor skip it.
    #[test]
    fn thin_tube_far_from_the_origin() {
        let c = Vec3::new(1.0e5, -3.0e4, 2.0e4);
        let pts = vec![
            Sphere::new(c, 1.0),
            Sphere::new(c + Vec3::new(0.0, 0.0, 50.0), 1.0),
        ];
        let set = gtubes_tubes::TubeSet::new(pts, &[-1, 0]).unwrap();
        let scene = Scene::build(&set);
        let mut bad = 0;
        for k in 0..200 {
            let a = k as f32 * 0.031;
            let z = 5.0 + 0.2 * k as f32;
            let aim = c + Vec3::new(0.0, 0.0, z);
            let from = aim + Vec3::new(a.cos(), a.sin(), 0.1) * 30.0;
            let r = Ray::new(from, aim - from);
            let h = scene.closest(&r, 0.0, f32::INFINITY).expect("tube hit");
            // Outward: a reflection never meets the tube again (it is convex across its axis).
            let refl = r.dir - h.normal * (2.0 * r.dir.dot(h.normal));
            let s = spawn(&h, refl);
            if s.closest(&scene, f32::INFINITY).is_some() {
                bad += 1;
            }
            // Inward: the ray straight through finds the far wall, ~2 radii away.
            let s = spawn(&h, -h.normal);
            match s.closest(&scene, f32::INFINITY) {
                Some(x) if (x.t - 2.0).abs() < 0.05 && x.normal.dot(h.normal) < -0.99 => {}
                other => panic!("through the tube: {other:?}"),
            }
        }
        assert_eq!(bad, 0);
    }
}
