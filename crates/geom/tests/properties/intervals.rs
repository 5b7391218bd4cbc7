//! Solid intervals: endpoints on the surface, midpoints inside, and None exactly when the ray
//! misses (decided by the convex stump function, whose minimum along a ray is found exactly).

use crate::common::*;
use gtubes_geom::{sphere_interval, TangentCone};
use gtubes_math::Vec3;

/// Negative inside the stump, zero on its boundary (lateral wall or caps), convex.
fn stump_fn(c: &TangentCone, p: Vec3) -> f32 {
    let s = (p - c.p0).dot(c.axis);
    c.lateral_distance(p).max(c.s0 - s).max(s - c.s1)
}

#[test]
fn sphere_interval_endpoints_on_surface() {
    let mut rng = Rng::new(6);
    let mut n = 0;
    for _ in 0..4000 {
        let (a, b, _) = random_link(&mut rng);
        if a.radius < 1e-3 {
            continue;
        }
        let (org, dir) = random_ray(&mut rng, a, b);
        let sd = |t: f32| (org + t * dir - a.center).length() - a.radius;
        match sphere_interval(org, dir, a) {
            Some(i) => {
                assert!(
                    sd(i.t_in).abs() < 1e-5 * (1.0 + a.radius)
                        && sd(i.t_out).abs() < 1e-5 * (1.0 + a.radius)
                );
                assert!(sd(0.5 * (i.t_in + i.t_out)) < 0.0);
                n += 1;
            }
            None => {
                let (_, m) = convex_min(sd, 0.0, 20.0);
                assert!(m > -1e-5, "missed sphere, min distance {m}");
            }
        }
    }
    assert!(n > 1000, "{n}");
}

#[test]
fn cone_interval_endpoints_on_stump() {
    let mut rng = Rng::new(7);
    let (mut some, mut none) = (0, 0);
    for _ in 0..3000 {
        let (a, b, _) = random_link(&mut rng);
        let Some(c) = TangentCone::new(a, b) else {
            continue;
        };
        let s = size(a, b);
        for _ in 0..4 {
            let (org, dir) = random_ray(&mut rng, a, b);
            let f = |t: f32| stump_fn(&c, org + t * dir);
            let (_, m) = convex_min(f, -20.0 * s, 20.0 * s);
            // The caps' distance is exact but the wall's is scaled near a sharp apex; keep a band.
            let band = 1e-3 * s;
            match c.interval(org, dir) {
                Some(i) => {
                    assert!(i.t_in <= i.t_out);
                    let tol = 2e-4 * s;
                    assert!(f(i.t_in).abs() < tol, "entry {} off the stump", f(i.t_in));
                    assert!(f(i.t_out).abs() < tol, "exit {} off the stump", f(i.t_out));
                    if i.t_out - i.t_in > band {
                        assert!(f(0.5 * (i.t_in + i.t_out)) < 0.0);
                    }
                    assert!(m < band, "interval {i:?} but the ray stays {m} outside");
                    some += 1;
                }
                None => {
                    assert!(m > -band, "lost interval, ray reaches {m} inside");
                    none += 1;
                }
            }
        }
    }
    assert!(some > 3000 && none > 500, "{some} {none}");
}
