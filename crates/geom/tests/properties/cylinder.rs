//! Equal radii: the tangent cone must reduce to the plain cylinder, checked against an f64
//! analytic ray-cylinder test written from scratch here.

use crate::common::*;
use gtubes_geom::{intersect_link, sphere_interval, Surface, TangentCone};
use gtubes_math::{Sphere, Vec3};

type V = [f64; 3];

fn v(p: Vec3) -> V {
    [p.x as f64, p.y as f64, p.z as f64]
}
fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: V, s: f64) -> V {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Infinite cylinder roots (f64) and the axial coordinate of each.
fn cylinder_roots(org: Vec3, dir: Vec3, p0: Vec3, p1: Vec3, r: f32) -> Option<[(f64, f64); 2]> {
    let (o, d, p0) = (v(org), v(dir), v(p0));
    let axis = sub(v(p1), p0);
    let len = dot(axis, axis).sqrt();
    let e = scale(axis, 1.0 / len);
    let rel = sub(o, p0);
    let op = sub(rel, scale(e, dot(rel, e)));
    let dp = sub(d, scale(e, dot(d, e)));
    let (qa, qb, qc) = (dot(dp, dp), dot(op, dp), dot(op, op) - (r as f64).powi(2));
    let disc = qb * qb - qa * qc;
    if qa == 0.0 || disc < 0.0 {
        return None;
    }
    let t = [(-qb - disc.sqrt()) / qa, (-qb + disc.sqrt()) / qa];
    Some(t.map(|t| (t, dot(rel, e) + t * dot(d, e))))
}

#[test]
fn cylinder_link_matches_analytic() {
    let mut rng = Rng::new(3);
    let (mut cone_hits, mut sphere_hits) = (0, 0);
    for _ in 0..300 {
        let r = rng.range(0.01, 1.0);
        let p0 = rng.in_box(2.0);
        let len = rng.range(0.05, 6.0);
        let p1 = p0 + len * rng.unit();
        let (a, b) = (Sphere::new(p0, r), Sphere::new(p1, r));
        let s = size(a, b);
        for _ in 0..20 {
            let (org, dir) = random_ray(&mut rng, a, b);
            // Reference: nearest of the wall hits inside 0..len and sphere a.
            let wall = cylinder_roots(org, dir, p0, p1, r).and_then(|roots| {
                roots
                    .into_iter()
                    .find(|&(t, y)| t > 0.0 && (0.0..=len as f64).contains(&y))
            });
            let sph = sphere_interval(org, dir, a)
                .map(|i| i.t_in as f64)
                .filter(|&t| t > 0.0);
            let expect = match (wall, sph) {
                (Some((tw, _)), Some(ts)) if ts < tw => Some((ts, Surface::Sphere)),
                (Some((tw, _)), _) => Some((tw, Surface::Cone)),
                (None, Some(ts)) => Some((ts, Surface::Sphere)),
                (None, None) => None,
            };
            let got = intersect_link(org, dir, a, Some(b), 0.0, f32::INFINITY);
            match (got, expect) {
                (Some(h), Some((t, surf))) => {
                    assert!((h.t as f64 - t).abs() < 1e-4 * s as f64, "{} vs {t}", h.t);
                    // Surfaces may swap only where sphere and wall meet (equal t).
                    if h.surface != surf {
                        let p = org + h.t * dir;
                        let y = (p - p0).dot((p1 - p0) / len);
                        assert!(
                            y.abs() < 1e-3 * s || (y - len).abs() < 1e-3 * s,
                            "{h:?} {surf:?}"
                        );
                    }
                    if h.surface == Surface::Cone {
                        cone_hits += 1;
                    } else {
                        sphere_hits += 1;
                    }
                }
                (None, None) => {}
                (g, e) => {
                    // Only a ray grazing the silhouette may disagree.
                    let graze = cylinder_roots(org, dir, p0, p1, r)
                        .is_some_and(|[(t0, _), (t1, _)]| t1 - t0 < 1e-2 * s as f64);
                    let graze_s =
                        sphere_interval(org, dir, a).is_some_and(|i| i.t_out - i.t_in < 1e-2 * s);
                    assert!(
                        graze || graze_s,
                        "{a:?} {b:?} {org} {dir}: got {g:?} want {e:?}"
                    );
                }
            }
        }
    }
    assert!(
        cone_hits > 1500 && sphere_hits > 300,
        "{cone_hits} {sphere_hits}"
    );
}

#[test]
fn cylinder_interval_matches_analytic() {
    let mut rng = Rng::new(4);
    let mut checked = 0;
    for _ in 0..300 {
        let r = rng.range(0.01, 1.0);
        let p0 = rng.in_box(2.0);
        let len = rng.range(0.05, 6.0);
        let p1 = p0 + len * rng.unit();
        let cone = TangentCone::new(Sphere::new(p0, r), Sphere::new(p1, r)).unwrap();
        assert!(cone.slope.abs() < 1e-6 && (cone.radius0 - r).abs() < 1e-6 * r);
        let s = len.max(r);
        for _ in 0..10 {
            let (org, dir) = random_ray(&mut rng, Sphere::new(p0, r), Sphere::new(p1, r));
            let Some([(t0, y0), (t1, y1)]) = cylinder_roots(org, dir, p0, p1, r) else {
                assert!(cone.interval(org, dir).is_none());
                continue;
            };
            // Clip the wall chord [t0, t1] to the slab 0..len along the ray.
            let de = (y1 - y0) / (t1 - t0);
            let (mut lo, mut hi) = (t0, t1);
            if de.abs() > 1e-12 {
                let ta = t0 + (0.0 - y0) / de;
                let tb = t0 + (len as f64 - y0) / de;
                lo = lo.max(ta.min(tb));
                hi = hi.min(ta.max(tb));
            }
            let got = cone.interval(org, dir);
            if hi - lo > 1e-3 * s as f64 {
                let i = got.unwrap_or_else(|| panic!("lost interval {lo}..{hi}"));
                assert!(
                    (i.t_in as f64 - lo).abs() < 1e-4 * s as f64,
                    "{i:?} vs {lo}..{hi}"
                );
                assert!(
                    (i.t_out as f64 - hi).abs() < 1e-4 * s as f64,
                    "{i:?} vs {lo}..{hi}"
                );
                checked += 1;
            } else if hi - lo < -1e-3 * s as f64 {
                assert!(got.is_none(), "{got:?} vs empty {lo}..{hi}");
            }
        }
    }
    assert!(checked > 1000, "{checked}");
}
