//! The combined link primitive (Han et al. 2019, option (d)): the leaf test a BVH calls.
//!
//! A tube is the union of its joint spheres and of the tangent stumps between them, and each
//! link primitive holds sphere `a` plus the lateral surface of the stump towards `b`. Sphere `b`
//! belongs to the next primitive (each node's sphere is stored once); the stump's caps are never
//! tested, because each cap disc lies inside the sphere it touches.
//!
//! # Why the closest surface hit is the union's entry point
//!
//! Let the ray start outside the union `U` of all spheres and stumps, and let `t*` be its first
//! entry, at point `x*` on the boundary of `U`. `x*` lies on the boundary of some piece `P`
//! (a point inside every piece containing it would be interior to `U`), and not on a cap of a
//! stump, because caps lie inside spheres and so inside `U`. So `x*` is on a sphere surface or a
//! lateral surface, which some primitive tests: the minimum over all primitives is `<= t*`.
//! Conversely every sphere or lateral hit is a point of `U`, and the ray is outside `U` before
//! `t*`, so no hit is earlier than `t*`. Hence the minimum equals `t*`, without any CSG.
//!
//! Rays that start inside `U` (shadow rays from a surface, rays inside a transparent tube) get
//! the nearest *surface* crossing, which may be an interior surface: removing those is the
//! neighbour CSG of §4.3, not this kernel's job.

use crate::cone::lateral_hit;
use crate::sphere::sphere_roots;
use gtubes_math::{Sphere, Vec3};

/// Which surface of the link primitive a hit lies on; the shader needs it for the normal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// Sphere `a`.
    Sphere,
    /// Lateral surface of the tangent stump from `a` to `b`.
    Cone,
}

/// A ray's closest hit with one link primitive.
#[derive(Clone, Copy, Debug)]
pub struct LinkHit {
    /// Ray distance, strictly inside the `(t_min, t_max)` asked for.
    pub t: f32,
    /// Surface hit, for [`link_normal`].
    pub surface: Surface,
}

/// Nearest root of sphere `s` in `(t_min, t_max)`: the entry, or the exit for an origin inside.
#[inline(always)]
fn sphere_hit(org: Vec3, dir: Vec3, s: Sphere, t_min: f32, t_max: f32) -> Option<f32> {
    let (t0, t1) = sphere_roots(org, dir, s)?;
    if t0 > t_min && t0 < t_max {
        Some(t0)
    } else if t1 > t_min && t1 < t_max {
        Some(t1)
    } else {
        None
    }
}

/// Closest surface hit with `t_min < t < t_max` of sphere `a` plus, when `b` is given, the
/// lateral surface of the tangent stump from `a` to `b` (not sphere `b`: its own primitive has
/// it). `dir` must be unit length.
///
/// Cost: sphere 1 sqrt; stump 1 division for `1 / L²` and 1 sqrt + 2 divisions in the quadratic,
/// so 2 sqrt and 3 divisions in all. Degenerate links (one sphere inside the other) and
/// zero-radius lines skip the stump.
#[inline]
pub fn intersect_link(
    org: Vec3,
    dir: Vec3,
    a: Sphere,
    b: Option<Sphere>,
    t_min: f32,
    t_max: f32,
) -> Option<LinkHit> {
    let mut hit = sphere_hit(org, dir, a, t_min, t_max).map(|t| LinkHit {
        t,
        surface: Surface::Sphere,
    });
    if let Some(b) = b {
        let t_far = hit.map_or(t_max, |h| h.t);
        if let Some(t) = lateral_hit(org, dir, a, b, t_min, t_far) {
            hit = Some(LinkHit {
                t,
                surface: Surface::Cone,
            });
        }
    }
    hit
}

/// True when the link primitive has any surface hit with `t_min < t < t_max` (shadow rays).
/// Tests the sphere first: it is cheaper and, for rays along a tube, usually decides.
#[inline]
pub fn occludes_link(
    org: Vec3,
    dir: Vec3,
    a: Sphere,
    b: Option<Sphere>,
    t_min: f32,
    t_max: f32,
) -> bool {
    sphere_hit(org, dir, a, t_min, t_max).is_some()
        || b.is_some_and(|b| lateral_hit(org, dir, a, b, t_min, t_max).is_some())
}

/// Unit outward normal at a hit point `p` on `surface`. Works on the two spheres directly, so
/// the shader needs no cone record. A `Cone` hit on a link with no cone (cannot come from
/// [`intersect_link`]) falls back to the sphere normal.
///
/// `p` far from the origin carries the rounding of its coordinates (0.008 at 10⁵); where that
/// matters, [`link_normal_on_ray`] avoids forming `p`.
pub fn link_normal(a: Sphere, b: Option<Sphere>, surface: Surface, p: Vec3) -> Vec3 {
    normal_from_offset(a, b, surface, p - a.center)
}

/// [`link_normal`] at the hit `org + t dir`, computed as `(org - a) + t dir`: the offset from
/// the sphere is formed before the large coordinates can round it, so a tube far from the origin
/// seen by a nearby camera shades as precisely as one at the origin.
pub fn link_normal_on_ray(
    a: Sphere,
    b: Option<Sphere>,
    surface: Surface,
    org: Vec3,
    dir: Vec3,
    t: f32,
) -> Vec3 {
    normal_from_offset(a, b, surface, (org - a.center) + t * dir)
}

/// The normal for a point given relative to `a.center`.
fn normal_from_offset(a: Sphere, b: Option<Sphere>, surface: Surface, x: Vec3) -> Vec3 {
    let sphere_n = || x.try_normalize().unwrap_or(Vec3::Z);
    let Some(b) = b else { return sphere_n() };
    if surface == Surface::Sphere {
        return sphere_n();
    }
    let d = b.center - a.center;
    let len2 = d.dot(d);
    let dr = b.radius - a.radius;
    let g = len2 - dr * dr;
    if !(g > 0.0) {
        return sphere_n();
    }
    // Gradient of ĝ ρ² - (r0 + dr s / L)² (cone.rs), with x_perp = x - (D·x / L²) D.
    let inv_len2 = 1.0 / len2;
    let y = d.dot(x) * inv_len2;
    let x_perp = x - y * d;
    let h = a.radius + dr * y;
    let n = (g * inv_len2) * x_perp - (h * dr * inv_len2) * d;
    n.try_normalize().unwrap_or_else(sphere_n)
}

/// Colour parameter along the link: 0 on the tangent circle of `a`, 1 on that of `b`, linear in
/// the axial coordinate between them and clamped outside. Measuring from the tangent circles
/// (not the centres) keeps colours continuous: visible parts of sphere `a` lie behind its circle
/// and get exactly 0, the value the stump has where it meets them. Degenerate links give 0.
pub fn link_u(a: Sphere, b: Option<Sphere>, p: Vec3) -> f32 {
    let Some(b) = b else { return 0.0 };
    let d = b.center - a.center;
    let len2 = d.dot(d);
    let dr = b.radius - a.radius;
    let g = len2 - dr * dr;
    if !(g > 0.0) {
        return 0.0;
    }
    // In units of L·s: tangent circles at -r0 dr and L² - r1 dr, `g` apart.
    let y = d.dot(p - a.center);
    ((y + a.radius * dr) / g).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const INF: f32 = f32::INFINITY;

    fn tube() -> (Sphere, Sphere) {
        (
            Sphere::new(Vec3::ZERO, 1.0),
            Sphere::new(Vec3::new(10.0, 0.0, 0.0), 1.0),
        )
    }

    #[test]
    fn sphere_beats_cone_when_nearer() {
        let (a, b) = tube();
        // Along the axis from behind a: sphere a first.
        let h = intersect_link(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, a, Some(b), 0.0, INF).unwrap();
        assert_eq!((h.t, h.surface), (4.0, Surface::Sphere));
        // Across the middle: the cylinder wall.
        let org = Vec3::new(5.0, 0.0, -5.0);
        let h = intersect_link(org, Vec3::Z, a, Some(b), 0.0, INF).unwrap();
        assert_eq!((h.t, h.surface), (4.0, Surface::Cone));
        assert!(occludes_link(org, Vec3::Z, a, Some(b), 0.0, 4.5));
        assert!(!occludes_link(org, Vec3::Z, a, Some(b), 0.0, 3.5));
        assert!(intersect_link(org, Vec3::Z, a, Some(b), 0.0, 4.0).is_none());
    }

    #[test]
    fn origin_inside_gets_exit() {
        let (a, b) = tube();
        let h = intersect_link(Vec3::new(5.0, 0.0, 0.0), Vec3::Y, a, Some(b), 0.0, INF).unwrap();
        assert_eq!((h.t, h.surface), (1.0, Surface::Cone));
        let h = intersect_link(Vec3::ZERO, -Vec3::X, a, Some(b), 0.0, INF).unwrap();
        assert_eq!((h.t, h.surface), (1.0, Surface::Sphere));
    }

    #[test]
    fn ray_along_axis_misses_cone_wall() {
        // A = 0 exactly for a ray parallel to a cylinder's axis: no lateral hit, no NaN.
        let (a, b) = tube();
        let org = Vec3::new(-5.0, 0.5, 0.0);
        let h = intersect_link(org, Vec3::X, a, Some(b), 0.0, INF).unwrap();
        assert_eq!(h.surface, Surface::Sphere);
        let org = Vec3::new(-5.0, 0.0, 2.0);
        assert!(intersect_link(org, Vec3::X, a, Some(b), 0.0, INF).is_none());
    }

    #[test]
    fn nearly_parallel_ray_to_cone_generator() {
        // r0 = 1 -> r1 = 0 over L = 10; a ray just inside and parallel to a generating line.
        let a = Sphere::new(Vec3::ZERO, 1.0);
        let b = Sphere::new(Vec3::new(10.0, 0.0, 0.0), 0.0);
        let tc = crate::TangentCone::new(a, b).unwrap();
        let n = tc.normal_at(Vec3::new(0.0, tc.radius_at(0.0), 0.0));
        let along = Vec3::new(n.y, -n.x, 0.0); // generator direction, towards b
        let org = Vec3::new(0.0, tc.radius_at(0.0), 0.0) - 1e-3 * n - 20.0 * along;
        let h = intersect_link(org, along, a, Some(b), 0.0, INF);
        // Starts outside; enters the sphere or the stump, never returns garbage.
        let h = h.unwrap();
        assert!(h.t.is_finite() && h.t > 15.0 && h.t < 40.0, "{h:?}");
    }

    #[test]
    fn degenerate_links_are_the_sphere() {
        let a = Sphere::new(Vec3::ZERO, 1.0);
        for b in [a, Sphere::new(Vec3::new(0.2, 0.0, 0.0), 0.5)] {
            let org = Vec3::new(0.0, 0.0, -3.0);
            let h = intersect_link(org, Vec3::Z, a, Some(b), 0.0, INF).unwrap();
            assert_eq!((h.t, h.surface), (2.0, Surface::Sphere));
            assert_eq!(link_u(a, Some(b), Vec3::Z), 0.0);
        }
    }

    #[test]
    fn both_radii_zero_is_invisible() {
        let a = Sphere::new(Vec3::ZERO, 0.0);
        let b = Sphere::new(Vec3::X, 0.0);
        for org in [
            Vec3::new(0.5, -1.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::ZERO,
        ] {
            for dir in [Vec3::Y, Vec3::X, Vec3::new(1.0, 1.0, 0.0).normalize()] {
                assert!(intersect_link(org, dir, a, Some(b), -INF, INF).is_none());
                assert!(!occludes_link(org, dir, a, Some(b), -INF, INF));
            }
        }
    }

    #[test]
    fn u_runs_between_tangent_circles() {
        let a = Sphere::new(Vec3::ZERO, 1.0);
        let b = Sphere::new(Vec3::new(5.0, 0.0, 0.0), 4.0);
        // Tangent circles at s = -0.6 and 2.6 (cone.rs `known_cone`).
        assert_eq!(link_u(a, Some(b), Vec3::new(-0.6, 0.8, 0.0)), 0.0);
        assert!((link_u(a, Some(b), Vec3::new(1.0, 2.0, 0.0)) - 0.5).abs() < 1e-6);
        assert!((link_u(a, Some(b), Vec3::new(2.6, 3.2, 0.0)) - 1.0).abs() < 1e-6);
        assert_eq!(link_u(a, None, Vec3::X), 0.0);
        assert_eq!(link_u(a, Some(b), Vec3::new(-1.0, 0.0, 0.0)), 0.0);
    }
}
