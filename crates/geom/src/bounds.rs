//! Bounding boxes of the tube primitives, for the BVH builder: the combined link (sphere `a`
//! plus the stump towards `b`), and, for the variants that keep them apart, the lone stump and
//! the lone sphere. All three come from the two pieces below, so they agree by construction.
//!
//! The stump is the convex hull of its two tangent discs (`cone.rs`), so its box is the union of
//! the discs' boxes. A disc with centre `c`, unit
//! normal `n` and radius `w` reaches `w sqrt(1 - n_i²)` along axis `i`. For a diagonal cone this
//! is markedly smaller than the union of both sphere boxes (what the paper's code used): the
//! discs are narrower than the spheres and the part of sphere `b` beyond its tangent circle
//! belongs to the next primitive. Tighter boxes mean fewer leaf tests.

use gtubes_math::{Aabb, Sphere, Vec3};

/// Tight box of sphere `a` plus, when `b` is given and a tangent cone exists, the stump towards
/// `b`. Padded by a few ulps of its coordinates so that hit points computed in f32 (which
/// carry that much rounding) never fall outside it.
pub fn link_bounds(a: Sphere, b: Option<Sphere>) -> Aabb {
    let sphere = Aabb::sphere(a.center, a.radius);
    match b.and_then(|b| stump_box(a, b)) {
        Some(stump) => pad(sphere.union(&stump)),
        None => pad(sphere),
    }
}

/// Tight box of the lateral stump from `a` to `b` alone; `None` when the link has no cone (one
/// sphere holds the other) and so no stump. Padded like [`link_bounds`].
pub fn stump_bounds(a: Sphere, b: Sphere) -> Option<Aabb> {
    stump_box(a, b).map(pad)
}

/// Box of a sphere alone, padded like [`link_bounds`].
pub fn sphere_bounds(s: Sphere) -> Aabb {
    pad(Aabb::sphere(s.center, s.radius))
}

/// The stump's box, unpadded: the union of its two tangent discs' boxes.
fn stump_box(a: Sphere, b: Sphere) -> Option<Aabb> {
    let d = b.center - a.center;
    let len2 = d.dot(d);
    let dr = b.radius - a.radius;
    let g = len2 - dr * dr;
    if !(g > 0.0) {
        return None;
    }
    let len = len2.sqrt();
    let e = d / len;
    let cos = g.sqrt() / len;
    // sqrt(1 - e_i²) from the other two components: no cancellation near an axis.
    let spread = Vec3::new(
        (d.y * d.y + d.z * d.z).sqrt(),
        (d.z * d.z + d.x * d.x).sqrt(),
        (d.x * d.x + d.y * d.y).sqrt(),
    ) / len;
    let mut bb = Aabb::EMPTY;
    for (s, r) in [
        (-a.radius * dr / len, a.radius),
        (len - b.radius * dr / len, b.radius),
    ] {
        let c = a.center + s * e;
        let half = spread * (r * cos);
        bb = bb.union(&Aabb::new(c - half, c + half));
    }
    Some(bb)
}

/// Grows a box by 8 ulps of its largest coordinate on every side.
fn pad(bb: Aabb) -> Aabb {
    let pad = 8.0 * f32::EPSILON * bb.min.abs().max(bb.max.abs()).max_element();
    Aabb::new(bb.min - Vec3::splat(pad), bb.max + Vec3::splat(pad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TangentCone;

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

    /// Points on the lateral surface of the stump, from the cone's own parameters.
    fn stump_points(a: Sphere, b: Sphere) -> Vec<Vec3> {
        let c = TangentCone::new(a, b).unwrap();
        let u = c.axis.any_orthonormal_vector();
        let v = c.axis.cross(u);
        let mut pts = Vec::new();
        for i in 0..=16 {
            let s = c.s0 + (c.s1 - c.s0) * i as f32 / 16.0;
            for j in 0..32 {
                let phi = j as f32 * std::f32::consts::TAU / 32.0;
                let r = c.radius_at(s);
                pts.push(c.p0 + s * c.axis + r * (phi.cos() * u + phi.sin() * v));
            }
        }
        pts
    }

    #[test]
    fn stump_box_holds_the_stump_and_is_tighter_than_the_spheres() {
        let cases = [
            (Vec3::ZERO, 1.0, Vec3::new(10.0, 0.0, 0.0), 0.5),
            (Vec3::ZERO, 0.3, Vec3::new(3.0, 4.0, 5.0), 2.0),
            (
                Vec3::new(1e4, -2e4, 3.0),
                0.01,
                Vec3::new(1e4 + 1.0, -2e4 + 1.0, 4.0),
                0.0,
            ),
        ];
        for (p0, r0, p1, r1) in cases {
            let (a, b) = (Sphere::new(p0, r0), Sphere::new(p1, r1));
            let bb = stump_bounds(a, b).unwrap();
            for p in stump_points(a, b) {
                assert!(
                    (p.cmpge(bb.min) & p.cmple(bb.max)).all(),
                    "{p} outside {bb:?}"
                );
            }
            // Inside both sphere boxes up to the pads (which scale with each box's coordinates).
            let both = sphere_bounds(a).union(&sphere_bounds(b));
            let slack = Vec3::splat(1e-5 * both.min.abs().max(both.max.abs()).max_element());
            assert!(Aabb::new(both.min - slack, both.max + slack).contains(&bb));
            assert!(bb.half_area() < both.half_area());
        }
    }

    #[test]
    fn sphere_box_holds_the_sphere() {
        let s = Sphere::new(Vec3::new(3.0, -2.0, 1.0), 1.5);
        let bb = sphere_bounds(s);
        for p in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::X, -Vec3::Y, -Vec3::Z] {
            let q = s.center + s.radius * p;
            assert!((q.cmpge(bb.min) & q.cmple(bb.max)).all());
        }
    }

    #[test]
    fn degenerate_links_have_no_stump() {
        let a = Sphere::new(Vec3::ZERO, 2.0);
        assert!(stump_bounds(a, a).is_none());
        assert!(stump_bounds(a, Sphere::new(Vec3::X * 0.5, 1.0)).is_none());
    }
}
