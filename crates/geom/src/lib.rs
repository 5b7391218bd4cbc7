//! Exact ray intersection with the pieces of a generalized tube (Han, Wald, Usher et al.,
//! "Ray Tracing Generalized Tube Primitives", EuroVis 2019): spheres at the control points and
//! the cone stumps that join two spheres tangentially.
//!
//! This crate is pure math over [`Sphere`] pairs: no BVH, no data model. Everything works on two
//! 16-byte spheres gathered at hit time, so a link costs the scene only its two indices.
//!
//! * [`intersect_link`] / [`occludes_link`] are the leaf tests: sphere `a` plus the lateral
//!   surface of the stump towards `b` (the paper's "combined link primitive", option (d)).
//! * [`intersect_links4`] / [`occludes_links4`] are the same tests on 4 links in SIMD lanes,
//!   bit for bit the scalar results (`wide.rs`); the scene's leaf loop uses them.
//! * [`intersect_stump`] is the stump's lateral surface alone, for scenes that keep spheres and
//!   stumps as separate primitives.
//! * [`link_normal`], [`link_u`] shade a hit; [`link_bounds`] feeds the BVH builder ([`stump_bounds`] and
//!   [`sphere_bounds`] box the pieces for the variants that keep them apart).
//! * [`sphere_interval`] and [`TangentCone::interval`] give solid entry/exit intervals for
//!   transparency and CSG.
//! * [`hull_distance`] is an independent oracle (signed distance to the convex hull of the two
//!   spheres), used by the tests and available to callers that want to check their own kernels.
//!
//! Every quadratic is solved in a frame re-centred near the primitive, so a tube far from the
//! origin is hit as cleanly as one at the origin (see `cone.rs` for the derivation).
//!
//! ```
//! use gtubes_geom::{intersect_link, link_normal, Surface};
//! use gtubes_math::{Sphere, Vec3};
//!
//! // A tube from x = 0 (radius 1) to x = 10 (radius 0.5), seen from above.
//! let a = Sphere::new(Vec3::ZERO, 1.0);
//! let b = Sphere::new(Vec3::new(10.0, 0.0, 0.0), 0.5);
//! let org = Vec3::new(5.0, 10.0, 0.0);
//! let dir = Vec3::new(0.0, -1.0, 0.0);
//! let hit = intersect_link(org, dir, a, Some(b), 0.0, f32::INFINITY).unwrap();
//! assert_eq!(hit.surface, Surface::Cone);
//! let p = org + hit.t * dir;
//! assert!(p.y > 0.5 && p.y < 1.0); // the radius shrinks from 1 to 0.5 along the tube
//! let n = link_normal(a, Some(b), hit.surface, p);
//! assert!((n.length() - 1.0).abs() < 1e-6 && n.y > 0.99);
//! ```
#![deny(missing_docs)]
// `!(g > 0.0)` is how the kernels reject NaN along with non-positive values, on purpose.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod bounds;
mod cone;
mod distance;
mod link;
mod simd;
mod sphere;
mod wide;

pub use bounds::{link_bounds, sphere_bounds, stump_bounds};
pub use cone::{lateral_hit as intersect_stump, TangentCone};
pub use distance::hull_distance;
pub use link::{
    intersect_link, link_normal, link_normal_on_ray, link_u, occludes_link, LinkHit, Surface,
};
pub use sphere::sphere_interval;
pub use wide::{
    intersect_links4, intersect_links4_portable, link_intervals4, link_intervals4_portable,
    occludes_links4, LinkIntervals4,
};

/// The part of a ray inside a solid, as ray distances. Transparency composites per solid, so it
/// needs the exit as well as the entry; the values are not clipped to any `t_min`/`t_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Where the ray enters the solid, `t_in <= t_out` (may be negative: origin inside or past).
    pub t_in: f32,
    /// Where the ray leaves the solid.
    pub t_out: f32,
}

impl Interval {
    /// The overlap with `t_min..t_max`, `None` when empty: the usual first step of a caller.
    #[inline]
    pub fn clip(self, t_min: f32, t_max: f32) -> Option<Interval> {
        let t_in = self.t_in.max(t_min);
        let t_out = self.t_out.min(t_max);
        (t_in <= t_out).then_some(Interval { t_in, t_out })
    }
}

/// Compiles and runs the README's usage example, so it cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
