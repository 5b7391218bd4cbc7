//! Bounding box of a link primitive, for the BVH builder.
//!
//! The primitive is sphere `a` plus the stump, and the stump is the convex hull of its two
//! tangent discs, so its box is the union of the discs' boxes. A disc with centre `c`, unit
//! normal `n` and radius `w` reaches `w sqrt(1 - n_i²)` along axis `i`. For a diagonal cone this
//! is markedly smaller than the union of both sphere boxes (what the paper's code used): the
//! discs are narrower than the spheres and the part of sphere `b` beyond its tangent circle
//! belongs to the next primitive. Tighter boxes mean fewer leaf tests.

use gtubes_math::{Aabb, Sphere, Vec3};

/// Tight box of sphere `a` plus, when `b` is given and a tangent cone exists, the stump towards
/// `b`. Padded by a few ulps of its coordinates so that hit points computed in f32 (which
/// carry that much rounding) never fall outside it.
pub fn link_bounds(a: Sphere, b: Option<Sphere>) -> Aabb {
    let mut bb = Aabb::sphere(a.center, a.radius);
    if let Some(b) = b {
        let d = b.center - a.center;
        let len2 = d.dot(d);
        let dr = b.radius - a.radius;
        let g = len2 - dr * dr;
        if g > 0.0 {
            let len = len2.sqrt();
            let e = d / len;
            let cos = g.sqrt() / len;
            // sqrt(1 - e_i²) from the other two components: no cancellation near an axis.
            let spread = Vec3::new(
                (d.y * d.y + d.z * d.z).sqrt(),
                (d.z * d.z + d.x * d.x).sqrt(),
                (d.x * d.x + d.y * d.y).sqrt(),
            ) / len;
            for (s, r) in [
                (-a.radius * dr / len, a.radius),
                (len - b.radius * dr / len, b.radius),
            ] {
                let c = a.center + s * e;
                let half = spread * (r * cos);
                bb = bb.union(&Aabb::new(c - half, c + half));
            }
        }
    }
    let pad = 8.0 * f32::EPSILON * bb.min.abs().max(bb.max.abs()).max_element();
    Aabb::new(bb.min - Vec3::splat(pad), bb.max + Vec3::splat(pad))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_along_x() {
        let a = Sphere::new(Vec3::ZERO, 1.0);
        let b = Sphere::new(Vec3::new(10.0, 0.0, 0.0), 1.0);
        let bb = link_bounds(a, Some(b));
        assert!((bb.min - Vec3::new(-1.0, -1.0, -1.0)).abs().max_element() < 1e-4);
        assert!((bb.max - Vec3::new(10.0, 1.0, 1.0)).abs().max_element() < 1e-4);
    }

    #[test]
    fn degenerate_is_sphere_a() {
        let a = Sphere::new(Vec3::ONE, 2.0);
        let b = Sphere::new(Vec3::ONE, 1.0);
        let bb = link_bounds(a, Some(b));
        assert!((bb.min + Vec3::ONE).abs().max_element() < 1e-5);
        assert!((bb.max - Vec3::splat(3.0)).abs().max_element() < 1e-5);
        assert_eq!(link_bounds(a, None), bb);
    }
}
