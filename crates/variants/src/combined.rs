//! Combined link primitives (the paper's option (d), what `gtubes-scene` ships): primitive `i`
//! is sphere `i` plus the lateral stump to its predecessor, one BVH primitive per point.
//!
//! * [`CombinedOnTheFly`] is the shipped layout (16-byte sphere + 4-byte parent index per point,
//!   leaf order) with the *scalar* link kernel, so that a comparison with the shipped scene
//!   separates the layout from the 4-lane SIMD kernel.
//! * [`CombinedPrecomputed`] stores a 44-byte record per point: the sphere and its stump's
//!   [`ConeData`]. The parent index is not needed by the ray test or the normal, so it is not
//!   stored (colour interpolation would need it; the variants shade with one colour).

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_geom::{intersect_link, link_bounds, link_normal_on_ray, Surface};
use gtubes_math::{Aabb, Ray, Sphere};
use gtubes_tubes::{TubeSet, NO_PARENT};
use rayon::prelude::*;

use crate::precomputed::{sphere_hit, sphere_normal, ConeData};
use crate::{Memory, TraceHit, Tracer, VariantError};

/// One box per point (sphere plus stump to its parent), the BVH over them, and the leaf order
/// with its inverse.
fn build_links(set: &TubeSet, opts: &BuildOptions) -> Result<(Bvh, Vec<u32>), VariantError> {
    let n = set.points().len();
    let bounds: Vec<Aabb> = (0..n)
        .into_par_iter()
        .map(|i| link_bounds(set.points()[i], parent_sphere(set, i)))
        .collect();
    let mut bvh = Bvh::try_build(&bounds, opts).map_err(VariantError::TooLarge)?;
    let order = bvh.order().to_vec();
    bvh.drop_order();
    Ok((bvh, order))
}

fn parent_sphere(set: &TubeSet, i: usize) -> Option<Sphere> {
    match set.parent()[i] {
        NO_PARENT => None,
        p => Some(set.points()[p as usize]),
    }
}

fn count_links(set: &TubeSet) -> usize {
    set.parent().iter().filter(|&&p| p != NO_PARENT).count()
}

/// The shipped layout with the scalar kernel.
pub struct CombinedOnTheFly {
    spheres: Vec<Sphere>,
    parent: Vec<u32>,
    bvh: Bvh,
    links: usize,
}

impl CombinedOnTheFly {
    /// Builds the BVH and stores points and remapped parents in leaf order, as `Scene` does.
    pub fn build(set: &TubeSet, opts: &BuildOptions) -> Result<Self, VariantError> {
        let (bvh, order) = build_links(set, opts)?;
        let mut slot_of = vec![0u32; order.len()];
        for (slot, &i) in order.iter().enumerate() {
            slot_of[i as usize] = slot as u32;
        }
        let spheres = order
            .par_iter()
            .map(|&i| set.points()[i as usize])
            .collect();
        let parent = order
            .par_iter()
            .map(|&i| match set.parent()[i as usize] {
                NO_PARENT => NO_PARENT,
                p => slot_of[p as usize],
            })
            .collect();
        Ok(CombinedOnTheFly {
            spheres,
            parent,
            bvh,
            links: count_links(set),
        })
    }

    #[inline(always)]
    fn parent_of(&self, slot: usize) -> Option<Sphere> {
        match self.parent[slot] {
            NO_PARENT => None,
            p => Some(self.spheres[p as usize]),
        }
    }
}

impl Tracer for CombinedOnTheFly {
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<TraceHit> {
        let (o, d) = (ray.origin, ray.dir);
        let mut best: Option<(usize, f32, Surface)> = None;
        self.bvh.closest(ray, t_min, t_max, |first, count, t_far| {
            for slot in first as usize..(first + count) as usize {
                let b = self.parent_of(slot);
                if let Some(h) = intersect_link(o, d, self.spheres[slot], b, t_min, *t_far) {
                    *t_far = h.t;
                    best = Some((slot, h.t, h.surface));
                }
            }
        });
        let (slot, t, surface) = best?;
        let normal = link_normal_on_ray(self.spheres[slot], self.parent_of(slot), surface, o, d, t);
        Some(TraceHit {
            t,
            normal,
            slot: slot as u32,
            surface,
        })
    }

    fn memory(&self) -> Memory {
        Memory {
            geometry: std::mem::size_of_val(&self.spheres[..])
                + std::mem::size_of_val(&self.parent[..]),
            bvh: self.bvh.memory_bytes(),
            links: self.links,
            primitives: self.bvh.len(),
        }
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }
}

/// Sphere plus precomputed stump, one record per point in leaf order.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct LinkRecord {
    /// The point's own sphere; its centre is the stump's `p0`.
    pub sphere: Sphere,
    /// The stump to the predecessor ([`ConeData::NONE`] for a root or a degenerate link).
    pub cone: ConeData,
}

const _: () = assert!(std::mem::size_of::<LinkRecord>() == 44);

/// Combined links with precomputed cone records.
pub struct CombinedPrecomputed {
    records: Vec<LinkRecord>,
    bvh: Bvh,
    links: usize,
}

impl CombinedPrecomputed {
    /// Same BVH as [`CombinedOnTheFly`]; the records are computed once, in leaf order.
    pub fn build(set: &TubeSet, opts: &BuildOptions) -> Result<Self, VariantError> {
        let (bvh, order) = build_links(set, opts)?;
        let records = order
            .par_iter()
            .map(|&i| {
                let a = set.points()[i as usize];
                LinkRecord {
                    sphere: a,
                    cone: parent_sphere(set, i as usize)
                        .map_or(ConeData::NONE, |b| ConeData::new(a, b)),
                }
            })
            .collect();
        Ok(CombinedPrecomputed {
            records,
            bvh,
            links: count_links(set),
        })
    }
}

impl Tracer for CombinedPrecomputed {
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<TraceHit> {
        let (o, d) = (ray.origin, ray.dir);
        let mut best: Option<(usize, f32, Surface)> = None;
        self.bvh.closest(ray, t_min, t_max, |first, count, t_far| {
            for slot in first as usize..(first + count) as usize {
                let r = &self.records[slot];
                if let Some(t) = sphere_hit(o, d, r.sphere, t_min, *t_far) {
                    *t_far = t;
                    best = Some((slot, t, Surface::Sphere));
                }
                if let Some(t) = r.cone.hit(o, d, r.sphere.center, t_min, *t_far) {
                    *t_far = t;
                    best = Some((slot, t, Surface::Cone));
                }
            }
        });
        let (slot, t, surface) = best?;
        let r = &self.records[slot];
        let normal = match surface {
            Surface::Cone => r.cone.normal((o - r.sphere.center) + t * d),
            _ => sphere_normal(r.sphere, o, d, t),
        };
        Some(TraceHit {
            t,
            normal,
            slot: slot as u32,
            surface,
        })
    }

    fn memory(&self) -> Memory {
        Memory {
            geometry: std::mem::size_of_val(&self.records[..]),
            bvh: self.bvh.memory_bytes(),
            links: self.links,
            primitives: self.bvh.len(),
        }
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }
}
