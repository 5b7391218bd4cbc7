//! A rank's view of its brick: hits count only where the ray is inside the brick.

use gtubes_math::{Aabb, Ray};
use gtubes_scene::{Hit, SurfaceHit, SurfaceMode, SurfaceScratch, Traceable};

/// `scene` (a rank's primitives: those of its brick plus the ghosts) seen through `brick`: the
/// closest hit is the nearest with `t` inside the brick's interval along the ray (widened by a
/// few ulps, so a hit on a face is seen from both sides and ties go to the lower rank when
/// composited). Opaque only: it has no surfaces for transparency (`surfaces_supported` is
/// false), and its bounds and material count are those of the whole scene, so every rank
/// resolves the settings (default AO distance, lights) alike.
pub struct Clipped<'a, S> {
    scene: &'a S,
    brick: Aabb,
    bounds: Aabb,
    materials: u32,
}

impl<'a, S: Traceable> Clipped<'a, S> {
    /// `scene` clipped to `brick`; `bounds` and `materials` are the whole scene's.
    pub fn new(scene: &'a S, brick: Aabb, bounds: Aabb, materials: u32) -> Self {
        Clipped {
            scene,
            brick,
            bounds,
            materials,
        }
    }

    /// The part of `(t_min, t_max)` inside the brick, `None` when empty. A shared face gives
    /// the same `t` on both sides: it is computed from the same plane by the same expression.
    #[inline]
    pub fn interval(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<(f32, f32)> {
        let (mut t0, mut t1) = (t_min, t_max);
        for a in 0..3 {
            let inv = 1.0 / ray.dir[a];
            let ta = (self.brick.min[a] - ray.origin[a]) * inv;
            let tb = (self.brick.max[a] - ray.origin[a]) * inv;
            let (near, far) = if ta <= tb { (ta, tb) } else { (tb, ta) };
            // NaN (origin on a face, direction parallel to it) leaves the interval as it is.
            if near > t0 {
                t0 = near;
            }
            if far < t1 {
                t1 = far;
            }
        }
        let widen = |t: f32| 4.0 * f32::EPSILON * t.abs() + f32::MIN_POSITIVE;
        let (t0, t1) = ((t0 - widen(t0)).max(t_min), (t1 + widen(t1)).min(t_max));
        (t0 < t1).then_some((t0, t1))
    }
}

impl<S: Traceable> Traceable for Clipped<'_, S> {
    fn bounds(&self) -> Aabb {
        self.bounds
    }

    #[inline]
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<Hit> {
        let (t0, t1) = self.interval(ray, t_min, t_max)?;
        self.scene.closest(ray, t0, t1)
    }

    #[inline]
    fn occluded(&self, ray: &Ray, t_min: f32, t_max: f32) -> bool {
        self.interval(ray, t_min, t_max)
            .is_some_and(|(t0, t1)| self.scene.occluded(ray, t0, t1))
    }

    fn has_transparency(&self) -> bool {
        false
    }

    fn material_count(&self) -> u32 {
        self.materials
    }

    fn surfaces_supported(&self) -> bool {
        false
    }

    fn surfaces<F: FnMut(SurfaceHit) -> bool>(
        &self,
        ray: &Ray,
        t_min: f32,
        t_max: f32,
        mode: SurfaceMode,
        scratch: &mut SurfaceScratch,
        visit: F,
    ) {
        if let Some((t0, t1)) = self.interval(ray, t_min, t_max) {
            self.scene.surfaces(ray, t0, t1, mode, scratch, visit)
        }
    }

    fn surface_record(&self, ray: &Ray, s: SurfaceHit) -> Hit {
        self.scene.surface_record(ray, s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Bricks;
    use gtubes_math::Vec3;

    /// Over bricks that partition space, the nearest of the clipped scenes' hits is the whole
    /// scene's hit (its distance bit for bit, and its record except at exact ties between two
    /// pieces), for rays from outside and from inside the bricks.
    #[test]
    fn clipped_bricks_give_the_whole_scene_hit() {
        let set = gtubes_gen::demo_neuron(3);
        let whole = gtubes_scene::Scene::build(&set);
        let b = whole.bounds();
        for parts in [2, 3, 4] {
            let bricks = Bricks::split(&set, parts);
            assert_eq!(bricks.scene_bounds(), b);
            let scenes: Vec<_> = (0..parts)
                .map(|k| {
                    let prims = bricks.ghosts(&set, k);
                    gtubes_scene::Scene::build_subset(&set, &prims, &Default::default())
                })
                .collect();
            let clipped: Vec<_> = (0..parts)
                .map(|k| Clipped::new(&scenes[k], bricks.brick(k), b, 1))
                .collect();
            let c = b.center();
            let r = b.extent().length();
            let (mut hits, mut ties) = (0, 0);
            for i in 0..4000u32 {
                let f = |k: u32| {
                    ((i.wrapping_mul(2654435761).wrapping_add(k * 97)) % 1000) as f32 / 1000.0
                };
                let origin = if i % 2 == 0 {
                    c + Vec3::new(f(1) - 0.5, f(2) - 0.5, 1.0).normalize() * r
                } else {
                    b.min + (b.max - b.min) * Vec3::new(f(4), f(5), f(6))
                };
                // At a control point, so that most rays hit (the neuron is thin).
                let k = (i as usize * 7919) % set.len();
                let target = set.points()[k].center + (b.max - b.min) * 1e-3 * f(7);
                let ray = Ray::new(origin, target - origin);
                let want = whole.closest(&ray, 0.0, f32::INFINITY);
                let mut got: Option<Hit> = None;
                for s in &clipped {
                    if let Some(h) = s.closest(&ray, 0.0, f32::INFINITY) {
                        if got.is_none_or(|g| h.t < g.t) {
                            got = Some(h);
                        }
                    }
                }
                match (want, got) {
                    (None, None) => {}
                    (Some(w), Some(g)) => {
                        hits += 1;
                        assert_eq!(w.t.to_bits(), g.t.to_bits(), "ray {i}");
                        if w.normal != g.normal || w.color != g.color {
                            // Two pieces at the same f32 distance (a cone meeting the next
                            // piece at a joint, or two cones crossing): which one a BVH reports first depends on its
                            // layout, so the brick's may be the other one, at the same point.
                            // (At a crease where two cones cross, the normals differ.)
                            ties += 1;
                        }
                    }
                    (w, g) => panic!(
                        "ray {i}: whole {:?}, bricks {:?}",
                        w.map(|h| h.t),
                        g.map(|h| h.t)
                    ),
                }
            }
            assert!(hits > 2000, "{hits} hits");
            // The rays aim at control points, so at joints: ties are rare even so.
            assert!(ties * 200 < hits, "{ties} ties in {hits} hits");
        }
    }
}
