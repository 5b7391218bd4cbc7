//! link_normal must be unit length and equal the gradient of the hull distance at hits.

use crate::common::*;
use gtubes_geom::{hull_distance, intersect_link, link_normal};

#[test]
fn normals_match_hull_gradient() {
    let mut rng = Rng::new(9);
    let mut checked = 0;
    for _ in 0..800 {
        let (a, b, _) = random_link(&mut rng);
        // The hull has a kink at a zero-radius apex: no gradient there.
        let r_min = a.radius.min(b.radius);
        if r_min < 0.05 {
            continue;
        }
        for _ in 0..8 {
            let (org, dir) = random_ray(&mut rng, a, b);
            let Some(h) = intersect_link(org, dir, a, Some(b), 0.0, f32::INFINITY) else {
                continue;
            };
            // Sphere b (not part of this primitive) may come first; then the link hit can be
            // an exit from inside the hull. Check the link's own normal where it is the entry.
            if combined_hit(org, dir, a, b, 0.0).is_some_and(|(t, _)| t < h.t) {
                continue;
            }
            let p = org + h.t * dir;
            let n = link_normal(a, Some(b), h.surface, p);
            assert!((n.length() - 1.0).abs() < 1e-5, "not unit: {n}");
            // Only hull-boundary hits have the hull's normal (sphere b may be nearer).
            if hull_distance(p, a, b).abs() > 1e-5 * size(a, b) {
                continue;
            }
            let e = 1e-3 * r_min;
            let d = |q| hull_distance(q, a, b);
            let grad = gtubes_math::Vec3::new(
                d(p + e * gtubes_math::Vec3::X) - d(p - e * gtubes_math::Vec3::X),
                d(p + e * gtubes_math::Vec3::Y) - d(p - e * gtubes_math::Vec3::Y),
                d(p + e * gtubes_math::Vec3::Z) - d(p - e * gtubes_math::Vec3::Z),
            ) / (2.0 * e);
            assert!(
                (grad - n).length() < 2e-2,
                "{a:?} {b:?} {:?}: {n} vs grad {grad}",
                h.surface
            );
            assert!(n.dot(dir) <= 1e-3, "front hit with normal along the ray");
            checked += 1;
        }
    }
    assert!(checked > 2000, "{checked}");
}
