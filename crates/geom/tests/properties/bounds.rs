//! link_bounds must hold everything the link primitive can hit, and be tighter than the union
//! of the two sphere boxes.

use crate::common::*;
use gtubes_geom::{intersect_link, link_bounds, TangentCone};
use gtubes_math::{Aabb, Sphere, Vec3};

fn inside(bb: &Aabb, p: Vec3) -> bool {
    bb.min.cmple(p).all() && p.cmple(bb.max).all()
}

#[test]
fn bounds_hold_surface_samples_and_hits() {
    let mut rng = Rng::new(8);
    for _ in 0..1500 {
        let (a, b, _) = random_link(&mut rng);
        let bb = link_bounds(a, Some(b));
        for _ in 0..64 {
            let p = a.center + a.radius * rng.unit();
            assert!(
                inside(&bb, p),
                "{a:?} {b:?}: sphere point {p} outside {bb:?}"
            );
        }
        if let Some(c) = TangentCone::new(a, b) {
            let perp = c.axis.any_orthonormal_vector();
            let perp2 = c.axis.cross(perp);
            for i in 0..=64 {
                let s = c.s0 + (c.s1 - c.s0) * (i as f32 / 64.0);
                let th = rng.range(0.0, std::f32::consts::TAU);
                let p = c.p0 + s * c.axis + c.radius_at(s) * (th.cos() * perp + th.sin() * perp2);
                assert!(
                    inside(&bb, p),
                    "{a:?} {b:?}: stump point {p} outside {bb:?}"
                );
            }
        }
        for _ in 0..16 {
            let (org, dir) = random_ray(&mut rng, a, b);
            if let Some(h) = intersect_link(org, dir, a, Some(b), 0.0, f32::INFINITY) {
                let p = org + h.t * dir;
                assert!(inside(&bb, p), "{a:?} {b:?}: hit {p} outside {bb:?}");
            }
        }
        // Never larger than both sphere boxes (beyond the ulp padding).
        let loose = Aabb::sphere(a.center, a.radius).union(&Aabb::sphere(b.center, b.radius));
        let pad = Vec3::splat(1e-5 * (1.0 + size(a, b)));
        assert!(bb.min.cmpge(loose.min - pad).all() && bb.max.cmple(loose.max + pad).all());
    }
}

#[test]
fn diagonal_cone_box_is_tighter_than_sphere_boxes() {
    let a = Sphere::new(Vec3::ZERO, 1.0);
    let b = Sphere::new(Vec3::new(5.0, 5.0, 5.0), 0.5);
    let tight = link_bounds(a, Some(b));
    let loose = Aabb::sphere(a.center, a.radius).union(&Aabb::sphere(b.center, b.radius));
    assert!(
        tight.max.max_element() < loose.max.min_element() - 0.05,
        "{tight:?}"
    );
    assert!(
        tight.half_area() < 0.99 * loose.half_area(),
        "{tight:?} vs {loose:?}"
    );
    // And for a link without cone, just sphere a.
    let bb = link_bounds(a, Some(Sphere::new(Vec3::new(0.1, 0.0, 0.0), 0.5)));
    assert!((bb.max - Vec3::ONE).abs().max_element() < 1e-5);
}
