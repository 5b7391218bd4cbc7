//! The cone must touch both spheres along its tangent circles, with the same normal there:
//! no gap, no step, no crease between sphere and stump.

use crate::common::*;
use gtubes_geom::{hull_distance, link_normal, Surface, TangentCone};

#[test]
fn tangent_circles_lie_on_cone_and_sphere() {
    let mut rng = Rng::new(5);
    let mut checked = 0;
    for _ in 0..2000 {
        let (a, b, _) = random_link(&mut rng);
        let Some(cone) = TangentCone::new(a, b) else {
            assert!((b.center - a.center).length() <= (b.radius - a.radius).abs() * (1.0 + 1e-6));
            continue;
        };
        let s = size(a, b);
        let perp = cone.axis.any_orthonormal_vector();
        let perp2 = cone.axis.cross(perp);
        for (sph, s_t) in [(a, cone.s0), (b, cone.s1)] {
            let w = cone.radius_at(s_t);
            // The circle radius is r sqrt(g) / L.
            assert!((w - sph.radius * cone.cos_half_angle).abs() <= 1e-5 * s);
            // The circle's points are rebuilt as `p0 + s axis + ...` in f32, so they carry
            // rounding relative to their coordinates as well as to the link's size (a pointed
            // end at |x| ~ 1.1 of a link of size 0.72 was 1.9e-6 off its apex).
            let at = s.max(sph.center.abs().max_element());
            for _ in 0..8 {
                let th = rng.range(0.0, std::f32::consts::TAU);
                let p = cone.p0 + s_t * cone.axis + w * (th.cos() * perp + th.sin() * perp2);
                let on_sphere = (p - sph.center).length() - sph.radius;
                assert!(
                    on_sphere.abs() <= 2e-6 * at,
                    "sphere gap {on_sphere} at {p}"
                );
                let on_cone = cone.lateral_distance(p);
                assert!(on_cone.abs() <= 2e-6 * at, "cone gap {on_cone}");
                assert!(hull_distance(p, a, b).abs() <= 2e-6 * at);
                if sph.radius > 1e-3 * s {
                    let n_sphere = (p - sph.center) / sph.radius;
                    let n_cone = cone.normal_at(p);
                    assert!(
                        (n_cone - n_sphere).length() < 1e-4,
                        "crease {n_cone} vs {n_sphere}"
                    );
                    let n_link = link_normal(a, Some(b), Surface::Cone, p);
                    assert!(
                        (n_link - n_sphere).length() < 1e-4,
                        "{n_link} vs {n_sphere}"
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked > 20000, "{checked}");
}
