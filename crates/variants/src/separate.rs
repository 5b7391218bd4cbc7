//! Separate primitives: every sphere, and every stump (cylinder or cone), is its own BVH
//! primitive, the layout of the paper's first two rows of Table 1 and of Brayns or OSPRay's old
//! capsule geometries.
//!
//! Both kinds share one BVH. Spheres are stored in leaf order in one array (so the points are
//! reordered for locality, as the shipped scene reorders them) and stumps in leaf order in
//! another; [`Kinds`] tells a slot's kind and its index in its array without a per-slot index.
//! A stump exists only where the link has a tangent cone with some radius (`g > 0`, not both
//! radii zero): elsewhere the bigger sphere is the whole link and is already a primitive.
//!
//! The stump record is generic: two point indices for cone data on the fly (the shipped
//! `intersect_stump` kernel, so hits are bit-identical to the shipped scene's), or `p0` plus
//! [`ConeData`] (40 bytes) for precomputed cones.

use gtubes_bvh::{BuildOptions, Bvh};
use gtubes_geom::{intersect_stump, link_normal_on_ray, Surface};
use gtubes_math::{Aabb, Ray, Sphere, Vec3};
use gtubes_tubes::{TubeSet, NO_PARENT};
use rayon::prelude::*;

use crate::kinds::Kinds;
use crate::precomputed::{sphere_hit, sphere_normal, ConeData};
use crate::{Memory, TraceHit, Tracer, VariantError};
use gtubes_geom::{sphere_bounds, stump_bounds};

/// A stump primitive's record and its two kernels.
pub trait Stump: Copy + Send + Sync {
    /// The record for the stump from point slot `a` to point slot `b`, given the spheres in
    /// their final (leaf) order.
    fn new(spheres: &[Sphere], a: u32, b: u32) -> Self;
    /// Nearest lateral hit in `(t_min, t_max)`.
    fn hit(&self, spheres: &[Sphere], org: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<f32>;
    /// Unit outward normal at `org + t dir`.
    fn normal(&self, spheres: &[Sphere], org: Vec3, dir: Vec3, t: f32) -> Vec3;
}

/// Cone data on the fly: the two point slots, 8 bytes.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct OnTheFly {
    a: u32,
    b: u32,
}

const _: () = assert!(std::mem::size_of::<OnTheFly>() == 8);

impl Stump for OnTheFly {
    fn new(_: &[Sphere], a: u32, b: u32) -> Self {
        OnTheFly { a, b }
    }

    #[inline(always)]
    fn hit(&self, s: &[Sphere], org: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
        intersect_stump(
            org,
            dir,
            s[self.a as usize],
            s[self.b as usize],
            t_min,
            t_max,
        )
    }

    fn normal(&self, s: &[Sphere], org: Vec3, dir: Vec3, t: f32) -> Vec3 {
        let (a, b) = (s[self.a as usize], s[self.b as usize]);
        link_normal_on_ray(a, Some(b), Surface::Cone, org, dir, t)
    }
}

/// Precomputed cone data: `p0` and the record, 40 bytes; the spheres are never read.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub struct Precomputed {
    p0: Vec3,
    cone: ConeData,
}

const _: () = assert!(std::mem::size_of::<Precomputed>() == 40);

impl Stump for Precomputed {
    fn new(s: &[Sphere], a: u32, b: u32) -> Self {
        let (a, b) = (s[a as usize], s[b as usize]);
        Precomputed {
            p0: a.center,
            cone: ConeData::new(a, b),
        }
    }

    #[inline(always)]
    fn hit(&self, _: &[Sphere], org: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
        self.cone.hit(org, dir, self.p0, t_min, t_max)
    }

    fn normal(&self, _: &[Sphere], org: Vec3, dir: Vec3, t: f32) -> Vec3 {
        self.cone.normal((org - self.p0) + t * dir)
    }
}

/// Spheres and stumps as separate BVH primitives.
pub struct Separate<S: Stump> {
    spheres: Vec<Sphere>,
    stumps: Vec<S>,
    kinds: Kinds,
    bvh: Bvh,
    links: usize,
}

/// Separate primitives, cone data from the two spheres at hit time.
pub type SeparateOnTheFly = Separate<OnTheFly>;
/// Separate primitives, precomputed cone records.
pub type SeparatePrecomputed = Separate<Precomputed>;

/// Primitive `k < n` is sphere `k`; primitive `n + j` is the stump from point `child[j]` to its
/// parent.
impl<S: Stump> Separate<S> {
    /// Boxes for every sphere and every stump, one BVH, then both arrays in leaf order.
    pub fn build(set: &TubeSet, opts: &BuildOptions) -> Result<Self, VariantError> {
        let n = set.points().len();
        let has_stump = |i: usize| match set.parent()[i] {
            NO_PARENT => None,
            p => {
                let (a, b) = (set.points()[i], set.points()[p as usize]);
                if a.radius > 0.0 || b.radius > 0.0 {
                    stump_bounds(a, b)
                } else {
                    None
                }
            }
        };
        let stump_boxes: Vec<(u32, Aabb)> = (0..n)
            .into_par_iter()
            .filter_map(|i| has_stump(i).map(|bb| (i as u32, bb)))
            .collect();
        let total = n + stump_boxes.len();
        if total > u32::MAX as usize {
            return Err(VariantError::TooLarge(format!(
                "{total} primitives exceed the u32 index range"
            )));
        }
        let mut bounds: Vec<Aabb> = set.points().par_iter().map(|&s| sphere_bounds(s)).collect();
        bounds.extend(stump_boxes.iter().map(|&(_, bb)| bb));
        let mut bvh = Bvh::try_build(&bounds, opts).map_err(VariantError::TooLarge)?;
        drop(bounds);
        let order = bvh.order();

        // Point slots: the rank of each sphere primitive in leaf order.
        let mut slot_of = vec![0u32; n];
        let mut spheres = Vec::with_capacity(n);
        for &k in order.iter().filter(|&&k| (k as usize) < n) {
            slot_of[k as usize] = spheres.len() as u32;
            spheres.push(set.points()[k as usize]);
        }
        let stumps: Vec<S> = order
            .par_iter()
            .filter(|&&k| k as usize >= n)
            .map(|&k| {
                let child = stump_boxes[k as usize - n].0 as usize;
                let parent = set.parent()[child] as usize;
                S::new(&spheres, slot_of[child], slot_of[parent])
            })
            .collect();
        let kinds = Kinds::new(order.iter().map(|&k| k as usize >= n));
        bvh.drop_order();
        Ok(Separate {
            spheres,
            stumps,
            kinds,
            bvh,
            links: set.parent().iter().filter(|&&p| p != NO_PARENT).count(),
        })
    }

    /// Number of stump primitives (links with a visible tangent cone).
    pub fn stumps(&self) -> usize {
        self.stumps.len()
    }
}

/// What a closest hit found.
#[derive(Clone, Copy)]
enum Found {
    Sphere(usize),
    Stump(usize),
}

impl<S: Stump> Tracer for Separate<S> {
    fn closest(&self, ray: &Ray, t_min: f32, t_max: f32) -> Option<TraceHit> {
        let (o, d) = (ray.origin, ray.dir);
        let mut best: Option<(Found, f32)> = None;
        self.bvh.closest(ray, t_min, t_max, |first, count, t_far| {
            let first = first as usize;
            let mut c = self.kinds.stumps_before(first);
            let mut s = first - c;
            for slot in first..first + count as usize {
                if self.kinds.is_stump(slot) {
                    if let Some(t) = self.stumps[c].hit(&self.spheres, o, d, t_min, *t_far) {
                        *t_far = t;
                        best = Some((Found::Stump(c), t));
                    }
                    c += 1;
                } else {
                    if let Some(t) = sphere_hit(o, d, self.spheres[s], t_min, *t_far) {
                        *t_far = t;
                        best = Some((Found::Sphere(s), t));
                    }
                    s += 1;
                }
            }
        });
        let (found, t) = best?;
        let (normal, slot, surface) = match found {
            Found::Sphere(s) => (sphere_normal(self.spheres[s], o, d, t), s, Surface::Sphere),
            Found::Stump(c) => (
                self.stumps[c].normal(&self.spheres, o, d, t),
                c,
                Surface::Cone,
            ),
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
            geometry: std::mem::size_of_val(&self.spheres[..])
                + std::mem::size_of_val(&self.stumps[..])
                + self.kinds.bytes(),
            bvh: self.bvh.memory_bytes(),
            links: self.links,
            primitives: self.bvh.len(),
        }
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }
}
