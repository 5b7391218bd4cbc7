//! The hot join: BVH traversal calling the combined-link intersector on contiguous leaf runs.
//! Monomorphised closures, no `dyn`, no allocation.

use gtubes_geom::{intersect_link, occludes_link, Surface};
use gtubes_math::Ray;

use crate::Scene;

/// Returns (slot, t, surface) of the nearest hit.
#[inline]
pub(crate) fn closest(s: &Scene, ray: &Ray, t_min: f32, t_max: f32) -> Option<(u32, f32, Surface)> {
    let mut best: Option<(u32, f32, Surface)> = None;
    let (o, d) = (ray.origin, ray.dir);
    s.bvh.closest(ray, t_min, t_max, |first, count, t_far| {
        for slot in first..first + count {
            let a = s.spheres[slot as usize];
            let b = s.parent_of(slot);
            if let Some(h) = intersect_link(o, d, a, b, t_min, *t_far) {
                *t_far = h.t;
                best = Some((slot, h.t, h.surface));
            }
        }
    });
    best
}

#[inline]
pub(crate) fn occluded(s: &Scene, ray: &Ray, t_min: f32, t_max: f32) -> bool {
    let (o, d) = (ray.origin, ray.dir);
    s.bvh.any(ray, t_min, t_max, |first, count, t_far| {
        (first..first + count).any(|slot| {
            occludes_link(
                o,
                d,
                s.spheres[slot as usize],
                s.parent_of(slot),
                t_min,
                t_far,
            )
        })
    })
}

pub(crate) fn count_work(s: &Scene, ray: &Ray) -> (u32, u32, bool) {
    let (mut leaves, mut tests, mut hit) = (0, 0, false);
    s.bvh
        .closest(ray, 0.0, f32::INFINITY, |first, count, t_far| {
            leaves += 1;
            tests += count;
            for slot in first..first + count {
                if let Some(h) = intersect_link(
                    ray.origin,
                    ray.dir,
                    s.spheres[slot as usize],
                    s.parent_of(slot),
                    0.0,
                    *t_far,
                ) {
                    *t_far = h.t;
                    hit = true;
                }
            }
        });
    (leaves, tests, hit)
}
